"""From (n, St) to the grid and kernel of a run: the numerical model, built once, in numpy."""

from __future__ import annotations

import math

import equinox as eqx

from .dry_contact import contact_radius, delta_max
from .dynamics import Discretisation
from .grid import clustered_grid, uniform_grid
from .kernel import elastic_kernel

__all__ = ["GridConfig", "discretise", "dry_rim_radius", "default_rim_width"]


class GridConfig(eqx.Module):
    """Grid choices. n_cells N (>= 16), r_out R_out (default 6, as the paper), clustered
    (True: cells concentrated on the contact and its rim; False: uniform, as the paper),
    rim_radius and rim_width of the clustering (None: from the dry contact and St)."""

    n_cells: int = 200
    r_out: float = 6.0
    clustered: bool = True
    rim_radius: float | None = None
    rim_width: float | None = None


def dry_rim_radius(n: float) -> float:
    """Dry contact radius at the maximum dry indentation: where the neck forms at large St."""
    return float(contact_radius(delta_max(n), n))


def default_rim_width(stokes: float) -> float:
    """Half-width of the rim clustering: 0.05 at St = 1000, widening as the neck thickens
    at lower St (h_min ~ St^(-2/3), neck width ~ h_min^(1/2))."""
    return min(0.3, max(0.01, 0.05 * (1000.0 / stokes) ** (1.0 / 3.0)))


def discretise(grid_config: GridConfig, n: float, stokes: float) -> Discretisation:
    """Grid and elastic kernel for a run at concrete (n, St). Raises ValueError on bad sizes."""
    if not isinstance(grid_config.n_cells, int) or grid_config.n_cells < 16:
        raise ValueError(f"n_cells={grid_config.n_cells!r}: need an integer >= 16")
    rim = grid_config.rim_radius if grid_config.rim_radius is not None else dry_rim_radius(n)
    if not math.isfinite(grid_config.r_out) or grid_config.r_out < 2 * dry_rim_radius(n):
        raise ValueError(
            f"r_out={grid_config.r_out!r}: too small for the contact; need r_out >= "
            f"{2 * dry_rim_radius(n):.3g} (twice the dry contact radius at n={n})"
        )
    if grid_config.clustered:
        width = grid_config.rim_width if grid_config.rim_width is not None else default_rim_width(stokes)
        grid = clustered_grid(grid_config.n_cells, grid_config.r_out, r_rim=rim, rim_width=width)
    else:
        grid = uniform_grid(grid_config.n_cells, grid_config.r_out)
    return Discretisation(grid, elastic_kernel(grid))
