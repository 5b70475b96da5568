"""Shared helpers of the CLI tests: run cli.main (and ehl-optimize's main) in-process, read JSON that
must hold no NaN."""

import contextlib
import io
import json

from ehl_jax.cli import main

# n = 2, R = 1 cm, 1 g at 2 m/s on E* = 1 MPa through water: St = m V / (6 pi eta R^2) ~ 1061
SCENE = dict(n=2.0, k=0.01, approach_speed=2.0, mass=1e-3, e_star=1e6, viscosity=1e-3)
SCENE_FLAGS = ["--n", "2", "--k", "0.01", "--V", "2", "--mass", "1e-3", "--e-star", "1e6", "--eta", "1e-3"]


def strict_json(path):
    def no_constant(name):
        raise AssertionError(f"{name} in JSON")

    return json.loads(path.read_text(), parse_constant=no_constant)


# the commands that refine an under-resolved grid by default (a second compile and run); a test
# that is not about the refinement runs them on its one grid
_REFINING = ("simulate", "bounce", "gradient")


def run_cli(argv, *, refine: bool = False):
    """ehl-jax's main in-process: (exit code, stdout). simulate, bounce and gradient get
    ``--no-refine`` unless ``refine`` or the argv sets the refinement (--max-grid, --no-refine):
    tests/integration/test_refinement.py checks the refinement end to end."""
    argv = list(argv)
    if (
        not refine
        and argv
        and argv[0] in _REFINING
        and not any(a.split("=")[0] in ("--max-grid", "--no-refine") for a in argv)
    ):
        argv.append("--no-refine")
    out = io.StringIO()
    with contextlib.redirect_stdout(out):
        code = main(argv)
    return code, out.getvalue()


# flags after which ehl-optimize runs its robustness check because the test is about it
_CHECKED = ("--robust", "--check-ranges")


def run_optimize(argv, *, robustness_check: bool = False):
    """ehl-optimize's main in-process: (exit code, stdout, stderr). The robustness check after the
    run (15-30 s of compile and runs) is skipped unless ``robustness_check`` or the argv asks for
    it (--robust, --check-ranges): tests/integration/test_robust.py checks it end to end."""
    from optimize.cli import main as optimize_main

    argv = list(argv)
    if not robustness_check and not any(a.split("=")[0] in _CHECKED for a in argv):
        argv.append("--no-robustness-check")
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = optimize_main(argv)
    return code, out.getvalue(), err.getvalue()
