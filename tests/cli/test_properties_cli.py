"""Property-based tests of both command lines (hypothesis; profiles in conftest.py).

Every generated invalid value of a numeric flag of ``ehl-jax simulate``, ``gradient``,
``sweep`` and ``ehl-optimize`` ends with exit code 2, one ``error:`` line naming the flag and no
traceback, before any compute and without creating the output folder. Generated valid runs of
``ehl-jax simulate`` exit 0 or 1 with a complete result folder whose JSON has no NaN.
"""

import contextlib
import io
import math

import pytest
from cli_helpers import SCENE_FLAGS, strict_json
from hypothesis import given, settings
from hypothesis import strategies as st

from ehl_jax.cli import main as ehl_jax_main
from optimize.cli import main as optimize_main

GARBAGE = st.sampled_from(["abc", "", "nan", "inf", "-inf", "1,2", "0x", "--", "1e400"])


def _text(values):
    return st.one_of(values.map(repr), GARBAGE)


def _floats_outside(low, high, *, closed=(False, False)):
    below = st.floats(max_value=low, exclude_max=closed[0], allow_nan=False, allow_infinity=False)
    above = st.floats(min_value=high, exclude_min=closed[1], allow_nan=False, allow_infinity=False)
    return _text(st.one_of(below, above))


NOT_POSITIVE = _text(st.floats(max_value=0.0, allow_nan=False, allow_infinity=False))
UNIT_INTERVAL = _floats_outside(0.0, 1.0)


def _ints_below(minimum, huge=None):
    values = st.integers(max_value=minimum - 1).map(str)
    if huge is not None:  # a grid beyond any memory
        values = st.one_of(values, st.integers(huge, 10**9).map(str))
    return st.one_of(values, st.floats(allow_nan=False).map(repr), GARBAGE)


# flag -> invalid values (as the shell would pass them)
SIMULATE_FLAGS = {
    "--n": _floats_outside(1.0, 16.0, closed=(True, True)),
    "--stokes": NOT_POSITIVE,
    "--rtol": UNIT_INTERVAL,
    "--atol": UNIT_INTERVAL,
    "--grid": _ints_below(16, huge=10**6),
    "--max-steps": _ints_below(1),
}
PHYSICAL_FLAGS = {
    "--k": NOT_POSITIVE,
    "--V": NOT_POSITIVE,
    "--mass": NOT_POSITIVE,
    "--e-star": NOT_POSITIVE,
    "--eta": NOT_POSITIVE,
    "--density": NOT_POSITIVE,
    "--poisson": _floats_outside(-1.0, 0.5, closed=(False, True)),
}
SWEEP_FLAGS = {
    "--max-steps": _ints_below(1),
    "--batch-size": _ints_below(1),
    "--rtol": UNIT_INTERVAL,
    "--grid": _ints_below(16, huge=10**6),
    # a list flag: "1,2" (garbage for a number) is a valid list, and "2,1,2" a list with a repeat
    "--n": st.one_of(_floats_outside(1.0, 16.0, closed=(True, True)).map(lambda v: f"2,{v}"), GARBAGE).filter(
        lambda text: "1,2" not in text
    ),
    "--stokes": st.one_of(NOT_POSITIVE.map(lambda v: f"100,{v}"), GARBAGE).filter(
        lambda text: "1,2" not in text
    ),
}
OPTIMIZE_FLAGS = {
    "--rtol": UNIT_INTERVAL,
    "--atol": UNIT_INTERVAL,
    "--grid": _ints_below(16, huge=10**6),
    "--lr": NOT_POSITIVE,
    "--steps": _ints_below(0),
    "--max-retries": _ints_below(0),
    "--ftol": _text(st.floats(max_value=-1e-300, allow_nan=False, allow_infinity=False)),
    "--gtol": _text(st.floats(max_value=-1e-300, allow_nan=False, allow_infinity=False)),
    "--n": _floats_outside(1.0, 16.0, closed=(True, True)),
    "--n-max": _floats_outside(1.0, 16.0, closed=(True, True)),
    "--eta": NOT_POSITIVE,
    "--V": NOT_POSITIVE,
    "--mass": NOT_POSITIVE,
    "--e-star": NOT_POSITIVE,
    "--density": NOT_POSITIVE,
    "--poisson": _floats_outside(-1.0, 0.5, closed=(False, True)),
    "--w-bubble": _text(st.floats(max_value=-1e-300, allow_nan=False, allow_infinity=False)),
    "--contact-threshold": NOT_POSITIVE,
    "--accuracy": _floats_outside(0.0, 1.0),
    "--max-steps": _ints_below(1),
}


def _call(main, argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, err.getvalue()


def _refused(main, argv, flag, out_dir):
    code, err = _call(main, argv)
    lines = err.strip().splitlines()
    errors = [line for line in lines if line.startswith("error: ")]
    assert code == 2, (argv, code, err)
    assert "Traceback" not in err and len(errors) == 1 and lines[-1] == errors[0], err
    assert flag in errors[0] or f"{flag.lstrip('-')}=" in errors[0], (argv, err)
    assert not out_dir.exists() and not list(out_dir.parent.glob(f".{out_dir.name}.partial-*"))


def twins(ci: int, slow: int, **strategies):
    """The property at ``ci`` examples (the CI profile) and a slow-marked twin at ``slow``."""

    def make(body):
        fast = settings(max_examples=ci)(given(**strategies)(body))
        long = pytest.mark.slow(settings(max_examples=slow)(given(**strategies)(body)))
        return fast, long

    return make


def _pick(data, flags):
    flag = data.draw(st.sampled_from(sorted(flags)), label="flag")
    return flag, data.draw(flags[flag], label="value")


def _simulate_or_gradient(tmp_path_factory, data):
    out = tmp_path_factory.mktemp("cli") / "out"
    command = data.draw(st.sampled_from(["simulate", "gradient"]), label="command")
    if data.draw(st.booleans(), label="physical"):
        flag, value = _pick(data, PHYSICAL_FLAGS)
        base = [item for i, item in enumerate(SCENE_FLAGS) if SCENE_FLAGS[i - i % 2] != flag]
    else:
        flag, value = _pick(data, SIMULATE_FLAGS)
        base = []
    _refused(ehl_jax_main, [command, *base, f"{flag}={value}", "--out", str(out)], flag, out)


test_simulate_and_gradient_refuse_bad_flags, test_simulate_and_gradient_refuse_bad_flags_slow = twins(
    80, 800, data=st.data()
)(_simulate_or_gradient)


def _sweep(tmp_path_factory, data):
    out = tmp_path_factory.mktemp("cli") / "out"
    flag, value = _pick(data, SWEEP_FLAGS)
    _refused(ehl_jax_main, ["sweep", f"{flag}={value}", "--out", str(out)], flag, out)


test_sweep_refuses_bad_flags, test_sweep_refuses_bad_flags_slow = twins(40, 400, data=st.data())(_sweep)


def _optimize(tmp_path_factory, data):
    out = tmp_path_factory.mktemp("cli") / "out"
    flag, value = _pick(data, OPTIMIZE_FLAGS)
    _refused(optimize_main, [f"{flag}={value}", "--out", str(out)], flag, out)


test_optimize_refuses_bad_flags, test_optimize_refuses_bad_flags_slow = twins(60, 600, data=st.data())(
    _optimize
)


@pytest.mark.parametrize("command", ["simulate", "gradient", "sweep", "reproduce"])
def test_unwritable_output_is_refused_before_any_compute(command, tmp_path):
    blocker = tmp_path / "a-file"
    blocker.write_text("not a folder")
    out = blocker / "out"
    code, err = _call(ehl_jax_main, [command, "--out", str(out)])
    assert code == 2 and err.strip().startswith("error: --out") and "is a file" in err, err
    code, err = _call(optimize_main, ["--out", str(blocker)])
    assert code == 2 and "exists and is not a folder" in err, err


def test_read_only_output_is_refused(tmp_path):
    import os

    folder = tmp_path / "ro"
    folder.mkdir()
    folder.chmod(0o500)
    try:
        if os.access(folder, os.W_OK):
            pytest.skip("running as root: a read-only folder is writable")
        code, err = _call(ehl_jax_main, ["simulate", "--out", str(folder / "out")])
        assert code == 2 and "is not writable" in err, err
    finally:
        folder.chmod(0o700)


# --- valid runs ----------------------------------------------------------------------------------
def _valid_simulate(tmp_path_factory, n, log_stokes, log_tol):
    out = tmp_path_factory.mktemp("cli") / "run"
    argv = [
        "simulate",
        "--n",
        repr(n),
        "--stokes",
        repr(10.0**log_stokes),
        "--rtol",
        repr(10.0**log_tol),
        "--atol",
        repr(10.0**log_tol),
        "--grid",
        "32",
        "--max-grid",
        "64",  # the refinement at most once or twice, and an unresolved end exits 1 with ok false
        "--out",
        str(out),
    ]
    code, err = _call(ehl_jax_main, argv)
    assert code in (0, 1) and "Traceback" not in err, err
    data = strict_json(out / "result.json")  # no NaN or infinity in the JSON
    assert (code == 0) == data["ok"]
    if data["ok"]:
        assert all(math.isfinite(data[name]) for name in ("t_end", "bubble_volume", "h_min"))
    else:
        assert data["bubble_volume"] is None and data["message"]
    assert {p.name for p in out.iterdir()} == {"result.json", "result.npz", "summary.png", "config.json"}


test_valid_simulate_command, test_valid_simulate_command_slow = twins(
    4, 40, n=st.floats(1.0, 16.0), log_stokes=st.floats(1.0, 5.0), log_tol=st.floats(-7.0, -3.0)
)(_valid_simulate)
