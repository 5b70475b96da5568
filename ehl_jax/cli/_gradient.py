"""``ehl-jax gradient``: an objective of the end state and its gradient; gradient.json."""

from __future__ import annotations

import time

from ehl_jax._names import (
    DIMENSIONLESS_FIELDS,
    PHI_LIMIT,
    SCENE_FIELDS,
)
from ehl_jax._names import OBJECTIVE_NAMES as OBJECTIVES

from ._flags import (
    ACCURACY_HELP,
    add_film_flags,
    add_numerics_flags,
    add_refine_flags,
    add_run_flags,
    add_scene_flags,
    write_flags,
)
from ._scene_args import (
    _NEEDED,
    DEFAULT_GRID,
    DEFAULT_STOKES,
    _configs,
    _exponent,
    _film,
    _fmt,
    _out,
    _resolve_accuracy,
    _run_scene,
    _scene,
    check_positive,
    check_solid,
    default_max_steps,
    neck_atol,
    refine_options,
    warn,
)

DEFAULT_GRADIENT_OUT = "runs/gradient"


DEFAULT_OBJECTIVE = "bubble_volume"


DEFAULT_OBJECTIVE_PHYSICAL = "bubble_volume_physical"


WRT_DIMENSIONLESS = ("n", "stokes")


WRT_PHYSICAL = ("n", "k", "approach_speed")


# the kind of scale of each objective (ehl_jax._units.UNITS): the SI value of a physical run's
# dimensionless objective is its value times that scale; the _physical ones are SI already
OBJECTIVE_KINDS = {
    "bubble_volume": "volume", "bubble_volume_exact": "volume", "bubble_volume_physical": "volume",
    "bubble_volume_physical_exact": "volume", "contact_area": "area", "contact_area_physical": "area",
    "contact_area_exact": "area", "contact_area_exact_physical": "area", "dimple_depth": "height",
    "h_min": "height", "t_end": "time", "u_center": "height", "p_peak": "pressure",
    "p_peak_exact": "pressure", "p_peak_physical": "pressure", "footprint_radius": "radius",
    "footprint_radius_physical": "radius", "tip_volume": "volume", "tip_volume_physical": "volume",
    "contact_time": "time", "peak_velocity": "velocity", "min_pressure": "pressure",
}  # fmt: skip


def _value_si(objective: str, value: float, scene) -> dict | None:
    """{"value": the objective in SI units, "unit": its unit} for a physical scene's objective
    that has a unit (restitution has none); None otherwise."""
    from ehl_jax._model.scales import scales
    from ehl_jax._units import UNITS, unit_scales

    kind = OBJECTIVE_KINDS.get(objective)
    if kind is None or scene is None:
        return None
    factor = 1.0 if "_physical" in objective else unit_scales(scales(scene))[kind]
    return {"value": float(value) * factor, "unit": UNITS[kind]}


# central differences (f(x + h) - f(x - h)) / 2h with h = 1e-4 |x| (ehl_jax.check_gradient)
FD_TIGHT_TOL = 1e-7  # looser solver tolerances: a note that the differences carry solver noise


def _add_gradient(sub) -> None:
    p = sub.add_parser(
        "gradient",
        help="an objective of the end state and its gradient",
        description=(
            "Run one impact to rebound onset, differentiating an objective of the end state, and "
            "write DIR/gradient.json. Dimensionless (--n, --stokes; default --stokes 1000): the "
            "gradient with respect to n and St. Physical (--n --k --V --mass --e-star --eta, SI "
            "units): with respect to n, k and V0. --check-fd compares each component with a "
            "central finite difference (two more runs per parameter)."
        ),
    )
    add_scene_flags(p)
    add_film_flags(p)
    grad = p.add_argument_group("gradient")
    grad.add_argument(
        "--objective",
        choices=tuple(OBJECTIVES),
        metavar="NAME",
        help=(
            f"objective, one of {', '.join(OBJECTIVES)} (default {DEFAULT_OBJECTIVE}; physical "
            f"scene: {DEFAULT_OBJECTIVE_PHYSICAL})"
        ),
    )
    grad.add_argument(
        "--wrt",
        metavar="NAMES",
        help=(
            f"comma-separated parameters (default {','.join(WRT_DIMENSIONLESS)}; physical scene "
            f"{','.join(WRT_PHYSICAL)}, there any of {','.join(SCENE_FIELDS)})"
        ),
    )
    grad.add_argument(
        "--mode",
        default="forward",
        choices=("forward", "reverse"),
        help="AD mode (default forward: cheaper for a few parameters)",
    )
    grad.add_argument(
        "--check-fd",
        action="store_true",
        help=("also central finite differences, step h = 1e-4 |x| (ehl_jax.check_gradient)"),
    )
    add_refine_flags(add_numerics_flags(p, accuracy=None, accuracy_help=ACCURACY_HELP))
    add_run_flags(p, DEFAULT_GRADIENT_OUT)
    p.set_defaults(func=_cmd_gradient)


def _wrt(args, physical: bool) -> tuple[str, ...]:
    allowed = SCENE_FIELDS if physical else DIMENSIONLESS_FIELDS
    if args.wrt is None:
        return WRT_PHYSICAL if physical else WRT_DIMENSIONLESS
    wrt = tuple(name.strip() for name in args.wrt.split(","))
    bad = [name for name in wrt if name not in allowed]
    if bad or not wrt:
        kind = "a physical scene" if physical else "a dimensionless run (--stokes)"
        raise ValueError(f"--wrt {args.wrt}: for {kind} allowed are {', '.join(allowed)}")
    if len(set(wrt)) != len(wrt):
        raise ValueError(f"--wrt {args.wrt}: a parameter is named twice")
    return wrt


def _objective(args, physical: bool) -> str:
    if args.objective is None:
        return DEFAULT_OBJECTIVE_PHYSICAL if physical else DEFAULT_OBJECTIVE
    if not physical and args.objective.endswith("_physical"):
        raise ValueError(
            f"--objective {args.objective}: needs a physical scene ({_NEEDED}); a dimensionless run "
            f"has no SI units (use {args.objective.removesuffix('_physical')})"
        )
    return args.objective


def _cmd_gradient(args) -> int:
    import dataclasses

    import diffrax
    import equinox as eqx
    import numpy as np

    import ehl_jax
    from ehl_jax._units import display_unit, printable
    from ehl_jax.io import atomic_dir, config_to_dict, versions, write_gradient

    scene = _scene(args)
    physical = scene is not None
    spec = _film(args, scene)
    film = None if spec is None else spec.film
    if args.check_fd and spec is not None and spec.name != "incompressible":
        raise ValueError(
            f"--check-fd: the finite differences run the incompressible film; not with the "
            f"{spec.name} film (drop --check-fd, or give --film incompressible)"
        )
    check_solid(args, scene)
    wrt = _wrt(args, physical)
    objective = _objective(args, physical)
    notes: list[str] = []  # gradient.json's "warnings": every 'warning:' line of the run
    if args.accuracy is not None:
        n_at = float(scene.n) if physical else _exponent(args)
        st_at = (
            float(ehl_jax.scales(scene).stokes)
            if physical
            else check_positive("stokes", DEFAULT_STOKES if args.stokes is None else args.stokes)
        )
        explicit = args.grid is not None
        args.grid = DEFAULT_GRID if args.grid is None else args.grid
        _resolve_accuracy(args, n_at, st_at, explicit, notes)
    args.grid = DEFAULT_GRID if args.grid is None else args.grid
    neck_atol(args, scene, spec, notes)
    grid, config = _configs(args, parameters=len(wrt) if args.mode == "forward" else 0, notes=notes)
    refine = refine_options(args)
    out = _out(args)
    adjoint = diffrax.ForwardMode() if args.mode == "forward" else diffrax.RecursiveCheckpointAdjoint()
    config = eqx.tree_at(lambda c: c.adjoint, config, adjoint)
    phi = None
    if physical:
        n = float(scene.n)
        stokes = float(ehl_jax.scales(scene).stokes)
        if scene.density is not None:
            phi = float(ehl_jax.quasi_static_phi(scene))
        point = {name: float(getattr(scene, name)) for name in SCENE_FIELDS}
    else:
        n = _exponent(args)
        stokes = check_positive("stokes", DEFAULT_STOKES if args.stokes is None else args.stokes)
        scene = ehl_jax.DimensionlessScene(ehl_jax.PowerLaw(n), stokes)
        point = {"n": n, "stokes": stokes}
    refinement = None
    if refine is not None:  # the grid: a forward run, refined while its neck is under-resolved
        print(f"checking the neck on N={grid.n_cells} (a forward run; --no-refine skips it)", flush=True)
        forward, _, refinement = _run_scene(
            scene if physical else None, n, stokes, grid, config, film=film, notes=notes, refine=refine
        )
        if refinement.refined:
            grid = dataclasses.replace(grid, n_cells=refinement.cells[-1])
            if not refine["max_steps_given"]:
                steps = default_max_steps(grid.n_cells, float(config.rtol))
                config = dataclasses.replace(config, max_steps=steps)
    # one grid for the run and the shifted runs of --check-fd, its clustering recorded as used
    grid = ehl_jax.explicit_grid(grid, float(scene.profile.reference_exponent), stokes)
    model = ehl_jax.discretise(grid, scene.profile, stokes, ehl_jax.scales(scene) if physical else None)
    print(
        f"compiling and running {objective} and its gradient wrt {', '.join(wrt)} at n={n:g}, "
        f"St={stokes:.6g}, N={grid.n_cells}, {args.mode} mode (first run compiles, ~10-30 s)",
        flush=True,
    )
    if phi is not None and phi > PHI_LIMIT:
        from ehl_jax._model.film_choice import solid_inertia

        warn(f"{solid_inertia(scene)['message']} (docs/model.md#film-choice)", notes)
    start = time.perf_counter()
    result = ehl_jax.value_and_grad(objective, scene, wrt, config=config, model=model, film=film)
    wall_s = time.perf_counter() - start
    if refinement is not None and not refinement.resolved and result.ok:  # refined to its cap: no success
        nan = {name: np.full(np.shape(value), np.nan)[()] for name, value in result.gradient.items()}
        result = dataclasses.replace(
            result, status=forward.status, message=forward.message, value=float("nan"), gradient=nan
        )
    print(f"done in {wall_s:.2f} s")

    fd, rel_diff, steps = {}, {}, {}
    fd_wall_s = None
    if args.check_fd and result.ok:
        if max(float(config.rtol), float(config.atol)) > FD_TIGHT_TOL:
            print(
                f"note: at rtol={float(config.rtol):g}, atol={float(config.atol):g} the adaptive steps put "
                "noise of about rtol |f| / h into the differences (up to percents); for a tight check use "
                "--rtol 1e-8 --atol 1e-8"
            )
        check = ehl_jax.check_gradient(
            objective, scene, wrt, config=config, model=model, progress=lambda line: print(line, flush=True)
        )
        fd, rel_diff, steps, fd_wall_s = check.fd, check.rel_diff, check.steps, check.fd_wall_s
    elif args.check_fd:
        print("finite differences skipped: the run failed")

    rows = [("status", result.status), ("message", result.message), ("objective", objective)]
    rows.append(("value", _fmt(result.value, 10)))
    value_si = _value_si(objective, result.value, scene if physical else None)
    if value_si is not None:
        rows.append(
            ("value (SI)", display_unit(value_si["unit"], value_si["value"]).format(value_si["value"], 6))
        )
    width = max([len(name) for name, _ in rows] + [len(f"d/d{name}") for name in wrt])
    lines = [f"  {name:<{width}}  {value}" for name, value in rows]
    for name in wrt:
        line = f"  {'d/d' + name:<{width}}  {_fmt(result.gradient[name], 10):>17}"
        if name in fd:
            line += f"   fd {_fmt(fd[name], 10):>17}   rel diff {_fmt(rel_diff[name], 3)}"
        lines.append(line)
    if fd_wall_s is not None:
        lines.append(f"  {'fd wall time':<{width}}  {fd_wall_s:.2f} s ({2 * len(wrt)} runs)")
    print(printable("\n".join(lines)))

    data = dict(
        objective=objective,
        value=result.value,
        gradient={name: result.gradient[name] for name in wrt},
        status=result.status,
        message=result.message,
        ok=result.ok,
        mode=args.mode,
        wrt=list(wrt),
        refinement=None if refinement is None else refinement.as_dict(),
        point=point,
    )
    if physical:
        data["stokes"] = stokes
    if value_si is not None:
        data["value_si"] = {"value": value_si["value"], "unit": value_si["unit"]}
    if args.check_fd:
        data.update(fd=fd, rel_diff=rel_diff, fd_step=steps, fd_wall_s=fd_wall_s)
    data.update(
        wall_s=wall_s, config=config_to_dict(grid, config, scene if physical else None), versions=versions()
    )
    if phi is not None:
        data["phi"] = phi
    data["warnings"] = notes
    if spec is not None:
        data["film_model"] = dict(
            name=spec.name,
            slip=spec.slip,
            fluid=spec.fluid,
            reason=None if spec.choice is None else spec.choice.reason,
        )
    with atomic_dir(out) as tmp:
        write_gradient(tmp, data)
        write_flags(tmp, getattr(args, "flags", None))
    print(f"wrote {out / 'gradient.json'}")
    return 0 if result.ok else 1
