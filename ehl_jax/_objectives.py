"""The objectives of the gradients: the end-state quantities a design may name, the parameters
of a scene that a gradient may be taken with respect to, and the records of a gradient
(docs/model.md#objectives).

An objective is a name of ``OBJECTIVES``, mapped to the observable it reads (the design
objectives are the smooth ones); a parameter is a leaf of the scene PyTree, named by a scene
field or a profile parameter (``parameter_path``).
"""

from __future__ import annotations

import dataclasses
import operator
from collections.abc import Callable

import equinox as eqx
import jax

from ._model.observables import Observables
from ._names import DIMENSIONLESS_FIELDS, SCENE_FIELDS
from ._operators.profiles import AbstractProfile
from ._status import BOUNCE_SUCCESSES, Status

__all__ = [
    "BOUNCE_OBJECTIVES",
    "DIMENSIONLESS_FIELDS",
    "OBJECTIVES",
    "SCENE_FIELDS",
    "DimensionlessScene",
    "GradientResult",
    "objective_function",
    "parameter_path",
    "check_wrt",
    "leaf_at",
]


# Objective names and the observables they read: the design objectives are the smooth ones.
OBJECTIVES: dict[str, str] = {
    "bubble_volume": "bubble_volume_smooth",
    "bubble_volume_exact": "bubble_volume",
    "bubble_volume_physical": "bubble_volume_smooth_physical",
    "bubble_volume_physical_exact": "bubble_volume_physical",
    "contact_area": "contact_area",
    "contact_area_physical": "contact_area_physical",
    "contact_area_exact": "contact_area_exact",
    "contact_area_exact_physical": "contact_area_exact_physical",
    "dimple_depth": "dimple_depth",
    "h_min": "h_min_smooth",
    "t_end": "t_end",
    "u_center": "u_center",
    # the design observables of the approach and the shape (docs/model.md#objectives, #profiles)
    "p_peak": "p_peak_smooth",
    "p_peak_exact": "p_peak",
    "p_peak_physical": "p_peak_smooth_physical",
    "footprint_radius": "footprint_radius",
    "footprint_radius_physical": "footprint_radius_physical",
    "tip_volume": "tip_volume",
    "tip_volume_physical": "tip_volume_physical",
    # the bounce's (docs/model.md#bounce): these run on past rebound to separation
    "restitution": "bounce.restitution",
    "contact_time": "bounce.contact_time",
    "peak_velocity": "bounce.peak_velocity",
    "min_pressure": "bounce.min_pressure",
}


BOUNCE_OBJECTIVES = tuple(name for name, field in OBJECTIVES.items() if field.startswith("bounce."))


# one reader object per name, built once: the jitted gradient takes the objective as a static
# argument, so a new function object per call would recompile every call
_READERS = {name: operator.attrgetter(field) for name, field in OBJECTIVES.items()}


class DimensionlessScene(eqx.Module):
    """The dimensionless problem: a profile in solver units at Stokes number St (docs/model.md#system).

    Attributes:
        profile: the tip in units of H and L (a ``PowerLaw``: f = r^n / 2).
        stokes: St (a float64 array, > 0).
    """

    profile: AbstractProfile
    stokes: jax.Array


class GradientResult(eqx.Module):
    """Value and gradient of one objective, with the run's status (docs/model.md#objectives).

    Attributes:
        value: the objective (NaN for a failed run).
        gradient: d value / d parameter by parameter name, in the order asked: floats, or arrays
            for array parameters (NaN for a failed run). Units: the objective's per the
            parameter's.
        status: the ``Status`` name of the run.
        message: what the status means.
    """

    value: float
    gradient: dict
    status: str = eqx.field(static=True)
    message: str = eqx.field(static=True)

    @property
    def ok(self) -> bool:
        """Whether the run succeeded: rebound or contact, or a bounce's separated, captured or stopped."""
        return Status[self.status].ok or Status[self.status] in BOUNCE_SUCCESSES


def objective_function(objective) -> Callable[[Observables], jax.Array]:
    """The reader of an objective: a callable Observables -> scalar.

    Args:
        objective (str | Callable): an OBJECTIVES name, or a callable Observables -> scalar.

    Returns:
        The callable itself, or the reader of the observable the name reads (one object per name,
        so that the jitted gradient does not recompile).

    Raises:
        ValueError: if ``objective`` is neither an OBJECTIVES name nor callable.
    """
    if callable(objective):
        return objective
    try:
        return _READERS[objective]
    except (KeyError, TypeError):
        raise ValueError(
            f"objective={objective!r}: allowed are {', '.join(OBJECTIVES)} or a callable"
        ) from None


def parameter_path(scene, name: str) -> tuple[str, ...]:
    """Attribute path of a parameter in a scene.

    Args:
        scene (Scene | DimensionlessScene): the scene.
        name: a dotted path ("profile.n"), a field of the scene ("approach_speed"), or a field of
            its profile ("n", "k", "n1", ...).

    Returns:
        The path as a tuple of attribute names, e.g. ("profile", "n").

    Raises:
        ValueError: if ``name`` is no parameter of the scene (the message lists those allowed).
    """
    path = tuple(name.split("."))
    node = scene
    try:
        for part in path:
            node = getattr(node, part)
        if isinstance(node, (eqx.Module, type(None))) or part.startswith("_"):
            raise AttributeError
        if path[0] in _fields(scene) or len(path) > 1:
            return path
    except AttributeError:
        pass
    if len(path) == 1 and name in _fields(scene.profile):
        return ("profile", name)
    allowed = [f for f in _fields(scene) if f != "profile" and getattr(scene, f) is not None]
    allowed += [f for f in _fields(scene.profile) if not _is_static(scene.profile, f)]
    raise ValueError(f"wrt={name!r}: allowed are {', '.join(allowed)} (or a dotted path such as 'profile.n')")


def _fields(module) -> tuple[str, ...]:
    return tuple(f.name for f in dataclasses.fields(module)) if isinstance(module, eqx.Module) else ()


def _is_static(module, name: str) -> bool:
    return any(f.name == name and f.metadata.get("static", False) for f in dataclasses.fields(module))


def leaf_at(tree, path: tuple[str, ...]):
    """The leaf of a PyTree of modules at an attribute path (``parameter_path``).

    Args:
        tree: the scene (or any eqx.Module).
        path: attribute names from the root, e.g. ``("profile", "n")``.

    Returns:
        The value at that path.
    """
    for part in path:
        tree = getattr(tree, part)
    return tree


def check_wrt(scene, wrt) -> tuple[tuple[str, ...], tuple[tuple[str, ...], ...]]:
    """The parameters a gradient is taken with respect to, checked, and their paths in the scene.

    Args:
        scene: the scene whose leaves are named.
        wrt (str | Sequence[str]): one parameter name or several (scene fields, profile parameters).

    Returns:
        The names as a tuple, and the attribute path of each (``parameter_path``).

    Raises:
        ValueError: ``wrt`` names no parameter, a parameter twice, or a name the scene does not have.
    """
    names = (wrt,) if isinstance(wrt, str) else tuple(wrt)
    if not names:
        raise ValueError("wrt=(): name at least one parameter")
    if len(set(names)) != len(names):
        raise ValueError(f"wrt={names!r}: a parameter is named twice")
    return names, tuple(parameter_path(scene, name) for name in names)
