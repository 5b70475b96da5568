"""The minimum of a cubic Hermite polynomial on [0, 1] (``ehl_jax._bounce._hermite_minimum``, the
bounce's located ``min_pressure``, docs/model.md#bounce) against brute-force sampling."""

import jax
import jax.numpy as jnp
import numpy as np
import pytest

from ehl_jax._bounce import _hermite, _hermite_minimum

SAMPLES = np.linspace(0.0, 1.0, 200_001)


def _cases():
    rng = np.random.default_rng(7)
    p0, p1, m0, m1 = (rng.normal(scale=3.0, size=400) for _ in range(4))
    special = np.array(
        [
            [0.0, 0.0, 0.0, 0.0],  # constant
            [1.0, 2.0, 1.0, 1.0],  # linear (a = b = 0)
            [0.0, 1.0, -1.0, 3.0],  # quadratic -s + 2 s^2 (a = 0): the dip -1/8 at s = 1/4
            [0.0, 0.0, -1.0, 1.0],  # symmetric dip, double-sided
            [0.0, 1.0, 1.5, 1.5 - 1e-13],  # nearly the double root of the slope
            [-2.0, -1.0, 0.5, 0.5],  # minimum at the start
            [1.0, -1.0, -2.0, -2.0],  # minimum at the end
            [0.0, 1e-9, -1e-6, 1e-6],  # tiny values
        ]
    )
    return np.concatenate([np.stack([p0, p1, m0, m1], axis=1), special])


def test_located_minimum_is_the_sampled_one():
    """The sampled minimum of 200 001 points is above the true one by at most max|p''| (ds/2)^2 / 2
    (the nearest sample to the minimiser; max|p''| <= 6 (|p0| + |p1|) + 4 (|m0| + |m1|) < 1e3 here):
    < 2e-9. The located one is a value of the cubic, so never below the true minimum."""
    cases = _cases()
    located = np.asarray(_hermite_minimum(*(jnp.asarray(c) for c in cases.T)))
    s = SAMPLES[:, None]
    values = np.asarray(_hermite(s, *(c[None, :] for c in cases.T), 1.0))
    sampled = values.min(axis=0)
    curvature = 6 * (np.abs(cases[:, 0]) + np.abs(cases[:, 1])) + 4 * (
        np.abs(cases[:, 2]) + np.abs(cases[:, 3])
    )
    bound = curvature * (0.5 / (SAMPLES.size - 1)) ** 2 / 2 + 1e-14
    assert np.all(located <= sampled + 1e-13)
    assert np.all(sampled - located <= bound)
    # the interior minima are found: many cases dip below both ends
    assert np.sum(located < np.minimum(cases[:, 0], cases[:, 1]) - 1e-3) > 100
    assert located[-6] == pytest.approx(-0.125, rel=1e-12)
    assert located[-3] == -2.0 and located[-2] == -1.0  # at the ends, exactly


def test_gradient_is_finite_and_the_envelope():
    """d(min)/d(p0, p1, m0, m1) is the gradient of the cubic at the minimiser (the slope vanishes
    there), finite for every case, the degenerate ones included; central differences agree
    (step 1e-6: error O(1e-12 / 1e-6) plus the curvature term, < 1e-5)."""
    cases = _cases()
    grads = np.asarray(
        jax.vmap(jax.grad(lambda c: _hermite_minimum(c[0], c[1], c[2], c[3])))(jnp.asarray(cases))
    )
    assert np.all(np.isfinite(grads))
    step = 1e-6
    cases, grads = cases[:-1], grads[:-1]  # the tiny case is below the difference step
    for i in range(4):
        up, down = cases.copy(), cases.copy()
        up[:, i] += step
        down[:, i] -= step
        fd = (
            np.asarray(_hermite_minimum(*jnp.asarray(up).T))
            - np.asarray(_hermite_minimum(*jnp.asarray(down).T))
        ) / (2 * step)
        # a minimiser that jumps between two near-equal minima makes the difference quotient jump: skip those
        smooth = np.abs(fd - grads[:, i]) < 1e-3
        assert np.mean(smooth) > 0.97
        assert np.max(np.abs(fd - grads[:, i])[smooth]) < 1e-5


def test_min_pressure_locates_a_turn_and_keeps_the_ends_without_one():
    """``_min_pressure`` over four rows at t = 0, 1, 2, 3 (G = I, two cells; the state's third
    component carries t so that the field can give each row its slope). Cell 0 is the parabola
    (t - 3/2)^2 with its exact slope: the middle step's cubic is the parabola itself, so the located
    minimum is 0 exactly (the rows sample 1/4 at best). Cell 1 rises by 1e-3 a step while its field
    slope is 8 at every row, the slopes of a stiff field's fast-mode error (docs/model.md#bounce): its
    cubic on each step dips far below both ends (checked), and so does the first step's quadratic
    (through both values and the end slope, whose start slope -7.998 brackets a turn), yet no row
    between two others is a minimum of the cell's rows, so the cell's minimum is its lowest row, 0."""
    from types import SimpleNamespace

    from ehl_jax._bounce import _min_pressure, _steps

    times = jnp.arange(4.0)
    states = jnp.stack([(times - 1.5) ** 2, 1e-3 * times, times, 0 * times, 0 * times], axis=1)
    model = SimpleNamespace(grid=SimpleNamespace(size=2), kernel=SimpleNamespace(inverse=jnp.eye(2)))

    def field(y):
        return jnp.array([2 * (y[2] - 1.5), 8.0, 1.0, 0.0, 0.0])

    steps = _steps(times[1:], states[1:], times[0], states[0])
    located = float(_min_pressure(steps, model, field, False))
    assert located == pytest.approx(0.0, abs=1e-14)
    spurious = float(_hermite_minimum(jnp.asarray(1e-3), jnp.asarray(2e-3), 8.0, 8.0))
    assert spurious < -0.5  # the cubic of cell 1's middle step, which the rule keeps out
    first = float(_hermite_minimum(jnp.asarray(0.0), jnp.asarray(1e-3), 2e-3 - 8.0, 8.0))
    assert first < -0.5  # the first step's quadratic for cell 1
    # cell 1 alone: the lowest row
    alone = jnp.stack([1e-3 * times + 1.0, 1e-3 * times, times, 0 * times, 0 * times], axis=1)
    steps = _steps(times[1:], alone[1:], times[0], alone[0])
    assert float(_min_pressure(steps, model, field, False)) == 0.0
