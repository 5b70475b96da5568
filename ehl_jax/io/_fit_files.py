"""Files of a fit (docs/tasks/calibrate.md): the measured film read from a CSV table, and the
fit's record written as fit.json and fit.png.

The table is what a laboratory writes: one row per sample, columns ``t_s, r_m, h_m[, sigma_m]``
(time on any clock [s], radius from the axis [m], measured gap [m], its standard deviation [m]),
sorted by time, an optional header line naming the columns and comment lines starting with '#'.
"""

from __future__ import annotations

import csv
import json
import math
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from ..calibration import FilmData, FitResult, film_data
from ._files import config_to_dict, versions
from ._json import _jsonable
from ._plots import save_figure
from ._settings import scene_to_settings

__all__ = ["COLUMNS", "read_film_csv", "fit_record", "fit_figure", "write_fit"]

COLUMNS = ("t_s", "r_m", "h_m", "sigma_m")


def read_film_csv(path, *, restitution=None, name: str = "--data") -> FilmData:
    """The measured film of a CSV table (docs/tasks/calibrate.md).

    Args:
        path (str | os.PathLike): FILE.csv: rows ``t_s, r_m, h_m`` or ``t_s, r_m, h_m, sigma_m`` in
            SI units, sorted by time; an optional header line with those names; '#' comments.
        restitution (float | tuple | None): a measured restitution e or (e, sigma_e), or None.
        name: how the messages name the file's flag.

    Returns:
        The ``FilmData``.

    Raises:
        ValueError: naming the file and the row (1-based, as an editor shows it): the file cannot
            be read, a header with other names, a row with another number of columns than the
            first, a cell that is not a finite number, times not sorted, a negative radius, a gap
            or sigma not > 0, fewer than 2 samples.
    """
    path = Path(path)
    try:
        text = path.read_text()
    except OSError as exc:
        raise ValueError(f"{name} {path}: cannot read the file ({exc.strerror})") from None
    rows, lines = [], []
    width = None
    for line_number, row in enumerate(csv.reader(text.splitlines()), start=1):
        if not row or all(not cell.strip() for cell in row) or row[0].lstrip().startswith("#"):
            continue
        cells = [cell.strip() for cell in row]
        if not rows and width is None and not _numbers(cells):
            header = tuple(cell.lower() for cell in cells)
            if header not in (COLUMNS[:3], COLUMNS):
                raise ValueError(
                    f"{name} {path}: row {line_number}: header {','.join(cells)!r}; the columns must be "
                    f"{','.join(COLUMNS[:3])} or {','.join(COLUMNS)} (SI units)"
                )
            width = len(header)
            continue
        if len(cells) not in (3, 4) or (width is not None and len(cells) != width):
            want = width or "3 or 4"
            raise ValueError(
                f"{name} {path}: row {line_number}: {len(cells)} columns; need {want} ({','.join(COLUMNS)})"
            )
        width = width or len(cells)
        values = _numbers(cells)
        if values is None:
            raise ValueError(f"{name} {path}: row {line_number}: {','.join(cells)!r} is not {width} numbers")
        for column, value in zip(COLUMNS, values):
            if not math.isfinite(value):
                raise ValueError(
                    f"{name} {path}: row {line_number}: {column} = {value!r} is not a finite number"
                )
        t, r, h = values[:3]
        if rows and t < rows[-1][0]:
            raise ValueError(
                f"{name} {path}: row {line_number}: t_s = {t!r} after {rows[-1][0]!r}; the rows must be "
                "sorted by time"
            )
        if r < 0:
            raise ValueError(f"{name} {path}: row {line_number}: r_m = {r!r} is negative")
        if h <= 0:
            raise ValueError(f"{name} {path}: row {line_number}: h_m = {h!r}; a gap must be > 0")
        if width == 4 and values[3] <= 0:
            raise ValueError(f"{name} {path}: row {line_number}: sigma_m = {values[3]!r}; must be > 0")
        rows.append(values)
        lines.append(line_number)
    if len(rows) < 2:
        raise ValueError(
            f"{name} {path}: {len(rows)} sample(s); a fit needs at least 2 (and more than it fits)"
        )
    table = np.array(rows, dtype=np.float64)
    try:
        return film_data(
            table[:, 0],
            table[:, 1],
            table[:, 2],
            table[:, 3] if width == 4 else None,
            restitution=restitution,
        )
    except ValueError as exc:
        raise ValueError(f"{name} {path}: {exc}") from None


def _numbers(cells):
    try:
        return [float(cell) for cell in cells]
    except ValueError:
        return None


def fit_record(result: FitResult, **extra) -> dict:
    """fit.json's record: ``estimate`` and ``stderr`` first, then the covariance, correlations,
    residuals, the fitted scene in SI (``scene``: its settings, which ``scene_from_settings`` reads
    back), the model's validity, the cost, the settings and the versions.

    Args:
        result: the fit.
        **extra (object): further entries.

    Returns:
        The JSON-ready dict.
    """
    record = result.as_dict()
    record["scene"] = scene_to_settings(result.scene)
    record["settings"] = config_to_dict(result.grid, result.config)
    record["versions"] = versions()
    record.update(extra)
    return _jsonable(record)


def fit_figure(result: FitResult) -> Figure:
    """fit.png: the data against the fitted model at each frame (left: h(r), one colour a frame),
    and the residuals h_data - h_model (right), in um and mm.

    Args:
        result: the fit.

    Returns:
        The figure (Agg canvas, no pyplot).
    """
    fig = Figure(figsize=(11.0, 4.6))
    FigureCanvasAgg(fig)
    ax, ax_r = fig.subplots(1, 2, gridspec_kw=dict(width_ratios=(1.4, 1.0)))
    data = result.data
    times, index = data.times()
    colours = _colours(len(times))
    r_max = 1.15 * float(np.max(data.r)) if np.max(data.r) > 0 else float(result.radii[-1])
    inside = result.radii <= max(r_max, float(result.radii[0]))
    for k, t in enumerate(times):
        mask = index == k
        label = f"t_model = {1e3 * result.model_times[k]:.3g} ms"
        ax.plot(1e3 * data.r[mask], 1e6 * data.h[mask], "o", ms=3.5, color=colours[k], label=label)
        ax.plot(1e3 * result.radii[inside], 1e6 * result.profiles[k][inside], "-", lw=1.2, color=colours[k])
        ax_r.plot(
            1e3 * data.r[mask],
            1e6 * (data.h[mask] - result.h_model[mask]),
            "o-",
            ms=3,
            lw=0.6,
            color=colours[k],
        )
    ax.set_xlabel("r [mm]")
    ax.set_ylabel("h [um]")
    ax.set_title("data (points) and the fitted model (lines)")
    ax.legend(fontsize=7, loc="best")
    ax_r.axhline(0.0, color="k", lw=0.6)
    if data.sigma is not None:
        ax_r.fill_between(
            1e3 * np.sort(data.r),
            -2e6 * np.median(data.sigma),
            2e6 * np.median(data.sigma),
            color="0.85",
            label="2 sigma (median)",
        )
        ax_r.legend(fontsize=7)
    ax_r.set_xlabel("r [mm]")
    ax_r.set_ylabel("h_data - h_model [um]")
    ax_r.set_title(f"residuals (RMS {1e6 * result.residual_rms:.3g} um)")
    text = ", ".join(
        f"{name} = {_short(result.estimate[name])} +- {_short(result.stderr[name])}"
        for name in result.parameters
    )
    fig.suptitle(text, fontsize=9)
    fig.tight_layout()
    return fig


def _short(value: float) -> str:
    return f"{value:.4g}"


def _colours(count: int):
    from matplotlib import colormaps

    cmap = colormaps["viridis"]
    return [cmap(0.9 * k / max(count - 1, 1)) for k in range(count)]


def write_fit(result: FitResult, out_dir, **extra) -> tuple[Path, Path]:
    """``out_dir``/fit.json (``fit_record``) and ``out_dir``/fit.png (``fit_figure``).

    Args:
        result: the fit.
        out_dir (str | os.PathLike): the folder (created if missing).
        **extra (object): further entries of fit.json.

    Returns:
        The two paths.
    """
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    json_path = out_dir / "fit.json"
    json_path.write_text(json.dumps(fit_record(result, **extra), indent=2, allow_nan=False) + "\n")
    png_path = save_figure(fit_figure(result), out_dir / "fit.png")
    return json_path, png_path
