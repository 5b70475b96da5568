"""Value and gradient of design objectives with respect to the scene's fields.

The gradient flows through the scales, the shape r^n on the grid (cell centres are off the
axis, so d r^n / dn = r^n ln r is finite), the diffrax solve and the located event time
(diffrax differentiates the event's root by the implicit function theorem). The grid and
kernel are built from the primal values outside the traced graph.

Forward mode (``ForwardMode`` + jacfwd, the default) and reverse mode
(``RecursiveCheckpointAdjoint``) are both available. The default follows
benchmarks/gradient.py: for the three design parameters at n = 3, St = 1000, value and
gradient cost about 3.2x the forward run in forward mode and 6.1x in reverse mode. A failed run
gives NaN value and gradient with its status beside them.
"""

from __future__ import annotations

from collections.abc import Callable

import diffrax as dfx
import equinox as eqx
import jax
import jax.numpy as jnp

from .api import check_config, check_exponent, check_positive
from .discretise import GridConfig, discretise
from .dynamics import Discretisation, gap, split_state
from .observables import bubble_volume, dimple_depth
from .scales import Scene, scales
from .smooth import Smoothing, smooth_bubble_volume, smooth_contact_area, soft_min
from .solve import STATUS_MESSAGES, SolverConfig, Status, power_law_forcing, solve, traced_config

__all__ = ["DesignOutputs", "GradientResult", "OBJECTIVES", "SCENE_FIELDS", "value_and_grad", "value_and_grad_dimensionless"]

SCENE_FIELDS = ("n", "k", "approach_speed", "mass", "e_star", "viscosity")
DIMENSIONLESS_FIELDS = ("n", "stokes")
DEFAULT_CONTACT_THRESHOLD = 1e-3  # in H: a gap below a thousandth of the dry indentation


class DesignOutputs(eqx.Module):
    """Differentiable observables of the end state. Smooth ones by default; '_exact' ones
    have the argmin and the rim cut-off (their gradient jumps as the rim changes cells).
    Physical ones are in SI (m^3, m^2); the others in the solver's units (H L^2, L^2, H, T)."""

    bubble_volume: jax.Array
    bubble_volume_exact: jax.Array
    bubble_volume_physical: jax.Array
    contact_area: jax.Array
    contact_area_physical: jax.Array
    dimple_depth: jax.Array
    h_min: jax.Array
    t_end: jax.Array
    u_center: jax.Array


OBJECTIVES: dict[str, Callable[[DesignOutputs], jax.Array]] = {
    name: (lambda field: (lambda out: getattr(out, field)))(name)
    for name in DesignOutputs.__annotations__
}


class GradientResult(eqx.Module):
    """value, gradient (a dict by parameter name), and the run's status and message."""

    value: float
    gradient: dict
    status: str = eqx.field(static=True)
    message: str = eqx.field(static=True)

    @property
    def ok(self) -> bool:
        return self.status in ("rebound", "contact")


def _outputs(n, stokes, volume_unit, area_unit, threshold, model: Discretisation, config: SolverConfig, smoothing: Smoothing):
    forcing = power_law_forcing(model, n, stokes)
    trajectory = solve(forcing, model, config)
    state = split_state(trajectory.end_state)
    h = gap(state, forcing)
    smooth_volume = smooth_bubble_volume(model.grid, h, smoothing)
    area = smooth_contact_area(model.grid, h, threshold)
    outputs = DesignOutputs(
        bubble_volume=smooth_volume,
        bubble_volume_exact=bubble_volume(model, h),
        bubble_volume_physical=smooth_volume * volume_unit,
        contact_area=area,
        contact_area_physical=area * area_unit,
        dimple_depth=dimple_depth(h),
        h_min=soft_min(model.grid, h, smoothing)[0],
        t_end=trajectory.t_end,
        u_center=state.displacement[0],
    )
    return outputs, trajectory.status


def _resolve(objective) -> Callable[[DesignOutputs], jax.Array]:
    if callable(objective):
        return objective
    try:
        return OBJECTIVES[objective]
    except KeyError:
        raise ValueError(f"objective={objective!r}: allowed are {', '.join(OBJECTIVES)} or a callable") from None


def _differentiate(fn, params: dict, mode: str):
    """(value, grads, status) of fn(params) -> (scalar, status), in reverse or forward mode."""
    if mode == "reverse":
        (value, status), grads = jax.value_and_grad(fn, has_aux=True)(params)
    elif mode == "forward":
        def with_value(p):
            value, status = fn(p)
            return value, (value, status)

        grads, (value, status) = jax.jacfwd(with_value, has_aux=True)(params)
    else:
        raise ValueError(f"mode={mode!r}: allowed are 'reverse', 'forward'")
    return value, grads, status


@eqx.filter_jit
def _scene_value_and_grad(objective, params, scene, model, config, smoothing, threshold_m, mode):
    def fn(p):
        sc = scales(eqx.tree_at(lambda s: [getattr(s, k) for k in p], scene, list(p.values())))
        n = p.get("n", scene.n)
        threshold = DEFAULT_CONTACT_THRESHOLD if threshold_m is None else threshold_m / sc.height
        out, status = _outputs(n, sc.stokes, sc.volume, sc.radius**2, threshold, model, config, smoothing)
        return objective(out), status

    return _differentiate(fn, params, mode)


@eqx.filter_jit
def _dimensionless_value_and_grad(objective, params, base, model, config, smoothing, threshold, mode):
    def fn(p):
        values = {**base, **p}
        out, status = _outputs(values["n"], values["stokes"], 1.0, 1.0, threshold, model, config, smoothing)
        return objective(out), status

    return _differentiate(fn, params, mode)


def _config_for(mode: str, config: SolverConfig | None) -> SolverConfig:
    config = config or SolverConfig()
    check_config(config)
    if mode == "forward" and not isinstance(config.adjoint, dfx.ForwardMode):
        config = eqx.tree_at(lambda c: c.adjoint, config, dfx.ForwardMode())
    return traced_config(config)  # tolerances traced: no recompilation when they change


def _package(value, grads, status) -> GradientResult:
    status = Status(int(status))
    ok = status in (Status.rebound, Status.contact)
    nan = float("nan")
    gradient = {k: (float(v) if ok else nan) for k, v in grads.items()}
    return GradientResult(float(value) if ok else nan, gradient, status.name, STATUS_MESSAGES[status])


def _check_wrt(wrt, allowed) -> tuple[str, ...]:
    wrt = (wrt,) if isinstance(wrt, str) else tuple(wrt)
    bad = [w for w in wrt if w not in allowed]
    if bad or not wrt:
        raise ValueError(f"wrt={wrt!r}: allowed are {', '.join(allowed)}")
    return wrt


def value_and_grad(
    objective,
    scene: Scene,
    wrt=("n", "k", "approach_speed"),
    *,
    config: SolverConfig | None = None,
    grid: GridConfig | None = None,
    model: Discretisation | None = None,
    smoothing: Smoothing = Smoothing(),
    contact_threshold: float | None = None,
    mode: str = "forward",
) -> GradientResult:
    """Objective of a physical scene and its gradient with respect to the fields ``wrt``.

    objective: a name of OBJECTIVES (e.g. "bubble_volume_physical", "contact_area_physical")
    or a callable DesignOutputs -> scalar. contact_threshold: gap [m] below which the smooth
    contact area counts (default 1e-3 H). mode: "forward" (default) or "reverse". model: a prebuilt
    discretisation, to keep the grid fixed across calls (finite differences, sweeps).
    The scene's numbers become float64 arrays, so new values reuse the compiled program.
    """
    wrt = _check_wrt(wrt, SCENE_FIELDS)
    n = check_exponent(scene.n)
    for name in SCENE_FIELDS[1:]:
        check_positive(name, getattr(scene, name))
    scene = jax.tree_util.tree_map(lambda x: jnp.asarray(x, dtype=jnp.float64), scene)
    stokes = float(scales(scene).stokes)
    model = model or discretise(grid or GridConfig(), n, stokes)
    params = {k: jnp.asarray(getattr(scene, k), dtype=jnp.float64) for k in wrt}
    value, grads, status = _scene_value_and_grad(
        _resolve(objective), params, scene, model, _config_for(mode, config), smoothing, contact_threshold, mode
    )
    return _package(value, grads, status)


def value_and_grad_dimensionless(
    objective,
    n,
    stokes,
    wrt=("n", "stokes"),
    *,
    config: SolverConfig | None = None,
    grid: GridConfig | None = None,
    model: Discretisation | None = None,
    smoothing: Smoothing = Smoothing(),
    contact_threshold: float = DEFAULT_CONTACT_THRESHOLD,
    mode: str = "forward",
) -> GradientResult:
    """Objective of the dimensionless problem (n, St) and its gradient in n and/or St."""
    wrt = _check_wrt(wrt, DIMENSIONLESS_FIELDS)
    n = check_exponent(n)
    stokes = check_positive("stokes", stokes)
    model = model or discretise(grid or GridConfig(), n, stokes)
    base = {"n": jnp.asarray(n), "stokes": jnp.asarray(stokes)}
    params = {k: base[k] for k in wrt}
    value, grads, status = _dimensionless_value_and_grad(
        _resolve(objective), params, base, model, _config_for(mode, config), smoothing, contact_threshold, mode
    )
    return _package(value, grads, status)
