"""``ehl-jax bounce``: one impact through rebound until the body leaves the film.

The parser (``add_bounce``: the flags of ``simulate``, plus ``--stop-time`` / ``--stop-gap``, a
fixed stop instead of the return to D(0), and ``--approach-grid``) and the command. A clustered
grid is ``ehl_jax.bounce_grid`` (the axis part on, for the suction peak) unless
``--approach-grid`` keeps simulate's. Writes DIR/result.json (the bounce's
numbers, the approach's under ``approach``), DIR/result.npz and DIR/summary.png (D, V and the
energies against time). Only the standard library is imported at the top: JAX comes in when the
command runs.
"""

from __future__ import annotations

import math

from . import _scene_args
from ._flags import (
    add_film_flags,
    add_numerics_flags,
    add_refine_flags,
    add_run_flags,
    add_scene_flags,
    write_flags,
)

__all__ = ["add_bounce", "cmd_bounce"]

_ROWS = (
    "restitution",
    "velocity_end",
    "peak_velocity",
    "t_peak",
    "contact_time",
    "min_pressure",
    "energy_approach",
    "energy_contact",
    "energy_tail",
    "energy_error",
    "t_end",
)


def _si_texts(bounce) -> dict:
    """For a physical run: the SI text of each bounce field that has one (``BounceSI``: the SI
    value with a prefix that fits it, the dimensionless one beside it); empty otherwise."""
    from ehl_jax._units import BOUNCE_SI, si_text

    si = bounce.si()
    if si is None:
        return {}
    values = si.as_dict()
    return {
        source: si_text(values[name], getattr(bounce, source), kind)
        for name, (source, kind) in BOUNCE_SI.items()
        if source is not None
    }


def _summary(result, wall_s: float) -> str:
    bounce = result.bounce
    si = _si_texts(bounce)
    rows = [("status", bounce.status), ("message", bounce.message)]
    fmt = _scene_args._fmt
    rows += [
        (name, si.get(name) or fmt(getattr(bounce, name), 3 if name == "energy_error" else 6))
        for name in _ROWS
    ]
    if si:
        rows.append(("approach speed", f"{bounce.si().approach_speed_m_per_s:.4g} m/s"))
    if bounce.min_pressure_physical is not None:
        rows.append(("min pressure [Pa]", _scene_args._fmt(bounce.min_pressure_physical, 4)))
    rows += [
        (
            "approach",
            f"{result.status}, bubble volume {_scene_args._fmt(result.bubble_volume)}"
            + (f" ({result.si().bubble_volume_m3:.4g} m^3)" if result.scales is not None else ""),
        ),
        (
            "steps",
            f"{result.steps_accepted} + {bounce.steps_accepted} accepted, "
            f"{result.steps_rejected} + {bounce.steps_rejected} rejected",
        ),
        ("wall time", f"{wall_s:.2f} s"),
    ]
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{width}}  {value}" for name, value in rows)


def _stops(args) -> dict:
    if args.stop_time is not None and args.stop_gap is not None:
        raise ValueError(
            f"--stop-time {args.stop_time:g} and --stop-gap {args.stop_gap:g}: give one stop, not both"
        )
    return dict(until="separation", stop_time=args.stop_time, stop_gap=args.stop_gap)


def _outer_film(args, scene, n, stokes, grid, config, stops, result, film=None, notes=None):
    """For n < 4/3 (and no body radius): rerun at 1.5 R_out and warn if e moves beyond --accuracy."""
    import dataclasses

    import ehl_jax

    if n >= 4.0 / 3.0 or (scene is not None and scene.body_radius is not None) or not result.bounce.ok:
        return None

    def rerun(r_out):
        wider = dataclasses.replace(grid, r_out=r_out)
        if scene is None:
            return ehl_jax.simulate_dimensionless(n, stokes, config=config, grid=wider, **stops)
        return ehl_jax.simulate(scene, config=config, grid=wider, film=film, **stops)

    print(
        f"n = {n:g} < 4/3: rerunning at 1.5 x R_out (the outer film's drag grows like R_out^(4 - 3n))",
        flush=True,
    )
    check = ehl_jax.outer_film_check(result, rerun, float(grid.r_out))
    change = check.get("restitution_change", float("nan"))
    if change != change:  # NaN: the wider run did not end well
        _scene_args.warn(
            f"the rerun at R_out = {check['r_out_larger']:g} L ended in {check['larger_status']}: "
            "the R_out effect on e is not bounded; give --body-radius",
            notes,
        )
    elif change > args.accuracy:
        _scene_args.warn(
            f"R_out {check['r_out']:g} -> {check['r_out_larger']:g} L moves e by {change:.3g} "
            f"> --accuracy {args.accuracy:g}: the body's size is physics here; give --body-radius",
            notes,
        )
    return check


def cmd_bounce(args) -> int:
    import dataclasses

    import ehl_jax
    from ehl_jax._units import printable
    from ehl_jax.io import atomic_dir, config_to_dict, plot_bounce, versions, write_bounce

    scene = _scene_args._scene(args)
    spec = _scene_args._film(args, scene, bounce=True)
    film, fluid, choice = _scene_args.film_parts(spec)
    solid = _scene_args.check_solid(args, scene)
    notes: list[str] = []  # result.json's "warnings": every 'warning:' line of the run
    args.grid = _scene_args.DEFAULT_GRID if args.grid is None else args.grid
    _scene_args.neck_atol(args, scene, spec, notes)
    grid, config = _scene_args._configs(args, notes=notes)
    refine = _scene_args.refine_options(args)
    stops = _stops(args)
    out = _scene_args._out(args)
    if not (math.isfinite(args.accuracy) and args.accuracy > 0):
        raise ValueError(f"--accuracy {args.accuracy!r}: must be a positive number (a change of e)")
    if scene is None:
        n = _scene_args._exponent(args)
        stokes = _scene_args.check_positive(
            "stokes", _scene_args.DEFAULT_STOKES if args.stokes is None else args.stokes
        )
        ehl_jax.bounce_stop(**stops, config=config)  # bad stops fail here, before any compute
    else:
        n = float(scene.n)
        stokes = float(ehl_jax.scales(scene).stokes)
    if grid.clustered and not args.approach_grid:  # the suction peak's axis part (ehl_jax.bounce_grid)
        grid = ehl_jax.bounce_grid(n, stokes, grid.n_cells)
    print(
        f"compiling and running the bounce n={n:g}, St={stokes:.6g}, N={grid.n_cells} "
        "(first run compiles, ~15-25 s)",
        flush=True,
    )
    result, wall_s, refinement = _scene_args._run_scene(
        scene, n, stokes, grid, config, film=film, notes=notes, refine=refine, **stops
    )
    if refinement is not None and refinement.refined:  # the grid and step limit of the last run
        grid = dataclasses.replace(grid, n_cells=refinement.cells[-1])
        if not refine["max_steps_given"]:
            steps = _scene_args.default_max_steps(grid.n_cells, float(config.rtol))
            config = dataclasses.replace(config, max_steps=steps)
    record = _scene_args.film_record(result, spec)
    print(printable(_summary(result, wall_s)))
    print(_scene_args.validity_lines(record, choice, solid, notes))
    check = _outer_film(args, scene, n, stokes, grid, config, stops, result, film, notes)
    extra = dict(
        wall_s=wall_s,
        config=config_to_dict(grid, config, scene),
        refinement=None if refinement is None else refinement.as_dict(),
        versions=versions(),
        stop=dict(
            kind="separation"
            if args.stop_time is None and args.stop_gap is None
            else "time"
            if args.stop_time is not None
            else "gap",
            stop_time=args.stop_time,
            stop_gap=args.stop_gap,
        ),
        film_model=record,
        warnings=notes,
    )
    if scene is not None:
        extra["validity"] = _scene_args.validity_record(scene, result, spec, solid)
    if check is not None:
        extra["outer_film_check"] = check
    with atomic_dir(out) as tmp:
        write_bounce(result, tmp, **extra)
        plot_bounce(result, tmp / "summary.png")
        write_flags(tmp, getattr(args, "flags", None))
    print(f"wrote {out / 'result.json'}, result.npz, summary.png")
    return 0 if result.ok and result.bounce.ok else 1


def add_bounce(sub) -> None:
    p = sub.add_parser(
        "bounce",
        help="one run through rebound to separation: the coefficient of restitution",
        description=(
            "Run one impact to rebound onset (the bubble is measured there), then on through the "
            "rebound until the body rises back through its starting gap D(0): status 'separated', "
            "e = V/V0 there; 'captured' (e = 0) if V falls back through 0 first. Writes "
            "DIR/result.json, DIR/result.npz and DIR/summary.png. Flags as for simulate."
        ),
    )
    add_scene_flags(p)
    add_film_flags(p)
    num = add_numerics_flags(
        p,
        accuracy=0.01,
        accuracy_help="the accuracy of e: for --fluid without --film, the film model is chosen to meet it "
        "(docs/model.md#film-choice); for n < 4/3 without --body-radius, warn when 1.5 x R_out "
        "moves e by more than this",
    )
    p.add_argument(
        "--approach-grid",
        action="store_true",
        help="the approach's clustered grid (simulate's), without the bounce's axis part "
        "(ehl_jax.bounce_grid: cells on the axis, where the suction peak sits after the contact)",
    )
    add_refine_flags(num)
    stop = p.add_argument_group("stop (instead of the return to D(0); give at most one)")
    stop.add_argument(
        "--stop-time",
        type=float,
        metavar="T",
        help="stop at time T from the start of the run (T units; seconds for a physical scene)",
    )
    stop.add_argument(
        "--stop-gap",
        type=float,
        metavar="D",
        help="stop when the tip position rises through D, above the start D(0) "
        "(H units; metres for a physical scene)",
    )
    add_run_flags(p, "bounce-out")
    p.set_defaults(func=cmd_bounce)
