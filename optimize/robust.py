"""Robust design over ranges of scene fields, and the robustness check of a finished design.

Ranges (``RobustRanges``, ``parse_ranges``): "V=0.08:0.12,eta=0.8e-3:1.2e-3", one LOW:HIGH
interval per scene field, LOW < HIGH, both physical. Field names: the CLI's scene flags (V or V0,
eta, mass or m, e-star, density or rho, poisson or nu, and E, the Young modulus, which sets E* =
E/(1 - nu^2) at the sample's nu) or the ``ehl_jax.Scene`` fields (approach_speed, viscosity,
mass, e_star, density, poisson, body_radius).

Robust design (``run_robust``; ``ehl-optimize --robust RANGES``): the worst case over the samples
s_i of the box (its 2^d corners and its centre, and ``points`` scrambled-Sobol points if asked),
in the epigraph form of P3 (docs/design_p3.md),

    minimise t   subject to   J(x; s_i) <= t   and   g(x; s_i) <= 0   for every sample i,

solved by the loop's augmented Lagrangian (lagrangian.py) on the design vector (x, t): one
``problem.Problem`` per sample, each on the grid pinned at its start scene, J calibrated at the
box centre (so J = 1 there at the start), the held quantity held at the centre. The run folder
is the loop's; best.json carries "robust": the ranges, the samples and the objective at each.

Robustness check (``robustness_check``; after every CLI run unless --no-robustness-check): the
final design simulated (``ehl_jax.simulate``, one plain run each, on its own grid) at the corners
of the ranges, ``CHECK_POINTS`` = 8 scrambled-Sobol points (seed ``CHECK_SEED``) and the design
point; default ranges +-10 % of the approach speed and the viscosity. It records the exact
trapped volume, the exact peak pressure and the contact areas of every sample, the constraint
residuals, and the spread of the objective quantity (the bubble volume for the bubble objective,
the contact area at the design's threshold for contact and log-contact, both for combined). A
design is fragile when that quantity's max/min over the samples exceeds ``FRAGILE_RATIO`` = 3,
a value below ``FLOOR_FRACTION`` of the objective's reference (its start value) counting as that
floor. robustness.json and robustness.png.
"""

from __future__ import annotations

import dataclasses
import itertools
import math
import re
import sys

import numpy as np

__all__ = [
    "CHECK_POINTS",
    "CHECK_SEED",
    "FIELD_ALIASES",
    "FRAGILE_RATIO",
    "RobustProblem",
    "RobustRanges",
    "default_ranges",
    "parse_ranges",
    "robustness_check",
    "run_robust",
]

FRAGILE_RATIO = 3.0
CHECK_POINTS = 8
CHECK_SEED = 20261222
FLOOR_FRACTION = 1e-3
DEFAULT_FRACTION = 0.1

# alias -> canonical field ("young" is E, turned into e_star = E / (1 - nu^2) in the scene)
FIELD_ALIASES = {
    "V": "approach_speed", "V0": "approach_speed", "approach_speed": "approach_speed",
    "eta": "viscosity", "viscosity": "viscosity",
    "m": "mass", "mass": "mass",
    "e_star": "e_star", "e-star": "e_star", "E*": "e_star",
    "E": "young", "young": "young",
    "rho": "density", "density": "density",
    "nu": "poisson", "poisson": "poisson",
    "body_radius": "body_radius", "body-radius": "body_radius",
}
SHORT = {"approach_speed": "V", "viscosity": "eta", "mass": "m", "e_star": "E*", "young": "E", "density": "rho",
         "poisson": "nu", "body_radius": "body_radius"}
UNITS = {"approach_speed": "m/s", "viscosity": "Pa s", "mass": "kg", "e_star": "Pa", "young": "Pa",
         "density": "kg/m^3", "poisson": "", "body_radius": "m"}
_ALLOWED = ("V (V0, approach_speed), eta (viscosity), m (mass), e-star (e_star, E*), E (Young modulus: E* = E/(1 - nu^2)), "
            "rho (density), nu (poisson), body_radius")
_ITEM = re.compile(r"^\s*([A-Za-z_*\-0-9]+)\s*=\s*([^:]*):(.*)$")


def _refuse(flag: str, text: str, why: str) -> ValueError:
    return ValueError(f"{flag} {text}: {why}")


def _check_interval(flag: str, item: str, field: str, lo: float, hi: float) -> None:
    if not (math.isfinite(lo) and math.isfinite(hi)):
        raise _refuse(flag, item, "the bounds must be finite numbers")
    if lo == hi:
        raise _refuse(flag, item, f"empty range ({lo:g} to {hi:g}); give LOW:HIGH with LOW < HIGH")
    if lo > hi:
        raise _refuse(flag, item, f"reversed range (low {lo:g} > high {hi:g}); give LOW:HIGH with LOW < HIGH")
    if field == "poisson":
        if not (-1.0 < lo and hi <= 0.5):
            raise _refuse(flag, item, "the Poisson ratio must lie in (-1, 0.5]")
    elif lo <= 0:
        raise _refuse(flag, item, f"{field} must be > 0 [{UNITS[field]}] over the whole range (low {lo:g})")


@dataclasses.dataclass(frozen=True)
class RobustRanges:
    """Intervals of scene fields: ``fields`` canonical names, ``lows``/``highs`` their bounds
    (SI), ``text`` how they were given (the CLI's string or "default ..."), ``flag`` the name
    used in error messages."""

    fields: tuple[str, ...]
    lows: tuple[float, ...]
    highs: tuple[float, ...]
    text: str = ""
    flag: str = "--robust"
    points: int = 0  # Sobol samples of the robust design besides the corners and the centre

    def __post_init__(self):
        if not self.fields:
            raise ValueError(f"{self.flag}: give at least one range FIELD=LOW:HIGH, e.g. V=0.08:0.12")
        if not (len(self.fields) == len(self.lows) == len(self.highs)):
            raise ValueError(f"{self.flag}: fields, lows and highs differ in length")
        seen = set()
        for name, lo, hi in zip(self.fields, self.lows, self.highs):
            item = f"{SHORT.get(name, name)}={lo:g}:{hi:g}"
            if name not in SHORT:
                raise _refuse(self.flag, item, f"unknown field {name!r}; allowed are {_ALLOWED}")
            if name in seen:
                raise _refuse(self.flag, item, f"{name} is given twice")
            seen.add(name)
            _check_interval(self.flag, item, name, float(lo), float(hi))
        if not (isinstance(self.points, int) and self.points >= 0):
            raise ValueError(f"{self.flag}: points={self.points!r}; need an integer >= 0")
        if {"young", "e_star"} <= seen:
            raise ValueError(f"{self.flag}: give E (Young modulus) or e_star, not both")

    @property
    def dimension(self) -> int:
        return len(self.fields)

    def centre(self) -> dict:
        return {f: 0.5 * (lo + hi) for f, lo, hi in zip(self.fields, self.lows, self.highs)}

    def at(self, u) -> dict:
        """The field values at the unit-cube point u (0: low, 1: high)."""
        return {f: lo + float(ui) * (hi - lo) for f, lo, hi, ui in zip(self.fields, self.lows, self.highs, u)}

    def corners(self) -> list[dict]:
        return [self.at(u) for u in itertools.product((0.0, 1.0), repeat=self.dimension)]

    def space_filling(self, count: int, seed: int = CHECK_SEED) -> list[dict]:
        """``count`` points of a scrambled Sobol sequence (scipy.stats.qmc, fixed seed)."""
        if count <= 0:
            return []
        from scipy.stats import qmc

        sampler = qmc.Sobol(self.dimension, scramble=True, rng=np.random.default_rng(seed))
        with np.errstate(all="ignore"):
            import warnings

            with warnings.catch_warnings():
                warnings.simplefilter("ignore")  # "balance properties" for a count not a power of 2
                points = sampler.random(count)
        return [self.at(u) for u in points]

    def design_samples(self) -> list[dict]:
        """The samples of the robust design: the corners, the centre, ``points`` Sobol points."""
        return self.corners() + [self.centre()] + self.space_filling(self.points)

    def scene_at(self, scene, values: dict):
        """``scene`` with the sampled fields put in (E as e_star = E / (1 - nu^2))."""
        import ehl_jax

        fields = {name: getattr(scene, name) for name in ("approach_speed", "mass", "e_star", "viscosity", "density",
                                                          "poisson", "body_radius")}
        for name, value in values.items():
            if name != "young":
                fields[name] = float(value)
        if "young" in values:
            fields["e_star"] = float(values["young"]) / (1.0 - float(fields["poisson"]) ** 2)
        return ehl_jax.Scene(scene.profile, fields["approach_speed"], fields["mass"], fields["e_star"],
                             fields["viscosity"], fields["density"], fields["poisson"], body_radius=fields["body_radius"])

    def describe(self) -> str:
        return ", ".join(f"{SHORT[f]}={lo:.4g}:{hi:.4g}" for f, lo, hi in zip(self.fields, self.lows, self.highs))

    def to_dict(self) -> dict:
        return {"text": self.text, "ranges": {f: [lo, hi] for f, lo, hi in zip(self.fields, self.lows, self.highs)},
                "units": {f: UNITS[f] for f in self.fields}, "points": self.points}

    @classmethod
    def from_dict(cls, data: dict) -> RobustRanges:
        items = data["ranges"]
        return cls(tuple(items), tuple(float(v[0]) for v in items.values()), tuple(float(v[1]) for v in items.values()),
                   data.get("text", ""), points=int(data.get("points", 0)))


def parse_ranges(text, flag: str = "--robust", points: int = 0) -> RobustRanges:
    """"V=0.08:0.12,eta=0.8e-3:1.2e-3" (or a mapping {"V": (0.08, 0.12)}) -> RobustRanges;
    a ValueError naming the flag, the item and what is allowed otherwise."""
    if isinstance(text, RobustRanges):
        return text if not points else dataclasses.replace(text, points=points)
    if isinstance(text, dict):
        items = [(str(k), v) for k, v in text.items()]
        pairs = []
        for key, value in items:
            try:
                lo, hi = (float(v) for v in value)
            except (TypeError, ValueError):
                raise _refuse(flag, f"{key}={value!r}", "expected a pair [LOW, HIGH] of numbers") from None
            pairs.append((key, lo, hi, f"{key}={lo:g}:{hi:g}"))
        source = ",".join(p[3] for p in pairs)
    else:
        source = str(text).strip()
        if not source:
            raise ValueError(f"{flag}: empty; give FIELD=LOW:HIGH[,FIELD=LOW:HIGH...], e.g. V=0.08:0.12")
        pairs = []
        for item in source.split(","):
            match = _ITEM.match(item)
            if not match:
                raise _refuse(flag, item.strip() or repr(item), "expected FIELD=LOW:HIGH, e.g. V=0.08:0.12")
            key, lo_text, hi_text = match.groups()
            try:
                lo, hi = float(lo_text), float(hi_text)
            except ValueError:
                raise _refuse(flag, item.strip(), "LOW and HIGH must be numbers") from None
            pairs.append((key, lo, hi, item.strip()))
    fields, lows, highs = [], [], []
    for key, lo, hi, item in pairs:
        if key not in FIELD_ALIASES:
            why = ("a design variable, not a scene field" if key in ("n", "k", "n1", "n2", "s")
                   else f"unknown field {key!r}")
            raise _refuse(flag, item, f"{why}; allowed are {_ALLOWED}")
        name = FIELD_ALIASES[key]
        if name in fields:
            raise _refuse(flag, item, f"{name} is given twice")
        _check_interval(flag, item, name, lo, hi)
        fields.append(name)
        lows.append(lo)
        highs.append(hi)
    return RobustRanges(tuple(fields), tuple(lows), tuple(highs), source, flag, points)


def default_ranges(scene, fraction: float = DEFAULT_FRACTION) -> RobustRanges:
    """+-``fraction`` of the scene's approach speed and viscosity."""
    v, eta = float(scene.approach_speed), float(scene.viscosity)
    return RobustRanges(("approach_speed", "viscosity"), (v * (1 - fraction), eta * (1 - fraction)),
                        (v * (1 + fraction), eta * (1 + fraction)), f"default: +-{fraction:.0%} of V and eta")


def _sample_text(values: dict) -> str:
    return ", ".join(f"{SHORT[k]}={v:.4g}" for k, v in values.items())


# --- the epigraph problem ---------------------------------------------------------------------
_CLASSES: dict = {}


def __getattr__(name):
    if name == "EpigraphDesign":
        return _epigraph_design_class()
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _epigraph_design_class():
    """EpigraphDesign, defined on first use (design.py imports JAX; the CLI's parser does not)."""
    if "epigraph" in _CLASSES:
        return _CLASSES["epigraph"]
    import jax.numpy as jnp

    from .design import AbstractDesign

    class _EpigraphDesign(AbstractDesign):
        """The design vector (x, t) of the epigraph form: ``inner``'s x and the bound t."""

        inner: AbstractDesign

        @property
        def names(self) -> tuple[str, ...]:
            return tuple(self.inner.names) + ("t",)

        @property
        def holds_point(self) -> bool:
            return bool(getattr(self.inner, "holds_point", False))

        def bounds(self):
            lo, hi = self.inner.bounds()
            return np.append(lo, -np.inf), np.append(hi, np.inf)

        def initial(self, scene):
            return np.append(self.inner.initial(scene), 0.0)

        def to_physical(self, x, scene) -> dict:
            x = jnp.asarray(x, jnp.float64)
            out = dict(self.inner.to_physical(x[:-1], scene))
            out["t"] = x[-1]
            return out

        def physical_scene(self, physical: dict, scene):
            return self.inner.physical_scene({k: v for k, v in physical.items() if k != "t"}, scene)

        def wrt(self):
            return self.inner.wrt()

        def describe(self, physical: dict) -> str:
            return f"{self.inner.describe(physical)} t={physical['t']:.5g}"

        def profile(self, physical: dict, r):
            return self.inner.profile(physical, r)

        def to_dict(self) -> dict:
            return {"family": "robust_epigraph", "inner": self.inner.to_dict()}

    _EpigraphDesign.__name__ = _EpigraphDesign.__qualname__ = "EpigraphDesign"
    _CLASSES["epigraph"] = _EpigraphDesign
    return _EpigraphDesign


@dataclasses.dataclass(frozen=True)
class RobustProblem:
    """The epigraph problem over the per-sample Problems (``problems[centre]`` carries the held
    quantity). Residual rows: each sample's constraints, the centre's held equalities, the
    epigraph rows J(x; s_i) - t, and the centre's held point."""

    design: object  # the EpigraphDesign
    problems: tuple
    samples: tuple  # the sampled field values, one dict a problem
    centre: int
    user_constraints: tuple = ()

    @property
    def base(self):
        return self.problems[self.centre]

    @property
    def objective(self):
        return self.base.objective

    @property
    def scene(self):
        return self.base.scene

    @property
    def grid(self):
        return self.base.grid

    @property
    def config(self):
        return self.base.config

    @property
    def model(self):
        return self.base.model

    @property
    def point_hold(self):
        return self.base.point_hold

    @property
    def extra(self):
        return self.base.extra

    @property
    def held(self) -> tuple:
        return tuple(self.base.constraints[len(self.user_constraints):])

    @property
    def constraints(self) -> tuple:
        return tuple(c for _ in self.problems for c in self.user_constraints) + self.held

    @property
    def labels(self) -> list[str]:
        out = [f"{c.label}@{i}" for i in range(len(self.problems)) for c in self.user_constraints]
        out += [c.label for c in self.held]
        out += [f"J@{i}<=t" for i in range(len(self.problems))]
        if self.point_hold:
            out.append(self.base.labels[-1])
        return out

    @property
    def equality(self) -> np.ndarray:
        s, m = len(self.problems), len(self.user_constraints)
        return np.array([False] * (s * m) + [True] * len(self.held) + [False] * s + ([True] if self.point_hold else []),
                        dtype=bool)

    def evaluate(self, z):
        from .lagrangian import Point

        z = np.asarray(z, dtype=np.float64)
        x, t = z[:-1], float(z[-1])
        d, rows = z.size, len(self.labels)
        points = []
        for p in self.problems:
            pt = p.evaluate(x)
            if not pt.ok:
                return Point(math.nan, np.full(d, math.nan), np.full(rows, math.nan), np.full((rows, d), math.nan),
                             pt.status, pt.message)
            points.append(pt)
        m = len(self.user_constraints)
        c, jac, values = [], [], {}
        labels = self.labels
        for i, pt in enumerate(points):
            for j, con in enumerate(self.user_constraints):
                c.append(pt.c[j])
                jac.append(np.append(pt.jac[j], 0.0))
                values[f"{con.label}@{i}"] = pt.extra["constraints"][con.label]
        base = points[self.centre]
        for j, con in enumerate(self.held):
            c.append(base.c[m + j])
            jac.append(np.append(base.jac[m + j], 0.0))
            values[con.label] = base.extra["constraints"][con.label]
        for i, pt in enumerate(points):
            c.append(pt.f - t)
            jac.append(np.append(pt.grad, -1.0))
            values[f"J@{i}"] = pt.f
        if self.point_hold:
            c.append(base.c[-1])
            jac.append(np.append(base.jac[-1], 0.0))
            values[labels[-1]] = base.extra["constraints"][labels[-1]]
        grad = np.zeros(d)
        grad[-1] = 1.0
        return Point(t, grad, np.array(c, dtype=np.float64), np.array(jac, dtype=np.float64).reshape(rows, d),
                     base.status, base.message, {"constraints": values})


def robust_problem(design, objective, scene, ranges: RobustRanges, constraints=(), hold: str = "point", *, grid=None,
                   config=None, hold_radius=None):
    """(RobustProblem, the calibrated objective): one Problem per sample of ``ranges``."""
    import ehl_jax

    from .loop import numerics, problem_of
    from .problem import Problem

    if "approach_speed" in ranges.fields and "approach_speed" in design.names:
        raise ValueError(f"{ranges.flag} V: the design varies V0 itself; drop V from the ranges or from --vary")
    default_grid, default_config = numerics()
    grid, config = grid or default_grid, config or default_config
    samples = ranges.design_samples()
    centre = 2 ** ranges.dimension
    constraints = tuple(constraints)
    x0 = design.initial(scene)
    scenes = [design.scene(x0, ranges.scene_at(scene, s)) for s in samples]
    extra = tuple(dict.fromkeys(c.observable for c in constraints))
    if hold in ("footprint", "volume"):
        from .problem import HOLDS, Constraint

        extra = tuple(dict.fromkeys(extra + (Constraint(HOLDS[hold], "<=", 1.0).observable,)))
    models = [ehl_jax.scene_model(s, grid) for s in scenes]
    if not objective.calibrated:
        objective = objective.calibrate(scenes[centre], design.wrt(), grid=grid, config=config, extra=extra,
                                        model=models[centre])
    problems = []
    for i, (s, model) in enumerate(zip(scenes, models)):
        if i == centre:
            problems.append(problem_of(design, objective, s, constraints, hold, grid=grid, config=config,
                                       hold_radius=hold_radius, model=model))
        else:
            problems.append(Problem(design, objective, s, constraints, None, grid, config, model))
    epi = _epigraph_design_class()(design)
    return RobustProblem(epi, tuple(problems), tuple(samples), centre, constraints), objective


def run_robust(design, objective, scene, ranges, optimizer: str = "adam", *, constraints=(), hold: str = "point",
               hold_radius=None, learning_rate=None, steps: int = 40, inner_steps: int = 15, ftol: float = 1e-5,
               gtol: float = 1e-3, ctol: float = 5e-3, max_retries: int = 4, grid=None, config=None, out=None,
               plots: bool = True, log=print, outputs=None):
    """Minimise the worst case of ``objective`` over ``ranges`` (a RobustRanges or its text)
    with every constraint held at every sample (module docstring); the loop's History, whose
    objective is t and whose best iterate carries "robust" (the samples, J and the constraint
    values at each, the worst case). ``outputs.cross_check`` "slsqp" solves the same epigraph
    problem (x, t) by SLSQP from the same start (``loop.cross_check``); the sensitivity map and
    the fine re-run are not made for a robust run (the robustness check takes the last one's place)."""
    import time

    import jax.numpy as jnp

    from ehl_jax.io import atomic_dir, check_writable_dir

    from . import loop
    from .lagrangian import Settings, State, make_optimizer

    ranges = parse_ranges(ranges)
    lr = loop.check_settings(optimizer, learning_rate, steps, inner_steps, max_retries, ftol, gtol, ctol)
    log = log or (lambda s: None)
    started = time.perf_counter()
    default_grid, default_config = loop.numerics()
    grid, config = grid or default_grid, config or default_config
    if out is not None:
        out = check_writable_dir(out, "out")
        if (out / "history.json").exists():
            raise ValueError(f"out={str(out)!r}: holds a previous run; choose another folder")
    x0 = design.initial(scene)
    loop._check_start(design, x0, scene)
    scene = design.scene(x0, scene)
    problem, objective = robust_problem(design, objective, scene, ranges, constraints, hold, grid=grid, config=config,
                                        hold_radius=hold_radius)
    count, points = len(problem.samples), ranges.points
    log(f"robust: worst case over {count} samples of {ranges.describe()} ({2 ** ranges.dimension} corners, the "
        f"centre{f', {points} Sobol points' if points else ''}); epigraph variable t, "
        f"{len(problem.labels)} constraint rows")
    if optimizer == "adam":
        log("robust: note: Adam's constant step settles slowly on the epigraph rows; take --optimizer lbfgs, and "
            "--cross-check slsqp for a certificate with few design variables (docs/design.md, robust design)")
    settings = Settings(optimizer, learning_rate, steps, inner_steps, gtol, ctol, ftol, max_retries=max_retries)
    t0 = time.perf_counter()
    inner = [p.evaluate(x0) for p in problem.problems]
    bad = [(i, p) for i, p in enumerate(inner) if not p.ok]
    if bad:
        i, p = bad[0]
        raise ValueError(f"initial design at robust sample {i} ({_sample_text(problem.samples[i])}): the simulation "
                         f"ended in {p.status!r} ({p.message})")
    z0 = np.append(x0, max(p.f for p in inner))
    pt = problem.evaluate(z0)
    state = State(z0, pt, np.zeros(pt.c.size), settings.mu0, grad0=float(np.linalg.norm(pt.grad)))
    epi = problem.design
    lo, hi = epi.bounds()
    unit = objective.bubble_ref if objective.w_area == 0 else None
    first = {"iteration": 0, "outer": 0, "inner": 0, "objective": pt.f, "lagrangian": pt.f, "x": z0.tolist(),
             "gradient": pt.grad.tolist(), "gradient_norm": float(np.linalg.norm(pt.grad)),
             "projected_gradient_norm": float(np.linalg.norm(np.clip(z0 - pt.grad, lo, hi) - z0)),
             "residuals": pt.c.tolist(), "multipliers": state.lam.tolist(), "penalty": state.mu, "status": pt.status,
             "step_scale": 0.0, "rejected": [], "wall_s": time.perf_counter() - t0}
    iterates = [loop._enrich(first, problem, state, unit)]
    log(loop._line(iterates[0], epi))
    opt_state = make_optimizer(optimizer, learning_rate).init(jnp.asarray(z0))
    if out is not None:
        with atomic_dir(out, "out") as tmp:
            cfg = loop._config_dict(problem, optimizer, lr, settings, {"hold": hold})
            cfg["robust"] = {**ranges.to_dict(), "samples": list(problem.samples), "centre": problem.centre}
            loop._write_json(tmp / "config.json", cfg)
            loop._persist(tmp, iterates, opt_state, problem.equality, ctol)
    history = loop._loop(problem, settings, state, opt_state, out=out, log=log, iterates=iterates, started=started,
                         ctol=ctol)
    history.best["robust"] = robust_record(problem, history.best, ranges)
    rec = history.best["robust"]
    log(f"robust: worst-case J={rec['worst_case_objective']:.6g} at sample {rec['worst_sample']} "
        f"({_sample_text(problem.samples[rec['worst_sample']])}); J over the samples "
        f"{min(rec['sample_objectives']):.6g} .. {rec['worst_case_objective']:.6g}; t={rec['t']:.6g}")
    outputs = loop.Outputs(plots=plots) if outputs is None else dataclasses.replace(
        outputs, verify_cells=None, sensitivity=False)
    loop._finish(history, plots, log, outputs)
    return history


def robust_record(problem: RobustProblem, best: dict, ranges: RobustRanges) -> dict:
    """What best.json says of a robust run: ranges, samples, J and constraint values at each."""
    values = best.get("constraints") or {}
    objectives = [values.get(f"J@{i}", math.nan) for i in range(len(problem.samples))]
    finite = [v for v in objectives if v is not None and math.isfinite(v)]
    worst = max(finite) if finite else math.nan
    unit = problem.objective.bubble_ref if problem.objective.w_area == 0 else None
    rows = []
    for i, sample in enumerate(problem.samples):
        rows.append({"index": i, "kind": "corner" if i < problem.centre else ("centre" if i == problem.centre else "sobol"),
                     "values": sample, "objective": objectives[i],
                     "objective_physical": None if unit is None else objectives[i] * unit,
                     "constraints": {c.label: values.get(f"{c.label}@{i}") for c in problem.user_constraints}})
    return {**ranges.to_dict(), "form": "epigraph: minimise t s.t. J(x; s_i) <= t and g(x; s_i) <= 0 at every sample",
            "sample_count": len(problem.samples), "corners": 2 ** ranges.dimension, "sobol_points": ranges.points,
            "samples": rows, "sample_objectives": objectives, "worst_case_objective": worst,
            "worst_case_objective_physical": None if unit is None else worst * unit,
            "worst_sample": int(np.nanargmax(objectives)) if finite else None, "t": best["x"][-1]}


# --- the robustness check ---------------------------------------------------------------------
def _exact_area(model, h, sc, threshold: float) -> float:
    """The area [m^2] of the cells whose end gap is below ``threshold`` [m] (an indicator sum)."""
    faces = np.asarray(model.grid.faces, dtype=np.float64) * float(sc.radius)
    annuli = np.pi * (faces[1:] ** 2 - faces[:-1] ** 2)
    gap = np.asarray(h, dtype=np.float64) * float(sc.height)
    return float(np.sum(annuli[: gap.size][gap < threshold]))


def _one(scene, grid, config, threshold, constraints) -> dict:
    import warnings

    import ehl_jax

    row = {}
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the validity warnings of the samples: in the record instead
        try:
            res = ehl_jax.simulate(scene, grid=grid, config=config)
            # the cells of that run (its grid: scene_model builds the same), for the area at the threshold
            model = ehl_jax.scene_model(scene, grid) if threshold and scene.body_radius is None else None
        except (ValueError, RuntimeError) as exc:
            return {"status": "refused", "message": str(exc), "bubble_volume_m3": None, "p_peak_Pa": None,
                    "contact_area_m2": None, "contact_area_exact_m2": None, "contact_area_at_threshold_m2": None,
                    "constraints": {}}
    obs = res.observables
    nan = math.nan

    def num(name):
        value = getattr(obs, name, nan)
        return float(nan if value is None else value)

    sc = res.scales
    row.update(status=res.status, message=res.message, bubble_volume_m3=num("bubble_volume_physical"),
               bubble_volume_smooth_m3=num("bubble_volume_smooth_physical"), p_peak_Pa=num("p_peak_physical"),
               p_peak_smooth_Pa=num("p_peak_smooth_physical"), contact_area_m2=num("contact_area_physical"),
               contact_area_exact_m2=num("contact_area_exact_physical"),
               contact_area_at_threshold_m2=None if model is None else _exact_area(model, res.h, sc, threshold),
               stokes=float(sc.stokes))
    cons = {}
    for con in constraints:
        if con.name == "contact_area":
            value = row["contact_area_at_threshold_m2"] if threshold else row["contact_area_m2"]
        elif con.name == "bubble_volume":
            value = row["bubble_volume_m3"]
        elif con.name == "p_peak":
            value = row["p_peak_Pa"]
        else:
            value = num(con.observable)
        cons[con.label] = {"value": value, "residual": con.residual(value) if math.isfinite(value) else None}
    row["constraints"] = cons
    return row


def _subject(design_or_history, scene, objective, constraints, grid, config):
    """(design scene builder, nominal scene, objective, constraints, grid, config, params)."""
    import ehl_jax

    if hasattr(design_or_history, "problem") and hasattr(design_or_history, "best"):
        h = design_or_history
        problem = h.problem
        design = problem.design
        params = h.best["params"]
        base = problem.scene if scene is None else scene
        objective = problem.objective if objective is None else objective
        user = getattr(problem, "user_constraints", None)
        constraints = tuple(user if user is not None else problem.constraints) if constraints is None else constraints
        constraints = tuple(c for c in constraints if not c.equality)  # a held quantity is not checked
        return (lambda s: design.physical_scene(params, s)), base, objective, constraints, grid or problem.grid, \
            config or problem.config, params
    if isinstance(design_or_history, ehl_jax.Scene):
        profile = design_or_history.profile

        def build(s):
            return ehl_jax.Scene(profile, s.approach_speed, s.mass, s.e_star, s.viscosity, s.density, s.poisson,
                                 body_radius=s.body_radius)

        return build, (design_or_history if scene is None else scene), objective, tuple(constraints or ()), grid, \
            config, None
    try:
        design, params = design_or_history
    except (TypeError, ValueError):
        raise ValueError("robustness_check: give a History, a (design, params) pair or a Scene holding the design") \
            from None
    if scene is None:
        raise ValueError("robustness_check: a (design, params) pair needs the scene")
    if not isinstance(params, dict):
        params = design.floats(np.asarray(params, float), scene)
    return (lambda s: design.physical_scene(params, s)), scene, objective, tuple(constraints or ()), grid, config, params


def _scene_values(scene) -> dict:
    return {name: (None if getattr(scene, name) is None else float(getattr(scene, name)))
            for name in ("approach_speed", "mass", "e_star", "viscosity", "density", "poisson", "body_radius")}


def _quantities(objective) -> list[tuple[str, str, float | None]]:
    """(label, row key, reference) of the objective's quantities (the fragile rule's)."""
    if objective is None or objective.w_area == 0:
        return [("bubble_volume_m3", "bubble_volume_m3", None if objective is None else objective.bubble_ref)]
    key = "contact_area_at_threshold_m2" if objective.contact_threshold else "contact_area_m2"
    out = [("contact_area_m2", key, objective.area_ref)]
    if objective.w_bubble != 0:
        out.insert(0, ("bubble_volume_m3", "bubble_volume_m3", objective.bubble_ref))
    return out


def _spread(values, reference) -> dict:
    vals = [v for v in values if v is not None and math.isfinite(v)]
    if not vals:
        return {"min": None, "max": None, "ratio": None, "floor": None}
    lo, hi = min(vals), max(vals)
    floor = FLOOR_FRACTION * abs(reference) if reference else 0.0
    if hi <= floor:
        ratio = 1.0
    elif max(lo, floor) <= 0:
        ratio = math.inf
    else:
        ratio = hi / max(lo, floor)
    return {"min": lo, "max": hi, "ratio": ratio, "floor": floor}


def robustness_check(design_or_history, scene=None, ranges=None, *, objective=None, constraints=None, grid=None,
                     config=None, points: int = CHECK_POINTS, seed: int = CHECK_SEED, ctol: float = 5e-3, out=None,
                     plots: bool = True, log=None, warn=None) -> dict:
    """The robustness check of a final design (module docstring): a History (its best design,
    scene, objective, constraints and grid), a (design, params) pair with ``scene``, or a Scene
    holding the design. ranges: a RobustRanges or its text (default +-10 % of V and eta of the
    design's scene). Returns the record; with ``out`` writes robustness.json (and robustness.png
    with ``plots``). log: gets the summary line; warn (default log): each "warning: ..." line
    (fragile, a constraint broken at a sample, a failed sample)."""
    import time


    build, base, objective, constraints, grid, config, params = _subject(design_or_history, scene, objective,
                                                                         constraints, grid, config)
    if grid is None or config is None:
        from .loop import numerics

        g, c = numerics()
        grid, config = grid or g, config or c
    design_scene = build(base)
    ranges = default_ranges(design_scene) if ranges is None else parse_ranges(ranges, "--check-ranges")
    threshold = None if objective is None else objective.contact_threshold
    started = time.perf_counter()
    samples = [("design", {f: float(getattr(design_scene, f)) for f in ranges.fields if f != "young"})]
    if "young" in ranges.fields:
        samples[0][1]["young"] = float(design_scene.e_star) * (1.0 - float(design_scene.poisson) ** 2)
    samples += [("corner", s) for s in ranges.corners()]
    samples += [("sobol", s) for s in ranges.space_filling(points, seed)]
    rows = []
    for i, (kind, values) in enumerate(samples):
        # the sampled fields put into the design's scene (a design's params may carry V0 itself)
        sample_scene = design_scene if kind == "design" else ranges.scene_at(design_scene, values)
        row = {"index": i, "kind": kind, "values": values, "scene": _scene_values(sample_scene)}
        row.update(_one(sample_scene, grid, config, threshold, constraints))
        rows.append(row)
    quantities = _quantities(objective)
    ok = [r for r in rows if r["status"] in ("rebound", "contact")]
    spreads = {label: _spread([r[key] for r in ok], ref) for label, key, ref in quantities}
    broken = []
    for con in constraints:
        bad = [(r["index"], r["constraints"][con.label]["residual"]) for r in ok
               if r["constraints"][con.label]["residual"] is not None and r["constraints"][con.label]["residual"] > ctol]
        if bad:
            worst = max(bad, key=lambda b: b[1])
            broken.append({"constraint": con.label, "samples": [b[0] for b in bad], "worst_sample": worst[0],
                           "worst_residual": worst[1]})
    failed = [r["index"] for r in rows if r["status"] not in ("rebound", "contact")]
    ratio = max((s["ratio"] for s in spreads.values() if s["ratio"] is not None), default=None)
    fragile = ratio is not None and ratio > FRAGILE_RATIO
    design_row = rows[0]
    record = {
        "ranges": ranges.to_dict(), "method": "ehl_jax.simulate of the final design at each sample, its own grid",
        "grid_cells": grid.n_cells, "sample_count": len(rows), "corners": 2 ** ranges.dimension, "sobol_points": points,
        "sobol_seed": seed, "objective": None if objective is None else objective.name,
        "objective_quantities": {label: key for label, key, _ in quantities},
        "spread": spreads, "ratio": ratio, "fragile_ratio": FRAGILE_RATIO, "fragile": bool(fragile),
        "constraint_levels": {c.label: {"name": c.name, "sense": c.sense, "level": c.level} for c in constraints},
        "constraints_broken": broken, "failed_samples": failed, "p_peak_max_Pa": max(
            (r["p_peak_Pa"] for r in ok if r["p_peak_Pa"] is not None and math.isfinite(r["p_peak_Pa"])), default=None),
        "design_point": {k: design_row.get(k) for k in ("values", "status", "bubble_volume_m3", "p_peak_Pa",
                                                          "contact_area_m2", "contact_area_at_threshold_m2")},
        "params": params, "samples": rows, "wall_s": time.perf_counter() - started,
    }
    record["summary"] = summary_line(record)
    record["warnings"] = warning_lines(record)
    if out is not None:
        import json
        from pathlib import Path

        from ehl_jax.io import jsonable

        out = Path(out)
        tmp = out / "robustness.tmp"
        tmp.write_text(json.dumps(jsonable(record), indent=2))
        tmp.replace(out / "robustness.json")
        if plots:
            from .robust_plot import plot_robustness

            plot_robustness(record, out / "robustness.png")
    if log is not None:
        log(record["summary"])
    warn = warn or log
    if warn is not None:
        for text in record["warnings"]:
            warn(f"warning: {text}")
    return record


def summary_line(record: dict) -> str:
    parts = []
    for label, s in record["spread"].items():
        if s["min"] is None:
            parts.append(f"{label}: no successful sample")
        else:
            parts.append(f"{label} {s['min']:.4g} .. {s['max']:.4g} (max/min {s['ratio']:.3g})")
    p = record["p_peak_max_Pa"]
    return (f"robustness check over {record['sample_count']} samples of {record['ranges']['text']} "
            f"({record['corners']} corners, {record['sobol_points']} Sobol points, the design point): "
            + "; ".join(parts) + ("" if p is None else f"; peak pressure up to {p:.4g} Pa")
            + f"; {'FRAGILE' if record['fragile'] else 'not fragile'} (rule: max/min > {record['fragile_ratio']:g})")


def warning_lines(record: dict) -> list[str]:
    out = []
    if record["fragile"]:
        out.append(f"fragile design: the objective moves by {record['ratio']:.3g}x over the check ranges "
                   f"(more than {record['fragile_ratio']:g}x; robustness.json)")
    for b in record["constraints_broken"]:
        row = record["samples"][b["worst_sample"]]
        out.append(f"constraint {b['constraint']} broken at {len(b['samples'])} of {record['sample_count']} check "
                   f"samples (worst {b['worst_residual']:+.3g} relative, at {_sample_text(row['values'])})")
    if record["failed_samples"]:
        out.append(f"{len(record['failed_samples'])} check samples did not end in rebound or contact: "
                   f"{record['failed_samples']}")
    return out


# --- the CLI's hooks --------------------------------------------------------------------------
def check_arguments(args, design=None) -> RobustRanges | None:
    """The flags' values before any compute: the --robust ranges (None without), ValueErrors.
    A robust run makes no sensitivity map and no fine re-run (``run_robust``): their flags are
    set off here, so that the CLI's outputs and its "wrote" line say so."""
    from ehl_jax._checks import check_count

    check_count("--robust-points", args.robust_points, minimum=0)
    if args.check_ranges is not None:
        parse_ranges(args.check_ranges, "--check-ranges")
    if args.robust is None:
        if args.robust_points:
            raise ValueError("--robust-points: only with --robust")
        return None
    ranges = parse_ranges(args.robust, points=args.robust_points)
    for flag, clash in (("--resume", args.resume), ("--starts", args.starts > 1), ("--pareto", args.pareto)):
        if clash:
            raise ValueError(f"--robust: not with {flag}")
    if design is not None and "approach_speed" in ranges.fields and "approach_speed" in design.names:
        raise ValueError("--robust V: the design varies V0 itself; drop V from the ranges or from --vary")
    args.no_sensitivity = args.no_verify = True
    return ranges


def after_run(history, args, log=print) -> dict | None:
    """The CLI's robustness check of a finished run (None with --no-robustness-check)."""
    if args.no_robustness_check or history is None or history.out is None:
        return None
    ranges = args.check_ranges or args.robust
    ranges = None if ranges is None else parse_ranges(ranges, "--check-ranges")
    try:
        record = robustness_check(history, ranges=ranges, out=history.out, plots=not args.no_plots, log=log,
                                  warn=lambda text: print(text, file=sys.stderr), ctol=getattr(args, "ctol", 5e-3))
    except (ValueError, RuntimeError, OSError) as exc:  # the run's own outputs stand; say why the check is missing
        log(f"warning: robustness check not made: {exc}")
        return None
    log(f"wrote {history.out}/robustness.json" + ("" if args.no_plots else ", robustness.png"))
    return record
