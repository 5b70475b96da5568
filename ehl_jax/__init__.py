"""ehl-jax: differentiable soft elastohydrodynamic impact of a tip on a rigid wall.

The public API (docs/api.md). The model is docs/model.md. Importing the package changes
nothing in the caller's process (no environment variable, thread count, core affinity or JAX
option); the simulator computes in float64, which a program turns on once with
``ehl_jax.enable_float64()`` (ehl_jax._runtime.precision).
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
    "FilmSpec",
    "choose_film",
    "film_for",
    "film_record",
    "solid_inertia",
    "validity",
    "explicit_grid",
    "bounce_grid",
    "FilmData",
    "FitResult",
    "film_data",
    "fit",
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
    "GridTrial",
    "OBJECTIVES",
    "Observables",
    "PowerLaw",
    "QuasiStaticWarning",
    "RadialGrid",
    "Refinement",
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
    "refine_grid",
    "resolution",
    "resolve",
    "scales",
    "scenes",
    "simulate",
    "bounce_stop",
    "film_validity",
    "outer_film_check",
    "simulate_dimensionless",
    "simulate_refined",
    "smooth_bubble_volume",
    "smooth_contact_area",
    "sealed_volume",
    "seal",
    "Seal",
    "solve",
    "solve_compiled",
    "solver_from_name",
    "sweep",
    "tolerance_warnings",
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
    "dry_contact": ("", "_operators.dry_contact"),
    "resolution": ("", "_resolution"),
    "scenes": ("", "_model.scenes"),
    "calibration": ("", "calibration"),
    "FilmData": ("calibration", "FilmData"),
    "FitResult": ("calibration", "FitResult"),
    "film_data": ("calibration", "film_data"),
    "fit": ("calibration", "fit"),
    "QuasiStaticWarning": ("_checks", "QuasiStaticWarning"),
    "enable_compilation_cache": ("_runtime.cache", "enable_compilation_cache"),
    "enable_float64": ("_runtime.precision", "enable_float64"),
    "float64_enabled": ("_runtime.precision", "float64_enabled"),
    "GridConfig": ("_model.discretise", "GridConfig"),
    "discretise": ("_model.discretise", "discretise"),
    "Discretisation": ("_model.dynamics", "Discretisation"),
    "Forcing": ("_model.dynamics", "Forcing"),
    "AbstractFilm": ("_operators.films", "AbstractFilm"),
    "CavitatingFilm": ("_operators.films", "CavitatingFilm"),
    "GasFilm": ("_operators.films", "GasFilm"),
    "IncompressibleFilm": ("_operators.films", "IncompressibleFilm"),
    "cavitating_film": ("_operators.films", "cavitating_film"),
    "gas_film": ("_operators.films", "gas_film"),
    "FilmChoice": ("_model.film_choice", "FilmChoice"),
    "choose_film": ("_model.film_choice", "choose_film"),
    "solid_inertia": ("_model.film_choice", "solid_inertia"),
    "FilmSpec": ("_model.film_spec", "FilmSpec"),
    "film_for": ("_model.film_spec", "film_for"),
    "film_record": ("_model.film_spec", "film_record"),
    "validity": ("_model.film_spec", "validity"),
    "explicit_grid": ("_model.discretise", "explicit_grid"),
    "bounce_grid": ("_model.discretise", "bounce_grid"),
    "profile_forcing": ("_model.dynamics", "profile_forcing"),
    "vector_field": ("_model.dynamics", "vector_field"),
    "GradientCheck": ("_finite_differences", "GradientCheck"),
    "central_difference": ("_finite_differences", "central_difference"),
    "check_gradient": ("_finite_differences", "check_gradient"),
    "fd_step": ("_finite_differences", "fd_step"),
    "OBJECTIVES": ("_objectives", "OBJECTIVES"),
    "DimensionlessScene": ("_objectives", "DimensionlessScene"),
    "GradientResult": ("_objectives", "GradientResult"),
    "value_and_grad": ("_gradients", "value_and_grad"),
    "value_and_grad_many": ("_gradients", "value_and_grad_many"),
    "profile_sensitivity": ("_sensitivity", "profile_sensitivity"),
    "ProfileSensitivity": ("_sensitivity", "ProfileSensitivity"),
    "scene_model": ("_gradients", "scene_model"),
    "value_and_grad_dimensionless": ("_gradients", "value_and_grad_dimensionless"),
    "RadialGrid": ("_operators.grid", "RadialGrid"),
    "clustered_grid": ("_operators.grid", "clustered_grid"),
    "uniform_grid": ("_operators.grid", "uniform_grid"),
    "ElasticKernel": ("_operators.kernel", "ElasticKernel"),
    "elastic_kernel": ("_operators.kernel", "elastic_kernel"),
    "Observables": ("_model.observables", "Observables"),
    "observe": ("_model.observables", "observe"),
    "AbstractProfile": ("_operators.profiles", "AbstractProfile"),
    "BernsteinProfile": ("_operators.profiles", "BernsteinProfile"),
    "PowerLaw": ("_operators.profiles", "PowerLaw"),
    "TabulatedProfile": ("_operators.profiles", "TabulatedProfile"),
    "TwoPower": ("_operators.profiles", "TwoPower"),
    "normalised_k": ("_operators.profiles", "normalised_k"),
    "DryImpact": ("_resolution", "DryImpact"),
    "auto_resolution": ("_resolution", "auto_resolution"),
    "resolve": ("_resolution", "resolve"),
    "GridTrial": ("_resolution", "GridTrial"),
    "Refinement": ("_resolution", "Refinement"),
    "refine_grid": ("_resolution", "refine_grid"),
    "simulate_refined": ("_resolution", "simulate_refined"),
    "GapGuard": ("_model.jacobian", "GapGuard"),
    "ehl_jacobian": ("_model.jacobian", "ehl_jacobian"),
    "SimulationResult": ("_results", "SimulationResult"),
    "TimeSeries": ("_results", "TimeSeries"),
    "BounceResult": ("_results", "BounceResult"),
    "BounceSeries": ("_results", "BounceSeries"),
    "BounceStop": ("_bounce", "BounceStop"),
    "bounce_stop": ("_simulate", "bounce_stop"),
    "FilmValidityWarning": ("_simulate", "FilmValidityWarning"),
    "film_validity": ("_model.film_spec", "film_validity"),
    "outer_film_check": ("_simulate", "outer_film_check"),
    "AbstractRosenbrock": ("_solver.rosenbrock", "AbstractRosenbrock"),
    "Rodas4": ("_solver.rosenbrock", "Rodas4"),
    "Rodas5P": ("_solver.rosenbrock", "Rodas5P"),
    "EHLJacobian": ("_model.jacobian", "EHLJacobian"),
    "StructuredChord": ("_solver.chord", "StructuredChord"),
    "limit_cores": ("_runtime.cores", "limit_cores"),
    "Scales": ("_model.scales", "Scales"),
    "Scene": ("_model.scales", "Scene"),
    "quasi_static_phi": ("_model.scales", "quasi_static_phi"),
    "scales": ("_model.scales", "scales"),
    "simulate": ("_simulate", "simulate"),
    "simulate_dimensionless": ("_simulate", "simulate_dimensionless"),
    "solver_from_name": ("_simulate", "solver_from_name"),
    "Smoothing": ("_model.smooth", "Smoothing"),
    "smooth_bubble_volume": ("_model.smooth", "smooth_bubble_volume"),
    "smooth_contact_area": ("_model.smooth", "smooth_contact_area"),
    "sealed_volume": ("_model.smooth", "sealed_volume"),
    "seal": ("_model.smooth", "seal"),
    "Seal": ("_model.smooth", "Seal"),
    "SolverConfig": ("_solve", "SolverConfig"),
    "Trajectory": ("_solve", "Trajectory"),
    "default_solver": ("_solve", "default_solver"),
    "kvaerno5_solver": ("_solve", "kvaerno5_solver"),
    "power_law_forcing": ("_solve", "power_law_forcing"),
    "solve": ("_solve", "solve"),
    "solve_compiled": ("_solve", "solve_compiled"),
    "tolerance_warnings": ("_solve", "tolerance_warnings"),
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
    from . import _resolution as resolution  # noqa: E402
    from ._bounce import BounceStop  # noqa: E402
    from ._checks import QuasiStaticWarning  # noqa: E402
    from ._finite_differences import GradientCheck, central_difference, check_gradient, fd_step  # noqa: E402
    from ._gradients import (  # noqa: E402
        scene_model,
        value_and_grad,
        value_and_grad_dimensionless,
        value_and_grad_many,
    )
    from ._model import scenes as scenes  # noqa: E402
    from ._model.discretise import GridConfig, bounce_grid, discretise, explicit_grid  # noqa: E402
    from ._model.dynamics import Discretisation, Forcing, profile_forcing, vector_field  # noqa: E402
    from ._model.film_choice import FilmChoice, choose_film, solid_inertia  # noqa: E402
    from ._model.film_spec import FilmSpec, film_for, film_record, film_validity, validity  # noqa: E402
    from ._model.jacobian import EHLJacobian, GapGuard, ehl_jacobian  # noqa: E402
    from ._model.observables import Observables, observe  # noqa: E402
    from ._model.scales import Scales, Scene, quasi_static_phi, scales  # noqa: E402
    from ._model.smooth import Seal, Smoothing, seal, sealed_volume, smooth_bubble_volume, smooth_contact_area  # noqa: E402
    from ._objectives import OBJECTIVES, DimensionlessScene, GradientResult  # noqa: E402
    from ._operators import dry_contact as dry_contact  # noqa: E402
    from ._operators.films import (  # noqa: E402
        AbstractFilm,
        CavitatingFilm,
        GasFilm,
        IncompressibleFilm,
        cavitating_film,
        gas_film,
    )
    from ._operators.grid import RadialGrid, clustered_grid, uniform_grid  # noqa: E402
    from ._operators.kernel import ElasticKernel, elastic_kernel  # noqa: E402
    from ._operators.profiles import (  # noqa: E402
        AbstractProfile,
        BernsteinProfile,
        PowerLaw,
        TabulatedProfile,
        TwoPower,
        normalised_k,
    )
    from ._resolution import (  # noqa: E402
        DryImpact,
        GridTrial,
        Refinement,
        auto_resolution,
        refine_grid,
        resolve,
        simulate_refined,
    )
    from ._results import BounceResult, BounceSeries, SimulationResult, TimeSeries  # noqa: E402
    from ._runtime.cache import enable_compilation_cache  # noqa: E402
    from ._runtime.cores import limit_cores  # noqa: E402
    from ._runtime.precision import enable_float64, float64_enabled  # noqa: E402
    from ._sensitivity import ProfileSensitivity, profile_sensitivity  # noqa: E402
    from ._simulate import (  # noqa: E402
        FilmValidityWarning,
        bounce_stop,
        outer_film_check,
        simulate,
        simulate_dimensionless,
        solver_from_name,
    )
    from ._solve import (  # noqa: E402
        SolverConfig,
        Trajectory,
        default_solver,
        kvaerno5_solver,
        power_law_forcing,
        solve,
        solve_compiled,
        tolerance_warnings,
        traced_config,
    )
    from ._solver.chord import StructuredChord  # noqa: E402
    from ._solver.rosenbrock import AbstractRosenbrock, Rodas4, Rodas5P  # noqa: E402
    from ._status import Status  # noqa: E402
    from ._sweep import SweepResult, sweep  # noqa: E402
    from .calibration import FilmData, FitResult, film_data, fit  # noqa: E402
