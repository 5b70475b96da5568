"""How the whole bounce ends over n x St x cells x tolerance: the status map of ``until="separation"``.

Every cell is one ``ehl_jax.simulate_dimensionless(n, St, until="separation")`` run at
``GridConfig(n_cells=N)`` (clustered) and rtol = atol = tol, Rodas4 (the default solver). A
cell should end ``separated`` or ``captured`` (docs/bounce.md#outcomes); anything else (a
step-size collapse is ``failed``) is a numerical failure to explain. Records per cell: the
status and its message, e, the accepted and rejected steps of the approach and of the bounce, the
energy error and the wall time (compilation included for the first cell of each cell count).
Writes bounce_status_map.json (quick: bounce_status_map_quick.json) and bounce_status_map.png (a
status colour per cell, e written in it); the JSON is rewritten after every cell, and
``--resume`` keeps the cells of an earlier JSON with the same label, so a subset can run first
and the rest later.

    python benchmarks/studies/bounce_status_map.py [--n 1.5 3 4 8] [--stokes 10 300 3000 1e4]
        [--cells 100 400] [--tol 1e-6 1e-8] [--label NAME] [--resume] [--quick]
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: the shared harness
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _harness import benchmark_parser, finite_or_none, machine_info, pin_one_core, run  # noqa: E402
from matplotlib.colors import ListedColormap  # noqa: E402
from matplotlib.patches import Patch  # noqa: E402

import ehl_jax  # noqa: E402

EXPONENTS = (1.5, 3.0, 4.0, 8.0)
STOKES = (10.0, 300.0, 3000.0, 1e4)
CELLS = (100, 400)
TOLERANCES = (1e-6, 1e-8)
# the quick preset: one cheap cell that separates (n = 3, St = 300) and one captured (n = 1.5, St = 10)
QUICK = dict(n=(1.5, 3.0), stokes=(10.0, 300.0), cells=(48,), tol=(1e-6,))

# the status colours of the map: the bounce's successes green / blue / grey, the failures warm
COLOURS = {
    "separated": "#4daf4a",
    "captured": "#377eb8",
    "stopped": "#999999",
    "contact": "#ff7f00",
    "failed": "#e41a1c",
    "max_steps": "#984ea3",
    "max_time": "#a65628",
    "negative_gap": "#f781bf",
    "non_finite": "#000000",
    "not run": "#ffffff",
}


def _key(row) -> tuple:
    return (row["n"], row["St"], row["cells"], row["tol"])


def one_cell(n: float, stokes: float, cells: int, tol: float) -> dict:
    """The bounce of one cell and its record."""
    grid = ehl_jax.GridConfig(n_cells=cells)
    config = ehl_jax.SolverConfig(rtol=tol, atol=tol)
    start = time.perf_counter()
    result = ehl_jax.simulate_dimensionless(n, stokes, grid=grid, config=config, until="separation")
    wall_s = time.perf_counter() - start
    bounce = result.bounce
    return {
        "n": n,
        "St": stokes,
        "cells": cells,
        "tol": tol,
        "status": bounce.status,
        "message": bounce.message,
        "approach_status": result.status,
        "restitution": finite_or_none(bounce.restitution),
        "energy_error": finite_or_none(bounce.energy_error),
        "t_end": finite_or_none(bounce.t_end),
        "approach_steps": int(result.steps_accepted),
        "approach_rejected": int(result.steps_rejected),
        "bounce_steps": int(bounce.steps_accepted),
        "bounce_rejected": int(bounce.steps_rejected),
        "wall_s": wall_s,
    }


def plot(rows, exponents, stokes, cells, tolerances, path: Path, label: str) -> None:
    """The status map: one panel per (cells, tol), n down, St across, a colour per status."""
    names = list(COLOURS)
    cmap = ListedColormap([COLOURS[name] for name in names])
    by_key = {_key(row): row for row in rows}
    fig, axes = plt.subplots(
        len(tolerances), len(cells), figsize=(3.4 * len(cells) + 1.6, 2.9 * len(tolerances)), squeeze=False
    )
    for i, tol in enumerate(tolerances):
        for j, n_cells in enumerate(cells):
            ax = axes[i][j]
            codes = np.zeros((len(exponents), len(stokes)))
            for a, n in enumerate(exponents):
                for b, st in enumerate(stokes):
                    row = by_key.get((n, st, n_cells, tol))
                    status = "not run" if row is None else row["status"]
                    codes[a, b] = names.index(status)
                    if row is not None:
                        e = row["restitution"]
                        text = "-" if e is None else f"{e:.4f}"
                        ax.text(b, a, text, ha="center", va="center", fontsize=7)
            ax.imshow(codes, cmap=cmap, vmin=-0.5, vmax=len(names) - 0.5, aspect="auto")
            ax.set_xticks(range(len(stokes)), [f"{s:g}" for s in stokes])
            ax.set_yticks(range(len(exponents)), [f"{n:g}" for n in exponents])
            ax.set(xlabel="St", ylabel="n", title=f"{n_cells} cells, rtol = atol = {tol:g}")
    seen = sorted({row["status"] for row in rows} | {"separated", "captured"}, key=names.index)
    fig.legend(
        handles=[Patch(facecolor=COLOURS[name], edgecolor="k", label=name) for name in seen],
        loc="center right",
        fontsize=8,
    )
    fig.suptitle(f"bounce status (e in the cell){'' if not label else ', ' + label}", fontsize=10)
    fig.tight_layout(rect=(0, 0, 1 - 1.4 / (3.4 * len(cells) + 1.6), 0.95))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__.splitlines()[0], "two 48-cell cells at rtol 1e-6 (a smoke run)")
    parser.add_argument("--n", type=float, nargs="+", default=None, help=f"exponents (default {EXPONENTS})")
    parser.add_argument("--stokes", type=float, nargs="+", default=None, help=f"St (default {STOKES})")
    parser.add_argument("--cells", type=int, nargs="+", default=None, help=f"cell counts (default {CELLS})")
    parser.add_argument(
        "--tol", type=float, nargs="+", default=None, help=f"rtol = atol (default {TOLERANCES})"
    )
    parser.add_argument("--label", default="", help="a name kept in the JSON and the figure's title")
    parser.add_argument(
        "--resume", action="store_true", help="keep the cells of an earlier JSON with this label"
    )
    args = parser.parse_args(argv)
    preset = QUICK if args.quick else dict(n=EXPONENTS, stokes=STOKES, cells=CELLS, tol=TOLERANCES)
    exponents = tuple(args.n or preset["n"])
    stokes = tuple(args.stokes or preset["stokes"])
    cells = tuple(args.cells or preset["cells"])
    tolerances = tuple(args.tol or preset["tol"])
    out = Path(args.out)
    stem = "bounce_status_map" + ("_quick" if args.quick else "") + (f"_{args.label}" if args.label else "")
    json_path, png_path = out / f"{stem}.json", out / f"{stem}.png"
    rows = []
    if args.resume and json_path.is_file():
        earlier = json.loads(json_path.read_text())
        if earlier.get("label", "") == args.label:
            rows = earlier["rows"]
    done = {_key(row) for row in rows}
    core = pin_one_core()
    machine = machine_info()
    started = time.perf_counter()
    for n_cells in cells:  # one compilation per cell count
        for tol in tolerances:
            for n in exponents:
                for st in stokes:
                    if (n, st, n_cells, tol) in done:
                        continue
                    row = one_cell(n, st, n_cells, tol)
                    rows.append(row)
                    print(
                        f"n = {n:g}, St = {st:g}, {n_cells} cells, tol {tol:g}: {row['status']}, "
                        f"e = {row['restitution']}, steps {row['approach_steps']}+{row['bounce_steps']} "
                        f"({row['approach_rejected']}+{row['bounce_rejected']} rejected), "
                        f"{row['wall_s']:.1f} s",
                        flush=True,
                    )
                    counts = {}
                    for r in rows:
                        counts[r["status"]] = counts.get(r["status"], 0) + 1
                    data = {
                        "label": args.label,
                        "preset": args.preset,
                        "exponents": exponents,
                        "stokes_numbers": stokes,
                        "cells": cells,
                        "tolerances": tolerances,
                        "core": core,
                        "status_counts": counts,
                        "rows": rows,
                        "wall_s": time.perf_counter() - started,
                        "machine": machine,
                    }
                    out.mkdir(parents=True, exist_ok=True)
                    json_path.write_text(json.dumps(data, indent=1))
    if not rows:
        print("nothing to run")
        return 0
    plot(rows, exponents, stokes, cells, tolerances, png_path, args.label)
    bad = [r for r in rows if r["status"] not in ("separated", "captured")]
    print(f"{len(rows)} cells, {len(bad)} not separated or captured; wrote {json_path}, {png_path.name}")
    return 0


if __name__ == "__main__":
    run(main)
