"""The bounce's suction peak: sampled at the steps, located between them, and its grid convergence.

``min_pressure`` of the bounce is located on each cell's cubic Hermite interpolant of p = G^-1 u
between the accepted steps where the step brackets a turn (docs/model.md#bounce); before, it was
the lowest pressure at the accepted steps. Per exponent n (default 2), St (100 and 1000) and grid:

1. the step-sampled minimum (the old value), the located one (the new) and a reference: dense
   re-solves (rtol = atol = 1e-12, 401 saved times) of the four steps around the sampled minimum
   and the three around the located one's, each from its accepted start state;
2. where the peak sits (radius, time, cell and its width) against the rim radius and the
   contact's end;
3. the peak's convergence with N = 200, 300, 400 on the default grid and on grids with the axis
   part of ``GridConfig`` (``axis_fraction``, ``axis_width``; ``ehl_jax.bounce_grid`` is the
   first, "axis 0.2"), which puts cells on the axis, with e, the contact time and the energy error;
4. the located minimum over rtol = atol at 64 cells (St = 100);
5. the energy error of a cavitated rebound (St = 100, p_c = -1, 200 cells) over rtol = atol.

    python benchmarks/studies/suction_minimum.py --quick    # 64 cells, St = 100, one grid
    python benchmarks/studies/suction_minimum.py            # the tables (tens of minutes)
    python benchmarks/studies/suction_minimum.py --only suction --n 3 4 --name suction_minimum_tips

Writes suction_minimum.json (quick: suction_minimum_quick.json; --name) and its .png under --out.
"""

from __future__ import annotations

import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: the shared harness
import diffrax as dfx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import numpy as np  # noqa: E402
from _harness import benchmark_parser, machine_info, pin_one_core, run, write_json  # noqa: E402

import ehl_jax  # noqa: E402
from ehl_jax import GridConfig, SolverConfig  # noqa: E402
from ehl_jax._bounce import BounceStop, _hermite_minimum, solve_bounce  # noqa: E402
from ehl_jax._model.discretise import discretise, dry_rim_radius  # noqa: E402
from ehl_jax._model.dynamics import vector_field  # noqa: E402
from ehl_jax._operators.films import CavitatingFilm  # noqa: E402
from ehl_jax._results import _bounce_observables_compiled  # noqa: E402
from ehl_jax._simulate import _as_arrays, _forcing  # noqa: E402

N_EXP = 2.0
GRIDS = {
    "default": {},
    "axis 0.2": dict(axis_fraction=0.2, axis_width=2e-3),
    "axis 0.2, core 0.02": dict(axis_fraction=0.2, axis_width=0.02),
}
FULL = dict(
    n=(N_EXP,),
    stokes=(100.0, 1000.0),
    cells=(200, 300, 400),
    grids=tuple(GRIDS),
    tolerance=dict(cells=64, stokes=100.0, tols=(1e-6, 1e-8, 1e-9)),
    energy=dict(cells=200, cavitation=-1.0, tols=(1e-6, 1e-7, 1e-8)),
)
QUICK = dict(
    n=(N_EXP,),
    stokes=(100.0,),
    cells=(64,),
    grids=("default",),
    tolerance=dict(cells=64, stokes=100.0, tols=()),
    energy=dict(cells=48, cavitation=-1.0, tols=(1e-6,)),
)


def bounce_rows(stokes, grid, config, film=None, n=N_EXP):
    """(trajectory, forcing, model, step times, step states) of one bounce, its start prepended."""
    model = discretise(grid, ehl_jax.PowerLaw(n), stokes)
    forcing = _forcing(model, _as_arrays(ehl_jax.PowerLaw(n)), np.asarray(stokes), None, _as_arrays(film))
    trajectory = solve_bounce(forcing, model, config, BounceStop())
    times = np.asarray(trajectory.step_times)
    valid = np.isfinite(times)
    times = np.concatenate([[float(trajectory.approach.t_end)], times[valid]])
    states = np.concatenate(
        [np.asarray(trajectory.approach.end_state)[None], np.asarray(trajectory.step_states)[valid]]
    )
    return trajectory, forcing, model, times, states


def located_where(times, states, forcing, model):
    """(step, cell) of the located minimum: each step's cubic (the first and the last step's
    quadratic) as ``ehl_jax._bounce._min_pressure`` builds it, in NumPy, to re-solve that step."""
    size = model.grid.size
    ginv = np.asarray(model.kernel.inverse)
    rates = np.asarray(jax.vmap(lambda y: vector_field(0.0, y, (forcing, model)))(jnp.asarray(states)))
    p, p_dot = states[:, :size] @ ginv.T, rates[:, :size] @ ginv.T
    dt = np.diff(times)[:, None]
    p0, p1, m0, m1 = p[:-1], p[1:], dt * p_dot[:-1], dt * p_dot[1:]
    m0[0] = 2 * (p1[0] - p0[0]) - m1[0]
    m1[-1] = 2 * (p1[-1] - p0[-1]) - m0[-1]
    row_minimum = np.pad((p[1:-1] <= p[:-2]) & (p[1:-1] <= p[2:]), ((1, 1), (0, 0)))
    turning = (m0 < 0) & (m1 > 0) & (row_minimum[:-1] | row_minimum[1:])
    inner = np.asarray(_hermite_minimum(*(jnp.asarray(c) for c in (p0, p1, m0, m1))))
    lowest = np.where(turning, inner, np.minimum(p0, p1))
    step, cell = np.unravel_index(np.argmin(lowest), lowest.shape)
    return int(step), int(cell)


def suction(stokes, cells, grid_name, n=N_EXP, tol=None):
    grid = GridConfig(n_cells=cells, **GRIDS[grid_name])
    config = SolverConfig() if tol is None else SolverConfig(rtol=tol, atol=tol)
    started = time.perf_counter()
    trajectory, forcing, model, times, states = bounce_rows(stokes, grid, config, n=n)
    observed = _bounce_observables_compiled(trajectory, forcing, model)
    wall = time.perf_counter() - started
    ginv = np.asarray(model.kernel.inverse)
    p = states[:, :cells] @ ginv.T
    k = int(np.argmin(p.min(axis=1)))
    located_step, located_cell = located_where(times, states, forcing, model)
    # the four steps around the sampled minimum and the three around the located one's step
    window = set(range(max(k - 2, 0), min(k + 2, len(times) - 1)))
    window |= set(range(max(located_step - 1, 0), min(located_step + 2, len(times) - 1)))
    best = None
    for i in sorted(window):
        ts = np.linspace(times[i], times[i + 1], 401)
        sol = dfx.diffeqsolve(
            dfx.ODETerm(vector_field),
            config.solver,
            times[i],
            times[i + 1],
            (times[i + 1] - times[i]) / 20,
            states[i],
            args=(forcing, model),
            saveat=dfx.SaveAt(ts=ts),
            stepsize_controller=dfx.PIDController(rtol=1e-12, atol=1e-12),
            max_steps=100_000,
        )
        dense = np.asarray(sol.ys)[:, :cells] @ ginv.T
        j, cell = np.unravel_index(np.argmin(dense), dense.shape)
        if best is None or dense[j, cell] < best[0]:
            best = (float(dense[j, cell]), float(ts[j]), int(cell), float(times[i + 1] - times[i]))
    faces = np.asarray(model.grid.faces)
    reference, t_min, cell, dt = best
    row = dict(
        n=n,
        stokes=stokes,
        cells=cells,
        grid=grid_name,
        rtol=float(config.rtol),
        rim_radius=dry_rim_radius(n),
        status=int(trajectory.status),
        sampled=float(p.min()),
        located=float(observed.min_pressure),
        reference=reference,
        t_min=t_min,
        cell=cell,
        r_min=float(model.grid.centres[cell]),
        cell_width=float(faces[cell + 1] - faces[cell]),
        first_cell=float(faces[1]),
        step_dt=dt,
        located_step=located_step,
        located_cell=located_cell,
        located_r=float(model.grid.centres[located_cell]),
        reference_steps=sorted(window),
        t_contact_end=float(observed.t_contact_end),
        contact_time=float(observed.contact_time),
        restitution=float(observed.restitution),
        energy_error=float(observed.energy_error),
        steps=int(trajectory.steps_accepted),
        wall_s=wall,
    )
    print(
        f"n {n:g} St {stokes:g} N {cells} {grid_name:20s} rtol {row['rtol']:.0e}: "
        f"sampled {row['sampled']:.5f} located {row['located']:.5f} "
        f"reference {reference:.5f} at r {row['r_min']:.4f} (cell {cell}, width {row['cell_width']:.2e}) "
        f"t {t_min:.4f} (contact end {row['t_contact_end']:.4f}, rim {row['rim_radius']:.3f}); "
        f"e {row['restitution']:.7f} tc {row['contact_time']:.6f} E-err {row['energy_error']:.1e} "
        f"[{wall:.0f} s]",
        flush=True,
    )
    return row


def energy(preset):
    rows = []
    for tol in preset["tols"]:
        film = CavitatingFilm(cavitation_pressure=preset["cavitation"])
        config = SolverConfig(rtol=tol, atol=tol)
        grid = GridConfig(n_cells=preset["cells"])
        started = time.perf_counter()
        trajectory, forcing, model, _, _ = bounce_rows(100.0, grid, config, film)
        observed = _bounce_observables_compiled(trajectory, forcing, model)
        row = dict(
            tol=tol,
            cells=preset["cells"],
            cavitation=preset["cavitation"],
            status=int(trajectory.status),
            min_pressure=float(observed.min_pressure),
            restitution=float(observed.restitution),
            energy_error=float(observed.energy_error),
            steps=int(trajectory.steps_accepted),
            wall_s=time.perf_counter() - started,
        )
        rows.append(row)
        print(
            f"cavitating p_c {preset['cavitation']:g}, rtol {tol:.0e}: "
            f"energy error {row['energy_error']:.2e}, "
            f"min p {row['min_pressure']:.5f}, e {row['restitution']:.6f}, steps {row['steps']}",
            flush=True,
        )
    return rows


def plot(payload: dict, path: Path) -> None:
    import matplotlib.pyplot as plt

    fig, (left, right) = plt.subplots(1, 2, figsize=(11, 4))
    for stokes, color in zip(payload["stokes"], ("C0", "C1")):
        for grid, style in zip(payload["grids"], ("o-", "s--", "^:")):
            rows = [
                r
                for r in payload["suction"]
                if r["stokes"] == stokes and r["grid"] == grid and r.get("n", N_EXP) == N_EXP
            ]
            if rows:
                left.plot(
                    [r["cells"] for r in rows],
                    [r["located"] for r in rows],
                    style,
                    color=color,
                    label=f"St {stokes:g}, {grid}",
                )
        rows = [
            r
            for r in payload["suction"]
            if r["stokes"] == stokes and r["grid"] == "default" and r.get("n", N_EXP) == N_EXP
        ]
        left.plot(
            [r["cells"] for r in rows],
            [r["sampled"] for r in rows],
            "x",
            color=color,
            label=f"St {stokes:g}, sampled",
        )
    left.set(xlabel="cells N", ylabel="min pressure [P]", title="suction peak: located (lines), sampled (x)")
    left.legend(fontsize=6)
    rows = payload["energy"]
    if not rows:
        right.set_visible(False)
        fig.tight_layout()
        fig.savefig(path, dpi=130)
        plt.close(fig)
        return
    right.loglog([r["tol"] for r in rows], [r["energy_error"] for r in rows], "o-")
    right.axhline(1e-4, color="0.6", lw=0.8, ls="--")
    right.set(xlabel="rtol = atol", ylabel="energy error", title="cavitated rebound, St = 100")
    fig.tight_layout()
    fig.savefig(path, dpi=130)
    plt.close(fig)


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__.splitlines()[0], "64 cells, St = 100, one grid")
    parser.add_argument("--replot", action="store_true", help="redraw the PNG from the JSON in --out")
    parser.add_argument(
        "--only",
        nargs="+",
        choices=("suction", "tolerance", "energy"),
        default=("suction", "tolerance", "energy"),
        help="these parts only",
    )
    parser.add_argument("--grids", nargs="+", choices=tuple(GRIDS), default=None, help="these grids only")
    parser.add_argument("--n", nargs="+", type=float, default=None, help="these exponents (default 2)")
    parser.add_argument("--stokes", nargs="+", type=float, default=None, help="these St")
    parser.add_argument("--cells", nargs="+", type=int, default=None, help="these N")
    parser.add_argument("--name", default=None, help="the JSON's name (default suction_minimum[_quick])")
    args = parser.parse_args(argv)
    name = args.name or ("suction_minimum_quick" if args.quick else "suction_minimum")
    name += ".json"
    if args.replot:
        import json

        plot(json.loads((args.out / name).read_text()), args.out / name.replace(".json", ".png"))
        return 0
    preset = dict(QUICK if args.quick else FULL)
    for key in ("grids", "n", "stokes", "cells"):
        if getattr(args, key):
            preset[key] = tuple(getattr(args, key))
    core = pin_one_core()
    info = machine_info()
    started = time.perf_counter()
    rows = []
    if "suction" in args.only:
        for n in preset["n"]:
            for stokes in preset["stokes"]:
                for grid in preset["grids"]:
                    for cells in preset["cells"]:
                        rows.append(suction(stokes, cells, grid, n=n))
    tolerance = preset["tolerance"]
    tolerance_rows = []
    if "tolerance" in args.only:
        for tol in tolerance["tols"]:
            tolerance_rows.append(suction(tolerance["stokes"], tolerance["cells"], "default", tol=tol))
    energy_rows = energy(preset["energy"]) if "energy" in args.only else []
    payload = {
        "benchmark": "suction_minimum",
        "preset": "quick" if args.quick else "full",
        "n": list(preset["n"]),
        "stokes": list(preset["stokes"]),
        "cells": list(preset["cells"]),
        "grids": list(preset["grids"]),
        "grid_options": {g: GRIDS[g] for g in preset["grids"]},
        "suction": rows,
        "tolerance": tolerance_rows,
        "energy": energy_rows,
        "machine": info,
        "pinned_core": core,
        "wall_s": time.perf_counter() - started,
        "notes": [
            "sampled: the lowest cell pressure at the accepted steps (the old min_pressure); located: the "
            "new min_pressure; reference: dense re-solves (rtol = atol = 1e-12) of the four steps around "
            "the sampled minimum and the three around the located one's step (reference_steps) from "
            "their accepted start states, 401 saved times each",
            "Rodas4 at rtol = atol = 1e-6 (the default) for the suction rows",
        ],
    }
    write_json(args.out / name, payload)
    plot(payload, args.out / name.replace(".json", ".png"))
    return 0


if __name__ == "__main__":
    run(main)
