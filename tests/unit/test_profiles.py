"""Profiles as objects: PowerLaw is the number n, TwoPower goes through the public gradient,
TabulatedProfile reproduces the power law it samples, and bad tables are refused with the row."""

import math

import diffrax
import jax.numpy as jnp
import numpy as np
import pytest
from cli_helpers import run_cli

import ehl_jax

R = 7.1e-3
MATERIAL = dict(approach_speed=0.05, mass=1.7e-3, e_star=1.4e6, viscosity=1.81e-5)
GRID = ehl_jax.GridConfig(n_cells=64)


def _physical(run, name):
    unit = {"t_end": run.scales.time, "h_min": run.scales.height}.get(name, 1.0)
    return getattr(run, name) * float(unit)


def test_power_law_object_equals_exponent_to_round_off():
    grid = ehl_jax.GridConfig(n_cells=48)
    a = ehl_jax.simulate_dimensionless(ehl_jax.PowerLaw(3.0), 1000.0, grid=grid)
    b = ehl_jax.simulate_dimensionless(3.0, 1000.0, grid=grid)
    assert a.status == b.status == "rebound"
    for name in ("t_end", "bubble_volume", "h_min", "p_max", "energy_error"):
        assert getattr(a, name) == getattr(b, name), name
    np.testing.assert_array_equal(a.h, b.h)


def test_scene_holds_a_profile():
    by_numbers = ehl_jax.Scene(n=2.0, k=R, **MATERIAL)
    by_profile = ehl_jax.Scene(ehl_jax.PowerLaw(2.0, R), **MATERIAL)
    assert (float(by_profile.n), float(by_profile.k)) == (2.0, R)
    assert float(ehl_jax.scales(by_numbers).stokes) == float(ehl_jax.scales(by_profile).stokes)
    with pytest.raises(ValueError, match="not both"):
        ehl_jax.Scene(ehl_jax.PowerLaw(2.0, R), n=2.0, k=R, **MATERIAL)
    with pytest.raises(ValueError, match="profile="):
        ehl_jax.Scene("sphere", **MATERIAL)


def test_tabulated_paraboloid_matches_power_law():
    """A table of r^2 / (2R) samples the power law itself: only the PCHIP error (~1e-10 of
    z at 4000 samples) separates them; measured 7e-8 (volume), 1e-7 (h_min) relative."""
    r = np.linspace(0.0, 0.9 * R, 4000)
    ref = ehl_jax.simulate(ehl_jax.Scene(ehl_jax.PowerLaw(2.0, R), **MATERIAL), grid=GRID)
    table = ehl_jax.TabulatedProfile(r, r**2 / (2 * R))
    assert table.reference_law == pytest.approx((2.0, R), rel=1e-6)
    run = ehl_jax.simulate(ehl_jax.Scene(table, **MATERIAL), grid=GRID)
    for name in ("bubble_volume_physical", "t_end", "h_min"):
        assert _physical(run, name) == pytest.approx(_physical(ref, name), rel=1e-6), name


def test_tabulated_sphere_matches_power_law_two_with_k_R():
    """A sphere differs from r^2/(2R) by r^4/(8R^3): over the film domain 6L = 0.09 R (V0 =
    0.5 mm/s) that is 2e-3 of z at the rim of the domain; its fitted reference (n = 2.0065)
    also moves the grid. Measured differences: 9e-4 (volume), 3e-4 (t_end), 2e-4 (h_min)."""
    mat = {**MATERIAL, "approach_speed": 5e-4}
    r = np.linspace(0.0, 0.9 * R, 4000)
    ref = ehl_jax.simulate(ehl_jax.Scene(ehl_jax.PowerLaw(2.0, R), **mat), grid=GRID)
    run = ehl_jax.simulate(
        ehl_jax.Scene(ehl_jax.TabulatedProfile(r, R - np.sqrt(R**2 - r**2)), **mat), grid=GRID
    )
    assert run.status == ref.status == "rebound"
    for name in ("bubble_volume_physical", "t_end", "h_min"):
        assert _physical(run, name) == pytest.approx(_physical(ref, name), rel=2e-3), name


@pytest.mark.parametrize(
    "r, z, message",
    [
        ([0, 1, 2], [0, 1, 4], "3 samples"),
        ([0, 1, 3, 2], [0, 1, 4, 9], "sample 3: r = 2.0 after 3.0"),
        ([0, 1, 2, 3], [0, 1, 0.5, 9], "sample 2: z = 0.5 after 1.0; the profile must rise"),
        ([0, 1, 2, 3], [0, 1, math.nan, 9], "sample 2: z = nan"),
        ([0, 1, 2, 3], [0, -1, 4, 9], "sample 1: z = -1.0 is negative"),
        ([0.5, 1, 2, 3], [0, 1, 4, 9], "start at the apex"),
    ],
)
def test_bad_tables_name_the_sample(r, z, message):
    with pytest.raises(ValueError, match=message.replace("(", r"\(")):
        ehl_jax.TabulatedProfile(np.asarray(r, float), np.asarray(z, float))


def test_table_ending_inside_the_contact_is_refused():
    r = np.linspace(0.0, 1e-5, 50)  # 10 um: far inside the ~100 um dry contact
    scene = ehl_jax.Scene(ehl_jax.TabulatedProfile(r, r**2 / (2 * R)), **MATERIAL)
    with pytest.raises(ValueError, match="inside the contact"):
        ehl_jax.simulate(scene, grid=GRID)


@pytest.mark.slow  # 38 s on one core; the family gradient runs in the default suite (test_optimize_family.py)
def test_two_power_profile_through_the_public_gradient():
    """TwoPower is differentiated by value_and_grad like any profile; forward and reverse
    mode agree (the same derivative, two ways)."""
    scene = ehl_jax.Scene(ehl_jax.TwoPower(1.8, 2.5, 0.3, R), **MATERIAL)
    grid = ehl_jax.GridConfig(n_cells=48)
    forward = ehl_jax.value_and_grad(
        "bubble_volume_physical", scene, ("n1", "s", "approach_speed"), grid=grid
    )
    reverse = ehl_jax.value_and_grad(
        "bubble_volume_physical",
        scene,
        ("n1", "s", "approach_speed"),
        grid=grid,
        config=ehl_jax.SolverConfig(adjoint=diffrax.RecursiveCheckpointAdjoint()),
    )
    assert forward.ok and list(forward.gradient) == ["n1", "s", "approach_speed"]
    for name in forward.gradient:
        assert reverse.gradient[name] == pytest.approx(forward.gradient[name], rel=1e-7), name
    with pytest.raises(ValueError, match="wrt='n'.*n1"):
        ehl_jax.value_and_grad("bubble_volume_physical", scene, ("n",), grid=grid)


def test_check_gradient_matches_fd_on_a_pinned_grid():
    """The one gradient check (AD against central differences, h = 1e-4 |x|) at tight tolerance."""
    config = ehl_jax.SolverConfig(rtol=1e-8, atol=1e-8, adjoint=diffrax.ForwardMode())
    scene = ehl_jax.DimensionlessScene(ehl_jax.PowerLaw(2.0), jnp.asarray(1000.0))
    check = ehl_jax.check_gradient(
        "t_end", scene, ("n", "stokes"), config=config, grid=ehl_jax.GridConfig(n_cells=32)
    )
    assert check.result.ok and set(check.fd) == {"n", "stokes"}
    assert check.steps["n"] == pytest.approx(2e-4) and check.steps["stokes"] == pytest.approx(0.1)
    assert check.max_rel_diff < 1e-4


def _sphere_csv(path, rows=None):
    r = np.linspace(0.0, 0.9 * R, 400)
    z = R - np.sqrt(R**2 - r**2)
    lines = ["r_m,z_m"] + [f"{a:.17g},{b:.17g}" for a, b in zip(r, z)]
    for index, text in (rows or {}).items():
        lines[index] = text
    path.write_text("\n".join(lines) + "\n")
    return path


# one 48-cell run (--no-refine: this St ~ 5000 neck is under-resolved there, the default would refine)
FLAGS = [
    "--V",
    "0.05",
    "--mass",
    "1.7e-3",
    "--e-star",
    "1.4e6",
    "--eta",
    "1.81e-5",
    "--grid",
    "48",
    "--no-refine",
]


def test_cli_simulates_a_profile_file(tmp_path):
    csv = _sphere_csv(tmp_path / "sphere.csv")
    code, stdout = run_cli(["simulate", "--profile", str(csv), *FLAGS, "--out", str(tmp_path / "run")])
    assert code == 0, stdout
    assert (tmp_path / "run" / "result.json").exists()


@pytest.mark.parametrize(
    "rows, message",
    [
        ({5: "0.001,nan"}, "row 6: z = nan"),
        ({5: "1e-9,1e-9"}, "row 6: r = 1e-09 after"),
        ({5: "abc,1"}, "row 6"),
        ({5: "0.001"}, "row 6: 1 columns"),
    ],
)
def test_cli_refuses_a_bad_profile_file_with_its_row(tmp_path, capsys, rows, message):
    csv = _sphere_csv(tmp_path / "bad.csv", rows)
    out = tmp_path / "run"
    code, _ = run_cli(["simulate", "--profile", str(csv), *FLAGS, "--out", str(out)])
    err = capsys.readouterr().err
    assert code == 2
    assert str(csv) in err and message in err
    assert not out.exists()


def test_cli_profile_excludes_the_power_law_flags(tmp_path, capsys):
    csv = _sphere_csv(tmp_path / "sphere.csv")
    code, _ = run_cli(
        ["simulate", "--profile", str(csv), "--k", "1e-2", *FLAGS, "--out", str(tmp_path / "r")]
    )
    assert code == 2 and "--profile and --k" in capsys.readouterr().err


def test_named_objective_is_one_object_so_the_gradient_compiles_once():
    """The jitted gradient takes the objective as a static argument: a name must map to the same
    function object on every call, or each call would recompile (measured: 10 s a call at 32 cells)."""
    from ehl_jax._objectives import objective_function

    assert objective_function("t_end") is objective_function("t_end")
