"""The whole bounce: the approach to rebound onset, then on through the rebound until the body
leaves the film (docs/model.md#bounce).

The approach is the solve of ``_solve`` (the bubble is still measured at V = 0). From rebound
onset a second diffrax solve of the same vector field runs with three events:

    separated: D rises through the stop gap (D(0) by default, where V0 was imposed): e = V / V0;
    captured: V falls back through 0 before that, or the body stalls (V < STALL_SPEED at t_max,
        short of the stop): e = 0;
    contact: min h falls to the contact floor (the film would close).

The second solve does not start from the approach's end state itself: that state is the dense
output's cubic Hermite interpolant at the event time, whose stiff outer-film components are off
the slow manifold by the interpolation error (at n = 4, St = 300, 400 cells, rtol 1e-8 its
dissipation rate dW/dt is 9.3e6 against 9.7e-4 at the accepted step before it), and the W row of
the error estimate then asks for steps below dtmin (docs/model.md#bounce). It starts from one
step of the run's own solver from the last accepted approach step to the event time
(``rebound_start``): the same time, a state of the integrator's.

``BounceStop`` chooses the stop: at D(0) (``separation``), at a fixed gap, or at a fixed time
from the start of the run (the definition of fixed-time peers; status ``stopped``).

Both solves save every accepted step. Between two steps D, V and the dissipated energy W are
interpolated by cubic Hermite polynomials with their exact derivatives from the vector field
(dD/dt = V), so that the contact start and end (D through 0), the peak rebound velocity and
the energy split are located to the solver's accuracy, not to a step; the cells' pressures
p = G^-1 u, linear in u, are cubics between the steps too, and their lowest value is located
the same way. Everything is
jax.numpy: e and the other bounce observables are differentiable through both solves and
their events.
"""

from __future__ import annotations

import math

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp

from ._model.dynamics import Discretisation, Forcing, gap, pressure, split_state, vector_field
from ._model.observables import total_energy
from ._solve import (
    SolverConfig,
    Trajectory,
    approach,
    checked_status,
    integrate,
    solver_for_step,
    start_state,
    traced_config,
)
from ._solver.bracketed import BracketedNewton
from ._status import Status
from ._types import Scalar

__all__ = [
    "BounceStop",
    "BounceTrajectory",
    "BounceObservables",
    "solve_bounce",
    "bounce_observables",
    "bounce_trajectory",
    "traced_stop",
    "STOP_KINDS",
]

STOP_KINDS = ("separation", "gap", "time")

# below this speed (in V0) at t_max, still short of the stop gap, the body has stalled in the
# film: the drag-only tail decays V without ever reversing it, so it counts as captured, e = 0
# (docs/model.md#bounce)
STALL_SPEED = 1e-2


class BounceStop(eqx.Module):
    """Where the bounce ends: at a gap D rises back through, or at a time (docs/model.md#bounce).

    Both values are traced (``traced_stop``): every stop runs the same compiled program. A finite
    ``time`` wins over ``gap``.

    Attributes:
        gap: the stop gap [H]: the bounce ends when D rises back through it (status
            ``stopped``); NaN, the default, for D(0), separation (status ``separated``).
        time: the stop time [T] from the start of the run (status ``stopped``); inf, the
            default, for no time stop.
    """

    gap: float = float("nan")
    time: float = float("inf")

    @property
    def kind(self) -> str:
        """Which stop this is: 'time' (finite ``time``), 'separation' (NaN ``gap``) or 'gap'."""
        if math.isfinite(float(self.time)):
            return "time"
        return "separation" if math.isnan(float(self.gap)) else "gap"


class BounceTrajectory(eqx.Module):
    """Raw output of ``solve_bounce``: the approach, then the bounce's end and accepted steps.

    Dimensionless arrays (docs/model.md#scales, #bounce); the state y is (u_1 .. u_N, D, V, W);
    rows past the last step are inf.

    Attributes:
        approach: the approach's ``Trajectory`` (to rebound onset).
        approach_step_times: the approach's accepted step times [T], shape (max_steps,).
        approach_step_states: the states there, shape (max_steps, N + 3).
        t_end: the bounce's end time [T].
        end_state: the state at ``t_end``, shape (N + 3,).
        status: the ``Status`` code of the whole run (the approach's when it did not reach rebound).
        steps_accepted: accepted steps of the bounce solve.
        steps_rejected: rejected steps of the bounce solve.
        solver_result: diffrax's result code of the bounce solve.
        step_times: the bounce's accepted step times [T], shape (max_steps,).
        step_states: the states there, shape (max_steps, N + 3).
        stop_gap: the gap the separation event watched [H] (inf for a time stop).
        start_state: the state the bounce solve started from at the approach's ``t_end``
            (``rebound_start``), shape (N + 3,).
    """

    approach: Trajectory
    approach_step_times: jax.Array
    approach_step_states: jax.Array
    t_end: Scalar
    end_state: jax.Array
    status: jax.Array
    steps_accepted: jax.Array
    steps_rejected: jax.Array
    solver_result: jax.Array
    step_times: jax.Array
    step_states: jax.Array
    stop_gap: Scalar
    start_state: jax.Array


class BounceObservables(eqx.Module):
    """What the bounce reports, dimensionless (docs/model.md#bounce).

    V in V0, t in T, p in P, energies in m V0^2 (docs/model.md#scales). NaN throughout when the
    approach did not reach rebound onset.

    Attributes:
        restitution: e = V / V0 at separation or at the stop; 0 when captured.
        velocity_end: V at the end.
        peak_velocity: the largest V of the rebound.
        t_peak: its time [T].
        contact_time: how long D < 0 (the undeformed tip below the wall: the dry Hertz contact);
            0 if never.
        t_contact_start: when D fell through 0 [T] (NaN without contact).
        t_contact_end: when D rose back through 0, or the end if it did not [T] (NaN without contact).
        min_pressure: the lowest cell pressure of the bounce, from rebound onset to the end
            (suction < 0) [P]: located between the accepted steps, on each cell's cubic Hermite
            interpolant of p = G^-1 u (every film model: the state is u, and p is never clipped;
            a cavitating film's pressure may pass below p_c, by a few delta).
        energy_approach: the energy dissipated up to V = 0.
        energy_contact: the energy dissipated from there to the end of contact.
        energy_tail: the energy dissipated after it.
        kinetic_end: V^2 / 2 at the end.
        elastic_end: the elastic energy at the end.
        energy_error: max |K + E_el + W - 1/2| / (1/2) over all accepted steps.
        t_end: the end time [T].
    """

    restitution: Scalar
    velocity_end: Scalar
    peak_velocity: Scalar
    t_peak: Scalar
    contact_time: Scalar
    t_contact_start: Scalar
    t_contact_end: Scalar
    min_pressure: Scalar
    energy_approach: Scalar
    energy_contact: Scalar
    energy_tail: Scalar
    kinetic_end: Scalar
    elastic_end: Scalar
    energy_error: Scalar
    t_end: Scalar


def _separated(t, y, args, **kwargs):
    _, _, _, stop_gap = args
    return y[-3] - stop_gap


def _captured(t, y, args, **kwargs):
    return y[-2]


def _closing(t, y, args, **kwargs):
    forcing, _, floor, _ = args
    return jnp.min(gap(split_state(y), forcing)) - floor


def _bounce_event() -> dfx.Event:
    return dfx.Event(
        cond_fn=(_separated, _captured, _closing),
        root_finder=BracketedNewton(rtol=1e-12, atol=1e-12),
        direction=(True, False, False),
    )


def _stop_gap(stop: BounceStop, config: SolverConfig):
    """The gap the separation event watches: D(0), the stop gap, or none (inf) for a time stop."""
    gap = jnp.where(jnp.isnan(stop.gap), config.initial_position, stop.gap)
    return jnp.where(jnp.isfinite(stop.time), jnp.inf, gap)


def _bounce_status(sol, stop: BounceStop, t_end, t1) -> jax.Array:
    separated, captured, _ = sol.event_mask
    reached = jnp.where(jnp.isfinite(stop.time), Status.stopped, Status.max_time)
    event = jnp.where(
        separated,
        jnp.where(jnp.isnan(stop.gap), Status.separated, Status.stopped),
        jnp.where(captured, Status.captured, Status.contact),
    )
    return jnp.where(
        sol.result == dfx.RESULTS.event_occurred,
        event,
        jnp.where(
            sol.result == dfx.RESULTS.successful,
            jnp.where(t_end >= t1, reached, Status.max_time),
            jnp.where(sol.result == dfx.RESULTS.max_steps_reached, Status.max_steps, Status.failed),
        ),
    )


def _field(model, forcing):
    return lambda y: vector_field(0.0, y, (forcing, model))


def _solve_field(t, y, args):
    return vector_field(t, y, (args[0], args[1]))


def rebound_start(
    forcing: Forcing, model: Discretisation, config: SolverConfig, first: Trajectory, step_times, step_states
) -> jax.Array:
    """The bounce's start state at rebound onset: one step of the run's solver from the last
    accepted approach step to the event time ``first.t_end`` (docs/model.md#bounce).

    The approach's end state is the dense output's cubic Hermite interpolant at the event time.
    Its slow components (D, V, W and the contact's u) are accurate, but the stiff outer-film
    components of u are off the slow manifold by the interpolation error, amplified by the
    film's stiffness (eigenvalues to -7e14 at n = 4, St = 300, 400 cells): there dW/dt = 4 St
    sum_k c_k dp_k^2 is 9.3e6 where the accepted steps have 1e-3. A solve started from it
    estimates W's error as about 2 h dW/dt for every h down to 1e-12, so at tight tolerances
    the step size collapses before a first step is accepted. A step of the solver itself lands on
    its own (L-stable, stiffly accurate) state instead, with the same slow components to the
    step's accuracy.

    Args:
        forcing: the profile, Stokes number and film.
        model: the discretisation.
        config: the run's settings (its ``solver``).
        first: the approach's ``Trajectory`` (rebound onset at ``t_end``).
        step_times: the approach's accepted step times [T], shape (max_steps,), inf past the end;
            the last finite one is ``first.t_end``.
        step_states: the states there, shape (max_steps, N + 3).

    Returns:
        The state at ``first.t_end``, shape (N + 3,): the solver's step from the accepted step
        before the event (from the impulsive start when the event fell in the first step); the
        approach's end state itself when that step does not succeed, is not finite (its state or
        its error estimate: a step guard's refusal), or has zero length.
    """
    count = jnp.sum(jnp.isfinite(step_times))
    k = jnp.maximum(count - 2, 0)
    previous = count >= 2
    t_from = jnp.where(previous, step_times[k], 0.0)
    y_from = jnp.where(previous, step_states[k], start_state(model, config))
    t_to = first.t_end
    usable = jnp.isfinite(t_to) & (t_to > t_from)
    # a zero-length or non-finite step is not taken: a unit step keeps its numbers finite (the
    # result is discarded, and no NaN reaches a gradient through jnp.where)
    t_to = jnp.where(usable, t_to, t_from + 1.0)
    terms = dfx.ODETerm(_solve_field)
    args = (forcing, model, config.contact_floor)
    solver = solver_for_step(config)  # an implicit solver's root finder needs the tolerances here
    solver_state = solver.init(terms, t_from, t_to, y_from, args)
    y, error, _, _, result = solver.step(terms, t_from, t_to, y_from, args, solver_state, False)
    # a step guard's refusal (``GapGuard``) is an infinite error estimate
    finite = jnp.all(jnp.isfinite(y)) & jnp.all(jnp.isfinite(error))
    ok = usable & (result == dfx.RESULTS.successful) & finite
    return jnp.where(ok, y, first.end_state)


def bounce_trajectory(
    forcing: Forcing, model: Discretisation, config: SolverConfig, stop: BounceStop
) -> BounceTrajectory:
    """The approach and the bounce (traced: call it inside jit, or use ``solve_bounce``).

    After the approach's solve a second solve runs from its end state with three events:
    separated (D up through the stop gap), captured (V down through 0) and contact (min h down
    through the floor); a body still short of the stop gap with V < ``STALL_SPEED`` at t_max
    counts as captured (docs/model.md#bounce).

    Args:
        forcing: the profile, Stokes number and film.
        model: the discretisation.
        config: the numerical settings (their ``t_max`` bounds both solves).
        stop: where the bounce ends.

    Returns:
        The ``BounceTrajectory``.
    """
    first, step_times_1, step_states_1 = approach(forcing, model, config, save_steps=True)
    y0 = rebound_start(forcing, model, config, first, step_times_1, step_states_1)
    timed = jnp.isfinite(stop.time)
    t_max = jnp.minimum(config.t_max, stop.time)
    t0 = first.t_end
    # a stop time at or before rebound onset: a zero-length bounce, reported as not reached
    t1 = jnp.maximum(t_max, t0)
    stop_gap = _stop_gap(stop, config)
    sol = integrate(
        forcing,
        model,
        config,
        y0,
        t0,
        t1,
        _bounce_event(),
        dfx.SaveAt(subs=(dfx.SubSaveAt(t1=True), dfx.SubSaveAt(steps=True))),
        args=(forcing, model, config.contact_floor, stop_gap),
    )
    end_state = sol.ys[0][-1]
    t_end = sol.ts[0][-1]
    step_states = sol.ys[1]
    valid = jnp.isfinite(sol.ts[1])
    gaps = jax.vmap(lambda y: jnp.min(gap(split_state(y), forcing)))(
        jnp.where(valid[:, None], step_states, 1.0)
    )
    lowest = jnp.min(jnp.where(valid, gaps, jnp.inf))
    code = checked_status(_bounce_status(sol, stop, t_end, t1), end_state, t_end, lowest)
    stalled = (code == Status.max_time) & ~timed & (end_state[-2] < STALL_SPEED) & (end_state[-3] < stop_gap)
    code = jnp.where(stalled, Status.captured, code)
    code = jnp.where(first.status == Status.rebound, code, first.status)
    code = jnp.where(timed & (t_max <= t0) & (first.status == Status.rebound), Status.max_time, code)
    return BounceTrajectory(
        approach=first,
        approach_step_times=step_times_1,
        approach_step_states=step_states_1,
        t_end=t_end,
        end_state=end_state,
        status=code,
        steps_accepted=sol.stats["num_accepted_steps"],
        steps_rejected=sol.stats["num_rejected_steps"],
        solver_result=sol.result._value,
        step_times=sol.ts[1],
        step_states=step_states,
        stop_gap=stop_gap,
        start_state=y0,
    )


@eqx.filter_jit
def _bounce_compiled(forcing, model, config, stop):
    return bounce_trajectory(forcing, model, config, stop)


def solve_bounce(
    forcing: Forcing, model: Discretisation, config: SolverConfig, stop: BounceStop = BounceStop()
) -> BounceTrajectory:
    """Approach, then bounce to ``stop`` (docs/model.md#bounce).

    Jit-compiled; the tolerances and the stop's values are traced, so a new value reuses the
    compiled program. Pure: a failed run is a status, nothing is raised.

    Args:
        forcing: the profile, Stokes number and film.
        model: the discretisation.
        config: the numerical settings.
        stop: where the bounce ends (default: separation at D(0)).

    Returns:
        The ``BounceTrajectory``; ``bounce_observables`` reads its observables.
    """
    return _bounce_compiled(forcing, model, traced_config(config), traced_stop(stop))


def traced_stop(stop: BounceStop) -> BounceStop:
    """The stop with its values as float64 arrays (traced under jit: no recompilation).

    Args:
        stop: the bounce stop.

    Returns:
        The same ``BounceStop`` with ``gap`` and ``time`` as float64 arrays.
    """
    return BounceStop(jnp.asarray(stop.gap, dtype=jnp.float64), jnp.asarray(stop.time, dtype=jnp.float64))


# --- locating crossings between accepted steps -------------------------------------------------


def _hermite(s, y0, y1, d0, d1, dt):
    """Cubic Hermite value at s in [0, 1] of a step of length dt with end values and slopes."""
    h00 = 2 * s**3 - 3 * s**2 + 1
    h10 = s**3 - 2 * s**2 + s
    h01 = -2 * s**3 + 3 * s**2
    h11 = s**3 - s**2
    return h00 * y0 + h10 * dt * d0 + h01 * y1 + h11 * dt * d1


def _hermite_slope(s, y0, y1, d0, d1, dt):
    """d/dt of ``_hermite``."""
    return (
        (6 * s**2 - 6 * s) * y0
        + (3 * s**2 - 4 * s + 1) * dt * d0
        + (-6 * s**2 + 6 * s) * y1
        + (3 * s**2 - 2 * s) * dt * d1
    ) / dt


def _root_in_step(y0, y1, d0, d1, dt, iterations: int = 8):
    """s in [0, 1] where the Hermite cubic crosses 0 (bracketed: y0, y1 of opposite signs);
    safeguarded Newton from the secant guess."""
    s = jnp.clip(y0 / jnp.where(y0 == y1, 1.0, y0 - y1), 0.0, 1.0)
    for _ in range(iterations):
        value = _hermite(s, y0, y1, d0, d1, dt)
        slope = _hermite_slope(s, y0, y1, d0, d1, dt) * dt
        s = jnp.clip(s - value / jnp.where(slope == 0, 1.0, slope), 0.0, 1.0)
    return s


class _Steps(eqx.Module):
    times: jax.Array
    states: jax.Array
    valid: jax.Array


def _steps(times, states, t_start, start_state) -> _Steps:
    """The accepted steps of a solve with its start prepended (rows past the end masked)."""
    times = jnp.concatenate([t_start[None], times])
    states = jnp.concatenate([start_state[None], states])
    valid = jnp.isfinite(times)
    return _Steps(jnp.where(valid, times, times[0]), jnp.where(valid[:, None], states, start_state), valid)


def _first_crossing(steps: _Steps, index: int, level, upward: bool):
    """(found, i) of the first step i with the state's ``index`` component crossing ``level``
    between rows i and i + 1."""
    value = steps.states[:, index] - level
    a, b = value[:-1], value[1:]
    both = steps.valid[:-1] & steps.valid[1:]
    crossing = both & ((a < 0) & (b >= 0) if upward else (a > 0) & (b <= 0))
    return jnp.any(crossing), jnp.argmax(crossing)


def _crossing_time(steps: _Steps, i, index: int, level, field):
    """(t, state derivative at both ends, s) of the crossing of component ``index`` in step i."""
    t0, t1 = steps.times[i], steps.times[i + 1]
    y0, y1 = steps.states[i], steps.states[i + 1]
    f0, f1 = field(y0), field(y1)
    dt = jnp.where(t1 > t0, t1 - t0, 1.0)
    s = _root_in_step(y0[index] - level, y1[index] - level, f0[index], f1[index], dt)
    return t0 + s * dt, (y0, y1, f0, f1, dt, s)


def _interpolate(bracket, index: int):
    y0, y1, f0, f1, dt, s = bracket
    return _hermite(s, y0[index], y1[index], f0[index], f1[index], dt)


def _peak(steps: _Steps, index: int, field):
    """(t, value) of the largest component ``index`` over the steps, refined inside the step on
    the side where the Hermite slope changes sign."""
    values = jnp.where(steps.valid, steps.states[:, index], -jnp.inf)
    k = jnp.argmax(values)
    last = jnp.sum(steps.valid) - 1
    k0 = jnp.clip(k - 1, 0, jnp.maximum(last - 1, 0))
    k1 = jnp.clip(k, 0, jnp.maximum(last - 1, 0))
    best_t, best_v = steps.times[k], steps.states[k, index]
    for i in (k0, k1):
        t0, t1 = steps.times[i], steps.times[i + 1]
        y0, y1 = steps.states[i], steps.states[i + 1]
        f0, f1 = field(y0), field(y1)
        dt = jnp.where(t1 > t0, t1 - t0, 1.0)
        # the slope of the Hermite cubic is a quadratic a s^2 + b s + c in s
        p0, p1, m0, m1 = y0[index], y1[index], dt * f0[index], dt * f1[index]
        a = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1
        b = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1
        c = m0
        disc = jnp.maximum(b**2 - 4 * a * c, 0.0)
        safe_a = jnp.where(jnp.abs(a) > 1e-300, a, 1.0)
        roots = jnp.stack(
            [
                (-b + jnp.sqrt(disc)) / (2 * safe_a),
                (-b - jnp.sqrt(disc)) / (2 * safe_a),
                -c / jnp.where(b == 0, 1.0, b),
            ]
        )
        usable = jnp.where(
            jnp.abs(a) > 1e-300, jnp.array([True, True, False]), jnp.array([False, False, True])
        )
        for j in range(3):
            s = roots[j]
            ok = usable[j] & (s > 0) & (s < 1) & (t1 > t0) & (i < last)
            v = _hermite(s, p0, p1, f0[index], f1[index], dt)
            better = ok & (v > best_v)
            best_t = jnp.where(better, t0 + s * dt, best_t)
            best_v = jnp.where(better, v, best_v)
    return best_t, best_v


def _energy_error(steps: _Steps, model: Discretisation, forcing: Forcing):
    totals = jax.vmap(lambda y: total_energy(split_state(y), model, forcing))(steps.states)
    return jnp.max(jnp.where(steps.valid, jnp.abs(totals - 0.5), 0.0)) / 0.5


def _hermite_minimum(p0, p1, m0, m1):
    """The minimum over s in [0, 1] of the cubic Hermite polynomial with end values p0, p1 and end
    slopes (in s) m0, m1, elementwise (docs/model.md#bounce).

    The cubic's slope is the quadratic a s^2 + b s + c with a = 6 p0 + 3 m0 - 6 p1 + 3 m1,
    b = -6 p0 - 4 m0 + 6 p1 - 2 m1, c = m0 (as in ``_peak``); its roots q / a and c / q,
    q = -(b + sign(b) sqrt(b^2 - 4 a c)) / 2 (no cancellation), are clipped to [0, 1] and the
    cubic's values there compared with the ends. Every candidate is a value of the cubic on
    [0, 1], so one that is no root (complex roots: the real part; a root outside: clipped to an
    end) never undercuts the minimum, and no mask is needed. A root whose denominator is below
    1e-12 of the other coefficients lies beyond 1e6 and is replaced by s = 0, so that neither the
    values nor the derivatives meet an overflow.

    Args:
        p0, p1: the values at s = 0 and 1 (arrays of one shape).
        m0, m1: the slopes d/ds there (dt times the time derivative).

    Returns:
        The minimum, of that shape; differentiable (at an interior minimum the slope vanishes, so
        the root's own derivative does not enter).
    """
    a = 6 * p0 + 3 * m0 - 6 * p1 + 3 * m1
    b = -6 * p0 - 4 * m0 + 6 * p1 - 2 * m1
    c = m0
    disc = b**2 - 4 * a * c
    positive = disc > 0
    root = jnp.where(positive, jnp.sqrt(jnp.where(positive, disc, 1.0)), 0.0)
    q = -0.5 * (b + jnp.where(b >= 0, root, -root))
    scale = 1e-12 * (jnp.abs(a) + jnp.abs(b) + jnp.abs(c))
    a_ok, q_ok = jnp.abs(a) > scale, jnp.abs(q) > scale
    s1 = jnp.where(a_ok, q / jnp.where(a_ok, a, 1.0), 0.0)
    s2 = jnp.where(q_ok, c / jnp.where(q_ok, q, 1.0), 0.0)
    inner = [_hermite(jnp.clip(s, 0.0, 1.0), p0, p1, m0, m1, 1.0) for s in (s1, s2)]
    return jnp.minimum(jnp.minimum(p0, p1), jnp.minimum(*inner))


def _state_rates(steps: _Steps, field, compressible: bool):
    """dy/dt at every row of the steps (rows past the end: the start state's, or 0).

    The incompressible field is O(N) per state after G^-1 u: vmapped over the rows (rows x N
    memory). A compressible film's field solves an N x N system per state, and under vmap its
    ``lax.cond`` between the intact and the compressible path would run both for every row, the
    padding included (rows x N x N memory): it is mapped row by row instead, each row taking its
    own branch and the rows past the end skipped.
    """
    if not compressible:
        return jax.vmap(field)(steps.states)
    return jax.lax.map(
        lambda row: jax.lax.cond(row[1], field, jnp.zeros_like, row[0]), (steps.states, steps.valid)
    )


def _min_pressure(steps: _Steps, model: Discretisation, field, compressible: bool):
    """The lowest cell pressure over the steps, located between them (docs/model.md#bounce).

    p = G^-1 u is linear in u, and between two accepted steps u is the cubic Hermite interpolant
    with the vector field's du/dt at both ends, so each cell's p_j(s), s in [0, 1], is the cubic
    with end values (G^-1 u)_j and end slopes dt (G^-1 du/dt)_j: ``_hermite_minimum`` gives its
    minimum on the step where the end slopes bracket one (m0 < 0 < m1) and a row of the step is a
    minimum of the cell's rows, the lower end value elsewhere; the result is the least over all
    steps (both ends valid) and cells.
    """
    size = model.grid.size
    ginv_t = model.kernel.inverse.T
    rates = _state_rates(steps, field, compressible)
    p = steps.states[:, :size] @ ginv_t
    p_dot = rates[:, :size] @ ginv_t
    dt = (steps.times[1:] - steps.times[:-1])[:, None]
    both = steps.valid[:-1] & steps.valid[1:] & (dt[:, 0] > 0)
    dt = jnp.where(both[:, None], dt, 0.0)
    p0, p1, m0, m1 = p[:-1], p[1:], dt * p_dot[:-1], dt * p_dot[1:]
    # the first row (rebound onset) and the last (the end event) are states at events, points of
    # the solver's own cubic inside a step, off the stiff field's slow manifold: their field slope
    # is no slope of the solution (the fast modes amplify the interpolation error; measured a dip
    # of 36 P where the pressure is 1e-3, 200 cells). The first step takes the quadratic through
    # p0, p1 and m1 (the Hermite cubic with m0 = 2 (p1 - p0) - m1), the last the one through p0,
    # m0 and p1 (m1 = 2 (p1 - p0) - m0); a step that is both, the line
    index = jnp.arange(both.shape[0])
    first, last = (index == 0)[:, None], (index == jnp.sum(steps.valid) - 2)[:, None]
    m0, m1 = (
        jnp.where(first, jnp.where(last, p1 - p0, 2 * (p1 - p0) - m1), m0),
        jnp.where(last, jnp.where(first, p1 - p0, 2 * (p1 - p0) - m0), m1),
    )
    # a minimum inside a step only where the cell's pressure turns from falling to rising in it
    # (m0 < 0 < m1, one root of the slope in (0, 1)) and one of the step's rows is a two-sided
    # minimum of the cell's rows (p_{i-1} >= p_i <= p_{i+1}): a dip that the rows resolve has its
    # lowest row at the step's start or end. Where the field is stiff (the contact's rim under
    # load) an accepted state's fast-mode error gives slopes far off the solution's (measured
    # n = 4, St = 1000, 200 cells: 7.7 and 8.5 over a step in which p rose by 2.5e-3, a cubic
    # dipping to -0.87 where the dense re-solve stays above -0.03; the first step's quadratic
    # turns on such an end slope alone): there the step's ends are its minimum
    below_before = p[1:-1] <= p[:-2]
    below_after = (p[1:-1] <= p[2:]) & steps.valid[2:, None]
    row_minimum = jnp.pad(below_before & below_after, ((1, 1), (0, 0)))
    turning = (m0 < 0) & (m1 > 0) & (row_minimum[:-1] | row_minimum[1:])
    lowest = jnp.min(jnp.where(turning, _hermite_minimum(p0, p1, m0, m1), jnp.minimum(p0, p1)), axis=1)
    # a lone valid row (a bounce of no step) still counts with its own pressure
    sampled = jnp.min(jnp.where(steps.valid, jnp.min(p, axis=1), jnp.inf))
    return jnp.minimum(jnp.min(jnp.where(both, lowest, jnp.inf)), sampled)


_POSITION, _VELOCITY, _DISSIPATED = -3, -2, -1


def bounce_observables(
    trajectory: BounceTrajectory, forcing: Forcing, model: Discretisation
) -> BounceObservables:
    """The bounce's observables from its trajectory (docs/model.md#bounce).

    Between accepted steps D, V and W are cubic Hermite interpolants with their exact derivatives
    from the vector field, so the contact start and end (D through 0), the peak rebound velocity
    and the energy split are located to the solver's accuracy, not to a step; so is the lowest
    pressure, on each cell's cubic of p = G^-1 u between the steps. Differentiable through both
    solves and their events.

    Args:
        trajectory: the approach and the bounce (``solve_bounce``).
        forcing: the forcing of the run.
        model: the discretisation of the run.

    Returns:
        The ``BounceObservables``; NaN throughout where the approach did not reach rebound.
    """
    field = _field(model, forcing)
    first = trajectory.approach
    # the approach's own start: prepend the impulsive start state (u = 0, D = D(0), V = -1)
    start = first.save_states[0]
    approach_steps = _steps(
        trajectory.approach_step_times, trajectory.approach_step_states, first.save_times[0], start
    )
    bounce_steps = _steps(trajectory.step_times, trajectory.step_states, first.t_end, trajectory.start_state)

    touched, i_down = _first_crossing(approach_steps, _POSITION, 0.0, upward=False)
    t_down, _ = _crossing_time(approach_steps, i_down, _POSITION, 0.0, field)
    # in contact at rebound onset iff D < 0 there; contact ends where D rises through 0
    in_contact = first.end_state[_POSITION] < 0
    left, i_up = _first_crossing(bounce_steps, _POSITION, 0.0, upward=True)
    t_up, bracket = _crossing_time(bounce_steps, i_up, _POSITION, 0.0, field)
    w_up = _interpolate(bracket, _DISSIPATED)
    has_contact = touched & in_contact
    t_contact_end = jnp.where(has_contact & left, t_up, jnp.where(has_contact, trajectory.t_end, jnp.nan))
    w_contact_end = jnp.where(
        has_contact & left,
        w_up,
        jnp.where(has_contact, trajectory.end_state[_DISSIPATED], first.end_state[_DISSIPATED]),
    )
    contact_time = jnp.where(has_contact, t_contact_end - t_down, 0.0)

    t_peak, peak = _peak(bounce_steps, _VELOCITY, field)
    status = trajectory.status
    velocity_end = trajectory.end_state[_VELOCITY]
    restitution = jnp.where(status == Status.captured, 0.0, velocity_end)
    end = split_state(trajectory.end_state)
    p_end = pressure(end, model)
    w_rebound = first.end_state[_DISSIPATED]
    all_steps = _Steps(
        jnp.concatenate([approach_steps.times, bounce_steps.times]),
        jnp.concatenate([approach_steps.states, bounce_steps.states]),
        jnp.concatenate([approach_steps.valid, bounce_steps.valid]),
    )
    observables = BounceObservables(
        restitution=restitution,
        velocity_end=velocity_end,
        peak_velocity=peak,
        t_peak=t_peak,
        contact_time=contact_time,
        t_contact_start=jnp.where(has_contact, t_down, jnp.nan),
        t_contact_end=t_contact_end,
        min_pressure=_min_pressure(bounce_steps, model, field, forcing.film.compressible),
        energy_approach=w_rebound,
        energy_contact=w_contact_end - w_rebound,
        energy_tail=end.dissipated - w_contact_end,
        kinetic_end=0.5 * end.velocity**2,
        elastic_end=2.0 * jnp.sum(model.grid.weights * p_end * end.displacement),
        energy_error=_energy_error(all_steps, model, forcing),
        t_end=trajectory.t_end,
    )
    reached = first.status == Status.rebound
    return jax.tree_util.tree_map(lambda x: jnp.where(reached, x, jnp.nan), observables)
