"""Smooth design objectives of the end gap (docs/model.md section 7 and its smooth version).

The exact bubble volume has an argmin (the rim) and a cut-off at the rim; both make its
gradient jump when the rim moves from one cell to the next. The smooth versions replace

    h_min  by a soft-min    h_s = -eps_h log sum_j exp(-h_j / eps_h)
    r_rim  by a soft-argmin r_s = sum_j r_j softmax(-h / eps_h)_j
    1(r < r_rim) by a logistic weight  s_j = a(r_s) / (1 + exp((r_j - r_s)/eps_r)),
                 a(r_s) = tanh^2((r_s - r_1)/eps_r)

(r_1 the first cell centre). The axis factor a makes the volume vanish when the soft rim sits
on the axis (a cone, no bubble), where the bare logistic would still weigh the first cells by
about 1/2 and leave a floor of order (cell size)^3; away from the axis a = 1 to round-off.

(the widths are differentiated too, so that the gradient is that of the function whose
values are reported and finite differences check it). Defaults are tied to
the grid: eps_h = 2e-3 h_min (a couple of cells' worth of gap variation at the neck) and
eps_r = the width of the cell at the rim. All functions are jax and differentiate in h.
"""

from __future__ import annotations

import equinox as eqx
import jax
import jax.numpy as jnp

from ._types import Cells, Scalar
from ._grid import RadialGrid

__all__ = ["Smoothing", "soft_min", "smooth_max", "smooth_bubble_volume", "smooth_contact_area"]


class Smoothing(eqx.Module):
    """Widths of the smooth objectives: gap_fraction (eps_h / h_min), rim_cells (eps_r in
    cells at the rim) and peak_fraction (the temperature of the smooth maxima over the
    approach, tau / max)."""

    gap_fraction: float = 2e-3
    rim_cells: float = 1.0
    peak_fraction: float = 1e-3


def soft_min(grid: RadialGrid, h: Cells, smoothing: Smoothing = Smoothing()):
    """(h_s, r_s): soft minimum of the gap, -eps log sum_j exp(-h_j/eps), and the soft
    position of the rim, sum_j r_j softmax(-h/eps)_j. h_s lies below min h by at most
    eps log(number of cells within a few eps of the minimum)."""
    width = smoothing.gap_fraction * jnp.min(h)
    logits = -h / width
    h_soft = -width * jax.nn.logsumexp(logits)
    return h_soft, jnp.sum(jax.nn.softmax(logits) * grid.centres)


def smooth_max(values, mask, fraction) -> Scalar:
    """tau log sum exp(values / tau) over the entries where ``mask`` holds, tau = fraction *
    max(values[mask]) (differentiated too): between the exact maximum M and M + tau log(count),
    and nearer M when few entries lie within a few tau of it (values > 0)."""
    values = jnp.asarray(values)
    peak = jnp.max(jnp.where(mask, values, -jnp.inf))
    tau = fraction * peak
    logits = jnp.where(mask, values / tau, -jnp.inf)
    return tau * jax.nn.logsumexp(logits)


def _rim_width(grid: RadialGrid, r_rim: Scalar, smoothing: Smoothing) -> Scalar:
    sizes = grid.faces[1:] - grid.faces[:-1]
    return smoothing.rim_cells * jnp.interp(r_rim, grid.centres, sizes)


def smooth_bubble_volume(grid: RadialGrid, h: Cells, smoothing: Smoothing = Smoothing()) -> Scalar:
    """Omega_s = 2 pi sum_j w_j (h_j - h_s) s_j (zero with the rim on the axis); tends to the exact Omega as the widths vanish."""
    h_soft, r_soft = soft_min(grid, h, smoothing)
    width = _rim_width(grid, r_soft, smoothing)
    axis_factor = jnp.tanh((r_soft - grid.centres[0]) / width) ** 2
    inside = axis_factor * jax.nn.sigmoid((r_soft - grid.centres) / width)
    return 2.0 * jnp.pi * jnp.sum(grid.weights * (h - h_soft) * inside)


def smooth_contact_area(grid: RadialGrid, h: Cells, threshold, width_fraction: float = 0.1) -> Scalar:
    """Area (in L^2) where the gap is below ``threshold`` (e.g. a roughness height, in H),
    with a logistic edge of width ``width_fraction * threshold``."""
    threshold = jnp.asarray(threshold)
    weight = jax.nn.sigmoid((threshold - h) / (width_fraction * threshold))
    return 2.0 * jnp.pi * jnp.sum(grid.weights * weight)
