"""Public entry points: a physical scene or (n, St) in, a SimulationResult out."""

from __future__ import annotations

import math
import warnings

import diffrax as dfx

from .discretise import GridConfig, discretise
from .dynamics import Discretisation
from .results import SimulationResult, build_result
from .scales import Scene, quasi_static_phi, scales
from .solve import SolverConfig, default_solver, power_law_forcing, relaxed_chord, solve

__all__ = [
    "simulate",
    "simulate_dimensionless",
    "solver_from_name",
    "SOLVER_NAMES",
    "QuasiStaticWarning",
    "check_exponent",
    "check_positive",
]

N_RANGE = (1.0, 16.0)
PHI_LIMIT = 0.1


class QuasiStaticWarning(UserWarning):
    """The scene's phi is not small: the quasi-static elastic model does not hold there."""


SOLVER_NAMES = {
    "kvaerno5": default_solver,
    "kvaerno3": lambda: dfx.Kvaerno3(root_finder=relaxed_chord()),
    # the relaxed chord test makes first-order steps diverge: keep diffrax's default here
    "implicit_euler": dfx.ImplicitEuler,
}


def solver_from_name(name: str) -> dfx.AbstractSolver:
    """'kvaerno5' (default), 'kvaerno3' or 'implicit_euler'."""
    try:
        return SOLVER_NAMES[name]()
    except KeyError:
        raise ValueError(f"solver={name!r}: allowed are {', '.join(SOLVER_NAMES)}") from None


def _finite(name: str, value) -> float:
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a real number") from None
    if not math.isfinite(value):
        raise ValueError(f"{name}={value!r}: must be finite")
    return value


def check_exponent(n) -> float:
    n = _finite("n", n)
    if not N_RANGE[0] <= n <= N_RANGE[1]:
        raise ValueError(f"n={n!r}: the profile exponent must lie in [{N_RANGE[0]:g}, {N_RANGE[1]:g}]")
    return n


def check_positive(name: str, value) -> float:
    value = _finite(name, value)
    if value <= 0:
        raise ValueError(f"{name}={value!r}: must be > 0")
    return value


def check_config(config: SolverConfig) -> None:
    if not isinstance(config.solver, dfx.AbstractSolver):
        raise ValueError(f"solver={config.solver!r}: must be a diffrax solver object, e.g. diffrax.Kvaerno5()")
    for name in ("rtol", "atol", "dt0", "t_max", "initial_position", "contact_floor"):
        check_positive(name, getattr(config, name))
    if not isinstance(config.max_steps, int) or config.max_steps < 1:
        raise ValueError(f"max_steps={config.max_steps!r}: must be a positive integer")


def _run(n: float, stokes: float, config: SolverConfig, grid: GridConfig, model: Discretisation | None, run_scales=None) -> SimulationResult:
    check_config(config)
    if model is None:
        model = discretise(grid, n, stokes)
    forcing = power_law_forcing(model, n, stokes)
    trajectory = solve(forcing, model, config)
    return build_result(trajectory, forcing, model, n, config.initial_position, run_scales)


def simulate_dimensionless(
    n,
    stokes,
    *,
    config: SolverConfig | None = None,
    grid: GridConfig | None = None,
    model: Discretisation | None = None,
) -> SimulationResult:
    """Run the dimensionless problem of profile r^n/2 at Stokes number St to rebound onset.

    ``model`` (from ``discretise``) may be passed to reuse a grid and kernel across runs.
    """
    n = check_exponent(n)
    stokes = check_positive("stokes", stokes)
    return _run(n, stokes, config or SolverConfig(), grid or GridConfig(), model)


def simulate(
    scene: Scene,
    *,
    config: SolverConfig | None = None,
    grid: GridConfig | None = None,
    model: Discretisation | None = None,
) -> SimulationResult:
    """Run a physical scene (SI units); the result carries the scales and physical volume."""
    n = check_exponent(scene.n)
    for name in ("k", "approach_speed", "mass", "e_star", "viscosity"):
        check_positive(name, getattr(scene, name))
    if scene.density is not None:
        check_positive("density", scene.density)
        phi = float(quasi_static_phi(scene))
        if phi > PHI_LIMIT:
            warnings.warn(
                f"phi={phi:.3g} > {PHI_LIMIT}: elastic waves are not fast against the impact; "
                "the quasi-static model does not hold for this scene",
                QuasiStaticWarning,
                stacklevel=2,
            )
    scene_scales = scales(scene)
    stokes = float(scene_scales.stokes)
    return _run(n, stokes, config or SolverConfig(), grid or GridConfig(), model, scene_scales)
