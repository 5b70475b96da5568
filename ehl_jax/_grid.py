"""Radial grid of ring cells on [0, R_out].

Cell j is the ring [faces[j], faces[j+1]]; pressure is piecewise constant on rings and the
gap is collocated at the ring centres. The grid is built once in numpy (it never depends on a
design parameter, so it stays out of any traced graph) and carried as constant arrays.

The clustered grid puts its cells where the film is thin: a plateau of fine cells over the
contact [0, r_rim] and a Lorentzian concentration of half-width ``rim_width`` around the contact rim,
where the neck (the minimum gap) sits, on top of a uniform background.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from ._types import Cells, Faces

__all__ = ["RadialGrid", "uniform_grid", "clustered_grid"]


class RadialGrid(eqx.Module):
    """Ring cells: faces (N + 1), centres (N), ring weights int r dr = (r+^2 - r-^2)/2."""

    faces: Faces
    centres: Cells
    weights: Cells

    @property
    def size(self) -> int:
        return self.centres.shape[0]

    @property
    def r_out(self) -> float:
        return float(self.faces[-1])


def _from_faces(faces: np.ndarray) -> RadialGrid:
    faces = np.asarray(faces, dtype=np.float64)
    if faces[0] != 0.0 or np.any(np.diff(faces) <= 0):
        raise ValueError("faces must start at 0 and increase strictly")
    centres = 0.5 * (faces[1:] + faces[:-1])
    weights = 0.5 * (faces[1:] ** 2 - faces[:-1] ** 2)
    return RadialGrid(jnp.asarray(faces), jnp.asarray(centres), jnp.asarray(weights))


def uniform_grid(n_cells: int, r_out: float = 6.0) -> RadialGrid:
    """N equal cells on [0, r_out]."""
    return _from_faces(np.linspace(0.0, r_out, n_cells + 1))


def clustered_grid(
    n_cells: int,
    r_out: float = 6.0,
    *,
    r_rim: float = 1.0,
    rim_width: float = 0.05,
    contact_fraction: float = 0.35,
    rim_fraction: float = 0.35,
    plateau_width: float = 0.1,
) -> RadialGrid:
    """N cells with density = background + plateau on [0, r_rim] + Lorentzian at r_rim.

    ``contact_fraction`` and ``rim_fraction`` are the shares of the cells given to the
    plateau and to the rim; the rest is spread uniformly over [0, r_out]. The density is
    smooth (a logistic plateau edge of width ``plateau_width``, a Lorentzian bump of half-width
    ``rim_width`` whose heavy tails keep neighbouring cells within a small size ratio), so the
    finite-volume scheme keeps its order.
    """
    background = 1.0 - contact_fraction - rim_fraction
    if not (0 < background <= 1 and contact_fraction >= 0 and rim_fraction >= 0):
        raise ValueError("contact_fraction and rim_fraction must be >= 0 and sum to < 1")
    r = np.linspace(0.0, r_out, 200_001)
    plateau = 1.0 / (1.0 + np.exp((r - r_rim) / plateau_width))
    bump = 1.0 / (1.0 + ((r - r_rim) / rim_width) ** 2)
    parts = [np.ones_like(r), plateau, bump]
    shares = [background, contact_fraction, rim_fraction]
    density = sum(s * q / np.trapezoid(q, r) for s, q in zip(shares, parts))
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(r))])
    cumulative /= cumulative[-1]
    faces = np.interp(np.linspace(0.0, 1.0, n_cells + 1), cumulative, r)
    faces[0], faces[-1] = 0.0, r_out
    return _from_faces(faces)
