"""Command line interface: ``ehl-jax COMMAND ...`` (``python -m ehl_jax.cli COMMAND ...``).

Commands:

    simulate   one run, dimensionless (--n, --stokes) or physical (--n, --k, --V, --mass,
               --e-star, --eta; SI units), to rebound onset; writes result.json, result.npz
               and summary.png to --out.
    gradient   an objective of the end state (default: the bubble volume) and its gradient
               with respect to n and St (dimensionless) or n, k and V0 (physical), optionally
               checked against central finite differences (--check-fd); writes gradient.json.
    reproduce  the paper's figures 2 and 3, its table (as printed and in full), converged
               values with error bars, its first-order scheme beside them and an n-sweep;
               writes report.md, report.json and PNGs (--quick: a CI-sized preset).
    sweep      every (n, St) of two lists, one task per scene on Dask (--workers K local
               processes, default one per core, or --scheduler ADDRESS), each row written to
               sweep.zarr as it finishes (a rerun skips finished rows); --batch: batched with
               jax.vmap in this process; writes sweep.json and sweep.png.

``main(argv)`` returns the exit code: 0 when the run ends in rebound or contact, 1 when the
solver reports a failure (the outputs are still written), 2 on bad input or an output that
cannot be written (printed as ``error: <message>`` on stderr, one line). Every input is checked
before any compute (ehl_jax._checks, ehl_jax.io.check_writable_dir), and the output folder is
written whole or not at all (ehl_jax.io.atomic_dir).
"""

# Nothing here imports JAX at module level: building the parser (and so --help, --version and
# usage errors) stays fast. The command functions import ehl_jax (which pins BLAS to one thread,
# see ehl_jax/__init__.py) after _prepare() has turned on the persistent compilation cache.
import argparse
import math
import os
import sys
import time
import warnings
from pathlib import Path

__all__ = ["main", "build_parser", "run", "exit_now"]

# Literal copies of the library's names, so that the parser needs no JAX import; a test checks
# that they equal ehl_jax._simulate.SOLVER_NAMES, ehl_jax._gradients.OBJECTIVES, SCENE_FIELDS,
# DIMENSIONLESS_FIELDS and ehl_jax._checks.PHI_LIMIT.
SOLVER_NAMES = ("kvaerno5", "kvaerno3", "implicit_euler", "rodas4", "rodas5p")
OBJECTIVES = (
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
SCENE_FIELDS = ("n", "k", "approach_speed", "mass", "e_star", "viscosity")
# ehl_jax._films.FLUIDS, FILM_NAMES and SLIP_MODELS
FLUID_NAMES = ("air", "water", "glycerol", "silicone-oil")
FILM_NAMES = ("incompressible", "gas", "cavitating")
SLIP_MODELS = ("none", "first-order")
DIMENSIONLESS_FIELDS = ("n", "stokes")
PHI_LIMIT = 0.02 ** (5 / 6)  # phi^(6/5) = 0.02

DEFAULT_STOKES = 1000.0
DEFAULT_GRID = 200
DEFAULT_OUT = "runs/simulate"
# (flag, attribute of the parsed namespace, Scene field)
PHYSICAL_FLAGS = (
    ("--k", "k", "k"),
    ("--V", "V", "approach_speed"),
    ("--mass", "mass", "mass"),
    ("--e-star", "e_star", "e_star"),
    ("--eta", "eta", "viscosity"),
)
OPTIONAL_PHYSICAL_FLAGS = (("--density", "density", "density"), ("--poisson", "poisson", "poisson"),
                           ("--body-radius", "body_radius", "body_radius"))
_NEEDED = " ".join(flag for flag, _, _ in PHYSICAL_FLAGS)

DEFAULT_GRADIENT_OUT = "runs/gradient"
DEFAULT_OBJECTIVE = "bubble_volume"
DEFAULT_OBJECTIVE_PHYSICAL = "bubble_volume_physical"
WRT_DIMENSIONLESS = ("n", "stokes")
WRT_PHYSICAL = ("n", "k", "approach_speed")
# central differences (f(x + h) - f(x - h)) / 2h with h = 1e-4 |x| (ehl_jax.check_gradient)
FD_TIGHT_TOL = 1e-7  # looser solver tolerances: a note that the differences carry solver noise


def check_exponent(n):
    from ehl_jax._checks import check_exponent as check

    return check(n)


def check_positive(name, value):
    from ehl_jax._checks import check_positive as check

    return check(name, value)


def _version() -> str:
    from importlib import metadata

    try:
        return metadata.version("ehl-jax")
    except metadata.PackageNotFoundError:
        import ehl_jax

        return ehl_jax.__version__


class _UsageError(Exception):
    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors reach main() (which returns 2) instead of exiting."""

    def error(self, message):
        raise _UsageError(self, message)

    def _get_values(self, action, arg_strings):
        # "--flag=--": argparse drops the "--" and hands the flag's type an empty list
        if action.nargs is None and action.option_strings and not [a for a in arg_strings if a != "--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value, got '--'")
        return super()._get_values(action, arg_strings)


def _add_point(p) -> None:
    """--n, --stokes and the physical flags, shared by simulate and gradient."""
    p.add_argument(
        "--n", type=float, default=None, help="profile exponent of f = r^n/(2k), in [1, 16] (default 2)"
    )
    p.add_argument("--stokes", type=float, help=f"Stokes number St (default {DEFAULT_STOKES:g})")
    phys = p.add_argument_group("physical scene (SI units; instead of --stokes)")
    phys.add_argument("--k", type=float, help="profile constant k of f = r^n/(2k) [m^(n-1)]; n = 2: radius R")
    phys.add_argument("--profile", metavar="FILE.csv",
                      help="a tabulated tip instead of --n/--k: two columns r and z in metres from the apex "
                           "(0, 0), rising; an optional header line")
    phys.add_argument("--V", type=float, help="approach speed V0 [m/s]")
    phys.add_argument("--mass", type=float, help="mass m [kg]")
    phys.add_argument("--e-star", type=float, help="contact modulus E* = E/(1 - nu^2) [Pa]")
    phys.add_argument("--eta", type=float, help="film viscosity [Pa s]")
    phys.add_argument("--density", type=float, help="solid density [kg/m^3], for the quasi-static check phi")
    phys.add_argument("--poisson", type=float, help="Poisson ratio of the solid, for phi (default 0.5)")
    phys.add_argument("--body-radius", type=float,
                      help="radius of the body [m]: its film ends there (R_out = radius / L; default 6 L)")


def _add_numerics(p):
    """--grid, --uniform, --solver, --rtol, --atol; returns the group for more options."""
    num = p.add_argument_group("numerics")
    num.add_argument("--grid", type=int, default=None, metavar="N", help=f"number of cells (default {DEFAULT_GRID})")
    num.add_argument("--uniform", action="store_true", help="uniform grid (default: clustered at the rim)")
    num.add_argument(
        "--solver", default="rodas4", choices=tuple(SOLVER_NAMES),
        help="solver (default rodas4, safe at rtol <= 1e-6; kvaerno5 is safe from 1e-4)"
    )
    num.add_argument("--rtol", type=float, default=None, help="relative tolerance (default 1e-6)")
    num.add_argument("--atol", type=float, default=None, help="absolute tolerance (default 1e-6)")
    return num


def _add_film(p) -> None:
    """The fluid and the film model of a physical scene (docs/model.md section 20)."""
    film = p.add_argument_group("fluid and film model (physical scene)")
    film.add_argument("--fluid", choices=FLUID_NAMES,
                      help="the film fluid at 20 C: its viscosity (unless --eta), mean free path, cavitation pressure")
    film.add_argument("--film", choices=FILM_NAMES,
                      help="force the film model (default: chosen from the scene's groups when the fluid is "
                           "named, docs/model.md section 21; else incompressible; gas: compressible with slip; "
                           "cavitating: a liquid that cavitates)")
    film.add_argument("--ambient-pressure", type=float, metavar="PA", help="ambient pressure [Pa] (default 101325)")
    film.add_argument("--mean-free-path", type=float, metavar="M",
                      help="mean free path of the gas at the ambient pressure [m] (air: 68e-9)")
    film.add_argument("--cavitation-pressure", type=float, metavar="PA",
                      help="absolute cavitation pressure of the liquid [Pa] (water: its vapour pressure, 2339)")
    film.add_argument("--slip", choices=SLIP_MODELS, default=None,
                      help="gas film flow factor: none (Q = 1) or first-order (Q = 1 + 6 Kn; default with "
                           "--film gas; without --film the chooser picks it)")
    film.add_argument("--force", action="store_true",
                      help="run a scene whose solid inertia phi^(6/5) exceeds 1 (refused otherwise)")


def _add_simulate(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="one run to rebound onset",
        description=(
            "Run one impact to rebound onset and write DIR/result.json, DIR/result.npz and "
            "DIR/summary.png. Give either --stokes (dimensionless run) or all of --k --V --mass "
            "--e-star --eta (a physical scene in SI units); default --stokes 1000."
        ),
    )
    _add_point(p)
    _add_film(p)
    num = _add_numerics(p)
    num.add_argument("--accuracy", type=float, default=None, metavar="A",
                     help="relative accuracy of the bubble volume (e.g. 0.01): grid and tolerances from the "
                          "automatic-resolution rule (docs/model.md section 16) unless --grid/--rtol/--atol say "
                          "otherwise; with --grid, a warning when the grid is coarser than the rule asks; with "
                          "--fluid and no --film, the film model is chosen to meet it (default 0.01; section 21)")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"output folder (default {DEFAULT_OUT})")
    _add_cache_flag(p)
    p.set_defaults(func=_cmd_simulate)


def _add_gradient(sub) -> None:
    p = sub.add_parser(
        "gradient",
        help="an objective of the end state and its gradient",
        description=(
            "Run one impact to rebound onset, differentiating an objective of the end state, and "
            "write DIR/gradient.json. Dimensionless (--n, --stokes; default --stokes 1000): the "
            "gradient with respect to n and St. Physical (--n --k --V --mass --e-star --eta, SI "
            "units): with respect to n, k and V0. --check-fd compares each component with a "
            "central finite difference (two more runs per parameter)."
        ),
    )
    _add_point(p)
    grad = p.add_argument_group("gradient")
    grad.add_argument(
        "--objective",
        choices=tuple(OBJECTIVES),
        metavar="NAME",
        help=(
            f"objective, one of {', '.join(OBJECTIVES)} (default {DEFAULT_OBJECTIVE}; physical "
            f"scene: {DEFAULT_OBJECTIVE_PHYSICAL})"
        ),
    )
    grad.add_argument(
        "--wrt",
        metavar="NAMES",
        help=(
            f"comma-separated parameters (default {','.join(WRT_DIMENSIONLESS)}; physical scene "
            f"{','.join(WRT_PHYSICAL)}, there any of {','.join(SCENE_FIELDS)})"
        ),
    )
    grad.add_argument(
        "--mode", default="forward", choices=("forward", "reverse"), help="AD mode (default forward: cheaper for a few parameters)"
    )
    grad.add_argument(
        "--check-fd",
        action="store_true",
        help=(
            "also central finite differences, step h = 1e-4 |x| (ehl_jax.check_gradient)"
        ),
    )
    _add_numerics(p)
    p.add_argument(
        "--out",
        default=DEFAULT_GRADIENT_OUT,
        metavar="DIR",
        help=f"output folder (default {DEFAULT_GRADIENT_OUT})",
    )
    _add_cache_flag(p)
    p.set_defaults(func=_cmd_gradient)


def _add_bounce(sub) -> None:
    p = sub.add_parser(
        "bounce",
        help="one run through rebound to separation: the coefficient of restitution",
        description=(
            "Run one impact to rebound onset (the bubble is measured there), then on through the "
            "rebound until the body rises back through its starting gap D(0): status 'separated', "
            "e = V/V0 there; 'captured' (e = 0) if V falls back through 0 first. Writes "
            "DIR/result.json, DIR/result.npz and DIR/summary.png. Flags as for simulate."
        ),
    )
    _add_point(p)
    _add_film(p)
    _add_numerics(p)
    stop = p.add_argument_group("stop (instead of the return to D(0); give at most one)")
    stop.add_argument("--stop-time", type=float, metavar="T",
                      help="stop at time T from the start of the run (T units; seconds for a physical scene)")
    stop.add_argument("--stop-gap", type=float, metavar="D",
                      help="stop when the tip position rises through D, above the start D(0) "
                           "(H units; metres for a physical scene)")
    p.add_argument("--accuracy", type=float, default=0.01,
                   help="the accuracy of e (default 0.01): for --fluid without --film, the film model is chosen "
                        "to meet it (docs/model.md section 21); for n < 4/3 without --body-radius, warn when "
                        "1.5 x R_out moves e by more than this")
    p.add_argument("--out", default="bounce-out", metavar="DIR", help="output folder (default bounce-out)")
    _add_cache_flag(p)
    p.set_defaults(func=_cmd_bounce)


def _cmd_bounce(args) -> int:
    from ._bounce import cmd_bounce

    return cmd_bounce(args)


def build_parser() -> argparse.ArgumentParser:
    parser = _Parser(prog="ehl-jax", description="Soft elastohydrodynamic impact simulator (JAX/diffrax).")
    parser.add_argument("--version", action="version", version=f"%(prog)s {_version()}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_simulate(sub)
    _add_bounce(sub)
    _add_gradient(sub)
    _add_reproduce(sub)
    _add_sweep(sub)
    _add_warmup(sub)
    return parser


CACHE_HELP = (
    "compilation cache: compiled programs are kept in a folder (EHL_JAX_CACHE_DIR, default "
    "$XDG_CACHE_HOME or ~/.cache /ehl-jax/jax-<versions>; EHL_JAX_CACHE_DIR=off turns it off), so a "
    "later run skips the XLA compile"
)


CORES_HELP = ("CPU cores of this process: a count or 'all' (default: EHL_JAX_CORES, else 1: one core ran the "
              "solves faster on a shared machine, docs/benchmarks.md); a Dask sweep's workers take it each "
              "only when it is given, and its scheduling process is left alone")


def _add_cache_flag(p) -> None:
    """The process flags of a computing command: --no-cache and --cores."""
    p.add_argument("--no-cache", action="store_true",
                   help="do not read or write the persistent compilation cache (as EHL_JAX_CACHE_DIR=off)")
    p.add_argument("--cores", default=None, metavar="N", help=CORES_HELP)


WARMUP_TARGETS = ("simulate", "gradient", "bounce", "optimize")


def _add_warmup(sub) -> None:
    p = sub.add_parser(
        "warmup",
        help="compile the default configurations into the compilation cache ahead of time",
        description="Compile (and run once) the default configurations so that later runs in new processes "
        "load them from the persistent compilation cache: simulate, gradient (dimensionless, forward mode) and "
        "bounce at each --grid, and ehl-optimize's default evaluation (100 cells); print the cache folder and "
        "its size. The solves are also kept as exported programs (jax.export), so that a later run neither "
        "traces nor compiles them. n and St are traced, so one compile serves every n and St at a grid size. "
        + CACHE_HELP + ".",
    )
    p.add_argument("--grid", default="200", metavar="LIST",
                   help="comma-separated cell counts for simulate, gradient and bounce (default 200)")
    p.add_argument("--only", default=",".join(WARMUP_TARGETS), metavar="LIST",
                   help=f"which of {','.join(WARMUP_TARGETS)} (default all)")
    p.add_argument("--cores", default=None, metavar="N", help=CORES_HELP)
    p.set_defaults(func=_cmd_warmup, no_cache=False)


def _format_bytes(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def _cmd_warmup(args) -> int:
    import contextlib
    import io
    import tempfile

    from ehl_jax._cache import EXPORT_SUFFIX, cache_stats

    folder = args.cache_dir
    if folder is None:
        print("warning: the compilation cache is off (EHL_JAX_CACHE_DIR=off or unusable): warming up this "
              "process only", file=sys.stderr)
    grids = [int(g) for g in _float_list("--grid", args.grid) if g == int(g)]
    if not grids or any(g < 16 for g in grids):
        raise ValueError(f"--grid {args.grid}: need integers >= 16")
    only = tuple(item.strip() for item in args.only.split(","))
    bad = [item for item in only if item not in WARMUP_TARGETS]
    if bad or not only:
        raise ValueError(f"--only {args.only}: choose among {','.join(WARMUP_TARGETS)}")
    jobs = []
    for n_cells in grids:
        if "simulate" in only:
            jobs.append((f"simulate --grid {n_cells}", ["simulate", "--grid", str(n_cells)]))
        if "gradient" in only:
            jobs.append((f"gradient --grid {n_cells}", ["gradient", "--grid", str(n_cells)]))
        if "bounce" in only:
            jobs.append((f"bounce --grid {n_cells}", ["bounce", "--grid", str(n_cells)]))
    if "optimize" in only:
        jobs.append(("ehl-optimize --steps 0 (grid 100)", None))
    before = cache_stats(folder) if folder is not None else (0, 0)
    before_exported = cache_stats(folder, EXPORT_SUFFIX) if folder is not None else (0, 0)
    code = 0
    with tempfile.TemporaryDirectory(prefix="ehl-jax-warmup-") as tmp:
        for i, (label, argv) in enumerate(jobs):
            start = time.perf_counter()
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                if argv is None:  # its own process: ehl_jax.cli does not import optimize
                    import subprocess

                    run = subprocess.run([sys.executable, "-m", "optimize.cli", "--steps", "0", "--no-plots",
                                          "--out", f"{tmp}/opt"], capture_output=True, text=True)
                    rc = run.returncode
                    if rc:
                        print(run.stdout + run.stderr, file=sys.stderr)
                else:
                    sub_args = build_parser().parse_args([*argv, "--out", f"{tmp}/{i}"])
                    rc = sub_args.func(sub_args)
            print(f"  {label:<36} {time.perf_counter() - start:6.1f} s" + ("" if rc == 0 else f"  (exit {rc})"),
                  flush=True)
            code = max(code, rc)
    if folder is not None:
        count, size = cache_stats(folder)
        exported, exported_size = cache_stats(folder, EXPORT_SUFFIX)
        print(f"compilation cache: {folder}\n  {count} compiled programs, {_format_bytes(size)} "
              f"({count - before[0]:+d}); {exported} exported programs, {_format_bytes(exported_size)} "
              f"({exported - before_exported[0]:+d}); {_format_bytes(size + exported_size)} in all"
              + ("" if os.access(folder, os.W_OK) else "; read-only: nothing written"))
    return code


def _add_reproduce(sub) -> None:
    p = sub.add_parser(
        "reproduce",
        help="regenerate the paper's figures and table, with converged error bars and its scheme beside them",
        description="Figure 2 (n = 1, 2, 3, 6 at St = 1000), figure 3, the relative-volume table (as printed and in "
        "full), time series, a refinement study with error bars, the paper's first-order scheme at its own settings "
        "and an n-sweep at St = 100, 1000, 10000; writes report.md, report.json and PNGs. The full study takes tens "
        "of minutes (the paper's scheme on 2000 nodes dominates); --quick runs a coarse preset in about a minute.",
    )
    p.add_argument("--quick", action="store_true", help="coarse preset (CI): 64 cells, short baseline, 4-point sweep")
    p.add_argument("--out", default="reproduce", metavar="DIR", help="output folder (default reproduce)")
    _add_cache_flag(p)
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args) -> int:
    from ehl_jax.studies.report import write_report
    from ehl_jax.studies.reproduce import full_settings, quick_settings, run_study

    from ehl_jax.io import atomic_dir

    out = _out(args)
    study = run_study(quick_settings() if args.quick else full_settings(), log=lambda line: print(line, flush=True))
    with atomic_dir(out) as tmp:
        paths = [out / path.relative_to(tmp) for path in write_report(study, tmp)]
    unsupported = [c["statement"] for c in study["data"]["claims"] if not c["supported"]]
    print(f"wrote {', '.join(str(p) for p in paths)}")
    print(f"claims: {len(study['data']['claims']) - len(unsupported)} supported, {len(unsupported)} not"
          + "".join(f"\n  not supported: {c}" for c in unsupported))
    print(f"wall {study['data']['wall_s']:.1f} s")
    return 0


def _exponent(args) -> float:
    return check_exponent(2.0 if args.n is None else args.n)


def _scene(args):
    """The Scene of the physical flags, or None for a dimensionless run; ValueError on a mix."""
    import ehl_jax

    profile = getattr(args, "profile", None)
    if profile is not None:
        return _tabulated_scene(args)
    given = [flag for flag, attr, _ in PHYSICAL_FLAGS if getattr(args, attr) is not None]
    optional = [flag for flag, attr, _ in OPTIONAL_PHYSICAL_FLAGS if getattr(args, attr) is not None]
    if args.stokes is not None and (given or optional):
        raise ValueError(
            f"--stokes and {', '.join(given + optional)}: give either --stokes (dimensionless run) "
            "or the physical flags --k --V --mass --e-star --eta, not both"
        )
    if not given:
        if optional:
            raise ValueError(f"{', '.join(optional)}: only with a physical scene ({_NEEDED})")
        return None
    if getattr(args, "fluid", None) is not None and args.eta is None:
        from ehl_jax._films import FLUIDS

        args.eta = FLUIDS[args.fluid].viscosity
    missing = [flag for flag, attr, _ in PHYSICAL_FLAGS if getattr(args, attr) is None]
    if missing:
        raise ValueError(f"{', '.join(missing)}: missing; a physical scene needs all of {_NEEDED} "
                         "(--eta may come from --fluid)")
    fields = {
        field: check_positive(flag.lstrip("-"), getattr(args, attr)) for flag, attr, field in PHYSICAL_FLAGS
    }
    return ehl_jax.Scene(n=_exponent(args), **fields, **_solid(args))


def _solid(args) -> dict:
    fields = {}
    if args.density is not None:
        fields["density"] = check_positive("density", args.density)
    if args.poisson is not None:
        if not (math.isfinite(args.poisson) and -1.0 < args.poisson <= 0.5):
            raise ValueError(f"poisson={args.poisson!r}: must lie in (-1, 0.5]")
        fields["poisson"] = args.poisson
    if getattr(args, "body_radius", None) is not None:
        fields["body_radius"] = check_positive("body_radius", args.body_radius)
    return fields


def _tabulated_scene(args):
    """A Scene with the tabulated profile of --profile and the material flags (no --n, --k, --stokes)."""
    import ehl_jax
    from ehl_jax.io import read_profile_csv

    clash = [flag for flag, value in (("--n", args.n), ("--k", args.k), ("--stokes", args.stokes)) if value is not None]
    if clash:
        raise ValueError(f"--profile and {', '.join(clash)}: the table is the tip; give the material flags only")
    needed = [item for item in PHYSICAL_FLAGS if item[0] != "--k"]
    missing = [flag for flag, attr, _ in needed if getattr(args, attr) is None]
    if missing:
        raise ValueError(f"{', '.join(missing)}: missing; a tabulated scene needs all of --V --mass --e-star --eta")
    fields = {field: check_positive(flag.lstrip("-"), getattr(args, attr)) for flag, attr, field in needed}
    return ehl_jax.Scene(read_profile_csv(args.profile), **fields, **_solid(args))


_FILM_FLAGS = (("--fluid", "fluid"), ("--film", "film"), ("--ambient-pressure", "ambient_pressure"),
               ("--mean-free-path", "mean_free_path"), ("--cavitation-pressure", "cavitation_pressure"),
               ("--slip", "slip"))


def _film(args, scene, bounce: bool = False):
    """(film model, its record for result.json, the chooser's FilmChoice or None) of the fluid
    and film flags; (None, None, None) without them. Without --film the model is chosen
    (``_choice``). ValueError naming the flag for a bad value or a model the fluid contradicts."""
    given = [flag for flag, attr in _FILM_FLAGS if getattr(args, attr, None) is not None]
    if not given:
        return None, None, None
    if scene is None:
        raise ValueError(f"{', '.join(given)}: only with a physical scene ({_NEEDED})")
    import ehl_jax
    from ehl_jax._checks import check_finite, check_nonnegative
    from ehl_jax._films import AMBIENT_PRESSURE, FLUIDS, scene_film
    from ehl_jax._simulate import GAS_VISCOSITY

    fluid = FLUIDS.get(args.fluid)
    ambient = AMBIENT_PRESSURE if args.ambient_pressure is None else \
        check_positive("--ambient-pressure", args.ambient_pressure)
    path = fluid.mean_free_path if fluid is not None else None
    if args.mean_free_path is not None:
        path = check_nonnegative("--mean-free-path", args.mean_free_path, "m")
    cavitation = fluid.cavitation_pressure if fluid is not None else None
    if args.cavitation_pressure is not None:
        cavitation = check_finite("--cavitation-pressure", args.cavitation_pressure, "Pa, absolute")
        if not 0 <= cavitation <= ambient:
            raise ValueError(f"--cavitation-pressure={cavitation!r}: must lie in [0, {ambient:g}] Pa (absolute; "
                             "a liquid cavitates at or below the ambient pressure)")
    gas = fluid.gas if fluid is not None else float(scene.viscosity) < GAS_VISCOSITY
    what = f"--fluid {args.fluid}" if fluid is not None else f"--eta {float(scene.viscosity):g} Pa s"
    record = dict(fluid=args.fluid, gas=gas, viscosity=float(scene.viscosity), ambient_pressure=ambient,
                  mean_free_path=path, cavitation_pressure=cavitation)
    choice = None
    if args.film is None:
        choice = _choice(args, scene, gas, path, cavitation, ambient, bounce)
        kind, slip = choice.film, choice.slip
    else:
        kind, slip = args.film, args.slip or "first-order"
    if kind == "gas" and not gas:
        raise ValueError(f"--film gas: {what} is a liquid; the gas film needs a gas (e.g. --fluid air)")
    if kind == "cavitating" and gas:
        raise ValueError(f"--film cavitating: {what} is a gas, which does not cavitate (use --film gas)")
    if kind == "gas" and path is None:
        raise ValueError("--mean-free-path: needed for --film gas (or --fluid air)")
    if kind == "cavitating" and cavitation is None:
        raise ValueError("--cavitation-pressure: needed for --film cavitating (or --fluid water, ...)")
    film = scene_film(kind, ehl_jax.scales(scene), gas=gas, ambient_pressure=ambient, mean_free_path=path,
                      cavitation_pressure=cavitation, slip=slip)
    return film, record, choice


def _choice(args, scene, gas, path, cavitation, ambient, bounce):
    """The chooser's pick (ehl_jax.choose_film) for a fluid named by its flags, at --accuracy
    (default 0.01); ValueError where a property it needs is missing."""
    from ehl_jax._films import Fluid
    from ehl_jax._model_choice import choose_film

    if gas and path is None:
        raise ValueError("--mean-free-path: needed to choose the gas film (or --fluid air, or --film)")
    if args.slip is not None:
        raise ValueError("--slip: only with --film gas (without --film the chooser picks the slip)")
    fluid = Fluid(float(scene.viscosity), gas, mean_free_path=path, cavitation_pressure=cavitation)
    accuracy = 0.01 if args.accuracy is None else args.accuracy
    return choose_film(scene, fluid, accuracy=accuracy, bounce=bounce, ambient_pressure=ambient)


def check_solid(args, scene) -> dict | None:
    """The quasi-static solid check (ehl_jax.solid_inertia) of a scene with a density; ValueError
    with the numbers when phi^(6/5) > 1 and --force is not given."""
    if scene is None or scene.density is None:
        return None
    from ehl_jax._model_choice import solid_inertia

    check = solid_inertia(scene)
    if check["level"] == "refused" and not getattr(args, "force", False):
        raise ValueError(f"--density {float(scene.density):g}: {check['message']}; pass --force to run anyway")
    return check


def validity_record(scene, result, choice, solid) -> dict:
    """result.json's ``validity``: the film's groups after the run (ehl_jax.film_validity), the
    chooser's pick with its groups and reason (None where the model was forced or no fluid was
    named) and the quasi-static solid check."""
    import ehl_jax

    out = dict(ehl_jax.film_validity(scene, result))
    out["film_choice"] = None if choice is None else dict(film=choice.film, slip=choice.slip, reason=choice.reason,
                                                         groups=choice.groups)
    out["solid_inertia"] = solid
    return out


def film_record(result, fluid: dict | None) -> dict:
    """result.json's ``film_model``: the model's name and groups, the fluid's properties (SI) and
    the groups that say how far the scene is from the incompressible film: P / p_atm, the largest
    Knudsen number of the end state lambda p_atm / (p_a h) (a gas) and the bounce's suction."""
    out = dict(result.film_model or {"name": "incompressible"})
    if fluid is None:
        return out
    out["fluid"] = fluid
    pressure, height = float(result.scales.pressure), float(result.scales.height)
    out["pressure_over_ambient"] = pressure / fluid["ambient_pressure"]
    if fluid["gas"] and fluid["mean_free_path"] is not None:
        import numpy as np

        absolute = fluid["ambient_pressure"] + pressure * np.asarray(result.p)
        gap = height * np.asarray(result.h)
        out["knudsen_max_end"] = float(np.max(fluid["mean_free_path"] * fluid["ambient_pressure"] / (absolute * gap)))
    if result.bounce is not None and result.bounce.ok:
        out["min_pressure_absolute"] = fluid["ambient_pressure"] + result.bounce.min_pressure * pressure
    return out


def _film_line(record: dict) -> str:
    groups = ", ".join(f"{k}={_fmt(v, 4) if isinstance(v, float) else v}" for k, v in record.items()
                       if k not in ("name", "fluid"))
    fluid = record.get("fluid") or {}
    name = record["name"] + (f" ({fluid['fluid']})" if fluid.get("fluid") else "")
    return f"{name}" + (f": {groups}" if groups else "")


def validity_lines(record: dict, choice, solid) -> str:
    """The summary's lines on the film model (chosen or forced, with the reason) and the solid."""
    how = "" if record.get("fluid") is None else " (forced)" if choice is None else " (chosen)"
    lines = [f"  film model  {_film_line(record)}{how}"]
    if choice is not None:
        lines.append(f"  why         {choice.reason}")
    if solid is not None:
        lines.append(f"  solid       {solid['message']}")
    return "\n".join(lines)


def _configs(args, *, scenes: int = 1, parameters: int = 0):
    """(GridConfig, SolverConfig) of the numerics flags, checked (``ehl_jax._checks``): the grid
    against the memory for ``scenes`` runs at once with ``parameters`` forward-mode tangents."""
    import ehl_jax
    from ehl_jax._checks import check_config, check_count, check_memory

    args.grid = DEFAULT_GRID if args.grid is None else args.grid
    check_count("--grid", args.grid, minimum=16)  # not only argparse's int: "--grid=--" gives []
    check_memory(args.grid, scenes=scenes, parameters=parameters, name="--grid")
    grid = ehl_jax.GridConfig(n_cells=args.grid, clustered=not args.uniform)
    tolerances = {name: getattr(args, name) for name in ("rtol", "atol") if getattr(args, name) is not None}
    config = ehl_jax.SolverConfig(solver=ehl_jax.solver_from_name(args.solver), **tolerances)
    check_config(config)
    return grid, config


def _out(args) -> Path:
    """The --out folder, checked writable before any compute (``ehl_jax.io.check_writable_dir``)."""
    from ehl_jax.io import check_writable_dir

    return check_writable_dir(args.out, "--out")


def _fmt(value, digits: int = 6) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan"
    return f"{value:.{digits}g}"


def _summary(result, wall_s: float, phi: float | None) -> str:
    from ehl_jax.io import SCALAR_FIELDS

    rows = [(name, result.status if name == "status" else result.message if name == "message"
             else _fmt(getattr(result, name), 3 if name == "energy_error" else 6))
            for name in SCALAR_FIELDS if not name.startswith("steps_")]
    rows += [
        ("steps", f"{result.steps_accepted} accepted, {result.steps_rejected} rejected"),
        ("wall time", f"{wall_s:.2f} s"),
    ]
    if result.scales is not None:
        sc = result.scales
        rows += [
            ("H [m]", _fmt(float(sc.height), 4)),
            ("L [m]", _fmt(float(sc.radius), 4)),
            ("P [Pa]", _fmt(float(sc.pressure), 4)),
            ("T [s]", _fmt(float(sc.time), 4)),
            ("bubble [m^3]", _fmt(result.bubble_volume_physical, 4)),
        ]
        if phi is not None:
            rows.append(("phi", _fmt(phi, 3)))
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{width}}  {value}" for name, value in rows)


def _cmd_simulate(args) -> int:
    import ehl_jax
    from ehl_jax.io import atomic_dir, config_to_dict, plot_summary, versions, write_result

    scene = _scene(args)
    film, fluid, choice = _film(args, scene)
    solid = check_solid(args, scene)
    explicit_grid = args.grid is not None
    args.grid = DEFAULT_GRID if args.grid is None else args.grid
    if scene is None:
        n = _exponent(args)
        stokes = check_positive("stokes", DEFAULT_STOKES if args.stokes is None else args.stokes)
        phi = None
    else:
        n = float(scene.n)
        stokes = float(ehl_jax.scales(scene).stokes)
        phi = float(ehl_jax.quasi_static_phi(scene)) if scene.density is not None else None
    if args.accuracy is not None:
        _resolve_accuracy(args, n, stokes, explicit_grid)
    grid, config = _configs(args)
    out = _out(args)
    print(
        f"compiling and running n={n:g}, St={stokes:.6g}, N={grid.n_cells} (first run compiles, ~5-10 s)",
        flush=True,
    )
    result, wall_s = _run_scene(scene, n, stokes, grid, config, film=film)
    record = film_record(result, fluid)
    print(_summary(result, wall_s, phi))
    print(validity_lines(record, choice, solid))

    extra = dict(wall_s=wall_s, config=config_to_dict(grid, config, scene), versions=versions(), film_model=record)
    if phi is not None:
        extra["phi"] = phi
    if scene is not None:
        extra["validity"] = validity_record(scene, result, choice, solid)
    with atomic_dir(out) as tmp:
        write_result(result, tmp, **extra)
        plot_summary(result, tmp / "summary.png")
    print(f"wrote {out / 'result.json'}, result.npz, summary.png")
    return 0 if result.ok else 1


def _resolve_accuracy(args, n, stokes, explicit_grid: bool) -> None:
    """--accuracy: the grid and tolerances of ``ehl_jax.auto_resolution`` where --grid, --rtol,
    --atol are not given; a warning line when an explicit --grid is coarser than it asks."""
    from ehl_jax._resolution import auto_resolution

    try:
        grid, config = auto_resolution(min(max(n, 1.0), 16.0), stokes, args.accuracy)
    except ValueError as exc:
        raise ValueError(f"--accuracy: {exc}") from None
    if explicit_grid and args.grid < grid.n_cells:
        print(f"warning: --grid {args.grid} is coarser than --accuracy {args.accuracy:g} asks at n = {n:g}, "
              f"St = {stokes:.4g}: about {grid.n_cells} cells (docs/model.md section 16)", file=sys.stderr)
    if not explicit_grid:
        args.grid = grid.n_cells
    for name in ("rtol", "atol"):
        if getattr(args, name) is None:
            setattr(args, name, getattr(config, name))


def _resolution_warning(result) -> None:
    """'warning:' lines on stderr when the run's neck is under-resolved (result.neck_cells) and
    when its end gap has two necks within NECK_TIE of each other (result.neck_tie)."""
    if result.under_resolved:
        cells = len(result.r)
        print(f"warning: {result.resolution_message}; rerun with more cells (--grid {2 * cells} or more, or "
              "--accuracy)", file=sys.stderr)
    if result.neck_tie:
        print(f"warning: {result.neck_message}", file=sys.stderr)


def _run_scene(scene, n, stokes, grid, config, film=None, **stops):
    """(result, wall seconds) of a dimensionless (scene None) or physical run; the model-validity
    warnings (quasi-static, film) are printed as 'warning:' lines on stderr."""
    import ehl_jax

    start = time.perf_counter()
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always", ehl_jax.QuasiStaticWarning)
        warnings.simplefilter("always", ehl_jax.FilmValidityWarning)
        if scene is None:
            result = ehl_jax.simulate_dimensionless(n, stokes, config=config, grid=grid, **stops)
        else:
            result = ehl_jax.simulate(scene, config=config, grid=grid, film=film, **stops)
    wall_s = time.perf_counter() - start
    sys.stdout.flush()
    for warning in caught:
        print(f"warning: {warning.message}", file=sys.stderr)
    _resolution_warning(result)
    print(f"done in {wall_s:.2f} s")
    return result, wall_s


def _wrt(args, physical: bool) -> tuple[str, ...]:
    allowed = SCENE_FIELDS if physical else DIMENSIONLESS_FIELDS
    if args.wrt is None:
        return WRT_PHYSICAL if physical else WRT_DIMENSIONLESS
    wrt = tuple(name.strip() for name in args.wrt.split(","))
    bad = [name for name in wrt if name not in allowed]
    if bad or not wrt:
        kind = "a physical scene" if physical else "a dimensionless run (--stokes)"
        raise ValueError(f"--wrt {args.wrt}: for {kind} allowed are {', '.join(allowed)}")
    if len(set(wrt)) != len(wrt):
        raise ValueError(f"--wrt {args.wrt}: a parameter is named twice")
    return wrt


def _objective(args, physical: bool) -> str:
    if args.objective is None:
        return DEFAULT_OBJECTIVE_PHYSICAL if physical else DEFAULT_OBJECTIVE
    if not physical and args.objective.endswith("_physical"):
        raise ValueError(
            f"--objective {args.objective}: needs a physical scene ({_NEEDED}); a dimensionless run "
            f"has no SI units (use {args.objective.removesuffix('_physical')})"
        )
    return args.objective


def _cmd_gradient(args) -> int:
    import diffrax
    import equinox as eqx

    import ehl_jax

    from ehl_jax.io import atomic_dir, config_to_dict, versions, write_gradient

    scene = _scene(args)
    physical = scene is not None
    wrt = _wrt(args, physical)
    objective = _objective(args, physical)
    grid, config = _configs(args, parameters=len(wrt) if args.mode == "forward" else 0)
    out = _out(args)
    adjoint = diffrax.ForwardMode() if args.mode == "forward" else diffrax.RecursiveCheckpointAdjoint()
    config = eqx.tree_at(lambda c: c.adjoint, config, adjoint)
    phi = None
    if physical:
        n = float(scene.n)
        stokes = float(ehl_jax.scales(scene).stokes)
        if scene.density is not None:
            phi = float(ehl_jax.quasi_static_phi(scene))
        point = {name: float(getattr(scene, name)) for name in SCENE_FIELDS}
    else:
        n = _exponent(args)
        stokes = check_positive("stokes", DEFAULT_STOKES if args.stokes is None else args.stokes)
        scene = ehl_jax.DimensionlessScene(ehl_jax.PowerLaw(n), stokes)
        point = {"n": n, "stokes": stokes}
    # one grid for the run and the shifted runs of --check-fd, its clustering recorded as used
    if grid.clustered:
        from ehl_jax._discretise import (
            default_axis_fraction,
            default_axis_width,
            default_rim_width,
            dry_rim_radius,
        )

        n_ref = float(scene.profile.reference_exponent)
        grid = eqx.tree_at(lambda g: (g.rim_radius, g.rim_width, g.axis_fraction, g.axis_width), grid,
                           (dry_rim_radius(n_ref) if grid.rim_radius is None else grid.rim_radius,
                            default_rim_width(stokes) if grid.rim_width is None else grid.rim_width,
                            default_axis_fraction(n_ref) if grid.axis_fraction is None else grid.axis_fraction,
                            default_axis_width(n_ref, grid.n_cells) if grid.axis_width is None else grid.axis_width),
                           is_leaf=lambda x: x is None)
    model = ehl_jax.discretise(grid, scene.profile, stokes, ehl_jax.scales(scene) if physical else None)
    print(
        f"compiling and running {objective} and its gradient wrt {', '.join(wrt)} at n={n:g}, "
        f"St={stokes:.6g}, N={grid.n_cells}, {args.mode} mode (first run compiles, ~10-30 s)",
        flush=True,
    )
    if phi is not None and phi > PHI_LIMIT:
        from ehl_jax._model_choice import solid_inertia

        print(f"warning: {solid_inertia(scene)['message']} (docs/model.md section 21)", file=sys.stderr)
    start = time.perf_counter()
    result = ehl_jax.value_and_grad(objective, scene, wrt, config=config, model=model)
    wall_s = time.perf_counter() - start
    print(f"done in {wall_s:.2f} s")

    fd, rel_diff, steps = {}, {}, {}
    fd_wall_s = None
    if args.check_fd and result.ok:
        if max(float(config.rtol), float(config.atol)) > FD_TIGHT_TOL:
            print(
                f"note: at rtol={float(config.rtol):g}, atol={float(config.atol):g} the adaptive steps put "
                "noise of about rtol |f| / h into the differences (up to percents); for a tight check use "
                "--rtol 1e-8 --atol 1e-8"
            )
        check = ehl_jax.check_gradient(objective, scene, wrt, config=config, model=model,
                                       progress=lambda line: print(line, flush=True))
        fd, rel_diff, steps, fd_wall_s = check.fd, check.rel_diff, check.steps, check.fd_wall_s
    elif args.check_fd:
        print("finite differences skipped: the run failed")

    rows = [("status", result.status), ("message", result.message), ("objective", objective)]
    rows.append(("value", _fmt(result.value, 10)))
    width = max([len(name) for name, _ in rows] + [len(f"d/d{name}") for name in wrt])
    lines = [f"  {name:<{width}}  {value}" for name, value in rows]
    for name in wrt:
        line = f"  {'d/d' + name:<{width}}  {_fmt(result.gradient[name], 10):>17}"
        if name in fd:
            line += f"   fd {_fmt(fd[name], 10):>17}   rel diff {_fmt(rel_diff[name], 3)}"
        lines.append(line)
    if fd_wall_s is not None:
        lines.append(f"  {'fd wall time':<{width}}  {fd_wall_s:.2f} s ({2 * len(wrt)} runs)")
    print("\n".join(lines))

    data = dict(
        objective=objective,
        value=result.value,
        gradient={name: result.gradient[name] for name in wrt},
        status=result.status,
        message=result.message,
        ok=result.ok,
        mode=args.mode,
        wrt=list(wrt),
        point=point,
    )
    if physical:
        data["stokes"] = stokes
    if args.check_fd:
        data.update(fd=fd, rel_diff=rel_diff, fd_step=steps, fd_wall_s=fd_wall_s)
    data.update(wall_s=wall_s, config=config_to_dict(grid, config, scene if physical else None), versions=versions())
    if phi is not None:
        data["phi"] = phi
    with atomic_dir(out) as tmp:
        write_gradient(tmp, data)
    print(f"wrote {out / 'gradient.json'}")
    return 0 if result.ok else 1


def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="every (n, St) pair of two lists, one Dask task per scene (or vmapped batches)",
        description="Run every pair of --n x --stokes (dimensionless) to rebound onset. By default each "
        "scene is one task on Dask distributed: a local cluster of --workers single-threaded worker processes "
        "(default one per core), or the cluster at --scheduler ADDRESS. Each row is written to DIR/sweep.zarr "
        "(an xarray Dataset, n x St) as its scene finishes; run the same command again after an interruption "
        "and only the missing scenes run. --batch (or --batch-size) solves the scenes in vmapped batches in "
        "this process instead (no store). Both write DIR/sweep.json (one row per scene, settings, versions) "
        "and DIR/sweep.png (bubble volume and dimple depth against n, one line per St).",
    )
    p.add_argument(
        "--n", default="1.5,2,3,6", metavar="LIST", help="comma-separated exponents in [1, 16] (default 1.5,2,3,6)"
    )
    p.add_argument(
        "--stokes", default=None, metavar="LIST", help="comma-separated Stokes numbers > 0 (default 100,1000)"
    )
    phys = p.add_argument_group(
        "physical sweep (SI units; instead of --stokes): n x V0 for a hemisphere-like tip through the "
        "normalisation point of --radius (k follows n); rows gain St, SI values and P/p_atm, phi")
    phys.add_argument("--V", default=None, metavar="LIST", help="comma-separated approach speeds V0 [m/s]")
    for flag, unit, default in (("--radius", "m", "7.1e-3"), ("--mass", "kg", "(2/3) pi rho R^3"),
                                ("--e-star", "Pa", "E/(1 - nu^2), E = 1.1 MPa"), ("--eta", "Pa s", "air, 1.81e-5"),
                                ("--density", "kg/m^3", "1140"), ("--poisson", "", "0.47")):
        phys.add_argument(flag, type=float, default=None,
                          help=f"{flag[2:]}{f' [{unit}]' if unit else ''} (default {default}; only with --V)")
    num = _add_numerics(p)
    num.add_argument("--cells", dest="grid", type=int, default=argparse.SUPPRESS, metavar="N", help="as --grid")
    num.add_argument("--max-steps", type=int, metavar="M", help="solver step limit per scene (default 4096)")
    run = p.add_argument_group("execution")
    run.add_argument("--workers", type=int, metavar="K",
                     help="local Dask worker processes, one thread each (default: one per core)")
    run.add_argument("--scheduler", metavar="ADDRESS",
                     help="join the Dask cluster at this scheduler address (e.g. tcp://host:8786) instead")
    run.add_argument("--timeout", type=float, default=30.0, metavar="S",
                     help="seconds to wait for the scheduler (default 30)")
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    run.add_argument("--bounce", action="store_true",
                     help="run each scene on through the rebound: the restitution map (rows gain bounce_restitution, "
                          "bounce_status, ...; not with --batch)")
    run.add_argument("--batch", action="store_true",
                     help="vmapped batches in this process instead of Dask (no store, no restart)")
    run.add_argument("--batch-size", type=int, metavar="B",
                     help="scenes per vmapped solve (default all; implies --batch); with --workers or --scheduler, "
                          "tasks of B scenes solved as one vmapped batch inside each worker (for accelerators)")
    p.add_argument("--out", default="runs/sweep", metavar="DIR", help="output folder (default runs/sweep)")
    _add_cache_flag(p)
    p.set_defaults(func=_cmd_sweep)


def _float_list(flag: str, text: str) -> list[float]:
    """Comma-separated numbers; ValueError naming ``flag`` otherwise."""
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise ValueError(f"{flag} {text!r}: need comma-separated numbers, e.g. {flag} 2,3")
    try:
        return [float(item) for item in items]
    except ValueError:
        raise ValueError(f"{flag} {text!r}: not all numbers") from None


def _once(flag: str, values: list[float]) -> list[float]:
    """The values of a list flag, each once (a sweep's axis); ValueError naming the flag."""
    repeated = sorted({v for i, v in enumerate(values) if v in values[:i]})
    if repeated:
        raise ValueError(f"{flag} {','.join(f'{v:g}' for v in values)}: {', '.join(f'{v:g}' for v in repeated)} "
                         "repeated (each value once)")
    return values


def _sweep_inputs(args):
    """(exponents, Stokes numbers, grid, config) of ``ehl-jax sweep``; ValueError on bad input."""
    import dataclasses

    from ehl_jax._sweep import check_exponents, check_stokes_numbers

    from ehl_jax._checks import check_config, check_count

    exponents = _once("--n", check_exponents(_float_list("--n", args.n), "--n"))
    args.material = _sweep_material(args)
    if args.V is not None:
        stokes = _once("--V", [check_positive("V", v) for v in _float_list("--V", args.V)])
    else:
        stokes = _once("--stokes", check_stokes_numbers(_float_list("--stokes", "100,1000" if args.stokes is None else args.stokes), "--stokes"))
    for flag, value in (("--batch-size", args.batch_size), ("--max-steps", args.max_steps)):
        if value is not None:
            check_count(flag, value)
    _check_execution(args)
    scenes = len(exponents) * len(stokes)
    grid, config = _configs(args, scenes=min(args.batch_size or scenes, scenes))
    if args.max_steps is not None:
        config = dataclasses.replace(config, max_steps=args.max_steps)
        check_config(config)
    return exponents, stokes, grid, config


SWEEP_MATERIAL_FLAGS = (("--radius", "radius"), ("--mass", "mass"), ("--e-star", "e_star"), ("--eta", "viscosity"),
                        ("--density", "density"), ("--poisson", "poisson"))


def _sweep_material(args) -> dict | None:
    """The material of a physical sweep (--V), checked; None for a dimensionless one."""
    given = {field: getattr(args, field if field != "viscosity" else "eta") for _, field in SWEEP_MATERIAL_FLAGS}
    given = {field: value for field, value in given.items() if value is not None}
    if args.V is None:
        if given:
            flags = [flag for flag, field in SWEEP_MATERIAL_FLAGS if field in given]
            raise ValueError(f"{', '.join(flags)}: only with a physical sweep (--V LIST)")
        return None
    if args.stokes is not None:
        raise ValueError("--stokes and --V: give either Stokes numbers (dimensionless) or approach speeds (physical)")
    if args.batch or args.batch_size is not None:
        raise ValueError("--V and --batch (or --batch-size): the vmapped batch runs dimensionless scenes; drop --batch")
    from ehl_jax.distributed._run import check_material

    return check_material(given)


def _check_execution(args) -> None:
    """--workers, --scheduler, --timeout and --batch together; ValueError naming the flag."""
    on_dask = args.workers is not None or args.scheduler is not None
    if args.batch_size is not None and on_dask and not args.batch:
        args.worker_batch = args.batch_size  # vmapped batches inside the Dask workers
    else:
        args.worker_batch = None
        args.batch = args.batch or args.batch_size is not None
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be a positive integer")
    if args.workers is not None and args.scheduler is not None:
        raise ValueError("--workers and --scheduler: give one (the cluster at the scheduler has its own workers)")
    if args.batch and on_dask:
        flag = "--workers" if args.workers is not None else "--scheduler"
        raise ValueError(f"--batch and {flag}: --batch runs in this process; give one (or --batch-size B with "
                         f"{flag} for vmapped batches of B scenes inside the workers)")
    if args.worker_batch is not None and getattr(args, "bounce", False):
        raise ValueError("--bounce and --batch-size: the bounce sweep runs one task per scene; drop --batch-size")
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise ValueError(f"--timeout {args.timeout:g}: must be a positive number of seconds")
    if args.batch and getattr(args, "bounce", False):
        raise ValueError("--bounce and --batch (or --batch-size): the bounce sweep runs one task per scene; drop --batch")


def _sweep_table(result) -> str:
    head = f"  {'n':>6} {'St':>8} {'status':<12} {'t_end':>9} {'bubble':>11} {'dimple':>11} {'h_min':>10} steps"
    rows = [
        f"  {r['n']:>6g} {r['St']:>8g} {r['status']:<12} {_fmt(r['t_end']):>9} {_fmt(r['bubble_volume']):>11} "
        f"{_fmt(r['dimple_depth']):>11} {_fmt(r['h_min'], 4):>10} {r['steps']}/{r['steps_rejected']}"
        for r in result.table()
    ]
    failed = [f"failed: n={r.n:g}, St={r.stokes:g}: {r.status} ({r.message})" for r in result.failed]
    return "\n".join([head, *rows, *failed])


def _cmd_sweep(args) -> int:
    exponents, stokes, grid, config = _sweep_inputs(args)
    out = _out(args)  # writable, before any compute
    if not args.batch:
        return _cmd_sweep_dask(args, exponents, stokes, grid, config)
    import jax

    from ehl_jax.io import atomic_dir, config_to_dict, versions
    from ehl_jax._sweep import batch_plan, sweep
    from ehl_jax.studies.sweep_output import plot_sweep, write_sweep

    devices = jax.local_device_count()
    width, batches = batch_plan(len(exponents) * len(stokes), args.batch_size, devices)
    print(
        f"sweeping {len(exponents) * len(stokes)} scenes (n = {','.join(f'{n:g}' for n in exponents)} x St = "
        f"{','.join(f'{s:g}' for s in stokes)}, N={grid.n_cells}) in {batches} batch(es) of {width} on "
        f"{devices} device(s); the first batch compiles (~20-40 s)",
        flush=True,
    )
    start = time.perf_counter()
    result = sweep(exponents, stokes, grid=grid, config=config, batch_size=args.batch_size)
    wall_s = time.perf_counter() - start
    print(f"done in {wall_s:.2f} s\n{_sweep_table(result)}")
    extra = dict(wall_s=wall_s, config=config_to_dict(grid, config), versions=versions())
    with atomic_dir(out) as tmp:
        write_sweep(result, tmp, **extra)
        plot_sweep(result, tmp / "sweep.png")
    print(f"wrote {out / 'sweep.json'}, sweep.png")
    return 0 if result.ok else 1


def _cmd_sweep_dask(args, exponents, stokes, grid, config) -> int:
    """``ehl-jax sweep`` on Dask: rows to DIR/sweep.zarr as they finish, then sweep.json/png."""
    from ehl_jax.io import config_to_dict, versions

    try:
        from ehl_jax.distributed import DaskExecutor, run_sweep, summary_table, write_outputs
        from ehl_jax.distributed._executor import distributed
    except ImportError as exc:
        raise ValueError(str(exc)) from None
    from ehl_jax.distributed import run_physical_sweep

    store = Path(args.out) / "sweep.zarr"
    physical = args.material is not None
    executor = DaskExecutor(args.workers, scheduler=args.scheduler, timeout=args.timeout,
                            cache=args.cache_dir is not None, cores=getattr(args, "worker_cores", None))
    axis = "V0 [m/s]" if physical else "St"
    print(
        f"sweeping {len(exponents) * len(stokes)} scenes (n = {','.join(f'{n:g}' for n in exponents)} x {axis} = "
        f"{','.join(f'{s:g}' for s in stokes)}, N={grid.n_cells}) on {executor.describe()}, one task per scene, "
        f"rows to {store}; each worker compiles once (~20-40 s; seconds from the compilation cache)",
        flush=True,
    )
    try:
        if physical:
            report = run_physical_sweep(exponents, stokes, store, material=args.material, grid=grid, config=config,
                                        executor=executor, progress=not args.no_progress, bounce=args.bounce)
        else:
            report = run_sweep(exponents, stokes, store, grid=grid, config=config, executor=executor,
                               progress=not args.no_progress, bounce=args.bounce, batch_size=args.worker_batch)
    except KeyboardInterrupt:
        print(f"interrupted: the finished rows are kept in {store}; run the same command again to finish",
              file=sys.stderr)
        return 130
    except (distributed.KilledWorker, OSError, TimeoutError) as exc:
        print(f"error: {type(exc).__name__}: {exc}; the finished rows are kept in {store}, run the same "
              "command again to go on", file=sys.stderr)
        return 1
    finally:
        executor.close()
    print(summary_table(report))
    extra = dict(config=config_to_dict(grid, config), versions=versions())
    json_path, png_path = write_outputs(report, args.out, **extra)
    print(f"wrote {json_path}, {png_path.name}, {store.name}")
    return 0 if report.ok else 1


def _prepare(args) -> None:
    """Before the first JAX import of a command: keep the process on --cores cores (or
    EHL_JAX_CORES, else one; ehl_jax._cores), turn on the persistent compilation cache (unless
    --no-cache or EHL_JAX_CACHE_DIR=off; ehl_jax._cache.prepare_cli) and record its folder (or
    None) in ``args.cache_dir``. A Dask sweep's own process only schedules and is left alone (its
    workers would inherit its cores); the workers take a count that was given, each on cores of
    its own (``args.worker_cores``)."""
    from ehl_jax._cache import prepare_cli
    from ehl_jax._cores import CORES_ENV, limit_cores, requested_cores

    cores = getattr(args, "cores", None)
    count = requested_cores(cores, "--cores")
    batch = getattr(args, "batch", False) or getattr(args, "batch_size", None) is not None
    if getattr(args, "command", None) == "sweep" and not batch:
        # pinned workers measured faster in one run and slower in another (docs/distributed.md):
        # only when asked for
        asked = cores is not None or (os.environ.get(CORES_ENV) or "").strip() != ""
        args.worker_cores = count if asked else None
    else:
        limit_cores(cores, name="--cores")
    args.cache_dir = prepare_cli(no_cache=getattr(args, "no_cache", False))


def main(argv=None) -> int:
    """Run the command line ``argv`` (default sys.argv[1:]); returns the exit code."""
    parser = build_parser()
    try:
        args = parser.parse_args(argv)
    except _UsageError as exc:
        exc.parser.print_usage(sys.stderr)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    try:
        _prepare(args)
        return args.func(args)
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the output could not be written (disk full, permissions changed)
        print(f"error: {exc}", file=sys.stderr)
        return 2


def exit_now(code: int) -> None:
    """End the process with ``code`` after flushing stdout, stderr and logging, skipping the
    interpreter's teardown (finalising JAX's and every module's objects: 0.3-0.5 s measured on
    a loaded core, a sixth of a warm run). Every output was written and closed before; when a
    non-daemon thread is still running the ordinary exit waits for it instead."""
    try:
        sys.stdout.flush()
        sys.stderr.flush()
        if "logging" in sys.modules:
            sys.modules["logging"].shutdown()
    except (OSError, ValueError):
        sys.exit(code)
    import threading

    if any(t.is_alive() and not t.daemon for t in threading.enumerate() if t is not threading.main_thread()):
        sys.exit(code)
    os._exit(code)


def run() -> None:
    """The ``ehl-jax`` script: ``main()``, then ``exit_now``."""
    exit_now(main())


if __name__ == "__main__":
    run()
