"""The flag groups of the computing commands, defined once for ``ehl-jax simulate``, ``bounce``,
``gradient``, ``sweep`` and ``ehl-optimize`` (standard library only: ``--help`` imports no JAX).

- ``add_scene_flags``: the scene (--n, --stokes, --radius, --k, --profile, --V, --mass, --e-star,
  --eta, --density, --poisson, --body-radius); ``sweep`` takes lists for --n, --stokes and --V;
- ``add_film_flags``: the fluid and film model (--fluid, --film, --ambient-pressure,
  --mean-free-path, --cavitation-pressure, --slip, --force);
- ``add_numerics_flags``: --grid, --solver, --uniform, --rtol, --atol, --max-steps, --accuracy;
- ``add_run_flags``: --config, --out and the process flags (--no-cache, --cores);
- ``flags_of`` and ``write_flags``: the effective flags of a run, written to its folder as
  config.json, which ``--config`` reads back.

One name, one meaning and one default per flag. Where a command must differ it says so in its
help: the design loop picks its grid by ``ehl_jax.auto_resolution`` (``--grid`` has no fixed
default there), the sweep and the design loop start from the elastomer hemisphere in air
(``ehl_jax._names.SCENE_DEFAULTS``) where the single-run commands need the scene in full.
"""

from __future__ import annotations

import json
from pathlib import Path

from ehl_jax._names import (
    FILM_NAMES,
    FLUID_NAMES,
    LARGE_GRID,
    LARGE_GRID_MAX_STEPS,
    MAX_STEPS,
    REFINE_MAX_CELLS,
    SCENE_DEFAULTS,
    SLIP_MODELS,
    SOLVER_NAMES,
    TIGHT_RTOL,
)

from ._common import add_process_flags, add_tolerance_flags

__all__ = [
    "ACCURACY_HELP",
    "COMMON_FLAGS",
    "DEFAULT_GRID",
    "DEFAULT_STOKES",
    "add_film_flags",
    "add_numerics_flags",
    "add_refine_flags",
    "add_run_flags",
    "add_scene_flags",
    "flags_of",
    "write_flags",
]

DEFAULT_STOKES = 1000.0
DEFAULT_GRID = 200
# the flags that every computing command takes, with the same name and meaning
COMMON_FLAGS = (
    "--n",
    "--radius",
    "--V",
    "--mass",
    "--e-star",
    "--eta",
    "--density",
    "--poisson",
    "--fluid",
    "--film",
    "--ambient-pressure",
    "--mean-free-path",
    "--cavitation-pressure",
    "--grid",
    "--solver",
    "--uniform",
    "--rtol",
    "--atol",
    "--max-steps",
    "--accuracy",
    "--config",
    "--out",
    "--no-cache",
    "--cores",
)
RADIUS_HELP = (
    "tip radius R [m]: the tip r^n/(2k) through the normalisation point z = R/10 at r = R/sqrt(5), "
    "k = 5^(1 - n/2) R^(n-1) following n (n = 2: the sphere of radius R, k = R)"
)
_HEMISPHERE = (
    "the elastomer hemisphere in air: R = {radius:g} m, E = {young:g} Pa, nu = {poisson:g}, "
    "rho = {density:g} kg/m^3, V0 = {approach_speed:g} m/s"
).format(**SCENE_DEFAULTS)
ACCURACY_HELP = (
    "relative accuracy of the bubble volume (e.g. 0.01): grid and tolerances from the "
    "automatic-resolution rule (docs/model.md#resolution) unless --grid/--rtol/--atol say otherwise; "
    "with --grid, a warning when the grid is coarser than the rule asks; with --fluid and no --film, "
    "the film model is chosen to meet it (there 0.01 when not given; model.md#film-choice)"
)
# the destinations a run does not take from a file (they name the file, or are set by the program)
_NOT_FLAGS = ("help", "version", "config", "func", "command")


def add_scene_flags(p, kind: str = "point") -> None:
    """The scene flags of a command: kind 'point' (simulate, bounce, gradient: a dimensionless
    run, or a physical scene given in full), 'sweep' (lists of n and St or V0; the physical
    material defaults to the hemisphere) or 'design' (ehl-optimize: physical, the hemisphere's
    defaults, the start of the design)."""
    lists = kind == "sweep"
    if lists:
        p.add_argument(
            "--n",
            default="1.5,2,3,6",
            metavar="LIST",
            help="comma-separated exponents of f = r^n/(2k), in [1, 16] (default 1.5,2,3,6)",
        )
        p.add_argument(
            "--stokes",
            default=None,
            metavar="LIST",
            help="comma-separated Stokes numbers St > 0 of a dimensionless sweep (default 100,1000)",
        )
    elif kind == "design":
        p.add_argument(
            "--n", type=float, default=2.0, help="initial exponent n of f = r^n/(2k), in [1, 16] (default 2)"
        )
    else:
        p.add_argument(
            "--n", type=float, default=None, help="profile exponent of f = r^n/(2k), in [1, 16] (default 2)"
        )
        p.add_argument(
            "--stokes",
            type=float,
            help=f"Stokes number St of a dimensionless run (default {DEFAULT_STOKES:g})",
        )
    if kind == "point":
        title = (
            "physical scene (SI units; instead of --stokes; all of --k or --radius, --V, --mass, --e-star, "
            "--eta, where --eta may come from --fluid)"
        )
    elif lists:
        title = (
            "physical sweep (SI units; instead of --stokes): n x V0, the tip through the normalisation point "
            f"of --radius (k follows n); material defaults: {_HEMISPHERE}"
        )
    else:
        title = f"scene (SI units; defaults: {_HEMISPHERE})"
    phys = p.add_argument_group(title)
    default = (lambda text: "") if kind == "point" else (lambda text: f" (default {text})")
    phys.add_argument(
        "--radius",
        type=float,
        default=None,
        metavar="R",
        help=RADIUS_HELP
        + ("; instead of --k" if kind != "sweep" else "")
        + default(f"{SCENE_DEFAULTS['radius']:g}"),
    )
    if kind != "sweep":
        phys.add_argument(
            "--k",
            type=float,
            default=None,
            help="profile constant k of f = r^n/(2k) [m^(n-1)]; n = 2: radius R (instead of --radius)",
        )
    if kind == "point":
        phys.add_argument(
            "--profile",
            metavar="FILE.csv",
            help="a tabulated tip instead of --n/--k/--radius: two columns r and z in metres from the "
            "apex (0, 0), rising; an optional header line",
        )
    if lists:
        phys.add_argument(
            "--V", default=None, metavar="LIST", help="comma-separated approach speeds V0 [m/s]"
        )
    else:
        phys.add_argument(
            "--V",
            type=float,
            default=None,
            help="approach speed V0 [m/s]" + default(f"{SCENE_DEFAULTS['approach_speed']:g}"),
        )
    phys.add_argument("--mass", type=float, default=None, help="mass m [kg]" + default("(2/3) pi rho R^3"))
    phys.add_argument(
        "--e-star",
        type=float,
        default=None,
        help="contact modulus E* = E/(1 - nu^2) [Pa]" + default("E/(1 - nu^2), E = 1.1 MPa"),
    )
    phys.add_argument(
        "--eta",
        type=float,
        default=None,
        help="film viscosity [Pa s] (default: the --fluid's"
        + (")" if kind == "point" else f"; air, {SCENE_DEFAULTS['viscosity']:g})"),
    )
    density = "" if kind == "point" else f" (default {SCENE_DEFAULTS['density']:g})"
    poisson = " (default 0.5)" if kind == "point" else f" (default {SCENE_DEFAULTS['poisson']:g})"
    # the design loop reads its defaults from the flags; the sweep's scene fills them in itself
    design = kind == "design"
    phys.add_argument(
        "--density",
        type=float,
        default=SCENE_DEFAULTS["density"] if design else None,
        help=f"solid density [kg/m^3], for the quasi-static check phi{density}",
    )
    phys.add_argument(
        "--poisson",
        type=float,
        default=SCENE_DEFAULTS["poisson"] if design else None,
        help=f"Poisson ratio of the solid, for phi{poisson}",
    )
    if kind == "point":
        phys.add_argument(
            "--body-radius",
            type=float,
            help="radius of the body [m]: its film ends there (R_out = radius / L; default 6 L)",
        )
    return phys


def add_film_flags(p, kind: str = "point") -> None:
    """The fluid and film model of a physical scene (docs/model.md, "Film models: gas and
    cavitation" and "Choosing the film model"). kind 'design': the loop solves the
    incompressible film; the fluid's properties feed the start scene's validity check."""
    film = p.add_argument_group("fluid and film model (physical scene)")
    film.add_argument(
        "--fluid",
        choices=FLUID_NAMES,
        help="the film fluid at 20 C: its viscosity (unless --eta), mean free path and cavitation "
        "pressure" + (" (default air)" if kind == "design" else ""),
    )
    if kind == "design":
        film.add_argument(
            "--film",
            choices=FILM_NAMES,
            help="the film model: the design loop solves the incompressible one (other models are "
            "refused; the start scene's check warns where the fluid needs another)",
        )
    else:
        film.add_argument(
            "--film",
            choices=FILM_NAMES,
            help="force the film model (default: chosen from the scene's groups at --accuracy when "
            "a fluid is named, docs/model.md#film-choice; else incompressible; gas: compressible "
            "with slip; cavitating: a liquid that cavitates)",
        )
    film.add_argument(
        "--ambient-pressure", type=float, metavar="PA", help="ambient pressure [Pa] (default 101325)"
    )
    film.add_argument(
        "--mean-free-path",
        type=float,
        metavar="M",
        help="mean free path of the gas at the ambient pressure [m] (air: 68e-9)",
    )
    film.add_argument(
        "--cavitation-pressure",
        type=float,
        metavar="PA",
        help="absolute cavitation pressure of the liquid [Pa] (water: its vapour pressure, 2339)",
    )
    if kind != "design":
        film.add_argument(
            "--slip",
            choices=SLIP_MODELS,
            default=None,
            help="gas film flow factor: none (Q = 1), first-order (Q = 1 + 6 Kn, valid to Kn ~ 0.1; "
            "default with --film gas) or veijola (Q = 1 + 9.638 Kn^1.159, the fit of the "
            "linearised-Boltzmann flow rates, Kn up to 880); without --film the chooser picks it",
        )
    if kind == "point":
        film.add_argument(
            "--force",
            action="store_true",
            help="run a scene whose solid inertia phi^(6/5) exceeds 1 (refused otherwise)",
        )


def add_numerics_flags(p, kind: str = "point", *, accuracy: float | None = None, accuracy_help: str = ""):
    """--grid, --solver, --uniform, --rtol, --atol, --max-steps and --accuracy (default ``accuracy``,
    what it does in this command ``accuracy_help``); returns the group for more options."""
    num = p.add_argument_group("numerics")
    grid = (
        f"number of cells (default {DEFAULT_GRID})"
        if kind != "design"
        else "cells of the design grid (default: ehl_jax.auto_resolution at the start's St for "
        "--accuracy: the design loop picks its grid, where the other commands default to "
        f"{DEFAULT_GRID})"
    )
    num.add_argument("--grid", type=int, default=None, metavar="N", help=grid)
    num.add_argument(
        "--solver",
        default="rodas4",
        choices=tuple(SOLVER_NAMES),
        help="solver (default rodas4, safe at rtol <= 1e-6; kvaerno5 is safe from 1e-4)",
    )
    add_tolerance_flags(num)
    num.add_argument(
        "--max-steps",
        type=int,
        default=None,
        metavar="M",
        help=f"the solver's step limit per solve (an integer >= 1; default {MAX_STEPS}, "
        f"{LARGE_GRID_MAX_STEPS} above {LARGE_GRID} cells or at --rtol {TIGHT_RTOL:g} and below): "
        "a run that needs more ends 'max_steps'",
    )
    said = "off" if accuracy is None else f"{accuracy:g}"
    num.add_argument(
        "--accuracy", type=float, default=accuracy, metavar="A", help=f"{accuracy_help} (default {said})"
    )
    return num


DEFAULT_MAX_GRID = REFINE_MAX_CELLS


def add_refine_flags(group) -> None:
    """--no-refine and --max-grid: the grid refinement of an under-resolved run
    (``ehl_jax.refine_grid``; docs/model.md#resolution)."""
    group.add_argument(
        "--no-refine",
        action="store_true",
        help="one run on --grid, as before: an under-resolved neck (fewer than 12 cells) is only warned of "
        "(default: rerun on finer grids until it is resolved, and a contact once more on 1.5 x the cells; "
        "exit 1 if --max-grid is reached first)",
    )
    group.add_argument(
        "--max-grid",
        type=int,
        default=DEFAULT_MAX_GRID,
        metavar="N",
        help=f"the most cells the refinement may use (default {DEFAULT_MAX_GRID}, at most what the memory "
        "allows)",
    )


def add_run_flags(p, default_out: str) -> None:
    """--config FILE, --out DIR and the process flags (--no-cache, --cores)."""
    p.add_argument(
        "--config",
        metavar="FILE",
        help="a JSON (or TOML) file of flags: the flags' names as keys (dashes or underscores), as in "
        "the config.json a run writes; flags on the command line override it",
    )
    p.add_argument("--out", default=default_out, metavar="DIR", help=f"output folder (default {default_out})")
    add_process_flags(p)


def flags_of(args, parser) -> dict:
    """The run's flags by destination (``parser``'s, program-set ones left out), JSON-ready:
    a --profile table's path made absolute, so that the file reruns from anywhere."""
    out = {}
    for action in parser._actions:
        if action.dest in _NOT_FLAGS or not hasattr(args, action.dest):
            continue
        value = getattr(args, action.dest)
        if action.dest == "profile" and isinstance(value, str) and Path(value).is_file():
            value = str(Path(value).resolve())
        out[action.dest] = value
    return out


def write_flags(folder, flags: dict | None) -> None:
    """``folder``/config.json: the run's flags (``flags_of``); ``--config`` reads it back."""
    if flags is None:
        return
    Path(folder, "config.json").write_text(json.dumps(flags, indent=2, sort_keys=True) + "\n")
