"""The residual model: the simulator's gap h(r, t) at the samples, and its Jacobian in the
unknowns x from the simulator's own derivatives (docs/model.md#calibration).

One program (jit-compiled once per data shape and parameter count) runs the approach solve
with the data's own times as its save times, t = (t_data - t_off) / T in the scene's T, so that
no time interpolation is added to the model's; the gap at each sample's radius is the linear
interpolant of the cell-centre gaps (r / L; inside the first centre the first cell's gap, where
dh/dr = 0 on the axis). The Jacobian is forward mode (``jax.jacfwd`` with
``diffrax.ForwardMode``) when there are no more unknowns than samples, the usual case, and
reverse mode (``jax.jacrev`` with a checkpoint at every step) otherwise; the value comes with it
from the same solve. The grid and kernel are those of a scene's primal values
(``ehl_jax.scene_model``), held fixed inside the program.
"""

from __future__ import annotations

import dataclasses

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp
import numpy as np

from .._gradients import every_step_checkpoints
from .._model.dynamics import gap, profile_forcing, split_state
from .._model.scales import scales
from .._names import FIT_MODES
from .._objectives import leaf_at
from .._solve import SolverConfig, approach_event, integrate, start_state, traced_config
from .._status import Status
from ._data import FilmData
from ._parameters import Parameters

__all__ = ["Evaluation", "FilmModel", "MODES", "jacobian_mode"]

MODES = FIT_MODES  # ehl_jax._names


def jacobian_mode(mode: str, unknowns: int, samples: int) -> str:
    """The AD mode of the Jacobian: forward when unknowns <= samples (one tangent per unknown),
    reverse otherwise (one pull-back per residual).

    Args:
        mode: 'auto', 'forward' or 'reverse'.
        unknowns: the number of unknowns.
        samples: the number of residuals the simulator gives.

    Returns:
        'forward' or 'reverse'.

    Raises:
        ValueError: if ``mode`` is not one of ``MODES``.
    """
    if mode not in MODES:
        raise ValueError(f"mode={mode!r}: allowed are {', '.join(MODES)}")
    if mode != "auto":
        return mode
    return "forward" if unknowns <= samples else "reverse"


def _sample(
    x, paths, start, offset_start, time_scale, fit_offset, scene, model, config, film, times, index, radius
):
    """(h at the samples [m], aux) of the unknowns x (traced)."""
    count = len(paths)
    values = [start[i] * jnp.exp(x[i]) for i in range(count)]
    offset = offset_start + time_scale * x[count] if fit_offset else offset_start
    scene = eqx.tree_at(lambda s: [leaf_at(s, p) for p in paths], scene, values)
    sc = scales(scene)
    forcing = profile_forcing(model, scene.profile, sc.stokes, sc, film)
    t = jnp.clip((times - offset) / sc.time, 0.0, config.t_max)
    sol = integrate(
        forcing,
        model,
        config,
        start_state(model, config),
        0.0,
        config.t_max,
        approach_event(),
        dfx.SaveAt(subs=(dfx.SubSaveAt(ts=t), dfx.SubSaveAt(t1=True))),
    )
    profiles = jax.vmap(lambda y: gap(split_state(y), forcing))(sol.ys[0])
    centres = model.grid.centres
    h = jax.vmap(lambda i, q: jnp.interp(q, centres, profiles[i]))(index, radius / sc.radius) * sc.height
    aux = dict(
        h=h,
        profiles=profiles * sc.height,
        radii=centres * sc.radius,
        model_times=(times - offset) / sc.time,
        t_end=sol.ts[1][-1] * sc.time,
        t_end_model=sol.ts[1][-1],
        event=sol.result == dfx.RESULTS.event_occurred,
        contact=sol.event_mask[1],
    )
    return h, aux


@eqx.filter_jit
def _program(x, static, arrays, scene, model, config, film, data_arrays):
    paths, fit_offset, reverse = static
    start, offset_start, time_scale = arrays
    times, index, radius = data_arrays

    def fn(q):
        return _sample(
            q,
            paths,
            start,
            offset_start,
            time_scale,
            fit_offset,
            scene,
            model,
            config,
            film,
            times,
            index,
            radius,
        )

    jac = jax.jacrev if reverse else jax.jacfwd
    return jac(fn, has_aux=True)(x)


@dataclasses.dataclass
class Evaluation:
    """One evaluation of the residual model at x (NumPy values).

    Attributes:
        x: the unknowns.
        h: the model's gap at each sample [m] (inf for a sample past the run's end).
        jacobian: dh/dx, shape (m, size) [m per unit of x].
        ok: whether the run reached rebound onset (or contact) with every sample inside it.
        status: 'rebound', 'contact', 'past_end' (a sample after the run's end or a non-finite
            gap) or 'failed' (the solver stopped otherwise).
        t_end: the run's end on the model's clock [s].
        model_times: each distinct sample time on the model's clock [T].
        profiles: the model's gap on the cell centres at each distinct time [m], (n_t, N).
        radii: the cell centres [m].
    """

    x: np.ndarray
    h: np.ndarray
    jacobian: np.ndarray
    ok: bool
    status: str
    t_end: float
    model_times: np.ndarray
    profiles: np.ndarray
    radii: np.ndarray


class FilmModel:
    """The residual model of one data set, scene and discretisation; counts its evaluations.

    Args:
        data: the ``FilmData``.
        scene: the start scene.
        parameters: the ``Parameters`` (the unknowns).
        model: the discretisation held fixed (``ehl_jax.scene_model``); ``repin`` replaces it.
        config: the solver configuration (its adjoint is set here by the mode).
        film: the film model (None: incompressible), its groups held fixed.
        mode: 'auto', 'forward' or 'reverse' (``jacobian_mode``).
    """

    def __init__(
        self, data: FilmData, scene, parameters: Parameters, model, config: SolverConfig, film, mode="auto"
    ):
        self.data = data
        self.scene = jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype=jnp.float64), scene)
        self.parameters = parameters
        self.model = model
        self.mode = jacobian_mode(mode, parameters.size, data.size)
        adjoint = dfx.ForwardMode() if self.mode == "forward" else dfx.RecursiveCheckpointAdjoint()
        self.config = traced_config(every_step_checkpoints(eqx.tree_at(lambda c: c.adjoint, config, adjoint)))
        self.film = (
            None
            if film is None
            else jax.tree_util.tree_map(lambda v: jnp.asarray(v, dtype=jnp.float64), film)
        )
        times, index = data.times()
        self._data_arrays = (jnp.asarray(times), jnp.asarray(index), jnp.asarray(data.r))
        self._static = (parameters.paths, parameters.offset, self.mode == "reverse")
        self._arrays = tuple(
            jnp.asarray(v, dtype=jnp.float64)
            for v in (parameters.start, parameters.offset_start, parameters.time_scale)
        )
        self.calls = 0
        self._last: Evaluation | None = None

    def repin(self, model) -> None:
        """Hold another discretisation fixed from now on (the grid of the estimate's scene).

        Args:
            model: the new ``Discretisation`` (same number of cells: no recompilation).
        """
        self.model = model
        self._last = None

    def __call__(self, x) -> Evaluation:
        """The evaluation at x (cached for the last x).

        Args:
            x (np.ndarray): the unknowns.

        Returns:
            The ``Evaluation``.
        """
        x = np.asarray(x, dtype=np.float64)
        if self._last is not None and np.array_equal(self._last.x, x):
            return self._last
        jac, aux = _program(
            jnp.asarray(x),
            self._static,
            self._arrays,
            self.scene,
            self.model,
            self.config,
            self.film,
            self._data_arrays,
        )
        self.calls += 1
        h = np.asarray(aux["h"])
        jacobian = np.asarray(jac)
        event, contact = bool(aux["event"]), bool(aux["contact"])
        finite = bool(np.all(np.isfinite(h)) and np.all(np.isfinite(jacobian)))
        status = "failed" if not event else ("contact" if contact else Status.rebound.name)
        if event and not finite:
            status = "past_end"
        t_model = np.asarray(aux["model_times"])
        ok = event and finite and bool(np.all(t_model <= float(aux["t_end_model"])))
        if event and finite and not ok:
            status = "past_end"
        self._last = Evaluation(
            x=x,
            h=h,
            jacobian=jacobian,
            ok=ok,
            status=status,
            t_end=float(aux["t_end"]),
            model_times=t_model,
            profiles=np.asarray(aux["profiles"]),
            radii=np.asarray(aux["radii"]),
        )
        return self._last
