"""Public entry points: a physical scene or (n, St) in, a SimulationResult out."""

from __future__ import annotations

import warnings

import diffrax as dfx

from ._checks import PHI_LIMIT, QuasiStaticWarning, check_config, check_in_range, check_positive
from ._discretise import GridConfig, discretise
from ._dynamics import Discretisation, profile_forcing
from ._jacobian import GapGuard, ehl_jacobian
from ._profiles import as_profile
from ._rosenbrock import Rodas4, Rodas5P
from ._results import SimulationResult, build_result
from ._scales import Scene, quasi_static_phi, scales
from ._solve import SolverConfig, default_solver, relaxed_chord, solve

__all__ = [
    "simulate",
    "simulate_dimensionless",
    "solver_from_name",
    "SOLVER_NAMES",
    "QuasiStaticWarning",
    "check_scene",
]

# the units of a Scene's positive fields, for the messages of check_scene
SCENE_UNITS = {"approach_speed": "m/s", "mass": "kg", "e_star": "Pa", "viscosity": "Pa s"}

SOLVER_NAMES = {
    "kvaerno5": default_solver,
    "kvaerno3": lambda: dfx.Kvaerno3(root_finder=relaxed_chord()),
    # the relaxed chord test makes first-order steps diverge: keep diffrax's default here
    "implicit_euler": dfx.ImplicitEuler,
    # linearly implicit, one LU a step, with the analytic Jacobian and the gap guard (safe at rtol <= 1e-4)
    "rodas4": lambda: Rodas4(jacobian=ehl_jacobian, step_guard=GapGuard()),
    "rodas5p": lambda: Rodas5P(jacobian=ehl_jacobian, step_guard=GapGuard()),
}


def solver_from_name(name: str) -> dfx.AbstractSolver:
    """'kvaerno5' (default), 'kvaerno3', 'implicit_euler', 'rodas4' or 'rodas5p'."""
    try:
        return SOLVER_NAMES[name]()
    except KeyError:
        raise ValueError(f"solver={name!r}: allowed are {', '.join(SOLVER_NAMES)}") from None


def _run(profile, stokes: float, config: SolverConfig, grid: GridConfig, model: Discretisation | None,
         run_scales=None) -> SimulationResult:
    check_config(config)
    if model is None:
        model = discretise(grid, profile, stokes, run_scales)
    forcing = profile_forcing(model, profile, stokes, run_scales)
    trajectory = solve(forcing, model, config)
    n = float(profile.reference_exponent)
    return build_result(trajectory, forcing, model, n, config.initial_position, run_scales)


def simulate_dimensionless(
    n,
    stokes,
    *,
    config: SolverConfig | None = None,
    grid: GridConfig | None = None,
    model: Discretisation | None = None,
) -> SimulationResult:
    """Run the dimensionless problem at Stokes number St to rebound onset (docs/model.md section 4).

    n: the exponent of the profile r^n / 2 (solver units), or a ``PowerLaw``.
    ``model`` (from ``discretise``) may be passed to reuse a grid and kernel across runs.
    """
    profile = as_profile(n)
    stokes = check_positive("stokes", stokes)
    return _run(profile, stokes, config or SolverConfig(), grid or GridConfig(), model)


def check_scene(scene: Scene, *, warn: bool = True, stacklevel: int = 3) -> None:
    """Check a physical scene's fields; warn (QuasiStaticWarning) when phi > PHI_LIMIT."""
    if not isinstance(scene, Scene):
        raise ValueError(f"scene={scene!r}: must be an ehl_jax.Scene")
    scene.profile.check()
    for name, unit in SCENE_UNITS.items():
        check_positive(name, getattr(scene, name), unit)
    check_in_range("poisson", scene.poisson, -1.0, 0.5, closed=(False, True))
    if scene.density is not None:
        check_positive("density", scene.density, "kg/m^3")
        phi = float(quasi_static_phi(scene))
        if warn and phi > PHI_LIMIT:
            warnings.warn(
                f"phi={phi:.3g} > {PHI_LIMIT}: elastic waves are not fast against the impact; "
                "the quasi-static model does not hold for this scene",
                QuasiStaticWarning,
                stacklevel=stacklevel,
            )


def simulate(
    scene: Scene,
    *,
    config: SolverConfig | None = None,
    grid: GridConfig | None = None,
    model: Discretisation | None = None,
) -> SimulationResult:
    """Run a physical scene (SI units); the result carries the scales and physical volume."""
    check_scene(scene)
    scene_scales = scales(scene)
    stokes = float(scene_scales.stokes)
    return _run(scene.profile, stokes, config or SolverConfig(), grid or GridConfig(), model, scene_scales)
