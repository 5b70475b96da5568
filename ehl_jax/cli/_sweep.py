"""``ehl-jax sweep``: every (n, St) of two lists, on Dask or vmapped; sweep.json, sweep.png."""

from __future__ import annotations

import argparse
import math
import sys
import time
from collections import Counter
from pathlib import Path

from ._flags import add_film_flags, add_numerics_flags, add_run_flags, add_scene_flags, write_flags
from ._scene_args import (
    FILM_FLAGS,
    _configs,
    _fmt,
    _out,
    as_flags,
    check_positive,
    film_keywords,
)


def _add_sweep(sub) -> None:
    p = sub.add_parser(
        "sweep",
        help="every (n, St) pair of two lists, one Dask task per scene (or vmapped batches)",
        description="Run every pair of --n x --stokes (dimensionless) to rebound onset. By default each "
        "scene is one task on Dask distributed: a local cluster of --workers single-threaded worker "
        "processes (default one per core), or the cluster at --scheduler ADDRESS. Each row is written to "
        "DIR/sweep.zarr (an xarray Dataset, n x St) as its scene finishes; run the same command again after "
        "an interruption and only the missing scenes run. --batch (or --batch-size) solves the scenes in "
        "vmapped batches in this process instead (no store). Both write DIR/sweep.json (one row per scene, "
        "settings, versions) and DIR/sweep.png (bubble volume and dimple depth against n, one line per St).",
    )
    add_scene_flags(p, "sweep")
    add_film_flags(p, "sweep")
    num = add_numerics_flags(
        p,
        "sweep",
        accuracy=None,
        accuracy_help="for --fluid without --film, the film model of each scene is chosen to meet it (0.01 "
        "when not given); the grid stays --grid",
    )
    num.add_argument(
        "--cells",
        dest="grid",
        type=int,
        default=argparse.SUPPRESS,
        metavar="N",
        help="the old spelling of --grid",
    )
    run = p.add_argument_group("execution")
    run.add_argument(
        "--workers",
        type=int,
        metavar="K",
        help="local Dask worker processes, one thread each (default: one per core)",
    )
    run.add_argument(
        "--scheduler",
        metavar="ADDRESS",
        help="join the Dask cluster at this scheduler address (e.g. tcp://host:8786) instead",
    )
    run.add_argument(
        "--timeout",
        type=float,
        default=30.0,
        metavar="S",
        help="seconds to wait for the scheduler (default 30)",
    )
    run.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    run.add_argument(
        "--bounce",
        action="store_true",
        help="run each scene on through the rebound: the restitution map (rows gain bounce_restitution, "
        "bounce_status, ...; not with --batch)",
    )
    run.add_argument(
        "--batch",
        action="store_true",
        help="vmapped batches in this process instead of Dask (no store, no restart)",
    )
    run.add_argument(
        "--batch-size",
        type=int,
        metavar="B",
        help="scenes per vmapped solve (default all; implies --batch); with --workers or --scheduler, "
        "tasks of B scenes solved as one vmapped batch inside each worker (for accelerators)",
    )
    add_run_flags(p, "runs/sweep")
    p.set_defaults(func=_cmd_sweep)


def _float_list(flag: str, text: str) -> list[float]:
    """Comma-separated numbers; ValueError naming ``flag`` otherwise."""
    items = [item.strip() for item in text.split(",")]
    if not all(items):
        raise ValueError(f"{flag} {text!r}: need comma-separated numbers, e.g. {flag} 2,3")
    try:
        return [float(item) for item in items]
    except ValueError:
        raise ValueError(f"{flag} {text!r}: not all numbers") from None


def _once(flag: str, values: list[float]) -> list[float]:
    """The values of a list flag, each once (a sweep's axis); ValueError naming the flag."""
    repeated = sorted({v for i, v in enumerate(values) if v in values[:i]})
    if repeated:
        raise ValueError(
            f"{flag} {','.join(f'{v:g}' for v in values)}: {', '.join(f'{v:g}' for v in repeated)} "
            "repeated (each value once)"
        )
    return values


def _sweep_inputs(args):
    """(exponents, Stokes numbers, grid, config) of ``ehl-jax sweep``; ValueError on bad input."""
    from ehl_jax._checks import check_count
    from ehl_jax._sweep import check_exponents, check_stokes_numbers

    exponents = _once("--n", check_exponents(_float_list("--n", args.n), "--n"))
    args.material = _sweep_material(args)
    args.film_keywords = film_keywords(args)
    if args.film_keywords and args.material is None:
        given = [flag for flag, attr in FILM_FLAGS if attr in args.film_keywords]
        raise ValueError(f"{', '.join(given)}: only with a physical sweep (--V LIST)")
    if args.film_keywords and args.accuracy is not None:
        args.film_keywords["accuracy"] = args.accuracy
    elif args.accuracy is not None and args.material is None:
        raise ValueError("--accuracy: chooses a physical sweep's film model; only with --V LIST and --fluid")
    if args.V is not None:
        stokes = _once("--V", [check_positive("V", v) for v in _float_list("--V", args.V)])
    else:
        stokes = _once(
            "--stokes",
            check_stokes_numbers(
                _float_list("--stokes", "100,1000" if args.stokes is None else args.stokes), "--stokes"
            ),
        )
    if args.batch_size is not None:
        check_count("--batch-size", args.batch_size)
    _check_execution(args)
    scenes = len(exponents) * len(stokes)
    grid, config = _configs(args, scenes=min(args.batch_size or scenes, scenes))
    return exponents, stokes, grid, config


SWEEP_MATERIAL_FLAGS = (
    ("--radius", "radius"),
    ("--mass", "mass"),
    ("--e-star", "e_star"),
    ("--eta", "viscosity"),
    ("--density", "density"),
    ("--poisson", "poisson"),
)


def _sweep_material(args) -> dict | None:
    """The material of a physical sweep (--V), checked; None for a dimensionless one. --fluid
    sets --eta where it is not given."""
    if args.V is not None and args.fluid is not None and args.eta is None:
        from ehl_jax._operators.films import FLUIDS

        args.eta = FLUIDS[args.fluid].viscosity
    given = {
        field: getattr(args, field if field != "viscosity" else "eta") for _, field in SWEEP_MATERIAL_FLAGS
    }
    given = {field: value for field, value in given.items() if value is not None}
    if args.V is None:
        if given:
            flags = [flag for flag, field in SWEEP_MATERIAL_FLAGS if field in given]
            raise ValueError(f"{', '.join(flags)}: only with a physical sweep (--V LIST)")
        return None
    if args.stokes is not None:
        raise ValueError(
            "--stokes and --V: give either Stokes numbers (dimensionless) or approach speeds (physical)"
        )
    if args.batch or args.batch_size is not None:
        raise ValueError(
            "--V and --batch (or --batch-size): the vmapped batch runs dimensionless scenes; drop --batch"
        )
    from ehl_jax.distributed._run import check_material

    return check_material(given)


def _check_execution(args) -> None:
    """--workers, --scheduler, --timeout and --batch together; ValueError naming the flag."""
    on_dask = args.workers is not None or args.scheduler is not None
    if args.batch_size is not None and on_dask and not args.batch:
        args.worker_batch = args.batch_size  # vmapped batches inside the Dask workers
    else:
        args.worker_batch = None
        args.batch = args.batch or args.batch_size is not None
    if args.workers is not None and args.workers < 1:
        raise ValueError(f"--workers {args.workers}: must be a positive integer")
    if args.workers is not None and args.scheduler is not None:
        raise ValueError(
            "--workers and --scheduler: give one (the cluster at the scheduler has its own workers)"
        )
    if args.batch and on_dask:
        flag = "--workers" if args.workers is not None else "--scheduler"
        raise ValueError(
            f"--batch and {flag}: --batch runs in this process; give one (or --batch-size B with "
            f"{flag} for vmapped batches of B scenes inside the workers)"
        )
    if args.worker_batch is not None and getattr(args, "bounce", False):
        raise ValueError(
            "--bounce and --batch-size: the bounce sweep runs one task per scene; drop --batch-size"
        )
    if not (args.timeout > 0 and math.isfinite(args.timeout)):
        raise ValueError(f"--timeout {args.timeout:g}: must be a positive number of seconds")
    if args.batch and getattr(args, "bounce", False):
        raise ValueError(
            "--bounce and --batch (or --batch-size): the bounce sweep runs one task per scene; drop --batch"
        )


def _sweep_table(result) -> str:
    head = (
        f"  {'n':>6} {'St':>8} {'status':<12} {'t_end':>9} {'bubble':>11} {'dimple':>11} {'h_min':>10} steps"
    )
    rows = [
        f"  {r['n']:>6g} {r['St']:>8g} {r['status']:<12} {_fmt(r['t_end']):>9} "
        f"{_fmt(r['bubble_volume']):>11} "
        f"{_fmt(r['dimple_depth']):>11} {_fmt(r['h_min'], 4):>10} {r['steps']}/{r['steps_rejected']}"
        for r in result.table()
    ]
    failed = [f"failed: n={r.n:g}, St={r.stokes:g}: {r.status} ({r.message})" for r in result.failed]
    counts = Counter(r.status for r in result.results)
    count = f"; failed: {len(failed)} (in the approach)" if failed else ""
    said = "  " + ", ".join(f"{status}: {k}" for status, k in sorted(counts.items())) + count
    return "\n".join([head, *rows, said, *failed])


# the SI columns of a physical sweep's table: (heading, row key, SI unit)
SI_TABLE = (
    ("h_min", "h_min_m", "m"),
    ("r_rim", "r_rim_m", "m"),
    ("p_max", "p_max_pa", "Pa"),
    ("t_end", "t_end_s", "s"),
    ("bubble", "bubble_volume_m3", "m^3"),
    ("contact", "bounce_contact_time_s", "s"),
    ("suction", "bounce_min_pressure_pa", "Pa"),
)


def _si_table(rows: list[dict]) -> str:
    """A physical sweep's rows in SI units, each column in the prefixed unit that fits its
    largest value (the bounce's contact time and suction when the rows have them)."""
    from ehl_jax._units import display_unit, printable

    columns = []
    for heading, key, unit in SI_TABLE:
        values = [r.get(key, math.nan) for r in rows]
        finite = [abs(v) for v in values if v is not None and math.isfinite(v)]
        if finite:
            columns.append((heading, key, display_unit(unit, max(finite))))
    head = f"  {'V0 m/s':>8}  {'n':>6} " + " ".join(f"{f'{h} [{u.label}]':>14}" for h, _, u in columns)
    lines = [head] + [
        f"  {r['V0']:>8g}  {r['n']:>6g} "
        + " ".join(f"{_fmt(r[k] / u.factor if r[k] is not None else None, 5):>14}" for _, k, u in columns)
        for r in rows
    ]
    return printable("\n".join(["  in SI units:", *lines]))


def _cmd_sweep(args) -> int:
    exponents, stokes, grid, config = _sweep_inputs(args)
    # writable, before any compute; a Dask sweep's folder with its store is continued (resume)
    out = _out(args, resumable=() if args.batch else ("sweep.zarr",))
    # each scene's film, as simulate picks it; a bad film flag fails here, before any compute
    args.films = _films(args, exponents, stokes) if args.material is not None else {}
    if not args.batch:
        return _cmd_sweep_dask(args, exponents, stokes, grid, config)
    import jax

    from ehl_jax._sweep import batch_plan, sweep
    from ehl_jax.io import atomic_dir, config_to_dict, versions
    from ehl_jax.studies.sweep_output import plot_sweep, write_sweep

    devices = jax.local_device_count()
    width, batches = batch_plan(len(exponents) * len(stokes), args.batch_size, devices)
    print(
        f"sweeping {len(exponents) * len(stokes)} scenes (n = {','.join(f'{n:g}' for n in exponents)} x St = "
        f"{','.join(f'{s:g}' for s in stokes)}, N={grid.n_cells}) in {batches} batch(es) of {width} on "
        f"{devices} device(s); the first batch compiles (~20-40 s)",
        flush=True,
    )
    start = time.perf_counter()
    result = sweep(exponents, stokes, grid=grid, config=config, batch_size=args.batch_size)
    wall_s = time.perf_counter() - start
    print(f"done in {wall_s:.2f} s\n{_sweep_table(result)}")
    extra = dict(wall_s=wall_s, config=config_to_dict(grid, config), versions=versions())
    with atomic_dir(out) as tmp:
        write_sweep(result, tmp, **extra)
        plot_sweep(result, tmp / "sweep.png")
        write_flags(tmp, getattr(args, "flags", None))
    print(f"wrote {out / 'sweep.json'}, sweep.png")
    return 0 if result.ok else 1


def _films(args, exponents, speeds) -> dict:
    """{(n, V0): FilmSpec} of a physical sweep's film flags (``sweep_films``, as simulate picks
    them), each distinct model said on a line; ValueError in the flags' words."""
    from ehl_jax.distributed._run import sweep_films

    try:
        films = sweep_films(exponents, speeds, args.material, args.film_keywords, args.bounce)
    except ValueError as exc:
        raise ValueError(as_flags(str(exc))) from None
    kinds = {}
    for key, spec in films.items():
        kinds.setdefault((spec.name, spec.slip), []).append(key)
    for (name, slip), keys in kinds.items():
        where = ", ".join(f"n={n:g} V0={v:g}" for n, v in keys)
        print(f"film model {name}" + (f" ({slip} slip)" if name == "gas" else "") + f": {where}")
    return films


def _cmd_sweep_dask(args, exponents, stokes, grid, config) -> int:
    """``ehl-jax sweep`` on Dask: rows to DIR/sweep.zarr as they finish, then sweep.json/png."""
    from ehl_jax.io import config_to_dict, versions

    try:
        from ehl_jax.distributed import DaskExecutor, run_sweep, summary_table, write_outputs
        from ehl_jax.distributed._executor import distributed
    except ImportError as exc:
        raise ValueError(str(exc)) from None
    from ehl_jax.distributed import run_physical_sweep

    store = Path(args.out) / "sweep.zarr"
    physical = args.material is not None
    executor = DaskExecutor(
        args.workers,
        scheduler=args.scheduler,
        timeout=args.timeout,
        cache=args.cache_dir is not None,
        cores=getattr(args, "worker_cores", None),
    )
    axis = "V0 [m/s]" if physical else "St"
    print(
        f"sweeping {len(exponents) * len(stokes)} scenes (n = {','.join(f'{n:g}' for n in exponents)} x "
        f"{axis} = "
        f"{','.join(f'{s:g}' for s in stokes)}, N={grid.n_cells}) on {executor.describe()}, one task per "
        "scene, "
        f"rows to {store}; each worker compiles once (~20-40 s; seconds from the compilation cache)",
        flush=True,
    )
    films = args.films
    try:
        if physical:
            report = run_physical_sweep(
                exponents,
                stokes,
                store,
                material=args.material,
                grid=grid,
                config=config,
                executor=executor,
                progress=not args.no_progress,
                bounce=args.bounce,
                film=args.film_keywords or None,
            )
        else:
            report = run_sweep(
                exponents,
                stokes,
                store,
                grid=grid,
                config=config,
                executor=executor,
                progress=not args.no_progress,
                bounce=args.bounce,
                batch_size=args.worker_batch,
            )
    except KeyboardInterrupt:
        print(
            f"interrupted: the finished rows are kept in {store}; run the same command again to finish",
            file=sys.stderr,
        )
        return 130
    except (distributed.KilledWorker, OSError, TimeoutError) as exc:
        print(
            f"error: {type(exc).__name__}: {exc}; the finished rows are kept in {store}, run the same "
            "command again to go on",
            file=sys.stderr,
        )
        return 1
    finally:
        executor.close()
    print(summary_table(report))
    if physical:
        print(_si_table(report.rows))
    extra = dict(config=config_to_dict(grid, config), versions=versions())
    if films:
        extra["film_models"] = [
            dict(
                n=n,
                V0=v,
                film=spec.name,
                slip=spec.slip,
                fluid=spec.fluid,
                reason=None if spec.choice is None else spec.choice.reason,
            )
            for (n, v), spec in films.items()
        ]
    if physical and not films:  # the incompressible film of every scene: is it valid?
        from ehl_jax.distributed import validity_warnings

        extra["warnings"] = validity_warnings(report, args.material)
        sys.stdout.flush()
        for text in extra["warnings"]:
            print(f"warning: {text}", file=sys.stderr)
    json_path, png_path = write_outputs(report, args.out, **extra)
    write_flags(args.out, getattr(args, "flags", None))
    print(f"wrote {json_path}, {png_path.name}, {store.name}")
    return 0 if report.ok else 1
