"""A model no bigger than the scene needs: grid and tolerances from (n, St) and an accuracy,
and the dry shortcut where the film no longer matters (docs/model.md#resolution).

Grid. The bubble-volume error of the clustered grid falls like N^-2.5 and grows with St (the
neck thins, h_min ~ St^(-2/3)). The rule

    N = 130 (St / 1000)^(1/3) (accuracy / 0.01)^(-0.4),   clipped to [32, 800], rounded up to 8,

covers the measured grid errors with a margin (docs/benchmarks.md, "Speed against accuracy"
and "Notes moved from the code"; validated by benchmarks/studies/auto_resolution.py).

Tolerance. The tolerance error of the bubble volume is about 3 rtol, so rtol = atol =
accuracy / 30, clipped to [1e-7, 1e-6]: the default solver (Rodas4) is safe at 1e-6 and below
only (docs/benchmarks.md), so every accuracy above 3e-5 runs at 1e-6.

Dry shortcut. For large St the film changes the time to rebound by little: the relative change
of t_end against dry contact mechanics is bounded by the measured 0.02 (St / 100)^(-0.35) for
n in [1.5, 8] and St in [100, 1e4] (docs/benchmarks.md). Where that bound is below the
requested accuracy and only dry quantities are asked for (t_end, the maximum indentation, the
contact radius and force at it), ``resolve`` answers from dry contact mechanics without a
simulation and says so. The bubble has no dry counterpart: it always needs the film.

Refinement. ``simulate_refined`` (``refine_grid`` for any run) reruns a scene on finer grids
while its end-state neck spans fewer than ``NECK_CELLS_MIN`` cells, the cells scaled by
max(1.5, REFINE_MARGIN NECK_CELLS_MIN / neck_cells) and rounded up to 8, up to ``max_cells``
and the memory; a run that ends in ``contact`` is run once more on a grid 1.5 times finer and
its contact time and radius compared. Where the finest grid allowed leaves the neck unresolved or
the contact unconverged, the result has the status ``under_resolved`` (not a success).
"""

from __future__ import annotations

import dataclasses
import math
import time

import equinox as eqx

from ._checks import available_memory, check_count, check_exponent, check_positive, dense_bytes
from ._model.discretise import GridConfig
from ._names import LARGE_GRID, LARGE_GRID_MAX_STEPS, MAX_STEPS, REFINE_MAX_CELLS, default_max_steps
from ._operators import dry_contact as dry_contact
from ._results import NECK_CELLS_MIN, SimulationResult, with_failure
from ._simulate import simulate, simulate_dimensionless
from ._solve import SolverConfig
from ._status import Status

__all__ = [
    "auto_resolution",
    "DryImpact",
    "dry_impact",
    "film_effect_on_rebound_time",
    "resolve",
    "uses_dry_shortcut",
    "GridTrial",
    "Refinement",
    "refine_grid",
    "simulate_refined",
    "DRY_QUANTITIES",
    "FILM_QUANTITIES",
]

DRY_QUANTITIES = ("t_end", "u_center", "contact_radius", "max_force")
FILM_QUANTITIES = ("bubble_volume", "dimple_depth", "h_min")


def _check_accuracy(accuracy) -> float:
    accuracy = check_positive("accuracy", accuracy)
    if accuracy >= 1.0:
        raise ValueError(f"accuracy={accuracy!r}: a relative accuracy must be < 1 (0.01 is 1 %)")
    return accuracy


def auto_resolution(n, stokes, accuracy: float = 0.01) -> tuple[GridConfig, SolverConfig]:
    """The grid and tolerances for a bubble volume within ``accuracy`` at (n, St) (docs/model.md#resolution).

        N = 130 (St / 1000)^(1/3) (accuracy / 0.01)^(-0.4), clipped to [32, 800], rounded up to 8;
        rtol = atol = accuracy / 30, clipped to [1e-7, 1e-6];

    ``max_steps`` 16384 above 400 cells, 4096 otherwise.

    Args:
        n (float): the profile exponent (dimensionless, in [1, 16]).
        stokes (float): St (dimensionless, > 0).
        accuracy: the requested relative accuracy of the bubble volume (in (0, 1); 0.01 is 1 %).

    Returns:
        (GridConfig(n_cells=N), SolverConfig(rtol, atol, max_steps)).

    Raises:
        ValueError: naming the parameter, if ``n`` is outside [1, 16], ``stokes`` is not > 0 or
            ``accuracy`` is not in (0, 1).
    """
    check_exponent(n)
    stokes = check_positive("stokes", stokes)
    accuracy = _check_accuracy(accuracy)
    cells = 130.0 * (stokes / 1000.0) ** (1.0 / 3.0) * (accuracy / 0.01) ** (-0.4)
    cells = int(8 * math.ceil(min(800.0, max(32.0, cells)) / 8))
    tol = min(1e-6, max(1e-7, accuracy / 30.0))
    return GridConfig(n_cells=cells), SolverConfig(
        rtol=tol, atol=tol, max_steps=LARGE_GRID_MAX_STEPS if cells > LARGE_GRID else MAX_STEPS
    )


def film_effect_on_rebound_time(stokes) -> float:
    """The bound 0.02 (St / 100)^(-0.35) on |t_end / t_end(dry) - 1| (docs/model.md#resolution).

    An empirical bound, valid for 1.5 <= n <= 8 and 100 <= St <= 1e4.

    Args:
        stokes: St (dimensionless, > 0).

    Returns:
        The bound (dimensionless), a Python float.

    Raises:
        ValueError: if ``stokes`` is not > 0.
    """
    return 0.02 * (check_positive("stokes", stokes) / 100.0) ** (-0.35)


class DryImpact(eqx.Module):
    """Dry contact mechanics' answer at rebound onset, with why it was given (docs/model.md#resolution).

    Dimensionless, in the solver scaling (model.md#dry-contact).

    Attributes:
        n: the profile exponent.
        stokes: St.
        t_end: D(0) + t*, the time of rebound onset (units of T).
        u_center: delta_max, the maximum dry indentation (units of H).
        contact_radius: a(delta_max) (units of L).
        max_force: F(delta_max) (solver units).
        film_effect_bound: the bound on the film's relative change of t_end
            (``film_effect_on_rebound_time``).
        status: 'dry_shortcut'.
        message: why the dry answer was given.
    """

    n: float
    stokes: float
    t_end: float
    u_center: float
    contact_radius: float
    max_force: float
    film_effect_bound: float
    status: str = "dry_shortcut"
    message: str = ""


def dry_impact(n, stokes, initial_position: float = 1.0) -> DryImpact:
    """Rebound onset of the dry impact: t_end = D(0) + t*, u(0) = delta_max, a and F at it
    (model.md#dry-contact).

    Args:
        n: the profile exponent (dimensionless, in [1, 16]).
        stokes: St (dimensionless, > 0), for the bound and the message.
        initial_position: D(0), the starting gap (units of H).

    Returns:
        The ``DryImpact``.

    Raises:
        ValueError: if ``n`` is outside [1, 16] or ``stokes`` is not > 0.
    """
    n = check_exponent(n)
    delta = float(dry_contact.delta_max(n))
    bound = film_effect_on_rebound_time(stokes)
    return DryImpact(
        n=n,
        stokes=float(stokes),
        t_end=initial_position + float(dry_contact.time_to_max_compression(n)),
        u_center=delta,
        contact_radius=float(dry_contact.contact_radius(delta, n)),
        max_force=float(dry_contact.force(delta, n)),
        film_effect_bound=bound,
        message=(
            f"dry contact mechanics: the film changes t_end by less than {bound:.2g} at "
            f"St = {float(stokes):.4g}"
        ),
    )


def uses_dry_shortcut(n, stokes, accuracy: float = 0.01, quantities=("bubble_volume",)) -> bool:
    """Whether ``resolve`` answers from dry contact mechanics (docs/model.md#resolution).

    True when 1.5 <= n <= 8, St >= 100, every requested quantity is a dry one and
    ``film_effect_on_rebound_time(St)`` < ``accuracy``. The u(0) of blunt tips (n > 2) converges
    to the dry delta_max much more slowly than t_end (docs/benchmarks.md), so u_center counts as
    dry only for n <= 2.

    Args:
        n: the profile exponent (dimensionless, in [1, 16]).
        stokes: St (dimensionless, > 0).
        accuracy: the requested relative accuracy (in (0, 1)).
        quantities: the quantities asked for, among ``DRY_QUANTITIES`` and ``FILM_QUANTITIES``.

    Returns:
        Whether the dry shortcut applies.

    Raises:
        ValueError: naming the parameter, if ``n``, ``stokes`` or ``accuracy`` is out of range,
            or ``quantities`` holds an unknown name.
    """
    n = check_exponent(n)
    stokes = check_positive("stokes", stokes)
    accuracy = _check_accuracy(accuracy)
    allowed = DRY_QUANTITIES + FILM_QUANTITIES
    unknown = [q for q in quantities if q not in allowed]
    if unknown:
        raise ValueError(f"quantities={tuple(quantities)!r}: unknown {unknown}; allowed are {allowed}")
    dry = [q for q in DRY_QUANTITIES if q != "u_center" or n <= 2.0]
    within_map = 1.5 <= n <= 8.0 and stokes >= 100.0
    return within_map and all(q in dry for q in quantities) and film_effect_on_rebound_time(stokes) < accuracy


def resolve(n, stokes, accuracy: float = 0.01, quantities=("bubble_volume",)) -> SimulationResult | DryImpact:
    """The cheapest answer within ``accuracy``: dry contact mechanics or a simulation (model.md#resolution).

    Dry contact mechanics (``dry_impact``) when ``uses_dry_shortcut``, else
    ``simulate_dimensionless`` on ``auto_resolution``'s grid and tolerances.

    Args:
        n (float): the profile exponent (dimensionless, in [1, 16]).
        stokes (float): St (dimensionless, > 0).
        accuracy: the requested relative accuracy (in (0, 1); 0.01 is 1 %).
        quantities (Sequence[str]): the quantities asked for, among ``DRY_QUANTITIES`` ('t_end', 'u_center',
            'contact_radius', 'max_force') and ``FILM_QUANTITIES`` ('bubble_volume',
            'dimple_depth', 'h_min').

    Returns:
        A ``DryImpact`` or a ``SimulationResult``.

    Raises:
        ValueError: naming the parameter, if an input is out of range or a quantity unknown.
    """
    if uses_dry_shortcut(n, stokes, accuracy, quantities):
        return dry_impact(n, stokes)
    grid, config = auto_resolution(n, stokes, accuracy)
    return simulate_dimensionless(n, stokes, grid=grid, config=config)


# --- refinement ----------------------------------------------------------------------------------
# the margin on NECK_CELLS_MIN / neck_cells (the neck does not widen in proportion to N on the
# clustered grid), the smallest refinement, and the default cap
REFINE_MARGIN = 1.25
REFINE_MIN_FACTOR = 1.5
MAX_CELLS = REFINE_MAX_CELLS


class GridTrial(eqx.Module):
    """One run of a refinement (``Refinement``): its grid and what it measured (docs/model.md#resolution).

    Attributes:
        cells: N, the grid's cells.
        neck_cells: the end state's cells with h <= 2 h_min (``SimulationResult.neck_cells``).
        wall_s: the run's wall time [s] (its compilation included).
        status: the run's status.
        t_end: its end time (units of T).
        h_min: its minimum end gap (units of H).
        r_rim: the radius of the minimum gap (units of L; where a contact touched).
        bubble_volume: its bubble volume (units of H L^2; NaN for a run that did not succeed).
    """

    cells: int
    neck_cells: int
    wall_s: float
    status: str
    t_end: float
    h_min: float
    r_rim: float
    bubble_volume: float

    def as_dict(self) -> dict:
        """The fields as a dict of plain numbers and strings (result.json's ``refinement``)."""
        return {field.name: getattr(self, field.name) for field in dataclasses.fields(self)}


class Refinement(eqx.Module):
    """The grids a refinement ran, in order, and how it ended (docs/model.md#resolution).

    Attributes:
        trials: one ``GridTrial`` per run, coarsest first; the last is the result's.
        resolved: whether the last run's neck spans ``NECK_CELLS_MIN`` cells or more and, for a
            contact, its time and radius moved by at most ``accuracy`` from the previous grid (a
            run that failed (max_steps, ...) counts as resolved: a finer grid does not mend it).
        message: why it stopped refining, one sentence.
        max_cells: the cap on the cells (the smaller of the argument and the memory's).
        accuracy: the relative change of the contact's time and radius accepted.
    """

    trials: tuple
    resolved: bool
    message: str
    max_cells: int
    accuracy: float

    @property
    def cells(self) -> tuple:
        """The cells of each run, in order."""
        return tuple(trial.cells for trial in self.trials)

    @property
    def refined(self) -> bool:
        """Whether more than one grid was run."""
        return len(self.trials) > 1

    @property
    def lines(self) -> tuple:
        """One sentence per step to a finer grid, e.g. 'refined: 200 -> 408 cells (the neck spanned
        3 cells, fewer than 12)'; empty when one grid was run."""
        out = []
        for before, after in zip(self.trials, self.trials[1:]):
            if before.neck_cells < NECK_CELLS_MIN:
                why = f"the neck spanned {before.neck_cells} cell(s), fewer than {NECK_CELLS_MIN}"
            else:
                why = f"a {before.status}: its time and radius checked on a finer grid"
            out.append(f"refined: {before.cells} -> {after.cells} cells ({why})")
        return tuple(out)

    def as_dict(self) -> dict:
        """The record as plain JSON-ready values: ``trials`` (a list of ``GridTrial.as_dict``) and
        the other fields."""
        return dict(
            trials=[trial.as_dict() for trial in self.trials],
            resolved=self.resolved,
            message=self.message,
            max_cells=self.max_cells,
            accuracy=self.accuracy,
        )


def _round8(cells: float) -> int:
    return int(8 * math.ceil(cells / 8))


def _memory_cells(scenes: int, parameters: int) -> int | None:
    """The most cells (a multiple of 8) whose dense matrices fit in the available memory, or None
    where it is unknown (``ehl_jax._checks.check_memory``'s rule)."""
    available = available_memory()
    if available is None:
        return None
    per = 8 * (10 + 2 * parameters) * scenes  # dense_bytes = per (N + 3)^2
    cells = int(math.isqrt(max(available // per, 0))) - 3
    cells -= cells % 8
    while cells > 8 and dense_bytes(cells, scenes=scenes, parameters=parameters) > available:
        cells -= 8
    return cells


def _relative(a: float, b: float) -> float:
    return abs(b - a) / abs(a) if a else abs(b - a)


def refine_grid(
    run,
    grid: GridConfig | None = None,
    *,
    max_cells: int = MAX_CELLS,
    accuracy: float = 0.01,
    parameters: int = 0,
) -> tuple[SimulationResult, Refinement]:
    """Run on ``grid``, then on finer grids until the neck is resolved (docs/model.md#resolution).

    While the end state's neck spans fewer than ``NECK_CELLS_MIN`` cells the run is repeated on

        N' = N max(1.5, 1.25 NECK_CELLS_MIN / neck_cells),  rounded up to 8,

    cells (at most ``max_cells`` and the memory's limit, ``ehl_jax._checks.check_memory``). A run
    that ends in ``contact`` is compared with the previous grid's contact (or, if it is the first,
    run once more on 1.5 N): where t_end or r_rim (the contact radius) moved by more than
    ``accuracy`` (relative) it is refined again. A run that fails (max_steps, failed, ...) ends
    the refinement with its own status: a finer grid does not mend it. Where the cap stops the refinement
    before the neck is resolved or the contact converged, the result gets the status
    ``under_resolved`` (not a success: ``ok`` False, NaN volumes; the message gives the neck's
    cells or both grids' values). A run that is resolved on ``grid`` (a rebound) costs exactly
    that one run.

    Args:
        run (Callable): ``run(grid)`` runs the scene on a ``GridConfig`` and returns its
            ``SimulationResult``; called once per grid.
        grid: the starting grid (None: ``GridConfig()``, 200 clustered cells); the finer grids are
            copies with ``n_cells`` changed.
        max_cells: the most cells a run may have (an int >= the starting grid's cells).
        accuracy: the relative change of a contact's time and radius accepted between grids (in
            (0, 1)).
        parameters: the forward-mode tangents each run carries, for the memory's limit.

    Returns:
        (result, refinement): the last run's ``SimulationResult`` (status ``under_resolved``
            where the cap left it unresolved) and the ``Refinement`` record of every grid run.

    Raises:
        ValueError: naming the parameter, if ``max_cells`` is not an integer at least the starting
            grid's cells, or ``accuracy`` is not in (0, 1).
    """
    grid = GridConfig() if grid is None else grid
    accuracy = _check_accuracy(accuracy)
    max_cells = check_count("max_cells", max_cells, minimum=grid.n_cells)
    memory = _memory_cells(1, parameters)
    cap = max_cells if memory is None else min(max_cells, max(memory, grid.n_cells))
    trials: list[GridTrial] = []
    results: list[SimulationResult] = []
    current = grid
    while True:
        start = time.perf_counter()
        result = run(current)
        wall_s = time.perf_counter() - start
        trials.append(
            GridTrial(
                cells=int(current.n_cells),
                neck_cells=int(result.neck_cells),
                wall_s=float(wall_s),
                status=result.status,
                t_end=float(result.t_end),
                h_min=float(result.h_min),
                r_rim=float(result.r_rim),
                bubble_volume=float(result.bubble_volume),
            )
        )
        results.append(result)
        cells = int(current.n_cells)
        if not result.ok:
            return result, Refinement(tuple(trials), True, f"ended {result.status}", cap, accuracy)
        if result.under_resolved:
            factor = max(REFINE_MIN_FACTOR, REFINE_MARGIN * NECK_CELLS_MIN / max(result.neck_cells, 1))
            why = (
                f"the neck spans {result.neck_cells} cell(s) of {cells}, fewer than {NECK_CELLS_MIN}, "
                f"on the finest grid allowed (max_cells {cap})"
            )
        elif result.status == Status.contact.name:
            previous = results[-2] if len(results) > 1 else None
            if previous is not None and previous.status == Status.contact.name:
                changes = _relative(previous.t_end, result.t_end), _relative(previous.r_rim, result.r_rim)
                if max(changes) <= accuracy:
                    said = (
                        f"contact converged: t_end and r_rim within {accuracy:g} of {len(previous.r)} cells'"
                    )
                    return result, Refinement(tuple(trials), True, said, cap, accuracy)
                why = (
                    f"the contact is not converged on the finest grid allowed (max_cells {cap}): "
                    f"t_end {previous.t_end:.6g} on {len(previous.r)} cells, {result.t_end:.6g} on {cells} "
                    f"({changes[0]:.3g} relative); r_rim {previous.r_rim:.6g}, {result.r_rim:.6g} "
                    f"({changes[1]:.3g}); accuracy {accuracy:g}"
                )
            else:
                why = (
                    f"the contact at t_end {result.t_end:.6g}, r_rim {result.r_rim:.6g} on {cells} cells "
                    f"could not be checked on a finer grid (max_cells {cap})"
                )
            factor = REFINE_MIN_FACTOR
        else:
            said = f"resolved: the neck spans {result.neck_cells} cells of {cells}"
            return result, Refinement(tuple(trials), True, said, cap, accuracy)
        finer = min(_round8(cells * factor), cap)
        if finer <= cells:
            failed = with_failure(result, Status.under_resolved, why)
            return failed, Refinement(tuple(trials), False, why, cap, accuracy)
        current = dataclasses.replace(current, n_cells=finer)


def simulate_refined(
    scene,
    stokes=None,
    *,
    grid: GridConfig | None = None,
    config: SolverConfig | None = None,
    film=None,
    max_cells: int = MAX_CELLS,
    accuracy: float = 0.01,
    until: str = "rebound",
    stop_time: float | None = None,
    stop_gap: float | None = None,
) -> tuple[SimulationResult, Refinement]:
    """``simulate`` (or ``simulate_dimensionless``) on finer grids until the neck is resolved
    (``refine_grid``; docs/model.md#resolution).

    Each grid runs with ``config``, its ``max_steps`` raised to ``default_max_steps`` of the grid
    (16384 above 400 cells) where that is larger.

    Args:
        scene (Scene | float | PowerLaw): the physical ``Scene``, or the exponent n (a float in
            [1, 16] or a ``PowerLaw``) of a dimensionless run with ``stokes``.
        stokes (float): St of a dimensionless run (> 0); None with a ``Scene``.
        grid: the starting grid (None: 200 clustered cells).
        config: the ``SolverConfig`` (None: the default).
        film (AbstractFilm | None): the film model (None: incompressible), as for ``simulate``.
        max_cells: the most cells a run may have (an int >= the starting grid's; default 1600).
        accuracy: the relative change of a contact's time and radius accepted between grids (in
            (0, 1); default 0.01).
        until: 'rebound' or 'separation' (the neck is the approach's end state either way).
        stop_time: ends the bounce at this time, or None (as for ``simulate``).
        stop_gap: ends the bounce at this position, or None (as for ``simulate``).

    Returns:
        (result, refinement): the last run's ``SimulationResult`` (status ``under_resolved``
            where ``max_cells`` left it unresolved) and the ``Refinement`` of every grid run.

    Raises:
        ValueError: naming the parameter, for a bad scene, stokes (given with a ``Scene`` or
            missing without one), grid, configuration, film, stop, ``max_cells`` or ``accuracy``.
    """
    from ._model.scales import Scene

    physical = isinstance(scene, Scene)
    if physical and stokes is not None:
        raise ValueError(f"stokes={stokes!r}: only for a dimensionless run (the Scene gives St)")
    if not physical and stokes is None:
        raise ValueError("stokes: needed for a dimensionless run (scene is the exponent n)")
    config = SolverConfig() if config is None else config
    stops = dict(until=until, stop_time=stop_time, stop_gap=stop_gap, film=film)

    def run(grid_n: GridConfig) -> SimulationResult:
        steps = max(int(config.max_steps), default_max_steps(grid_n.n_cells, float(config.rtol)))
        on = config if steps == config.max_steps else dataclasses.replace(config, max_steps=steps)
        if physical:
            return simulate(scene, config=on, grid=grid_n, **stops)
        return simulate_dimensionless(scene, stokes, config=on, grid=grid_n, **stops)

    return refine_grid(run, grid, max_cells=max_cells, accuracy=accuracy)
