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
names the numbers and the remedy, before any iteration) or a run folder that cannot be written
(``error: <message>`` on stderr, one line; every input is checked before any compute).

The design grid: --grid N cells, else ehl_jax.auto_resolution at the start's St for --accuracy
(default 0.02). Every record (history.json, best.json, pareto.json) has the smooth objective
("objective_smooth") beside the exact observables in SI ("exact"; optimize/exact.py).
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

# the names and defaults shared with the library (standard library modules: the parser imports no JAX)
from ehl_jax.cli._common import Parser, UsageError, add_process_flags, add_tolerance_flags, exit_now  # noqa: E402
from ehl_jax._names import FLUID_NAMES  # noqa: E402
from ehl_jax._names import SCENE_DEFAULTS as DEFAULTS  # noqa: E402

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


def _add_robust_arguments(group) -> None:
    """The flags of robust design and of the robustness check (an argparse group)."""
    group.add_argument("--robust", default=None, metavar="RANGES",
                       help="robust design: minimise the worst case over FIELD=LOW:HIGH ranges, comma-separated, of "
                            "scene fields (V, eta, m, e-star, E, rho, nu, or the Scene names approach_speed, "
                            "viscosity, ...), the constraints held at every sample (the box's corners and centre); "
                            "e.g. V=0.08:0.12,eta=0.8e-3:1.2e-3")
    group.add_argument("--robust-points", type=int, default=0, metavar="K",
                       help="--robust: K scrambled-Sobol samples besides the corners and the centre (default 0)")
    group.add_argument("--check-ranges", default=None, metavar="RANGES",
                       help="ranges of the robustness check after the run (default: the --robust ranges, else +-10 "
                            "%% of V and eta)")
    group.add_argument("--no-robustness-check", action="store_true",
                       help="skip the robustness check (robustness.json, robustness.png): the final design at the "
                            "corners and 8 Sobol points of the ranges, fragile when the objective moves > 3x")


def build_parser() -> argparse.ArgumentParser:
    p = Parser(prog="ehl-optimize", description="Gradient-based search for contact-maximising tip shapes (ehl_jax).")
    p.add_argument("--config", metavar="FILE", help="JSON or TOML file with the same fields as the flags")
    p.add_argument("--objective", choices=OBJECTIVE_NAMES, default="bubble",
                   help="bubble: minimise the bubble volume; contact: maximise the contact area (log-contact: as -ln A); combined: "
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
    p.add_argument("--profile", default=None, metavar="KIND",
                   help="power-law, two-power or bernstein:P (P >= 2 Bernstein weights on the apex parabola of "
                        "radius R, free form; overrides --family)")
    p.add_argument("--start", default=None, metavar="N1,N2,S",
                   help="initial (n1, n2, s) of the two-power family (default n-min, 4, 0.5); for bernstein:P one "
                        "weight or P weights (default -1)")
    p.add_argument("--r-max", type=float, default=2e-3, help="bernstein: radius [m] where the bumps end (default 2e-3)")
    p.add_argument("--bump-height", type=float, default=5e-5, help="bernstein: height scale h [m] of the bumps (default 5e-5)")
    p.add_argument("--hold", default="point", choices=HOLDS,
                   help="held quantity: point (the normalisation point, by reparametrisation; bernstein: f(R/sqrt 5) "
                        "by an equality), footprint (the dry footprint radius at the peak load) or volume (the tip "
                        "volume), both by an equality constraint at the start value (default point)")
    p.add_argument("--constraint", action="append", default=None, metavar="NAME<=LEVEL",
                   help="a constraint on a design observable in SI units, repeatable: p_peak [Pa], bubble_volume "
                        "[m^3], contact_area [m^2], footprint_radius [m], tip_volume [m^3]; <= or >=")
    p.add_argument("--roughness", type=float, default=None,
                   help="roughness [m]: the contact area counts where the end gap is below it (the contact threshold)")
    p.add_argument("--n-min", type=float, default=None,
                   help="lower bound of n; for two-power the tip-sharpness bound on n1 (default 1; two-power 1.5)")
    p.add_argument("--n-max", type=float, default=16.0, help="upper bound of n (default 16)")
    p.add_argument("--k", type=float, default=None, help="initial k [m^(n-1)] without normalisation (default R)")
    scene = p.add_argument_group("scene (SI; default: the elastomer hemisphere in air)")
    scene.add_argument("--mass", type=float, default=None, help="mass [kg] (default (2/3) pi rho R^3)")
    scene.add_argument("--e-star", type=float, default=None, help="E* [Pa] (default E/(1 - nu^2), E = 1.1 MPa)")
    scene.add_argument("--fluid", choices=FLUID_NAMES, default=None,
                       help="the film fluid at 20 C: its viscosity (unless --eta) and the model-validity check of the "
                            "start scene (phi, P/p_atm, Kn at the neck; a warning where the incompressible film the "
                            "optimiser uses does not hold) (default air)")
    scene.add_argument("--eta", type=float, default=None,
                       help="film viscosity [Pa s]; overrides the --fluid's (default the fluid's, air: 1.81e-5)")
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
    loop.add_argument("--gtol", type=float, default=1e-3,
                      help="KKT stationarity tolerance, relative projected gradient (default 1e-3)")
    loop.add_argument("--ctol", type=float, default=5e-3, help="relative violation and complementarity tolerance (default 5e-3)")
    loop.add_argument("--inner-steps", type=int, default=15, help="iterations per multiplier update (default 15)")
    loop.add_argument("--max-retries", type=int, default=4, help="step halvings after a failed run (default 4)")
    loop.add_argument("--grid", type=int, default=None, metavar="N",
                      help="cells of the design grid (default: ehl_jax.auto_resolution at the start's St for "
                           "--accuracy)")
    loop.add_argument("--accuracy", type=float, default=DEFAULT_ACCURACY, metavar="A",
                      help=f"relative accuracy of the bubble volume the design grid is chosen for "
                           f"(default {DEFAULT_ACCURACY:g}; --grid overrides)")
    add_tolerance_flags(loop)
    loop.add_argument("--ad-mode", choices=AD_MODES, default="auto",
                      help=f"AD mode of the gradients: forward, reverse, or auto (default: reverse from {REVERSE_FROM} "
                           "design parameters on, the cheaper there: benchmarks/design_cost.py)")
    loop.add_argument("--no-plots", action="store_true", help="skip the figures (convergence, profiles, sensitivity)")
    post = p.add_argument_group("outputs of a finished run")
    post.add_argument("--cross-check", choices=CROSS_CHECKS, default=None,
                      help="slsqp: solve the same problem with scipy SLSQP on the same exact gradients from the same "
                           "start; both optima, their distance and KKT numbers in best.json and summary.json")
    post.add_argument("--no-verify", action="store_true",
                      help="skip the re-run of the best design on --verify-cells cells at rtol 1e-7")
    post.add_argument("--verify-cells", type=int, default=400, metavar="N",
                      help="cells of the verification re-run (default 400)")
    post.add_argument("--no-sensitivity", action="store_true",
                      help="skip the sensitivity map dJ/df(r) (sensitivity.csv, sensitivity.png)")
    post.add_argument("--starts", type=int, default=1, metavar="K",
                      help="K starts spread over the box (a Halton design; the first is the given start), one run "
                           "folder each under --out, the spread of the optima in multistart.json (default 1)")
    post.add_argument("--pareto", default=None, metavar="NAME:L1,L2,...",
                      help="epsilon-constraint sweep: one run per level of the constraint NAME<=L (e.g. "
                           "p_peak:50e3,75e3,100e3), pareto.json and pareto.png under --out")
    post.add_argument("--workers", type=int, default=None, metavar="K",
                      help="run the starts or levels on a local Dask cluster of K workers (default: serially here)")

    _add_robust_arguments(p.add_argument_group("robust design and the robustness check"))
    p.add_argument("--out", default=DEFAULT_OUT, metavar="DIR", help=f"run folder (default {DEFAULT_OUT})")
    p.add_argument("--resume", action="store_true", help="continue the run in --out for --steps more iterations")
    add_process_flags(p)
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


def _profile_kind(args) -> tuple[str, int | None]:
    """(family, P) of --profile (or --family)."""
    text = args.family if args.profile is None else str(args.profile)
    if text.startswith("bspline"):
        raise ValueError(f"--profile {text}: the free form here is a Bernstein polynomial (monotone by construction, "
                         "docs/model.md section 13): use bernstein:P")
    if text == "bernstein" or text.startswith("bernstein:"):
        _, _, count = text.partition(":")
        try:
            weights = int(count)
        except ValueError:
            raise ValueError(f"--profile {text}: expected bernstein:P with an integer P >= 2") from None
        if weights < 2:
            raise ValueError(f"--profile {text}: P = {weights}; need P >= 2 weights")
        return "bernstein", weights
    if text not in FAMILIES:
        raise ValueError(f"--profile {text}: allowed are power-law, two-power, bernstein:P")
    return text, None


def _weights_start(text):
    try:
        values = tuple(float(v) for v in str(text).split(","))
    except ValueError:
        raise ValueError(f"--start {text}: expected one weight or P weights (numbers)") from None
    bad = [v for v in values if not math.isfinite(v)]
    if bad:
        raise ValueError(f"--start {text}: weight {bad[0]!r} is not a finite number (the start profile would be NaN)")
    return values


def _design(args, radius):
    from .bernstein import BernsteinDesign
    from .design import PowerLawDesign
    from .family import TwoPowerDesign

    vary = tuple(v.strip() for v in str(args.vary).split(",") if v.strip())
    family, weights = _profile_kind(args)
    if family == "bernstein":
        if radius is None:
            raise ValueError("--normalise none: bernstein:P needs the apex radius R; give R=...")
        start = (-1.0,) if args.start is None else _weights_start(args.start)
        if len(start) not in (1, weights):
            raise ValueError(f"--start {args.start}: {len(start)} weights; give one or P = {weights}")
        for flag, value in (("--r-max", args.r_max), ("--bump-height", args.bump_height)):
            _positive(flag, value)
        return BernsteinDesign(n_weights=weights, radius=radius, r_max=float(args.r_max), height=float(args.bump_height),
                               start=start)
    if family == "power-law":
        if args.hold != "point" and radius is not None:
            n_min = 1.0 if args.n_min is None else float(args.n_min)
            return PowerLawDesign(vary=tuple(dict.fromkeys(vary + ("k",))), normalise=None, n_bounds=(n_min, float(args.n_max)))
        if args.start is not None:
            raise ValueError("--start: only with --family two-power (use --n for the power law)")
        n_min = 1.0 if args.n_min is None else float(args.n_min)
        return PowerLawDesign(vary=vary, normalise=radius, n_bounds=(n_min, float(args.n_max)))
    if radius is None:
        raise ValueError("--normalise none: the two-power family is defined through the normalisation point; give R=...")
    if vary != ("n",):
        raise ValueError(f"--vary {args.vary}: not with --family two-power (its variables are n1, n2, s)")
    if args.hold != "point":
        raise ValueError(f"--hold {args.hold}: the two-power family holds the normalisation point; use --hold point")
    n_min = 1.5 if args.n_min is None else float(args.n_min)
    start = None if args.start is None else _start(args.start)
    if start is not None and not (n_min <= start[0] <= start[1] <= args.n_max and 0.0 <= start[2] <= 1.0):
        raise ValueError(f"--start {args.start}: need n-min <= n1 < n2 <= n-max and 0 <= s <= 1")
    return TwoPowerDesign(radius=radius, n_min=n_min, n_max=float(args.n_max), start=start)


def _scene(args, radius):
    import ehl_jax

    from .scene import default_scene, soft_scene

    common = dict(n=args.n, radius=radius or DEFAULTS["radius"], poisson=args.poisson, density=args.density,
                  viscosity=_viscosity(args))
    if args.c_over_v is not None:
        if args.V is not None or args.mass is not None:
            raise ValueError("--c-over-v: sets V0 and m itself; not with --V or --mass")
        _positive("--c-over-v", args.c_over_v)
        return soft_scene(args.c_over_v, e_star=args.e_star, **common)
    speed = DEFAULTS["approach_speed"] if args.V is None else args.V
    scene = default_scene(approach_speed=speed, mass=args.mass, e_star=args.e_star, **common)
    if radius is not None and args.hold != "point" and _profile_kind(args)[0] == "power-law":
        from .design import normalised_k

        return ehl_jax.Scene(n=scene.n, k=float(normalised_k(args.n, radius)), approach_speed=scene.approach_speed,
                             mass=scene.mass, e_star=scene.e_star, viscosity=scene.viscosity, density=scene.density,
                             poisson=scene.poisson)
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
                                 ("--objective", args.objective, OBJECTIVE_NAMES),
                                 ("--fluid", args.fluid or "air", FLUID_NAMES), ("--ad-mode", args.ad_mode, AD_MODES)):
        if value not in allowed:
            raise ValueError(f"{flag}={value!r}: allowed are {', '.join(allowed)}")
    check_in_range("--n-max", args.n_max, *N_RANGE, closed=(True, True))
    if args.n_min is not None:
        check_in_range("--n-min", args.n_min, N_RANGE[0], float(args.n_max), closed=(True, False))
    for flag, attr in (("--w-bubble", "w_bubble"), ("--w-area", "w_area")):
        check_nonnegative(flag, getattr(args, attr))
    for flag, attr in (("--ftol", "ftol"), ("--gtol", "gtol"), ("--ctol", "ctol")):
        check_positive(flag, getattr(args, attr))
    check_count("--inner-steps", args.inner_steps, minimum=1)
    if args.hold not in HOLDS:
        raise ValueError(f"--hold={args.hold!r}: allowed are {', '.join(HOLDS)}")
    if args.roughness is not None:
        check_positive("--roughness", args.roughness, "m")
        if args.contact_threshold is not None:
            raise ValueError("--roughness and --contact-threshold: give one (the roughness is the threshold in metres)")
    if args.objective == "combined" and float(args.w_bubble) == 0 and float(args.w_area) == 0:
        raise ValueError("--w-bubble 0 and --w-area 0: the combined objective needs a weight > 0")
    if args.lr is not None:
        check_positive("--lr", args.lr)
    check_count("--steps", args.steps, minimum=0)
    check_count("--max-retries", args.max_retries, minimum=0)
    if args.grid is not None:
        check_count("--grid", args.grid, minimum=16)
    check_positive("--accuracy", args.accuracy)
    if not float(args.accuracy) < 1.0:
        raise ValueError(f"--accuracy={args.accuracy!r}: a relative accuracy must be < 1 (0.02 is 2 %)")
    check_count("--verify-cells", args.verify_cells, minimum=16)
    check_count("--starts", args.starts, minimum=1)
    if args.cross_check not in (None, *CROSS_CHECKS):
        raise ValueError(f"--cross-check={args.cross_check!r}: allowed are {', '.join(CROSS_CHECKS)}")
    if args.workers is not None:
        check_count("--workers", args.workers, minimum=1)
    if args.pareto is not None and args.starts > 1:
        raise ValueError("--pareto and --starts: give one (each level runs from the given start)")
    if args.resume and (args.pareto is not None or args.starts > 1):
        raise ValueError("--resume: continues one run folder; not with --starts or --pareto (resume a start's folder)")
    if args.workers is not None and args.pareto is None and args.starts == 1:
        raise ValueError("--workers: runs the starts or levels in parallel; give --starts K > 1 or --pareto")


def _setup(args):
    import diffrax
    from ehl_jax._checks import check_config, check_memory, check_in_range
    from ehl_jax.io import check_writable_dir

    from .loop import numerics
    from .objectives import from_name

    from .problem import parse_constraint

    _check_loop(args)
    check_writable_dir(args.out, "--out")
    constraints = tuple(parse_constraint(text) for text in (args.constraint or ()))
    if args.pareto is not None:
        from .multistart import parse_pareto

        parse_pareto(args.pareto)
    radius = _normalise(args.normalise)
    design = _design(args, radius)
    for name in ("eta", "V", "density", "mass", "e_star", "k", "contact_threshold"):
        _positive(f"--{name.replace('_', '-')}", getattr(args, name))
    check_in_range("--poisson", args.poisson, -1.0, 0.5, closed=(False, True))
    lo, hi = getattr(design, "n_bounds", (1.0, 16.0))
    check_in_range("--n", args.n, 1.0, 16.0, closed=(True, True))
    if _profile_kind(args)[0] == "power-law" and not lo <= args.n <= hi:
        raise ValueError(f"--n {args.n}: the initial exponent must lie in [{lo:g}, {hi:g}]")
    scene = _scene(args, radius)
    threshold = args.roughness if args.roughness is not None else args.contact_threshold
    objective = from_name(args.objective, args.w_bubble, args.w_area, contact_threshold=threshold)
    choice = _grid_choice(args, design, scene)
    grid, config = numerics(choice["cells"], not args.uniform, args.rtol, args.atol, args.ad_mode,
                            len(design.names))
    forward = isinstance(config.adjoint, diffrax.ForwardMode)
    check_memory(grid.n_cells, parameters=len(design.names) if forward else 0, name="--grid")
    check_config(config)
    args.grid_choice = choice
    return design, objective, scene, grid, config, constraints


def _grid_choice(args, design, scene) -> dict:
    """The design grid: --grid where given, else ehl_jax.auto_resolution at the start's St for
    --accuracy (optimize.loop.design_grid)."""
    from .loop import design_grid

    if args.grid is not None:
        return {"cells": int(args.grid), "rule": "given"}
    return design_grid(design.scene(design.initial(scene), scene), float(args.accuracy))


def _viscosity(args) -> float:
    """eta [Pa s]: --eta where given (it overrides the --fluid's, as in ``ehl-jax simulate``),
    else the --fluid's (ehl_jax._films.FLUIDS; air by default)."""
    if args.eta is not None:
        return args.eta
    from ehl_jax._films import FLUIDS

    return FLUIDS[args.fluid or "air"].viscosity


def _validity(args, scene) -> tuple[str, list[str]]:
    """The fluid line and the model-validity warnings of the start scene (docs/model.md
    section 21), from its groups alone (no run): the film chooser (``choose_film`` at accuracy
    0.01) for the --fluid (air when neither --fluid nor --eta is given; with --eta alone a gas or a
    liquid by the viscosity, without a mean free path) and the solid's phi^(6/5). The optimiser's
    film is the incompressible one: a warning with the numbers where the chooser wants another."""
    from ehl_jax._films import FLUIDS, Fluid
    from ehl_jax._model_choice import choose_film, solid_inertia
    from ehl_jax._simulate import GAS_VISCOSITY

    eta = float(scene.viscosity)
    name = args.fluid or ("air" if args.eta is None else None)
    if name is None:
        fluid, what = Fluid(eta, eta < GAS_VISCOSITY), f"--eta {eta:g} Pa s"
    else:
        known = FLUIDS[name]
        fluid = Fluid(eta, known.gas, known.mean_free_path, known.cavitation_pressure)
        what = f"--fluid {name}" if args.fluid else "the default fluid air"
    choice = choose_film(scene, fluid)
    groups = choice.groups
    numbers = [f"P/p_atm={groups['pressure_over_ambient']:.3g}"]
    if "phi" in groups:
        numbers.insert(0, f"phi={groups['phi']:.3g}")
    if fluid.gas and fluid.mean_free_path is not None:
        numbers.append(f"Kn~{groups['knudsen_estimate']:.3g} at the neck")
    source = "" if args.eta is None or name is None else f", eta from --eta (the fluid's {FLUIDS[name].viscosity:g})"
    kind = "gas" if fluid.gas else "liquid"
    label = f"{name} ({kind}, " if name else f"unnamed {kind} (by --eta, "
    line = (f"fluid: {label}eta={eta:.4g} Pa s{source}): {', '.join(numbers)}; "
            f"film model it needs: {choice.film}" + (f" ({choice.slip} slip)" if choice.film == "gas" else ""))
    warns = []
    if choice.film != "incompressible":
        warns.append(f"{what}: the scene leaves the incompressible film the optimiser uses "
                     f"(docs/model.md section 21): {choice.reason}")
    if scene.density is not None:
        solid = solid_inertia(scene)
        if solid["level"] != "negligible":
            warns.append(f"--density {float(scene.density):g}: {solid['message']}")
    return line, warns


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

        from .loop import resume, run

        from .loop import Outputs, exact_line, grid_line

        outputs = Outputs(cross_check=args.cross_check, verify_cells=None if args.no_verify else args.verify_cells,
                          sensitivity=not args.no_sensitivity, plots=not args.no_plots)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ehl_jax.QuasiStaticWarning)
            if args.resume:
                from ehl_jax._checks import check_count

                print(args.process)

                history = resume(args.out, steps=check_count("--steps", args.steps, minimum=0),
                                 plots=not args.no_plots, outputs=outputs)
            else:
                design, objective, scene, grid, config, constraints = _setup(args)
                print(_describe(scene))
                line, warns = _validity(args, scene)
                print(line)
                for text in warns:
                    print(f"warning: {text}", file=sys.stderr)
                if _profile_kind(args)[0] == "two-power":
                    start = design.to_physical(design.initial(scene), scene)
                    print(f"family: two-power through the normalisation point, n1 >= {design.n_min:g}; "
                          f"start {_shape({k: float(v) for k, v in start.items()})}")
                names = design.names if len(design.names) <= 4 else (f"{design.names[0]}..{design.names[-1]}",)
                print(args.process)
                print(f"objective: {objective.name} (minimised); vary {', '.join(names)}; hold {args.hold}; "
                      f"constraints: {', '.join(c.label for c in constraints) or 'none'}; "
                      f"{args.optimizer}, {args.steps} steps; {grid_line(args.grid_choice)}; out {args.out}")
                if args.pareto is not None or args.starts > 1:
                    return _many(args, design, objective, scene, grid, config, constraints, outputs, started)
                history = run(design, objective, scene, args.optimizer, constraints=constraints, hold=args.hold,
                              learning_rate=args.lr, steps=args.steps, inner_steps=args.inner_steps, ftol=args.ftol,
                              gtol=args.gtol, ctol=args.ctol, max_retries=args.max_retries, grid=grid, config=config,
                              out=args.out, plots=not args.no_plots, outputs=outputs, robust=robust,
                              accuracy=_accuracy(args))
        from .robustness import after_run

        after_run(history, args)
    except (ValueError, OSError) as exc:  # OSError: the run folder could not be written
        print(f"error: {exc}", file=sys.stderr)
        return 2
    first, best = history.iterates[0], history.best
    describe = history.problem.design.describe
    print(f"initial: J={first['objective']:.6g} {describe(first['params'])}; best: J={best['objective']:.6g} "
          f"{describe(best['params'])} (iteration {best['iteration']}); {len(history.iterates) - 1} iterations; "
          f"wall {time.perf_counter() - started:.1f} s")
    print(f"best, smooth objective J={best['objective']:.6g}; {exact_line(best)}")
    print(f"stop: {history.stop_reason}")
    print(f"wrote {history.out}/config.json, history.json, best.json, summary.json, profile.csv"
          + ("" if args.no_sensitivity else ", sensitivity.csv")
          + ("" if args.no_plots else ", convergence.png, profiles.png")
          + ("" if args.no_plots or args.no_sensitivity else ", sensitivity.png"))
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

    options = dict(optimizer=args.optimizer, learning_rate=args.lr, steps=args.steps, inner_steps=args.inner_steps,
                   ftol=args.ftol, gtol=args.gtol, ctol=args.ctol, max_retries=args.max_retries, grid=grid,
                   config=config, plots=not args.no_plots, accuracy=_accuracy(args))
    executor = None
    if args.workers is not None:
        from ehl_jax.distributed import DaskExecutor

        executor = DaskExecutor(args.workers, cache=not args.no_cache)
        print(f"executor: {executor.describe()}")
    try:
        if args.pareto is not None:
            name, levels = parse_pareto(args.pareto)
            result = run_pareto(design, objective, scene, name, levels, constraints=constraints, hold=args.hold,
                                out=args.out, executor=executor, outputs=outputs, **options)
            records = result["points"]
            print(f"pareto: {len(records)} levels of {name}; "
                  + "; ".join(f"{p['label']}: J={_num(p['objective'])} ({p['status']}"
                              + ("" if p["feasible"] else ", infeasible") + ")" for p in records))
            for p in records:
                print(f"  {p['label']}: smooth J={_num(p['objective'])}; {exact_line(p)}")
            print(f"wrote {args.out}/pareto.json" + ("" if args.no_plots else ", pareto.png")
                  + " and one run folder per level")
        else:
            result = run_starts(design, objective, scene, args.starts, constraints=constraints, hold=args.hold,
                                out=args.out, executor=executor, outputs=outputs, **options)
            records = result["starts"]
            sp = result["spread"]
            if sp["feasible_starts"]:
                print(f"multistart: {sp['feasible_starts']} of {len(records)} starts feasible; objective "
                      f"{sp['objective_min']:.6g} .. {sp['objective_max']:.6g} (relative spread "
                      f"{sp['objective_relative_spread']:.3g}); parameter spread "
                      + ", ".join(f"{k} {v:.3g}" for k, v in sp["params_spread"].items()) + f"; best {sp['best_start']}")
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
