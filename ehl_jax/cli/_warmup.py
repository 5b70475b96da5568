"""``ehl-jax warmup``: the default configurations compiled into the compilation cache."""

from __future__ import annotations

import functools
import os
import sys
import time

from ._common import CACHE_HELP, CORES_HELP
from ._sweep import _float_list

WARMUP_TARGETS = ("simulate", "gradient", "bounce", "optimize")


def _add_warmup(sub, build_parser) -> None:
    """The warmup command; ``build_parser``: the parser of every command (``_main``), whose
    commands it runs once each."""
    p = sub.add_parser(
        "warmup",
        help="compile the default configurations into the compilation cache ahead of time",
        description="Compile (and run once) the default configurations so that later runs in new processes "
        "load them from the persistent compilation cache: simulate, gradient (dimensionless, forward mode) "
        "and bounce at each --grid, and ehl-optimize's default evaluation (100 cells); print the cache "
        "folder and its size. The solves are also kept as exported programs (jax.export), so that a later "
        "run neither traces nor compiles them. n and St are traced, so one compile serves every n and St at "
        "a grid size. " + CACHE_HELP + ".",
    )
    p.add_argument(
        "--grid",
        default="200",
        metavar="LIST",
        help="comma-separated cell counts for simulate, gradient and bounce (default 200)",
    )
    p.add_argument(
        "--only",
        default=",".join(WARMUP_TARGETS),
        metavar="LIST",
        help=f"which of {','.join(WARMUP_TARGETS)} (default all)",
    )
    p.add_argument("--cores", default=None, metavar="N", help=CORES_HELP)
    p.set_defaults(func=functools.partial(_cmd_warmup, build_parser=build_parser), no_cache=False)


def _format_bytes(n: int) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if n < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.1f} {unit}"
        n /= 1024
    return f"{n} B"


def _cmd_warmup(args, build_parser) -> int:
    import contextlib
    import io
    import tempfile

    from ehl_jax._runtime.cache import EXPORT_SUFFIX, cache_stats

    folder = args.cache_dir
    if folder is None:
        print(
            "warning: the compilation cache is off (EHL_JAX_CACHE_DIR=off or unusable): warming up this "
            "process only",
            file=sys.stderr,
        )
    grids = [int(g) for g in _float_list("--grid", args.grid) if g == int(g)]
    if not grids or any(g < 16 for g in grids):
        raise ValueError(f"--grid {args.grid}: need integers >= 16")
    only = tuple(item.strip() for item in args.only.split(","))
    bad = [item for item in only if item not in WARMUP_TARGETS]
    if bad or not only:
        raise ValueError(f"--only {args.only}: choose among {','.join(WARMUP_TARGETS)}")
    jobs = []
    for n_cells in grids:  # --no-refine: the programs of that grid alone
        if "simulate" in only:
            jobs.append((f"simulate --grid {n_cells}", ["simulate", "--grid", str(n_cells), "--no-refine"]))
        if "gradient" in only:
            jobs.append((f"gradient --grid {n_cells}", ["gradient", "--grid", str(n_cells), "--no-refine"]))
        if "bounce" in only:
            jobs.append((f"bounce --grid {n_cells}", ["bounce", "--grid", str(n_cells), "--no-refine"]))
    if "optimize" in only:
        jobs.append(("ehl-optimize --steps 0 (grid 100)", None))
    before = cache_stats(folder) if folder is not None else (0, 0)
    before_exported = cache_stats(folder, EXPORT_SUFFIX) if folder is not None else (0, 0)
    code = 0
    with tempfile.TemporaryDirectory(prefix="ehl-jax-warmup-") as tmp:
        for i, (label, argv) in enumerate(jobs):
            step = f"[{i + 1}/{len(jobs)}] {label}"
            print(f"  {step:<44} started", flush=True)
            start = time.perf_counter()
            out = io.StringIO()
            with contextlib.redirect_stdout(out):
                if argv is None:  # its own process: ehl_jax.cli does not import optimize
                    import subprocess

                    run = subprocess.run(
                        [
                            sys.executable,
                            "-m",
                            "optimize.cli",
                            "--steps",
                            "0",
                            "--no-plots",
                            "--out",
                            f"{tmp}/opt",
                        ],
                        capture_output=True,
                        text=True,
                    )
                    rc = run.returncode
                    if rc:
                        print(run.stdout + run.stderr, file=sys.stderr)
                else:
                    sub_args = build_parser().parse_args([*argv, "--out", f"{tmp}/{i}"])
                    rc = sub_args.func(sub_args)
            print(
                f"  {step:<44} done in {time.perf_counter() - start:.1f} s"
                + ("" if rc == 0 else f"  (exit {rc})"),
                flush=True,
            )
            code = max(code, rc)
    if folder is not None:
        count, size = cache_stats(folder)
        exported, exported_size = cache_stats(folder, EXPORT_SUFFIX)
        print(
            f"compilation cache: {folder}\n  {count} compiled programs, {_format_bytes(size)} "
            f"({count - before[0]:+d}); {exported} exported programs, {_format_bytes(exported_size)} "
            f"({exported - before_exported[0]:+d}); {_format_bytes(size + exported_size)} in all"
            + ("" if os.access(folder, os.W_OK) else "; read-only: nothing written")
        )
    return code
