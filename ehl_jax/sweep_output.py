"""Writing a sweep to disk: ``sweep.json`` (the table, settings, versions) and ``sweep.png``
(bubble volume and dimple depth against n, one line per St). The sweep itself does no I/O.

JSON has no NaN or infinity: every non-finite number is written as ``null``. The figure is
drawn on its own Agg canvas, without pyplot (as ``ehl_jax.plotting``).
"""

from __future__ import annotations

import json
from pathlib import Path

import matplotlib
import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from .io import _jsonable
from .plotting import save_figure
from .sweep import SweepResult

__all__ = ["sweep_to_dict", "write_sweep", "plot_sweep"]

# marker per status: successes filled, failures as crosses on the n axis
STATUS_MARKERS = {"rebound": "o", "contact": "s"}
FAILURE_MARKER = "x"


def sweep_to_dict(result: SweepResult, **extra) -> dict:
    """Axes, batching, the per-scene table and the failures of ``result`` plus ``extra``
    (e.g. wall_s, config, versions), JSON-ready."""
    failed = [
        {"n": r.n, "St": r.stokes, "status": r.status, "message": r.message} for r in result.failed
    ]
    out = dict(
        exponents=list(result.exponents),
        stokes_numbers=list(result.stokes_numbers),
        scenes=len(result.results),
        ok=result.ok,
        failed=failed,
        batch_size=result.batch_size,
        batches=result.batches,
        devices=result.devices,
        table=result.table(),
    )
    out.update(extra)
    return _jsonable(out)


def write_sweep(result: SweepResult, out_dir, **extra) -> Path:
    """Write ``out_dir/sweep.json`` (``sweep_to_dict(result, **extra)``); creates ``out_dir``;
    returns the path."""
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / "sweep.json"
    path.write_text(json.dumps(sweep_to_dict(result, **extra), indent=2, allow_nan=False) + "\n")
    return path


def _draw(ax, result: SweepResult, field: str, label: str) -> None:
    """``field`` against n, one line per St; failed scenes as crosses at y = 0."""
    colors = matplotlib.colormaps["viridis"](np.linspace(0.0, 0.85, len(result.stokes_numbers)))
    for stokes, color in zip(result.stokes_numbers, colors):
        rows = sorted((r for r in result.results if r.stokes == stokes), key=lambda r: r.n)
        good = [r for r in rows if r.ok]
        ax.plot([r.n for r in good], [getattr(r, field) for r in good], color=color, lw=1.2, label=f"St = {stokes:g}")
        for status, marker in STATUS_MARKERS.items():
            picked = [r for r in good if r.status == status]
            ax.plot([r.n for r in picked], [getattr(r, field) for r in picked], ls="none", marker=marker,
                    color=color, ms=5)
        bad = [r for r in rows if not r.ok]
        ax.plot([r.n for r in bad], [0.0] * len(bad), ls="none", marker=FAILURE_MARKER, color=color, ms=8, mew=2)
        for r in bad:
            ax.annotate(r.status, (r.n, 0.0), textcoords="offset points", xytext=(4, 6), fontsize=7, color=color)
    ax.set_xlabel("n (profile exponent)")
    ax.set_ylabel(label)
    ax.set_ylim(bottom=min(0.0, ax.get_ylim()[0]))
    ax.grid(True, alpha=0.3)


def plot_sweep(result: SweepResult, path) -> Path:
    """Write the sweep figure (PNG): bubble volume and dimple depth against n, one line per St;
    circles rebound, squares contact, crosses at 0 failures (labelled with the status)."""
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    FigureCanvasAgg(fig)
    ax_v, ax_d = fig.subplots(1, 2)
    _draw(ax_v, result, "bubble_volume", "bubble volume (dimensionless)")
    _draw(ax_d, result, "dimple_depth", "dimple depth h(0) - h_min (dimensionless)")
    ax_v.plot([], [], ls="none", marker="o", color="0.4", label="rebound")
    ax_v.plot([], [], ls="none", marker="s", color="0.4", label="contact")
    ax_v.plot([], [], ls="none", marker=FAILURE_MARKER, color="0.4", mew=2, label="failed (at 0)")
    ax_v.legend(fontsize=8)
    fig.suptitle(f"sweep: {len(result.results)} scenes, {len(result.failed)} failed", fontsize=10)
    return save_figure(fig, path)
