"""The `ehl-jax gradient` command, run in-process through cli.main."""

import math
import re

import pytest
from cli_helpers import SCENE, SCENE_FLAGS, run_cli, strict_json

import ehl_jax
import ehl_jax._gradients
from ehl_jax._model.discretise import default_rim_width, dry_rim_radius
from ehl_jax.cli import main

# a tight solve, so that the central differences (step 1e-4 relative) are not swamped by
# solver noise: at rtol = atol = 1e-8 the AD/FD agreement measured 6e-6 (n) and 6e-5 (St)
FD_ARGS = ["--grid", "48", "--no-refine", "--check-fd", "--rtol", "1e-8", "--atol", "1e-8"]  # on 48 cells
REQUIRED_KEYS = {
    "objective", "value", "gradient", "status", "message", "mode", "wall_s", "config", "versions",
}  # fmt: skip


@pytest.fixture(scope="module")
def dimensionless_fd(tmp_path_factory):
    out_dir = tmp_path_factory.mktemp("gradient")
    code, stdout = run_cli(["gradient", "--n", "3", "--stokes", "1000", *FD_ARGS, "--out", str(out_dir)])
    return code, stdout, out_dir


def test_dimensionless_gradient_matches_central_differences(dimensionless_fd):
    code, stdout, out_dir = dimensionless_fd
    assert code == 0
    data = strict_json(out_dir / "gradient.json")
    assert REQUIRED_KEYS | {"fd", "rel_diff"} <= set(data)
    assert data["status"] == "rebound" and data["ok"] is True
    assert data["objective"] == "bubble_volume" and data["mode"] == "forward"
    assert data["point"] == {"n": 3.0, "stokes": 1000.0}
    assert set(data["gradient"]) == set(data["fd"]) == set(data["rel_diff"]) == {"n", "stokes"}
    assert data["value"] > 0
    # a sharper tip (larger n) traps more; a faster approach (larger St) traps less
    assert data["gradient"]["n"] > 0 and data["gradient"]["stokes"] < 0
    for name, rel in data["rel_diff"].items():
        assert rel < 1e-3, (name, data["gradient"][name], data["fd"][name])
        ad, fd = data["gradient"][name], data["fd"][name]
        assert rel == pytest.approx(abs(ad - fd) / abs(fd), rel=1e-12)
    assert data["fd_step"] == pytest.approx({"n": 3e-4, "stokes": 0.1}, rel=1e-12)
    assert data["config"]["grid"]["n_cells"] == 48
    assert data["config"]["solver"]["rtol"] == 1e-8 and data["config"]["solver"]["atol"] == 1e-8
    assert "scene" not in data["config"]
    assert data["versions"]["ehl_jax"] == ehl_jax.__version__
    assert data["wall_s"] > 0

    assert "n=3, St=1000, N=48" in stdout
    for i in range(1, 5):
        assert f"fd {i}/4:" in stdout
    assert "d/dn" in stdout and "d/dstokes" in stdout and "rel diff" in stdout
    assert "note:" not in stdout  # tight tolerances: no solver-noise note


def test_physical_gradient_on_a_pinned_grid(tmp_path):
    code, stdout = run_cli(["gradient", *SCENE_FLAGS, *FD_ARGS, "--out", str(tmp_path)])
    assert code == 0
    data = strict_json(tmp_path / "gradient.json")
    assert data["status"] == "rebound" and data["objective"] == "bubble_volume_physical"
    assert list(data["gradient"]) == ["n", "k", "approach_speed"]
    # m^3: H L^2 is ~1e-9 m^3 for this scene
    assert 0 < data["value"] < 1e-8
    # the rim clustering is pinned at the base point, so the shifted runs share its grid
    # (rebuilt from the shifted n and St, the FD in n moved by 2 %)
    stokes = float(ehl_jax.scales(ehl_jax.Scene(**SCENE)).stokes)
    assert data["stokes"] == pytest.approx(stokes, rel=1e-12)
    grid = data["config"]["grid"]
    assert grid["rim_radius"] == dry_rim_radius(2.0)
    assert grid["rim_width"] == default_rim_width(stokes)
    for name, rel in data["rel_diff"].items():
        assert rel < 1e-3, (name, data["gradient"][name], data["fd"][name])
    assert data["config"]["scene"] == pytest.approx(
        {**SCENE, "density": None, "poisson": 0.5, "body_radius": None}
    )
    assert "fd 6/6:" in stdout
    # the objective is in m^3 already: its SI value is itself, printed with its unit
    assert data["value_si"] == {"value": data["value"], "unit": "m^3"}
    assert re.search(r"value \(SI\) +\S+e-\d+ m\^3", stdout)


def test_a_physical_scene_s_objective_in_si_units():
    """A dimensionless objective of a physical scene is its value times its scale (docs/model.md
    model.md#scales, from the scene's fields here); restitution has no unit; a dimensionless run no SI."""
    from ehl_jax._names import OBJECTIVE_NAMES
    from ehl_jax.cli._gradient import OBJECTIVE_KINDS, _value_si

    assert set(OBJECTIVE_KINDS) == set(OBJECTIVE_NAMES) - {"restitution"}
    scene = ehl_jax.Scene(**SCENE)
    n, k, v0, m, e_star = SCENE["n"], SCENE["k"], SCENE["approach_speed"], SCENE["mass"], SCENE["e_star"]
    height = (m * v0**2 / (e_star * k ** (1 / n))) ** (n / (2 * n + 1))
    radius = (k * height) ** (1 / n)
    expected = {
        "h_min": (height, "m"),
        "t_end": (height / v0, "s"),
        "footprint_radius": (radius, "m"),
        "p_peak": (2 * e_star / math.pi * height / radius, "Pa"),
        "contact_area": (radius**2, "m^2"),
        "bubble_volume": (height * radius**2, "m^3"),
        "peak_velocity": (v0, "m/s"),
        "p_peak_physical": (1.0, "Pa"),
    }
    for objective, (scale, unit) in expected.items():
        si = _value_si(objective, 0.25, scene)
        assert si["value"] == pytest.approx(0.25 * scale, rel=1e-12) and si["unit"] == unit, objective
    assert _value_si("restitution", 0.9, scene) is None and _value_si("h_min", 0.1, None) is None


def test_failed_run_exits_1_and_writes_nulls(tmp_path, monkeypatch):
    def failed(objective, scene, wrt, **kwargs):
        nan = math.nan
        return ehl_jax.GradientResult(nan, {k: nan for k in wrt}, "max_steps", "max_steps reached")

    monkeypatch.setattr(ehl_jax, "value_and_grad", failed)
    code, stdout = run_cli(["gradient", "--grid", "48", "--no-refine", "--check-fd", "--out", str(tmp_path)])
    assert code == 1
    assert "finite differences skipped" in stdout
    data = strict_json(tmp_path / "gradient.json")
    assert data["status"] == "max_steps" and data["ok"] is False
    assert data["value"] is None and data["gradient"] == {"n": None, "stokes": None}
    assert data["fd"] == {} and data["rel_diff"] == {}


@pytest.mark.parametrize(
    "argv, names",
    [
        (["--objective", "nope"], ["objective", "nope"]),
        (["--wrt", "k"], ["--wrt", "k", "n, stokes"]),
        (["--wrt", "n,n"], ["--wrt"]),
        ([*SCENE_FLAGS, "--wrt", "stokes"], ["--wrt", "stokes", "approach_speed"]),
        (["--objective", "bubble_volume_physical"], ["--objective", "physical"]),
        (["--mode", "sideways"], ["--mode", "sideways"]),
        (["--n", "20"], ["n=20"]),
        (["--stokes", "1000", "--k", "0.01"], ["--stokes", "--k"]),
        (["--grid", "8"], ["--grid"]),
    ],
)
def test_bad_input_exits_2_naming_the_parameter(argv, names, tmp_path, capsys):
    out_dir = tmp_path / "out"
    assert main(["gradient", *argv, "--out", str(out_dir)]) == 2
    err = capsys.readouterr().err
    assert "error: " in err
    for name in names:
        assert name in err
    assert not out_dir.exists()
