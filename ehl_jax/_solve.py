"""The diffrax solve of the dimensionless EHL system, stopped at rebound onset (docs/model.md#solver).

``solve`` is pure and jit-compiled: (n or a profile, St) + discretisation + configuration in,
a ``Trajectory`` of arrays out. It integrates the ODE of ``dynamics.vector_field`` with an
implicit, adaptive diffrax solver and two events located by a root finder on the dense output
(docs/model.md#system, events and statuses):

    rebound: V crosses zero upwards (the stop of the paper's runs);
    contact: min h crosses ``contact_floor`` downwards (the gap would close: cone tips).

Failures are never returned as numbers that look fine: the status code says what happened.
"""

from __future__ import annotations

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import optimistix as optx

from ._model.dynamics import (
    Discretisation,
    Forcing,
    gap,
    join_state,
    profile_forcing,
    split_state,
    vector_field,
)
from ._model.jacobian import EHLJacobian, GapGuard
from ._names import MAX_STEPS
from ._operators.profiles import PowerLaw
from ._solver.bracketed import BracketedNewton
from ._solver.chord import StructuredChord
from ._solver.rosenbrock import Rodas4
from ._status import Status
from ._types import Scalar, float64_array

__all__ = [
    "solver_message",
    "solver_for_step",
    "tolerance_warnings",
    "SolverConfig",
    "Trajectory",
    "default_solver",
    "kvaerno5_solver",
    "power_law_forcing",
    "solve",
    "solve_compiled",
    "traced_config",
    "approach",
    "integrate",
    "controller",
    "start_state",
    "checked_status",
]


def solver_message(code) -> str:
    """diffrax's own message for a result code of ``Trajectory.solver_result``.

    Args:
        code (int | jax.Array): a diffrax ``RESULTS`` index (a scalar).

    Returns:
        The message diffrax gives for that result.
    """
    return dfx.RESULTS._index_to_message[int(code)]


def relaxed_chord() -> optx.AbstractRootFinder:
    """The chord root finder of the implicit stages (docs/model.md#solver).

    ``ehl_jax._solver.chord.StructuredChord`` on the step-size controller's tolerances, with
    kappa = 0.5 instead of Hairer's 1e-2, one analytic Jacobian (``EHLJacobian``) and one LU a step,
    and none for the explicit first stage.

    Returns:
        The root finder, for ``diffrax.Kvaerno5(root_finder=...)`` and the other ESDIRK solvers.
    """
    return dfx.with_stepsize_controller_tols(StructuredChord)(kappa=0.5, jacobian=EHLJacobian())


def kvaerno5_solver() -> dfx.AbstractImplicitSolver:
    """Kvaerno5 (ESDIRK, order 5, L-stable) with a chord iteration (docs/model.md#solver).

    The chord iteration (``relaxed_chord``) runs on the controller's tolerances with kappa = 0.5
    instead of Hairer's 1e-2, since the chord test otherwise rejects steps whose error estimate is
    fine. Its status map is safe at rtol 1e-4 to 1e-6 (docs/benchmarks.md, Rosenbrock solvers).

    Returns:
        The ``diffrax.Kvaerno5`` solver, for ``SolverConfig(solver=...)``.
    """
    return dfx.Kvaerno5(root_finder=relaxed_chord())


def default_solver() -> dfx.AbstractSolver:
    """Rodas4 with the analytic Jacobian and the gap guard: the default solver (docs/model.md#solver).

    Rodas4 is linearly implicit, order 4, L-stable (``ehl_jax._solver.rosenbrock``). Its safe
    range is rtol = atol <= 1e-6, the default tolerance of ``SolverConfig`` (docs/benchmarks.md,
    Rosenbrock solvers).

    Returns:
        ``Rodas4(jacobian=EHLJacobian(), step_guard=GapGuard())``.
    """
    return Rodas4(jacobian=EHLJacobian(), step_guard=GapGuard())


class SolverConfig(eqx.Module):
    """Numerical choices of a run, none of them physical (docs/model.md#solver).

    The float fields are traced under ``solve`` (``traced_config``): changing them reuses the
    compiled program; ``solver``, ``max_steps``, ``save_times`` and ``adjoint`` are part of it.
    Times are in T, positions in H (the solver scaling, docs/model.md#scales). The values are
    checked where a run starts (``ehl_jax.simulate``, ``ehl_jax.value_and_grad``).

    Attributes:
        solver: a diffrax solver object (default: Rodas4 with the analytic Jacobian,
            ``default_solver()``; ``kvaerno5_solver()``, Kvaerno3, ImplicitEuler, ...).
        rtol: relative tolerance of the PID controller on (u, D, V, W) (in (0, 1); 1e-6, the default
            solver's safe range; Kvaerno5 is safe from 1e-4).
        atol: absolute tolerance on the same components (in (0, 1)).
        dt0: the first step [T] (in (0, t_max]).
        dtmin: the smallest step [T] (in (0, dt0]): below it the step size has collapsed and the
            run fails.
        max_steps: static bound of the solve loop (an int >= 1).
        initial_position: D(0), the gap on the axis at the start [H] (> 0).
        t_max: the time limit [T] (> 0).
        contact_floor: the minimum gap that counts as contact [H] (in (0, initial_position)).
        save_times: times of the time series, absolute from the start [T] (a tuple of floats), or
            None for 81 times on [0, D(0) + 4].
        pcoeff: proportional coefficient of the PID controller (>= 0; 0.3).
        icoeff: integral coefficient of the PID controller (>= 0; 0.4: with pcoeff 0.3 fewer rejections
            than the I-controller).
        adjoint: the diffrax adjoint; it sets the AD mode of a gradient (``diffrax.ForwardMode``
            for forward mode; default ``RecursiveCheckpointAdjoint``, reverse mode).
    """

    solver: dfx.AbstractSolver = eqx.field(default_factory=default_solver)
    rtol: float = 1e-6
    atol: float = 1e-6
    dt0: float = 1e-4
    dtmin: float = 1e-12
    max_steps: int = eqx.field(static=True, default=MAX_STEPS)
    initial_position: float = 1.0
    t_max: float = 30.0
    contact_floor: float = 1e-5
    save_times: tuple[float, ...] | None = eqx.field(static=True, default=None)
    pcoeff: float = 0.3
    icoeff: float = 0.4
    adjoint: dfx.AbstractAdjoint = eqx.field(default_factory=dfx.RecursiveCheckpointAdjoint)

    def times(self):
        """The save times of the time series.

        Returns:
            (jax.Array): ``save_times`` as a float64 array [T], or 81 times on [0, D(0) + 4] when
                it is None.
        """
        if self.save_times is not None:
            return jnp.asarray(self.save_times, dtype=jnp.float64)
        return jnp.linspace(0.0, self.initial_position + 4.0, 81)


# the tolerances over which the solvers' status maps and step counts were measured
# (docs/benchmarks.md, "Rosenbrock solvers" and "Tight tolerances"): (safe from, measured down to)
_SAFE_RTOL = {"Rodas4": 1e-6, "Rodas5P": 1e-6, "Kvaerno5": 1e-4}
TIGHTEST_MEASURED_RTOL = 1e-10
TIGHTEST_MEASURED_ATOL = 1e-13


def tolerance_warnings(config: SolverConfig) -> tuple[str, ...]:
    """What a run's tolerances leave to chance, said before it starts (docs/model.md#solver).

    Two ranges were measured: the status map (every scene of the stability map ends as the
    reference does) holds for Rodas4 and Rodas5P at rtol <= 1e-6 and for Kvaerno5 at rtol <= 1e-4;
    the step counts and errors were measured down to rtol = 1e-10 and atol = 1e-13
    (docs/benchmarks.md, "Tight tolerances": Rodas4 needs 1456 accepted steps at 1e-10 on the
    clustered 200-cell grid and 5232 on the uniform one at atol 1e-13, against the default
    ``max_steps`` 4096).

    Args:
        config: the run's ``SolverConfig``.

    Returns:
        One sentence per doubt (empty when the tolerances are inside the measured ranges): rtol
        above the solver's safe range, or rtol/atol below the measured range (then also whether
        ``max_steps`` may be short).
    """
    out = []
    name = type(config.solver).__name__
    safe = _SAFE_RTOL.get(name)
    rtol, atol = float(config.rtol), float(config.atol)
    if safe is not None and rtol > safe:
        others = [k for k, v in _SAFE_RTOL.items() if rtol <= v]
        out.append(
            f"rtol {rtol:g} is above {name}'s safe range (rtol <= {safe:g}; docs/benchmarks.md, Rosenbrock "
            "solvers): some scenes of the status map end otherwise than at tighter tolerances"
            + (f"; {', '.join(others)} is safe there" if others else "; no solver is safe there")
        )
    if rtol < TIGHTEST_MEASURED_RTOL or atol < TIGHTEST_MEASURED_ATOL:
        out.append(
            f"rtol {rtol:g}, atol {atol:g} are below the tolerances the solvers were measured at "
            f"(rtol >= {TIGHTEST_MEASURED_RTOL:g}, atol >= {TIGHTEST_MEASURED_ATOL:g}; docs/benchmarks.md, "
            "Tight tolerances): the accepted steps grow about 2x per decade of rtol and round-off in the "
            f"stage solves bounds the accuracy; max_steps is {config.max_steps}"
        )
    elif rtol < 1e-8 and config.max_steps < 8192:
        out.append(
            f"rtol {rtol:g}: the default solver needed 1456 accepted steps at rtol 1e-10 on the clustered "
            f"200-cell grid and 5232 on the uniform one (docs/benchmarks.md, Tight tolerances); max_steps is "
            f"{config.max_steps}"
        )
    return tuple(out)


class Trajectory(eqx.Module):
    """Raw output of ``solve``: the saved states, the end state and how the run ended.

    All fields are arrays, dimensionless (docs/model.md#scales, #solver). The state y is
    (u_1 .. u_N, D, V, W).

    Attributes:
        save_times: the save times [T], shape (n_save,).
        save_states: the states at the save times, shape (n_save, N + 3); inf past the end.
        t_end: the end time [T]: rebound onset, contact, or where the run stopped.
        end_state: the state at ``t_end``, shape (N + 3,).
        status: the ``Status`` code (an int32 scalar).
        steps_accepted: accepted steps of the solve.
        steps_rejected: rejected steps of the solve.
        solver_result: diffrax's result code (``solver_message`` reads it).
    """

    save_times: jax.Array
    save_states: jax.Array
    t_end: Scalar
    end_state: jax.Array
    status: jax.Array
    steps_accepted: jax.Array
    steps_rejected: jax.Array
    solver_result: jax.Array


def power_law_forcing(model: Discretisation, n, stokes) -> Forcing:
    """Forcing of the profile f = r^n / 2 (dimensionless) at Stokes number St (docs/model.md#system).

    Args:
        model: the discretisation (grid and kernel).
        n (float | jax.Array): the profile exponent (> 0).
        stokes (float | jax.Array): the Stokes number St (> 0).

    Returns:
        The ``Forcing`` of ``PowerLaw(n)`` on the grid.
    """
    return profile_forcing(model, PowerLaw(n), stokes)


def _rebound(t, y, args, **kwargs):
    return y[-2]


def _contact(t, y, args, **kwargs):
    forcing, model, floor = args
    return jnp.min(gap(split_state(y), forcing)) - floor


def _field(t, y, args):
    forcing, model = args[:2]
    return vector_field(t, y, (forcing, model))


def _status(result, event_mask) -> jax.Array:
    _, contact_hit = event_mask
    return jnp.where(
        result == dfx.RESULTS.event_occurred,
        jnp.where(contact_hit, Status.contact, Status.rebound),
        jnp.where(
            result == dfx.RESULTS.successful,
            Status.max_time,
            jnp.where(result == dfx.RESULTS.max_steps_reached, Status.max_steps, Status.failed),
        ),
    )


_TRACED_FIELDS = (
    "rtol",
    "atol",
    "dt0",
    "dtmin",
    "t_max",
    "initial_position",
    "contact_floor",
    "pcoeff",
    "icoeff",
)


def traced_config(config: SolverConfig) -> SolverConfig:
    """The configuration with its float fields as float64 arrays (docs/model.md#solver).

    Under ``eqx.filter_jit`` they are then traced, not static, so a new tolerance reuses the
    compiled solve instead of recompiling. The numbers become NumPy arrays
    (``_types.float64_array``), which cost no device dispatch.

    Args:
        config: the run's configuration.

    Returns:
        The same ``SolverConfig`` with rtol, atol, dt0, dtmin, t_max, initial_position,
        contact_floor, pcoeff and icoeff as float64 arrays.
    """
    values = tuple(float64_array(getattr(config, name)) for name in _TRACED_FIELDS)
    return eqx.tree_at(lambda c: tuple(getattr(c, name) for name in _TRACED_FIELDS), config, values)


def solve(forcing: Forcing, model: Discretisation, config: SolverConfig) -> Trajectory:
    """Integrate the EHL system from the impulsive start to rebound onset (docs/model.md#solver).

    The start is p = u = 0, D = D(0), V = -1, W = 0; the run stops at rebound (V up through 0),
    contact (min h down through ``contact_floor``), ``t_max``, ``max_steps`` or a solver failure
    (docs/model.md#system, events and statuses). Jit-compiled: the solver object, ``max_steps``
    and ``save_times`` are static, every other setting is traced. Pure: no I/O, nothing raised for
    a failed run.

    Args:
        forcing: the profile, Stokes number and film of the run on the grid.
        model: the discretisation (grid and kernel).
        config: the numerical settings.

    Returns:
        The ``Trajectory``; its ``status`` says how the run ended.
    """
    return solve_compiled(forcing, model, traced_config(config))


def controller(config: SolverConfig) -> dfx.PIDController:
    """The PID step-size controller of a run's configuration.

    Args:
        config: its ``rtol``, ``atol``, ``pcoeff``, ``icoeff`` and ``dtmin`` are used.

    Returns:
        The ``diffrax.PIDController`` (``force_dtmin=False``: a step below dtmin fails the run).
    """
    return dfx.PIDController(
        rtol=config.rtol,
        atol=config.atol,
        pcoeff=config.pcoeff,
        icoeff=config.icoeff,
        dtmin=config.dtmin,
        force_dtmin=False,
    )


def solver_for_step(config: SolverConfig) -> dfx.AbstractSolver:
    """The run's solver, ready for a ``step`` outside ``diffrax.diffeqsolve``.

    An implicit diffrax solver whose root finder takes the step-size controller's tolerances
    (``diffrax.with_stepsize_controller_tols``, as ``kvaerno5_solver``'s does) holds placeholders
    until ``diffeqsolve`` fills them in from its controller; this fills them in the same way from
    ``controller(config)``. Any other solver is returned as it is.

    Args:
        config: the run's ``SolverConfig``.

    Returns:
        The solver, with concrete root-finder tolerances where it had placeholders.
    """
    solver = config.solver
    finder = getattr(solver, "root_finder", None)
    if not isinstance(solver, dfx.AbstractImplicitSolver) or finder is None:
        return solver
    ctrl = controller(config)
    names = [
        a for a in ("rtol", "atol", "norm") if type(getattr(finder, a, None)).__name__ == "_UseStepSizeTol"
    ]
    if not names:
        return solver
    return eqx.tree_at(
        lambda s: tuple(getattr(s.root_finder, a) for a in names),
        solver,
        tuple(getattr(ctrl, a) for a in names),
    )


def integrate(
    forcing: Forcing,
    model: Discretisation,
    config: SolverConfig,
    y0,
    t0,
    t1,
    event: dfx.Event,
    saveat: dfx.SaveAt,
    args=None,
) -> dfx.Solution:
    """One diffrax solve of the EHL vector field from (t0, y0) to t1 or the event (traced).

    Args:
        forcing: the profile, Stokes number and film.
        model: the discretisation.
        config: the solver, controller, ``dt0``, ``max_steps`` and adjoint.
        y0 (jax.Array): the start state, shape (N + 3,).
        t0 (float | jax.Array): the start time [T].
        t1 (float | jax.Array): the end time [T].
        event: the diffrax event that stops the solve.
        saveat: what to save.
        args (tuple | None): what the event's conditions read; None for (forcing, model,
            contact floor).

    Returns:
        The ``diffrax.Solution`` (``throw=False``: a failure is in its ``result``).
    """
    return dfx.diffeqsolve(
        dfx.ODETerm(_field),
        config.solver,
        t0=t0,
        t1=t1,
        dt0=config.dt0,
        y0=y0,
        args=(forcing, model, config.contact_floor) if args is None else args,
        saveat=saveat,
        stepsize_controller=controller(config),
        event=event,
        max_steps=config.max_steps,
        adjoint=config.adjoint,
        throw=False,
    )


def approach_event() -> dfx.Event:
    """The approach's events: rebound (V up through 0) and contact (min h down through the floor).

    Both are located by ``BracketedNewton`` (rtol = atol = 1e-12) on the dense output
    (docs/model.md#solver).

    Returns:
        The ``diffrax.Event``.
    """
    return dfx.Event(
        cond_fn=(_rebound, _contact),
        root_finder=BracketedNewton(rtol=1e-12, atol=1e-12),
        direction=(True, False),
    )


def start_state(model: Discretisation, config: SolverConfig):
    """p = u = 0, D = D(0), V = -1, W = 0: the impulsive start (docs/model.md#system).

    Args:
        model: the discretisation (its grid sets N).
        config: its ``initial_position`` is D(0).

    Returns:
        The state (u_1 .. u_N, D, V, W), shape (N + 3,).
    """
    return join_state(jnp.zeros(model.grid.size), config.initial_position, -1.0, 0.0)


def checked_status(code, end_state, t_end, lowest) -> jax.Array:
    """The solver's status, overridden by non_finite or negative_gap when the states show it.

    Args:
        code (jax.Array): the status from the events and diffrax's result.
        end_state (jax.Array): the end state, shape (N + 3,).
        t_end (jax.Array): the end time [T].
        lowest (jax.Array): the lowest gap over the saved states and the end state [H].

    Returns:
        ``Status.non_finite`` if the end state or time is not finite, else ``Status.negative_gap``
        if ``lowest <= 0``, else ``code``.
    """
    finite = jnp.all(jnp.isfinite(end_state)) & jnp.isfinite(t_end)
    code = jnp.where(finite, code, Status.non_finite)
    return jnp.where(finite & (lowest <= 0), Status.negative_gap, code)


def approach(forcing: Forcing, model: Discretisation, config: SolverConfig, save_steps: bool = False):
    """The approach solve to rebound onset (traced: call it inside jit, or use ``solve``).

    Args:
        forcing: the profile, Stokes number and film.
        model: the discretisation.
        config: the numerical settings.
        save_steps: also return the states at every accepted step.

    Returns:
        The ``Trajectory``; with ``save_steps``, (trajectory, step times, step states), rows past
        the last step inf.
    """
    ts = config.times()
    subs = (dfx.SubSaveAt(ts=ts), dfx.SubSaveAt(t1=True))
    if save_steps:
        subs += (dfx.SubSaveAt(steps=True),)
    sol = integrate(
        forcing,
        model,
        config,
        start_state(model, config),
        0.0,
        config.t_max,
        approach_event(),
        dfx.SaveAt(subs=subs),
    )
    save_states, end_states = sol.ys[:2]
    end_state = end_states[-1]
    t_end = sol.ts[1][-1]
    code = _status(sol.result, sol.event_mask)
    saved = jnp.isfinite(ts) & (ts <= t_end)
    saved_gaps = jax.vmap(lambda y: gap(split_state(y), forcing))(jnp.where(saved[:, None], save_states, 1.0))
    lowest = jnp.minimum(jnp.min(gap(split_state(end_state), forcing)), jnp.min(saved_gaps))
    trajectory = Trajectory(
        save_times=ts,
        save_states=save_states,
        t_end=t_end,
        end_state=end_state,
        status=checked_status(code, end_state, t_end, lowest),
        steps_accepted=sol.stats["num_accepted_steps"],
        steps_rejected=sol.stats["num_rejected_steps"],
        solver_result=sol.result._value,
    )
    return (trajectory, sol.ts[2], sol.ys[2]) if save_steps else trajectory


@eqx.filter_jit
def solve_compiled(forcing: Forcing, model: Discretisation, config: SolverConfig) -> Trajectory:
    """``solve`` itself, jit-compiled on its arguments as given.

    Pass ``traced_config(config)`` to keep the tolerances out of the compilation key.

    Args:
        forcing: the profile, Stokes number and film.
        model: the discretisation.
        config: the numerical settings.

    Returns:
        The ``Trajectory``.
    """
    return approach(forcing, model, config)
