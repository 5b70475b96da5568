"""Cold start of the command lines: whole-process wall times, each child pinned to one core.

    python benchmarks/cold_start.py            # grid 200 (the CLI default), best of 3
    python benchmarks/cold_start.py --quick    # grid 32, one repeat, phases of simulate only (CI)

Measures ``ehl-jax --help``, ``ehl-optimize --help``, ``ehl-jax simulate --n 2 --stokes 1000``,
``ehl-jax gradient --n 2 --stokes 1000`` and ``ehl-jax bounce --n 2 --stokes 1000`` with an empty
compilation cache folder (cold: a fresh folder each repeat) and again with the folder the cold
run filled (warm: compiled and exported programs), plus the runs with ``--no-cache`` for
reference. Then the phases of each command in a fresh process (benchmarks/_phases.py: import,
setup, first solve, the solve again, result, plot, write) for a cold folder, a warm one, and a
warm one without the exported programs (``traced``: tracing and lowering again, the path before
them). There is no 16-parameter design step to time (the design families have at most 3).
Writes cold_start.json (or cold_start_quick.json) and the matching .png to --out (default
benchmarks/results). Targets (issue 16): --help at most 0.5 s; warm simulate at most 2 s and at
most a third of the cold one.
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
HELP_TARGET_S = 0.5
WARM_TARGET_S = 2.0


DESIGN_GRID = 100  # cells of the design-step row (the optimiser's default grid)


def _run_pinned(argv, **kwargs) -> subprocess.CompletedProcess:
    """``subprocess.run(argv, **kwargs)`` with the child pinned to this process's first core.

    The child is pinned from here right after it starts (``os.sched_setaffinity`` on its pid), not
    by a ``preexec_fn``: a ``preexec_fn`` makes Python fork with the fork hooks run, and in a
    process where JAX already runs (the benchmarks' test runs them one after another) JAX's hook
    warns that fork and its threads may deadlock, which the test suite turns into a failure."""
    with subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, **kwargs) as proc:
        if hasattr(os, "sched_setaffinity"):
            try:
                os.sched_setaffinity(proc.pid, {sorted(os.sched_getaffinity(0))[0]})
            except ProcessLookupError:  # already gone
                pass
        out, err = proc.communicate()
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def _cpu() -> float:
    usage = resource.getrusage(resource.RUSAGE_CHILDREN)
    return usage.ru_utime + usage.ru_stime


def _run(argv, cache, out_dir=None) -> tuple[float, float]:
    """(wall, CPU time: user + sys) of one child."""
    env = dict(os.environ)
    env["EHL_JAX_CACHE_DIR"] = str(cache) if cache is not None else "off"
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    cmd = [sys.executable, "-m", *argv] + (["--out", str(out_dir)] if out_dir is not None else [])
    start, cpu = time.perf_counter(), _cpu()
    proc = _run_pinned(cmd, env=env, text=True, cwd=ROOT)
    wall, cpu = time.perf_counter() - start, _cpu() - cpu
    if proc.returncode != 0:
        print(f"  {' '.join(argv)}: exit {proc.returncode}\n{proc.stderr[-2000:]}", file=sys.stderr)
    return wall, cpu


def _entries(folder: Path) -> tuple[int, int]:
    files = [p for p in folder.glob("*.xla")] if folder.is_dir() else []
    return len(files), sum(p.stat().st_size for p in files)


def measure(repeats: int, grid: int | None, work: Path) -> list[dict]:
    grid_args = [] if grid is None else ["--grid", str(grid)]
    point = ["--n", "2", "--stokes", "1000"]
    rows = []

    def record(name, command, runs, extra=None):
        times = [wall for wall, _ in runs]
        row = dict(
            name=name,
            command=command,
            best_s=min(times),
            times_s=times,
            cpu_s=min(cpu for _, cpu in runs),
            **(extra or {}),
        )
        rows.append(row)
        print(
            f"  {name:<28} best {row['best_s']:6.2f} s  ({', '.join(f'{t:.2f}' for t in times)}), "
            f"CPU {row['cpu_s']:.2f} s",
            flush=True,
        )

    for name, argv in (
        ("ehl-jax --help", ["ehl_jax.cli", "--help"]),
        ("ehl-optimize --help", ["optimize.cli", "--help"]),
    ):
        record(name, " ".join(argv), [_run(argv, work / "unused") for _ in range(max(repeats, 3))])

    for command in ("simulate", "gradient", "bounce"):
        argv = ["ehl_jax.cli", command, *point, *grid_args]
        label = f"ehl-jax {command} --n 2 --stokes 1000" + ("" if grid is None else f" --grid {grid}")
        cold, warm, caches = [], [], []
        for i in range(repeats):
            cache = work / f"{command}-cache-{i}"
            cold.append(_run(argv, cache, work / f"{command}-cold-{i}"))
            caches.append(_entries(cache))
        # warm: the last cold run's folder, run again (also repeats times)
        for i in range(repeats):
            warm.append(_run(argv, cache, work / f"{command}-warm-{i}"))
        entries, size = caches[-1]
        record(f"{command} cold", label, cold, dict(cache_entries=entries, cache_bytes=size))
        record(f"{command} warm", label, warm, dict(cache_entries=_entries(cache)[0]))
        record(
            f"{command} --no-cache",
            label + " --no-cache",
            [_run([*argv, "--no-cache"], None, work / f"{command}-nocache-{i}") for i in range(repeats)],
        )
    # a 16-parameter design step: one iteration of the free-form optimiser (initial point and
    # one step, each a value and its 16 forward-mode derivatives), no outputs beyond history
    design = [
        "optimize.cli",
        "--profile",
        "bernstein:16",
        "--steps",
        "1",
        "--no-plots",
        "--no-verify",
        "--no-sensitivity",
        "--grid",
        str(grid or DESIGN_GRID),
    ]
    label = " ".join(["ehl-optimize", *design[1:]])
    cache = work / "design-cache"
    cold = [_run(design, work / f"design-cache-{i}", work / f"design-cold-{i}") for i in range(repeats)]
    _run(design, cache, work / "design-fill")
    warm = [_run(design, cache, work / f"design-warm-{i}") for i in range(repeats)]
    record("design step cold", label, cold)
    record("design step warm", label, warm, dict(cache_entries=_entries(cache)[0]))
    return rows


def phases(
    repeats: int, grid: int | None, work: Path, commands=("simulate", "gradient", "bounce")
) -> list[dict]:
    """Best-of-``repeats`` phases (seconds) of each command: cold, warm, warm without exporting."""
    out = []
    for command in commands:
        for kind in ("cold", "warm", "traced"):
            best = None
            for i in range(repeats):
                cache = work / f"phases-{command}-{i if kind == 'cold' else 'warm'}"
                argv = [sys.executable, str(HERE / "_phases.py"), command, str(cache), str(grid or 200)]
                argv += ["--traced"] if kind == "traced" else []
                if kind != "cold" and i == 0:  # fill the folder with what this kind reads
                    _run_pinned(argv, cwd=ROOT, env=_child_env())
                start = time.perf_counter()
                proc = _run_pinned(argv, text=True, cwd=ROOT, env=_child_env())
                wall = time.perf_counter() - start
                if proc.returncode != 0:
                    print(proc.stderr[-2000:], file=sys.stderr)
                    continue
                data = json.loads(proc.stdout.strip().splitlines()[-1])
                data["phases_s"] = {"python start": wall - data["total_s"], **data["phases_s"]}
                data["process_s"] = wall
                if best is None or wall < best["process_s"]:
                    best = data
            if best is not None:
                best["cache"] = kind
                out.append(best)
                print(
                    f"  phases {command:<8} {kind:<6} "
                    + "  ".join(f"{k} {v:.2f}" for k, v in best["phases_s"].items())
                    + f"  = {best['process_s']:.2f} s",
                    flush=True,
                )
    return out


def _child_env() -> dict:
    env = dict(os.environ)
    env.pop("EQX_ON_ERROR", None)
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    env["PYTHONPATH"] = os.pathsep.join(filter(None, [str(ROOT), env.get("PYTHONPATH")]))
    return env


def _targets(rows: list[dict]) -> dict:
    best = {row["name"]: row["best_s"] for row in rows}
    out = {}
    for name in ("ehl-jax --help", "ehl-optimize --help"):
        out[name] = dict(target_s=HELP_TARGET_S, measured_s=best[name], met=best[name] <= HELP_TARGET_S)
    cold, warm = best["simulate cold"], best["simulate warm"]
    out["simulate warm"] = dict(
        target_s=min(WARM_TARGET_S, cold / 3),
        measured_s=warm,
        met=warm <= WARM_TARGET_S and warm <= cold / 3,
        ratio_cold_over_warm=cold / warm,
    )
    return out


PHASE_COLOURS = {
    "python start": "0.8",
    "import": "tab:purple",
    "setup": "tab:olive",
    "first": "tab:red",
    "run": "tab:green",
    "result": "tab:cyan",
    "plot": "tab:orange",
    "write": "tab:brown",
}


def plot(rows: list[dict], path: Path, title: str, phase_rows: list[dict] = ()) -> Path:
    import matplotlib.pyplot as plt

    fig, (ax, bx) = plt.subplots(1, 2, figsize=(14, 5), gridspec_kw=dict(width_ratios=[1, 1]))
    labels = [f"{r['command']} {r['cache']}" for r in phase_rows]
    for i, r in enumerate(phase_rows):
        left = 0.0
        for name, value in r["phases_s"].items():
            # "first" holds the run too: draw its extra over the run (trace/lower/load + compile)
            shown = max(value - r["phases_s"]["run"], 0.0) if name == "first" else value
            bx.barh(
                i,
                shown,
                left=left,
                color=PHASE_COLOURS.get(name, "k"),
                label=(
                    ("first - run (trace/lower or load, compile)" if name == "first" else name)
                    if i == 0
                    else None
                ),
            )
            left += shown
        bx.text(left, i, f" {r['process_s']:.2f} s", va="center", fontsize=8)
    bx.set_yticks(range(len(labels)), labels)
    bx.invert_yaxis()
    bx.axvline(WARM_TARGET_S, color="k", ls="--", lw=1)
    bx.set_xlabel("phases of one process [s] (the solve counted once)")
    bx.legend(fontsize=7, loc="lower right")
    names = [row["name"] for row in rows]
    colours = [
        "tab:gray"
        if "help" in n
        else "tab:red"
        if "cold" in n
        else "tab:green"
        if "warm" in n
        else "tab:blue"
        for n in names
    ]
    ax.barh(names, [row["best_s"] for row in rows], color=colours)
    for i, row in enumerate(rows):
        ax.text(row["best_s"], i, f" {row['best_s']:.2f} s", va="center", fontsize=8)
    ax.axvline(HELP_TARGET_S, color="k", ls=":", lw=1, label=f"--help target {HELP_TARGET_S} s")
    ax.axvline(WARM_TARGET_S, color="k", ls="--", lw=1, label=f"warm target {WARM_TARGET_S} s")
    ax.invert_yaxis()
    ax.set_xlabel("whole-process wall time [s], best of the repeats, one core")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    bx.set_title("where the time goes (benchmarks/_phases.py)", fontsize=9)
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="grid 32, one repeat")
    parser.add_argument(
        "--repeats", type=int, default=None, help="repeats per measurement (default 3; quick 1)"
    )
    parser.add_argument(
        "--grid", type=int, default=None, help="cells (default: the CLI default 200; quick 32)"
    )
    parser.add_argument(
        "--out", default=str(HERE / "results"), help="output folder (default benchmarks/results)"
    )
    args = parser.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    grid = args.grid or (32 if args.quick else None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "cold_start_quick" if args.quick else "cold_start"

    sys.path.insert(0, str(HERE))  # the harness imports JAX: only here, after the parser
    try:
        from _harness import machine_info
    finally:
        sys.path.remove(str(HERE))
    work = Path(tempfile.mkdtemp(prefix="ehl-jax-cold-start-"))
    try:
        print(f"cold start, {repeats} repeat(s), grid {grid or 200}, children pinned to one core", flush=True)
        start = time.perf_counter()
        rows = measure(repeats, grid, work)
        phase_rows = phases(
            repeats, grid, work, ("simulate",) if args.quick else ("simulate", "gradient", "bounce")
        )
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(work, ignore_errors=True)
    targets = _targets(rows)
    for name, t in targets.items():
        print(
            f"  target {name}: {t['measured_s']:.2f} s vs "
            f"{t['target_s']:.2f} s: {'met' if t['met'] else 'NOT met'}"
        )
    data = dict(
        description=(
            "whole-process wall times of the command lines (python -m ...), children pinned to one core"
        ),
        repeats=repeats,
        grid=grid or 200,
        rows=rows,
        phases=phase_rows,
        targets=targets,
        wall_s=wall,
        design_step_16_parameters=(
            "none: the design families (power-law, two-power) have at most 3 parameters"
        ),
        load_average_at_end=list(os.getloadavg()),
        package_init_imports_jax=_package_init_imports_jax(),
        machine=machine_info(),
    )
    json_path = out / f"{stem}.json"
    json_path.write_text(json.dumps(data, indent=2) + "\n")
    png = plot(
        rows,
        out / f"{stem}.png",
        f"ehl-jax cold start (grid {grid or 200}, best of {repeats}, one core)",
        phase_rows,
    )
    print(f"wrote {json_path}, {png.name}")
    return 0


def _package_init_imports_jax() -> bool:
    code = "import sys, ehl_jax.cli; print('jax' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    return proc.stdout.strip() == "True"


if __name__ == "__main__":
    sys.exit(main())
