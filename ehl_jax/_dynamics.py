"""The EHL vector field: the "step function" handed to the implicit ODE solver.

State y = (u_1..u_N, D, V, W): surface displacement on the cells, the undeformed tip
position, the body velocity and the energy dissipated so far. With h = D + f + u and
p = G^-1 u (docs/model.md section 4, dimensionless):

    du/dt = dh/dt - V,  dh/dt = St (1/r) (r h^3 p_r)_r,   dD/dt = V,
    dV/dt = 4 int p r dr,   dW/dt = 4 St int h^3 p_r^2 r dr.

Writing the displacement as the unknown puts the error control on the gap itself and makes
p a single matrix-vector product with the precomputed inverse kernel.
"""

from __future__ import annotations

import equinox as eqx
import jax.numpy as jnp

from ._types import Cells, Scalar, State
from ._grid import RadialGrid
from ._kernel import ElasticKernel
from ._reynolds import dissipation_rate, film_rate

__all__ = ["Discretisation", "Forcing", "profile_forcing", "StateView", "split_state", "join_state", "vector_field"]


class Discretisation(eqx.Module):
    """Everything that depends on the grid only: built once, constant under design changes."""

    grid: RadialGrid
    kernel: ElasticKernel


class Forcing(eqx.Module):
    """The physical inputs of a run: St and the tip profile f on the cells and at R_out."""

    stokes: Scalar
    profile: Cells
    profile_out: Scalar


def profile_forcing(model: Discretisation, profile, stokes, scales=None) -> Forcing:
    """Forcing of a profile object at Stokes number St: f(rho L) / H on the cells and at R_out
    (``scales`` of the scene; None for a dimensionless run, which only ``PowerLaw`` allows)."""
    return Forcing(
        jnp.asarray(stokes, dtype=jnp.float64),
        profile.solver_height(model.grid.centres, scales),
        profile.solver_height(model.grid.faces[-1], scales),
    )


class StateView(eqx.Module):
    displacement: Cells
    position: Scalar
    velocity: Scalar
    dissipated: Scalar


def split_state(y: State) -> StateView:
    return StateView(y[:-3], y[-3], y[-2], y[-1])


def join_state(displacement: Cells, position, velocity, dissipated) -> State:
    tail = jnp.stack([jnp.asarray(position), jnp.asarray(velocity), jnp.asarray(dissipated)])
    return jnp.concatenate([displacement, tail.astype(displacement.dtype)])


def gap(state: StateView, forcing: Forcing) -> Cells:
    """h = D + f + u on the cells."""
    return state.position + forcing.profile + state.displacement


def outer_gap(state: StateView, forcing: Forcing) -> Scalar:
    """Gap at R_out, taking u there from the last cell."""
    return state.position + forcing.profile_out + state.displacement[-1]


def pressure(state: StateView, model: Discretisation) -> Cells:
    return model.kernel.inverse @ state.displacement


def vector_field(t, y: State, args: tuple[Forcing, Discretisation]) -> State:
    """dy/dt of the EHL system (diffrax signature)."""
    forcing, model = args
    state = split_state(y)
    h = gap(state, forcing)
    h_out = outer_gap(state, forcing)
    p = pressure(state, model)
    dh_dt = film_rate(model.grid, forcing.stokes, h, h_out, p)
    dv_dt = 4.0 * jnp.sum(model.grid.weights * p)
    dw_dt = dissipation_rate(model.grid, forcing.stokes, h, h_out, p)
    return join_state(dh_dt - state.velocity, state.velocity, dv_dt, dw_dt)
