"""What the computing commands of ``ehl-jax`` share beyond their flags (``_flags``): the scene
and film built from the flags through the library (``ehl_jax.film_for``, ``ehl_jax.validity``,
``ehl_jax.film_record``), the configurations, the summary's validity lines and the output
folder (standard library at the top: JAX comes in when a command runs)."""

from __future__ import annotations

import math
import re
import sys
import time
import warnings
from pathlib import Path

# the flags' names, one definition (ehl_jax._names)
from ehl_jax._names import (  # noqa: F401
    FILM_NAMES,
    FLUID_NAMES,
    SLIP_MODELS,
    SOLVER_NAMES,
    default_max_steps,
)

from ._flags import DEFAULT_GRID, DEFAULT_STOKES  # noqa: F401  (the commands' defaults)

# (flag, attribute of the parsed namespace, Scene field)
PHYSICAL_FLAGS = (
    ("--k", "k", "k"),
    ("--V", "V", "approach_speed"),
    ("--mass", "mass", "mass"),
    ("--e-star", "e_star", "e_star"),
    ("--eta", "eta", "viscosity"),
)


OPTIONAL_PHYSICAL_FLAGS = (
    ("--density", "density", "density"),
    ("--poisson", "poisson", "poisson"),
    ("--body-radius", "body_radius", "body_radius"),
)


_NEEDED = " ".join(flag for flag, _, _ in PHYSICAL_FLAGS)


def check_exponent(n):
    from ehl_jax._checks import check_exponent as check

    return check(n)


def check_positive(name, value):
    from ehl_jax._checks import check_positive as check

    return check(name, value)


def _exponent(args) -> float:
    return check_exponent(2.0 if args.n is None else args.n)


def _fluid_eta(args) -> None:
    """--fluid sets --eta where --eta is not given (every scene kind: --k, --radius, --profile)."""
    if getattr(args, "fluid", None) is not None and args.eta is None:
        from ehl_jax._operators.films import FLUIDS

        args.eta = FLUIDS[args.fluid].viscosity


def _radius_k(args) -> None:
    """--radius R: k = 5^(1 - n/2) R^(n-1) (ehl_jax.normalised_k), the tip through the
    normalisation point; not with --k."""
    radius = getattr(args, "radius", None)
    if radius is None:
        return
    if args.k is not None:
        raise ValueError(f"--radius {radius:g} and --k {args.k:g}: give one (with --radius, k follows n)")
    from ehl_jax._operators.profiles import normalised_k

    args.k = normalised_k(_exponent(args), check_positive("radius", radius))


def _scene(args):
    """The Scene of the physical flags, or None for a dimensionless run; ValueError on a mix."""
    import ehl_jax

    if getattr(args, "profile", None) is not None:
        _fluid_eta(args)
        return _tabulated_scene(args)
    _radius_k(args)
    given = [flag for flag, attr, _ in PHYSICAL_FLAGS if getattr(args, attr) is not None]
    optional = [flag for flag, attr, _ in OPTIONAL_PHYSICAL_FLAGS if getattr(args, attr) is not None]
    if args.stokes is not None and (given or optional):
        if getattr(args, "radius", None) is not None:
            given[0] = "--radius"
        raise ValueError(
            f"--stokes and {', '.join(given + optional)}: give either --stokes (dimensionless run) "
            "or the physical flags --k (or --radius) --V --mass --e-star --eta, not both"
        )
    if not given:
        if optional:
            raise ValueError(f"{', '.join(optional)}: only with a physical scene ({_NEEDED})")
        return None
    _fluid_eta(args)
    missing = [flag for flag, attr, _ in PHYSICAL_FLAGS if getattr(args, attr) is None]
    if missing:
        raise ValueError(
            f"{', '.join(missing)}: missing; a physical scene needs all of {_NEEDED} "
            "(--k may come from --radius, --eta from --fluid)"
        )
    fields = {
        field: check_positive(flag.lstrip("-"), getattr(args, attr)) for flag, attr, field in PHYSICAL_FLAGS
    }
    return ehl_jax.Scene(n=_exponent(args), **fields, **_solid(args))


def _solid(args) -> dict:
    fields = {}
    if args.density is not None:
        fields["density"] = check_positive("density", args.density)
    if args.poisson is not None:
        if not (math.isfinite(args.poisson) and -1.0 < args.poisson <= 0.5):
            raise ValueError(f"poisson={args.poisson!r}: must lie in (-1, 0.5]")
        fields["poisson"] = args.poisson
    if getattr(args, "body_radius", None) is not None:
        fields["body_radius"] = check_positive("body_radius", args.body_radius)
    return fields


def _tabulated_scene(args):
    """A Scene with the tabulated profile of --profile and the material flags (no --n, --k, --radius,
    --stokes)."""
    import ehl_jax
    from ehl_jax.io import read_profile_csv

    values = (
        ("--n", args.n),
        ("--k", args.k),
        ("--radius", getattr(args, "radius", None)),
        ("--stokes", args.stokes),
    )
    clash = [flag for flag, value in values if value is not None]
    if clash:
        raise ValueError(
            f"--profile and {', '.join(clash)}: the table is the tip; give the material flags only"
        )
    needed = [item for item in PHYSICAL_FLAGS if item[0] != "--k"]
    missing = [flag for flag, attr, _ in needed if getattr(args, attr) is None]
    if missing:
        raise ValueError(
            f"{', '.join(missing)}: missing; a tabulated scene needs all of --V --mass --e-star "
            "--eta (--eta may come from --fluid)"
        )
    fields = {field: check_positive(flag.lstrip("-"), getattr(args, attr)) for flag, attr, field in needed}
    return ehl_jax.Scene(read_profile_csv(args.profile), **fields, **_solid(args))


# the flags of the film (attribute, ehl_jax.film_for keyword)
FILM_FLAGS = (
    ("--fluid", "fluid"),
    ("--film", "film"),
    ("--ambient-pressure", "ambient_pressure"),
    ("--mean-free-path", "mean_free_path"),
    ("--cavitation-pressure", "cavitation_pressure"),
    ("--slip", "slip"),
)
_NAMES = "|".join(attr for _, attr in FILM_FLAGS)
_PARAMETER = re.compile(r"\b(" + _NAMES + r")(?:=('([^']*)'|[^\s:;,)]+)|(?=:))")


def as_flags(message: str) -> str:
    """A message of ``ehl_jax.film_for`` in the command line's words: ``film='gas'`` becomes
    ``--film gas``, ``mean_free_path:`` ``--mean-free-path:``."""

    def flag(match):
        name = "--" + match[1].replace("_", "-")
        if match[2] is None:
            return name
        return f"{name} {match[3] if match[3] is not None else match[2]}"

    return _PARAMETER.sub(flag, message)


def film_keywords(args) -> dict:
    """The film flags given, as keywords of ``ehl_jax.film_for``."""
    return {attr: getattr(args, attr) for _, attr in FILM_FLAGS if getattr(args, attr, None) is not None}


def _film(args, scene, bounce: bool = False):
    """The ``ehl_jax.FilmSpec`` of the fluid and film flags (``ehl_jax.film_for`` at --accuracy,
    default 0.01); None without them. ValueError naming the flag for a bad value or a model the
    fluid contradicts."""
    keywords = film_keywords(args)
    if not keywords:
        return None
    if scene is None:
        given = [flag for flag, attr in FILM_FLAGS if attr in keywords]
        raise ValueError(f"{', '.join(given)}: only with a physical scene ({_NEEDED})")
    from ehl_jax._model.film_spec import film_for

    try:
        return film_for(scene, **keywords, accuracy=getattr(args, "accuracy", None), bounce=bounce)
    except ValueError as exc:
        raise ValueError(as_flags(str(exc))) from None


def film_parts(spec):
    """(film model, fluid record, chooser's pick) of a FilmSpec or None."""
    return (None, None, None) if spec is None else (spec.film, spec.fluid, spec.choice)


def check_solid(args, scene) -> dict | None:
    """The quasi-static solid check (ehl_jax.solid_inertia) of a scene with a density; ValueError
    with the numbers when phi^(6/5) > 1 and --force is not given."""
    if scene is None or scene.density is None:
        return None
    from ehl_jax._model.film_choice import solid_inertia

    check = solid_inertia(scene)
    if check["level"] == "refused" and not getattr(args, "force", False):
        raise ValueError(
            f"--density {float(scene.density):g}: {check['message']}; pass --force to run anyway"
        )
    return check


def validity_record(scene, result, spec, solid) -> dict:
    """result.json's ``validity`` (``ehl_jax.validity``)."""
    from ehl_jax._model.film_spec import validity

    return validity(scene, result, spec, solid)


def film_record(result, spec) -> dict:
    """result.json's ``film_model`` (``ehl_jax.film_record``)."""
    from ehl_jax._model.film_spec import film_record as record

    return record(result, spec)


def warn(text: str, notes: list | None = None) -> None:
    """One 'warning: TEXT' line on stderr (after stdout's lines so far), and ``text`` added to
    ``notes`` (result.json's top-level ``warnings``) unless already there."""
    sys.stdout.flush()
    print(f"warning: {text}", file=sys.stderr)
    if notes is not None and text not in notes:
        notes.append(text)


def film_warning_lines(record: dict, choice, notes: list | None = None) -> list[str]:
    """The film model's out-of-validity sentences (``ehl_jax._model.film_spec.film_warnings``),
    put in ``record["warnings"]`` (result.json's film_model) and printed as 'warning:' lines
    on stderr (``warn``: also into ``notes``); returns them."""
    from ehl_jax._model.film_spec import film_warnings

    texts = film_warnings(record, choice)
    if texts:
        record["warnings"] = texts
        for text in texts:
            warn(text, notes)
    return texts


def _film_line(record: dict) -> str:
    groups = ", ".join(
        f"{k}={_fmt(v, 4) if isinstance(v, float) else v}"
        for k, v in record.items()
        if k not in ("name", "fluid", "warnings")
    )
    fluid = record.get("fluid") or {}
    name = record["name"] + (f" ({fluid['fluid']})" if fluid.get("fluid") else "")
    return f"{name}" + (f": {groups}" if groups else "")


def validity_lines(record: dict, choice, solid, notes: list | None = None) -> str:
    """The summary's lines on the film model (chosen or forced, with the reason) and the solid;
    a model outside its validity also says so on stderr (``film_warning_lines``, into ``notes``)."""
    film_warning_lines(record, choice, notes)
    how = "" if record.get("fluid") is None else " (forced)" if choice is None else " (chosen)"
    lines = [f"  film model  {_film_line(record)}{how}"]
    if choice is not None:
        lines.append(f"  why         {choice.reason}")
    if solid is not None:
        lines.append(f"  solid       {solid['message']}")
    return "\n".join(lines)


def _configs(args, *, scenes: int = 1, parameters: int = 0, notes: list | None = None):
    """(GridConfig, SolverConfig) of the numerics flags, checked (``ehl_jax._checks``): the grid
    against the memory for ``scenes`` runs at once with ``parameters`` forward-mode tangents; a
    'warning:' line (``warn``, into ``notes``) for each of ``ehl_jax.tolerance_warnings``."""
    import ehl_jax
    from ehl_jax._checks import check_config, check_count, check_memory

    args.grid = DEFAULT_GRID if args.grid is None else args.grid
    check_count("--grid", args.grid, minimum=16)  # not only argparse's int: "--grid=--" gives []
    check_memory(args.grid, scenes=scenes, parameters=parameters, name="--grid")
    grid = ehl_jax.GridConfig(n_cells=args.grid, clustered=not args.uniform)
    tolerances = {name: getattr(args, name) for name in ("rtol", "atol") if getattr(args, name) is not None}
    config = ehl_jax.SolverConfig(
        solver=ehl_jax.solver_from_name(args.solver), max_steps=_max_steps(args), **tolerances
    )
    check_config(config)
    for text in ehl_jax.tolerance_warnings(config):
        warn(text, notes)
    return grid, config


def _max_steps(args) -> int:
    """--max-steps, checked; when not given, ``ehl_jax._names.default_max_steps`` of the grid and
    rtol."""
    from ehl_jax._checks import check_count

    value = getattr(args, "max_steps", None)
    if value is not None:
        return check_count("--max-steps", value)
    return default_max_steps(args.grid, args.rtol)


def _out(args, resumable: tuple[str, ...] = ()) -> Path:
    """The --out folder, checked before any compute (``ehl_jax.io.check_out_dir``): writable, and
    not holding an earlier run unless --overwrite (or it holds one of ``resumable``)."""
    from ehl_jax.io import check_out_dir

    return check_out_dir(args.out, "--out", overwrite=getattr(args, "overwrite", False), resumable=resumable)


def _fmt(value, digits: int = 6) -> str:
    if value is None:
        return "-"
    if isinstance(value, float) and not math.isfinite(value):
        return "nan"
    return f"{value:.{digits}g}"


def _resolve_accuracy(args, n, stokes, explicit_grid: bool, notes: list | None = None) -> None:
    """--accuracy: the grid and tolerances of ``ehl_jax.auto_resolution`` where --grid, --rtol,
    --atol are not given; a warning line (``warn``, into ``notes``) when an explicit --grid is
    coarser than it asks."""
    from ehl_jax._resolution import auto_resolution

    try:
        grid, config = auto_resolution(min(max(n, 1.0), 16.0), stokes, args.accuracy)
    except ValueError as exc:
        raise ValueError(f"--accuracy: {exc}") from None
    if explicit_grid and args.grid < grid.n_cells:
        warn(
            f"--grid {args.grid} is coarser than --accuracy {args.accuracy:g} asks at n = {n:g}, "
            f"St = {stokes:.4g}: about {grid.n_cells} cells (docs/model.md#resolution)",
            notes,
        )
    if not explicit_grid:
        args.grid = grid.n_cells
    for name in ("rtol", "atol"):
        if getattr(args, name) is None:
            setattr(args, name, getattr(config, name))


def _resolution_warning(result, notes: list | None = None, refined: bool = False) -> None:
    """'warning:' lines on stderr (``warn``, into ``notes``) when the run's neck is under-resolved
    (result.neck_cells < NECK_CELLS_MIN; with the --grid to rerun at unless the run was already
    refined to its cap) and when its end gap has two necks within NECK_TIE of each other
    (result.neck_tie)."""
    if result.under_resolved:
        cells = len(result.r)
        remedy = (
            "the refinement stopped at --max-grid (raise it)"
            if refined
            else f"rerun with more cells (--grid {2 * cells} or more, or --accuracy)"
        )
        warn(f"{result.resolution_message}; {remedy}", notes)
    if result.neck_tie:
        warn(result.neck_message, notes)


def refine_options(args) -> dict | None:
    """The refinement of --no-refine / --max-grid (None: one run, today's behaviour), checked:
    ``max_cells`` (--max-grid, at least --grid) and ``accuracy`` (--accuracy, else 0.01) for
    ``ehl_jax.refine_grid``."""
    if getattr(args, "no_refine", True):
        return None
    from ehl_jax._checks import check_count

    max_cells = check_count("--max-grid", args.max_grid, minimum=16)
    if max_cells < args.grid:
        raise ValueError(f"--max-grid {max_cells}: must be at least --grid {args.grid}")
    accuracy = getattr(args, "accuracy", None)
    accuracy = 0.01 if accuracy is None else accuracy
    if not (math.isfinite(accuracy) and 0 < accuracy < 1):
        raise ValueError(f"--accuracy {accuracy!r}: must be in (0, 1)")
    return dict(
        max_cells=max_cells, accuracy=accuracy, max_steps_given=getattr(args, "max_steps", None) is not None
    )


def neck_atol(args, scene, spec, notes: list | None = None) -> None:
    """Without --atol, a gas film's atol follows its expected neck: atol = min(rtol, rtol h_neck),
    h_neck / H the chooser's estimate of the neck of the film model run
    (``ehl_jax._model.film_spec.neck_estimate``), floored at 1e-13 (the measured range); set on
    ``args.atol`` and said on stdout. Nothing for other films or with --atol."""
    if getattr(args, "atol", None) is not None or scene is None or spec is None:
        return
    from ehl_jax._model.film_spec import neck_estimate

    neck = neck_estimate(scene, spec)
    if neck is None:
        return
    from ._common import DEFAULT_TOLERANCE

    rtol = DEFAULT_TOLERANCE if args.rtol is None else args.rtol
    atol = max(min(rtol, rtol * neck), 1e-13)
    if atol < rtol:
        args.atol = atol
        print(
            f"atol {atol:.3g}: rtol x the expected neck h/H ~ {neck:.3g} of the {spec.name} film (no --atol)"
        )


def _run_scene(scene, n, stokes, grid, config, film=None, notes: list | None = None, refine=None, **stops):
    """(result, wall seconds, refinement) of a dimensionless (scene None) or physical run.

    With ``refine`` (``refine_options``) the run goes through ``ehl_jax.refine_grid`` (finer
    grids while the neck is under-resolved; each grid's step limit ``default_max_steps`` unless
    --max-steps was given) and each step to a finer grid is printed ('refined: 200 -> 408 cells
    (...)') and kept in ``notes``; else one run and refinement None. The last run's
    model-validity warnings (quasi-static, film) and the resolution's (``_resolution_warning``)
    are printed as 'warning:' lines on stderr and added to ``notes``; any other warning (the
    compilation cache's) is printed only."""
    import dataclasses

    import ehl_jax

    caught_last: list = []

    def once(on_grid):
        on = config
        if refine is not None and not refine["max_steps_given"]:
            steps = default_max_steps(on_grid.n_cells, float(config.rtol))
            on = config if steps == config.max_steps else dataclasses.replace(config, max_steps=steps)
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always", ehl_jax.QuasiStaticWarning)
            warnings.simplefilter("always", ehl_jax.FilmValidityWarning)
            if scene is None:
                out = ehl_jax.simulate_dimensionless(n, stokes, config=on, grid=on_grid, **stops)
            else:
                out = ehl_jax.simulate(scene, config=on, grid=on_grid, film=film, **stops)
        caught_last[:] = caught
        return out

    start = time.perf_counter()
    refinement = None
    if refine is None:
        result = once(grid)
    else:
        result, refinement = ehl_jax.refine_grid(
            once, grid, max_cells=refine["max_cells"], accuracy=refine["accuracy"]
        )
    wall_s = time.perf_counter() - start
    sys.stdout.flush()
    if refinement is not None:
        for line in refinement.lines:
            print(line)
            if notes is not None:
                notes.append(line)
    model = (ehl_jax.QuasiStaticWarning, ehl_jax.FilmValidityWarning)
    for warning in caught_last:  # every one is said; the model's doubts are also kept in result.json
        warn(str(warning.message), notes if issubclass(warning.category, model) else None)
    _resolution_warning(result, notes, refined=refinement is not None)
    if refinement is not None and not refinement.resolved and not result.under_resolved:
        warn(refinement.message, notes)  # a contact not converged (the neck's case said above)
    print(f"done in {wall_s:.2f} s")
    return result, wall_s, refinement
