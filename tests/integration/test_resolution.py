"""ehl_jax._resolution: the automatic grid meets its accuracy at lower cost, and the dry
shortcut answers only where the film changes the rebound time by less than asked."""

import json

import numpy as np
import pytest

import ehl_jax
from ehl_jax import dry_contact
from ehl_jax._resolution import (
    DryImpact,
    auto_resolution,
    dry_impact,
    film_effect_on_rebound_time,
    resolve,
    uses_dry_shortcut,
)


def test_rules_grow_with_stokes_and_accuracy():
    cells = [auto_resolution(2.0, st, 0.01)[0].n_cells for st in (100.0, 1000.0, 1e4)]
    assert cells[0] < cells[1] < cells[2] and all(c % 8 == 0 for c in cells)
    coarse, fine = auto_resolution(2.0, 1000.0, 0.05), auto_resolution(2.0, 1000.0, 0.001)
    assert coarse[0].n_cells < fine[0].n_cells and coarse[1].rtol >= fine[1].rtol
    assert 1e-7 <= fine[1].rtol <= coarse[1].rtol <= 1e-6  # the clip: Rodas4's safe range
    for bad in (0.0, 1.5, float("nan")):
        with pytest.raises(ValueError, match="accuracy"):
            auto_resolution(2.0, 1000.0, bad)


def test_auto_grid_meets_one_percent_on_the_parabola(default_runs):
    reference = default_runs[2]  # 200 cells, 0.015 % from the converged value
    grid, config = auto_resolution(2.0, 1000.0, 0.01)
    assert grid.n_cells < 200
    run = ehl_jax.simulate_dimensionless(2.0, 1000.0, grid=grid, config=config)
    assert run.bubble_volume == pytest.approx(reference.bubble_volume, rel=0.01)


def test_dry_shortcut_matches_dry_contact_and_the_film_bound(default_runs):
    answer = resolve(2.0, 1000.0, accuracy=0.01, quantities=("t_end",))
    assert isinstance(answer, DryImpact) and answer.status == "dry_shortcut"
    assert answer.t_end == pytest.approx(1.0 + float(dry_contact.time_to_max_compression(2.0)), rel=1e-12)
    assert answer.u_center == pytest.approx(0.9745, abs=1e-4)
    # the film really changes t_end by less than the stated bound (measured 2.7e-3 at St = 1000)
    film = default_runs[2].t_end
    assert abs(film / answer.t_end - 1.0) < film_effect_on_rebound_time(1000.0)
    # the bubble always needs the film; so do a tighter accuracy, u(0) of a blunt tip, low St
    assert not uses_dry_shortcut(2.0, 1e5, 0.05, ("bubble_volume",))
    assert not uses_dry_shortcut(2.0, 1000.0, 1e-3, ("t_end",))
    assert not uses_dry_shortcut(6.0, 1e5, 0.05, ("u_center",))
    assert not uses_dry_shortcut(2.0, 10.0, 0.5, ("t_end",))
    with pytest.raises(ValueError, match="quantities"):
        uses_dry_shortcut(2.0, 1000.0, 0.01, ("pressure",))
    assert dry_impact(3.0, 1e4).max_force == pytest.approx(
        float(dry_contact.force(dry_contact.delta_max(3.0), 3.0))
    )


def test_neck_cells_counts_the_cells_below_twice_the_minimum_gap():
    from ehl_jax._results import neck_cells

    assert neck_cells(np.array([3.0, 1.0, 1.5, 2.0, 2.5])) == 3  # 1, 1.5 and 2 are <= 2 * 1
    assert neck_cells(np.full(7, 0.4)) == 7


def test_an_under_resolved_neck_is_flagged_and_a_resolved_one_is_not():
    """n = 2, St = 1e5 on 32 cells ends in contact with its neck in one cell (on 400 cells the same
    scene rebounds, benchmarks/studies/neck_resolution.py): flagged. St = 100 on 32 cells is resolved
    (its neck is wide at low St)."""
    coarse = ehl_jax.simulate_dimensionless(2.0, 1e5, grid=ehl_jax.GridConfig(n_cells=32))
    assert coarse.under_resolved and coarse.neck_cells < 3
    assert "not resolved" in coarse.resolution_message
    fine = ehl_jax.simulate_dimensionless(2.0, 100.0, grid=ehl_jax.GridConfig(n_cells=32))
    assert fine.status == "rebound" and not fine.under_resolved and fine.resolution_message == ""
    assert fine.neck_cells == int(np.sum(fine.h <= 2 * fine.h.min()))


def test_cli_warns_of_an_under_resolved_run_and_of_a_grid_below_the_accuracy(tmp_path, capsys):
    from ehl_jax.cli import main

    assert (
        main(
            [
                "simulate",
                "--n",
                "2",
                "--stokes",
                "1e5",
                "--grid",
                "32",
                "--accuracy",
                "0.01",
                "--no-refine",  # one run, warned (the default refines it: test_refinement.py)
                "--no-cache",
                "--out",
                str(tmp_path / "a"),
            ]
        )
        == 0
    )
    err = capsys.readouterr().err
    assert "warning: --grid 32 is coarser than --accuracy 0.01 asks" in err and "cells (docs/model.md" in err
    assert "warning: the neck (h < 2 h_min) spans" in err and "--grid 64 or more" in err
    data = json.loads((tmp_path / "a" / "result.json").read_text())
    assert data["under_resolved"] is True and data["neck_cells"] < 3
