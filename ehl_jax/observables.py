"""Observables of a state on the grid: gap, pressure, force, energies, the trapped bubble.

All dimensionless (physics.md sections 4 and 7) and written in jax.numpy, so that they can be
differentiated through the solve.
"""

from __future__ import annotations

import jax.numpy as jnp

from ._types import Cells, Scalar
from .dynamics import Discretisation, StateView, pressure

__all__ = [
    "force",
    "elastic_energy",
    "kinetic_energy",
    "total_energy",
    "rim_index",
    "bubble_volume",
    "dimple_depth",
]


def force(model: Discretisation, p: Cells) -> Scalar:
    """Film force in the solver's units, F = dV/dt = 4 int p r dr."""
    return 4.0 * jnp.sum(model.grid.weights * p)


def elastic_energy(model: Discretisation, p: Cells, u: Cells) -> Scalar:
    """Elastic energy 2 int p u r dr (units of m V0^2)."""
    return 2.0 * jnp.sum(model.grid.weights * p * u)


def kinetic_energy(state: StateView) -> Scalar:
    return 0.5 * state.velocity**2


def total_energy(state: StateView, model: Discretisation) -> Scalar:
    """Kinetic + elastic + dissipated: 1/2 at the start, conserved by the exact dynamics."""
    p = pressure(state, model)
    return kinetic_energy(state) + elastic_energy(model, p, state.displacement) + state.dissipated


def rim_index(h: Cells):
    """Index of the cell holding the minimum gap (the contact rim, or 0 for a cone)."""
    return jnp.argmin(h)


def bubble_volume(model: Discretisation, h: Cells) -> Scalar:
    """Omega = 2 pi int_0^r_rim (h - h_min) r dr with r_rim = argmin h (physics.md 7)."""
    rim = rim_index(h)
    inside = jnp.arange(h.shape[0]) <= rim
    excess = jnp.where(inside, h - jnp.min(h), 0.0)
    return 2.0 * jnp.pi * jnp.sum(model.grid.weights * excess)


def dimple_depth(h: Cells) -> Scalar:
    """h(0) - h_min, with h(0) taken at the innermost cell centre."""
    return h[0] - jnp.min(h)
