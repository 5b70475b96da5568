"""The grid refinement of an under-resolved run (refine_grid, simulate_refined; model.md#resolution).

The loop's rule is checked on runs whose neck width is set per grid (a real 32-cell result with
its neck, status and contact replaced), against the grids the rule N' = N max(1.5, 1.25 x 12 /
neck_cells) rounded up to 8 gives by hand; real runs check one resolved run costs one run and the
command line's cap and exit code."""

import dataclasses
import json
import math

import numpy as np
import pytest

import ehl_jax
from ehl_jax._results import NECK_CELLS_MIN
from ehl_jax.cli import main


@pytest.fixture(scope="module")
def base():
    """n = 2, St = 1e5 on 32 cells: a contact with its neck in one cell (see test_resolution.py)."""
    return ehl_jax.simulate_dimensionless(2.0, 1e5, grid=ehl_jax.GridConfig(n_cells=32))


def _stub(base, neck, status="rebound", t_end=None, r_rim=None):
    """run(grid) returning ``base`` with the neck cells ``neck(N)``, ``status`` and a contact's
    t_end(N), r_rim(N); the grids asked for in ``calls``."""
    calls = []

    def run(grid):
        cells = grid.n_cells
        calls.append(cells)
        return dataclasses.replace(
            base,
            status=status,
            neck_cells=neck(cells),
            r=np.zeros(cells),
            t_end=base.t_end if t_end is None else t_end(cells),
            r_rim=base.r_rim if r_rim is None else r_rim(cells),
        )

    return run, calls


def test_refinement_follows_the_neck_rule_until_the_neck_is_resolved(base):
    run, calls = _stub(base, lambda cells: cells // 10)  # 32 cells: 3 in the neck
    result, refinement = ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=32))
    first = 8 * math.ceil(32 * max(1.5, 1.25 * NECK_CELLS_MIN / 3) / 8)  # 160: 16 in the neck
    assert calls == [32, first] and refinement.cells == (32, first)
    assert refinement.resolved and result.ok and result.neck_cells >= NECK_CELLS_MIN
    assert refinement.lines == (f"refined: 32 -> {first} cells (the neck spanned 3 cell(s), fewer than 12)",)
    record = refinement.as_dict()
    assert json.loads(json.dumps(record)) == record and [t["cells"] for t in record["trials"]] == [32, first]


def test_a_resolved_rebound_costs_one_run_and_a_failed_run_is_not_refined(base):
    run, calls = _stub(base, lambda cells: 40)
    result, refinement = ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=200))
    assert calls == [200] and refinement.resolved and not refinement.refined and result.ok
    run, calls = _stub(base, lambda cells: 1, status="max_steps")
    result, refinement = ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=32))
    assert calls == [32] and result.status == "max_steps"


def test_the_cap_ends_under_resolved_not_a_success(base):
    run, calls = _stub(base, lambda cells: 2)
    result, refinement = ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=32), max_cells=100)
    assert calls == [32, 100] and not refinement.resolved and refinement.max_cells == 100
    assert (
        result.status == "under_resolved"
        and not result.ok
        and ehl_jax.Status.under_resolved
        not in (
            ehl_jax.Status.rebound,
            ehl_jax.Status.contact,
        )
    )
    assert math.isnan(result.bubble_volume) and result.bubble_volume_physical is None
    assert "spans 2 cell(s) of 100" in result.message and "max_cells 100" in result.message
    with pytest.raises(ValueError, match="max_cells=16: must be an integer >= 32"):
        ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=32), max_cells=16)


def test_a_contact_is_checked_on_a_finer_grid_and_refined_until_it_converges(base):
    # resolved contacts whose time moves like 1 + 1 / N^2: 2 % from 32 to 48, 0.9 % from 48 to 72
    run, calls = _stub(base, lambda cells: 20, status="contact", t_end=lambda cells: 1.0 + 20.0 / cells**2)
    result, refinement = ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=32), accuracy=0.01)
    assert calls == [32, 48, 72] and refinement.resolved and result.status == "contact"
    assert "a contact: its time and radius checked on a finer grid" in refinement.lines[0]
    run, calls = _stub(base, lambda cells: 20, status="contact", t_end=lambda cells: 1.0 + 20.0 / cells**2)
    result, refinement = ehl_jax.refine_grid(run, ehl_jax.GridConfig(n_cells=32), max_cells=48)
    assert calls == [32, 48] and result.status == "under_resolved" and not result.ok
    said = result.message
    assert f"t_end {1 + 20 / 32**2:.6g} on 32 cells, {1 + 20 / 48**2:.6g} on 48" in said, said


def test_a_resolved_run_is_run_once_and_equals_the_plain_run():
    """n = 2, St = 100 on 32 cells rebounds with 18 cells in its neck: one run, the plain run's."""
    grid = ehl_jax.GridConfig(n_cells=32)
    result, refinement = ehl_jax.simulate_refined(2.0, 100.0, grid=grid)
    plain = ehl_jax.simulate_dimensionless(2.0, 100.0, grid=grid)
    assert refinement.cells == (32,) and refinement.resolved and result.status == "rebound"
    assert result.t_end == plain.t_end and result.bubble_volume == plain.bubble_volume
    with pytest.raises(ValueError, match="stokes"):
        ehl_jax.simulate_refined(2.0, None)


@pytest.mark.slow
def test_an_under_resolved_run_ends_on_a_finer_grid_with_a_resolved_neck():
    """n = 2, St = 1000 from 32 cells (a neck of 9): about 35 s on the shared 2-core machine (two
    grids compiled). It ends on 56 cells with 15 in the neck, the plain 56-cell run's numbers."""
    result, refinement = ehl_jax.simulate_refined(2.0, 1000.0, grid=ehl_jax.GridConfig(n_cells=32))
    assert refinement.cells[0] == 32 and len(refinement.cells) >= 2 and refinement.resolved
    assert result.ok and result.neck_cells >= NECK_CELLS_MIN and len(result.r) == refinement.cells[-1]
    plain = ehl_jax.simulate_dimensionless(2.0, 1000.0, grid=ehl_jax.GridConfig(n_cells=refinement.cells[-1]))
    assert result.t_end == plain.t_end and result.h_min == plain.h_min


def test_cli_cap_exits_1_with_ok_false_and_no_refine_keeps_one_run(tmp_path, capsys):
    """n = 2, St = 1e5 from 32 cells with --max-grid 32: no finer grid allowed, the neck of one
    cell stays: status under_resolved, ok false, exit 1; --no-refine: one run, exit 0, warned."""
    argv = ["simulate", "--stokes", "1e5", "--grid", "32", "--no-cache"]
    assert main([*argv, "--max-grid", "32", "--out", str(tmp_path / "cap")]) == 1
    err = capsys.readouterr().err
    assert "the refinement stopped at --max-grid" in err
    data = json.loads((tmp_path / "cap" / "result.json").read_text())
    assert data["ok"] is False and data["status"] == "under_resolved" and data["under_resolved"] is True
    assert data["refinement"]["resolved"] is False and [t["cells"] for t in data["refinement"]["trials"]] == [
        32
    ]
    assert main([*argv, "--no-refine", "--out", str(tmp_path / "one")]) == 0
    data = json.loads((tmp_path / "one" / "result.json").read_text())
    assert data["ok"] is True and data["status"] == "contact" and data["refinement"] is None
    assert data["grid_n"] == 32 and "--grid 64 or more" in capsys.readouterr().err
    assert main([*argv, "--max-grid", "16", "--out", str(tmp_path / "bad")]) == 2


@pytest.mark.slow
def test_gradient_cli_checks_the_neck_and_the_cap_exits_1(tmp_path):
    """gradient at n = 2, St = 1e5 from 32 cells with --max-grid 32: the forward check ends
    under_resolved, the gradient is not a success (value null, ok false, exit 1); about 60 s on the
    shared 2-core machine (the gradient's compilation)."""
    argv = ["gradient", "--stokes", "1e5", "--grid", "32", "--max-grid", "32", "--no-cache"]
    assert main([*argv, "--out", str(tmp_path / "g")]) == 1
    data = json.loads((tmp_path / "g" / "gradient.json").read_text())
    assert data["ok"] is False and data["status"] == "under_resolved" and data["value"] is None
    assert data["refinement"]["resolved"] is False


@pytest.mark.slow
def test_bounce_cli_refines_the_approach(tmp_path):
    """bounce at n = 2, St = 1000 from 32 cells (a neck of 9): the approach and the bounce run on the
    refined grid, exit 0; about 90 s on the shared 2-core machine (two bounce programs compiled)."""
    assert main(["bounce", "--grid", "32", "--no-cache", "--out", str(tmp_path / "b")]) == 0
    data = json.loads((tmp_path / "b" / "result.json").read_text())
    cells = [trial["cells"] for trial in data["refinement"]["trials"]]
    assert cells[0] == 32 and len(cells) >= 2 and data["approach"]["grid_n"] == cells[-1]
    assert data["ok"] is True and data["approach"]["neck_cells"] >= NECK_CELLS_MIN
    assert data["config"]["grid"]["n_cells"] == cells[-1]
