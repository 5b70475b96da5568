"""ehl-jax: differentiable soft elastohydrodynamic impact of a power-law tip on a rigid wall.

Importing the package turns on float64 in JAX: every computation runs in double precision.
"""

import os

# One OpenBLAS thread unless the user chose otherwise: jaxlib's dense LU runs on the bundled
# OpenBLAS, whose 2-thread default stalls badly on a loaded 2-core machine. Set
# OPENBLAS_NUM_THREADS before importing ehl_jax (or numpy/jax) to change it.
os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import jax  # noqa: E402

jax.config.update("jax_enable_x64", True)

from . import baseline, dry_contact, resolution  # noqa: E402
from .baseline import BaselineConfig, BaselineResult, simulate_baseline  # noqa: E402
from .api import QuasiStaticWarning, simulate, simulate_dimensionless, solver_from_name  # noqa: E402
from .discretise import GridConfig, discretise  # noqa: E402
from .dynamics import Discretisation, Forcing, vector_field  # noqa: E402
from .gradients import DesignOutputs, GradientResult, value_and_grad, value_and_grad_dimensionless  # noqa: E402
from .grid import RadialGrid, clustered_grid, uniform_grid  # noqa: E402
from .kernel import ElasticKernel, elastic_kernel  # noqa: E402
from .results import EndObservables, SimulationResult, TimeSeries, end_observables  # noqa: E402
from .scales import Scales, Scene, quasi_static_phi, scales  # noqa: E402
from .smooth import Smoothing, smooth_bubble_volume, smooth_contact_area  # noqa: E402
from .solve import (  # noqa: E402
    SolverConfig,
    Status,
    Trajectory,
    default_solver,
    power_law_forcing,
    solve,
    solve_compiled,
    traced_config,
)
from .sweep import SweepResult, sweep  # noqa: E402
from .resolution import DryImpact, auto_resolution, resolve  # noqa: E402

__version__ = "0.1.0"

__all__ = [
    "BaselineConfig",
    "BaselineResult",
    "baseline",
    "simulate_baseline",
    "DesignOutputs",
    "DryImpact",
    "auto_resolution",
    "resolution",
    "resolve",
    "Discretisation",
    "GradientResult",
    "Smoothing",
    "smooth_bubble_volume",
    "smooth_contact_area",
    "value_and_grad",
    "value_and_grad_dimensionless",
    "ElasticKernel",
    "EndObservables",
    "Forcing",
    "GridConfig",
    "QuasiStaticWarning",
    "RadialGrid",
    "Scales",
    "Scene",
    "SimulationResult",
    "SolverConfig",
    "SweepResult",
    "Status",
    "TimeSeries",
    "Trajectory",
    "clustered_grid",
    "default_solver",
    "discretise",
    "dry_contact",
    "elastic_kernel",
    "end_observables",
    "power_law_forcing",
    "quasi_static_phi",
    "scales",
    "simulate",
    "simulate_dimensionless",
    "solve",
    "solve_compiled",
    "traced_config",
    "solver_from_name",
    "sweep",
    "uniform_grid",
    "vector_field",
]
