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
"""

from __future__ import annotations

import math

import equinox as eqx

from ._checks import check_exponent, check_positive
from ._model.discretise import GridConfig
from ._names import LARGE_GRID, LARGE_GRID_MAX_STEPS, MAX_STEPS
from ._operators import dry_contact as dry_contact
from ._results import SimulationResult
from ._simulate import simulate_dimensionless
from ._solve import SolverConfig

__all__ = [
    "auto_resolution",
    "DryImpact",
    "dry_impact",
    "film_effect_on_rebound_time",
    "resolve",
    "uses_dry_shortcut",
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
