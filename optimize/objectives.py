"""Objectives of a design: the smooth physical bubble volume, the smooth contact area, and a
weighted combination, each scaled by its value at the initial design.

The objective is MINIMISED (contact-maximising shapes):

    J = w_bubble * Omega / Omega_ref  -  w_area * A / A_ref        (bubble, contact, combined)
    J = -ln(A / A_ref)                                               (log-contact)

Omega [m^3] is ehl_jax's "bubble_volume_physical" and A [m^2] its "contact_area_physical"
(the area where the end gap lies below ``contact_threshold`` [m], default 1e-3 H of the initial
scene, then fixed, so that shapes with different scales compare fairly). The references are the
values at the initial design (so J starts at w_bubble - w_area and Adam's step size means the same
for every scene); a zero reference (a cone has no bubble) falls back to the unit H L^2 or L^2 of
the initial scene.

log-contact: far from contact the area below a small threshold is exponentially small (1e-47
m^2 for a 0.3 µm roughness at n = 2.5, docs/design_p2.md), so -A/A_ref and its gradient vanish
to round-off and no first-order method can leave such a start (the loop stops there as
"degenerate"); -ln(A/A_ref) has the same maximiser and a gradient -grad A / A of order one.

Material (m, E*, eta) is the scene's; V0 too unless the design varies it. ``evaluate`` returns
the scaled value, its gradient with respect to the scene fields ``wrt`` and the run's status;
it goes through ``ehl_jax.value_and_grad`` (forward mode by default). The weights and the
references are jax arrays inside one callable, so every objective shares one compiled program.
"""

from __future__ import annotations

import dataclasses
import math

import diffrax
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

import ehl_jax

from ._names import OBJECTIVE_NAMES

# the run statuses whose objective counts (one source: ehl_jax.Status.ok)
_SUCCESS_NAMES = frozenset(status.name for status in ehl_jax.Status if status.ok)

__all__ = [
    "Objective",
    "Evaluation",
    "bubble",
    "contact",
    "log_contact",
    "combined",
    "from_name",
    "OBJECTIVE_NAMES",
]


class _LogArea(eqx.Module):
    """-ln(contact_area_physical / A_ref) (coefficients[1] = -1/A_ref, as in _Weighted); the
    ratio floored at 1e-300, so that an area of exactly 0 gives J = 690.8 and a zero gradient
    (which the stop test reports as a flat objective) instead of inf and NaN."""

    coefficients: jax.Array

    def __call__(self, out):
        return -jnp.log(jnp.maximum(-self.coefficients[1] * out.contact_area_physical, 1e-300))


class _Weighted(eqx.Module):
    """c_bubble * bubble_volume_physical + c_area * contact_area_physical (c: jax arrays)."""

    coefficients: jax.Array

    def __call__(self, out):
        return (
            self.coefficients[0] * out.bubble_volume_smooth_physical
            + self.coefficients[1] * out.contact_area_physical
        )


def _exact_values(scene, grid, config, model, threshold) -> dict:
    """{field: value} of optimize.exact.READERS from one more solve of the design, for reverse
    mode (where each extra output of the gradient's solve costs a backward pass): a solve
    without tangents through ehl_jax's forward-run path (``objective_value``'s, stacked; 24 ms
    against 42 ms for one forward tangent, bernstein:16 at 64 cells), else a forward-mode solve
    of one tangent through the public ``value_and_grad_many``."""
    from .exact import READERS, values_of

    try:
        from ehl_jax._gradients import _as_arrays, _model_and_threshold, _Stacked, _value, gradient_config
    except ImportError:  # the private path moved: the public one, one tangent more
        one = dataclasses.replace(config, adjoint=diffrax.ForwardMode())
        return values_of(
            ehl_jax.value_and_grad_many(
                READERS,
                scene,
                wrt=("viscosity",),
                grid=grid,
                model=model,
                config=one,
                contact_threshold=threshold,
            )
        )
    model, threshold = _model_and_threshold(scene, grid, model, threshold)
    values, _ = _value(
        _Stacked(READERS), _as_arrays(scene), model, gradient_config(config), ehl_jax.Smoothing(), threshold
    )
    return values_of(np.asarray(values, dtype=np.float64))


@dataclasses.dataclass(frozen=True)
class Evaluation:
    """One evaluation of an objective: the scaled value, its gradient, the run's status.

    Attributes:
        value: J, scaled by the calibration references (dimensionless; NaN for a failed run).
        gradient: dJ/d(physical field) by scene-field name (per the field's SI unit).
        status: the run's ``Status`` name.
        message: what the status means.
        extra: {observable name: (value, gradient dict)} of the same run.
        exact: {Observables field: value} of ``exact.READERS``.
    """

    value: float
    gradient: dict
    status: str
    message: str = ""
    extra: dict = dataclasses.field(
        default_factory=dict
    )  # {observable name: (value, gradient dict)} of the same run
    exact: dict = dataclasses.field(default_factory=dict)  # {Observables field: value} of exact.READERS

    @property
    def ok(self) -> bool:
        """Whether the run succeeded and J and its gradient are finite."""
        finite = math.isfinite(self.value) and all(
            np.all(np.isfinite(np.asarray(g, dtype=float))) for g in self.gradient.values()
        )
        return finite and self.status in _SUCCESS_NAMES


@dataclasses.dataclass(frozen=True)
class Objective:
    """J = w_bubble Omega/Omega_ref - w_area A/A_ref, minimised (docs/model.md#design-loop).

    Omega is the smooth physical bubble volume [m^3], A the smooth physical contact area [m^2] at
    ``contact_threshold``; with ``log`` J = -ln(A/A_ref) (module docstring). The references are
    filled from the initial scene by ``calibrate``, so J is 1 (or -1, 0) at the start. The AD mode
    is the SolverConfig's adjoint (the loop's default: forward mode).

    Attributes:
        name: "bubble", "contact", "log-contact" or "combined".
        w_bubble: the bubble volume's weight.
        w_area: the contact area's weight.
        contact_threshold: the gap [m] below which the smooth contact area counts; None until
            ``calibrate`` fills it.
        bubble_ref: Omega_ref [m^3]; None until ``calibrate``.
        area_ref: A_ref [m^2]; None until ``calibrate``.
        log: J = -ln(A/A_ref) instead of the linear form.
    """

    name: str = "bubble"
    w_bubble: float = 1.0
    w_area: float = 0.0
    contact_threshold: float | None = None
    bubble_ref: float | None = None
    area_ref: float | None = None
    log: bool = False

    def __post_init__(self):
        for field in ("w_bubble", "w_area"):
            value = getattr(self, field)
            if not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise ValueError(f"{field}={value!r}: must be a finite number")
        if self.log and (self.w_bubble != 0 or self.w_area <= 0):
            raise ValueError("log=True: only the contact area has a log objective (w_bubble = 0, w_area > 0)")
        if self.w_bubble == 0 and self.w_area == 0:
            raise ValueError("weights: w_bubble and w_area are both 0; the objective would be constant")
        if self.contact_threshold is not None and not (
            math.isfinite(self.contact_threshold) and self.contact_threshold > 0
        ):
            raise ValueError(f"contact_threshold={self.contact_threshold!r}: must be > 0 [m]")

    @property
    def calibrated(self) -> bool:
        return (
            self.contact_threshold is not None and self.bubble_ref is not None and self.area_ref is not None
        )

    def _coefficients(self, raw: bool = False, which: str | None = None):
        if which == "bubble":
            return jnp.asarray([1.0, 0.0])
        if which == "area":
            return jnp.asarray([0.0, 1.0])
        return jnp.asarray([self.w_bubble / self.bubble_ref, -self.w_area / self.area_ref])

    def _call(self, scene, wrt, coefficients, grid, config, model=None, extra=(), log=False):
        """One run: J, the ``extra`` observables with their gradients and the exact observables
        (optimize.exact.READERS: extra outputs of the same solve in forward mode; in reverse
        mode, where each output costs a backward pass, one more solve without tangents)."""
        from .exact import READERS, values_of

        forward = config is None or isinstance(config.adjoint, diffrax.ForwardMode)
        threshold = jnp.asarray(self.contact_threshold, jnp.float64)
        readers = READERS if forward else ()
        results = ehl_jax.value_and_grad_many(
            ((_LogArea if log else _Weighted)(coefficients), *extra, *readers),
            scene,
            wrt=wrt,
            grid=grid,
            config=config,
            model=model,
            contact_threshold=threshold,
        )
        first = results[0]
        split = 1 + len(extra)
        others = {name: (float(r.value), dict(r.gradient)) for name, r in zip(extra, results[1:split])}
        if forward:
            exact = values_of(results[split:])
        else:
            exact = _exact_values(scene, grid, config, model, threshold)
        return Evaluation(
            float(first.value), dict(first.gradient), first.status, first.message, others, exact
        )

    def calibrate(self, scene, wrt, *, grid=None, config=None, extra=(), model=None) -> "Objective":
        """A copy with the threshold and the references set from the initial ``scene``."""
        sc = ehl_jax.scales(scene)  # the scales of the profile's reference power law
        threshold = self.contact_threshold
        if threshold is None:
            threshold = 1e-3 * float(sc.height)
        obj = dataclasses.replace(self, contact_threshold=threshold)
        refs = {}
        for which, weight, current, unit in (
            ("bubble", self.w_bubble, self.bubble_ref, float(sc.volume)),
            ("area", self.w_area, self.area_ref, float(sc.radius) ** 2),
        ):
            if current is not None:
                refs[which] = current
                continue
            if weight == 0:
                refs[which] = unit
                continue
            ev = obj._call(scene, wrt, obj._coefficients(which=which), grid, config, model, extra=extra)
            if not ev.ok:
                raise ValueError(f"initial design: the simulation ended in {ev.status!r} ({ev.message})")
            refs[which] = abs(ev.value) if ev.value != 0 and math.isfinite(ev.value) else unit
        return dataclasses.replace(obj, bubble_ref=refs["bubble"], area_ref=refs["area"])

    def function(self):
        """The callable Observables -> J (scaled) of ``evaluate``, for other ehl_jax maps."""
        if not self.calibrated:
            raise ValueError("objective: call calibrate(scene, wrt) first (sets the references)")
        return (_LogArea if self.log else _Weighted)(self._coefficients())

    def evaluate(self, scene, wrt, *, grid=None, config=None, model=None, extra=()) -> Evaluation:
        """Scaled J of ``scene`` and dJ/d(scene fields ``wrt``); with ``extra`` (OBJECTIVES
        names, e.g. the constraints' observables) their values and gradients from the same run."""
        if not self.calibrated:
            raise ValueError("objective: call calibrate(scene, wrt) first (sets the references)")
        return self._call(scene, wrt, self._coefficients(), grid, config, model, tuple(extra), self.log)

    def to_dict(self) -> dict:
        return dataclasses.asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "Objective":
        names = {f.name for f in dataclasses.fields(cls)}
        return cls(**{k: v for k, v in data.items() if k in names})


def bubble(**kw) -> Objective:
    """Minimise the smooth physical bubble volume: J = Omega/Omega_ref.

    Args:
        **kw (object): further fields of ``Objective`` (e.g. ``contact_threshold``).

    Returns:
        The ``Objective``.
    """
    return Objective(name="bubble", w_bubble=1.0, w_area=0.0, **kw)


def contact(**kw) -> Objective:
    """Maximise the smooth physical contact area: J = -A/A_ref.

    Args:
        **kw (object): further fields of ``Objective`` (e.g. ``contact_threshold`` [m]).

    Returns:
        The ``Objective``.
    """
    return Objective(name="contact", w_bubble=0.0, w_area=1.0, **kw)


def log_contact(**kw) -> Objective:
    """Maximise the contact area through J = -ln(A/A_ref) (module docstring).

    Args:
        **kw (object): further fields of ``Objective`` (e.g. ``contact_threshold`` [m]).

    Returns:
        The ``Objective``.
    """
    return Objective(name="log-contact", w_bubble=0.0, w_area=1.0, log=True, **kw)


def combined(w_bubble: float = 1.0, w_area: float = 1.0, **kw) -> Objective:
    """Minimise J = w_bubble Omega/Omega_ref - w_area A/A_ref.

    Args:
        w_bubble: the bubble volume's weight.
        w_area: the contact area's weight.
        **kw (object): further fields of ``Objective``.

    Returns:
        The ``Objective``.
    """
    return Objective(name="combined", w_bubble=w_bubble, w_area=w_area, **kw)


def from_name(name: str, w_bubble: float = 1.0, w_area: float = 1.0, **kw) -> Objective:
    """The objective of a name (the command line's ``--objective``).

    Args:
        name: "bubble", "contact", "log-contact" or "combined" (``OBJECTIVE_NAMES``).
        w_bubble: the bubble volume's weight (for "combined").
        w_area: the contact area's weight (for "combined").
        **kw (object): further fields of ``Objective``.

    Returns:
        The ``Objective``.

    Raises:
        ValueError: naming ``objective``, for an unknown name.
    """
    if name == "bubble":
        return bubble(**kw)
    if name == "contact":
        return contact(**kw)
    if name == "log-contact":
        return log_contact(**kw)
    if name == "combined":
        return combined(w_bubble, w_area, **kw)
    raise ValueError(f"objective={name!r}: allowed are {', '.join(OBJECTIVE_NAMES)}")
