"""From (n, St) to the grid and kernel of a run: the numerical model, built once, in numpy."""

from __future__ import annotations

import math

import equinox as eqx

from ._checks import check_grid
from ._dynamics import Discretisation
from ._profiles import AbstractProfile
from ._grid import clustered_grid, uniform_grid
from ._kernel import elastic_kernel

__all__ = ["GridConfig", "discretise", "dry_rim_radius", "default_rim_width", "outer_radius"]


class GridConfig(eqx.Module):
    """Grid choices. n_cells N (>= 16), r_out R_out (default 6, as the paper), clustered
    (True: cells concentrated on the contact and its rim; False: uniform, as the paper),
    rim_radius and rim_width of the clustering (None: from the dry contact and St).

    outer_gap: the domain ends where the undeformed gap f = r^n/2 reaches this many H, if
    that is inside r_out (never inside twice the dry contact radius); None keeps r_out. Beyond
    it the film's pressure is below outer_gap^-3 of the contact's, yet its mobility h^3 makes
    the system stiffest there (largest eigenvalue ~ St h^3 / dr^3: 3e22 at n = 8 with
    R_out = 6, where every implicit step failed). With 300 the truncation acts for n > 3.57
    only (R_out 4.9 at n = 4, 2.9 at n = 6, 2.2 at n = 8); at n = 6, St = 1000, 200 cells it
    moved the bubble volume by 1e-4 (relative) and took a quarter fewer steps.
    """

    n_cells: int = 200
    r_out: float = 6.0
    clustered: bool = True
    rim_radius: float | None = None
    rim_width: float | None = None
    outer_gap: float | None = 300.0


def dry_rim_radius(n: float) -> float:
    """Dry contact radius at the maximum dry indentation: where the neck forms at large St.

    ``contact_radius(delta_max(n), n)`` of ehl_jax._dry_contact in Python floats (math): the
    grid is built from concrete values, and a dozen eager JAX programs cost a warm command line
    0.1-0.25 s."""
    n = float(n)
    kappa = math.sqrt(math.pi) * math.exp(math.lgamma(n / 2 + 1) - math.lgamma(n / 2 + 0.5))
    force_constant = (2 * n / (n + 1)) * (2 / kappa) ** (1 / n)
    delta = ((2 * n + 1) / (2 * n * force_constant)) ** (n / (2 * n + 1))
    return (2 * delta / kappa) ** (1 / n)


def default_rim_width(stokes: float) -> float:
    """Half-width of the rim clustering: 0.05 at St = 1000, widening as the neck thickens
    at lower St (h_min ~ St^(-2/3), neck width ~ h_min^(1/2))."""
    return min(0.3, max(0.01, 0.05 * (1000.0 / stokes) ** (1.0 / 3.0)))


def outer_radius(grid_config: GridConfig, n: float) -> float:
    """R_out of a run: r_out, or where r^n/2 = outer_gap if that is smaller (see GridConfig)."""
    if grid_config.outer_gap is None:
        return float(grid_config.r_out)
    if not (math.isfinite(grid_config.outer_gap) and grid_config.outer_gap > 0):
        raise ValueError(f"outer_gap={grid_config.outer_gap!r}: must be a positive number (in H) or None")
    truncated = max(2.0 * dry_rim_radius(n), (2.0 * grid_config.outer_gap) ** (1.0 / n))
    return float(min(grid_config.r_out, truncated))


def discretise(grid_config: GridConfig, shape, stokes: float, scales=None) -> Discretisation:
    """Grid and elastic kernel for a run at concrete (profile or n, St). Raises ValueError on
    bad fields or a grid too large for the memory (``check_grid``). The clustering and the outer-gap cut use the profile's reference exponent; a
    profile defined only up to some radius (a table) ends the domain there (``scales``: the
    scene's, to put that radius in units of L)."""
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
                f"{2 * dry_rim_radius(n):.3g} L = {2 * dry_rim_radius(n) * float(scales.radius):.4g} m (twice the dry contact radius)"
            )
        r_out = limit
    if grid_config.clustered:
        width = grid_config.rim_width if grid_config.rim_width is not None else default_rim_width(stokes)
        grid = clustered_grid(grid_config.n_cells, r_out, r_rim=rim, rim_width=width)
    else:
        grid = uniform_grid(grid_config.n_cells, r_out)
    return Discretisation(grid, elastic_kernel(grid))
