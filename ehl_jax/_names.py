"""The names and defaults that the library and the command lines share (standard library only).

One definition each: the library's modules read them from here, and so do the parsers of
``ehl-jax`` and ``ehl-optimize``, which must build (``--help``, usage errors) without importing
JAX. The library's own tables (the solver factories of ``_simulate``, the objectives of
``_gradients``, the fluids of ``_films``) are keyed by these names; tests/unit/test_names.py checks
that every table has exactly these keys.
"""

from __future__ import annotations

__all__ = [
    "DIMENSIONLESS_FIELDS",
    "FILM_NAMES",
    "FIT_GRID",
    "FIT_MODES",
    "FLUID_NAMES",
    "KNUDSEN_VALID_MAX",
    "LARGE_GRID",
    "LARGE_GRID_MAX_STEPS",
    "MAX_STEPS",
    "TIGHT_RTOL",
    "default_max_steps",
    "MESH_DEFAULTS",
    "OBJECTIVE_NAMES",
    "PHI_LIMIT",
    "SCENE_DEFAULTS",
    "SCENE_FIELDS",
    "SLIP_MODELS",
    "SOLVER_NAMES",
    "TIP_FILES",
]

# the solver's step limit per solve (ehl_jax.SolverConfig.max_steps), and the limit that
# ehl_jax.auto_resolution and the command lines give a grid of more than LARGE_GRID cells
MAX_STEPS = 4096
LARGE_GRID, LARGE_GRID_MAX_STEPS = 400, 16384
# the most cells the grid refinement of an under-resolved run may use (ehl_jax.refine_grid, --max-grid)
REFINE_MAX_CELLS = 1600
TIGHT_RTOL = 1e-8


def default_max_steps(cells: int, rtol: float | None = None) -> int:
    """The command lines' step limit: ``LARGE_GRID_MAX_STEPS`` above ``LARGE_GRID`` cells or at rtol
    ``TIGHT_RTOL`` and below (the default solver needed 5232 accepted steps at rtol 1e-10 on a
    uniform 200-cell grid, and a bounce of n = 8, St = 1e4 on 400 cells at rtol 1e-8 4096 steps:
    docs/benchmarks.md, Tight tolerances, and docs/bounce.md), else ``MAX_STEPS``."""
    tight = rtol is not None and rtol <= TIGHT_RTOL
    return LARGE_GRID_MAX_STEPS if cells > LARGE_GRID or tight else MAX_STEPS


# the solvers that a run may name (ehl_jax._simulate.solver_from_name); rodas4 is the default
SOLVER_NAMES = ("kvaerno5", "kvaerno3", "implicit_euler", "rodas4", "rodas5p")
# the end-state quantities that the gradients and the design loop may name (ehl_jax._objectives.OBJECTIVES)
OBJECTIVE_NAMES = (
    "bubble_volume",
    "bubble_volume_exact",
    "bubble_volume_physical",
    "bubble_volume_physical_exact",
    "contact_area",
    "contact_area_physical",
    "contact_area_exact",
    "contact_area_exact_physical",
    "dimple_depth",
    "h_min",
    "t_end",
    "u_center",
    "p_peak",
    "p_peak_exact",
    "p_peak_physical",
    "footprint_radius",
    "footprint_radius_physical",
    "tip_volume",
    "tip_volume_physical",
    "restitution",
    "contact_time",
    "peak_velocity",
    "min_pressure",
)
# the Scene fields a gradient may be taken with respect to, physical and dimensionless
SCENE_FIELDS = ("n", "k", "approach_speed", "mass", "e_star", "viscosity")
DIMENSIONLESS_FIELDS = ("n", "stokes")
# the fluids of ehl_jax._operators.films.FLUIDS, the film models and the slip models
FLUID_NAMES = ("air", "water", "glycerol", "silicone-oil")
FILM_NAMES = ("incompressible", "gas", "cavitating")
SLIP_MODELS = ("none", "first-order", "veijola")
# the largest Knudsen number lambda / h at which each slip model holds (docs/model.md#films):
# no slip in the continuum regime, first-order slip in the slip regime, and Veijola et al.'s fit of
# the linearised-Boltzmann flow rates over the range it was fitted to
KNUDSEN_VALID_MAX = {"none": 0.01, "first-order": 0.1, "veijola": 880.0}
# the quasi-static film's limit: an inertial stress phi^(6/5) of 0.02 (docs/model.md#film-choice)
PHI_LIMIT = 0.02 ** (5 / 6)
# the elastomer hemisphere of ehl_jax.scenes.default_scene (SI units)
# the calibration's default grid (ehl_jax.fit, ehl-jax fit: 64 clustered cells; docs/benchmarks.md,
# Calibration) and the AD modes of its Jacobian
FIT_GRID = 64
FIT_MODES = ("auto", "forward", "reverse")

SCENE_DEFAULTS = dict(
    radius=7.1e-3, young=1.1e6, poisson=0.47, density=1140.0, viscosity=1.81e-5, approach_speed=0.05
)

# the tip's mesh (ehl_jax.io.write_stl, ehl-jax mesh, ehl-jax export-profile): the backing [m]
# between the rim and the base plane, vertices per ring (chord error R (1 - cos(pi / 256)) =
# 7.5e-5 R), rings on the tip; the mould's wall [m] around the cavity and its floor [m] below the
# apex (ehl_jax.io.write_mould_stl)
MESH_DEFAULTS = dict(base=2e-3, segments=256, rings=128, mould_wall=3e-3, mould_floor=3e-3)
# the files of a tip's export (ehl-jax export-profile, every ehl-optimize run): the closed mesh,
# the profile resampled at the mesh's rings in millimetres, the mould's negative
TIP_FILES = dict(stl="tip.stl", csv="tip.csv", mould="mould.stl")
