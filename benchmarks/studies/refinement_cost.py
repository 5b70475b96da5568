"""What the automatic grid refinement costs: the grids ``ehl_jax.simulate_refined`` runs and their wall times.

For each scene the refinement's record (``Refinement``: cells, neck cells, status and wall time of
each grid, the compilation of each new grid included) beside the first grid's run alone: the extra
runs and the extra wall time an under-resolved start costs, and none for a resolved one. Default
tolerances, max_cells 1600, accuracy 0.01.

    python benchmarks/studies/refinement_cost.py [--quick]

Writes refinement_cost.json under --out.
"""

from __future__ import annotations

import json  # noqa: E402
import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: the shared harness
from _harness import benchmark_parser, finite_or_none, machine_info, pin_one_core, run  # noqa: E402

import ehl_jax  # noqa: E402

# (n, St, starting cells): an under-resolved contact at high St, a dimensionless n = 2 St = 1e5 run,
# and a resolved run (cost: no extra run)
FULL = dict(scenes=((2.0, 1e7, 200), (2.0, 1e5, 200), (2.0, 1e3, 200)))
QUICK = dict(scenes=((2.0, 1e3, 32), (2.0, 1e2, 32)))


def measure(scenes) -> list[dict]:
    rows = []
    for n, st, cells in scenes:
        result, refinement = ehl_jax.simulate_refined(n, st, grid=ehl_jax.GridConfig(n_cells=cells))
        trials = [trial.as_dict() for trial in refinement.trials]
        for trial in trials:
            trial["bubble_volume"] = finite_or_none(trial["bubble_volume"])
        first, total = trials[0]["wall_s"], sum(trial["wall_s"] for trial in trials)
        row = dict(
            n=n,
            St=st,
            start_cells=cells,
            cells=list(refinement.cells),
            runs=len(trials),
            extra_runs=len(trials) - 1,
            status=result.status,
            ok=result.ok,
            resolved=refinement.resolved,
            message=refinement.message,
            first_wall_s=first,
            total_wall_s=total,
            extra_wall_s=total - first,
            trials=trials,
        )
        print(
            f"  n={n:g} St={st:g} from {cells} cells: {' -> '.join(map(str, refinement.cells))}, "
            f"{result.status}, {total:.1f} s in all ({first:.1f} s the first grid)",
            flush=True,
        )
        rows.append(row)
    return rows


def main(argv=None) -> int:
    args = benchmark_parser(__doc__.splitlines()[0], "n = 2, St = 1000 and 100 from 32 cells").parse_args(
        argv
    )
    pinned = pin_one_core()
    preset = QUICK if args.quick else FULL
    rows = measure(**preset)
    suffix = "_quick" if args.quick else ""
    args.out.mkdir(parents=True, exist_ok=True)
    data = dict(
        description=__doc__.splitlines()[0],
        preset=preset,
        rows=rows,
        machine={**machine_info(), "pinned_core": pinned},
    )
    path = args.out / f"refinement_cost{suffix}.json"
    path.write_text(json.dumps(data, indent=1) + "\n")
    print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    run(main)
