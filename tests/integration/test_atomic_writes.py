"""Nothing lost on failure: a run that fails leaves either a complete result folder or none,
and an earlier complete folder untouched (ehl_jax.io.atomic_dir); the optimiser keeps its
history up to the failure, and resume continues it."""

import contextlib
import io
import json
import os

import pytest

import ehl_jax
import ehl_jax.io
import optimize
from ehl_jax.cli import main
from optimize.objectives import Objective


class Crash(RuntimeError):
    pass


def _snapshot(folder):
    return {p.name: p.read_bytes() for p in sorted(folder.iterdir())}


def _no_partial(out):
    return not list(out.parent.glob(f".{out.name}.partial-*"))


def test_atomic_dir_publishes_whole_or_nothing(tmp_path):
    out = tmp_path / "run"
    with pytest.raises(Crash):
        with ehl_jax.io.atomic_dir(out) as tmp:
            (tmp / "a.json").write_text("{}")
            raise Crash
    assert not out.exists() and _no_partial(out)
    with ehl_jax.io.atomic_dir(out) as tmp:
        (tmp / "a.json").write_text("1")
        (tmp / "b.json").write_text("2")
    assert _snapshot(out) == {"a.json": b"1", "b.json": b"2"} and _no_partial(out)
    with pytest.raises(KeyboardInterrupt):  # an interrupt too
        with ehl_jax.io.atomic_dir(out) as tmp:
            (tmp / "a.json").write_text("new")
            raise KeyboardInterrupt
    assert _snapshot(out) == {"a.json": b"1", "b.json": b"2"} and _no_partial(out)
    (out / "notes.txt").write_text("mine")  # an existing folder keeps the files it did not write
    with ehl_jax.io.atomic_dir(out) as tmp:
        (tmp / "a.json").write_text("3")
    assert _snapshot(out) == {"a.json": b"3", "b.json": b"2", "notes.txt": b"mine"}


def test_check_writable_dir(tmp_path):
    assert ehl_jax.io.check_writable_dir(tmp_path / "new" / "deeper") == tmp_path / "new" / "deeper"
    (tmp_path / "file").write_text("")
    with pytest.raises(ValueError, match="^--out .*is not a folder"):
        ehl_jax.io.check_writable_dir(tmp_path / "file")
    with pytest.raises(ValueError, match="^out .*is a file"):
        ehl_jax.io.check_writable_dir(tmp_path / "file" / "x", "out")


def test_check_out_dir_refuses_an_earlier_run(tmp_path):
    out = tmp_path / "run"
    assert ehl_jax.io.check_out_dir(out) == out  # new
    out.mkdir()
    assert ehl_jax.io.check_out_dir(out) == out  # empty
    (out / "result.json").write_text("{}")
    with pytest.raises(ValueError, match=r"^--out .*holds an earlier run \(result.json\); pass --overwrite"):
        ehl_jax.io.check_out_dir(out)
    assert ehl_jax.io.check_out_dir(out, overwrite=True) == out
    (out / "sweep.zarr").mkdir()
    assert ehl_jax.io.check_out_dir(out, resumable=("sweep.zarr",)) == out  # a sweep continues its store
    assert sorted(p.name for p in out.iterdir()) == [
        "result.json",
        "sweep.zarr",
    ]  # nothing written, no probe left


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux's /proc")
def test_a_folder_that_cannot_be_created_is_refused_before_compute(capsys):
    """/proc takes no folders, though os.access says yes to root: only trying tells."""
    with pytest.raises(ValueError, match=r"^--out '/proc/nope/x': cannot create a folder in '/proc'"):
        ehl_jax.io.check_out_dir("/proc/nope/x")
    for argv in (["simulate", "--grid", "32"], ["bounce", "--grid", "32"], ["sweep", "--batch", "--n", "2"]):
        assert main([*argv, "--out", "/proc/nope/x"]) == 2
        captured = capsys.readouterr()
        assert "compiling" not in captured.out and "sweeping" not in captured.out  # refused before any solve
        assert (
            captured.err.strip() == "error: --out '/proc/nope/x': cannot create a folder in '/proc' "
            "(No such file or directory)"
        )


def _crash_after_writing(monkeypatch, module, name):
    """Make ``module.name`` (a writer) write its files, then raise."""
    real = getattr(module, name)

    def writer(*args, **kwargs):
        real(*args, **kwargs)
        raise Crash(f"{name} crashed after writing")

    monkeypatch.setattr(module, name, writer)


def _main(argv):
    with contextlib.redirect_stdout(io.StringIO()):
        return main(argv)


def test_simulate_failing_while_writing_leaves_no_folder_and_keeps_an_old_one(tmp_path, monkeypatch):
    out = tmp_path / "run"
    argv = ["simulate", "--grid", "32", "--no-refine", "--out", str(out)]  # one grid: about the writes
    with monkeypatch.context() as patch:
        _crash_after_writing(patch, ehl_jax.io, "plot_summary")  # result.json and .npz written, then a crash
        with pytest.raises(Crash):
            _main(argv)
    assert not out.exists() and _no_partial(out)
    assert _main(argv) == 0
    before = _snapshot(out)
    assert set(before) == {"config.json", "result.json", "result.npz", "summary.png"}
    assert (
        _main(["simulate", "--n", "3", "--grid", "32", "--no-refine", "--out", str(out)]) == 2
    )  # no --overwrite: refused
    assert _snapshot(out) == before and _no_partial(out)
    with monkeypatch.context() as patch:
        _crash_after_writing(patch, ehl_jax.io, "write_result")
        with pytest.raises(Crash):
            _main(["simulate", "--n", "3", "--grid", "32", "--no-refine", "--overwrite", "--out", str(out)])
    assert _snapshot(out) == before and _no_partial(out)


def test_gradient_failing_leaves_no_folder(tmp_path, monkeypatch):
    out = tmp_path / "grad"
    result = ehl_jax.GradientResult(1.0, {"n": 0.5, "stokes": 1e-3}, "rebound", "rebound onset: V reached 0")
    monkeypatch.setattr(ehl_jax, "value_and_grad", lambda *args, **kwargs: result)
    _crash_after_writing(monkeypatch, ehl_jax.io, "write_gradient")
    with pytest.raises(Crash):
        _main(["gradient", "--grid", "32", "--no-refine", "--out", str(out)])  # no forward check run
    assert not out.exists() and _no_partial(out)


def test_sweep_failing_while_writing_leaves_no_folder(tmp_path, monkeypatch):
    import ehl_jax._sweep
    import ehl_jax.studies.sweep_output as sweep_output

    out = tmp_path / "sweep"
    run = ehl_jax.simulate_dimensionless(2.0, 100.0, grid=ehl_jax.GridConfig(n_cells=32))
    fake = ehl_jax.SweepResult(
        exponents=(2.0,), stokes_numbers=(100.0,), results=(run,), batch_size=1, batches=1, devices=1
    )
    monkeypatch.setattr(ehl_jax._sweep, "sweep", lambda *args, **kwargs: fake)
    _crash_after_writing(monkeypatch, sweep_output, "plot_sweep")  # sweep.json written, then a crash
    with pytest.raises(Crash):
        _main(["sweep", "--batch", "--n", "2", "--stokes", "100", "--grid", "32", "--out", str(out)])
    assert not out.exists() and _no_partial(out)


def test_reproduce_failing_while_writing_leaves_no_folder(tmp_path, monkeypatch):
    import ehl_jax.studies.report as report
    import ehl_jax.studies.reproduce as reproduce

    out = tmp_path / "reproduce"
    monkeypatch.setattr(
        reproduce, "run_study", lambda *args, **kwargs: {"data": {"claims": [], "wall_s": 0.0}}
    )

    def write_half(study, folder):
        (folder / "report.json").write_text("{}")
        raise Crash("figure failed")

    monkeypatch.setattr(report, "write_report", write_half)
    with pytest.raises(Crash):
        _main(["reproduce", "--quick", "--out", str(out)])
    assert not out.exists() and _no_partial(out)


GRID, CONFIG = optimize.numerics(48)
DESIGN = optimize.PowerLawDesign(vary=("n",), normalise=7.1e-3)


def _optimise(out, steps):
    return optimize.run(
        DESIGN,
        optimize.bubble(),
        optimize.default_scene(n=4.0),
        "adam",
        steps=steps,
        grid=GRID,
        config=CONFIG,
        out=out,
        plots=False,
        log=None,
    )


def test_optimiser_keeps_its_history_up_to_a_failure_and_resumes(tmp_path, monkeypatch):
    out = tmp_path / "opt"
    real = Objective.evaluate
    calls = []

    def failing_initial(self, *args, **kwargs):
        raise Crash("the initial run crashed")

    with monkeypatch.context() as patch:  # a crash before the first point: no folder
        patch.setattr(Objective, "evaluate", failing_initial)
        with pytest.raises(Crash):
            _optimise(out, 3)
    assert not out.exists() and _no_partial(out)

    def crash_on_third(self, *args, **kwargs):  # the initial point, iteration 1, then a crash
        calls.append(1)
        if len(calls) == 3:
            raise Crash("the solver crashed in iteration 2")
        return real(self, *args, **kwargs)

    with monkeypatch.context() as patch:
        patch.setattr(Objective, "evaluate", crash_on_third)
        with pytest.raises(Crash):
            _optimise(out, 3)
    history = json.loads((out / "history.json").read_text())
    assert [it["iteration"] for it in history] == [0, 1]
    assert {"config.json", "history.json", "best.json", "optimizer_state.npz"} <= {
        p.name for p in out.iterdir()
    }
    resumed = optimize.resume(out, steps=2, plots=False, log=None)
    assert [it["iteration"] for it in resumed.iterates] == [0, 1, 2, 3]
    straight = _optimise(None, 3)  # the state travelled: the resumed iterates are the uninterrupted ones
    assert [it["params"]["n"] for it in resumed.iterates] == pytest.approx(
        [it["params"]["n"] for it in straight.iterates], rel=1e-9
    )
