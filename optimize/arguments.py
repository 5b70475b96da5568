"""From the parsed ``ehl-optimize`` flags to the objects of a run: the design space, the scene,
the objective, constraints and numerics (``setup``), and the start scene's validity line.
ValueError naming the flag for a bad value. Imports the library only inside the functions (the
parser and its usage errors stay free of JAX)."""

from __future__ import annotations

import math

from ehl_jax._names import FLUID_NAMES
from ehl_jax._names import SCENE_DEFAULTS as DEFAULTS

from ._names import (
    AD_MODES,
    CROSS_CHECKS,
    FAMILIES,
    HOLDS,
    OBJECTIVE_NAMES,
    OPTIMIZER_NAMES,
)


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


def _radius(args) -> float | None:
    """The normalisation radius R [m] of the design (None: k free): --radius, or the old spelling
    --normalise R=... / none; --k alone frees k; else the hemisphere's R."""
    radius = getattr(args, "radius", None)
    if args.normalise is not None:
        if radius is not None:
            raise ValueError(
                f"--normalise {args.normalise} and --radius {radius:g}: give one "
                "(--normalise R=... is the old spelling of --radius)"
            )
        return _normalise(args.normalise)
    if radius is not None:
        return _positive("--radius", radius)
    return None if args.k is not None else DEFAULTS["radius"]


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
        raise ValueError(
            f"--profile {text}: the free form here is a Bernstein polynomial (monotone by construction, "
            "docs/model.md#profiles): use bernstein:P"
        )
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
        raise ValueError(
            f"--start {text}: weight {bad[0]!r} is not a finite number (the start profile would be NaN)"
        )
    return values


def _design(args, radius):
    from .bernstein import BernsteinDesign
    from .design import PowerLawDesign
    from .family import TwoPowerDesign

    vary = tuple(v.strip() for v in str(args.vary).split(",") if v.strip())
    family, weights = _profile_kind(args)
    if family == "bernstein":
        if radius is None:
            raise ValueError("--normalise none: bernstein:P needs the apex radius R; give --radius R")
        start = (-1.0,) if args.start is None else _weights_start(args.start)
        if len(start) not in (1, weights):
            raise ValueError(f"--start {args.start}: {len(start)} weights; give one or P = {weights}")
        for flag, value in (("--r-max", args.r_max), ("--bump-height", args.bump_height)):
            _positive(flag, value)
        return BernsteinDesign(
            n_weights=weights,
            radius=radius,
            r_max=float(args.r_max),
            height=float(args.bump_height),
            start=start,
        )
    if family == "power-law":
        if args.hold != "point" and radius is not None:
            n_min = 1.0 if args.n_min is None else float(args.n_min)
            return PowerLawDesign(
                vary=tuple(dict.fromkeys(vary + ("k",))), normalise=None, n_bounds=(n_min, float(args.n_max))
            )
        if args.start is not None:
            raise ValueError("--start: only with --family two-power (use --n for the power law)")
        n_min = 1.0 if args.n_min is None else float(args.n_min)
        return PowerLawDesign(vary=vary, normalise=radius, n_bounds=(n_min, float(args.n_max)))
    if radius is None:
        raise ValueError(
            "--normalise none (or --k): the two-power family is defined through the "
            "normalisation point; give --radius R"
        )
    if vary != ("n",):
        raise ValueError(f"--vary {args.vary}: not with --family two-power (its variables are n1, n2, s)")
    if args.hold != "point":
        raise ValueError(
            f"--hold {args.hold}: the two-power family holds the normalisation point; use --hold point"
        )
    n_min = 1.5 if args.n_min is None else float(args.n_min)
    start = None if args.start is None else _start(args.start)
    if start is not None and not (n_min <= start[0] <= start[1] <= args.n_max and 0.0 <= start[2] <= 1.0):
        raise ValueError(f"--start {args.start}: need n-min <= n1 < n2 <= n-max and 0 <= s <= 1")
    return TwoPowerDesign(radius=radius, n_min=n_min, n_max=float(args.n_max), start=start)


def _scene(args, radius):
    import ehl_jax

    from .scene import default_scene, soft_scene

    common = dict(
        n=args.n,
        radius=radius or DEFAULTS["radius"],
        poisson=args.poisson,
        density=args.density,
        viscosity=_viscosity(args),
    )
    if args.c_over_v is not None:
        if args.V is not None or args.mass is not None:
            raise ValueError("--c-over-v: sets V0 and m itself; not with --V or --mass")
        _positive("--c-over-v", args.c_over_v)
        return soft_scene(args.c_over_v, e_star=args.e_star, **common)
    speed = DEFAULTS["approach_speed"] if args.V is None else args.V
    scene = default_scene(approach_speed=speed, mass=args.mass, e_star=args.e_star, **common)
    if radius is not None and args.hold != "point" and _profile_kind(args)[0] == "power-law":
        from .design import normalised_k

        return ehl_jax.Scene(
            n=scene.n,
            k=float(normalised_k(args.n, radius)),
            approach_speed=scene.approach_speed,
            mass=scene.mass,
            e_star=scene.e_star,
            viscosity=scene.viscosity,
            density=scene.density,
            poisson=scene.poisson,
        )
    if radius is None:
        k = args.k if args.k is not None else DEFAULTS["radius"] ** (args.n - 1.0)
        scene = ehl_jax.Scene(
            n=scene.n,
            k=k,
            approach_speed=scene.approach_speed,
            mass=scene.mass,
            e_star=scene.e_star,
            viscosity=scene.viscosity,
            density=scene.density,
            poisson=scene.poisson,
        )
    elif args.k is not None:
        raise ValueError("--k: not with --radius (k follows n through the normalisation point); give one")
    return scene


def _check_loop(args) -> None:
    """The loop's numbers (``ehl_jax._checks``): bounds, weights, tolerances, counts."""
    from ehl_jax._checks import N_RANGE, check_count, check_in_range, check_nonnegative, check_positive

    # a config file's values bypass argparse's types and choices: check them here
    for flag, value, allowed in (
        ("--family", args.family, FAMILIES),
        ("--optimizer", args.optimizer, OPTIMIZER_NAMES),
        ("--objective", args.objective, OBJECTIVE_NAMES),
        ("--fluid", args.fluid or "air", FLUID_NAMES),
        ("--ad-mode", args.ad_mode, AD_MODES),
    ):
        if value not in allowed:
            raise ValueError(f"{flag}={value!r}: allowed are {', '.join(allowed)}")
    if args.film not in (None, "incompressible"):
        raise ValueError(
            f"--film {args.film}: the design loop solves the incompressible film (its "
            "gradients); the start scene's check says where the fluid needs another "
            "(simulate the design with ehl-jax simulate --profile DIR/profile.csv --film ...)"
        )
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
            raise ValueError(
                "--roughness and --contact-threshold: give one (the roughness is the threshold in metres)"
            )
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
        raise ValueError(
            "--resume: continues one run folder; not with --starts or --pareto (resume a start's folder)"
        )
    if args.workers is not None and args.pareto is None and args.starts == 1:
        raise ValueError("--workers: runs the starts or levels in parallel; give --starts K > 1 or --pareto")


def _max_steps(args, cells: int) -> int:
    """--max-steps, checked; when not given, the single-run commands' default for ``cells`` and
    --rtol (``ehl_jax._names.default_max_steps``)."""
    from ehl_jax._checks import check_count
    from ehl_jax._names import default_max_steps

    if args.max_steps is not None:
        return check_count("--max-steps", args.max_steps)
    return default_max_steps(cells, args.rtol)


def _setup(args):
    import diffrax

    from ehl_jax._checks import check_config, check_in_range, check_memory
    from ehl_jax.io import check_out_dir

    from .loop import numerics
    from .objectives import from_name
    from .problem import parse_constraint

    _check_loop(args)
    out = check_out_dir(args.out, "--out", overwrite=args.overwrite)  # before any compute
    constraints = tuple(parse_constraint(text) for text in (args.constraint or ()))
    if args.pareto is not None:
        from .multistart import parse_pareto

        parse_pareto(args.pareto)
    radius = _radius(args)
    args.clear_out = bool(args.overwrite and out.is_dir() and any(out.iterdir()))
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
    grid, config = numerics(
        choice["cells"],
        not args.uniform,
        args.rtol,
        args.atol,
        args.ad_mode,
        len(design.names),
        solver=args.solver,
        max_steps=_max_steps(args, choice["cells"]),
    )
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
    else the --fluid's (ehl_jax._operators.films.FLUIDS; air by default)."""
    if args.eta is not None:
        return args.eta
    from ehl_jax._operators.films import FLUIDS

    return FLUIDS[args.fluid or "air"].viscosity


def _validity(args, scene) -> tuple[str, list[str]]:
    """The fluid line and the model-validity warnings of the start scene (docs/model.md
    model.md#film-choice), from its groups alone (no run): the film chooser (``choose_film`` at accuracy
    0.01) for the --fluid (air when neither --fluid nor --eta is given; with --eta alone a gas or a
    liquid by the viscosity, without a mean free path) and the solid's phi^(6/5). The optimiser's
    film is the incompressible one: a warning with the numbers where the chooser wants another."""
    from ehl_jax._model.film_choice import choose_film, solid_inertia
    from ehl_jax._operators.films import FLUIDS, GAS_VISCOSITY, Fluid

    eta = float(scene.viscosity)
    name = args.fluid or ("air" if args.eta is None else None)
    if name is None:
        fluid, what = Fluid(eta, eta < GAS_VISCOSITY), f"--eta {eta:g} Pa s"
    else:
        known = FLUIDS[name]
        fluid = Fluid(eta, known.gas, known.mean_free_path, known.cavitation_pressure)
        what = f"--fluid {name}" if args.fluid else "the default fluid air"
    fluid = _with_properties(args, fluid)
    given = getattr(args, "ambient_pressure", None)
    ambient = {} if given is None else {"ambient_pressure": given}
    choice = choose_film(scene, fluid, **ambient)
    groups = choice.groups
    numbers = [f"P/p_atm={groups['pressure_over_ambient']:.3g}"]
    if "phi" in groups:
        numbers.insert(0, f"phi={groups['phi']:.3g}")
    if fluid.gas and fluid.mean_free_path is not None:
        numbers.append(f"Kn~{groups['knudsen_estimate']:.3g} at the neck")
    source = (
        ""
        if args.eta is None or name is None
        else f", eta from --eta (the fluid's {FLUIDS[name].viscosity:g})"
    )
    kind = "gas" if fluid.gas else "liquid"
    label = f"{name} ({kind}, " if name else f"unnamed {kind} (by --eta, "
    line = (
        f"fluid: {label}eta={eta:.4g} Pa s{source}): {', '.join(numbers)}; "
        f"film model it needs: {choice.film}" + (f" ({choice.slip} slip)" if choice.film == "gas" else "")
    )
    warns = []
    if choice.film != "incompressible":
        warns.append(
            f"{what}: the scene leaves the incompressible film the optimiser uses "
            f"(docs/model.md#film-choice): {choice.reason}"
        )
    if scene.density is not None:
        solid = solid_inertia(scene)
        if solid["level"] != "negligible":
            warns.append(f"--density {float(scene.density):g}: {solid['message']}")
    return line, warns


def _with_properties(args, fluid):
    """The fluid with --mean-free-path and --cavitation-pressure where given (checked)."""
    from ehl_jax._checks import check_nonnegative
    from ehl_jax._operators.films import Fluid

    path, cavitation = fluid.mean_free_path, fluid.cavitation_pressure
    if getattr(args, "mean_free_path", None) is not None:
        path = check_nonnegative("--mean-free-path", args.mean_free_path, "m")
    if getattr(args, "cavitation_pressure", None) is not None:
        cavitation = check_nonnegative("--cavitation-pressure", args.cavitation_pressure, "Pa, absolute")
    if getattr(args, "ambient_pressure", None) is not None:
        from ehl_jax._checks import check_positive

        check_positive("--ambient-pressure", args.ambient_pressure, "Pa")
    return Fluid(fluid.viscosity, fluid.gas, path, cavitation)


def _describe(scene) -> str:
    import ehl_jax

    sc = ehl_jax.scales(scene)
    phi = float(ehl_jax.quasi_static_phi(scene)) if scene.density is not None else None
    lines = [
        f"scene: m={scene.mass:.4g} kg  E*={scene.e_star:.4g} Pa  eta={scene.viscosity:.4g} Pa s  "
        f"V0={scene.approach_speed:.4g} "
        "m/s"
        + (f"  rho={scene.density:.4g} kg/m^3  nu={scene.poisson:g}" if scene.density is not None else ""),
        f"scene's power law: n={float(scene.n):.5g}  k={float(scene.k):.5g} m^(n-1)",
        f"scales: St={float(sc.stokes):.5g}  H={float(sc.height):.4g} m  L={float(sc.radius):.4g} m"
        + (
            f"  phi={phi:.3g}" + (" (> 0.1: quasi-static model doubtful)" if phi > 0.1 else "")
            if phi is not None
            else ""
        ),
    ]
    return "\n".join(lines)


def _shape(params: dict) -> str:
    if "n1" in params:
        return f"n1={params['n1']:.5g} n2={params['n2']:.5g} s={params['s']:.4g}"
    return f"n={params['n']:.5g}"
