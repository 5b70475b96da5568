"""The pieces that ``ehl-jax`` and ``ehl-optimize`` share (standard library only: building a
parser, ``--help`` and usage errors import no JAX).

- ``Parser`` and ``UsageError``: argparse whose errors reach ``main`` (which prints the usage and
  one ``error:`` line and returns 2) instead of exiting, and which refuses ``--flag=--``;
- the flag groups: ``add_tolerance_flags`` (--uniform, --rtol, --atol, the same defaults in both
  commands) and ``add_process_flags`` (--no-cache, --cores);
- ``add_overwrite_flag``: --overwrite, for the commands that write a result folder;
- ``load_config``: the fields of a ``--config`` file (JSON or TOML) as the parser's defaults;
- ``exit_now``: the scripts' exit without the interpreter's teardown; ``EXIT_CODES_HELP``: what
  its codes mean, the epilog of every --help.
The process set-up the flags ask for is ``ehl_jax.cli._process``.
"""

from __future__ import annotations

import argparse
import json
import os
import sys
import tomllib
from pathlib import Path

__all__ = [
    "CACHE_HELP",
    "CORES_HELP",
    "EXIT_CODES_HELP",
    "Parser",
    "UsageError",
    "add_overwrite_flag",
    "add_process_flags",
    "add_tolerance_flags",
    "add_version_flag",
    "exit_now",
    "load_config",
    "usage_error",
]

CACHE_HELP = (
    "compilation cache: compiled programs are kept in a folder (EHL_JAX_CACHE_DIR, default "
    "$XDG_CACHE_HOME or ~/.cache /ehl-jax/jax-<versions>; EHL_JAX_CACHE_DIR=off turns it off), so a "
    "later run skips the XLA compile"
)
CORES_HELP = (
    "CPU cores of this process: a count or 'all' (default: EHL_JAX_CORES, else 1: one core ran the "
    "solves faster on a shared machine, docs/benchmarks.md); a Dask sweep's workers take it each "
    "only when it is given, and its scheduling process is left alone"
)
DEFAULT_TOLERANCE = 1e-6  # ehl_jax.SolverConfig's rtol and atol
# the epilog of every command's --help, of ehl-jax and ehl-optimize (docs/guide.md, "Exit codes")
EXIT_CODES_HELP = (
    "exit status: 0 success (simulate: rebound or contact; bounce: separated or captured; sweep: every "
    "row; ehl-optimize: a design that meets its constraints); 1 the run failed (the status and message "
    "are printed; the outputs are still written); 2 bad input or an output that cannot be written (one "
    "'error:' line on stderr, before any compute, nothing written); 130 interrupted. Model-validity "
    "doubts (the film's validity, a quasi-static solid, an under-resolved neck) are 'warning:' lines on "
    "stderr, kept in result.json 'warnings', and do not change the exit status."
)


class UsageError(Exception):
    """A command line that the parser refuses; ``parser``: the (sub)parser whose usage to print."""

    def __init__(self, parser: argparse.ArgumentParser, message: str):
        super().__init__(message)
        self.parser = parser


class Parser(argparse.ArgumentParser):
    """An ArgumentParser whose errors reach main() (which returns 2) instead of exiting."""

    def error(self, message):
        raise UsageError(self, message)

    def _get_values(self, action, arg_strings):
        # "--flag=--": argparse drops the "--" and hands the flag's type an empty list
        if action.nargs is None and action.option_strings and not [a for a in arg_strings if a != "--"]:
            self.error(f"argument {'/'.join(action.option_strings)}: expected one value, got '--'")
        return super()._get_values(action, arg_strings)


def usage_error(exc: UsageError) -> int:
    """Print the usage of the parser that refused and one ``error:`` line on stderr; returns 2."""
    exc.parser.print_usage(sys.stderr)
    print(f"error: {exc}", file=sys.stderr)
    return 2


def add_version_flag(parser) -> None:
    """--version: prints the program's name and ``ehl_jax.__version__``, exits 0."""
    from ehl_jax import __version__  # the package's __init__ imports no JAX

    parser.add_argument("--version", action="version", version=f"%(prog)s {__version__}")


def add_tolerance_flags(group) -> None:
    """--uniform, --rtol, --atol (an argparse parser or group)."""
    group.add_argument("--uniform", action="store_true", help="uniform grid (default: clustered at the rim)")
    group.add_argument(
        "--rtol",
        type=float,
        default=None,
        help=f"relative tolerance of the solver (default {DEFAULT_TOLERANCE:g})",
    )
    group.add_argument(
        "--atol",
        type=float,
        default=None,
        help=f"absolute tolerance of the solver (default {DEFAULT_TOLERANCE:g}; simulate, bounce and "
        "gradient of a gas film: min(rtol, rtol x the chooser's neck estimate h/H))",
    )


def add_process_flags(p) -> None:
    """The process flags of a computing command: --no-cache and --cores."""
    p.add_argument(
        "--no-cache",
        action="store_true",
        help="do not read or write the persistent compilation cache (as EHL_JAX_CACHE_DIR=off; "
        "default: the folder EHL_JAX_CACHE_DIR or ~/.cache/ehl-jax/jax-<versions>)",
    )
    p.add_argument("--cores", default=None, metavar="N", help=CORES_HELP)


OVERWRITE_HELP = "replace the files of an earlier run in --out (refused otherwise)"


def add_overwrite_flag(p) -> None:
    """--overwrite: a command writing a result folder refuses one that holds an earlier run
    without it (``ehl_jax.io.check_out_dir``)."""
    p.add_argument("--overwrite", action="store_true", help=OVERWRITE_HELP)


def exit_now(code: int) -> None:
    """End the process with ``code`` after flushing stdout, stderr and logging, skipping the
    interpreter's teardown (finalising JAX's and every module's objects). Every output was
    written and closed before; when a non-daemon thread is still running the ordinary exit waits
    for it instead."""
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


def load_config(path: str, parser) -> dict:
    """The fields of a JSON or TOML file (``--config``), as defaults for ``parser``: each key a
    flag's destination (dashes or underscores), each value as the flag takes it (a list for a
    list flag), null for the flag's default.

    Args:
        path: the file (TOML where it ends in .toml, else JSON).
        parser: the (sub)parser whose flags the file sets.

    Returns:
        {destination: value}, each value checked as the flag checks its text (type, choices).

    Raises:
        ValueError: naming the file (and the field): an unreadable file, invalid JSON/TOML, a top
            level that is not a table, an unknown field, or a value the flag refuses.
    """
    try:
        text = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"--config {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text.decode()) if path.endswith(".toml") else json.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(
            f"--config {path}: not valid {'TOML' if path.endswith('.toml') else 'JSON'} ({exc})"
        ) from None
    if not isinstance(data, dict):
        raise ValueError(f"--config {path}: the top level must be a table of fields")
    actions = {a.dest: a for a in parser._actions if a.dest not in ("help", "version", "config")}
    out = {}
    for key, value in data.items():
        dest = str(key).replace("-", "_").lstrip("_")
        if dest not in actions:
            raise ValueError(
                f"--config {path}: unknown field {key!r} (allowed: the flags' names, e.g. "
                f"{', '.join(sorted(actions)[:4])}, ...)"
            )
        value = _config_value(path, key, actions[dest], value)
        if value is not None:  # null: the flag's default
            out[dest] = value
    return out


def _config_value(path: str, key: str, action, value):
    """A config file's ``value`` for ``action``, checked as its flag's text would be."""
    if value is None:
        return None
    where = f"--config {path}: field {key!r}"
    if action.nargs == 0:  # store_true / store_false
        if not isinstance(value, bool):
            raise ValueError(f"{where}: {value!r} must be true or false")
        return value
    if isinstance(action, argparse._AppendAction):  # a repeatable flag: a list of its values
        items = value if isinstance(value, list) else [value]
        if not all(isinstance(item, str) for item in items):
            raise ValueError(f"{where}: {value!r} must be a list of strings")
        return items
    if isinstance(value, list) and action.type is None and action.choices is None:
        value = ",".join(str(item) for item in value)  # a list flag: "2,3"
    if action.type in (int, float):
        if isinstance(value, bool) or not isinstance(value, (int, float, str)):
            raise ValueError(f"{where}: {value!r} must be a number")
        if action.type is int and isinstance(value, float) and not value.is_integer():
            raise ValueError(f"{where}: {value!r} must be an integer")
        try:
            value = action.type(value)
        except ValueError:
            kind = "an integer" if action.type is int else "a number"
            raise ValueError(f"{where}: {value!r} must be {kind}") from None
    elif action.type is None and action.choices is None:
        if isinstance(value, (dict, list, bool)):
            raise ValueError(f"{where}: {value!r} must be a string or a number")
        value = str(value)
    if action.choices is not None and value not in action.choices:
        flag = action.option_strings[0] if action.option_strings else action.dest
        raise ValueError(f"{where}: {flag}={value!r}: allowed are {', '.join(map(str, action.choices))}")
    return value
