"""The fitted parameters and their map to the least-squares unknowns x (docs/model.md#calibration).

A scene field or profile parameter p (positive) is fitted as x = ln(p / p0), p0 its start value,
so that every step keeps it positive and x is of order one whatever the unit; the data clock's
offset t_off [s] as x = (t_off - t0) / T0, T0 the time scale H / V0 of the start scene. Bounds,
where given, are mapped the same way.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence

import equinox as eqx
import jax.numpy as jnp
import numpy as np

from .._objectives import check_wrt, leaf_at
from ._data import OFFSET

__all__ = ["Parameters", "parameters"]


class Parameters(eqx.Module):
    """The fitted parameters of a scene and their least-squares coordinates x.

    Attributes:
        names: the scene's fitted parameters (scene fields, profile parameters), in order.
        paths: the attribute path of each in the scene.
        start: the start value of each [SI], > 0.
        offset: whether the clock offset is fitted (it is the last unknown when it is).
        offset_start: the offset's start value t0 [s] (the offset itself when it is not fitted).
        time_scale: T0 = H / V0 of the start scene [s], the offset's unit in x.
        lower: the lower bound of each unknown in x (-inf for none).
        upper: the upper bound of each unknown in x (+inf for none).
    """

    names: tuple[str, ...] = eqx.field(static=True)
    paths: tuple[tuple[str, ...], ...] = eqx.field(static=True)
    start: np.ndarray
    offset: bool = eqx.field(static=True)
    offset_start: float
    time_scale: float
    lower: np.ndarray
    upper: np.ndarray

    @property
    def all_names(self) -> tuple[str, ...]:
        """The names of every unknown: the scene's parameters, then ``t_offset`` when fitted."""
        return self.names + ((OFFSET,) if self.offset else ())

    @property
    def size(self) -> int:
        """The number of unknowns (the offset included when fitted)."""
        return len(self.names) + int(self.offset)

    def values(self, x) -> dict[str, float]:
        """The SI values of the unknowns x.

        Args:
            x (np.ndarray): the unknowns, shape (size,).

        Returns:
            {name: SI value}, the offset [s] included when fitted.
        """
        x = np.asarray(x, dtype=np.float64)
        out = {name: float(p0 * math.exp(xi)) for name, p0, xi in zip(self.names, self.start, x)}
        if self.offset:
            out[OFFSET] = float(self.offset_start + self.time_scale * x[-1])
        return out

    def si_derivatives(self, x) -> np.ndarray:
        """d(SI value) / dx of each unknown: p for a log-mapped parameter, T0 for the offset.

        Args:
            x (np.ndarray): the unknowns.

        Returns:
            The diagonal of the map's Jacobian, shape (size,).
        """
        values = self.values(x)
        return np.array(
            [values[name] for name in self.names] + ([self.time_scale] if self.offset else []),
            dtype=np.float64,
        )

    def x_of(self, values: Mapping[str, float]) -> np.ndarray:
        """The unknowns x of SI values (the inverse of ``values``).

        Args:
            values: {name: SI value} for every unknown.

        Returns:
            x, shape (size,).
        """
        x = [math.log(values[name] / p0) for name, p0 in zip(self.names, self.start)]
        if self.offset:
            x.append((values[OFFSET] - self.offset_start) / self.time_scale)
        return np.array(x, dtype=np.float64)

    def traced(self, x):
        """The scene parameters and the offset as traced values of x (inside the residual program).

        Args:
            x (jax.Array): the unknowns.

        Returns:
            (list of the scene parameters' values [SI], the offset [s]).
        """
        start = jnp.asarray(self.start, dtype=jnp.float64)
        scene_values = [start[i] * jnp.exp(x[i]) for i in range(len(self.names))]
        t0, scale = jnp.asarray(self.offset_start), jnp.asarray(self.time_scale)
        offset = t0 + scale * x[-1] if self.offset else t0
        return scene_values, offset

    def scene_at(self, scene, values: Mapping[str, float]):
        """The scene with the fitted parameters set to ``values``.

        Args:
            scene: the start scene.
            values: {name: SI value} of the scene's parameters (the offset is ignored).

        Returns:
            The scene with those leaves replaced (float64 numbers).
        """
        return eqx.tree_at(
            lambda s: [leaf_at(s, path) for path in self.paths],
            scene,
            [float(values[name]) for name in self.names],
        )


def parameters(
    scene, fit: str | Sequence[str], *, offset: float, time_scale: float, fit_offset: bool = True, bounds=None
) -> Parameters:
    """The fitted parameters of a scene, checked (docs/model.md#calibration).

    Args:
        scene: the start ``Scene``.
        fit: the names of the scene fields or profile parameters to fit (``t_offset`` among them
            is the clock offset, fitted anyway unless ``fit_offset`` is False); none with the
            offset fitted: the offset alone.
        offset: the offset's start (or fixed) value [s].
        time_scale: T0 [s], the offset's unit in x.
        fit_offset: whether the offset is fitted.
        bounds (Mapping | None): {name: (lower, upper)} in SI units, either side None for none.

    Returns:
        The ``Parameters``.

    Raises:
        ValueError: naming the parameter: ``fit`` names none (and the offset is not fitted), one
            twice, or one that is no scene field or profile parameter, or one whose value is not a
            positive number; a bound of a parameter not fitted, not a pair, not above zero (for a
            scene parameter) or not on both sides of the start value.
    """
    names = (fit,) if isinstance(fit, str) else tuple(fit)
    if OFFSET in names:
        fit_offset = True
        names = tuple(name for name in names if name != OFFSET)
    if not names and not fit_offset:
        raise ValueError("fit=(): name at least one scene field or profile parameter, e.g. fit=('e_star',)")
    try:
        names, paths = check_wrt(scene, names) if names else ((), ())
    except ValueError as exc:
        raise ValueError(str(exc).replace("wrt=", "fit=", 1)) from None
    start = []
    for name, path in zip(names, paths):
        value = leaf_at(scene, path)
        if np.ndim(value) != 0:
            raise ValueError(f"fit={name!r}: an array parameter (shape {np.shape(value)}); fit scalar ones")
        value = float(value)
        if not (math.isfinite(value) and value > 0):
            raise ValueError(f"fit={name!r}: its value {value!r} must be > 0 (the fit keeps it positive)")
        start.append(value)
    start = np.array(start, dtype=np.float64)
    all_names = names + ((OFFSET,) if fit_offset else ())
    lower = np.full(len(all_names), -np.inf)
    upper = np.full(len(all_names), np.inf)
    for name, pair in dict(bounds or {}).items():
        if name not in all_names:
            raise ValueError(f"bounds[{name!r}]: not a fitted parameter (fitted: {', '.join(all_names)})")
        try:
            lo, hi = pair
        except (TypeError, ValueError):
            raise ValueError(f"bounds[{name!r}]={pair!r}: give (lower, upper), either None") from None
        i = all_names.index(name)
        value = offset if name == OFFSET else start[i]
        for side, bound in (("lower", lo), ("upper", hi)):
            if bound is None:
                continue
            bound = float(bound)
            if name != OFFSET and not bound > 0:
                raise ValueError(f"bounds[{name!r}]: the {side} bound {bound!r} must be > 0")
            if (side == "lower" and not bound < value) or (side == "upper" and not bound > value):
                raise ValueError(
                    f"bounds[{name!r}]: the {side} bound {bound!r} must lie "
                    f"{'below' if side == 'lower' else 'above'} the start value {value!r}"
                )
            x = (bound - offset) / time_scale if name == OFFSET else math.log(bound / value)
            (lower if side == "lower" else upper)[i] = x
    return Parameters(names, paths, start, fit_offset, float(offset), float(time_scale), lower, upper)
