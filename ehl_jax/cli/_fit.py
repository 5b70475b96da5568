"""``ehl-jax fit``: a scene fitted to a measured film (docs/tasks/calibrate.md); fit.json,
fit.png and scene.json (the fitted scene as flags, for ``ehl-jax simulate --config``)."""

from __future__ import annotations

import json

from ehl_jax._names import FIT_GRID, FIT_MODES

from ._flags import add_film_flags, add_numerics_flags, add_run_flags, add_scene_flags, write_flags
from ._scene_args import (
    _NEEDED,
    _configs,
    _film,
    _out,
    _resolve_accuracy,
    _scene,
    check_solid,
    film_parts,
    warn,
)

DEFAULT_FIT_OUT = "runs/fit"
DEFAULT_FIT = "e_star,viscosity"
# the fit's own flags: left out of scene.json, which ``ehl-jax simulate --config`` reads
FIT_ONLY = (
    "data",
    "fit",
    "restitution",
    "offset",
    "fix_offset",
    "bounds",
    "starts",
    "mode",
    "max_evaluations",
    "out",
    "overwrite",
)
# a Scene field or profile parameter -> the flag's destination that sets it
SCENE_FLAG = dict(
    approach_speed="V",
    mass="mass",
    e_star="e_star",
    viscosity="eta",
    density="density",
    poisson="poisson",
    body_radius="body_radius",
    n="n",
    k="k",
)


def _add_fit(sub) -> None:
    p = sub.add_parser(
        "fit",
        help="fit scene parameters to a measured film, with uncertainties",
        description=(
            "Fit scene fields or profile parameters (--fit) to film-thickness samples (--data FILE.csv: "
            "t_s, r_m, h_m[, sigma_m] in SI units, sorted by time, on any clock: its offset is fitted too). "
            "The scene flags give the start values (a physical scene in full). Writes DIR/fit.json "
            "(estimate, stderr, covariance, correlations, the fitted scene), DIR/fit.png and "
            "DIR/scene.json, which 'ehl-jax simulate --config DIR/scene.json' runs."
        ),
    )
    fit = p.add_argument_group("the fit")
    fit.add_argument(
        "--data", required=True, metavar="FILE.csv", help="the film samples: t_s,r_m,h_m[,sigma_m] (SI)"
    )
    fit.add_argument(
        "--fit",
        default=DEFAULT_FIT,
        metavar="LIST",
        help="comma-separated parameters to fit: scene fields (e_star, viscosity, approach_speed, mass) or "
        f"profile parameters (n, k) (default {DEFAULT_FIT})",
    )
    fit.add_argument(
        "--restitution",
        metavar="E[,SIGMA]",
        help="a measured coefficient of restitution and its standard deviation (default 0.01); needs sigma_m",
    )
    fit.add_argument(
        "--offset",
        type=float,
        metavar="S",
        help="the model's t = 0 on the data's clock [s]: the offset's start (default: scanned), or its value "
        "with --fix-offset (default: the first sample's time)",
    )
    fit.add_argument("--fix-offset", action="store_true", help="do not fit the clock offset")
    fit.add_argument(
        "--bounds",
        metavar="NAME=LO:HI,...",
        help="bounds of fitted parameters in SI, e.g. e_star=1e5:1e8 (either side may be empty)",
    )
    fit.add_argument(
        "--starts", type=int, default=1, metavar="K", help="starts (the given values, then scattered ones)"
    )
    fit.add_argument(
        "--mode",
        choices=FIT_MODES,
        default="auto",
        help="AD mode of the Jacobian (default auto: forward unless unknowns outnumber samples)",
    )
    fit.add_argument(
        "--max-evaluations", type=int, default=60, metavar="M", help="residual evaluations per solve (60)"
    )
    add_scene_flags(p)
    add_film_flags(p)
    add_numerics_flags(
        p,
        accuracy=None,
        accuracy_help="relative accuracy of the bubble volume: the grid and tolerances of the "
        f"automatic-resolution rule at the start scene (default grid of a fit: {FIT_GRID} cells)",
    )
    add_run_flags(p, DEFAULT_FIT_OUT)
    p.set_defaults(func=_cmd_fit)


def _names(text: str) -> tuple[str, ...]:
    names = tuple(part.strip() for part in str(text).split(",") if part.strip())
    if not names:
        raise ValueError(f"--fit {text!r}: name at least one parameter, e.g. --fit e_star")
    return names


def _bounds(text: str | None) -> dict | None:
    if text is None:
        return None
    out = {}
    for item in text.split(","):
        name, sep, rng = item.partition("=")
        lo, colon, hi = rng.partition(":")
        if not sep or not colon or not name.strip():
            raise ValueError(f"--bounds {text!r}: give NAME=LO:HI, e.g. e_star=1e5:1e8")
        try:
            out[name.strip()] = tuple(None if not v.strip() else float(v) for v in (lo, hi))
        except ValueError:
            raise ValueError(f"--bounds {item!r}: LO and HI must be numbers (or empty)") from None
    return out


def _restitution(text: str | None):
    if text is None:
        return None
    try:
        values = tuple(float(v) for v in text.split(","))
    except ValueError:
        raise ValueError(f"--restitution {text!r}: give E or E,SIGMA (numbers)") from None
    if len(values) not in (1, 2):
        raise ValueError(f"--restitution {text!r}: give E or E,SIGMA")
    return values[0] if len(values) == 1 else values


def scene_flags(flags: dict, scene) -> dict:
    """scene.json: the run's flags without the fit's own, the scene's fields at the fitted values
    (k written out, so that --radius is dropped)."""
    out = {key: value for key, value in flags.items() if key not in FIT_ONLY}
    if out.get("profile") is None:
        out["radius"] = None
        out["n"] = float(scene.n)
        out["k"] = float(scene.k)
    for field, dest in SCENE_FLAG.items():
        if field in ("n", "k"):
            continue
        value = getattr(scene, field, None)
        if value is not None:
            out[dest] = float(value)
    out["stokes"] = None
    return out


def _cmd_fit(args) -> int:
    import ehl_jax
    from ehl_jax.io import atomic_dir, read_film_csv, write_fit

    names = _names(args.fit)
    bounds = _bounds(args.bounds)
    restitution = _restitution(args.restitution)
    data = read_film_csv(args.data, restitution=restitution)
    scene = _scene(args)
    if scene is None:
        raise ValueError(f"fit: needs the start scene in full, a physical scene ({_NEEDED})")
    spec = _film(args, scene)
    film, _, _ = film_parts(spec)
    check_solid(args, scene)
    notes: list[str] = []
    explicit_grid = args.grid is not None
    if args.accuracy is not None:
        _resolve_accuracy(args, float(scene.n), float(ehl_jax.scales(scene).stokes), explicit_grid, notes)
    args.grid = FIT_GRID if args.grid is None else args.grid
    grid, config = _configs(args, parameters=len(names) + 1, notes=notes)
    out = _out(args)
    print(
        f"fitting {', '.join(names)}{'' if args.fix_offset else ' and t_offset'} to {data.size} samples "
        f"({len(data.times()[0])} frames), N={grid.n_cells} (the first evaluation compiles, ~30-60 s)",
        flush=True,
    )
    result = ehl_jax.fit(
        data,
        scene,
        names,
        offset=args.offset,
        fit_offset=not args.fix_offset,
        bounds=bounds,
        starts=args.starts,
        grid=grid,
        config=config,
        film=film,
        mode=args.mode,
        max_evaluations=args.max_evaluations,
    )
    print(_summary(result))
    for text in result.warnings:
        warn(text, notes)
    with atomic_dir(out) as tmp:
        write_fit(result, tmp, warnings_run=notes)
        (tmp / "scene.json").write_text(
            json.dumps(
                scene_flags(getattr(args, "flags", None) or {}, result.scene), indent=2, sort_keys=True
            )
            + "\n"
        )
        write_flags(tmp, getattr(args, "flags", None))
    print(f"wrote {out / 'fit.json'}, fit.png, scene.json (ehl-jax simulate --config {out / 'scene.json'})")
    return 0 if result.converged else 1


def _summary(result) -> str:
    rows = []
    for name in result.parameters:
        value, err = result.estimate[name], result.stderr[name]
        relative = f"({100 * err / abs(value):.2g} %)" if value else ""
        flag = "" if result.identifiable[name] else "  not identifiable"
        start = result.start.get(name, float("nan"))
        rows.append(f"  {name:<14} {value:.6g} +- {err:.3g} {relative}  start {start:.6g}{flag}")
    cost = result.cost
    rows.append(f"  residual RMS   {1e6 * result.residual_rms:.4g} um over {result.data.size} samples")
    if result.weighted:
        rows.append(f"  chi2 / dof     {result.chi2:.4g} / {result.dof}")
    rows.append(
        f"  cost           {cost['iterations']} iterations, {cost['simulator_calls']} simulator calls "
        f"({cost['mode']} mode), {cost['wall_s']:.1f} s"
    )
    return "\n".join(rows)
