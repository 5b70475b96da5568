"""ehl-jax: differentiable soft elastohydrodynamic impact of a tip on a rigid wall.

The public API (docs/api.md). The model is docs/model.md. Importing the package changes
nothing in the caller's process (no environment variable, thread count, core affinity or JAX
option); the simulator computes in float64, which a program turns on once with
``ehl_jax.enable_float64()`` (ehl_jax._precision).
"""

from typing import TYPE_CHECKING

__version__ = "0.1.0"

__all__ = [
    "AbstractFilm",
    "CavitatingFilm",
    "GasFilm",
    "IncompressibleFilm",
    "cavitating_film",
    "gas_film",
    "FilmChoice",
    "choose_film",
    "solid_inertia",
    "AbstractProfile",
    "AbstractRosenbrock",
    "BernsteinProfile",
    "Discretisation",
    "DimensionlessScene",
    "DryImpact",
    "ElasticKernel",
    "Forcing",
    "GradientCheck",
    "GapGuard",
    "GradientResult",
    "GridConfig",
    "OBJECTIVES",
    "Observables",
    "PowerLaw",
    "QuasiStaticWarning",
    "RadialGrid",
    "Rodas4",
    "Rodas5P",
    "Scales",
    "Scene",
    "SimulationResult",
    "BounceResult",
    "FilmValidityWarning",
    "BounceSeries",
    "BounceStop",
    "Smoothing",
    "SolverConfig",
    "Status",
    "SweepResult",
    "TabulatedProfile",
    "TimeSeries",
    "Trajectory",
    "TwoPower",
    "auto_resolution",
    "central_difference",
    "check_gradient",
    "clustered_grid",
    "default_solver",
    "kvaerno5_solver",
    "discretise",
    "dry_contact",
    "ehl_jacobian",
    "elastic_kernel",
    "enable_compilation_cache",
    "enable_float64",
    "float64_enabled",
    "EHLJacobian",
    "StructuredChord",
    "limit_cores",
    "fd_step",
    "normalised_k",
    "observe",
    "power_law_forcing",
    "profile_forcing",
    "quasi_static_phi",
    "resolution",
    "resolve",
    "scales",
    "scenes",
    "simulate",
    "bounce_stop",
    "film_validity",
    "outer_film_check",
    "simulate_dimensionless",
    "smooth_bubble_volume",
    "smooth_contact_area",
    "sealed_volume",
    "seal",
    "Seal",
    "solve",
    "solve_compiled",
    "solver_from_name",
    "sweep",
    "traced_config",
    "uniform_grid",
    "value_and_grad",
    "value_and_grad_many",
    "profile_sensitivity",
    "ProfileSensitivity",
    "value_and_grad_dimensionless",
    "scene_model",
    "vector_field",
]

# Public name -> (module, attribute), imported on first use (PEP 562), so that importing
# ehl_jax.cli (ehl-jax --help) does not import JAX; static tools read the TYPE_CHECKING block.
_LAZY = {
    "dry_contact": ("", "_dry_contact"),
    "resolution": ("", "_resolution"),
    "scenes": ("", "_scenes"),
    "QuasiStaticWarning": ("_checks", "QuasiStaticWarning"),
    "enable_compilation_cache": ("_cache", "enable_compilation_cache"),
    "enable_float64": ("_precision", "enable_float64"),
    "float64_enabled": ("_precision", "float64_enabled"),
    "GridConfig": ("_discretise", "GridConfig"),
    "discretise": ("_discretise", "discretise"),
    "Discretisation": ("_dynamics", "Discretisation"),
    "Forcing": ("_dynamics", "Forcing"),
    "AbstractFilm": ("_films", "AbstractFilm"),
    "CavitatingFilm": ("_films", "CavitatingFilm"),
    "GasFilm": ("_films", "GasFilm"),
    "IncompressibleFilm": ("_films", "IncompressibleFilm"),
    "cavitating_film": ("_films", "cavitating_film"),
    "gas_film": ("_films", "gas_film"),
    "FilmChoice": ("_model_choice", "FilmChoice"),
    "choose_film": ("_model_choice", "choose_film"),
    "solid_inertia": ("_model_choice", "solid_inertia"),
    "profile_forcing": ("_dynamics", "profile_forcing"),
    "vector_field": ("_dynamics", "vector_field"),
    "GradientCheck": ("_finite_differences", "GradientCheck"),
    "central_difference": ("_finite_differences", "central_difference"),
    "check_gradient": ("_finite_differences", "check_gradient"),
    "fd_step": ("_finite_differences", "fd_step"),
    "OBJECTIVES": ("_gradients", "OBJECTIVES"),
    "DimensionlessScene": ("_gradients", "DimensionlessScene"),
    "GradientResult": ("_gradients", "GradientResult"),
    "value_and_grad": ("_gradients", "value_and_grad"),
    "value_and_grad_many": ("_gradients", "value_and_grad_many"),
    "profile_sensitivity": ("_gradients", "profile_sensitivity"),
    "ProfileSensitivity": ("_gradients", "ProfileSensitivity"),
    "scene_model": ("_gradients", "scene_model"),
    "value_and_grad_dimensionless": ("_gradients", "value_and_grad_dimensionless"),
    "RadialGrid": ("_grid", "RadialGrid"),
    "clustered_grid": ("_grid", "clustered_grid"),
    "uniform_grid": ("_grid", "uniform_grid"),
    "ElasticKernel": ("_kernel", "ElasticKernel"),
    "elastic_kernel": ("_kernel", "elastic_kernel"),
    "Observables": ("_observables", "Observables"),
    "observe": ("_observables", "observe"),
    "AbstractProfile": ("_profiles", "AbstractProfile"),
    "BernsteinProfile": ("_profiles", "BernsteinProfile"),
    "PowerLaw": ("_profiles", "PowerLaw"),
    "TabulatedProfile": ("_profiles", "TabulatedProfile"),
    "TwoPower": ("_profiles", "TwoPower"),
    "normalised_k": ("_profiles", "normalised_k"),
    "DryImpact": ("_resolution", "DryImpact"),
    "auto_resolution": ("_resolution", "auto_resolution"),
    "resolve": ("_resolution", "resolve"),
    "GapGuard": ("_jacobian", "GapGuard"),
    "ehl_jacobian": ("_jacobian", "ehl_jacobian"),
    "SimulationResult": ("_results", "SimulationResult"),
    "TimeSeries": ("_results", "TimeSeries"),
    "BounceResult": ("_results", "BounceResult"),
    "BounceSeries": ("_results", "BounceSeries"),
    "BounceStop": ("_bounce", "BounceStop"),
    "bounce_stop": ("_simulate", "bounce_stop"),
    "FilmValidityWarning": ("_simulate", "FilmValidityWarning"),
    "film_validity": ("_simulate", "film_validity"),
    "outer_film_check": ("_simulate", "outer_film_check"),
    "AbstractRosenbrock": ("_rosenbrock", "AbstractRosenbrock"),
    "Rodas4": ("_rosenbrock", "Rodas4"),
    "Rodas5P": ("_rosenbrock", "Rodas5P"),
    "EHLJacobian": ("_jacobian", "EHLJacobian"),
    "StructuredChord": ("_chord", "StructuredChord"),
    "limit_cores": ("_cores", "limit_cores"),
    "Scales": ("_scales", "Scales"),
    "Scene": ("_scales", "Scene"),
    "quasi_static_phi": ("_scales", "quasi_static_phi"),
    "scales": ("_scales", "scales"),
    "simulate": ("_simulate", "simulate"),
    "simulate_dimensionless": ("_simulate", "simulate_dimensionless"),
    "solver_from_name": ("_simulate", "solver_from_name"),
    "Smoothing": ("_smooth", "Smoothing"),
    "smooth_bubble_volume": ("_smooth", "smooth_bubble_volume"),
    "smooth_contact_area": ("_smooth", "smooth_contact_area"),
    "sealed_volume": ("_smooth", "sealed_volume"),
    "seal": ("_smooth", "seal"),
    "Seal": ("_smooth", "Seal"),
    "SolverConfig": ("_solve", "SolverConfig"),
    "Trajectory": ("_solve", "Trajectory"),
    "default_solver": ("_solve", "default_solver"),
    "kvaerno5_solver": ("_solve", "kvaerno5_solver"),
    "power_law_forcing": ("_solve", "power_law_forcing"),
    "solve": ("_solve", "solve"),
    "solve_compiled": ("_solve", "solve_compiled"),
    "traced_config": ("_solve", "traced_config"),
    "Status": ("_status", "Status"),
    "SweepResult": ("_sweep", "SweepResult"),
    "sweep": ("_sweep", "sweep"),
}


def __getattr__(name):
    try:
        module, attr = _LAZY[name]
    except KeyError:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    import importlib

    value = importlib.import_module(f".{module or attr}", __name__)
    if module:
        value = getattr(value, attr)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))


if TYPE_CHECKING:
    from . import _dry_contact as dry_contact  # noqa: E402
    from . import _resolution as resolution  # noqa: E402
    from . import _scenes as scenes  # noqa: E402
    from ._checks import QuasiStaticWarning  # noqa: E402
    from ._cache import enable_compilation_cache  # noqa: E402
    from ._precision import enable_float64, float64_enabled  # noqa: E402
    from ._discretise import GridConfig, discretise  # noqa: E402
    from ._dynamics import Discretisation, Forcing, profile_forcing, vector_field  # noqa: E402
    from ._films import AbstractFilm, CavitatingFilm, GasFilm, IncompressibleFilm, cavitating_film, gas_film  # noqa: E402
    from ._model_choice import FilmChoice, choose_film, solid_inertia  # noqa: E402
    from ._finite_differences import GradientCheck, central_difference, check_gradient, fd_step  # noqa: E402
    from ._gradients import (  # noqa: E402
        OBJECTIVES,
        DimensionlessScene,
        GradientResult,
        value_and_grad,
        value_and_grad_many,
        profile_sensitivity,
        ProfileSensitivity,
        value_and_grad_dimensionless,
        scene_model,
    )
    from ._grid import RadialGrid, clustered_grid, uniform_grid  # noqa: E402
    from ._kernel import ElasticKernel, elastic_kernel  # noqa: E402
    from ._observables import Observables, observe  # noqa: E402
    from ._profiles import AbstractProfile, BernsteinProfile, PowerLaw, TabulatedProfile, TwoPower, normalised_k  # noqa: E402
    from ._resolution import DryImpact, auto_resolution, resolve  # noqa: E402
    from ._chord import StructuredChord  # noqa: E402
    from ._cores import limit_cores  # noqa: E402
    from ._jacobian import EHLJacobian, GapGuard, ehl_jacobian  # noqa: E402
    from ._bounce import BounceStop  # noqa: E402
    from ._results import BounceResult, BounceSeries, SimulationResult, TimeSeries  # noqa: E402
    from ._rosenbrock import AbstractRosenbrock, Rodas4, Rodas5P  # noqa: E402
    from ._scales import Scales, Scene, quasi_static_phi, scales  # noqa: E402
    from ._simulate import (  # noqa: E402
        FilmValidityWarning,
        bounce_stop,
        film_validity,
        outer_film_check,
        simulate,
        simulate_dimensionless,
        solver_from_name,
    )
    from ._smooth import Seal, Smoothing, seal, sealed_volume, smooth_bubble_volume, smooth_contact_area  # noqa: E402
    from ._solve import SolverConfig, Trajectory, default_solver, kvaerno5_solver, power_law_forcing, solve, solve_compiled, traced_config  # noqa: E402
    from ._status import Status  # noqa: E402
    from ._sweep import SweepResult, sweep  # noqa: E402
