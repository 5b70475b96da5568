"""Cold start of the command lines: whole-process wall times, each child pinned to one core.

    python benchmarks/cold_start.py            # grid 200 (the CLI default), best of 3
    python benchmarks/cold_start.py --quick    # grid 32, one repeat (CI)

Measures ``ehl-jax --help``, ``ehl-optimize --help``, ``ehl-jax simulate --n 2 --stokes 1000``
and ``ehl-jax gradient --n 2 --stokes 1000`` with an empty compilation cache folder (cold: a
fresh folder each repeat) and again with the folder the cold run filled (warm), plus the warm
runs with ``--no-cache`` for reference. Writes cold_start.json (or cold_start_quick.json) and
the matching .png to --out (default benchmarks/results). Targets (issue 16): --help at most
0.5 s; warm simulate at most 2 s and at most a third of the cold one.
"""

from __future__ import annotations

import argparse
import json
import os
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


def _pin():
    if hasattr(os, "sched_setaffinity"):
        os.sched_setaffinity(0, {sorted(os.sched_getaffinity(0))[0]})


def _run(argv, cache, out_dir=None) -> tuple[float, int, str]:
    env = dict(os.environ)
    env["EHL_JAX_CACHE_DIR"] = str(cache) if cache is not None else "off"
    env.setdefault("OPENBLAS_NUM_THREADS", "1")
    cmd = [sys.executable, "-m", *argv] + (["--out", str(out_dir)] if out_dir is not None else [])
    start = time.perf_counter()
    proc = subprocess.run(cmd, env=env, capture_output=True, text=True, preexec_fn=_pin, cwd=ROOT)
    wall = time.perf_counter() - start
    if proc.returncode != 0:
        print(f"  {' '.join(argv)}: exit {proc.returncode}\n{proc.stderr[-2000:]}", file=sys.stderr)
    return wall, proc.returncode, proc.stderr


def _entries(folder: Path) -> tuple[int, int]:
    files = [p for p in folder.glob("*.xla")] if folder.is_dir() else []
    return len(files), sum(p.stat().st_size for p in files)


def measure(repeats: int, grid: int | None, work: Path) -> list[dict]:
    grid_args = [] if grid is None else ["--grid", str(grid)]
    point = ["--n", "2", "--stokes", "1000"]
    rows = []

    def record(name, command, times, extra=None):
        row = dict(name=name, command=command, best_s=min(times), times_s=times, **(extra or {}))
        rows.append(row)
        print(f"  {name:<28} best {row['best_s']:6.2f} s  ({', '.join(f'{t:.2f}' for t in times)})", flush=True)

    for name, argv in (("ehl-jax --help", ["ehl_jax.cli", "--help"]),
                       ("ehl-optimize --help", ["optimize.cli", "--help"])):
        record(name, " ".join(argv), [_run(argv, work / "unused")[0] for _ in range(max(repeats, 3))])

    for command in ("simulate", "gradient"):
        argv = ["ehl_jax.cli", command, *point, *grid_args]
        label = f"ehl-jax {command} --n 2 --stokes 1000" + ("" if grid is None else f" --grid {grid}")
        cold, warm, caches = [], [], []
        for i in range(repeats):
            cache = work / f"{command}-cache-{i}"
            cold.append(_run(argv, cache, work / f"{command}-cold-{i}")[0])
            caches.append(_entries(cache))
        # warm: the last cold run's folder, run again (also repeats times)
        for i in range(repeats):
            warm.append(_run(argv, cache, work / f"{command}-warm-{i}")[0])
        entries, size = caches[-1]
        record(f"{command} cold", label, cold, dict(cache_entries=entries, cache_bytes=size))
        record(f"{command} warm", label, warm, dict(cache_entries=_entries(cache)[0]))
        record(f"{command} --no-cache", label + " --no-cache",
               [_run([*argv, "--no-cache"], None, work / f"{command}-nocache-{i}")[0] for i in range(repeats)])
    return rows


def _targets(rows: list[dict]) -> dict:
    best = {row["name"]: row["best_s"] for row in rows}
    out = {}
    for name in ("ehl-jax --help", "ehl-optimize --help"):
        out[name] = dict(target_s=HELP_TARGET_S, measured_s=best[name], met=best[name] <= HELP_TARGET_S)
    cold, warm = best["simulate cold"], best["simulate warm"]
    out["simulate warm"] = dict(target_s=min(WARM_TARGET_S, cold / 3), measured_s=warm,
                                met=warm <= WARM_TARGET_S and warm <= cold / 3, ratio_cold_over_warm=cold / warm)
    return out


def plot(rows: list[dict], path: Path, title: str) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(8, 4))
    names = [row["name"] for row in rows]
    colours = ["tab:gray" if "help" in n else "tab:red" if "cold" in n else "tab:green" if "warm" in n
               else "tab:blue" for n in names]
    ax.barh(names, [row["best_s"] for row in rows], color=colours)
    for i, row in enumerate(rows):
        ax.text(row["best_s"], i, f" {row['best_s']:.2f} s", va="center", fontsize=8)
    ax.axvline(HELP_TARGET_S, color="k", ls=":", lw=1, label=f"--help target {HELP_TARGET_S} s")
    ax.axvline(WARM_TARGET_S, color="k", ls="--", lw=1, label=f"warm target {WARM_TARGET_S} s")
    ax.invert_yaxis()
    ax.set_xlabel("whole-process wall time [s], best of the repeats, one core")
    ax.set_title(title, fontsize=9)
    ax.legend(fontsize=8, loc="lower right")
    fig.tight_layout()
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--quick", action="store_true", help="grid 32, one repeat")
    parser.add_argument("--repeats", type=int, default=None, help="repeats per measurement (default 3; quick 1)")
    parser.add_argument("--grid", type=int, default=None, help="cells (default: the CLI default 200; quick 32)")
    parser.add_argument("--out", default=str(HERE / "results"), help="output folder (default benchmarks/results)")
    args = parser.parse_args(argv)
    repeats = args.repeats or (1 if args.quick else 3)
    grid = args.grid or (32 if args.quick else None)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stem = "cold_start_quick" if args.quick else "cold_start"

    sys.path.insert(0, str(HERE))
    try:
        from _machine import machine_info
    finally:
        sys.path.remove(str(HERE))
    work = Path(tempfile.mkdtemp(prefix="ehl-jax-cold-start-"))
    try:
        print(f"cold start, {repeats} repeat(s), grid {grid or 200}, children pinned to one core", flush=True)
        start = time.perf_counter()
        rows = measure(repeats, grid, work)
        wall = time.perf_counter() - start
    finally:
        shutil.rmtree(work, ignore_errors=True)
    targets = _targets(rows)
    for name, t in targets.items():
        print(f"  target {name}: {t['measured_s']:.2f} s vs {t['target_s']:.2f} s: {'met' if t['met'] else 'NOT met'}")
    data = dict(
        description="whole-process wall times of the command lines (python -m ...), children pinned to one core",
        repeats=repeats, grid=grid or 200, rows=rows, targets=targets, wall_s=wall,
        package_init_imports_jax=_package_init_imports_jax(), machine=machine_info(),
    )
    json_path = out / f"{stem}.json"
    json_path.write_text(json.dumps(data, indent=2) + "\n")
    png = plot(rows, out / f"{stem}.png", f"ehl-jax cold start (grid {grid or 200}, best of {repeats})")
    print(f"wrote {json_path}, {png.name}")
    return 0


def _package_init_imports_jax() -> bool:
    code = "import sys, ehl_jax.cli; print('jax' in sys.modules)"
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=ROOT)
    return proc.stdout.strip() == "True"


if __name__ == "__main__":
    sys.exit(main())
