"""The film of a physical scene from its fluid, and the records that say whether it held
(docs/model.md#film-choice, "The record").

``film_for`` turns a fluid name and the film flags (or their Python equivalents) into the film
object of a run, through the chooser of ``film_choice`` where no model is forced; ``validity``,
``film_record`` and ``film_warnings`` are the numbers a finished run reports about its film
(compressibility, Knudsen number, suction) and the sentences for a model run outside its range.
"""

from __future__ import annotations

import equinox as eqx

from .._checks import check_finite, check_nonnegative, check_positive
from .._names import KNUDSEN_VALID_MAX
from .._operators.films import AMBIENT_PRESSURE, GAS_VISCOSITY, AbstractFilm, Fluid, scene_film
from .film_choice import (
    DEFAULT_ACCURACY,
    FilmChoice,
    _fluid,
    choose_film,
    estimated_h_min,
    estimated_neck_knudsen,
)
from .scales import Scene, scales

__all__ = [
    "FilmSpec",
    "film_for",
    "film_record",
    "film_validity",
    "film_warnings",
    "neck_estimate",
    "validity",
]


def film_warnings(record: dict, choice: FilmChoice | None = None) -> list[str]:
    """Sentences, with the numbers, for a film model run outside its validity.

    The gas film's slip model holds up to a neck Knudsen number ``KNUDSEN_VALID_MAX[slip]``
    (first-order slip: ``SLIP_KNUDSEN_LIMIT`` = 0.1; the Veijola flow factor: the range of its
    fit); a run whose neck goes beyond it is extrapolated (docs/model.md#films). Pure.

    Args:
        record: result.json's ``film_model`` (its ``name``, ``slip`` and ``knudsen_max_end``, the
            end state's largest Kn = lambda p_atm / (p_a h), at the neck).
        choice: the chooser's pick, whose ``knudsen_neck_estimate`` (else ``knudsen_estimate``) is
            used where the run gave no Kn.

    Returns:
        The warnings' sentences; empty when the model holds or the numbers are not known.
    """
    out = []
    slip = record.get("slip")
    if record.get("name") != "gas" or slip not in KNUDSEN_VALID_MAX or slip == "none":
        return out
    limit = KNUDSEN_VALID_MAX[slip]
    knudsen = record.get("knudsen_max_end")
    said = "the end state's largest"
    groups = {} if choice is None else choice.groups
    estimate = groups.get("knudsen_neck_estimate", groups.get("knudsen_estimate"))
    if knudsen is None and estimate is not None:
        knudsen, said = estimate, "the chooser's estimate"
    elif estimate is not None:
        said += f"; the chooser estimated {estimate:.3g}"
    if knudsen is not None and knudsen > limit:
        out.append(
            f"the film model (gas, {slip} slip) is outside its validity: Kn = {knudsen:.3g} at the "
            f"neck ({said}) > {limit:g}, the limit of {slip} slip (docs/model.md#films); the "
            "results are extrapolated"
        )
    return out


class FilmSpec(eqx.Module):
    """The film of a physical scene in a named fluid (``film_for``).

    Attributes:
        name: the model, 'incompressible', 'gas' or 'cavitating'.
        slip: the gas film's slip, 'none' or 'first-order' ('none' for the other models).
        film: the film model to pass to ``ehl_jax.simulate(..., film=)``; None where neither a
            fluid nor a film was named (the simulator's incompressible film).
        fluid: the fluid's record in SI units (``fluid`` name or None, ``gas``, ``viscosity``
            [Pa s], ``ambient_pressure`` [Pa], ``mean_free_path`` [m] or None,
            ``cavitation_pressure`` [Pa, absolute] or None); None with ``film``.
        choice: the chooser's pick (``choose_film``) where the model was chosen; None where it
            was forced (``film=`` given) or nothing was named.
    """

    name: str
    slip: str
    film: AbstractFilm | None
    fluid: dict | None
    choice: FilmChoice | None


def film_for(
    scene: Scene,
    fluid=None,
    *,
    film: str | None = None,
    slip: str | None = None,
    accuracy: float | None = None,
    bounce: bool = False,
    ambient_pressure: float | None = None,
    mean_free_path: float | None = None,
    cavitation_pressure: float | None = None,
) -> FilmSpec:
    """The film model of a physical scene from its fluid: the policy of ``ehl-jax simulate``,
    ``bounce``, ``gradient`` and ``sweep`` (docs/model.md, "Choosing the film model and the
    quasi-static check").

    Without ``film`` the model is chosen by ``choose_film`` (the lightest one whose neglected
    physics changes the result by less than ``accuracy``); with ``film`` it is forced. A fluid
    named by its viscosity alone (``fluid=None``, a property given) is a gas below
    ``GAS_VISCOSITY`` (1e-4 Pa s). The scene's ``viscosity`` is the film's; the fluid gives
    the mean free path and the cavitation pressure unless they are given.

    Args:
        scene: the physical scene (SI units).
        fluid: a name of ``ehl_jax._operators.films.FLUIDS`` ('air', 'water', 'glycerol',
            'silicone-oil'), a ``Fluid``, or None.
        film: 'incompressible', 'gas' or 'cavitating' to force the model; None to choose it.
        slip: the gas film's flow factor, 'none' or 'first-order' (default first-order); only
            with ``film='gas'`` (the chooser picks the slip itself).
        accuracy: the accuracy the model is chosen for (default ``DEFAULT_ACCURACY``, 0.01).
        bounce: whether the run goes on through the rebound (a liquid may cavitate there).
        ambient_pressure: p_atm [Pa] (default 101325).
        mean_free_path: the gas's mean free path at p_atm [m] (default the fluid's; air 68e-9).
        cavitation_pressure: the liquid's absolute cavitation pressure [Pa], in [0, p_atm]
            (default the fluid's: water 2339).

    Returns:
        A ``FilmSpec``: all None where neither a fluid, a film nor a property is given.

    Raises:
        ValueError: naming the parameter, for an unknown fluid or film, a value out of range, a
            model the fluid contradicts (a gas film of a liquid, a cavitating gas), a property the
            model needs that is missing, or ``slip`` without ``film='gas'``.
    """
    given = (fluid, film, slip, ambient_pressure, mean_free_path, cavitation_pressure)
    if all(value is None for value in given):
        return FilmSpec("incompressible", "none", None, None, None)
    from .._names import FILM_NAMES, SLIP_MODELS

    if film is not None and film not in FILM_NAMES:
        raise ValueError(f"film={film!r}: allowed are {', '.join(FILM_NAMES)}")
    if slip is not None and slip not in SLIP_MODELS:
        raise ValueError(f"slip={slip!r}: allowed are {', '.join(SLIP_MODELS)}")
    name = fluid if isinstance(fluid, str) else None
    known = None if fluid is None else _fluid(fluid)
    viscosity = float(scene.viscosity)
    ambient = AMBIENT_PRESSURE
    if ambient_pressure is not None:
        ambient = check_positive("ambient_pressure", ambient_pressure)
    path = None if known is None else known.mean_free_path
    if mean_free_path is not None:
        path = check_nonnegative("mean_free_path", mean_free_path, "m")
    cavitation = None if known is None else known.cavitation_pressure
    if cavitation_pressure is not None:
        cavitation = check_finite("cavitation_pressure", cavitation_pressure, "Pa, absolute")
        if not 0 <= cavitation <= ambient:
            raise ValueError(
                f"cavitation_pressure={cavitation!r}: must lie in [0, {ambient:g}] Pa "
                "(absolute; a liquid cavitates at or below the ambient pressure)"
            )
    gas = known.gas if known is not None else viscosity < GAS_VISCOSITY
    what = (
        f"fluid={name!r}"
        if name is not None
        else "the fluid"
        if known is not None
        else f"the viscosity {viscosity:g} Pa s"
    )
    record = dict(
        fluid=name,
        gas=gas,
        viscosity=viscosity,
        ambient_pressure=ambient,
        mean_free_path=path,
        cavitation_pressure=cavitation,
    )
    choice = None
    if film is None:
        if gas and path is None:
            raise ValueError("mean_free_path: needed to choose the gas film (or fluid='air', or give film)")
        if slip is not None:
            raise ValueError(f"slip={slip!r}: only with film='gas' (without film the chooser picks the slip)")
        accuracy = DEFAULT_ACCURACY if accuracy is None else accuracy
        named = Fluid(viscosity, gas, mean_free_path=path, cavitation_pressure=cavitation)
        choice = choose_film(scene, named, accuracy=accuracy, bounce=bounce, ambient_pressure=ambient)
        kind, slip = choice.film, choice.slip
    else:
        kind, slip = film, slip or "first-order"
    if kind == "gas" and not gas:
        raise ValueError(f"film='gas': {what} is a liquid; the gas film needs a gas (e.g. fluid='air')")
    if kind == "cavitating" and gas:
        raise ValueError(f"film='cavitating': {what} is a gas, which does not cavitate (use film='gas')")
    if kind == "gas" and path is None:
        raise ValueError("mean_free_path: needed for film='gas' (or fluid='air')")
    if kind == "cavitating" and cavitation is None:
        raise ValueError("cavitation_pressure: needed for film='cavitating' (or fluid='water', ...)")
    model = scene_film(
        kind,
        scales(scene),
        gas=gas,
        ambient_pressure=ambient,
        mean_free_path=path,
        cavitation_pressure=cavitation,
        slip=slip,
    )
    return FilmSpec(kind, slip if kind == "gas" else "none", model, record, choice)


def neck_estimate(scene: Scene, spec: FilmSpec) -> float | None:
    """The chooser's estimate of the neck gap h / H of a gas film's approach (docs/model.md#film-choice).

    The incompressible neck h_min / H = ``estimated_h_min(St)`` and its Knudsen number
    Kn = lambda / (H h_min); under slip the neck thins to h_min Kn / Kn_slip with Kn_slip =
    ``estimated_neck_knudsen(Kn, slip)`` (the numbers ``choose_film`` chooses with). Pure.

    Args:
        scene: the physical scene (SI units).
        spec: its film (``film_for``).

    Returns:
        The estimate of h / H for the gas film, or None for any other film (or a gas without a
            mean free path).
    """
    fluid = spec.fluid or {}
    if spec.name != "gas" or not fluid.get("mean_free_path"):
        return None
    sc = scales(scene)
    h_min = estimated_h_min(float(sc.stokes))
    knudsen = float(fluid["mean_free_path"]) / float(sc.height) / h_min
    if spec.slip == "none" or knudsen == 0.0:
        return h_min
    return h_min * knudsen / estimated_neck_knudsen(knudsen, spec.slip)


def film_validity(scene: Scene, result) -> dict:
    """The numbers that say whether the film model holds (docs/model.md#bounce).

    Args:
        scene: the physical scene of the run.
        result (SimulationResult): the run's result.

    Returns:
        ``gas`` (the film taken for a gas: viscosity < ``GAS_VISCOSITY``), ``pressure_over_ambient``
        P / p_atm (compressibility, for a gas) and ``suction_over_ambient`` |p_min| P / p_atm of a
        finished bounce (cavitation, for a liquid: it holds at most p_atm - p_v), else None.
    """
    pressure_scale = float(result.scales.pressure)
    suction = None
    if result.bounce is not None and result.bounce.ok:
        suction = max(0.0, -result.bounce.min_pressure) * pressure_scale / AMBIENT_PRESSURE
    return dict(
        gas=float(scene.viscosity) < GAS_VISCOSITY,
        pressure_over_ambient=pressure_scale / AMBIENT_PRESSURE,
        suction_over_ambient=suction,
    )


def validity(scene: Scene, result, spec: FilmSpec | None = None, solid: dict | None = None) -> dict:
    """The validity record of a finished run (result.json's ``validity``).

    Args:
        scene: the physical scene of the run.
        result (SimulationResult): the run's result.
        spec: the ``FilmSpec`` the run was made with (``film_for``), or None.
        solid: the quasi-static solid check (``solid_inertia``), or None.

    Returns:
        ``film_validity``'s numbers, ``film_choice`` (the chooser's film, slip, reason and groups;
        None where the model was forced or no fluid named) and ``solid_inertia`` (``solid``).
    """
    out = dict(film_validity(scene, result))
    choice = None if spec is None else spec.choice
    out["film_choice"] = (
        None
        if choice is None
        else dict(film=choice.film, slip=choice.slip, reason=choice.reason, groups=choice.groups)
    )
    out["solid_inertia"] = solid
    return out


def film_record(result, spec: FilmSpec | None = None) -> dict:
    """The film model of a finished run (result.json's ``film_model``).

    Args:
        result (SimulationResult): the run's result.
        spec: the ``FilmSpec`` it was made with, or None.

    Returns:
        The model's name and groups (``result.film_model``), and with a fluid its record (SI),
        ``pressure_over_ambient`` P / p_atm, for a gas with a mean free path the largest Knudsen
        number of the end state ``knudsen_max_end`` = max lambda p_atm / (p_abs h) (p_abs =
        p_atm + P p, h in m) and, for the gas film, the largest Knudsen number at which its slip
        model holds (``knudsen_valid_max``), and for a finished bounce ``min_pressure_absolute`` [Pa].
    """
    out = dict(result.film_model or {"name": "incompressible"})
    fluid = None if spec is None else spec.fluid
    if fluid is None:
        return out
    out["fluid"] = fluid
    pressure, height = float(result.scales.pressure), float(result.scales.height)
    out["pressure_over_ambient"] = pressure / fluid["ambient_pressure"]
    if fluid["gas"] and fluid["mean_free_path"] is not None:
        import numpy as np

        absolute = fluid["ambient_pressure"] + pressure * np.asarray(result.p)
        gap = height * np.asarray(result.h)
        knudsen = fluid["mean_free_path"] * fluid["ambient_pressure"] / (absolute * gap)
        out["knudsen_max_end"] = float(np.max(knudsen))
        if out.get("name") == "gas":
            out["knudsen_valid_max"] = KNUDSEN_VALID_MAX[out["slip"]]
    if result.bounce is not None and result.bounce.ok:
        out["min_pressure_absolute"] = fluid["ambient_pressure"] + result.bounce.min_pressure * pressure
    return out
