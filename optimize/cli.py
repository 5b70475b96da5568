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
trial step failed, 2 bad input or a run folder that cannot be written (``error: <message>`` on
stderr, one line; every input is checked before any compute).
"""

from __future__ import annotations

# No JAX import at module level: the parser (--help, usage errors) stays fast; the commands
# import ehl_jax and this package's solver modules after the compilation cache is on.
import argparse
import json
import math
import sys
import time
import tomllib
import warnings
from pathlib import Path

__all__ = ["main", "build_parser"]

# Literal copies of optimize.objectives.OBJECTIVE_NAMES, optimize.loop.OPTIMIZER_NAMES and
# ehl_jax.scenes.DEFAULTS (a test checks that they are equal), so that the parser imports no JAX.
OBJECTIVE_NAMES = ("bubble", "contact", "combined")
OPTIMIZER_NAMES = ("adam", "lbfgs")
DEFAULTS = dict(radius=7.1e-3, young=1.1e6, poisson=0.47, density=1140.0, viscosity=1.81e-5, approach_speed=0.05)

DEFAULT_OUT = "runs/optimize"
FAMILIES = ("power-law", "two-power")


class _UsageError(Exception):
    pass


class _Parser(argparse.ArgumentParser):
    def error(self, message):
        raise _UsageError(message)


def build_parser() -> argparse.ArgumentParser:
    p = _Parser(prog="ehl-optimize", description="Gradient-based search for contact-maximising tip shapes (ehl_jax).")
    p.add_argument("--config", metavar="FILE", help="JSON or TOML file with the same fields as the flags")
    p.add_argument("--objective", choices=OBJECTIVE_NAMES, default="bubble",
                   help="bubble: minimise the bubble volume; contact: maximise the contact area; combined: "
                        "w_bubble Omega/Omega0 - w_area A/A0 (default bubble)")
    p.add_argument("--w-bubble", type=float, default=1.0, help="weight of the bubble volume (combined; default 1)")
    p.add_argument("--w-area", type=float, default=1.0, help="weight of the contact area (combined; default 1)")
    p.add_argument("--contact-threshold", type=float, default=None,
                   help="gap [m] below which the area counts as contact (default 1e-3 H of the initial scene)")
    p.add_argument("--vary", default="n", help="free design variables, comma-separated among n, k, V0 (default n)")
    p.add_argument("--normalise", default=f"R={DEFAULTS['radius']:g}",
                   help="R=<radius m>: profiles through z = R/10 at r = R/sqrt(5) (k follows n); 'none' to free k "
                        f"(default R={DEFAULTS['radius']:g})")
    p.add_argument("--n", type=float, default=2.0, help="initial exponent n (default 2)")
    p.add_argument("--family", choices=FAMILIES, default="power-law",
                   help="power-law: r^n/(2k); two-power: a1 r^n1 + a2 r^n2 through the normalisation point, "
                        "variables n1, n2 and the share s of r^n1 (default power-law)")
    p.add_argument("--start", default=None, metavar="N1,N2,S",
                   help="initial (n1, n2, s) of the two-power family (default n-min, 4, 0.5)")
    p.add_argument("--n-min", type=float, default=None,
                   help="lower bound of n; for two-power the tip-sharpness bound on n1 (default 1; two-power 1.5)")
    p.add_argument("--n-max", type=float, default=16.0, help="upper bound of n (default 16)")
    p.add_argument("--k", type=float, default=None, help="initial k [m^(n-1)] without normalisation (default R)")
    scene = p.add_argument_group("scene (SI; default: the elastomer hemisphere in air)")
    scene.add_argument("--mass", type=float, default=None, help="mass [kg] (default (2/3) pi rho R^3)")
    scene.add_argument("--e-star", type=float, default=None, help="E* [Pa] (default E/(1 - nu^2), E = 1.1 MPa)")
    scene.add_argument("--eta", type=float, default=DEFAULTS["viscosity"], help="film viscosity [Pa s] (default air)")
    scene.add_argument("--V", type=float, default=None, help="approach speed V0 [m/s] (default 0.05)")
    scene.add_argument("--c-over-v", type=float, default=None,
                       help="the paper's comparison: m = rho R^3 and V0 = c/(c/V0), c = sqrt(E*/rho) "
                            "(not with --V or --mass)")
    scene.add_argument("--density", type=float, default=DEFAULTS["density"], help="solid density [kg/m^3] (default 1140)")
    scene.add_argument("--poisson", type=float, default=DEFAULTS["poisson"], help="Poisson ratio (default 0.47)")
    loop = p.add_argument_group("loop")
    loop.add_argument("--optimizer", choices=OPTIMIZER_NAMES, default="adam", help="default adam")
    loop.add_argument("--lr", type=float, default=None, help="learning rate (default 0.1 adam, 0.5 lbfgs)")
    loop.add_argument("--steps", type=int, default=40, help="maximum iterations (default 40)")
    loop.add_argument("--ftol", type=float, default=1e-5, help="objective change tolerance (default 1e-5)")
    loop.add_argument("--gtol", type=float, default=1e-4, help="gradient norm tolerance (default 1e-4)")
    loop.add_argument("--max-retries", type=int, default=4, help="step halvings after a failed run (default 4)")
    loop.add_argument("--grid", type=int, default=100, metavar="N", help="cells (default 100)")
    loop.add_argument("--uniform", action="store_true", help="uniform grid (default clustered)")
    loop.add_argument("--rtol", type=float, default=None, help="solver rtol (default 1e-6)")
    loop.add_argument("--atol", type=float, default=None, help="solver atol (default 1e-6)")
    loop.add_argument("--no-plots", action="store_true", help="skip convergence.png and profiles.png")
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"run folder (default {DEFAULT_OUT})")
    p.add_argument("--resume", action="store_true", help="continue the run in --out for --steps more iterations")
    p.add_argument("--no-cache", action="store_true",
                   help="do not read or write the persistent compilation cache (as EHL_JAX_CACHE_DIR=off; "
                        "default: the folder EHL_JAX_CACHE_DIR or ~/.cache/ehl-jax/jax-<versions>)")
    p.add_argument("--cores", default=None, metavar="N",
                   help="CPU cores of this process: a count or 'all' (default: EHL_JAX_CORES, else 1: one core ran "
                        "the solves faster on a shared machine)")
    return p


def _load_config(path: str, parser) -> dict:
    try:
        text = Path(path).read_bytes()
    except OSError as exc:
        raise ValueError(f"--config {path}: {exc.strerror}") from None
    try:
        data = tomllib.loads(text.decode()) if path.endswith(".toml") else json.loads(text)
    except (ValueError, UnicodeDecodeError) as exc:
        raise ValueError(f"--config {path}: not valid {'TOML' if path.endswith('.toml') else 'JSON'} ({exc})") from None
    if not isinstance(data, dict):
        raise ValueError(f"--config {path}: the top level must be a table of fields")
    known = {a.dest for a in parser._actions} - {"help", "config"}
    out = {}
    for key, value in data.items():
        dest = key.replace("-", "_").lstrip("_")
        if dest not in known:
            raise ValueError(f"--config {path}: unknown field {key!r}")
        if dest == "vary" and isinstance(value, list):
            value = ",".join(value)
        out[dest] = value
    return out


def _parse_args(argv):
    parser = build_parser()
    first = parser.parse_args(argv)
    if first.config:
        parser.set_defaults(**_load_config(first.config, parser))
        first = parser.parse_args(argv)
    return first


def _positive(name, value):
    if value is None:
        return None
    try:
        value = float(value)
    except (TypeError, ValueError):
        raise ValueError(f"{name}={value!r}: must be a number") from None
    if not (math.isfinite(value) and value > 0):
        raise ValueError(f"{name}={value!r}: must be > 0")
    return value


def _normalise(text) -> float | None:
    if text is None or str(text).lower() in ("none", "off", "no", ""):
        return None
    text = str(text)
    value = text.split("=", 1)[1] if "=" in text else text
    if "=" in text and text.split("=", 1)[0].strip() != "R":
        raise ValueError(f"--normalise {text}: expected R=<radius in m> or none")
    return _positive("--normalise R", value)


def _start(text):
    try:
        values = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        values = ()
    if len(values) != 3 or not all(math.isfinite(v) for v in values):
        raise ValueError(f"--start {text}: expected three numbers N1,N2,S")
    return values


def _design(args, radius):
    from .design import PowerLawDesign
    from .family import TwoPowerDesign

    vary = tuple(v.strip() for v in str(args.vary).split(",") if v.strip())
    if args.family == "power-law":
        if args.start is not None:
            raise ValueError("--start: only with --family two-power (use --n for the power law)")
        n_min = 1.0 if args.n_min is None else float(args.n_min)
        return PowerLawDesign(vary=vary, normalise=radius, n_bounds=(n_min, float(args.n_max)))
    if radius is None:
        raise ValueError("--normalise none: the two-power family is defined through the normalisation point; give R=...")
    if vary != ("n",):
        raise ValueError(f"--vary {args.vary}: not with --family two-power (its variables are n1, n2, s)")
    n_min = 1.5 if args.n_min is None else float(args.n_min)
    start = None if args.start is None else _start(args.start)
    if start is not None and not (n_min <= start[0] < start[1] <= args.n_max and 0.0 <= start[2] <= 1.0):
        raise ValueError(f"--start {args.start}: need n-min <= n1 < n2 <= n-max and 0 <= s <= 1")
    return TwoPowerDesign(radius=radius, n_min=n_min, n_max=float(args.n_max), start=start)


def _scene(args, radius):
    import ehl_jax

    from .scene import default_scene, soft_scene

    common = dict(n=args.n, radius=radius or DEFAULTS["radius"], poisson=args.poisson, density=args.density,
                  viscosity=args.eta)
    if args.c_over_v is not None:
        if args.V is not None or args.mass is not None:
            raise ValueError("--c-over-v: sets V0 and m itself; not with --V or --mass")
        _positive("--c-over-v", args.c_over_v)
        return soft_scene(args.c_over_v, e_star=args.e_star, **common)
    speed = DEFAULTS["approach_speed"] if args.V is None else args.V
    scene = default_scene(approach_speed=speed, mass=args.mass, e_star=args.e_star, **common)
    if radius is None:
        k = args.k if args.k is not None else DEFAULTS["radius"] ** (args.n - 1.0)
        scene = ehl_jax.Scene(n=scene.n, k=k, approach_speed=scene.approach_speed, mass=scene.mass, e_star=scene.e_star,
                              viscosity=scene.viscosity, density=scene.density, poisson=scene.poisson)
    elif args.k is not None:
        raise ValueError("--k: not with --normalise (k follows n); give --normalise none to set k")
    return scene


def _check_loop(args) -> None:
    """The loop's numbers (``ehl_jax._checks``): bounds, weights, tolerances, counts."""
    from ehl_jax._checks import N_RANGE, check_count, check_in_range, check_nonnegative, check_positive

    # a config file's values bypass argparse's types and choices: check them here
    for flag, value, allowed in (("--family", args.family, FAMILIES), ("--optimizer", args.optimizer, OPTIMIZER_NAMES),
                                 ("--objective", args.objective, OBJECTIVE_NAMES)):
        if value not in allowed:
            raise ValueError(f"{flag}={value!r}: allowed are {', '.join(allowed)}")
    check_in_range("--n-max", args.n_max, *N_RANGE, closed=(True, True))
    if args.n_min is not None:
        check_in_range("--n-min", args.n_min, N_RANGE[0], float(args.n_max), closed=(True, False))
    for flag, attr in (("--w-bubble", "w_bubble"), ("--w-area", "w_area"), ("--ftol", "ftol"), ("--gtol", "gtol")):
        check_nonnegative(flag, getattr(args, attr))
    if args.objective == "combined" and float(args.w_bubble) == 0 and float(args.w_area) == 0:
        raise ValueError("--w-bubble 0 and --w-area 0: the combined objective needs a weight > 0")
    if args.lr is not None:
        check_positive("--lr", args.lr)
    check_count("--steps", args.steps, minimum=0)
    check_count("--max-retries", args.max_retries, minimum=0)
    check_count("--grid", args.grid, minimum=16)


def _setup(args):
    from ehl_jax._checks import check_config, check_memory, check_in_range
    from ehl_jax.io import check_writable_dir

    from .loop import numerics
    from .objectives import from_name

    _check_loop(args)
    check_writable_dir(args.out, "--out")
    radius = _normalise(args.normalise)
    design = _design(args, radius)
    for name in ("eta", "V", "density", "mass", "e_star", "k", "contact_threshold"):
        _positive(f"--{name.replace('_', '-')}", getattr(args, name))
    check_in_range("--poisson", args.poisson, -1.0, 0.5, closed=(False, True))
    lo, hi = design.n_bounds
    check_in_range("--n", args.n, 1.0, 16.0, closed=(True, True))
    if args.family == "power-law" and not lo <= args.n <= hi:
        raise ValueError(f"--n {args.n}: the initial exponent must lie in [{lo:g}, {hi:g}]")
    scene = _scene(args, radius)
    objective = from_name(args.objective, args.w_bubble, args.w_area, contact_threshold=args.contact_threshold)
    check_memory(args.grid, parameters=len(design.wrt()), name="--grid")
    grid, config = numerics(args.grid, not args.uniform, args.rtol, args.atol)
    check_config(config)
    return design, objective, scene, grid, config


def _describe(scene) -> str:
    import ehl_jax

    sc = ehl_jax.scales(scene)
    phi = float(ehl_jax.quasi_static_phi(scene)) if scene.density is not None else None
    lines = [
        f"scene: m={scene.mass:.4g} kg  E*={scene.e_star:.4g} Pa  eta={scene.viscosity:.4g} Pa s  V0={scene.approach_speed:.4g} m/s"
        + (f"  rho={scene.density:.4g} kg/m^3  nu={scene.poisson:g}" if scene.density is not None else ""),
        f"scene's power law: n={float(scene.n):.5g}  k={float(scene.k):.5g} m^(n-1)",
        f"scales: St={float(sc.stokes):.5g}  H={float(sc.height):.4g} m  L={float(sc.radius):.4g} m"
        + (f"  phi={phi:.3g}" + (" (> 0.1: quasi-static model doubtful)" if phi > 0.1 else "") if phi is not None else ""),
    ]
    return "\n".join(lines)


def _shape(params: dict) -> str:
    if "n1" in params:
        return f"n1={params['n1']:.5g} n2={params['n2']:.5g} s={params['s']:.4g}"
    return f"n={params['n']:.5g}"


def _prepare(args) -> None:
    """Before the first JAX import: the process on --cores cores (EHL_JAX_CORES, else one;
    ehl_jax._cores) and the persistent compilation cache on unless --no-cache or
    EHL_JAX_CACHE_DIR=off (ehl_jax._cache.prepare_cli)."""
    from ehl_jax._cache import prepare_cli
    from ehl_jax._cores import limit_cores

    limit_cores(getattr(args, "cores", None), name="--cores")
    prepare_cli(no_cache=args.no_cache)


def main(argv=None) -> int:
    try:
        args = _parse_args(argv)
    except _UsageError as exc:
        build_parser().print_usage(sys.stderr)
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

        from .loop import resume, run

        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ehl_jax.QuasiStaticWarning)
            if args.resume:
                from ehl_jax._checks import check_count

                history = resume(args.out, steps=check_count("--steps", args.steps, minimum=0),
                                 plots=not args.no_plots)
            else:
                design, objective, scene, grid, config = _setup(args)
                print(_describe(scene))
                if args.family == "two-power":
                    start = design.to_physical(design.initial(scene), scene)
                    print(f"family: two-power through the normalisation point, n1 >= {design.n_min:g}; "
                          f"start {_shape({k: float(v) for k, v in start.items()})}")
                print(f"objective: {objective.name} (minimised); vary {', '.join(design.names)}; "
                      f"{args.optimizer}, {args.steps} steps; grid {grid.n_cells} cells; out {args.out}")
                history = run(design, objective, scene, args.optimizer, learning_rate=args.lr, steps=args.steps,
                              ftol=args.ftol, gtol=args.gtol, max_retries=args.max_retries, grid=grid, config=config,
                              out=args.out, plots=not args.no_plots)
    except (ValueError, OSError) as exc:  # OSError: the run folder could not be written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    first, best = history.iterates[0], history.best
    print(f"initial: J={first['objective']:.6g} {_shape(first['params'])}; best: J={best['objective']:.6g} "
          f"{_shape(best['params'])} (iteration {best['iteration']}); {len(history.iterates) - 1} iterations; "
          f"wall {time.perf_counter() - started:.1f} s")
    print(f"wrote {history.out}/config.json, history.json, best.json" + ("" if args.no_plots else ", convergence.png, profiles.png"))
    return 1 if history.stop_reason.startswith("step_failed") else 0


def run() -> None:
    """The ``ehl-optimize`` script: ``main()``, then exit without the interpreter's teardown."""
    from ehl_jax.cli._main import exit_now

    exit_now(main())


if __name__ == "__main__":
    run()
