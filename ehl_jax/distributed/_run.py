"""``run_sweep``: every (n, St) scene as one task on an executor, each row written to the sweep's
zarr store as it finishes; a restarted sweep runs only the scenes not yet in the store."""

from __future__ import annotations

import contextlib
import dataclasses
import json
import math
import sys
import time
from collections import Counter
from pathlib import Path

from .._checks import check_config
from .._discretise import GridConfig, discretise
from .._solve import SolverConfig
from .._sweep import check_exponents, check_stokes_numbers
from ._deps import extra_versions, require
from ._store import SweepStore
from ._tasks import dimensionless_scene, settings_of, solve_scene

__all__ = ["SweepReport", "run_sweep", "summary_table", "write_outputs"]


@dataclasses.dataclass(frozen=True)
class SweepReport:
    """What a ``run_sweep`` call did. rows: every finished scene of the store, n-major (keys n,
    St, status, ok, message, the observables, steps_accepted, steps_rejected, wall_s).
    computed: scenes run by this call; skipped: scenes found finished in the store. wall_s: this
    call's wall time; scene_s: the summed run time of the scenes it computed (in the workers)."""

    store: Path
    rows: tuple[dict, ...]
    scenes: int
    computed: int
    skipped: int
    wall_s: float
    scene_s: float
    executor: str

    @property
    def failed(self) -> tuple[dict, ...]:
        return tuple(row for row in self.rows if not row["ok"])

    @property
    def ok(self) -> bool:
        """Every scene finished, and in rebound or contact."""
        return len(self.rows) == self.scenes and not self.failed


def _unique(name: str, values: list[float]) -> list[float]:
    for i, value in enumerate(values):
        if value in values[:i]:
            raise ValueError(f"{name}[{i}]={value!r}: repeated (each value once)")
    return values


def _versions() -> dict:
    from ..io import versions

    return {**versions(), **extra_versions()}


def _progress(total: int, initial: int, enabled: bool):
    tqdm = require("tqdm")
    return tqdm.tqdm(total=total, initial=initial, unit="scene", file=sys.stderr, disable=not enabled,
                     desc="sweep", dynamic_ncols=True)


def _open_executor(executor, workers, scheduler):
    """(executor, owned): the given executor, or a DaskExecutor made (and later closed) here."""
    if executor is not None:
        if workers is not None or scheduler is not None:
            raise ValueError("executor=... with workers or scheduler: give the executor alone")
        return executor, False
    from ._executor import DaskExecutor

    return DaskExecutor(workers, scheduler=scheduler), True


def run_sweep(
    exponents,
    stokes_numbers,
    store,
    *,
    grid: GridConfig = GridConfig(),
    config: SolverConfig = SolverConfig(),
    executor=None,
    workers: int | None = None,
    scheduler: str | None = None,
    progress: bool = True,
    on_row=None,
    bounce: bool = False,
) -> SweepReport:
    """Run every (n, St) pair of ``exponents`` x ``stokes_numbers`` (dimensionless), one task per
    scene, and write each scene's row to the zarr store ``store`` as it finishes.

    executor: a ``DaskExecutor`` or ``LocalExecutor`` (or anything with their ``as_completed``);
    default a ``DaskExecutor(workers, scheduler=scheduler)``, started and closed here. A store
    that exists must come from the same sweep (axes, grid, solver; a ValueError otherwise, the
    store untouched): its finished scenes are skipped. progress: a progress bar with ETA on
    stderr. on_row: called with each row after it is written. Rows equal, bit for bit, those of
    the serial loop (``LocalExecutor``), whatever the executor and its number of workers.
    Raises ValueError on bad input, naming it, before any scene runs. bounce: run each scene on
    through the rebound (the restitution map; rows gain ``bounce_restitution`` etc.).
    """
    exponents = _unique("exponents", check_exponents(exponents))
    stokes_numbers = _unique("stokes_numbers", check_stokes_numbers(stokes_numbers))
    check_config(config)
    discretise(grid, exponents[0], stokes_numbers[0])  # a bad grid fails here
    settings = settings_of(grid, config)
    kind = "bounce" if bounce else "dimensionless"
    sweep_settings = {"kind": kind, "n": exponents, "St": stokes_numbers, **settings}
    scenes = len(exponents) * len(stokes_numbers)
    start = time.perf_counter()
    executor, owned = _open_executor(executor, workers, scheduler)  # checks workers, scheduler
    exists = SweepStore.check(store, sweep_settings)  # before any cluster starts
    if exists and not SweepStore(Path(store), tuple(exponents), tuple(stokes_numbers)).pending():
        executor = None  # nothing to run: no cluster
    scene_s = 0.0
    try:
        if executor is not None and hasattr(executor, "start"):
            executor.start()  # an unreachable scheduler fails here, before the store is made
        store = SweepStore.open(store, exponents, stokes_numbers, sweep_settings, _versions())
        pending = store.pending()
        if pending:
            specs = [dimensionless_scene(exponents[i], stokes_numbers[j], kind) for i, j in pending]
            # the costly scenes first (the step count grows with St, then n): a shorter tail
            priorities = [sorted(stokes_numbers).index(spec["St"]) for spec in specs]
            with _progress(scenes, scenes - len(pending), progress) as bar:
                scene_s = _drain(executor, specs, settings, priorities, pending, store, bar, on_row)
    finally:
        if owned and executor is not None:
            executor.close()
    return SweepReport(store=store.path, rows=tuple(store.rows()), scenes=scenes, computed=len(pending),
                       skipped=scenes - len(pending), wall_s=time.perf_counter() - start, scene_s=scene_s,
                       executor="nothing to run" if executor is None else executor.describe())


def _drain(executor, specs, settings, priorities, pending, store, bar, on_row) -> float:
    """Run the pending scenes, writing each row as it comes; the summed scene time."""
    total = 0.0
    with contextlib.closing(executor.as_completed(solve_scene, specs, settings, priorities=priorities)) as finished:
        for position, row in finished:
            store.write(*pending[position], row)
            total += row["wall_s"]
            bar.update(1)
            if on_row is not None:
                on_row(row)
    return total


def _fmt(value, digits: int = 6) -> str:
    if isinstance(value, float) and not math.isfinite(value):
        return "nan"
    return f"{value:.{digits}g}"


def summary_table(report: SweepReport) -> str:
    """The rows as a text table, the count of each status and the failures."""
    head = f"  {'n':>6} {'St':>8} {'status':<12} {'t_end':>9} {'bubble':>11} {'dimple':>11} {'h_min':>10} {'steps':>9} {'run s':>7}"
    lines = [head] + [
        f"  {r['n']:>6g} {r['St']:>8g} {r['status']:<12} {_fmt(r['t_end']):>9} {_fmt(r['bubble_volume']):>11} "
        f"{_fmt(r['dimple_depth']):>11} {_fmt(r['h_min'], 4):>10} {r['steps_accepted']:>5}/{r['steps_rejected']:<3} "
        f"{r['wall_s']:>7.2f}"
        + (f" {r['bounce_status']:<10} e = {_fmt(r['bounce_restitution'])}" if r.get("bounce_status") else "")
        for r in report.rows
    ]
    counts = Counter(r["status"] for r in report.rows)
    lines.append("  " + ", ".join(f"{status}: {count}" for status, count in sorted(counts.items())) +
                 f"; {report.computed} computed, {report.skipped} already in the store, {report.wall_s:.2f} s wall")
    lines += [f"failed: n={r['n']:g}, St={r['St']:g}: {r['status']} ({r['message']})" for r in report.failed]
    return "\n".join(lines)


def write_outputs(report: SweepReport, out_dir, **extra) -> tuple[Path, Path]:
    """``out_dir/sweep.json`` (the rows, counts and ``extra``) and ``out_dir/sweep.png``."""
    from ..io._files import _jsonable
    from ..studies.sweep_output import plot_sweep_rows

    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    data = dict(store=str(report.store), scenes=report.scenes, ok=report.ok, computed=report.computed,
                skipped=report.skipped, wall_s=report.wall_s, scene_s=report.scene_s, executor=report.executor,
                failed=[{k: r[k] for k in ("n", "St", "status", "message")} for r in report.failed],
                table=list(report.rows), **extra)
    json_path = out_dir / "sweep.json"
    json_path.write_text(json.dumps(_jsonable(data), indent=2, allow_nan=False) + "\n")
    title = f"sweep: {report.scenes} scenes, {len(report.failed)} failed"
    png_path = plot_sweep_rows(list(report.rows), out_dir / "sweep.png", title)
    return json_path, png_path
