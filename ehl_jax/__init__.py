"""ehl-jax: differentiable soft elastohydrodynamic impact of a tip on a rigid wall.

The public API (docs/api.md). Importing the package turns on float64 in JAX: every
computation runs in double precision. The model is docs/model.md.
"""

import os

# One OpenBLAS thread unless the user chose otherwise: jaxlib's dense LU runs on the bundled
# OpenBLAS, whose 2-thread default stalls badly on a loaded 2-core machine. Set
# OPENBLAS_NUM_THREADS before importing ehl_jax (or numpy/jax) to change it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from . import _dry_contact as dry_contact  # noqa: E402
from . import _resolution as resolution  # noqa: E402
from . import _scenes as scenes  # noqa: E402
from ._checks import QuasiStaticWarning  # noqa: E402
from ._cache import enable_compilation_cache  # noqa: E402
from ._discretise import GridConfig, discretise  # noqa: E402
from ._dynamics import Discretisation, Forcing, profile_forcing, vector_field  # noqa: E402
from ._finite_differences import GradientCheck, central_difference, check_gradient, fd_step  # noqa: E402
from ._gradients import (  # noqa: E402
    OBJECTIVES,
    DimensionlessScene,
    GradientResult,
    value_and_grad,
    value_and_grad_dimensionless,
)
from ._grid import RadialGrid, clustered_grid, uniform_grid  # noqa: E402
from ._kernel import ElasticKernel, elastic_kernel  # noqa: E402
from ._observables import Observables, observe  # noqa: E402
from ._profiles import AbstractProfile, PowerLaw, TabulatedProfile, TwoPower, normalised_k  # noqa: E402
from ._resolution import DryImpact, auto_resolution, resolve  # noqa: E402
from ._results import SimulationResult, TimeSeries  # noqa: E402
from ._scales import Scales, Scene, quasi_static_phi, scales  # noqa: E402
from ._simulate import simulate, simulate_dimensionless, solver_from_name  # noqa: E402
from ._smooth import Smoothing, smooth_bubble_volume, smooth_contact_area  # noqa: E402
from ._solve import SolverConfig, Trajectory, default_solver, power_law_forcing, solve, solve_compiled, traced_config  # noqa: E402
from ._status import Status  # noqa: E402
from ._sweep import SweepResult, sweep  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "AbstractProfile",
    "Discretisation",
    "DimensionlessScene",
    "DryImpact",
    "ElasticKernel",
    "Forcing",
    "GradientCheck",
    "GradientResult",
    "GridConfig",
    "OBJECTIVES",
    "Observables",
    "PowerLaw",
    "QuasiStaticWarning",
    "RadialGrid",
    "Scales",
    "Scene",
    "SimulationResult",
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
    "discretise",
    "dry_contact",
    "elastic_kernel",
    "enable_compilation_cache",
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
    "simulate_dimensionless",
    "smooth_bubble_volume",
    "smooth_contact_area",
    "solve",
    "solve_compiled",
    "solver_from_name",
    "sweep",
    "traced_config",
    "uniform_grid",
    "value_and_grad",
    "value_and_grad_dimensionless",
    "vector_field",
]
