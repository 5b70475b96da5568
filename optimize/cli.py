"""Command line: ``ehl-optimize`` (``python -m optimize.cli``), gradient-based tip-shape search.

    ehl-optimize --objective bubble --vary n --normalise R=7.1e-3 --mass ... --e-star ... \\
                 --eta ... --V ... --steps 40 --out runs/NAME
    ehl-optimize --config FILE             (JSON or TOML, keys = the long flags, - or _)
    ehl-optimize --resume --out runs/NAME --steps 10
    ehl-optimize --family two-power --n-min 1.8 --start 1.8,4,0.5 --c-over-v 100 --out runs/FAM

Every flag has a default: a soft elastomer hemisphere in air (R = 7.1 mm, E = 1.1 MPa,
nu = 0.47, rho = 1140 kg/m^3, m = (2/3) pi rho R^3, E* = E/(1 - nu^2), eta = 1.81e-5 Pa s,
V0 = 0.05 m/s), starting at n = 2 under the normalisation through z = R/10 at r = R/sqrt(5).
Flags on the command line override the config file.

Exit codes: 0 the run finished (converged or out of iterations), 1 it stopped because every
trial step failed, a constraint cannot be met (infeasible, found after compute: the message
names the constraint and the best value reached), the objective is flat where the run stopped
(degenerate: no certificate) or it grew without bound (diverged), 2 bad input, an objective that
says nothing at the start design (the contact area ~0 far from contact, no bubble: the message
names the numbers and the remedy, before any iteration), a run folder that cannot be written or
that holds an earlier run without --overwrite (--resume continues one) (``error: <message>`` on
stderr, one line; every input is checked before any compute).

The design grid: --grid N cells, else ehl_jax.auto_resolution at the start's St for --accuracy
(default 0.02). Every record (history.json, best.json, pareto.json) has the smooth objective
("objective_smooth") beside the exact observables in SI ("exact"; optimize/exact.py).
"""

from __future__ import annotations

# No JAX import at module level: the parser (--help, usage errors) stays fast; the commands
# import ehl_jax and this package's solver modules after the compilation cache is on.
import argparse
import sys
import time
import warnings

__all__ = ["main", "build_parser"]

# the names and defaults shared with the library (standard library modules: the parser imports no JAX)
from ehl_jax._names import FLUID_NAMES  # noqa: E402, F401  (the flags' names: ehl_jax.cli._flags)
from ehl_jax._names import SCENE_DEFAULTS as DEFAULTS  # noqa: E402, F401
from ehl_jax.cli._common import (  # noqa: E402
    EXIT_CODES_HELP,
    Parser,
    UsageError,
    add_process_flags,
    add_version_flag,
    exit_now,
    load_config,
)
from ehl_jax.cli._flags import add_film_flags, add_numerics_flags, add_scene_flags  # noqa: E402
from optimize._names import (  # noqa: E402
    AD_MODES,
    CROSS_CHECKS,
    DEFAULT_ACCURACY,
    FAMILIES,
    HOLDS,
    OBJECTIVE_NAMES,
    OPTIMIZER_NAMES,
    REVERSE_FROM,
)

DEFAULT_OUT = "runs/optimize"

# from the parsed flags to the run's objects (``_scene`` and ``_validity`` are read by the tests)
from optimize.arguments import _describe, _profile_kind, _scene, _setup, _shape, _validity  # noqa: E402, F401


def _add_robust_arguments(group) -> None:
    """The flags of robust design and of the robustness check (an argparse group)."""
    group.add_argument(
        "--robust",
        default=None,
        metavar="RANGES",
        help="robust design: minimise the worst case over FIELD=LOW:HIGH ranges, comma-separated, of "
        "scene fields (V, eta, m, e-star, E, rho, nu, or the Scene names approach_speed, "
        "viscosity, ...), the constraints held at every sample (the box's corners and centre); "
        "e.g. V=0.08:0.12,eta=0.8e-3:1.2e-3",
    )
    group.add_argument(
        "--robust-points",
        type=int,
        default=0,
        metavar="K",
        help="--robust: K scrambled-Sobol samples besides the corners and the centre (default 0)",
    )
    group.add_argument(
        "--check-ranges",
        default=None,
        metavar="RANGES",
        help="ranges of the robustness check after the run (default: the --robust ranges, else +-10 "
        "%% of V and eta)",
    )
    group.add_argument(
        "--no-robustness-check",
        action="store_true",
        help="skip the robustness check (robustness.json, robustness.png): the final design at the "
        "corners and 8 Sobol points of the ranges, fragile when the objective moves > 3x",
    )


def build_parser() -> argparse.ArgumentParser:
    p = Parser(
        prog="ehl-optimize",
        description="Gradient-based search for contact-maximising tip shapes (ehl_jax).",
        epilog=EXIT_CODES_HELP,
    )
    add_version_flag(p)
    p.add_argument(
        "--config",
        metavar="FILE",
        help="a JSON (or TOML) file of flags: the flags' names as keys (dashes or underscores), "
        "the format of ehl-jax --config; flags on the command line override it",
    )
    p.add_argument(
        "--objective",
        choices=OBJECTIVE_NAMES,
        default="bubble",
        help="bubble: minimise the bubble volume; contact: maximise the contact area (log-contact: as "
        "-ln A); combined: w_bubble Omega/Omega0 - w_area A/A0 (default bubble)",
    )
    p.add_argument(
        "--w-bubble", type=float, default=1.0, help="weight of the bubble volume (combined; default 1)"
    )
    p.add_argument(
        "--w-area", type=float, default=1.0, help="weight of the contact area (combined; default 1)"
    )
    p.add_argument(
        "--contact-threshold",
        type=float,
        default=None,
        help="gap [m] below which the area counts as contact (default 1e-3 H of the initial scene)",
    )
    p.add_argument(
        "--vary", default="n", help="free design variables, comma-separated among n, k, V0 (default n)"
    )
    p.add_argument(
        "--normalise",
        default=None,
        metavar="R=RADIUS|none",
        help="the old spelling of --radius: R=<radius m> is --radius <radius m>; 'none' frees k "
        "(as giving --k)",
    )
    p.add_argument(
        "--family",
        choices=FAMILIES,
        default="power-law",
        help="power-law: r^n/(2k); two-power: a1 r^n1 + a2 r^n2 through the normalisation point, "
        "variables n1, n2 and the share s of r^n1 (default power-law)",
    )
    p.add_argument(
        "--profile",
        default=None,
        metavar="KIND",
        help="power-law, two-power or bernstein:P (P >= 2 Bernstein weights on the apex parabola of "
        "radius R, free form; overrides --family)",
    )
    p.add_argument(
        "--start",
        default=None,
        metavar="N1,N2,S",
        help="initial (n1, n2, s) of the two-power family (default n-min, 4, 0.5); for bernstein:P one "
        "weight or P weights (default -1)",
    )
    p.add_argument(
        "--r-max", type=float, default=2e-3, help="bernstein: radius [m] where the bumps end (default 2e-3)"
    )
    p.add_argument(
        "--bump-height",
        type=float,
        default=5e-5,
        help="bernstein: height scale h [m] of the bumps (default 5e-5)",
    )
    p.add_argument(
        "--hold",
        default="point",
        choices=HOLDS,
        help="held quantity: point (the normalisation point, by reparametrisation; bernstein: f(R/sqrt 5) "
        "by an equality), footprint (the dry footprint radius at the peak load) or volume (the tip "
        "volume), both by an equality constraint at the start value (default point)",
    )
    p.add_argument(
        "--constraint",
        action="append",
        default=None,
        metavar="NAME<=LEVEL",
        help="a constraint on a design observable in SI units, repeatable: p_peak [Pa], bubble_volume "
        "[m^3], contact_area [m^2], footprint_radius [m], tip_volume [m^3]; <= or >=",
    )
    p.add_argument(
        "--roughness",
        type=float,
        default=None,
        help="roughness [m]: the contact area counts where the end gap is below it (the contact threshold)",
    )
    p.add_argument(
        "--n-min",
        type=float,
        default=None,
        help="lower bound of n; for two-power the tip-sharpness bound on n1 (default 1; two-power 1.5)",
    )
    p.add_argument("--n-max", type=float, default=16.0, help="upper bound of n (default 16)")
    scene = add_scene_flags(p, "design")
    scene.add_argument(
        "--c-over-v",
        type=float,
        default=None,
        help="the paper's comparison: m = rho R^3 and V0 = c/(c/V0), c = sqrt(E*/rho) "
        "(not with --V or --mass)",
    )
    add_film_flags(p, "design")
    add_numerics_flags(
        p,
        "design",
        accuracy=DEFAULT_ACCURACY,
        accuracy_help="relative accuracy of the bubble volume the design grid is chosen for "
        "(--grid overrides); the start scene's film check is made at 0.01",
    )
    loop = p.add_argument_group("loop")
    loop.add_argument("--optimizer", choices=OPTIMIZER_NAMES, default="adam", help="default adam")
    loop.add_argument("--lr", type=float, default=None, help="learning rate (default 0.1 adam, 0.5 lbfgs)")
    loop.add_argument("--steps", type=int, default=40, help="maximum iterations (default 40)")
    loop.add_argument("--ftol", type=float, default=1e-5, help="objective change tolerance (default 1e-5)")
    loop.add_argument(
        "--gtol",
        type=float,
        default=1e-3,
        help="KKT stationarity tolerance, relative projected gradient (default 1e-3)",
    )
    loop.add_argument(
        "--ctol",
        type=float,
        default=5e-3,
        help="relative violation and complementarity tolerance (default 5e-3)",
    )
    loop.add_argument(
        "--inner-steps", type=int, default=15, help="iterations per multiplier update (default 15)"
    )
    loop.add_argument(
        "--max-retries", type=int, default=4, help="step halvings after a failed run (default 4)"
    )
    loop.add_argument(
        "--ad-mode",
        choices=AD_MODES,
        default="auto",
        help=f"AD mode of the gradients: forward, reverse, or auto (default: reverse from {REVERSE_FROM} "
        "design parameters on, the cheaper there: benchmarks/design_cost.py)",
    )
    loop.add_argument(
        "--no-plots", action="store_true", help="skip the figures (convergence, profiles, sensitivity)"
    )
    post = p.add_argument_group("outputs of a finished run")
    post.add_argument(
        "--cross-check",
        choices=CROSS_CHECKS,
        default=None,
        help="slsqp: solve the same problem with scipy SLSQP on the same exact gradients from the same "
        "start; both optima, their distance and KKT numbers in best.json and summary.json",
    )
    post.add_argument(
        "--no-verify",
        action="store_true",
        help="skip the re-run of the best design on --verify-cells cells at rtol 1e-7",
    )
    post.add_argument(
        "--verify-cells",
        type=int,
        default=400,
        metavar="N",
        help="cells of the verification re-run (default 400)",
    )
    post.add_argument(
        "--no-sensitivity",
        action="store_true",
        help="skip the sensitivity map dJ/df(r) (sensitivity.csv, sensitivity.png)",
    )
    post.add_argument(
        "--starts",
        type=int,
        default=1,
        metavar="K",
        help="K starts spread over the box (a Halton design; the first is the given start), one run "
        "folder each under --out, the spread of the optima in multistart.json (default 1)",
    )
    post.add_argument(
        "--pareto",
        default=None,
        metavar="NAME:L1,L2,...",
        help="epsilon-constraint sweep: one run per level of the constraint NAME<=L (e.g. "
        "p_peak:50e3,75e3,100e3), pareto.json and pareto.png under --out",
    )
    post.add_argument(
        "--workers",
        type=int,
        default=None,
        metavar="K",
        help="run the starts or levels on a local Dask cluster of K workers (default: serially here)",
    )

    _add_robust_arguments(p.add_argument_group("robust design and the robustness check"))
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"run folder (default {DEFAULT_OUT})")
    p.add_argument(
        "--resume", action="store_true", help="continue the run in --out for --steps more iterations"
    )
    p.add_argument(
        "--overwrite",
        action="store_true",
        help="start afresh in an --out that holds an earlier run (refused otherwise; --resume continues it)",
    )
    add_process_flags(p)
    return p


def _parse_args(argv):
    parser = build_parser()
    first = parser.parse_args(argv)
    if first.config:
        parser.set_defaults(**load_config(first.config, parser))
        first = parser.parse_args(argv)
    return first


def _prepare(args) -> None:
    """Before the first JAX import: this process's settings (one BLAS thread, --cores cores or
    EHL_JAX_CORES or one, float64, the compilation cache unless --no-cache or
    EHL_JAX_CACHE_DIR=off: ehl_jax.cli._process), in ``args.process`` (printed with the run's
    first line, after the inputs were checked)."""
    from ehl_jax.cli._process import describe, prepare_process

    settings = prepare_process(getattr(args, "cores", None), no_cache=args.no_cache)
    args.process = describe(settings)


def main(argv=None) -> int:
    try:
        args = _parse_args(argv)
        from .robustness import check_arguments

        robust = check_arguments(args)
    except UsageError as exc:
        exc.parser.print_usage(sys.stderr)
        print(f"error: {exc}", file=sys.stderr)
        return 2
    except SystemExit as exc:  # --help
        return exc.code if isinstance(exc.code, int) else 0
    except ValueError as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 2
    started = time.perf_counter()
    try:
        _prepare(args)
        import ehl_jax

        from .api import run
        from .loop import Outputs, exact_line, grid_line, resume

        outputs = Outputs(
            cross_check=args.cross_check,
            verify_cells=None if args.no_verify else args.verify_cells,
            sensitivity=not args.no_sensitivity,
            plots=not args.no_plots,
        )
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ehl_jax.QuasiStaticWarning)
            if args.resume:
                from ehl_jax._checks import check_count

                print(args.process)

                history = resume(
                    args.out,
                    steps=check_count("--steps", args.steps, minimum=0),
                    plots=not args.no_plots,
                    outputs=outputs,
                )
            else:
                design, objective, scene, grid, config, constraints = _setup(args)
                print(_describe(scene))
                line, warns = _validity(args, scene)
                print(line)
                for text in (*warns, *ehl_jax.tolerance_warnings(config)):
                    print(f"warning: {text}", file=sys.stderr)
                if _profile_kind(args)[0] == "two-power":
                    start = design.to_physical(design.initial(scene), scene)
                    print(
                        f"family: two-power through the normalisation point, n1 >= {design.n_min:g}; "
                        f"start {_shape({k: float(v) for k, v in start.items()})}"
                    )
                names = (
                    design.names if len(design.names) <= 4 else (f"{design.names[0]}..{design.names[-1]}",)
                )
                print(args.process)
                print(
                    f"objective: {objective.name} (minimised); vary {', '.join(names)}; hold {args.hold}; "
                    f"constraints: {', '.join(c.label for c in constraints) or 'none'}; "
                    f"{args.optimizer}, {args.steps} steps; {grid_line(args.grid_choice)}; out {args.out}"
                )
                if getattr(args, "clear_out", False):  # --overwrite: the earlier run goes, after every check
                    import shutil

                    shutil.rmtree(args.out)
                if args.pareto is not None or args.starts > 1:
                    return _many(args, design, objective, scene, grid, config, constraints, outputs, started)
                history = run(
                    design,
                    objective,
                    scene,
                    args.optimizer,
                    constraints=constraints,
                    hold=args.hold,
                    learning_rate=args.lr,
                    steps=args.steps,
                    inner_steps=args.inner_steps,
                    ftol=args.ftol,
                    gtol=args.gtol,
                    ctol=args.ctol,
                    max_retries=args.max_retries,
                    grid=grid,
                    config=config,
                    out=args.out,
                    plots=not args.no_plots,
                    outputs=outputs,
                    robust=robust,
                    accuracy=_accuracy(args),
                )
        from .robustness import after_run

        after_run(history, args)
    except (ValueError, OSError) as exc:  # OSError: the run folder could not be written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    first, best = history.iterates[0], history.best
    describe = history.problem.design.describe
    print(
        f"initial: J={first['objective']:.6g} {describe(first['params'])}; best: "
        f"J={best['objective']:.6g} {describe(best['params'])} (iteration {best['iteration']}); "
        f"{len(history.iterates) - 1} iterations; wall {time.perf_counter() - started:.1f} s"
    )
    print(f"best, smooth objective J={best['objective']:.6g}; {exact_line(best)}")
    print(f"stop: {history.stop_reason}")
    print(
        f"wrote {history.out}/config.json, history.json, best.json, summary.json, profile.csv"
        + (", tip.stl, tip.csv" if "tip_mesh" in best else "")
        + ("" if args.no_sensitivity else ", sensitivity.csv")
        + ("" if args.no_plots else ", convergence.png, profiles.png")
        + ("" if args.no_plots or args.no_sensitivity else ", sensitivity.png")
    )
    for text in best.get("warnings", []):
        print(f"warning: {text}", file=sys.stderr)
    if history.stop_reason.startswith(("infeasible", "degenerate", "diverged")):
        print(f"error: {history.stop_reason}", file=sys.stderr)
    return 1 if history.stop_reason.startswith(("step_failed", "infeasible", "degenerate", "diverged")) else 0


def _accuracy(args) -> float | None:
    """The accuracy the design grid was chosen for (None: --grid given)."""
    return None if args.grid is not None else float(args.accuracy)


def _many(args, design, objective, scene, grid, config, constraints, outputs, started) -> int:
    """--starts K or --pareto: the runs through the executor (optimize.multistart); 0 when every
    run finished with a feasible optimum, 1 otherwise."""
    from .loop import exact_line
    from .multistart import parse_pareto, run_pareto, run_starts

    options = dict(
        optimizer=args.optimizer,
        learning_rate=args.lr,
        steps=args.steps,
        inner_steps=args.inner_steps,
        ftol=args.ftol,
        gtol=args.gtol,
        ctol=args.ctol,
        max_retries=args.max_retries,
        grid=grid,
        config=config,
        plots=not args.no_plots,
        accuracy=_accuracy(args),
    )
    executor = None
    if args.workers is not None:
        from ehl_jax.distributed import DaskExecutor

        executor = DaskExecutor(args.workers, cache=not args.no_cache)
        print(f"executor: {executor.describe()}")
    try:
        if args.pareto is not None:
            name, levels = parse_pareto(args.pareto)
            result = run_pareto(
                design,
                objective,
                scene,
                name,
                levels,
                constraints=constraints,
                hold=args.hold,
                out=args.out,
                executor=executor,
                outputs=outputs,
                **options,
            )
            records = result["points"]
            print(
                f"pareto: {len(records)} levels of {name}; "
                + "; ".join(
                    f"{p['label']}: J={_num(p['objective'])} ({p['status']}"
                    + ("" if p["feasible"] else ", infeasible")
                    + ")"
                    for p in records
                )
            )
            for p in records:
                print(f"  {p['label']}: smooth J={_num(p['objective'])}; {exact_line(p)}")
            print(
                f"wrote {args.out}/pareto.json"
                + ("" if args.no_plots else ", pareto.png")
                + " and one run folder per level"
            )
        else:
            result = run_starts(
                design,
                objective,
                scene,
                args.starts,
                constraints=constraints,
                hold=args.hold,
                out=args.out,
                executor=executor,
                outputs=outputs,
                **options,
            )
            records = result["starts"]
            sp = result["spread"]
            if sp["feasible_starts"]:
                print(
                    f"multistart: {sp['feasible_starts']} of {len(records)} starts feasible; objective "
                    f"{sp['objective_min']:.6g} .. {sp['objective_max']:.6g} (relative spread "
                    f"{sp['objective_relative_spread']:.3g}); parameter spread "
                    + ", ".join(f"{k} {v:.3g}" for k, v in sp["params_spread"].items())
                    + f"; best {sp['best_start']}"
                )
            else:
                print(f"multistart: none of the {len(records)} starts reached a feasible optimum")
            for r in records:
                if r.get("objective") is not None:
                    print(f"  {r['label']}: smooth J={_num(r['objective'])}; {exact_line(r)}")
            print(f"wrote {args.out}/multistart.json and one run folder per start")
    finally:
        if executor is not None:
            executor.close()
    print(f"wall {time.perf_counter() - started:.1f} s")
    return 0 if all(r["feasible"] for r in records) else 1


def _num(value) -> str:
    return "nan" if value is None else f"{value:.6g}"


def run() -> None:
    """The ``ehl-optimize`` script: ``main()``, then exit without the interpreter's teardown."""
    exit_now(main())


if __name__ == "__main__":
    run()
