"""The tolerance doubts said before a run (``ehl_jax.tolerance_warnings``) and the command lines'
step limit (``ehl_jax._names.default_max_steps``)."""

import pytest

import ehl_jax
from ehl_jax._names import LARGE_GRID_MAX_STEPS, MAX_STEPS, default_max_steps


def test_default_and_measured_tolerances_say_nothing():
    assert ehl_jax.tolerance_warnings(ehl_jax.SolverConfig()) == ()
    for rtol in (1e-7, 1e-8):
        assert ehl_jax.tolerance_warnings(ehl_jax.SolverConfig(rtol=rtol, atol=rtol)) == ()
    tight = ehl_jax.SolverConfig(rtol=1e-10, atol=1e-13, max_steps=LARGE_GRID_MAX_STEPS)
    assert ehl_jax.tolerance_warnings(tight) == ()
    kvaerno = ehl_jax.SolverConfig(solver=ehl_jax.kvaerno5_solver(), rtol=1e-4, atol=1e-4)
    assert ehl_jax.tolerance_warnings(kvaerno) == ()


def test_loose_tolerance_names_the_safe_solver():
    (text,) = ehl_jax.tolerance_warnings(ehl_jax.SolverConfig(rtol=1e-5, atol=1e-5))
    assert "above Rodas4's safe range (rtol <= 1e-06" in text and "Kvaerno5 is safe there" in text
    (text,) = ehl_jax.tolerance_warnings(ehl_jax.SolverConfig(rtol=1e-3, atol=1e-3))
    assert "no solver is safe there" in text


@pytest.mark.parametrize("rtol, atol", [(1e-11, 1e-11), (1e-9, 1e-14)])
def test_below_the_measured_range_is_said_with_the_step_limit(rtol, atol):
    (text,) = ehl_jax.tolerance_warnings(ehl_jax.SolverConfig(rtol=rtol, atol=atol))
    assert "below the tolerances the solvers were measured at" in text and "max_steps is 4096" in text


def test_tight_tolerance_with_a_short_step_limit_is_said():
    (text,) = ehl_jax.tolerance_warnings(ehl_jax.SolverConfig(rtol=1e-9, atol=1e-9))
    assert "5232" in text and "max_steps is 4096" in text


def test_command_line_step_limit_follows_grid_and_rtol():
    assert default_max_steps(200) == default_max_steps(400, 1e-6) == MAX_STEPS
    assert default_max_steps(401) == default_max_steps(200, 1e-9) == LARGE_GRID_MAX_STEPS
    assert default_max_steps(200, 1e-8) == LARGE_GRID_MAX_STEPS  # TIGHT_RTOL itself counts
    assert default_max_steps(400, 2e-8) == MAX_STEPS
