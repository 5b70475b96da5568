"""The optimisation loop: optax (Adam by default, L-BFGS with backtracking as an option) on the
unconstrained design variables, with rejection of failing steps and a resumable run folder.

One iteration: the optimiser turns the gradient at the current iterate into an update; the
trial point theta + s * update (s = 1) is simulated with its gradient; if the run fails
(status other than rebound/contact, or a NaN), the step is rejected, logged, s is halved and
the trial repeated, at most ``max_retries`` times (then the run stops with "step_failed").
With L-BFGS a trial must also decrease J (Armijo, c = 1e-4), so halving is its line search.

Stopping: the gradient norm in the unconstrained variables (the projected gradient: the
sigmoid of n flattens it at the bounds) below ``gtol``; or |Delta J| < ``ftol`` on two
consecutive iterations; or ``steps`` iterations. J is scaled by its initial value
(objectives.py), so the tolerances and Adam's step size mean the same for every scene.

Run folder (``out``): it appears whole (``ehl_jax.io.atomic_dir``) once the initial point is
evaluated, and every file is then replaced through a temporary one after each iteration, so a
run that fails or is interrupted keeps its history up to there and ``resume`` continues it.
config.json (design, objective with its references, scene, optimiser,
numerics), history.json (the initial point and one entry per iteration: objective, params,
status, gradient, rejected trials, wall time), best.json, optimizer_state.npz, and at the end
convergence.png and profiles.png. ``resume(out, steps)`` continues a folder.
"""

from __future__ import annotations

import dataclasses
import json
import math
import time
import warnings
from collections.abc import Callable
from pathlib import Path

import diffrax
import jax
import jax.numpy as jnp
import numpy as np
import optax

import ehl_jax
from ehl_jax.io import config_from_settings, config_to_settings, grid_from_dict, grid_to_dict, scene_from_settings
from ehl_jax.io import atomic_dir, check_writable_dir, scene_to_settings, versions
from ehl_jax.io import jsonable as _jsonable

from .design import AbstractDesign, design_from_dict
from .objectives import Objective

__all__ = ["History", "run", "resume", "make_optimizer", "OPTIMIZER_NAMES", "numerics"]

OPTIMIZER_NAMES = ("adam", "lbfgs")
DEFAULT_LEARNING_RATE = {"adam": 0.1, "lbfgs": 0.5}
ARMIJO = 1e-4


@dataclasses.dataclass
class History:
    """The iterates (index 0: the initial design), why the run stopped, the best iterate."""

    iterates: list
    stop_reason: str
    best: dict
    wall_s: float
    out: Path | None = None

    @property
    def objectives(self) -> list[float]:
        return [it["objective"] for it in self.iterates]

    @property
    def params(self) -> list[dict]:
        return [it["params"] for it in self.iterates]

    @property
    def rejected(self) -> list[dict]:
        """Every rejected trial step, with the iteration it belongs to."""
        return [dict(r, iteration=it["iteration"]) for it in self.iterates for r in it.get("rejected", [])]


def make_optimizer(name: str, learning_rate: float | None = None) -> optax.GradientTransformation:
    if name not in OPTIMIZER_NAMES:
        raise ValueError(f"optimizer={name!r}: allowed are {', '.join(OPTIMIZER_NAMES)}")
    lr = DEFAULT_LEARNING_RATE[name] if learning_rate is None else learning_rate
    if not (math.isfinite(lr) and lr > 0):
        raise ValueError(f"learning_rate={lr!r}: must be > 0")
    if name == "adam":
        return optax.adam(lr)
    return optax.lbfgs(learning_rate=lr, linesearch=None)


def numerics(n_cells: int = 100, clustered: bool = True, rtol: float | None = None, atol: float | None = None):
    """(GridConfig, SolverConfig) of the loop; modest default grid (100 cells)."""
    if not isinstance(n_cells, int) or n_cells < 16:
        raise ValueError(f"n_cells={n_cells!r}: need an integer >= 16")
    tol = {k: v for k, v in (("rtol", rtol), ("atol", atol)) if v is not None}
    # forward mode: value and gradient in the few design parameters cost least (benchmarks/gradient.py)
    config = ehl_jax.SolverConfig(adjoint=diffrax.ForwardMode(), **tol)
    return ehl_jax.GridConfig(n_cells=n_cells, clustered=clustered), config


# --- helpers ---------------------------------------------------------------------------------
def _floats(tree: dict) -> dict:
    return {k: float(v) for k, v in tree.items()}


def _norm(tree: dict) -> float:
    return math.sqrt(sum(float(v) ** 2 for v in tree.values()))


def _dot(a: dict, b: dict) -> float:
    return sum(float(a[k]) * float(b[k]) for k in a)


def _axpy(theta: dict, scale: float, update: dict) -> dict:
    return {k: jnp.asarray(theta[k] + scale * update[k], jnp.float64) for k in theta}


def _write_json(path: Path, data) -> None:
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(_jsonable(data), indent=2))
    tmp.replace(path)


def _save_state(path: Path, state, iteration: int) -> None:
    """The optimiser state's leaves and the iteration they belong to, through a temporary file."""
    leaves = [np.asarray(x) for x in jax.tree_util.tree_leaves(state)]
    tmp = path.with_name(f".{path.name}.partial")
    with open(tmp, "wb") as file:
        np.savez(file, *leaves, iteration=np.asarray(iteration))
    tmp.replace(path)


def _load_state(path: Path, template, iteration: int | None = None):
    """The optimiser state saved at ``path`` in the structure of ``template`` (None if it does
    not fit, or if it was saved at another iteration than ``iteration``)."""
    if not path.exists():
        return None
    leaves, treedef = jax.tree_util.tree_flatten(template)
    with np.load(path) as data:
        saved = [data[f"arr_{i}"] for i in range(len([f for f in data.files if f.startswith("arr_")]))]
        at = int(data["iteration"]) if "iteration" in data.files else None
    if at is not None and iteration is not None and at != iteration:
        return None
    if len(saved) != len(leaves) or any(np.shape(a) != np.shape(b) for a, b in zip(saved, leaves)):
        return None
    return jax.tree_util.tree_unflatten(treedef, [jnp.asarray(a, dtype=jnp.asarray(b).dtype) for a, b in zip(saved, leaves)])


def _line(it: dict) -> str:
    p = it["params"]
    params = f"n={p['n']:.5g} k={p['k']:.4g} V0={p['approach_speed']:.4g}"
    if "n1" in p:
        params = f"n1={p['n1']:.5g} n2={p['n2']:.5g} s={p['s']:.4g} (n_ref={p['n']:.4g})"
    rej = f" rejected={len(it['rejected'])}" if it.get("rejected") else ""
    return (
        f"iter {it['iteration']:3d}  J={it['objective']:.6g}  |g|={it['gradient_norm']:.3g}  {params}  "
        f"status={it['status']}  step={it['step_scale']:g}{rej}  {it['wall_s']:.2f} s"
    )


def _record(iteration, theta, design, scene, ev, step_scale, rejected, wall_s, objective_raw_unit) -> dict:
    physical = _floats(design.to_physical(theta, scene))
    grad = _floats(design.chain(theta, scene, ev.gradient))
    return {
        "iteration": iteration,
        "objective": ev.value,
        "objective_physical": ev.value * objective_raw_unit if objective_raw_unit else None,
        "params": physical,
        "theta": _floats(theta),
        "gradient": grad,
        "gradient_norm": _norm(grad),
        "status": ev.status,
        "step_scale": step_scale,
        "rejected": rejected,
        "wall_s": wall_s,
    }


def _best(iterates: list) -> dict:
    ok = [it for it in iterates if it["status"] in ("rebound", "contact") and math.isfinite(it["objective"])]
    return min(ok, key=lambda it: it["objective"])


# --- the loop --------------------------------------------------------------------------------
def _loop(design, objective, scene, optimizer, opt_name, lr, *, steps, ftol, gtol, max_retries, grid, config,
          out, log, iterates, opt_state, started):
    scene_of = lambda th: design.scene(th, scene)  # noqa: E731
    wrt = design.wrt()
    unit = objective.bubble_ref if objective.w_area == 0 else None
    last = iterates[-1]
    theta = {k: jnp.asarray(v, jnp.float64) for k, v in last["theta"].items()}
    value, grad = last["objective"], {k: jnp.asarray(v, jnp.float64) for k, v in last["gradient"].items()}
    stop = "max_iterations"
    small_changes = 0
    if last["gradient_norm"] < gtol:
        stop = "converged: gradient norm below gtol"
        steps = 0
    first = last["iteration"] + 1
    for iteration in range(first, first + steps):
        t0 = time.perf_counter()
        # optax mixes Python floats with its int32 step count: standard promotion, whatever the caller set
        with jax.numpy_dtype_promotion("standard"):
            if opt_name == "lbfgs":
                updates, new_state = optimizer.update(grad, opt_state, theta, value=jnp.asarray(value), grad=grad)
            else:
                updates, new_state = optimizer.update(grad, opt_state, theta)
        slope = _dot(grad, updates)
        scale, rejected, accepted = 1.0, [], None
        for _attempt in range(max_retries + 1):
            trial = _axpy(theta, scale, updates)
            try:
                ev = objective.evaluate(scene_of(trial), wrt, grid=grid, config=config)
            except ValueError as exc:  # a design the simulator refuses (e.g. grid too small)
                from .objectives import Evaluation

                ev = Evaluation(float("nan"), {}, "refused", str(exc))
            reason = None
            if not ev.ok:
                reason = f"simulation {ev.status}" + (f": {ev.message}" if ev.message else "")
            elif opt_name == "lbfgs" and ev.value > value + ARMIJO * scale * slope:
                reason = "no sufficient decrease (Armijo)"
            if reason is None:
                accepted = (trial, ev)
                break
            params = _floats(design.to_physical(trial, scene))
            rejected.append({"step_scale": scale, "status": ev.status, "reason": reason, "objective": ev.value, "params": params})
            log(f"iter {iteration:3d}  rejected step (scale {scale:g}, n={params['n']:.5g}): {reason}; halving")
            scale *= 0.5
        if accepted is None:
            iterates.append({"iteration": iteration, "objective": float("nan"), "params": last["params"], "theta": last["theta"],
                             "gradient": last["gradient"], "gradient_norm": last["gradient_norm"], "status": "step_failed",
                             "step_scale": 0.0, "rejected": rejected, "wall_s": time.perf_counter() - t0})
            stop = f"step_failed: {max_retries + 1} trials failed"
            log(f"iter {iteration:3d}  stopping: every trial step failed")
            _persist(out, iterates, opt_state)
            break
        theta, ev = accepted
        opt_state = new_state
        grad_phys = {k: jnp.asarray(v, jnp.float64) for k, v in design.chain(theta, scene, ev.gradient).items()}
        record = _record(iteration, theta, design, scene, ev, scale, rejected, time.perf_counter() - t0, unit)
        iterates.append(record)
        log(_line(record))
        _persist(out, iterates, opt_state)
        change = abs(ev.value - value)
        value, grad = ev.value, grad_phys
        small_changes = small_changes + 1 if change < ftol else 0
        if record["gradient_norm"] < gtol:
            stop = "converged: gradient norm below gtol"
            break
        if small_changes >= 2:
            stop = "converged: objective change below ftol twice"
            break
    stop += design.at_bound(iterates[-1]["params"] if iterates[-1]["status"] != "step_failed" else last["params"])
    return History(iterates, stop, _best(iterates), time.perf_counter() - started, out)


def _persist(out, iterates, opt_state):
    """The run folder after an iteration, each file through a temporary one: the state and
    best.json first, history.json last (what ``resume`` reads as the run's progress; a state
    saved for another iteration is not reused)."""
    if out is None:
        return
    accepted = [it for it in iterates if it["status"] != "step_failed"] or iterates
    _save_state(out / "optimizer_state.npz", opt_state, accepted[-1]["iteration"])
    _write_json(out / "best.json", _best(iterates))
    _write_json(out / "history.json", iterates)


def _config_dict(design, objective, scene, opt_name, lr, grid, config, settings) -> dict:
    return {
        "design": design.to_dict(),
        "objective": objective.to_dict(),
        "scene": scene_to_settings(scene),
        "optimizer": {"name": opt_name, "learning_rate": lr},
        "numerics": {"grid": grid_to_dict(grid), "solver": config_to_settings(config)},
        "settings": settings,
        "versions": versions(),
    }


def run(
    design: AbstractDesign,
    objective: Objective,
    scene,
    optimizer: str = "adam",
    *,
    learning_rate: float | None = None,
    steps: int = 40,
    ftol: float = 1e-5,
    gtol: float = 1e-4,
    max_retries: int = 4,
    grid=None,
    config=None,
    out=None,
    plots: bool = True,
    log: Callable[[str], None] | None = print,
) -> History:
    """Minimise ``objective`` over ``design`` from the design of ``scene`` (its n, k, V0).

    optimizer: "adam" (default, learning rate 0.1 in the unconstrained variables) or "lbfgs"
    (optax.lbfgs direction, backtracking by halving). grid, config: ehl_jax GridConfig and
    SolverConfig (default: 100 clustered cells, default tolerances). out: a run folder (written
    as the run goes; must not hold a previous run: use ``resume``). Returns the History.
    """
    if not isinstance(steps, int) or steps < 0:
        raise ValueError(f"steps={steps!r}: must be an integer >= 0")
    if not isinstance(max_retries, int) or max_retries < 0:
        raise ValueError(f"max_retries={max_retries!r}: must be an integer >= 0")
    log = log or (lambda s: None)
    started = time.perf_counter()
    default_grid, default_config = numerics()
    grid, config = grid or default_grid, config or default_config
    opt = make_optimizer(optimizer, learning_rate)
    lr = DEFAULT_LEARNING_RATE[optimizer] if learning_rate is None else learning_rate
    if out is not None:
        out = check_writable_dir(out, "out")
        if (out / "history.json").exists():
            raise ValueError(f"out={str(out)!r}: holds a previous run; resume it or choose another folder")
    theta = design.initial(scene)
    scene = design.scene(theta, scene)  # k follows n under the normalisation
    if not objective.calibrated:
        objective = objective.calibrate(scene, design.wrt(), grid=grid, config=config)
    settings = {"ftol": ftol, "gtol": gtol, "max_retries": max_retries}
    t0 = time.perf_counter()
    ev = objective.evaluate(scene, design.wrt(), grid=grid, config=config)
    if not ev.ok:
        raise ValueError(f"initial design: the simulation ended in {ev.status!r} ({ev.message})")
    unit = objective.bubble_ref if objective.w_area == 0 else None
    iterates = [_record(0, theta, design, scene, ev, 0.0, [], time.perf_counter() - t0, unit)]
    log(_line(iterates[0]))
    opt_state = opt.init(theta)
    if out is not None:  # the folder appears whole, with the initial point: resumable from here on
        with atomic_dir(out, "out") as tmp:
            _write_json(tmp / "config.json", _config_dict(design, objective, scene, optimizer, lr, grid, config, settings))
            _persist(tmp, iterates, opt_state)
    history = _loop(design, objective, scene, opt, optimizer, lr, steps=steps, ftol=ftol, gtol=gtol, max_retries=max_retries,
                    grid=grid, config=config, out=out, log=log, iterates=iterates, opt_state=opt_state, started=started)
    _finish(history, design, scene, grid, config, plots, log)
    return history


def resume(out, steps: int = 10, *, plots: bool = True, log: Callable[[str], None] | None = print) -> History:
    """Continue the run in folder ``out`` for ``steps`` more iterations (same design,
    objective references, scene, optimiser and numerics; the optimiser state is restored
    from optimizer_state.npz, or re-initialised at the last iterate if it does not fit)."""
    if not isinstance(steps, int) or steps < 0:
        raise ValueError(f"steps={steps!r}: must be an integer >= 0")
    log = log or (lambda s: None)
    started = time.perf_counter()
    out = Path(out)
    try:
        cfg = json.loads((out / "config.json").read_text())
        iterates = json.loads((out / "history.json").read_text())
    except FileNotFoundError as exc:
        raise ValueError(f"resume {str(out)!r}: not a run folder ({exc.filename} missing)") from None
    iterates = [it for it in iterates if it["status"] != "step_failed"] or iterates
    for it in iterates:  # JSON null -> NaN
        it["objective"] = float("nan") if it["objective"] is None else it["objective"]
    design = design_from_dict(cfg["design"])
    objective = Objective.from_dict(cfg["objective"])
    scene = scene_from_settings(cfg["scene"])
    grid = grid_from_dict(cfg["numerics"]["grid"])
    config = config_from_settings(cfg["numerics"]["solver"])
    opt_name, lr = cfg["optimizer"]["name"], cfg["optimizer"]["learning_rate"]
    opt = make_optimizer(opt_name, lr)
    settings = cfg["settings"]
    theta = {k: jnp.asarray(v, jnp.float64) for k, v in iterates[-1]["theta"].items()}
    template = opt.init(theta)
    opt_state = _load_state(out / "optimizer_state.npz", template, iterates[-1]["iteration"])
    if opt_state is None:
        log("resume: optimiser state missing or not matching; re-initialised at the last iterate")
        opt_state = template
    log(f"resume {out}: {len(iterates) - 1} iterations so far, continuing for {steps}")
    history = _loop(design, objective, scene, opt, opt_name, lr, steps=steps, ftol=settings["ftol"], gtol=settings["gtol"],
                    max_retries=settings["max_retries"], grid=grid, config=config, out=out, log=log, iterates=iterates,
                    opt_state=opt_state, started=started)
    _finish(history, design, scene, grid, config, plots, log)
    return history


def _finish(history: History, design, scene, grid, config, plots: bool, log) -> None:
    log(f"stopped: {history.stop_reason}; best J={history.best['objective']:.6g} at iteration "
        f"{history.best['iteration']} (n={history.best['params']['n']:.5g}); {history.wall_s:.1f} s")
    if history.out is None:
        return
    _write_json(history.out / "summary.json", {"stop_reason": history.stop_reason, "wall_s": history.wall_s,
                                               "iterations": len(history.iterates) - 1, "best": history.best,
                                               "initial": history.iterates[0]})
    if not plots:
        return
    from .plotting import plot_convergence, plot_profiles

    plot_convergence(history, history.out / "convergence.png")
    runs = {}
    for label, it in (("initial", history.iterates[0]), ("optimised", history.best)):
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ehl_jax.QuasiStaticWarning)
            runs[label] = (it["params"], _simulate_design(design, it["params"], scene, grid, config))
    plot_profiles(runs, design, history.out / "profiles.png")


def _simulate_design(design, p: dict, scene, grid, config) -> ehl_jax.SimulationResult:
    return ehl_jax.simulate(design.physical_scene(p, scene), grid=grid, config=config)
