"""The exit codes of ``ehl-jax simulate`` and ``ehl-optimize`` (0 success, 1 the run failed, 2 bad
input; every --help's epilog says so) and the run's 'warning:' lines: a quasi-static doubt, an
under-resolved neck and a film outside its validity each print one line on stderr and are kept,
the same texts, in result.json's top-level ``warnings`` (the film's also under
``film_model.warnings``)."""

import contextlib
import io

import pytest
from cli_helpers import run_optimize, strict_json

from ehl_jax.cli import main

# n = 2, k = 1 cm, 1 g at 0.2 m/s on E* = 1 MPa, rubber-like density: phi = 0.265, phi^(6/5) = 0.20
# (the quasi-static solid in doubt, not refused); air with first-order slip forced: Kn >> 0.1 at
# the neck; 32 cells: the neck spans fewer than NECK_CELLS_MIN = 12, and --no-refine keeps the one
# run (warned, exit 0) that the default would refine (tests/integration/test_refinement.py)
DOUBTFUL = [
    *("--n 2 --k 0.01 --V 0.2 --mass 1e-3 --e-star 1e6 --density 1000".split()),
    *("--fluid air --film gas --slip first-order --grid 32 --no-refine".split()),
]


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


def test_simulate_warnings_are_printed_and_recorded_and_exit_0(tmp_path):
    code, text, err = _run(["simulate", *DOUBTFUL, "--out", str(tmp_path / "run")])
    assert code == 0, err
    printed = [line.removeprefix("warning: ") for line in err.splitlines() if line.startswith("warning: ")]
    data = strict_json(tmp_path / "run" / "result.json")
    assert data["ok"] is True and data["warnings"] == printed and len(printed) == 3, printed
    quasi, neck, film = printed
    assert quasi.startswith("phi = 0.265: the solid's inertial stress") and "does not hold" in quasi
    assert neck.startswith("the neck (h < 2 h_min) spans") and "of 32, fewer than 12" in neck
    assert "--grid 64 or more" in neck and data["under_resolved"] is True
    assert "outside its validity: Kn = " in film and data["film_model"]["warnings"] == [film]


def test_simulate_failed_run_exits_1_with_its_status_and_bad_input_2(tmp_path):
    """Tolerances of 0.3 let the step controller take the gap negative: the run ends in
    'negative_gap', the summary says so, the outputs are written with ok false, exit 1."""
    out = tmp_path / "failed"
    code, text, err = _run(["simulate", "--grid", "32", "--rtol", "0.3", "--atol", "0.3", "--out", str(out)])
    assert code == 1, err
    assert "status         negative_gap" in text and "a negative gap appeared in the solution" in text
    data = strict_json(out / "result.json")
    assert data["ok"] is False and data["status"] == "negative_gap"
    assert isinstance(data["warnings"], list)
    for argv, message in (
        (["--rtol", "-1"], "rtol"),
        (["--grid", "8"], "--grid=8: must be an integer >= 16"),
        (["--stokes", "nan"], "stokes"),
    ):
        code, _, err = _run(["simulate", *argv, "--out", str(tmp_path / "bad")])
        errors = [line for line in err.splitlines() if line.startswith("error:")]
        assert code == 2 and len(errors) == 1 and message in errors[0], err
        assert not (tmp_path / "bad").exists()


def test_optimize_bad_input_exits_2_and_help_states_the_codes(tmp_path, capsys):
    for argv, message in ((["--steps", "-1"], "--steps"), (["--rtol", "0"], "rtol=0.0: must be in (0, 1)")):
        code, _, err = run_optimize([*argv, "--out", str(tmp_path / "bad")])
        errors = [line for line in err.splitlines() if line.startswith("error:")]
        assert code == 2 and len(errors) == 1 and message in errors[0], err
        assert not (tmp_path / "bad").exists()
    from optimize.cli import build_parser

    assert "exit status: 0 success" in " ".join(build_parser().format_help().split())
    assert main(["--help"]) == 0 and "1 the run failed" in " ".join(capsys.readouterr().out.split())


@pytest.mark.slow  # eight design steps to find the constraint unreachable: about 30 s on a shared core
def test_optimize_failed_run_exits_1_with_its_stop_and_success_0(tmp_path):
    argv = "--n 5.5 --steps 8 --lr 0.5 --no-verify --n-min 1.5 --n-max 6 --grid 32 --inner-steps 2".split()
    argv += ["--no-plots", "--no-sensitivity"]
    code, text, err = run_optimize([*argv, "--constraint", "p_peak<=1", "--out", str(tmp_path / "inf")])
    assert code == 1 and "stop: infeasible: constraint p_peak<=1 cannot be met" in text
    assert "error: infeasible: constraint p_peak<=1 cannot be met" in err
    code, text, err = run_optimize([*argv, "--steps", "1", "--out", str(tmp_path / "ok")])
    assert code == 0 and "stop: max_iterations" in text, err


@pytest.mark.parametrize("command", ["simulate", "bounce"])
def test_max_steps_flag_ends_the_run_at_its_limit_exit_1(tmp_path, command):
    """--max-steps 8 on the 32-cell default scene (which needs about 60 accepted steps to rebound):
    the run ends 'max_steps' with the remedy naming the flag, result.json says ok false, exit 1;
    config.json records the limit."""
    out = tmp_path / command
    code, text, err = _run([command, "--grid", "32", "--max-steps", "8", "--out", str(out)])
    assert code == 1, err
    data = strict_json(out / "result.json")
    assert data["ok"] is False and data["status"] == "max_steps", data["status"]
    assert "--max-steps" in data["message"]
    assert strict_json(out / "config.json")["max_steps"] == 8


def test_tolerance_below_the_measured_range_is_warned_before_the_run_and_recorded(tmp_path):
    """--rtol 1e-11: the warning is printed and kept in result.json, with the step limit of the run
    (--max-steps 5, which also ends it early: exit 1)."""
    out = tmp_path / "tight"
    argv = ["simulate", "--grid", "32", "--rtol", "1e-11", "--atol", "1e-11", "--max-steps", "5"]
    code, text, err = _run([*argv, "--out", str(out)])
    assert code == 1, err
    printed = [line.removeprefix("warning: ") for line in err.splitlines() if line.startswith("warning: ")]
    assert printed and "below the tolerances the solvers were measured at" in printed[0]
    assert "max_steps is 5" in printed[0]
    assert strict_json(out / "result.json")["warnings"][0] == printed[0]
