"""The whole bounce (docs/model.md#bounce): energy through the rebound, the Hertz limit,
capture at low St, the rigid outer-film tail, stops, gradients of e, and bad input."""

import re

import diffrax as dfx
import numpy as np
import pytest
from cli_helpers import SCENE, SCENE_FLAGS, run_cli, strict_json
from references import hertz_contact_time, rigid_paraboloid_tail

import ehl_jax
from ehl_jax import GridConfig, SolverConfig
from ehl_jax._model.discretise import discretise
from ehl_jax._units import MICRO
from ehl_jax.io._plots import bounce_figure

GRID = GridConfig(n_cells=64)  # one compiled bounce for the whole module


def bounce(stokes, n=2.0, **kwargs):
    kwargs.setdefault("until", "separation")
    kwargs.setdefault("grid", GRID)
    return ehl_jax.simulate_dimensionless(n, stokes, **kwargs)


@pytest.fixture(scope="module")
def st1000():
    return bounce(1000.0)


def test_energy_closes_through_the_bounce(st1000):
    b = st1000.bounce
    assert st1000.status == "rebound" and b.status == "separated" and b.ok
    # kinetic + elastic + dissipated = 1/2 at every accepted step (issue: to 1e-4; measured 6.5e-5)
    assert b.energy_error < 1e-4
    total = b.energy_approach + b.energy_contact + b.energy_tail + b.kinetic_end + b.elastic_end
    assert abs(total - 0.5) < 1e-4
    assert b.restitution == pytest.approx(np.sqrt(2 * b.kinetic_end), rel=1e-12)
    assert (
        b.energy_approach >= float(st1000.series.dissipated[-1]) > 0
    )  # W grows; the series ends before V = 0
    # the bounce starts where the approach stopped: the bubble is still measured at V = 0
    assert st1000.bubble_volume == ehl_jax.simulate_dimensionless(2.0, 1000.0, grid=GRID).bubble_volume


def test_large_stokes_tends_to_dry_hertz_impact(st1000):
    runs = [bounce(30.0), bounce(100.0), st1000]
    one_minus_e = [1 - r.bounce.restitution for r in runs]
    off_hertz = [abs(r.bounce.contact_time - hertz_contact_time()) for r in runs]
    assert one_minus_e == sorted(one_minus_e, reverse=True) and one_minus_e[-1] < 0.05
    assert off_hertz == sorted(off_hertz, reverse=True)
    # measured 0.029, 0.014, 0.0053 off t_c = 2.8683 at St = 30, 100, 1000
    assert off_hertz[-1] < 0.01


def test_captured_below_a_critical_stokes_number():
    fell_back, stalled, left = bounce(3.0), bounce(6.0), bounce(10.0)
    assert fell_back.bounce.status == "captured" and fell_back.bounce.restitution == 0.0
    assert fell_back.bounce.velocity_end == pytest.approx(0.0, abs=1e-9)  # V came back through 0
    assert stalled.bounce.status == "captured" and stalled.bounce.restitution == 0.0
    assert 0 <= stalled.bounce.velocity_end < 1e-2 and stalled.bounce.series.position[-1] < 1.0
    assert left.bounce.status == "separated" and 0.1 < left.bounce.restitution < 1


def test_rigid_outer_film_tail_matches_its_closed_form():
    """Past contact the n = 2 body is nearly rigid at St = 100 (pressures ~ V/St): V(D) from
    D = 0.5 to D(0) = 1 follows the closed-form drag of a rigid paraboloid's film out to R_out.
    Tolerance: the solver's error on V (atol 1e-5) over the change (6.4e-3) is 1.6e-3; measured 2e-4."""
    stokes = 100.0
    model = discretise(GRID, ehl_jax.PowerLaw(2.0), stokes)
    result = bounce(stokes, model=model)
    s = result.bounce.series
    tail = s.times > result.bounce.t_contact_end
    position, velocity = s.position[tail], s.velocity[tail]
    v_half = np.interp(0.5, position, velocity)
    r_out = float(model.grid.faces[-1])
    expected = -(
        rigid_paraboloid_tail(position[-1], stokes, r_out) - rigid_paraboloid_tail(0.5, stokes, r_out)
    )
    assert position[-1] == pytest.approx(1.0, abs=1e-9)
    assert (velocity[-1] - v_half) / expected == pytest.approx(1.0, abs=5e-3)


def test_stop_at_a_fixed_time_or_gap(st1000):
    at_time = bounce(1000.0, stop_time=4.0)
    assert at_time.bounce.status == "stopped" and at_time.bounce.t_end == pytest.approx(4.0, abs=1e-12)
    at_gap = bounce(1000.0, stop_gap=1.5)
    assert at_gap.bounce.status == "stopped"
    assert at_gap.bounce.series.position[-1] == pytest.approx(1.5, abs=1e-9)
    # the suction tail keeps slowing the body: e read later is lower
    assert at_gap.bounce.restitution < st1000.bounce.restitution
    before_rebound = bounce(1000.0, stop_time=1.0)
    assert before_rebound.bounce.status == "max_time" and not before_rebound.bounce.ok
    assert np.isnan(before_rebound.bounce.restitution)


def test_cone_closes_the_gap_and_has_no_restitution():
    cone = bounce(1000.0, n=1.0)
    assert cone.status == "contact" and cone.bounce.status == "contact" and not cone.bounce.ok
    assert np.isnan(cone.bounce.restitution) and "approach ended in contact" in cone.bounce.message


def test_physical_bounce_reports_pascals_and_takes_seconds():
    scene = ehl_jax.Scene(**SCENE)
    sc = ehl_jax.scales(scene)
    result = ehl_jax.simulate(scene, grid=GRID, until="separation")
    b = result.bounce
    assert b.ok and b.min_pressure < 0
    assert b.min_pressure_physical == pytest.approx(b.min_pressure * float(sc.pressure), rel=1e-12)
    # the SI view: T = H / V0, V0 itself, P = (2 E* / pi) H / L, m V0^2, from the scene's fields
    n, k, v0, m, e_star = SCENE["n"], SCENE["k"], SCENE["approach_speed"], SCENE["mass"], SCENE["e_star"]
    height = (m * v0**2 / (e_star * k ** (1 / n))) ** (n / (2 * n + 1))
    radius = (k * height) ** (1 / n)
    si = b.si()
    assert si.contact_time_s == pytest.approx(b.contact_time * height / v0, rel=1e-12)
    assert si.contact_time_s > 0
    assert si.t_end_s == pytest.approx(b.t_end * height / v0, rel=1e-12)
    assert si.approach_speed_m_per_s == pytest.approx(v0, rel=1e-12)
    assert si.velocity_end_m_per_s == pytest.approx(b.velocity_end * v0, rel=1e-12)
    assert si.velocity_end_m_per_s > 0  # the rebound velocity, away from the wall
    assert si.peak_velocity_m_per_s == pytest.approx(b.peak_velocity * v0, rel=1e-12)
    pressure = 2 * e_star / np.pi * height / radius
    assert si.min_pressure_pa == pytest.approx(b.min_pressure * pressure, rel=1e-12)
    assert si.min_pressure_pa == pytest.approx(b.min_pressure_physical, rel=1e-12)
    assert si.energy_contact_j == pytest.approx(b.energy_contact * m * v0**2, rel=1e-12)
    dimensionless = ehl_jax.simulate_dimensionless(2.0, 1000.0, grid=GRID, until="separation")
    assert dimensionless.bounce.si() is None
    # the figure in SI: t in us or ms, D in m's prefix, V in m/s on the right axis, energies in J's
    fig = bounce_figure(result)
    ax_m, ax_e, ax_v = fig.axes
    assert ax_e.get_xlabel().startswith(("t [ms]", f"t [{MICRO}s]"))
    assert ax_m.get_ylabel() in ("D [mm]", f"D [{MICRO}m]") and ax_v.get_ylabel() == "V [m/s]"
    assert ax_e.get_ylabel() in ("energy [mJ]", f"energy [{MICRO}J]")
    assert bounce_figure(dimensionless).axes[1].get_xlabel().startswith("t [T]")
    stop_s = 4.0 * float(sc.time)
    stopped = ehl_jax.simulate(scene, grid=GRID, stop_time=stop_s)
    assert stopped.bounce.status == "stopped" and stopped.bounce.t_end == pytest.approx(4.0, rel=1e-12)


def test_restitution_gradient_matches_central_differences():
    config = SolverConfig(adjoint=dfx.ForwardMode(), rtol=1e-8, atol=1e-8)
    scene = ehl_jax.DimensionlessScene(ehl_jax.PowerLaw(2.0), 300.0)
    check = ehl_jax.check_gradient(
        "restitution", scene, ("n", "stokes"), config=config, grid=GridConfig(n_cells=48)
    )
    assert check.result.status == "separated"
    # measured 2.1e-6 (n) and 6.7e-6 (St) at rtol 1e-8
    assert check.max_rel_diff < 1e-4


@pytest.mark.slow
def test_restitution_gradient_forward_equals_reverse():
    grads = []
    for adjoint in (dfx.ForwardMode(), dfx.RecursiveCheckpointAdjoint()):
        config = SolverConfig(adjoint=adjoint, rtol=1e-8, atol=1e-8)
        g = ehl_jax.value_and_grad_dimensionless(
            "restitution", 2.0, 300.0, config=config, grid=GridConfig(n_cells=48)
        )
        grads.append(np.array([g.gradient["n"], g.gradient["stokes"]]))
    np.testing.assert_allclose(grads[0], grads[1], rtol=1e-10)  # measured 6.0e-12 (n), 1.7e-12 (St), Rodas4


@pytest.mark.parametrize(
    "kwargs, match",
    [
        (dict(until="forever"), "until='forever'"),
        (dict(stop_time=0.0), "stop_time=0.0: must be > 0"),
        (dict(stop_time=-2.0), "stop_time=-2.0"),
        (dict(stop_time=float("nan")), "stop_time=nan: must be finite"),
        (dict(stop_gap=1.0), "stop_gap=1.0: must be above the start position"),
        (dict(stop_gap=float("inf")), "stop_gap=inf: must be finite"),
        (dict(stop_time=3.0, stop_gap=2.0), "give one stop, not both"),
    ],
)
def test_bad_stops_are_refused(kwargs, match):
    with pytest.raises(ValueError, match=match):
        ehl_jax.bounce_stop(**kwargs)


def test_cli_bounce_writes_restitution_and_summary(tmp_path):
    out = tmp_path / "run"
    code, text = run_cli(["bounce", "--stokes", "1000", "--grid", "64", "--out", str(out), "--no-cache"])
    assert code == 0 and "restitution" in text
    data = strict_json(out / "result.json")
    assert data["status"] == "separated" and data["approach"]["status"] == "rebound"
    assert 0.9 < data["restitution"] < 1 and data["energy_error"] < 1e-4
    assert (out / "summary.png").stat().st_size > 0 and (out / "result.npz").exists()
    # the bounce's grid (ehl_jax.bounce_grid): below 200 cells the default one, recorded
    assert data["config"]["grid"]["axis_fraction"] is None and data["config"]["grid"]["n_cells"] == 64


@pytest.mark.parametrize(
    "flags, match",
    [
        (["--stop-time", "0"], "stop_time=0.0"),
        (["--stop-gap", "0.5"], "stop_gap=0.5"),
        (["--stop-time", "nan"], "stop_time=nan"),
        (["--stop-time", "3", "--stop-gap", "2"], "give one stop"),
    ],
)
def test_cli_bounce_bad_stops_exit_nonzero_and_write_nothing(tmp_path, capsys, flags, match):
    out = tmp_path / "run"
    code, _ = run_cli(["bounce", *flags, "--out", str(out), "--no-cache"])
    assert code == 2 and match in capsys.readouterr().err
    assert not out.exists()


def test_cli_bounce_physical_scene(tmp_path):
    out = tmp_path / "phys"
    code, text = run_cli(["bounce", *SCENE_FLAGS, "--grid", "64", "--out", str(out), "--no-cache"])
    data = strict_json(out / "result.json")
    assert code == 0 and data["ok"] and data["min_pressure_physical"] < 0
    assert data["approach"]["scales"]["pressure"] > 0
    # the bounce's SI block and the approach's, each its values times the scales of the run
    scales = data["approach"]["scales"]
    si = data["si"]
    assert si["min_pressure_pa"] == pytest.approx(data["min_pressure"] * scales["pressure"], rel=1e-12)
    assert si["contact_time_s"] == pytest.approx(data["contact_time"] * scales["time"], rel=1e-12)
    assert si["velocity_end_m_per_s"] == pytest.approx(data["velocity_end"] * 2.0, rel=1e-12)
    assert data["si_units"]["min_pressure_pa"] == "Pa"
    approach = data["approach"]
    assert approach["si"]["h_min_m"] == pytest.approx(approach["h_min"] * scales["height"], rel=1e-12)
    rows = {line.split()[0]: line.split(None, 1)[1] for line in text.splitlines() if line.startswith("  ")}
    assert rows["min_pressure"].split()[1] == "kPa" and "m/s" in rows["velocity_end"]
    assert rows["contact_time"].split()[1] in ("ms", f"{MICRO}s")
    assert re.search(r"approach speed +2 m/s", text)


def test_film_validity_warns_with_the_numbers():
    water = ehl_jax.Scene(**SCENE)  # P = 2.1 p_atm: the suction exceeds what water holds
    with pytest.warns(ehl_jax.FilmValidityWarning, match=r"suction \|p_min\| = 1.5\d* p_atm"):
        result = ehl_jax.simulate(water, grid=GRID, until="separation")
    validity = ehl_jax.film_validity(water, result)
    sc = ehl_jax.scales(water)
    expected = -result.bounce.min_pressure * float(sc.pressure) / 101325.0
    assert not validity["gas"] and validity["suction_over_ambient"] == pytest.approx(expected, rel=1e-12)
    air = ehl_jax.Scene(n=2.0, k=0.0071, approach_speed=0.05, mass=1.5e-3, e_star=1.3e6, viscosity=1.8e-5)
    with pytest.warns(ehl_jax.FilmValidityWarning, match=r"gas film .* P / p_atm = 0.78"):
        ehl_jax.simulate(air, grid=GRID)


def test_body_radius_sets_the_outer_radius():
    scene = ehl_jax.Scene(**SCENE)
    radius = float(ehl_jax.scales(scene).radius)
    sized = ehl_jax.simulate(ehl_jax.Scene(**SCENE, body_radius=9 * radius), grid=GRID)
    wide = ehl_jax.simulate(scene, grid=GridConfig(n_cells=64, r_out=9.0))
    assert sized.bubble_volume == wide.bubble_volume and sized.t_end == wide.t_end
    with pytest.raises(ValueError, match="body_radius=.*must exceed the contact scale"):
        ehl_jax.simulate(ehl_jax.Scene(**SCENE, body_radius=0.5 * radius), grid=GRID)


def test_outer_film_check_of_a_paraboloid_is_small(st1000):
    def rerun(r_out):
        return bounce(1000.0, grid=GridConfig(n_cells=64, r_out=r_out))

    check = ehl_jax.outer_film_check(st1000, rerun, 6.0)
    # n = 2: the outer film's drag decays like 1/D; 1.5 R_out moves e by 1e-4-ish, far below 1 %
    assert check["larger_status"] == "separated"
    assert check["restitution_change"] < 1e-2 and check["t_end_change"] < 1e-2


@pytest.mark.slow
def test_restitution_converges_in_cells_tolerance_outer_radius_and_start():
    """e at n = 2, St = 100 under refinement: the changes shrink with the cells, the tolerance
    barely matters, and R_out x 1.5 and D(0) = 1.5 move it by less than 1 %."""

    def e(cells=64, **config):
        grid = GridConfig(n_cells=cells, r_out=config.pop("r_out", 6.0))
        return bounce(100.0, grid=grid, config=SolverConfig(**config)).bounce.restitution

    by_cells = [e(cells) for cells in (48, 96, 192)]
    assert abs(by_cells[2] - by_cells[1]) < abs(by_cells[1] - by_cells[0])
    # the tolerance is not what limits e: 1e-4 to 1e-6 move it by 1e-6 (measured), below the grid's 1e-3
    by_tolerance = [e(rtol=tol, atol=tol) for tol in (1e-4, 1e-5, 1e-6)]
    assert max(by_tolerance) - min(by_tolerance) < 1e-5 < abs(by_cells[1] - by_cells[0])
    assert abs(e(r_out=9.0) - e()) < 1e-2
    assert abs(e(initial_position=1.5) - e()) < 1e-2


@pytest.mark.slow
def test_physical_restitution_gradient_matches_central_differences():
    config = SolverConfig(adjoint=dfx.ForwardMode(), rtol=1e-8, atol=1e-8)
    check = ehl_jax.check_gradient(
        "restitution",
        ehl_jax.Scene(**SCENE),
        ("n", "k", "approach_speed"),
        config=config,
        grid=GridConfig(n_cells=48),
    )
    assert check.result.status == "separated"
    assert check.max_rel_diff < 1e-4  # measured 2.0e-5, 1.3e-5, 1.3e-5


def test_min_pressure_is_located_between_steps_against_a_dense_resolve():
    """The suction peak (n = 2, St = 100, 64 cells, the default Rodas4 at rtol = atol = 1e-6) sits
    between two accepted steps. Dense re-solves of the two steps beside the sampled minimum, each from
    its accepted start state (rtol = atol = 1e-12, 401 saved times per step), sample the true curve.
    Sampling at the steps misses the minimum by p'' delta^2 / 2 (delta <= dt / 2 the distance to the
    nearest step): O(dt^2), measured 8.3e-3. The located minimum of the steps' Hermite cubics is off by
    the interpolation error O(dt^4) and the step's local error (the re-solve's offset from the
    accepted end state, 1.9e-5): measured 3.4e-5 (dt = 1.9e-3; 1.9e-7 at rtol 1e-8, dt = 5.9e-4, the
    dt^4 ratio). 2 % of the sampling error bounds it with margin at this dt; the offset, twice, and the
    step's Hermite interpolation bound dt^4 max|p| / 384 (p from fourth differences of the
    re-solve) bound it from the method's error terms."""
    from ehl_jax._bounce import BounceStop, solve_bounce
    from ehl_jax._model.dynamics import vector_field
    from ehl_jax._results import _bounce_observables_compiled
    from ehl_jax._simulate import _as_arrays, _forcing

    stokes = 100.0
    config = SolverConfig()
    model = discretise(GRID, ehl_jax.PowerLaw(2.0), stokes)
    forcing = _forcing(model, _as_arrays(ehl_jax.PowerLaw(2.0)), np.asarray(stokes), None, _as_arrays(None))
    trajectory = solve_bounce(forcing, model, config, BounceStop())
    located = float(_bounce_observables_compiled(trajectory, forcing, model).min_pressure)
    times = np.asarray(trajectory.step_times)
    valid = np.isfinite(times)
    times = np.concatenate([[float(trajectory.approach.t_end)], times[valid]])
    states = np.concatenate(
        [np.asarray(trajectory.start_state)[None], np.asarray(trajectory.step_states)[valid]]
    )  # the rows the bounce's observables read: its start state (rebound_start), then its steps
    ginv = np.asarray(model.kernel.inverse)
    p = states[:, : GRID.n_cells] @ ginv.T
    sampled = p.min()
    k = int(np.argmin(p.min(axis=1)))
    assert 0 < k < len(times) - 1  # inside the bounce, not at its ends
    steps = []
    for i in (k - 1, k):
        dense_times = np.linspace(times[i], times[i + 1], 401)
        sol = dfx.diffeqsolve(
            dfx.ODETerm(vector_field),
            config.solver,
            times[i],
            times[i + 1],
            (times[i + 1] - times[i]) / 20,
            states[i],
            args=(forcing, model),
            saveat=dfx.SaveAt(ts=dense_times),
            stepsize_controller=dfx.PIDController(rtol=1e-12, atol=1e-12),
            max_steps=100_000,
        )
        dense_p = np.asarray(sol.ys)[:, : GRID.n_cells] @ ginv.T
        coarse = dense_p[::50]  # 9 points, h = dt / 8: fourth differences above the re-solve's noise
        dt = times[i + 1] - times[i]
        fourth = np.max(np.abs(np.diff(coarse, n=4, axis=0))) / (dt / 8) ** 4
        offset = np.max(np.abs(dense_p[-1] - p[i + 1]))
        steps.append((dense_p.min(), 2 * offset + dt**4 * fourth / 384))
    dense, bound = min(steps)
    assert located <= sampled  # the steps' own values are points of the cubics
    assert sampled - dense > 1e-3  # the sampled minimum misses the peak: the check can fail
    assert abs(located - dense) <= 0.02 * (sampled - dense)
    assert abs(located - dense) <= bound


@pytest.mark.slow
def test_tight_tolerance_bounce_does_not_collapse_at_its_start():
    """n = 4, St = 300, 400 cells, rtol = atol = 1e-6 separates, with the e of the run at 1e-7.

    Before the bounce started from a solver step to rebound onset (``rebound_start``) it failed
    there: 0 accepted and 13 rejected steps, the step size below dtmin. The interpolated start
    had dW/dt = 9.3e6 and a first step needs h < ~tol / (2 dW/dt), 5e-14 here, far below dtmin =
    1e-12, so the failure does not hang on rounding (docs/bounce.md#tight-tolerances; at 100
    cells the same collapse came and went with the process's settings).

    Slow: 400 cells compile a bounce of their own; 721 s measured on the 2-core machine at load
    average 8 to 11 (two other studies running beside it)."""
    grid = GridConfig(n_cells=400)

    def run(tol):
        return bounce(300.0, n=4.0, grid=grid, config=SolverConfig(rtol=tol, atol=tol)).bounce

    collapsed, tighter = run(1e-6), run(1e-7)
    assert collapsed.status == "separated" and tighter.status == "separated"
    # the tolerance moves e by < 2.2e-5 over the restitution map (docs/bounce.md)
    assert collapsed.restitution == pytest.approx(tighter.restitution, abs=1e-5)
    assert (
        collapsed.energy_error < 1e-4
    )  # the bounce's energy balance, as test_energy_closes_through_the_bounce


def test_kvaerno5_bounce_starts_from_its_own_step_and_closes_the_energy():
    """The bounce starts with one solver step to rebound onset (``rebound_start``): Kvaerno5's root
    finder takes the controller's tolerances, which only diffeqsolve filled in before
    (``solver_for_step``; the step raised a TypeError). On 32 cells at its safe rtol = atol = 1e-6
    the bounce separates and its energy balance closes (measured 3.0e-4 on this coarse grid, where
    Rodas4's default bounces measured 1.6e-4 at 48 cells; the 1e-4 of docs/model.md#bounce is at
    the default 200): within 1e-3."""
    run = ehl_jax.simulate_dimensionless(
        2.0,
        100.0,
        grid=GridConfig(n_cells=32),
        until="separation",
        config=ehl_jax.SolverConfig(solver=ehl_jax.kvaerno5_solver()),
    )
    assert run.bounce.status == "separated", run.bounce.message
    assert 0.0 < run.bounce.restitution < 1.0 and run.bounce.energy_error < 1e-3
