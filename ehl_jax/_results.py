"""The result of a run: status, end profiles, time series and observables (an eqx.Module).

``build_result`` and ``build_bounce`` assemble the NumPy records of ``SimulationResult`` and
``BounceResult`` from the raw trajectories of ``_solve`` and ``_bounce`` (docs/model.md
model.md#system, #bubble, #bounce).
"""

from __future__ import annotations

import dataclasses

import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from ._bounce import BounceTrajectory, bounce_observables
from ._model.dynamics import Discretisation, Forcing, film_energy, gap, pressure, split_state
from ._model.observables import Observables, elastic_energy, force, kinetic_energy, observe, total_energy
from ._model.scales import Scales
from ._model.smooth import NECK_TIE
from ._solve import Trajectory, solver_message
from ._status import BOUNCE_SUCCESSES, Status

__all__ = [
    "TimeSeries",
    "SimulationResult",
    "build_result",
    "with_failure",
    "SCALAR_FIELDS",
    "BounceSeries",
    "BounceResult",
    "build_bounce",
    "BOUNCE_FIELDS",
]


class TimeSeries(eqx.Module):
    """Quantities at the save times up to the end (dimensionless; docs/model.md#scales, #solver).

    Each field is a NumPy array over the save times reached (n_t,); ``pressure`` and ``gap`` are
    (n_t, N). Energies are in m V0^2.

    Attributes:
        times: the save times [T].
        position: D, the undeformed tip position [H].
        velocity: V [V0].
        force: F = 4 int p r dr (solver units).
        u_center: the displacement at the innermost cell [H].
        h_center: the gap at the innermost cell [H].
        h_min: the minimum gap [H].
        kinetic: V^2 / 2.
        elastic: the elastic energy of the solid.
        dissipated: W, the energy dissipated in the film.
        film_energy: the energy stored in a compressible film (docs/model.md#films); 0
            otherwise.
        pressure: p on the cells [P].
        gap: h on the cells [H].
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    force: np.ndarray
    u_center: np.ndarray
    h_center: np.ndarray
    h_min: np.ndarray
    kinetic: np.ndarray
    elastic: np.ndarray
    dissipated: np.ndarray
    film_energy: np.ndarray
    pressure: np.ndarray
    gap: np.ndarray


def _scalar_fields(record) -> tuple[str, ...]:
    """The str, float and int fields of a result record, in their order (result.json reads them)."""
    return tuple(name for name, kind in record.__annotations__.items() if kind in ("str", "float", "int"))


class BounceSeries(eqx.Module):
    """D, V and the energies at every accepted step of the approach and the bounce.

    Dimensionless NumPy arrays over the accepted steps (docs/model.md#bounce); energies in
    m V0^2.

    Attributes:
        times: the step times [T].
        position: D [H].
        velocity: V [V0].
        kinetic: V^2 / 2.
        elastic: the elastic energy of the solid.
        dissipated: W, the energy dissipated in the film.
        film_energy: the energy stored in a compressible film (docs/model.md#films); 0
            otherwise.
    """

    times: np.ndarray
    position: np.ndarray
    velocity: np.ndarray
    kinetic: np.ndarray
    elastic: np.ndarray
    dissipated: np.ndarray
    film_energy: np.ndarray


class BounceResult(eqx.Module):
    """The bounce after rebound onset (docs/model.md#bounce); dimensionless unless the name says physical.

    V in V0, t in T, p in P, energies in m V0^2 (docs/model.md#scales). The fields from
    ``restitution`` to ``t_end`` are those of ``BounceObservables``; NaN for a failed bounce.

    Attributes:
        status: 'separated' (e = V / V0 at D = D(0)), 'captured' (V fell back through 0: e = 0),
            'stopped' (at the requested time or gap: e = V / V0 there); any other status is a
            failure.
        message: what the status means.
        restitution: e.
        velocity_end: V at the end.
        peak_velocity: the largest V of the rebound.
        t_peak: its time.
        contact_time: how long D < 0 (0 if never).
        t_contact_start: when D fell through 0 (NaN without contact).
        t_contact_end: when D rose back through 0 (NaN without contact).
        min_pressure: the lowest pressure of the bounce (suction < 0).
        energy_approach: dissipated up to V = 0.
        energy_contact: dissipated from there to the end of contact.
        energy_tail: dissipated after it.
        kinetic_end: V^2 / 2 at the end.
        elastic_end: the elastic energy at the end.
        energy_error: max |K + E_el + W - 1/2| / (1/2) over all accepted steps.
        t_end: the end time.
        stop_gap: the gap the separation event watched [H] (inf for a time stop).
        steps_accepted: accepted steps of the bounce solve.
        steps_rejected: rejected steps of the bounce solve.
        series: the ``BounceSeries``.
        min_pressure_physical: ``min_pressure`` [Pa] of a physical scene, else None.
        scales: the physical scene's ``Scales`` (None: dimensionless); ``si`` reads them.
    """

    status: str = eqx.field(static=True)
    message: str = eqx.field(static=True)
    restitution: float
    velocity_end: float
    peak_velocity: float
    t_peak: float
    contact_time: float
    t_contact_start: float
    t_contact_end: float
    min_pressure: float
    energy_approach: float
    energy_contact: float
    energy_tail: float
    kinetic_end: float
    elastic_end: float
    energy_error: float
    t_end: float
    stop_gap: float
    steps_accepted: int
    steps_rejected: int
    series: BounceSeries
    min_pressure_physical: float | None = None
    scales: Scales | None = None

    @property
    def ok(self) -> bool:
        """Whether the bounce ended separated, captured or stopped."""
        return Status[self.status] in BOUNCE_SUCCESSES

    def si(self):
        """The bounce in SI units (docs/model.md#scales, #bounce).

        Each field is its dimensionless value times its scale: the contact time and its ends, t_peak
        and t_end (x T) [s]; the approach speed V0, the end (rebound) and peak velocities (x V0 = H/T)
        [m/s]; the minimum pressure, the suction (x P) [Pa]; the stop gap (x H) [m]; the energies
        dissipated in each phase (x m V0^2 = (pi/2) P L^2 H) [J].

        Returns:
            (BounceSI | None): an ``ehl_jax._units.BounceSI`` (``bounce_si``), NaN where the
                dimensionless value is NaN (a failed bounce); None for a dimensionless run (no
                scales).
        """
        from ._units import bounce_si

        return bounce_si(self, self.scales)


# the bounce's scalar fields, in their order (result.json reads them)
BOUNCE_FIELDS = _scalar_fields(BounceResult)


class SimulationResult(eqx.Module):
    """Everything a run reports (docs/model.md#system, #bubble); dimensionless unless the name says physical.

    Lengths: h, u, D in H, r in L; p in P; t in T; V in V0; volumes in H L^2; energies in m V0^2
    (docs/model.md#scales). For 'contact' the run stopped when h_min reached the floor: t_end
    is when, r_rim is where.

    Attributes:
        status: 'rebound', 'contact', 'max_steps', 'failed', 'max_time', 'negative_gap',
            'non_finite', or 'under_resolved' (set by ``simulate_refined`` only); only the first
            two are successes.
        message: what the status means (with diffrax's message for 'failed').
        n: the reference exponent of the profile.
        stokes: St.
        t_end: the end time.
        t_end_shifted: t_end - D(0).
        r: the cell centres, shape (N,).
        h: the end gap on the cells, shape (N,).
        p: the end pressure, shape (N,).
        u: the end displacement, shape (N,).
        position: D at the end.
        velocity: V at the end.
        series: the ``TimeSeries``.
        bubble_volume: the liquid sealed by the sealing neck (NaN for a failed run).
        dimple_depth: h(0) - h_min (NaN for a failed run).
        r_rim: the radius of the minimum gap.
        r_seal: the radius of the sealing neck.
        h_seal: the gap at the sealing neck.
        h_min: the minimum end gap.
        h_center: the end gap at the innermost cell.
        p_max: the largest end pressure.
        r_p_max: its radius.
        u_center: the end displacement at the innermost cell.
        energy_error: max |K + E_el + W + film energy - 1/2| / (1/2) over the saved states and the
            end state.
        steps_accepted: accepted steps of the solve.
        steps_rejected: rejected steps of the solve.
        neck_cells: cells of the end state with h <= 2 h_min (``neck_cells``).
        scales: the physical scene's ``Scales`` (None: dimensionless).
        bubble_volume_physical: ``bubble_volume`` [m^3] of a successful physical run, else None.
        observables: the full ``Observables`` record.
        bounce: the ``BounceResult`` when the run went on past rebound, else None.
        film_model: the film model's name and groups (docs/model.md#films), or None.
    """

    status: str = eqx.field(static=True)
    message: str = eqx.field(static=True)
    n: float
    stokes: float
    t_end: float
    t_end_shifted: float
    r: np.ndarray
    h: np.ndarray
    p: np.ndarray
    u: np.ndarray
    position: float
    velocity: float
    series: TimeSeries
    bubble_volume: float
    dimple_depth: float
    r_rim: float
    r_seal: float
    h_seal: float
    h_min: float
    h_center: float
    p_max: float
    r_p_max: float
    u_center: float
    energy_error: float
    steps_accepted: int
    steps_rejected: int
    neck_cells: int
    scales: Scales | None = None
    bubble_volume_physical: float | None = None
    observables: Observables | None = None
    bounce: BounceResult | None = None
    film_model: dict | None = None

    @property
    def ok(self) -> bool:
        """Whether the run ended in rebound or contact (``Status.ok``: ``SUCCESSES``)."""
        return Status[self.status].ok

    def si(self):
        """The end state in SI units (docs/model.md#scales).

        Each field is its dimensionless value times its scale: t_end and t_end - D(0) (x T) [s];
        h_min, h_center, h_seal, the dimple depth h(0) - h_min and u(0) (x H) [m]; r_rim, r_seal,
        r_p_max and the contact (dry footprint) radius (x L) [m]; p_max and the approach's peak p_peak
        (x P) [Pa]; the bubble volume (x H L^2) [m^3].

        Returns:
            (ApproachSI | None): an ``ehl_jax._units.ApproachSI`` (``approach_si``), NaN where the
                dimensionless value is NaN (a failed run's volumes); None for a dimensionless run
                (no scales).
        """
        from ._units import approach_si

        return approach_si(self)

    @property
    def neck_tie(self) -> bool:
        """Whether the end gap has two necks within ``NECK_TIE`` of each other (docs/model.md#bubble).

        The global minimum at ``r_rim`` and the sealing neck at ``r_seal``: which one touches first may
        change with the speed, the viscosity or the grid, while the sealed volume does not jump.
        """
        return self.observables is not None and bool(self.observables.neck_tie)

    @property
    def neck_message(self) -> str:
        """What ``neck_tie`` means for this run (empty when there is no tie)."""
        if not self.neck_tie:
            return ""
        return (
            f"two necks within {NECK_TIE:.0%} of each other: the global minimum h_min = {self.h_min:.4g} at "
            f"r = {self.r_rim:.4g} and the sealing neck h_seal = {self.h_seal:.4g} at r = {self.r_seal:.4g}; "
            "the trapped volume is the liquid sealed by the outer one"
        )

    @property
    def under_resolved(self) -> bool:
        """Whether the end state's neck (h < 2 h_min) spans fewer than ``NECK_CELLS_MIN`` cells.

        h_min and the bubble are then not resolved (docs/model.md#resolution).
        """
        return self.neck_cells < NECK_CELLS_MIN

    @property
    def resolution_message(self) -> str:
        """Why the run counts as under-resolved (empty when it does not)."""
        if not self.under_resolved:
            return ""
        return (
            f"the neck (h < 2 h_min) spans {self.neck_cells} cell(s) of {len(self.r)}, fewer than "
            f"{NECK_CELLS_MIN}: h_min and the bubble volume are not resolved"
            + (" and the contact may be an artefact of the grid" if self.status == "contact" else "")
        )


# fewest cells across the end-state neck (h < 2 h_min) of a resolved run (docs/model.md#resolution,
# which gives its basis, benchmarks/studies/neck_resolution.py)
NECK_CELLS_MIN = 12


def neck_cells(gap: np.ndarray) -> int:
    """Cells with a gap at most twice its minimum: the neck, or the contact front (docs/model.md#resolution).

    Args:
        gap (np.ndarray): the end gap on the cells [H], shape (N,).

    Returns:
        The number of cells with h <= 2 min h.
    """
    gap = np.asarray(gap)
    return int(np.sum(gap <= 2.0 * np.min(gap)))


# observables that a failed run does not have (NaN with the status's message)
_FAILED_NAN = (
    "bubble_volume",
    "bubble_volume_smooth",
    "dimple_depth",
    "bubble_volume_physical",
    "bubble_volume_smooth_physical",
)

# the result's end-state scalars that are the observables record's own (copied from it)
_FROM_OBSERVABLES = (
    "bubble_volume",
    "dimple_depth",
    "r_rim",
    "r_seal",
    "h_seal",
    "h_min",
    "h_center",
    "p_max",
    "r_p_max",
    "u_center",
)

# the scalar fields of a result, in their order (result.json and the tables read them)
SCALAR_FIELDS = _scalar_fields(SimulationResult)


def _series_values(y, forcing: Forcing, model: Discretisation) -> dict:
    s = split_state(y)
    h = gap(s, forcing)
    p = pressure(s, model)
    return dict(
        position=s.position,
        velocity=s.velocity,
        force=force(model, p),
        u_center=s.displacement[0],
        h_center=h[0],
        h_min=jnp.min(h),
        kinetic=kinetic_energy(s),
        elastic=elastic_energy(model, p, s.displacement),
        dissipated=s.dissipated,
        film_energy=film_energy(s, forcing, model),
        pressure=p,
        gap=h,
    )


def _result_values(trajectory: Trajectory, forcing: Forcing, model: Discretisation, scales: Scales | None, n):
    """Everything build_result reads from the arrays, as one program (traced)."""
    ts, states = trajectory.save_times, trajectory.save_states
    keep = jnp.isfinite(ts) & (ts <= trajectory.t_end) & jnp.all(jnp.isfinite(states), axis=1)
    # every save slot is evaluated (unused ones on the end state), so the program's shapes do
    # not depend on how many times a run reached
    filled = jnp.where(keep[:, None], states, trajectory.end_state[None, :])
    state = split_state(trajectory.end_state)
    return dict(
        observables=observe(trajectory, forcing, model, scales, reference_exponent=n),
        series=jax.vmap(lambda y: _series_values(y, forcing, model))(filled),
        keep=keep,
        total_energy=total_energy(state, model, forcing),
        h=gap(state, forcing),
        p=pressure(state, model),
        u=state.displacement,
        position=state.position,
        velocity=state.velocity,
        stokes=forcing.stokes,
    )


@eqx.filter_jit
def _result_values_compiled(trajectory, forcing, model, scales, n):
    return _result_values(trajectory, forcing, model, scales, n)


def build_result(
    trajectory: Trajectory,
    forcing: Forcing,
    model: Discretisation,
    n: float,
    initial_position: float,
    scales: Scales | None = None,
    film_model: dict | None = None,
) -> SimulationResult:
    """Assemble the user-facing result (NumPy) from a raw trajectory (docs/model.md#system, #bubble).

    Args:
        trajectory: the output of ``solve``.
        forcing: the forcing of the run.
        model: the discretisation of the run.
        n: the reference exponent of the profile.
        initial_position: D(0) [H], for ``t_end_shifted``.
        scales: the physical scene's scales, or None for a dimensionless run.
        film_model: the film's record (``_films.film_groups``), or None.

    Returns:
        The ``SimulationResult``; a failed run keeps its status and message, with NaN volumes.
    """
    status = Status(int(trajectory.status))
    values = jax.device_get(
        _result_values_compiled(trajectory, forcing, model, scales, np.asarray(n, dtype=np.float64))
    )
    obs = jax.tree_util.tree_map(float, values["observables"])
    keep = np.asarray(values["keep"])
    series = TimeSeries(
        times=np.asarray(trajectory.save_times)[keep],
        **{k: np.asarray(v)[keep] for k, v in values["series"].items()},
    )
    totals = [float(values["total_energy"])]
    totals += list(series.kinetic + series.elastic + series.dissipated + series.film_energy)
    energy_error = float(np.max(np.abs(np.asarray(totals) - 0.5)) / 0.5)
    physical = None
    if scales is not None:
        physical = obs.bubble_volume * float(scales.volume)
    message = status.message
    if status is Status.failed:
        message += f"; diffrax: {solver_message(trajectory.solver_result)}"
    if status is Status.contact:
        message += f" at t = {obs.t_end:.6g}, r = {obs.r_rim:.4g}"
    ok = status.ok
    nan = float("nan")
    if not ok:
        obs = eqx.tree_at(lambda o: [getattr(o, name) for name in _FAILED_NAN], obs, [nan] * len(_FAILED_NAN))
    return SimulationResult(
        status=status.name,
        message=message,
        n=float(n),
        stokes=float(values["stokes"]),
        t_end=obs.t_end,
        t_end_shifted=obs.t_end - initial_position,
        r=np.asarray(model.grid.centres),
        h=np.asarray(values["h"]),
        p=np.asarray(values["p"]),
        u=np.asarray(values["u"]),
        position=float(values["position"]),
        velocity=float(values["velocity"]),
        series=series,
        **{name: getattr(obs, name) for name in _FROM_OBSERVABLES},  # NaN volumes for a failed run
        energy_error=energy_error,
        steps_accepted=int(trajectory.steps_accepted),
        steps_rejected=int(trajectory.steps_rejected),
        neck_cells=neck_cells(values["h"]),
        scales=scales,
        bubble_volume_physical=physical if ok else None,
        observables=obs,
        film_model=film_model,
    )


def with_failure(result: SimulationResult, status: Status, detail: str) -> SimulationResult:
    """``result`` with a status that is not a success, and the NaN volumes every such run has
    (docs/model.md#system, events and statuses).

    Args:
        result: a run's result.
        status: the new status (not in ``SUCCESSES``).
        detail: appended to the status's message, after '; '.

    Returns:
        The ``SimulationResult`` with ``status``, the message ``status.message; detail``, NaN
        bubble volumes and dimple depth (also in ``observables``), no physical bubble volume.
    """
    nan = float("nan")
    obs = result.observables
    if obs is not None:
        obs = eqx.tree_at(lambda o: [getattr(o, name) for name in _FAILED_NAN], obs, [nan] * len(_FAILED_NAN))
    return dataclasses.replace(
        result,
        status=status.name,
        message=f"{status.message}; {detail}",
        bubble_volume=nan,
        dimple_depth=nan,
        bubble_volume_physical=None,
        observables=obs,
    )


_BOUNCE_MESSAGES = {
    Status.max_time: "t_max reached before the body separated or was captured; raise SolverConfig.t_max "
    "(or the stop time came before rebound onset)",
    Status.contact: "the gap closed (contact) before the body could leave the film: the film model has no "
    "solid contact to bounce from",
    Status.max_steps: "max_steps reached in the bounce; raise SolverConfig.max_steps (ehl-jax: --max-steps)",
}


def _bounce_series(trajectory: BounceTrajectory, forcing: Forcing, model: Discretisation) -> BounceSeries:
    times = np.concatenate([np.asarray(trajectory.approach_step_times), np.asarray(trajectory.step_times)])
    states = np.concatenate([np.asarray(trajectory.approach_step_states), np.asarray(trajectory.step_states)])
    keep = np.isfinite(times) & np.all(np.isfinite(states), axis=1)
    times, states = times[keep], states[keep]
    u = states[:, :-3]
    p = u @ np.asarray(model.kernel.inverse).T
    weights = np.asarray(model.grid.weights)
    return BounceSeries(
        times=times,
        position=states[:, -3],
        velocity=states[:, -2],
        kinetic=0.5 * states[:, -2] ** 2,
        elastic=2.0 * np.sum(weights * p * u, axis=1),
        dissipated=states[:, -1],
        film_energy=(
            np.asarray(jax.vmap(lambda y: film_energy(split_state(y), forcing, model))(jnp.asarray(states)))
            if forcing.film.compressible
            else np.zeros(len(times))
        ),
    )


@eqx.filter_jit
def _bounce_observables_compiled(trajectory, forcing, model):
    return bounce_observables(trajectory, forcing, model)


def build_bounce(
    trajectory: BounceTrajectory, forcing: Forcing, model: Discretisation, scales: Scales | None = None
) -> BounceResult:
    """Assemble the bounce's record (NumPy) from a raw bounce trajectory (docs/model.md#bounce).

    Args:
        trajectory: the output of ``solve_bounce``.
        forcing: the forcing of the run.
        model: the discretisation of the run.
        scales: the physical scene's scales, or None for a dimensionless run.

    Returns:
        The ``BounceResult``; NaN observables for a failed bounce, and a message naming the
        approach's status when the approach did not reach rebound.
    """
    status = Status(int(trajectory.status))
    values = jax.device_get(_bounce_observables_compiled(trajectory, forcing, model))
    values = jax.tree_util.tree_map(float, values)
    fields = {name: getattr(values, name) for name in values.__dataclass_fields__}
    ok = status in BOUNCE_SUCCESSES
    if not ok:
        fields = {name: float("nan") for name in fields}
    approach = Status(int(trajectory.approach.status))
    # where the approach did not reach rebound onset, its own status says why (the bounce never ran)
    message = _BOUNCE_MESSAGES.get(status, status.message) if approach is Status.rebound else approach.message
    if status is Status.failed:
        message += f"; diffrax: {solver_message(trajectory.solver_result)}"
    if approach is not Status.rebound:
        message = f"the approach ended in {approach.name}: {message}"
    physical = None
    if scales is not None and ok:
        physical = fields["min_pressure"] * float(scales.pressure)
    return BounceResult(
        status=status.name,
        message=message,
        **fields,
        stop_gap=float(trajectory.stop_gap),
        steps_accepted=int(trajectory.steps_accepted),
        steps_rejected=int(trajectory.steps_rejected),
        series=_bounce_series(trajectory, forcing, model),
        min_pressure_physical=physical,
        scales=scales,
    )
