"""From (n, St) to the grid and kernel of a run: the numerical model, built once, in numpy."""

from __future__ import annotations

import math

import equinox as eqx

from .._checks import AXIS_EXTENT, CONTACT_FRACTION, check_grid
from .._operators.grid import clustered_grid, uniform_grid
from .._operators.kernel import elastic_kernel
from .._operators.profiles import AbstractProfile
from .._runtime.precision import require_float64
from .dynamics import Discretisation

__all__ = [
    "GridConfig",
    "bounce_grid",
    "default_axis_fraction",
    "default_axis_width",
    "default_rim_width",
    "discretise",
    "dry_rim_radius",
    "explicit_grid",
    "outer_radius",
]


class GridConfig(eqx.Module):
    """The grid's choices (docs/model.md#grid); checked where a run builds it (``discretise``).

    The outer-gap cut: the domain ends where the undeformed gap f = r^n/2 reaches ``outer_gap``
    H, if that is inside ``r_out``, and never inside twice the dry contact radius,

        R_out = min(r_out, max(2 a(delta_max), (2 outer_gap)^(1/n))).

    Beyond it the film's pressure is below outer_gap^-3 of the contact's, yet its mobility h^3
    makes the system stiffest there (largest eigenvalue ~ St h^3 / dr^3; docs/benchmarks.md,
    "Speed against accuracy"). With 300 the cut acts for n > 3.57 only (R_out 4.9 at n = 4,
    2.9 at n = 6, 2.2 at n = 8).

    Attributes:
        n_cells: N, the number of ring cells (int, >= 16; the dense matrices must fit in memory).
        r_out: the outer radius before the outer-gap cut (units of L, > 0; default 6, as the
            paper; at least twice the dry contact radius).
        clustered: True: cells concentrated on the contact and its rim (``clustered_grid``);
            False: uniform, as the paper.
        rim_radius: the clustering's rim radius (units of L, > 0); None: the dry contact
            radius at the maximum dry indentation (``dry_rim_radius``).
        rim_width: the rim Lorentzian's half-width (units of L, > 0); None:
            ``default_rim_width(St)``.
        outer_gap: the undeformed gap where the domain ends (units of H, > 0); None keeps
            ``r_out``.
        axis_fraction: the axis part's share of the cells, in [0, 0.35) (taken out of the
            contact plateau's 0.35), for the peak pressure of sharp tips, which sits on the
            axis; 0 turns it off; None: ``default_axis_fraction(n)`` (0.2 for n <= 1.5, fading
            smoothly to none at n = 2; none for n >= 2, whose grid is the three-part one bit
            for bit).
        axis_width: the axis part's core a, in (0, 0.2] (units of L; the cells grow
            geometrically from about a ln(0.2 / a) / (N share) at the axis to r ~ 0.2); None:
            ``default_axis_width(n, N)``.
    """

    n_cells: int = 200
    r_out: float = 6.0
    clustered: bool = True
    rim_radius: float | None = None
    rim_width: float | None = None
    outer_gap: float | None = 300.0
    axis_fraction: float | None = None
    axis_width: float | None = None


def explicit_grid(grid: GridConfig, n: float, stokes: float) -> GridConfig:
    """The grid with the clustering's defaults written out, as ``discretise`` takes them.

    A clustered grid whose ``rim_radius``, ``rim_width``, ``axis_fraction`` or ``axis_width`` is
    None gets the default of (n, St) (``dry_rim_radius``, ``default_rim_width``,
    ``default_axis_fraction``, ``default_axis_width``): the same cells as ``grid``, but fixed, so
    that runs at shifted parameters (finite differences) keep them and a record of the grid
    says what was used. A uniform grid is returned as it is.

    Args:
        grid: the grid choices.
        n: the profile's (reference) exponent.
        stokes: the Stokes number St.

    Returns:
        The ``GridConfig`` with the four clustering fields set (the given ones kept).
    """
    if not grid.clustered:
        return grid
    fields = (grid.rim_radius, grid.rim_width, grid.axis_fraction, grid.axis_width)
    defaults = (
        dry_rim_radius(n),
        default_rim_width(stokes),
        default_axis_fraction(n),
        default_axis_width(n, grid.n_cells),
    )
    values = tuple(default if value is None else value for value, default in zip(fields, defaults))
    return eqx.tree_at(
        lambda g: (g.rim_radius, g.rim_width, g.axis_fraction, g.axis_width),
        grid,
        values,
        is_leaf=lambda x: x is None,
    )


def dry_rim_radius(n: float) -> float:
    """The dry contact radius a(delta_max(n)): where the neck forms at large St (docs/model.md#dry-contact).

    ``contact_radius(delta_max(n), n)`` of ehl_jax._operators.dry_contact, in Python floats
    (math): the grid is built from concrete values, without eager JAX programs.

    Args:
        n: the profile's (reference) exponent.

    Returns:
        a(delta_max) (units of L), a Python float.
    """
    n = float(n)
    kappa = math.sqrt(math.pi) * math.exp(math.lgamma(n / 2 + 1) - math.lgamma(n / 2 + 0.5))
    force_constant = (2 * n / (n + 1)) * (2 / kappa) ** (1 / n)
    delta = ((2 * n + 1) / (2 * n * force_constant)) ** (n / (2 * n + 1))
    return (2 * delta / kappa) ** (1 / n)


def default_rim_width(stokes: float) -> float:
    """The half-width of the rim clustering: 0.05 (1000 / St)^(1/3), clipped to [0.01, 0.3] (model.md#grid).

    0.05 at St = 1000, widening as the neck thickens at lower St (h_min ~ St^(-2/3), neck width
    ~ h_min^(1/2)).

    Args:
        stokes: St, the Stokes number (> 0).

    Returns:
        The half-width (units of L).
    """
    return min(0.3, max(0.01, 0.05 * (1000.0 / stokes) ** (1.0 / 3.0)))


AXIS_FRACTION = 0.2  # the axis part's share for the sharpest tips (n <= AXIS_FULL_EXPONENT)
AXIS_FULL_EXPONENT = 1.5  # at and below it the full axis part; none from n = 2 (the paraboloid) up
AXIS_CORE = 1e-3  # a at 200 cells and below (units of L); a grows with N above 200
AXIS_RATIO = 1.55  # the most the axis grading lets neighbouring cells differ (binds below 61 cells only)


def _axis_ramp(n: float) -> float:
    """1 for n <= AXIS_FULL_EXPONENT, 0 for n >= 2, a smoothstep (C^1) between; 0 below 1e-9
    (a share of 2e-10, under a millionth of a cell), so that an exponent a rounding error below 2
    (a fitted table's) keeps the three-part grid instead of an axis core rounded onto its extent."""
    x = min(1.0, max(0.0, (2.0 - float(n)) / (2.0 - AXIS_FULL_EXPONENT)))
    ramp = x * x * (3.0 - 2.0 * x)
    return ramp if ramp >= 1e-9 else 0.0


def default_axis_fraction(n: float) -> float:
    """Share of the cells given to the clustering's axis part (docs/model.md#grid).

    Sharp tips put their peak pressure on the axis as a near-cusp (in dry contact p(0) - p(r)
    ~ r^(n - 1)), rounded off only where the gap doubles, far inside the three-part grid's first
    cell. At n = 2 the peak is flat on the axis, and for n > 2 it sits off the axis towards the
    rim, where the three-part grid resolves it (docs/benchmarks.md, "The peak pressure where it
    sits: the grid's axis part").

    Args:
        n: the profile's (reference) exponent.

    Returns:
        AXIS_FRACTION (0.2) for n <= AXIS_FULL_EXPONENT (1.5), a smoothstep (C^1 in n) down to
            0 at n = 2, and exactly 0 for n >= 2.
    """
    return AXIS_FRACTION * _axis_ramp(n)


def default_axis_width(n: float, n_cells: int) -> float:
    """Core a of the axis part (units of L), whose cells grow geometrically from about
    a ln(b / a) / (N share) at the axis up to r ~ b = AXIS_EXTENT.

    Args:
        n: the profile's (reference) exponent.
        n_cells: N, the number of cells.

    Returns:
        a = AXIS_CORE max(1, N / 200) for n <= 1.5 (widened below 61 cells so that the
            grading's ratio exp(ln(b / a) / (N share)) stays under AXIS_RATIO), rising
            geometrically to b as n -> 2 in step with the share, so that the grading's ratio
            stays that of the sharpest tips: 1.14 at 200 cells, 1.51 at 64. The first cell is
            then 1.4e-4 L at 200 cells, 1.2e-4 at 400, 1.0e-4 at 800, 3e-4 at 100 and 5e-4 at
            64 (n <= 1.5).

    The first cell is kept from shrinking below ~1e-4 L as N grows: the pressure is read from
    the displacement through the inverse elastic kernel, whose norm grows like 1 / (first
    cell), and much finer first cells put spurious pressures on the axis cells of the
    interpolated saved and end states (docs/benchmarks.md, "The peak pressure where it sits").
    """
    core = max(
        AXIS_CORE * max(1.0, n_cells / 200.0),
        AXIS_EXTENT * math.exp(-math.log(AXIS_RATIO) * n_cells * AXIS_FRACTION),
    )
    return AXIS_EXTENT * (core / AXIS_EXTENT) ** _axis_ramp(n)


BOUNCE_AXIS_CORE = 2e-3  # the bounce grid's axis core a up to 400 cells (units of L); a ~ N above
BOUNCE_AXIS_MIN_CELLS = 200  # below it the default grid: the axis part's share costs the rest cells


def bounce_grid(n: float, stokes: float, n_cells: int = 200) -> GridConfig:
    """The grid of a bounce that reads its suction peak: the default one with the axis part on.

    After the contact ends the film re-opens from the axis and the bounce's lowest pressure
    (``min_pressure``) sits in the first cell, for blunt tips too (n = 2, 3, 4 at St = 100 and
    1000), where the three-part grid of n >= 2 has its plateau's wide cells: there the peak
    deepens as the first cell shrinks. This grid gives the axis part the share AXIS_FRACTION
    (0.2) with the core a = BOUNCE_AXIS_CORE max(1, N / 400) (first cell 2.4e-4 L at 200 cells,
    1.2e-4 at 400), or ``default_axis_width(n, N)`` where that is finer (n <= 1.5: the default
    grid itself). Below BOUNCE_AXIS_MIN_CELLS (200) cells it is the default grid: the share
    taken from the contact and the rim cost a 64-cell bounce (n = 2, St = 1000) its accuracy
    (docs/benchmarks.md). The measured convergence of
    the peak and the change of e and the contact time are in docs/benchmarks.md, "The bounce's
    suction peak" (model.md#grid).

    Args:
        n: the profile's (reference) exponent (> 0).
        stokes: the Stokes number St (> 0); the rim part's width, as the default grid's.
        n_cells: N, the number of cells (int, >= 16).

    Returns:
        A ``GridConfig`` with ``axis_fraction`` and ``axis_width`` set, the other fields the
            defaults (``explicit_grid`` writes out the rim's).

    Raises:
        ValueError: if n or stokes is not a positive finite number.
    """
    for name, value in (("n", n), ("stokes", stokes)):
        try:
            ok = math.isfinite(float(value)) and float(value) > 0
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise ValueError(f"{name}={value!r}: must be a positive finite number")
    if n_cells < BOUNCE_AXIS_MIN_CELLS:
        return GridConfig(n_cells=n_cells)
    core = BOUNCE_AXIS_CORE * max(1.0, n_cells / 400.0)
    grading = AXIS_EXTENT * math.exp(-math.log(AXIS_RATIO) * n_cells * AXIS_FRACTION)
    core = max(min(core, default_axis_width(float(n), n_cells)), grading)
    return GridConfig(n_cells=n_cells, axis_fraction=AXIS_FRACTION, axis_width=core)


def outer_radius(grid_config: GridConfig, n: float) -> float:
    """R_out of a run: min(r_out, max(2 a(delta_max), (2 outer_gap)^(1/n))) (see ``GridConfig``).

    Args:
        grid_config: the grid's fields (``r_out``, ``outer_gap``).
        n: the profile's (reference) exponent.

    Returns:
        R_out (units of L), a Python float; ``r_out`` when ``outer_gap`` is None.

    Raises:
        ValueError: if ``outer_gap`` is not a positive finite number or None.
    """
    if grid_config.outer_gap is None:
        return float(grid_config.r_out)
    if not (math.isfinite(grid_config.outer_gap) and grid_config.outer_gap > 0):
        raise ValueError(f"outer_gap={grid_config.outer_gap!r}: must be a positive number (in H) or None")
    truncated = max(2.0 * dry_rim_radius(n), (2.0 * grid_config.outer_gap) ** (1.0 / n))
    return float(min(grid_config.r_out, truncated))


def discretise(grid_config: GridConfig, shape, stokes: float, scales=None) -> Discretisation:
    """Grid and elastic kernel for a run at concrete (profile or n, St).

    The clustering and the outer-gap cut use the profile's reference exponent; a profile defined
    only up to some radius (a table) ends the domain there.

    Args:
        grid_config: the grid's fields (``GridConfig``).
        shape: the tip (an ``AbstractProfile``) or a power-law exponent n.
        stokes: the Stokes number St (dimensionless).
        scales: the scene's ``Scales``, to put a table's last radius in units of L (needed for a
            profile with an ``outer_limit``).

    Returns:
        The ``Discretisation`` (the grid and its elastic kernel).

    Raises:
        ValueError: bad grid fields or a grid too large for the memory (``check_grid``); an
            ``r_out`` below twice the dry contact radius; a bad ``outer_gap``; a profile table
            that ends inside twice the dry contact radius.
        RuntimeError: JAX is not in float64 (``ehl_jax.enable_float64``).
    """
    require_float64("discretise")
    limit = None
    if isinstance(shape, AbstractProfile):
        if shape.outer_limit() is not None:
            limit = shape.outer_limit() / float(scales.radius)
        shape = shape.reference_exponent
    n = float(shape)
    check_grid(grid_config)
    rim = grid_config.rim_radius if grid_config.rim_radius is not None else dry_rim_radius(n)
    if not math.isfinite(grid_config.r_out) or grid_config.r_out < 2 * dry_rim_radius(n):
        raise ValueError(
            f"r_out={grid_config.r_out!r}: too small for the contact; need r_out >= "
            f"{2 * dry_rim_radius(n):.3g} (twice the dry contact radius at n={n})"
        )
    r_out = outer_radius(grid_config, n)
    if limit is not None and limit < r_out:
        if limit < 2 * dry_rim_radius(n):
            raise ValueError(
                f"profile: the table ends at r = {limit:.3g} L, inside the contact; it must reach at least "
                f"{2 * dry_rim_radius(n):.3g} L = {2 * dry_rim_radius(n) * float(scales.radius):.4g} m "
                "(twice the dry contact "
                "radius)"
            )
        r_out = limit
    if grid_config.clustered:
        width = grid_config.rim_width if grid_config.rim_width is not None else default_rim_width(stokes)
        axis = (
            grid_config.axis_fraction if grid_config.axis_fraction is not None else default_axis_fraction(n)
        )
        core = (
            grid_config.axis_width
            if grid_config.axis_width is not None
            else default_axis_width(n, grid_config.n_cells)
        )
        grid = clustered_grid(
            grid_config.n_cells,
            r_out,
            r_rim=rim,
            rim_width=width,
            contact_fraction=CONTACT_FRACTION - axis,
            axis_fraction=axis,
            axis_width=core,
            axis_extent=AXIS_EXTENT,
        )
    else:
        grid = uniform_grid(grid_config.n_cells, r_out)
    return Discretisation(grid, elastic_kernel(grid))
