"""Input checks at the door: every numeric input is checked once, with its allowed range and
the value given in the message (a ``ValueError`` naming the parameter)."""

from __future__ import annotations

import math

import diffrax as dfx

__all__ = ["N_RANGE", "PHI_LIMIT", "QuasiStaticWarning", "check_exponent", "check_positive", "check_finite",
           "check_config"]

N_RANGE = (1.0, 16.0)
PHI_LIMIT = 0.1


class QuasiStaticWarning(UserWarning):
    """The scene's phi is not small: the quasi-static elastic model does not hold there."""


def check_finite(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a real number") from None
    if not math.isfinite(value):
        raise ValueError(f"{name}={value!r}: must be finite")
    return value


def check_exponent(n) -> float:
    n = check_finite("n", n)
    if not N_RANGE[0] <= n <= N_RANGE[1]:
        raise ValueError(f"n={n!r}: the profile exponent must lie in [{N_RANGE[0]:g}, {N_RANGE[1]:g}]")
    return n


def check_positive(name: str, value) -> float:
    value = check_finite(name, value)
    if value <= 0:
        raise ValueError(f"{name}={value!r}: must be > 0")
    return value


def check_config(config) -> None:
    if not isinstance(config.solver, dfx.AbstractSolver):
        raise ValueError(f"solver={config.solver!r}: must be a diffrax solver object, e.g. diffrax.Kvaerno5()")
    if not isinstance(config.adjoint, dfx.AbstractAdjoint):
        raise ValueError(f"adjoint={config.adjoint!r}: must be a diffrax adjoint, e.g. diffrax.ForwardMode() "
                         "(forward mode) or diffrax.RecursiveCheckpointAdjoint() (reverse mode)")
    for name in ("rtol", "atol", "dt0", "t_max", "initial_position", "contact_floor"):
        check_positive(name, getattr(config, name))
    if not isinstance(config.max_steps, int) or config.max_steps < 1:
        raise ValueError(f"max_steps={config.max_steps!r}: must be a positive integer")


