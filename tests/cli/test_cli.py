"""The `ehl-jax simulate` command, run in-process through cli.main, and ehl_jax.io."""

import math

import equinox as eqx
import numpy as np
import pytest
from cli_helpers import SCENE, SCENE_FLAGS, run_cli, strict_json

import ehl_jax
from ehl_jax._units import APPROACH_SI, MICRO
from ehl_jax.cli import main
from ehl_jax.io import result_to_dict, write_result
from ehl_jax.io._plots import summary_figure

GRID = ["--grid", "48", "--no-refine"]  # the files of one 48-cell run (the neck there is near 12 cells)
REQUIRED_KEYS = {
    "status", "message", "n", "stokes", "t_end", "t_end_shifted", "bubble_volume", "dimple_depth",
    "h_center", "h_min", "r_rim", "p_max", "r_p_max", "u_center", "energy_error", "steps_accepted",
    "steps_rejected", "wall_s", "grid_n", "config", "versions",
}  # fmt: skip


@pytest.fixture(scope="module")
def dimensionless_run(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("simulate")
    code, stdout = run_cli(["simulate", "--n", "2", "--stokes", "1000", *GRID, "--out", str(out_dir)])
    return code, stdout, out_dir


def test_simulate_writes_result_files(dimensionless_run):
    code, stdout, out_dir = dimensionless_run
    assert code == 0
    for name in ("result.json", "result.npz", "summary.png"):
        assert (out_dir / name).stat().st_size > 0
    assert (out_dir / "summary.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "compiling and running n=2, St=1000, N=48" in stdout
    assert "rebound" in stdout and "bubble_volume" in stdout

    data = strict_json(out_dir / "result.json")
    assert REQUIRED_KEYS <= set(data)
    assert data["status"] == "rebound" and data["ok"] is True
    assert data["n"] == 2.0 and data["stokes"] == 1000.0
    assert data["bubble_volume"] > 0 and data["dimple_depth"] > 0
    assert 0 < data["h_min"] < data["h_center"]
    assert data["t_end_shifted"] == pytest.approx(data["t_end"] - 1.0)
    assert data["energy_error"] < 1e-2
    assert data["steps_accepted"] > 0 and data["wall_s"] > 0
    assert data["grid_n"] == 48
    grid, solver = data["config"]["grid"], data["config"]["solver"]
    assert grid["n_cells"] == 48 and grid["clustered"] is True and grid["r_out"] == 6.0
    assert solver["solver"] == "Rodas4" and solver["rtol"] == 1e-6 and solver["atol"] == 1e-6  # the default
    assert "scene" not in data["config"]
    assert set(data["versions"]) == {"ehl_jax", "jax", "jaxlib", "diffrax", "equinox", "numpy", "python"}
    assert data["versions"]["ehl_jax"] == ehl_jax.__version__

    with np.load(out_dir / "result.npz") as arrays:
        for name in ("r", "h", "p", "u"):
            assert arrays[name].shape == (48,)
        times = arrays["times"]
        assert times.ndim == 1 and times.size > 5 and times[-1] <= data["t_end"]
        series = ("position", "velocity", "force", "u_center", "h_center", "h_min")
        series += ("kinetic", "elastic", "dissipated")
        for name in series:
            assert arrays[name].shape == times.shape
        assert arrays["pressure"].shape == arrays["gap"].shape == (times.size, 48)
        assert float(arrays["h"].min()) == pytest.approx(data["h_min"])


def test_default_stokes_uniform_grid_and_solver_options(tmp_path):
    argv = ["simulate", *GRID, "--uniform", "--rtol", "1e-4", "--atol", "1e-6", "--out", str(tmp_path)]
    code, _ = run_cli(argv)
    data = strict_json(tmp_path / "result.json")
    # 48 uniform cells under-resolve the neck at St = 1000: the gap may close (status contact)
    assert code == 0 and data["ok"] is True and data["status"] in ("rebound", "contact")
    assert data["n"] == 2.0 and data["stokes"] == 1000.0
    assert data["config"]["grid"]["clustered"] is False
    assert data["config"]["solver"]["rtol"] == 1e-4 and data["config"]["solver"]["atol"] == 1e-6


@pytest.fixture(scope="module")
def physical_run(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("physical")
    code, stdout = run_cli(["simulate", *SCENE_FLAGS, *GRID, "--out", str(out_dir)])
    return code, stdout, out_dir


@pytest.fixture(scope="module")
def physical(physical_run):
    """The command's run through the API (after the command: the same compiled solve, no compile)."""
    return ehl_jax.simulate(ehl_jax.Scene(**SCENE), grid=ehl_jax.GridConfig(n_cells=48))


@pytest.fixture(scope="module")
def dimensionless(dimensionless_run):
    return ehl_jax.simulate_dimensionless(2.0, 1000.0, grid=ehl_jax.GridConfig(n_cells=48))


def independent_units(n, k, approach_speed, mass, e_star, viscosity):
    """One dimensionless unit of each kind in SI, from the scene by docs/model.md#scales."""
    height = (mass * approach_speed**2 / (e_star * k ** (1 / n))) ** (n / (2 * n + 1))
    radius = (k * height) ** (1 / n)
    return dict(
        height=height,
        radius=radius,
        pressure=2 * e_star / math.pi * height / radius,
        time=height / approach_speed,
        volume=height * radius**2,
    )


def test_physical_scene(physical_run, physical):
    scales = ehl_jax.scales(ehl_jax.Scene(**SCENE))
    stokes = float(scales.stokes)
    assert 900 < stokes < 1200
    code, stdout, tmp_path = physical_run
    assert code == 0
    assert "bubble [m^3]" in stdout and "H [m]" in stdout
    # SI with prefixed units, the dimensionless value beside (H = 1.1 mm, L = 3.3 mm, P = 211 kPa)
    rows = {line.split()[0]: line.split(None, 1)[1] for line in stdout.splitlines() if line.startswith("  ")}
    si = physical.si()
    assert rows["h_min"] == f"{si.h_min_m * 1e6:.4g} {MICRO}m  ({physical.h_min:.6g} H)"
    assert rows["r_rim"] == f"{si.r_rim_m * 1e3:.4g} mm  ({physical.r_rim:.6g} L)"
    assert rows["p_max"] == f"{si.p_max_pa / 1e3:.4g} kPa  ({physical.p_max:.6g} P)"
    assert rows["t_end"] == f"{si.t_end_s * 1e3:.4g} ms  ({physical.t_end:.6g} T)"
    assert rows["bubble_volume"].endswith("m^3  (" + f"{physical.bubble_volume:.6g} H L^2)")
    assert f"{MICRO}m" in rows["dimple_depth"] and "mm" in rows["contact"]
    data = strict_json(tmp_path / "result.json")
    # result.json's si block is the result's SI view: each value its dimensionless one times its scale
    assert data["si"] == physical.si().as_dict()
    units = independent_units(**SCENE)
    for name, (source, kind) in APPROACH_SI.items():
        value = data[source] if source in data else getattr(physical.observables, source)
        assert data["si"][name] == pytest.approx(value * units[kind], rel=1e-12), name
        assert data["si_units"][name] == {"volume": "m^3", "pressure": "Pa", "time": "s"}.get(kind, "m")
    assert data["status"] == "rebound" and data["bubble_volume"] > 0
    assert data["stokes"] == pytest.approx(stokes, rel=1e-12)
    assert data["scales"]["height"] == pytest.approx(float(scales.height), rel=1e-12)
    physical = data["bubble_volume"] * float(scales.volume)
    assert data["bubble_volume_physical"] == pytest.approx(physical, rel=1e-12)
    assert data["config"]["scene"] == pytest.approx(
        {**SCENE, "density": None, "poisson": 0.5, "body_radius": None}
    )


def test_si_view_agrees_with_the_physical_fields_and_a_dimensionless_run_has_none(physical, dimensionless):
    si = physical.si()
    assert si.bubble_volume_m3 == physical.bubble_volume_physical
    assert si.contact_radius_m == pytest.approx(physical.observables.footprint_radius_physical, rel=1e-12)
    assert si.p_peak_pa == pytest.approx(physical.observables.p_peak_physical, rel=1e-12)
    assert si.r_seal_m == pytest.approx(physical.observables.r_seal_physical, rel=1e-12)
    assert dimensionless.si() is None
    assert "si" not in result_to_dict(dimensionless) and "si_units" not in result_to_dict(dimensionless)


def test_simulate_prints_a_dimensionless_run_as_before(dimensionless_run):
    _, stdout, _ = dimensionless_run
    rows = {line.split()[0]: line.split(None, 1)[1] for line in stdout.splitlines() if line.startswith("  ")}
    assert " " not in rows["h_min"] and "contact" not in rows and MICRO not in stdout


def _labels(fig):
    ax_h, ax_p = fig.axes[:2]
    inset = ax_h.child_axes[0]
    return (
        ax_h.get_xlabel(),
        ax_h.get_ylabel(),
        ax_p.get_xlabel(),
        ax_p.get_ylabel(),
        inset.get_xlabel(),
        inset.get_ylabel(),
        inset.get_title(),
    )


def test_summary_figure_is_drawn_in_si_for_a_physical_run(physical, dimensionless):
    # the gap over 2 L = 6.6 mm (h up to ~1.5 mm), the tip's gap in um, the pressure in kPa
    r, h, r_p, p, r_tip, h_tip, title = _labels(summary_figure(physical))
    assert (r, h, r_p, p) == ("r [mm]", "h [mm]", "r [mm]", "p [kPa]")
    assert (r_tip, h_tip) == ("r [mm]", f"h [{MICRO}m]")
    assert f"{MICRO}m" in title and "mm" in title
    # the data are in those units: the end pressure peaks at p_max in kPa
    ax_p = summary_figure(physical).axes[1]
    peak = max(max(line.get_ydata()) for line in ax_p.get_lines() if line.get_linestyle() == "-")
    assert peak == pytest.approx(physical.si().p_max_pa / 1e3, rel=1e-12)
    # a dimensionless run is drawn as before
    assert _labels(summary_figure(dimensionless))[:6] == ("r", "h", "r", "p", "", "")


def test_non_finite_values_are_written_as_null(tmp_path):
    result = ehl_jax.simulate_dimensionless(2, 1000, grid=ehl_jax.GridConfig(n_cells=48))
    result = eqx.tree_at(lambda r: r.bubble_volume, result, math.nan)
    assert result_to_dict(result, extra=math.inf)["bubble_volume"] is None
    json_path, _ = write_result(result, tmp_path / "nan", wall_s=math.nan)
    data = strict_json(json_path)
    assert data["bubble_volume"] is None and data["wall_s"] is None
    assert data["dimple_depth"] > 0


@pytest.mark.parametrize(
    "argv, names",
    [
        (["--n", "20"], ["n=20"]),
        (["--stokes", "-1"], ["stokes"]),
        (["--solver", "nope"], ["--solver", "nope"]),
        (["--stokes", "1000", "--k", "0.01"], ["--stokes", "--k"]),
        (["--k", "0.01", "--V", "2"], ["--mass", "--e-star", "--eta"]),
        ([*SCENE_FLAGS[:3], "-0.01", *SCENE_FLAGS[4:]], ["k=-0.01"]),
        (["--grid", "8"], ["--grid"]),
        (["--rtol", "0"], ["rtol"]),
    ],
)
def test_bad_input_exits_2_naming_the_parameter(argv, names, tmp_path, capsys):
    out_dir = tmp_path / "out"
    assert main(["simulate", *argv, "--out", str(out_dir)]) == 2
    err = capsys.readouterr().err
    assert "error: " in err
    for name in names:
        assert name in err
    assert not out_dir.exists()


def test_no_command_is_a_usage_error(capsys):
    assert main([]) == 2
    assert "COMMAND" in capsys.readouterr().err
