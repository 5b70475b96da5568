"""``ehl-jax simulate``: one run to rebound onset; result.json, result.npz, summary.png."""

from __future__ import annotations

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
    film_parts,
    film_record,
    neck_atol,
    refine_options,
    validity_lines,
    validity_record,
)

DEFAULT_OUT = "runs/simulate"


def _add_simulate(sub) -> None:
    p = sub.add_parser(
        "simulate",
        help="one run to rebound onset",
        description=(
            "Run one impact to rebound onset and write DIR/result.json, DIR/result.npz and "
            "DIR/summary.png. Give either --stokes (dimensionless run) or all of --k --V --mass "
            "--e-star --eta (a physical scene in SI units); default --stokes 1000."
        ),
    )
    add_scene_flags(p)
    add_film_flags(p)
    add_refine_flags(add_numerics_flags(p, accuracy=None, accuracy_help=ACCURACY_HELP))
    add_run_flags(p, DEFAULT_OUT)
    p.set_defaults(func=_cmd_simulate)


def _si_rows(result) -> tuple[dict, list]:
    """For a physical run: the SI text of each scalar field that has one (``ApproachSI``: the SI
    value with a prefix that fits it, the dimensionless one beside it) and the extra SI rows (the
    approach's peak pressure, the contact radius); empty for a dimensionless run."""
    from ehl_jax._units import APPROACH_SI, si_text

    si = result.si()
    if si is None:
        return {}, []
    values = si.as_dict()
    texts = {
        source: si_text(
            values[name],
            getattr(result, source, None) if hasattr(result, source) else getattr(result.observables, source),
            kind,
        )
        for name, (source, kind) in APPROACH_SI.items()
    }
    extra = [("p_peak", texts.pop("p_peak")), ("contact radius", texts.pop("footprint_radius"))]
    return texts, extra


def _summary(result, wall_s: float, phi: float | None) -> str:
    from ehl_jax.io import SCALAR_FIELDS

    si_texts, si_extra = _si_rows(result)
    rows = [
        (
            name,
            result.status
            if name == "status"
            else result.message
            if name == "message"
            else si_texts[name]
            if name in si_texts
            else _fmt(getattr(result, name), 3 if name == "energy_error" else 6),
        )
        for name in SCALAR_FIELDS
        if not name.startswith("steps_")
    ]
    rows += si_extra
    rows += [
        ("steps", f"{result.steps_accepted} accepted, {result.steps_rejected} rejected"),
        ("wall time", f"{wall_s:.2f} s"),
    ]
    if result.scales is not None:
        sc = result.scales
        rows += [
            ("H [m]", _fmt(float(sc.height), 4)),
            ("L [m]", _fmt(float(sc.radius), 4)),
            ("P [Pa]", _fmt(float(sc.pressure), 4)),
            ("T [s]", _fmt(float(sc.time), 4)),
            ("bubble [m^3]", _fmt(result.bubble_volume_physical, 4)),
        ]
        if phi is not None:
            rows.append(("phi", _fmt(phi, 3)))
    width = max(len(name) for name, _ in rows)
    return "\n".join(f"  {name:<{width}}  {value}" for name, value in rows)


def _cmd_simulate(args) -> int:
    import dataclasses

    import ehl_jax
    from ehl_jax._units import printable
    from ehl_jax.io import atomic_dir, config_to_dict, plot_summary, versions, write_result

    scene = _scene(args)
    spec = _film(args, scene)
    film, fluid, choice = film_parts(spec)
    solid = check_solid(args, scene)
    explicit_grid = args.grid is not None
    args.grid = DEFAULT_GRID if args.grid is None else args.grid
    if scene is None:
        n = _exponent(args)
        stokes = check_positive("stokes", DEFAULT_STOKES if args.stokes is None else args.stokes)
        phi = None
    else:
        n = float(scene.n)
        stokes = float(ehl_jax.scales(scene).stokes)
        phi = float(ehl_jax.quasi_static_phi(scene)) if scene.density is not None else None
    notes: list[str] = []  # result.json's "warnings": every 'warning:' line of the run
    if args.accuracy is not None:
        _resolve_accuracy(args, n, stokes, explicit_grid, notes)
    neck_atol(args, scene, spec, notes)
    grid, config = _configs(args, notes=notes)
    refine = refine_options(args)
    out = _out(args)
    print(
        f"compiling and running n={n:g}, St={stokes:.6g}, N={grid.n_cells} (first run compiles, ~5-10 s)",
        flush=True,
    )
    result, wall_s, refinement = _run_scene(
        scene, n, stokes, grid, config, film=film, notes=notes, refine=refine
    )
    if refinement is not None and refinement.refined:  # the grid and step limit of the last run
        grid = dataclasses.replace(grid, n_cells=refinement.cells[-1])
        if not refine["max_steps_given"]:
            config = dataclasses.replace(
                config, max_steps=default_max_steps(grid.n_cells, float(config.rtol))
            )
    record = film_record(result, spec)
    print(printable(_summary(result, wall_s, phi)))
    print(validity_lines(record, choice, solid, notes))

    extra = dict(
        wall_s=wall_s,
        config=config_to_dict(grid, config, scene),
        refinement=None if refinement is None else refinement.as_dict(),
        versions=versions(),
        film_model=record,
        warnings=notes,
    )
    if phi is not None:
        extra["phi"] = phi
    if scene is not None:
        extra["validity"] = validity_record(scene, result, spec, solid)
    with atomic_dir(out) as tmp:
        write_result(result, tmp, **extra)
        plot_summary(result, tmp / "summary.png")
        write_flags(tmp, getattr(args, "flags", None))
    print(f"wrote {out / 'result.json'}, result.npz, summary.png")
    return 0 if result.ok else 1
