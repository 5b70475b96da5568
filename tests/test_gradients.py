"""The solve is differentiable end to end: through diffrax, the event time and the shape r^n."""

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import pytest

import ehl_jax


@pytest.fixture(scope="module")
def end_values():
    model = ehl_jax.discretise(ehl_jax.GridConfig(n_cells=100), 2.0, 1000.0)

    def make(adjoint):
        config = ehl_jax.SolverConfig(rtol=1e-8, atol=1e-8, adjoint=adjoint)

        @jax.jit
        def values(theta):
            forcing = ehl_jax.power_law_forcing(model, theta[0], theta[1])
            trajectory = ehl_jax.solve(forcing, model, config)
            obs = ehl_jax.end_observables(trajectory, forcing, model)
            return jnp.stack([obs.t_end, obs.u_center])

        return values

    return make(diffrax.RecursiveCheckpointAdjoint()), make(diffrax.ForwardMode())


THETA = jnp.array([2.0, 1000.0])


def test_reverse_matches_forward(end_values):
    reverse, forward = end_values
    jac_reverse = jax.jacrev(reverse)(THETA)
    jac_forward = jax.jacfwd(forward)(THETA)
    # measured: agreement to 6e-7. Both differentiate the stage equations by the implicit
    # function theorem, which treats the chord iterates (converged to rtol = 1e-8 per stage)
    # as exact roots; the two modes accumulate that defect differently.
    np.testing.assert_allclose(jac_reverse, jac_forward, rtol=2e-6, atol=0)


def test_gradient_against_central_differences(end_values):
    reverse, _ = end_values
    jac = np.asarray(jax.jacrev(reverse)(THETA))
    # steps ~ 1e-4 relative: truncation ~1e-8, solver noise at rtol 1e-8 over 2e-4 ~ 5e-5
    for i, step in enumerate((1e-4 * 2.0, 1e-4 * 1000.0)):
        e = np.zeros(2)
        e[i] = step
        fd = (np.asarray(reverse(THETA + e)) - np.asarray(reverse(THETA - e))) / (2 * step)
        np.testing.assert_allclose(jac[:, i], fd, rtol=1e-4)
