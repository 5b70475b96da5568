"""The W-method ROS34PW2 that keeps its LU, against Rodas4: wall time, steps, LUs and error.

For n = 2 and n = 6 at St = 1000 on clustered grids of N = 100 and 200 cells, over rtol = atol
= 1e-4, 1e-5, 1e-6, it times (best of 3, after compilation, on one pinned core) the default
Rodas4 and ``ehl_jax.Ros34PW2`` (order 3, a W-method: its factors of I - h_f gamma J are
reused while |h / h_f - 1| <= 0.25, at most 8 steps) and the same tableau refactored every step
(max_reuse = 0, which separates the method from the reuse), a narrower reuse (band 0.1, at
most 3 steps) and the Jacobian-drift rule (J built every step, refactored when the stored matrix
is 2 % off I - h gamma J in the Frobenius norm), all with the analytic Jacobian and
the gap guard, and records the status, the accepted and rejected steps, the LU factorisations
(Rodas4: one per attempted step; the W-method: those of its accepted steps, counted in its
state, and at most that plus the rejected steps) and the bubble-volume error against a tight
reference on the same grid (Rodas5P at rtol = atol = 1e-9).

    python benchmarks/wmethod.py --quick     # N = 48, n = 2, one tolerance
    python benchmarks/wmethod.py             # the full table (minutes)

Writes wmethod.json (wmethod_quick.json with --quick) and a PNG beside it.
"""

from __future__ import annotations

import os

os.environ.setdefault("OPENBLAS_NUM_THREADS", "1")

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))
sys.path.insert(0, str(Path(__file__).resolve().parent))

import diffrax as dfx  # noqa: E402
import equinox as eqx  # noqa: E402
import jax  # noqa: E402
import matplotlib  # noqa: E402

matplotlib.use("Agg")
import matplotlib.pyplot as plt  # noqa: E402

import ehl_jax  # noqa: E402
from _machine import benchmark_parser, finite_or_none, machine_info, pin_one_core, timed, write_json  # noqa: E402
from ehl_jax._jacobian import EHLJacobian, GapGuard  # noqa: E402
from ehl_jax._rosenbrock import Rodas4, Rodas5P, Ros34PW2  # noqa: E402
from ehl_jax._solve import approach_event, integrate, start_state  # noqa: E402

STOKES = 1000.0
FULL = dict(cases=(2.0, 6.0), cells=(100, 200), tols=(1e-4, 1e-5, 1e-6), repeats=3)
QUICK = dict(cases=(2.0,), cells=(48,), tols=(1e-5,), repeats=1)
REFERENCE_TOL = 1e-9


def solvers() -> dict:
    guard = dict(jacobian=EHLJacobian(), step_guard=GapGuard())
    return {"rodas4": Rodas4(**guard), "ros34pw2": Ros34PW2(**guard),
            "ros34pw2_narrow": Ros34PW2(reuse_band=0.1, max_reuse=3, **guard),
            "ros34pw2_drift": Ros34PW2(drift=0.02, **guard), "ros34pw2_refactor": Ros34PW2(max_reuse=0, **guard)}


def run_once(n, model, config):
    forcing = ehl_jax.power_law_forcing(model, n, STOKES)
    return jax.block_until_ready(ehl_jax.solve(forcing, model, config))


@eqx.filter_jit
def _final_solver_state(forcing, model, config):
    sol = integrate(forcing, model, config, start_state(model, config), 0.0, config.t_max, approach_event(),
                    dfx.SaveAt(t1=True, solver_state=True))
    return sol.solver_state


def factorisations(n, model, config, run) -> tuple[int, int]:
    """(LUs on accepted steps, an upper bound on all LUs) of a run."""
    attempted = int(run.steps_accepted) + int(run.steps_rejected)
    if not isinstance(config.solver, Ros34PW2):
        return attempted, attempted
    state = _final_solver_state(ehl_jax.power_law_forcing(model, n, STOKES), model, config)
    accepted = int(state.factorisations)
    return accepted, accepted + int(run.steps_rejected)


def bench_case(n: float, cells: int, tols, repeats: int) -> list[dict]:
    model = ehl_jax.discretise(ehl_jax.GridConfig(n_cells=cells), n, STOKES)
    tight = ehl_jax.SolverConfig(solver=Rodas5P(jacobian=EHLJacobian(), step_guard=GapGuard()), rtol=REFERENCE_TOL,
                                 atol=REFERENCE_TOL, max_steps=32768)
    reference = ehl_jax.simulate_dimensionless(n, STOKES, model=model, config=tight)
    if not reference.ok:
        raise RuntimeError(f"reference run failed at n = {n}, N = {cells}: {reference.status}")
    rows = []
    for tol in tols:
        for name, solver in solvers().items():
            config = ehl_jax.SolverConfig(solver=solver, rtol=tol, atol=tol)
            _, first = timed(lambda: run_once(n, model, config))
            wall = min(timed(lambda: run_once(n, model, config))[1] for _ in range(repeats))
            traj = run_once(n, model, config)
            run = ehl_jax.simulate_dimensionless(n, STOKES, model=model, config=config)
            lus, lus_bound = factorisations(n, model, config, traj)
            error = abs(run.bubble_volume / reference.bubble_volume - 1.0) if run.ok else None
            rows.append(dict(n=n, cells=cells, solver=name, tol=tol, status=run.status, wall_s=wall, first_call_s=first,
                             steps_accepted=int(run.steps_accepted), steps_rejected=int(run.steps_rejected),
                             lus_accepted_steps=lus, lus_upper_bound=lus_bound,
                             bubble_volume=finite_or_none(run.bubble_volume), bubble_volume_error=finite_or_none(error),
                             reference_bubble_volume=float(reference.bubble_volume)))
            print(f"n = {n:g}, N = {cells}, tol {tol:.0e}, {name:18s}: {run.status:8s} {1e3 * wall:7.1f} ms, steps "
                  f"{run.steps_accepted}+{run.steps_rejected}, LUs {lus}..{lus_bound}, bubble volume error "
                  f"{'-' if error is None else f'{error:.2e}'}", flush=True)
    base = {r["tol"]: r["wall_s"] for r in rows if r["solver"] == "rodas4"}
    for r in rows:
        r["wall_ratio_to_rodas4"] = r["wall_s"] / base[r["tol"]]
    return rows


def plot(rows, path: Path):
    cases = sorted({(r["n"], r["cells"]) for r in rows})
    fig, axes = plt.subplots(1, len(cases), figsize=(4.2 * len(cases), 3.8), squeeze=False)
    styles = {"rodas4": "s-", "ros34pw2": "o-", "ros34pw2_narrow": "v-", "ros34pw2_drift": "D-", "ros34pw2_refactor": "^--"}
    for ax, (n, cells) in zip(axes[0], cases):
        for name, style in styles.items():
            sel = [r for r in rows if r["n"] == n and r["cells"] == cells and r["solver"] == name
                   and r["bubble_volume_error"] is not None]
            if sel:
                ax.loglog([r["wall_s"] for r in sel], [max(r["bubble_volume_error"], 1e-12) for r in sel], style, label=name)
                for r in sel:
                    ax.annotate(f"{r['tol']:.0e}", (r["wall_s"], max(r["bubble_volume_error"], 1e-12)), fontsize=6)
        ax.set(xlabel="wall time per solve [s]", ylabel="bubble volume error (relative)", title=f"n = {n:g}, N = {cells}")
        ax.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__.splitlines()[0], "N = 48, n = 2, one tolerance")
    args = parser.parse_args(argv)
    preset = QUICK if args.quick else FULL
    affinity = os.sched_getaffinity(0) if hasattr(os, "sched_getaffinity") else None
    pin_one_core()
    try:
        info = machine_info()
        rows = []
        for n in preset["cases"]:
            for cells in preset["cells"]:
                rows += bench_case(n, cells, preset["tols"], preset["repeats"])
    finally:
        if affinity:
            os.sched_setaffinity(0, affinity)  # restore (the test suite runs this in-process)
    stem = "wmethod_quick" if args.quick else "wmethod"
    write_json(args.out / f"{stem}.json", {"rows": rows, "machine": info, "preset": "quick" if args.quick else "full",
                                          "stokes": STOKES, "reference_tol": REFERENCE_TOL, "pinned_cpus": 1,
                                          "load_average_at_end": os.getloadavg()})
    plot(rows, args.out / f"{stem}.png")
    return 0


if __name__ == "__main__":
    sys.exit(main())
