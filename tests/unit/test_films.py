"""Film models (docs/model.md#films): the gas film's limits, the slip-corrected squeeze drag
of a rigid paraboloid, the energy balance with the film's stored energy, the cavitating film's
limit and its bounded suction, and bad input."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest
from references import slip_squeeze_force

import ehl_jax
from ehl_jax import CavitatingFilm, GasFilm, GridConfig, IncompressibleFilm
from ehl_jax._operators.films import cavitating_film, checked_film, gas_film
from ehl_jax._operators.reynolds import face_conductance, face_gaps, face_pressure_jumps, flux_divergence

# the grid of test_bounce and test_profiles: the incompressible approach and bounce compile once per session
GRID = GridConfig(n_cells=64)


def approach(film=None, stokes=1000.0, **kwargs):
    return ehl_jax.simulate_dimensionless(2.0, stokes, grid=GRID, film=film, **kwargs)


@pytest.fixture(scope="module")
def incompressible():
    return approach()


def _relative(a, b):
    return abs(a / b - 1.0)


def test_explicit_incompressible_film_is_the_default(incompressible):
    explicit = approach(IncompressibleFilm())
    assert np.array_equal(explicit.h, incompressible.h) and explicit.t_end == incompressible.t_end
    assert explicit.film_model == {"name": "incompressible"} == incompressible.film_model


def test_gas_film_tends_to_the_incompressible_film(incompressible):
    # the gas film differs from the incompressible one by its density rho = 1 + p / Pi: every change
    # is O(p_max / Pi) with p_max = O(1) (measured 8.0e-7 on the bubble volume at Pi = 1e6, 48 cells),
    # well above the round-off of the identical step sequence
    # and falls linearly in 1 / Pi
    changes = {}
    for ambient in (1e5, 1e6):
        gas = approach(GasFilm(ambient=ambient, mean_free_path=0.0))
        assert gas.status == incompressible.status == "rebound"
        changes[ambient] = [
            _relative(getattr(gas, name), getattr(incompressible, name))
            for name in ("bubble_volume", "h_min", "t_end")
        ]
    assert max(changes[1e6]) < 2e-6
    assert changes[1e5][0] / changes[1e6][0] == pytest.approx(10.0, rel=0.05)


@pytest.fixture(scope="module")
def small_model():
    return ehl_jax.discretise(GridConfig(n_cells=32), 2.0, 1000.0)


def _state(model, suction=0.0):
    """A state with a pressure of both signs (u = G p): p = sin(3 r) e^(-r) - suction."""
    r = model.grid.centres
    p = jnp.sin(3.0 * r) * jnp.exp(-r) - suction
    return jnp.concatenate([model.kernel.matrix @ p, jnp.array([0.05, -0.7, 0.1])])


@jax.jit
def _field(film, model, y):
    forcing = ehl_jax.profile_forcing(model, ehl_jax.PowerLaw(2.0), 1000.0, film=film)
    return ehl_jax.vector_field(0.0, y, (forcing, model))


def test_zero_mean_free_path_is_no_slip(small_model):
    # the slip term 6 ell / h vanishes identically at ell = 0: the vector fields agree bit for bit
    y = _state(small_model)
    no_slip = _field(GasFilm(3.0, 0.0, "none"), small_model, y)
    assert np.array_equal(_field(GasFilm(3.0, 0.0, "first-order"), small_model, y), no_slip)
    assert not np.allclose(_field(GasFilm(3.0, 0.01, "first-order"), small_model, y), no_slip)


@pytest.mark.parametrize("film", [GasFilm(0.8, 0.03), CavitatingFilm(-0.3, 0.05)], ids=["gas", "cavitating"])
def test_film_power_identity(small_model, film):
    # p dh/dt = mu d(rho h)/dt - d(h phi)/dt cell by cell (docs/model.md#films), so the power
    # of the film on the solid, 4 sum w p dh/dt, is -(dE_film/dt + dW/dt) to round-off: a check of
    # the dense mass-balance solve, the enthalpy and the stored energy at once
    y = _state(small_model, suction=0.5)
    p = small_model.kernel.inverse @ y[:-3]
    assert float(jnp.min(p)) < -0.6  # cavitated cells (p < p_c) and a gas at p_a = 0.2 p_atm
    dy = _field(film, small_model, y)
    forcing = ehl_jax.profile_forcing(small_model, ehl_jax.PowerLaw(2.0), 1000.0, film=film)

    def energy(z):
        return ehl_jax._model.dynamics.film_energy(
            ehl_jax._model.dynamics.split_state(z), forcing, small_model
        )

    _, stored_rate = jax.jvp(energy, (y,), (dy,))
    power = 4.0 * jnp.sum(small_model.grid.weights * p * (dy[:-3] + y[-2]))
    assert float(dy[-1]) > 0 and float(stored_rate) != 0.0
    assert float(power + stored_rate + dy[-1]) == pytest.approx(0.0, abs=1e-10 * float(dy[-1]))


@jax.jit
def _squeeze_solve(grid, gap, r_out, mean_free_path, stokes, velocity):
    n_cells = grid.size
    h = gap + grid.centres**2 / 2
    h_out = gap + r_out**2 / 2
    mobility = GasFilm(1.0, mean_free_path).mobility(jnp.ones(n_cells), face_gaps(h, h_out))
    conductance = face_conductance(grid, h, h_out) * mobility
    operator = jax.jacfwd(lambda p: flux_divergence(grid, stokes, conductance, face_pressure_jumps(p)))(
        jnp.zeros(n_cells)
    )
    p = jnp.linalg.solve(operator, jnp.full(n_cells, velocity))
    return 4.0 * jnp.sum(grid.weights * p)


def _squeeze_force(n_cells, gap, r_out, mean_free_path, stokes, velocity):
    """F = 4 sum w p of the finite-volume operator with the slip mobility at a prescribed rigid
    gap h = D + r^2 / 2 moving uniformly (dh/dt = V), rho = 1: the incompressible film with slip."""
    args = [jnp.asarray(x, dtype=jnp.float64) for x in (gap, r_out, mean_free_path, stokes, velocity)]
    return float(_squeeze_solve(ehl_jax.uniform_grid(n_cells, r_out), *args))


@pytest.mark.parametrize("mean_free_path", [0.01, 0.05])
def test_slip_squeeze_drag_of_a_rigid_paraboloid(mean_free_path):
    gap, r_out, stokes, velocity = 0.05, 3.0, 100.0, -1.0
    exact = slip_squeeze_force(gap, r_out, mean_free_path, stokes, velocity)
    no_slip = slip_squeeze_force(gap, r_out, 0.0, stokes, velocity)
    assert exact < 0.75 * no_slip  # slip matters here (Kn = ell / D = 0.2 and 1 on the axis)
    errors = [_squeeze_force(n, gap, r_out, mean_free_path, stokes, velocity) / exact - 1 for n in (64, 128)]
    # second order (measured ratios 3.98-3.99 from 64 to 512 cells): the Richardson extrapolation
    # of the two grids meets the closed form to the next order (measured 1e-5, 5e-6)
    assert abs(errors[0]) < 6e-3 and errors[0] / errors[1] == pytest.approx(4.0, rel=0.05)
    assert abs((4 * errors[1] - errors[0]) / 3) < 3e-5


def test_gas_film_energy_balance():
    # a strongly compressed gas film (Pi = p_atm / P = 1) with slip: K + E_el + E_film + W = 1/2,
    # to the kernel's and the time stepping's discretisation error, as the incompressible film
    # (measured at St = 100: 4.1e-5 against 3.6e-5 at 64 cells, 1.6e-4 against 1.4e-4 at 32)
    result = approach(GasFilm(ambient=1.0, mean_free_path=0.02), stokes=100.0)
    assert result.status == "rebound"
    assert result.energy_error < 1e-4
    stored = np.max(result.series.film_energy)
    assert stored > 1e-3  # the compression work is not negligible: without it the balance fails
    s = result.series
    without = np.max(np.abs(s.kinetic + s.elastic + s.dissipated - 0.5)) / 0.5
    assert without > 10 * result.energy_error
    assert result.film_model == {"name": "gas", "ambient": 1.0, "mean_free_path": 0.02, "slip": "first-order"}


@pytest.fixture(scope="module")
def incompressible_bounce():
    # test_bounce compiles this grid's incompressible bounce; the cavitating one costs about 40 s
    # to compile on a loaded 2-core machine, hence the slow mark of the two bounce tests
    return approach(stokes=300.0, until="separation")


@pytest.mark.slow
def test_cavitation_far_below_the_suction_is_the_intact_film(incompressible_bounce):
    far = approach(CavitatingFilm(cavitation_pressure=-100.0), stokes=300.0, until="separation")
    a, b = incompressible_bounce.bounce, far.bounce
    assert a.status == b.status == "separated"
    # the pressure never reaches p_c: the vector field takes the incompressible path (not bit for bit:
    # XLA compiles it inside another program; measured 8e-13 on e, 1e-13 on the gap)
    assert b.restitution == pytest.approx(a.restitution, rel=1e-10)
    # the lowest pressure is sampled on the accepted steps only, and those move with round-off: the two
    # runs' step times agree to 1e-14 up to rebound onset, then the bounce's step controller carries the
    # difference to 1e-5 relative and to 7.8e-4 (absolute) by separation, so the sampled minimum moves
    # with where the steps land near it. Measured 1.75e-4 (-0.993073 against -0.992899, 64 cells, the
    # Rodas4 default at rtol 1e-6; 2.7e-8 when the steps stayed together); 5e-4 bounds it. e and h (to 1e-10)
    # are the tight checks of the limit
    assert b.min_pressure == pytest.approx(a.min_pressure, rel=5e-4)
    assert np.allclose(far.h, incompressible_bounce.h, rtol=1e-10, atol=0)


@pytest.mark.slow
def test_cavitation_bounds_the_suction(incompressible_bounce):
    intact = incompressible_bounce.bounce
    assert intact.min_pressure < -0.5  # the intact film's suction goes well below p_c
    cavitation, width = -0.2, 0.01
    result = approach(
        CavitatingFilm(cavitation_pressure=cavitation, width=width), stokes=300.0, until="separation"
    )
    b = result.bounce
    assert b.status == "separated"
    # the mixture stiffens like a gas of pressure scale delta: p - p_c = -delta arcsech(rho), and
    # the density drop of the bounce keeps that within 5 delta (measured 2.2-3 delta at 48 cells)
    assert cavitation - 5 * width <= b.min_pressure < cavitation
    assert b.energy_error < 2 * intact.energy_error  # with the mixture's stored energy, as the intact film's


def test_bad_film_input():
    with pytest.raises(ValueError, match="slip='fukui-kaneko'"):
        GasFilm(1.0, 0.01, "fukui-kaneko")
    with pytest.raises(ValueError, match="ambient"):
        checked_film(GasFilm(0.0, 0.01))
    with pytest.raises(ValueError, match="mean_free_path"):
        checked_film(GasFilm(1.0, -0.01))
    with pytest.raises(ValueError, match="cavitation_pressure"):
        checked_film(CavitatingFilm(0.5))
    with pytest.raises(ValueError, match="film="):
        approach("gas")
    scales = ehl_jax.scales(
        ehl_jax.Scene(n=2.0, k=7.1e-3, approach_speed=0.05, mass=1e-3, e_star=1e6, viscosity=1.8e-5)
    )
    with pytest.raises(ValueError, match="cavitation_pressure"):
        cavitating_film(scales, 2e5)
    with pytest.raises(ValueError, match="ambient_pressure"):
        gas_film(scales, -1.0, 68e-9)
    film = gas_film(scales, 101325.0, 68e-9)
    assert film.ambient == pytest.approx(101325.0 / float(scales.pressure))
    assert film.mean_free_path == pytest.approx(68e-9 / float(scales.height))


AIR_SCENE = ["--n", "2", "--k", "7.1e-3", "--V", "0.05", "--mass", "1.7e-3", "--e-star", "1.4e6"]


@pytest.mark.parametrize(
    "argv, names",
    [
        (["--fluid", "mercury"], ["--fluid", "mercury"]),
        (["--fluid", "air", "--ambient-pressure", "0"], ["--ambient-pressure", "> 0"]),
        (["--fluid", "air", "--ambient-pressure=-1e5"], ["--ambient-pressure", "> 0"]),
        (["--fluid", "air", "--film", "gas", "--mean-free-path=-1e-9"], ["--mean-free-path", ">= 0"]),
        (
            ["--fluid", "water", "--film", "cavitating", "--cavitation-pressure", "2e5"],
            ["--cavitation-pressure", "101325"],
        ),
        (["--fluid", "water", "--film", "gas"], ["--film gas", "liquid"]),
        (["--eta", "1e-3", "--film", "gas", "--mean-free-path", "1e-8"], ["--film gas", "liquid"]),
        (["--fluid", "air", "--film", "cavitating"], ["--film cavitating", "gas"]),
        (["--eta", "1.8e-5", "--film", "gas"], ["--mean-free-path"]),
        (["--film", "fluid"], ["--film"]),
        (["--fluid", "air", "--slip", "none"], ["--slip", "--film gas"]),
        (["--eta", "1.8e-5", "--ambient-pressure", "1e5"], ["--mean-free-path", "choose"]),
    ],
)
def test_bad_fluid_input_exits_2_naming_it(argv, names, tmp_path, capsys):
    from ehl_jax.cli import main

    assert main(["simulate", *AIR_SCENE, *argv, "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err.count("error:") == 1 and all(name in err for name in names), err
    assert not (tmp_path / "out").exists()


def test_film_flags_need_a_physical_scene(tmp_path, capsys):
    from ehl_jax.cli import main

    assert main(["simulate", "--stokes", "100", "--fluid", "air", "--out", str(tmp_path / "out")]) == 2
    assert "--fluid" in capsys.readouterr().err


def test_cli_fluid_table_is_the_library_s():
    from ehl_jax._operators.films import FILM_NAMES, FLUIDS, SLIP_MODELS
    from ehl_jax.cli import _scene_args

    assert _scene_args.FLUID_NAMES == tuple(FLUIDS) and _scene_args.FILM_NAMES == FILM_NAMES
    assert _scene_args.SLIP_MODELS == SLIP_MODELS


def test_cli_gas_film_writes_its_model(tmp_path):
    from cli_helpers import run_cli, strict_json

    code, text = run_cli(
        [
            "simulate",
            *AIR_SCENE,
            "--fluid",
            "air",
            "--film",
            "gas",
            "--grid",
            "64",
            "--no-refine",  # the record of one 64-cell run (its neck is one cell: the default refines)
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert code == 0 and "film model  gas (air)" in text
    data = strict_json(tmp_path / "out" / "result.json")
    record = data["film_model"]
    pressure, height = data["scales"]["pressure"], data["scales"]["height"]
    assert record["name"] == "gas" and record["slip"] == "first-order"
    assert record["ambient"] == pytest.approx(101325.0 / pressure, rel=1e-12)
    assert record["mean_free_path"] == pytest.approx(68e-9 / height, rel=1e-12)
    assert record["fluid"]["viscosity"] == 1.81e-5 and record["pressure_over_ambient"] == pytest.approx(
        1 / record["ambient"]
    )
    assert record["knudsen_max_end"] > 0
    assert record["knudsen_valid_max"] == 0.1  # first-order slip's validity (docs/model.md#films)


@pytest.mark.slow
def test_gas_film_gradient_against_central_differences():
    import diffrax as dfx

    from ehl_jax._gradients import objective_value

    # the film's groups are held fixed; the gradient flows through its dense solve (its own tangent)
    model = ehl_jax.discretise(GridConfig(n_cells=32), 2.0, 300.0)  # one grid for the differences
    film = GasFilm(2.0, 0.01)
    config = ehl_jax.SolverConfig(rtol=1e-9, atol=1e-9)
    grad = ehl_jax.value_and_grad_dimensionless(
        "bubble_volume",
        2.0,
        300.0,
        ("stokes",),
        model=model,
        film=film,
        config=ehl_jax.SolverConfig(rtol=1e-9, atol=1e-9, adjoint=dfx.ForwardMode()),
    )
    step = 1e-4 * 300.0
    values = [
        objective_value(
            "bubble_volume",
            ehl_jax.DimensionlessScene(ehl_jax.PowerLaw(2.0), 300.0 + s),
            model=model,
            film=film,
            config=config,
        )[0]
        for s in (-step, step)
    ]
    # central differences: O(step^2) and the solver's 1e-9 noise over 2 step (measured 8e-6 relative)
    assert grad.gradient["stokes"] == pytest.approx((values[1] - values[0]) / (2 * step), rel=1e-4)
