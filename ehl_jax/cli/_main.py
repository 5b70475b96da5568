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
    export-profile  a profile table FILE.csv (r, z in metres) as tip.stl (the closed body of
               revolution, in mm, to print), tip.csv (the profile at the mesh's rings, in mm)
               and with --mould mould.stl (the mould's negative), in --out DIR.
    fit        scene parameters (--fit e_star,viscosity) fitted to a measured film (--data
               FILE.csv: t_s, r_m, h_m[, sigma_m]), with standard errors, correlations and
               identifiability; writes fit.json, fit.png and scene.json (simulate --config).
    mesh       a tip profile (--profile FILE.csv, or --n --k --radius) as a closed STL mesh of its
               body of revolution, in mm, one file (ehl_jax.io.write_stl).

``main(argv)`` returns the exit code: 0 when the run ends in rebound or contact, 1 when the
solver reports a failure (the outputs are still written), 2 on bad input or an output that
cannot be written (printed as ``error: <message>`` on stderr, one line). Every input is checked
before any compute (ehl_jax._checks, ehl_jax.io.check_out_dir: a folder that can be created and
written, and one holding an earlier run only with --overwrite; a Dask sweep continues its own),
and the output folder is written whole or not at all (ehl_jax.io.atomic_dir).
"""

# Nothing here imports JAX at module level: building the parser (and so --help, --version and
# usage errors) stays fast. The command functions import the library after _prepare() has set up
# the process (ehl_jax/cli/_process.py: BLAS thread, cores, float64, compilation cache). One
# module per command (_simulate, _bounce, _gradient, _reproduce, _sweep, _warmup, _mesh: mesh and
# export-profile); what they
# share is _scene_args, what both command lines share _common.
import argparse
import os
import sys

from ._bounce import add_bounce
from ._common import (
    EXIT_CODES_HELP,
    Parser,
    UsageError,
    add_overwrite_flag,
    add_version_flag,
    exit_now,
    load_config,
    usage_error,
)
from ._fit import _add_fit
from ._flags import flags_of
from ._gradient import _add_gradient
from ._mesh import add_export_profile, add_mesh
from ._reproduce import _add_reproduce
from ._simulate import _add_simulate
from ._sweep import _add_sweep
from ._warmup import _add_warmup

__all__ = ["main", "build_parser", "run", "exit_now"]


def build_parser() -> argparse.ArgumentParser:
    parser = Parser(prog="ehl-jax", description="Soft elastohydrodynamic impact simulator (JAX/diffrax).")
    add_version_flag(parser)
    sub = parser.add_subparsers(dest="command", metavar="COMMAND", required=True)
    _add_simulate(sub)
    add_bounce(sub)
    _add_gradient(sub)
    _add_fit(sub)
    _add_reproduce(sub)
    _add_sweep(sub)
    _add_warmup(sub, build_parser)
    add_export_profile(sub)
    add_mesh(sub)
    for command in sub.choices.values():  # every command that writes a result folder
        if any(action.dest == "out" for action in command._actions):
            add_overwrite_flag(command)
        command.epilog = EXIT_CODES_HELP
    parser.epilog = EXIT_CODES_HELP
    return parser


def _prepare(args) -> None:
    """Before the first JAX import of a command: this process's settings (``_process``: one
    BLAS thread, --cores cores or EHL_JAX_CORES or one, float64, the compilation cache unless
    --no-cache or EHL_JAX_CACHE_DIR=off), in ``args.process`` (said on stderr once the command
    ran, not before an input error); the cache folder (or None) in ``args.cache_dir``. A Dask
    sweep's own process only schedules and is not pinned (its workers would inherit its cores); the
    workers take a count that was given, each on cores of their own (``args.worker_cores``)."""
    from ehl_jax._runtime.cores import CORES_ENV, requested_cores

    from ._process import describe, prepare_process

    cores = getattr(args, "cores", None)
    count = requested_cores(cores, "--cores")
    batch = getattr(args, "batch", False) or getattr(args, "batch_size", None) is not None
    schedules = getattr(args, "command", None) == "sweep" and not batch
    if schedules:
        # pinned workers measured faster in one run and slower in another (docs/distributed.md):
        # only when asked for
        asked = cores is not None or (os.environ.get(CORES_ENV) or "").strip() != ""
        args.worker_cores = count if asked else None
    settings = prepare_process(cores, no_cache=getattr(args, "no_cache", False), pin=not schedules)
    args.cache_dir = settings.cache_dir
    args.process = describe(settings)


def _command_parser(parser, command: str):
    """The subparser of ``command``."""
    for action in parser._actions:
        if isinstance(action, argparse._SubParsersAction):
            return action.choices[command]
    raise KeyError(command)


def _parse_args(parser, argv):
    """The parsed command line: a --config file's fields as the command's defaults, the command
    line over them; the run's flags (``flags_of``) in ``args.flags``, for its config.json."""
    args = parser.parse_args(argv)
    sub = _command_parser(parser, args.command)
    if getattr(args, "config", None):
        sub.set_defaults(**load_config(args.config, sub))
        args = parser.parse_args(argv)
    args.flags = flags_of(args, sub)
    return args


def main(argv=None) -> int:
    """Run the command line ``argv`` (default sys.argv[1:]); returns the exit code."""
    parser = build_parser()
    try:
        args = _parse_args(parser, argv)
    except UsageError as exc:
        return usage_error(exc)
    except SystemExit as exc:  # --help, --version
        return exc.code if isinstance(exc.code, int) else 0
    except ValueError as exc:  # a --config file that cannot be read or holds a bad field
        print(f"error: {exc}", file=sys.stderr)
        return 2
    try:
        _prepare(args)
        code = args.func(args)
        print(args.process, file=sys.stderr)
        return code
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # the output could not be written (disk full, permissions changed)
        print(f"error: {exc}", file=sys.stderr)
        return 2


def run() -> None:
    """The ``ehl-jax`` script: ``main()``, then ``exit_now``."""
    exit_now(main())


if __name__ == "__main__":
    run()
