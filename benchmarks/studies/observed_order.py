"""Observed order of Rodas4 and Rodas5P on the EHL system: global error, local error and estimate.

On the clustered scene of ``tight_tolerance.py`` (n = 2.5, St = 300, the clustered grid of 200
cells) the state at T0 is taken from an adaptive Rodas5P run at rtol = atol = 1e-13 from the
impulsive start (p = u = 0, D = 1, V = -1, W = 0), and the interval [T0, T1] is integrated by
the Rosenbrock solvers of ``ehl_jax._solver.rosenbrock`` (analytic Jacobian, no step guard).
Two intervals: [0.5, 1.0], the approach while the film is still thick (D from 0.50 to 0.002),
and [2.0, 2.25], where the neck is thinnest before the rebound at t_end = 2.39 (the JSON keeps
D, V and the minimum gap at both ends). On each:

    global   fixed steps, m = 10 ... 640 of h = (T1 - T0) / m: the error at T1 of u (max-norm,
             relative to max |u|) and of D against the adaptive Rodas5P reference over
             [T0, T1] at 1e-13; observed order: the slope over the last three halvings of h
             whose errors lie above the reference's floor (below), and the order of each halving;
    local    one step of size h = (T1 - T0) / 2^j, j = 0 ... 8, from the T0 state: its local
             error |y1 - y(T0 + h)| (max-norm over the state), the embedded error estimate (the
             step's error output, U_s) and the error of the embedded solution y1 - U_s, against
             the reference over [T0, T0 + h]; orders are slopes of log error against log h
             on the small-h half (j = 4 ... 8, the points above the floor), beside the nominal
             ones (local error of order p + 1, estimate of order p: Rodas4 5 and 4, Rodas5P 6
             and 5).

The reference's own accuracy is measured beside it: the same runs at rtol = atol = 1e-12; the
spread of the two is the floor, and an error at or below it (or below 1e-13, rounding) is left
out of the fits. Two checks rule out the other suspects of a low observed order: the analytic
Jacobian against ``jax.jacfwd`` of the vector field at the T0 state (max relative difference),
and that the field has no explicit t-dependence (f(t, y) bit-for-bit equal at two t, and t not
read by any operation of the traced field, so the d_i h f_t terms of the stages are exactly zero).

    python benchmarks/studies/observed_order.py --quick    # 32 cells, m = 4 ... 16, 4 step sizes
    python benchmarks/studies/observed_order.py            # the scene above (minutes)

Writes observed_order.json (quick: observed_order_quick.json) and the PNG beside it under --out
(--replot redraws the PNG from the JSON).
"""

from __future__ import annotations

import math
import sys
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: the shared harness

import diffrax as dfx  # noqa: E402
import jax  # noqa: E402
import jax.numpy as jnp  # noqa: E402
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _harness import (  # noqa: E402
    benchmark_parser,
    load_average,
    machine_info,
    one_core,
    run,
    save_figure,
    timed,
    write_json,
)

import ehl_jax  # noqa: E402
from ehl_jax._model.dynamics import gap, join_state, split_state, vector_field  # noqa: E402
from ehl_jax._model.jacobian import EHLJacobian  # noqa: E402
from ehl_jax._solver.rosenbrock import Rodas4, Rodas5P  # noqa: E402

NOMINAL = {"rodas4": dict(order=4, local=5, estimate=4), "rodas5p": dict(order=5, local=6, estimate=5)}
FULL = dict(
    n=2.5,
    stokes=300.0,
    cells=200,
    reference_tol=1e-13,
    spread_tol=1e-12,
    intervals=((0.5, 1.0), (2.0, 2.25)),
    steps=(10, 20, 40, 80, 160, 320, 640),
    halvings=9,
)
QUICK = dict(
    n=2.5,
    stokes=300.0,
    cells=32,
    reference_tol=1e-10,
    spread_tol=1e-9,
    intervals=((0.5, 1.0),),
    steps=(4, 8, 16),
    halvings=4,
)
MAX_STEPS = 200_000
# errors at or below this are rounding: the fixed-step errors of u (relative) and D stop falling
# there (about 1e-14 at m = 320 and 640 on [2.0, 2.25], both solvers), so the fits leave them out
ROUNDING_FLOOR = 1e-13


def solvers() -> dict:
    """The solvers measured: Rodas4 and Rodas5P with the analytic Jacobian (no step guard: the
    fixed-step runs take every step)."""
    return {"rodas4": Rodas4(jacobian=EHLJacobian()), "rodas5p": Rodas5P(jacobian=EHLJacobian())}


def slope(hs, errors) -> float | None:
    """Least-squares slope of log(error) against log(h) over the positive finite errors."""
    pts = [(math.log(h), math.log(e)) for h, e in zip(hs, errors) if e is not None and 0 < e < math.inf]
    if len(pts) < 2:
        return None
    x, y = np.array(pts).T
    return float(np.polyfit(x, y, 1)[0])


def _finite(x) -> float | None:
    x = float(x)
    return x if math.isfinite(x) else None


class Scene:
    """The scene's model, forcing and start state, with the adaptive reference run."""

    def __init__(self, preset: dict):
        self.model = ehl_jax.discretise(
            ehl_jax.GridConfig(n_cells=preset["cells"]), preset["n"], preset["stokes"]
        )
        self.forcing = ehl_jax.power_law_forcing(self.model, preset["n"], preset["stokes"])
        self.args = (self.forcing, self.model)
        self.term = dfx.ODETerm(vector_field)
        self.y0 = join_state(
            jnp.zeros(self.model.grid.size), ehl_jax.SolverConfig().initial_position, -1.0, 0.0
        )
        self.reference_solver = Rodas5P(jacobian=EHLJacobian())

    def adaptive(self, t0, t1, y, tol):
        """The adaptive Rodas5P run from (t0, y) to t1 at rtol = atol = tol: (y(t1), accepted steps).
        t0, t1 and tol are passed as arrays, so one compilation serves every interval."""
        sol = dfx.diffeqsolve(
            self.term,
            self.reference_solver,
            jnp.asarray(t0, jnp.float64),
            jnp.asarray(t1, jnp.float64),
            jnp.asarray(1e-5, jnp.float64),
            y,
            self.args,
            stepsize_controller=dfx.PIDController(
                rtol=jnp.asarray(tol, jnp.float64), atol=jnp.asarray(tol, jnp.float64), pcoeff=0.3, icoeff=0.4
            ),
            max_steps=MAX_STEPS,
            saveat=dfx.SaveAt(t1=True),
            throw=False,
        )
        if sol.result != dfx.RESULTS.successful:
            raise RuntimeError(f"the reference run over [{t0}, {t1}] at tol {tol:g} did not finish")
        return sol.ys[-1], int(sol.stats["num_accepted_steps"])


def _u_error(y, reference) -> float:
    return float(jnp.max(jnp.abs(y[:-3] - reference[:-3])) / jnp.max(jnp.abs(reference[:-3])))


def checks(scene: Scene, y, t0: float) -> dict:
    """The analytic Jacobian against jax.jacfwd at (t0, y), and the field's t-dependence."""
    analytic = np.asarray(EHLJacobian()(t0, y, scene.args))
    forward = np.asarray(jax.jacfwd(lambda z: vector_field(t0, z, scene.args))(y))
    diff = np.abs(analytic - forward)
    scale = np.max(np.abs(forward))
    significant = np.abs(forward) > 1e-12 * scale
    f_a = np.asarray(vector_field(jnp.asarray(t0), y, scene.args))
    f_b = np.asarray(vector_field(jnp.asarray(t0 + 0.37), y, scene.args))
    jaxpr = jax.make_jaxpr(lambda t: vector_field(t, y, scene.args))(jnp.asarray(t0)).jaxpr
    t_var = jaxpr.invars[0]
    t_read = any(t_var in eqn.invars for eqn in jaxpr.eqns) or t_var in jaxpr.outvars
    _, f_t = jax.jvp(lambda t: vector_field(t, y, scene.args), (jnp.asarray(t0),), (jnp.ones(()),))
    return dict(
        jacobian_max_abs_difference=float(np.max(diff)),
        jacobian_max_abs_entry=float(scale),
        jacobian_max_relative_difference_normwise=float(np.max(diff) / scale),
        jacobian_max_relative_difference_entrywise=float(
            np.max(diff[significant] / np.abs(forward[significant]))
        ),
        field_equal_at_two_times_bitwise=bool(np.array_equal(f_a, f_b)),
        field_reads_t=bool(t_read),
        f_t_max_abs=float(jnp.max(jnp.abs(f_t))),
    )


def _resolved(error, floor) -> bool:
    return error is not None and error > max(floor, ROUNDING_FLOOR)


def fit_orders(global_rows: list, local_rows: list, reference: dict) -> dict:
    """The observed orders, from the errors above the reference's floor.

    Global: the slope over the last four fixed-step runs (three halvings of h) whose error is
    above the spread of the two references at T1 (u and D each) and ``ROUNDING_FLOOR``, and the
    order of every halving, log2(e(h) / e(h / 2)). Local: the slopes over the small-h half of
    the step sizes, of the points whose local error is above the spread of the two references
    at T0 + h and ``ROUNDING_FLOOR`` (the estimate is fitted on the same points);
    estimate_over_local_error: the ratio on them.
    """
    fits = {}
    for key, floor in (("u", reference["spread_u"]), ("D", reference["spread_D"])):
        errors = [r[f"{key}_error"] for r in global_rows]
        kept = [r for r in global_rows if _resolved(r[f"{key}_error"], floor)][-4:]
        fits[f"global_{key}_order_last_three_halvings"] = slope(
            [r["h"] for r in kept], [r[f"{key}_error"] for r in kept]
        )
        fits[f"global_{key}_fit_m"] = [r["m"] for r in kept]
        fits[f"global_{key}_order_per_halving"] = [
            _finite(math.log2(a / b)) if a and b else None for a, b in zip(errors, errors[1:])
        ]
    small = [
        r for r in local_rows[len(local_rows) // 2 :] if _resolved(r["local_error"], r["reference_spread"])
    ]
    small_h = [r["h"] for r in small]
    for key in ("local_error", "estimate", "embedded_error"):
        fits[f"{key}_order"] = slope(small_h, [r[key] for r in small])
    fits["estimate_over_local_error"] = [r["estimate"] / r["local_error"] for r in small]
    fits["local_fit_h"] = small_h
    return fits


def run_interval(scene: Scene, preset: dict, t0: float, t1: float) -> dict:
    """The global and local measurements of both solvers over [t0, t1]."""
    tol, spread_tol = preset["reference_tol"], preset["spread_tol"]
    (y_start, steps_start), wall = timed(lambda: scene.adaptive(0.0, t0, scene.y0, tol))
    print(f"[{t0}, {t1}]: start state from {steps_start} reference steps ({wall:.0f} s)", flush=True)
    y_end, steps_ref = scene.adaptive(t0, t1, y_start, tol)
    y_end_spread, _ = scene.adaptive(t0, t1, y_start, spread_tol)
    reference = dict(
        start_steps=steps_start,
        interval_steps=steps_ref,
        D_start=float(y_start[-3]),
        V_start=float(y_start[-2]),
        D_end=float(y_end[-3]),
        V_end=float(y_end[-2]),
        min_gap_start=float(jnp.min(gap(split_state(y_start), scene.forcing))),
        min_gap_end=float(jnp.min(gap(split_state(y_end), scene.forcing))),
        spread_u=_u_error(y_end_spread, y_end),
        spread_D=abs(float(y_end_spread[-3] - y_end[-3])),
    )
    print(
        f"  D {reference['D_start']:.5f} -> {reference['D_end']:.5f}, "
        f"min gap {reference['min_gap_start']:.5f} "
        f"-> {reference['min_gap_end']:.5f}",
        flush=True,
    )
    print(
        f"  reference: {steps_ref} steps; spread at tol {spread_tol:g}: u {reference['spread_u']:.2e}",
        flush=True,
    )
    hs = [(t1 - t0) / 2**j for j in range(preset["halvings"])]
    local_refs = []
    for h in hs:
        y_h, _ = scene.adaptive(t0, t0 + h, y_start, tol)
        y_h_spread, _ = scene.adaptive(t0, t0 + h, y_start, spread_tol)
        local_refs.append((y_h, float(jnp.max(jnp.abs(y_h_spread - y_h)))))
    check = checks(scene, y_start, t0)
    print(f"  checks: {check}", flush=True)

    out = dict(t0=t0, t1=t1, reference=reference, checks=check, solvers={})
    for name, solver in solvers().items():

        def one_step(y, t, h, solver=solver):
            state = solver.init(scene.term, t, t + h, y, scene.args)
            y1, err, _, _, _ = solver.step(scene.term, t, t + h, y, scene.args, state, False)
            return y1, err

        @jax.jit
        def fixed(y, h, m, one_step=one_step):
            return jax.lax.fori_loop(0, m, lambda i, y: one_step(y, t0 + i * h, h)[0], y)

        step = jax.jit(one_step)
        global_rows = []
        for m in preset["steps"]:
            h = (t1 - t0) / m
            y = fixed(y_start, jnp.asarray(h), m)
            row = dict(m=m, h=h, u_error=_finite(_u_error(y, y_end)), D_error=_finite(abs(y[-3] - y_end[-3])))
            global_rows.append(row)
            print(f"  {name} m = {m:4d}: u error {row['u_error']}, D error {row['D_error']}", flush=True)
        local_rows = []
        for h, (y_ref, spread) in zip(hs, local_refs):
            y1, err = step(y_start, jnp.asarray(t0), jnp.asarray(h))
            row = dict(
                h=h,
                local_error=_finite(jnp.max(jnp.abs(y1 - y_ref))),
                estimate=_finite(jnp.max(jnp.abs(err))),
                embedded_error=_finite(jnp.max(jnp.abs(y1 - err - y_ref))),
                reference_spread=spread,
            )
            local_rows.append(row)
            print(
                f"  {name} h = {h:.4e}: local {row['local_error']:.3e}, estimate {row['estimate']:.3e}, "
                f"embedded {row['embedded_error']:.3e} (reference spread {spread:.1e})",
                flush=True,
            )
        fits = fit_orders(global_rows, local_rows, reference)
        print(f"  {name} fits: {fits}", flush=True)
        out["solvers"][name] = dict(
            nominal=NOMINAL[name], global_rows=global_rows, local_rows=local_rows, fits=fits
        )
    return out


def plot(intervals: list, path: Path) -> None:
    fig, axes = plt.subplots(len(intervals), 2, figsize=(11, 4.2 * len(intervals)), squeeze=False)
    colours = {"rodas4": "C0", "rodas5p": "C2"}
    for (ax_g, ax_l), block in zip(axes, intervals):
        for name, colour in colours.items():
            res = block["solvers"][name]
            nominal = res["nominal"]
            g = [r for r in res["global_rows"] if r["u_error"]]
            if g:
                h = np.array([r["h"] for r in g])
                ax_g.loglog(h, [r["u_error"] for r in g], "o-", color=colour, label=f"{name}, u", ms=4)
                ax_g.loglog(
                    h, [r["D_error"] or np.nan for r in g], "s--", color=colour, label=f"{name}, D", ms=3
                )
                # the nominal slope through the smallest fitted step (above the floor)
                anchor = next(r for r in g if r["m"] == (res["fits"]["global_u_fit_m"] or [g[-1]["m"]])[-1])
                ax_g.loglog(
                    h,
                    anchor["u_error"] * (h / anchor["h"]) ** nominal["order"],
                    ":",
                    color=colour,
                    lw=1,
                    label=f"h^{nominal['order']}",
                )
            rows = res["local_rows"]
            h = np.array([r["h"] for r in rows])
            ax_l.loglog(
                h, [r["local_error"] or np.nan for r in rows], "o-", color=colour, label=f"{name} local", ms=4
            )
            ax_l.loglog(
                h,
                [r["estimate"] or np.nan for r in rows],
                "^--",
                color=colour,
                label=f"{name} estimate",
                ms=4,
            )
            fitted = res["fits"]["local_fit_h"]
            anchor = next(r for r in rows if r["h"] == (fitted[-1] if fitted else rows[-1]["h"]))
            for key, style in (("local", ":"), ("estimate", "-.")):
                ref = anchor["local_error" if key == "local" else "estimate"]
                if ref:
                    q = nominal[key]
                    ax_l.loglog(h, ref * (h / anchor["h"]) ** q, style, color=colour, lw=1, label=f"h^{q}")
        spread = [r["reference_spread"] for r in block["solvers"]["rodas4"]["local_rows"]]
        ax_l.loglog(h, spread, "x", color="grey", label="reference spread")
        title = f"[{block['t0']:g}, {block['t1']:g}]"
        ax_g.set(xlabel="fixed step h", ylabel="global error at T1", title=f"global error, {title}")
        ax_l.set(xlabel="step h from T0", ylabel="max-norm over the state", title=f"one step, {title}")
        ax_g.legend(fontsize=6, ncol=2)
        ax_l.legend(fontsize=6, ncol=2)
    fig.tight_layout()
    save_figure(fig, path)


def main(argv=None) -> int:
    parser = benchmark_parser(
        __doc__.splitlines()[0], "32 cells, m = 4, 8, 16, four step sizes, reference 1e-10"
    )
    parser.add_argument(
        "--replot", action="store_true", help="redraw the PNG from the JSON in --out; no runs"
    )
    args = parser.parse_args(argv)
    preset = QUICK if args.quick else FULL
    stem = "observed_order_quick" if args.quick else "observed_order"
    if args.replot:
        import json

        plot(json.loads((args.out / f"{stem}.json").read_text())["intervals"], args.out / f"{stem}.png")
        return 0
    with one_core() as core:
        info = machine_info()
        scene = Scene(preset)
        intervals, wall = timed(
            lambda: [run_interval(scene, preset, t0, t1) for t0, t1 in preset["intervals"]]
        )
    write_json(
        args.out / f"{stem}.json",
        {
            "benchmark": "observed_order",
            "preset": args.preset,
            "settings": {k: v for k, v in preset.items()},
            "intervals": intervals,
            "wall_s": wall,
            "machine": info,
            "pinned_core": core,
            "load_average_at_end": load_average(),
            "notes": [
                "global: u error max-norm relative to max |u| of the reference at T1; D error absolute",
                "local: max-norm over the whole state (u, D, V, W), absolute; estimate: max |U_s|; "
                "embedded: the error of y1 - U_s",
                "orders: least-squares slopes of log error against log h (global: the last four m, three "
                "halvings; local: the small-h half)",
                "reference_spread: the reference at spread_tol against reference_tol (its floor)",
            ],
        },
    )
    plot(intervals, args.out / f"{stem}.png")
    return 0


if __name__ == "__main__":
    run(main)
