"""``fit``: a scene fitted to a measured film, with uncertainties (docs/model.md#calibration).

The unknowns x (``_parameters``) minimise half the sum of squares of the weighted residuals

    r_i = (h_model(r_i, t_i - t_off; theta) - h_i) / sigma_i     (sigma_i = the median gap without sigmas)

and, with a measured restitution e +- sigma_e, the row (e_model(theta) - e) / sigma_e; the
Jacobian is the simulator's own derivative (``_residuals``), the solve scipy's trust-region
Gauss-Newton (``_least_squares``), the covariance the Gauss-Newton one (``_uncertainty``).
The grid and kernel are built at the start scene and held fixed; once converged they are
rebuilt at the estimate and the solve is repeated from it, so that the estimate's grid is its
own scene's.
"""

from __future__ import annotations

import math
import time
from collections.abc import Mapping, Sequence

import numpy as np

from .._checks import check_count, check_positive
from .._gradients import gradient_config, scene_model, value_and_grad
from .._model.discretise import GridConfig
from .._model.film_choice import solid_inertia
from .._model.film_spec import film_validity
from .._model.scales import Scene, scales
from .._names import FIT_GRID
from .._operators.films import checked_film
from .._resolution import auto_resolution, dry_impact
from .._simulate import check_scene
from .._solve import SolverConfig
from ._data import FilmData
from ._least_squares import least_squares, scan_offset, start_points
from ._parameters import Parameters, parameters
from ._record import FitResult
from ._residuals import FilmModel, jacobian_mode
from ._uncertainty import covariance

__all__ = ["fit", "DEFAULT_FIT_GRID"]

# the fit's default grid: 64 clustered cells (ehl_jax._names; docs/benchmarks.md, Calibration)
DEFAULT_FIT_GRID = FIT_GRID


class _Pinned:
    """An object with the scales and no bounce, for ``film_validity`` of a scene not run whole."""

    bounce = None

    def __init__(self, scene_scales):
        self.scales = scene_scales


def _check_radii(data: FilmData, model, length: float) -> None:
    r_out = float(model.grid.faces[-1]) * length
    beyond = np.flatnonzero(data.r > r_out)
    if beyond.size:
        i = beyond[0]
        raise ValueError(
            f"r_m[{i}] = {float(data.r[i])!r}: beyond the model's film, which ends at R_out = {r_out:.4g} m "
            "at the start values; drop the samples outside it or give the scene's body_radius"
        )


# a data span beyond this many times dry contact's approach (D(0) + t*) is refused before any solve
SPAN_LIMIT = 3.0


def _check_span(data: FilmData, scene, start_scales, config) -> None:
    """Data spanning far more time than the approach are refused before anything is compiled (the
    exact check follows the first run: ``scan_offset``)."""
    dry = dry_impact(
        min(max(float(scene.n), 1.0), 16.0), float(start_scales.stokes), float(config.initial_position)
    )
    approach = dry.t_end * float(start_scales.time)
    span = float(data.t[-1] - data.t[0])
    if span > SPAN_LIMIT * approach:
        raise ValueError(
            f"times: the data span {span:.4g} s, more than {SPAN_LIMIT:g} times the approach to rebound "
            f"onset at the start values (about {approach:.4g} s, dry contact's); the fit covers the "
            "approach only: drop the samples outside it, or start nearer the values that made the data"
        )


def _restitution_row(scene, p: Parameters, values, model, config, film):
    """(e_model, d e / dx) of the scene at ``values``: one bounce with its forward-mode gradient."""
    result = value_and_grad(
        "restitution", p.scene_at(scene, values), p.names, model=model, config=config, film=film
    )
    if not result.ok:
        return None
    row = np.array([result.gradient[name] * values[name] for name in p.names] + [0.0] * int(p.offset))
    return result.value, row


def fit(
    data: FilmData,
    scene: Scene,
    fit: str | Sequence[str] = ("e_star", "viscosity"),
    *,
    offset: float | None = None,
    fit_offset: bool = True,
    bounds: Mapping | None = None,
    starts: int = 1,
    grid: GridConfig | None = None,
    config: SolverConfig | None = None,
    film=None,
    mode: str = "auto",
    max_evaluations: int = 60,
    tolerance: float = 1e-8,
) -> FitResult:
    """Fit scene parameters to a measured film, with their covariance (docs/model.md#calibration).

    Minimises sum_i ((h_model(r_i, t_i - t_off) - h_i) / sigma_i)^2 over the named parameters
    (each kept positive by a log map) and the data clock's offset t_off, by scipy's trust-region
    Gauss-Newton on the simulator's exact Jacobian (forward mode unless there are more unknowns
    than samples). The samples must lie within the approach (from the run's start at D(0) H to
    rebound onset).

    Args:
        data: the measured film (``film_data`` or ``ehl_jax.io.read_film_csv``).
        scene: the start scene (SI); the fitted parameters start from its values.
        fit: the scene fields or profile parameters to fit ("e_star", "viscosity",
            "approach_speed", "mass", "n", "k", ...).
        offset: the model's t = 0 on the data's clock [s]: the start of the offset's fit (None:
            scanned at the start values) or, with ``fit_offset=False``, its fixed value (None:
            the first sample's time).
        fit_offset: whether the offset is fitted (default True: the data's clock is arbitrary).
        bounds: {name: (lower, upper)} in SI units (either side None), optional.
        starts: the number of starts (>= 1): the given values, then points scattered about them by
            a factor of about 2 (for a fit that may not be convex); the best end is kept.
        grid: the grid (default ``GridConfig(n_cells=64)``), built at the start scene, rebuilt at
            the estimate.
        config: the solver settings (default ``SolverConfig()``); its adjoint is set by ``mode``.
        film (AbstractFilm | None): the film model in the start scene's groups (None:
            incompressible), held fixed.
        mode: the Jacobian's AD mode: 'auto' (forward when unknowns <= samples), 'forward' or
            'reverse'.
        max_evaluations: the most residual evaluations of one solve (>= 2).
        tolerance: scipy's ftol, xtol and gtol (> 0).

    Returns:
        The ``FitResult``: estimate and standard errors (SI), covariance, correlations,
        identifiability, residuals, cost and the fitted scene.

    Raises:
        ValueError: naming the input: ``data`` not a ``FilmData``; a bad scene (``check_scene``);
            ``fit`` naming no parameter, one twice, one that is not a scene field or profile
            parameter or not positive; bad bounds; no more samples than unknowns; a sample radius
            beyond the model's film or a data span longer than its approach; a restitution without
            the gaps' sigmas; the model failing at the start values.
    """
    started = time.perf_counter()
    if not isinstance(data, FilmData):
        raise ValueError(
            f"data={type(data).__name__}: must be an ehl_jax.calibration.FilmData (film_data(...))"
        )
    check_scene(scene, warn=False)
    film = checked_film(film)
    starts = check_count("starts", starts)
    max_evaluations = check_count("max_evaluations", max_evaluations, minimum=2)
    tolerance = check_positive("tolerance", tolerance)
    grid = GridConfig(n_cells=DEFAULT_FIT_GRID) if grid is None else grid
    config = SolverConfig() if config is None else config
    gradient_config(config)  # the configuration's checks, before anything is built
    start_scales = scales(scene)
    time_scale = float(start_scales.time)
    scanned = fit_offset and offset is None
    offset_start = float(data.t[0]) if offset is None else float(offset)
    if not math.isfinite(offset_start):
        raise ValueError(f"offset={offset!r}: must be a finite time in s")
    p = parameters(
        scene, fit, offset=offset_start, time_scale=time_scale, fit_offset=fit_offset, bounds=bounds
    )
    rows = data.size + (data.restitution is not None)
    if rows <= p.size:
        raise ValueError(
            f"data: {data.size} sample(s) for {p.size} unknown(s) ({', '.join(p.all_names)}); a fit needs "
            "more samples than unknowns"
        )
    if data.restitution is not None and data.sigma is None:
        raise ValueError(
            "restitution: give the gaps' sigma_m too, so that the two kinds of data can be weighed"
        )
    _check_span(data, scene, start_scales, config)
    model = scene_model(scene, grid)
    _check_radii(data, model, float(start_scales.radius))
    film_model = FilmModel(data, scene, p, model, config, film, mode)
    weights = data.sigma if data.sigma is not None else np.full(data.size, float(np.median(data.h)))
    forward_config = _forward(config) if data.restitution is not None else None
    restitution_calls = [0]

    def residuals(x):
        evaluation = film_model(x)
        if not evaluation.ok:
            return None
        r = (evaluation.h - data.h) / weights
        jac = evaluation.jacobian / weights[:, None]
        if data.restitution is not None:
            restitution_calls[0] += 1
            row = _restitution_row(scene, p, p.values(x), film_model.model, forward_config, film)
            if row is None:
                return None
            e, sigma_e = data.restitution
            r = np.append(r, (row[0] - e) / sigma_e)
            jac = np.vstack([jac, row[1] / sigma_e])
        return r, jac

    def cost(x):
        out = residuals(x)
        return math.inf if out is None else 0.5 * float(out[0] @ out[0])

    x0 = np.zeros(p.size)
    solves, records = [], []
    for x_start in start_points(x0, starts, p.lower, p.upper, len(p.names)):
        if scanned:
            x_start = scan_offset(film_model, cost, x_start, float(data.t[0]), float(data.t[-1] - data.t[0]))
        try:
            solve = least_squares(
                film_model,
                residuals,
                x_start,
                p.lower,
                p.upper,
                max_evaluations=max_evaluations,
                tolerance=tolerance,
            )
        except ValueError:
            if not solves and x_start is x0:
                raise
            continue
        solves.append(solve)
        records.append(
            dict(
                start=p.values(solve.x0),
                end=p.values(solve.x),
                cost=solve.cost,
                iterations=solve.iterations,
                evaluations=solve.evaluations,
                calls=solve.calls,
                converged=solve.success,
            )
        )
    best = min(solves, key=lambda s: s.cost)
    # the grid of the estimate's own scene, and the solve again from the estimate
    fitted = p.scene_at(scene, p.values(best.x))
    film_model.repin(scene_model(fitted, grid))
    final = least_squares(
        film_model, residuals, best.x, p.lower, p.upper, max_evaluations=max_evaluations, tolerance=tolerance
    )
    x = final.x
    values = p.values(x)
    fitted = p.scene_at(scene, values)
    out = residuals(x)
    evaluation = film_model(x)
    uncertainty = covariance(
        out[1],
        out[0],
        list(p.all_names),
        p.si_derivatives(x),
        weighted=data.sigma is not None,
        log_mapped=len(p.names),
    )
    warnings = list(uncertainty["warnings"])
    if not final.success:
        warnings.append(f"the solve stopped before its tolerance: {final.message}")
    if len(records) > 1 and any(abs(r["cost"] - best.cost) > 1e-6 * max(best.cost, 1e-300) for r in records):
        warnings.append(
            f"the {len(records)} starts ended at {len({round(r['cost'], 9) for r in records})} different "
            "costs (the fit is not convex here); the best is kept"
        )
    before = int(np.sum(evaluation.model_times[data.times()[1]] < 0))
    if before:
        warnings.append(
            f"{before} sample(s) fall before the model's start (t = 0 at D(0) = "
            f"{float(config.initial_position):g} H): the model holds their gap at the start's"
        )
    validity = _validity(fitted, grid, before, warnings)
    wall_s = time.perf_counter() - started
    restitution_model = None
    if data.restitution is not None:
        row = _restitution_row(scene, p, values, film_model.model, forward_config, film)
        restitution_model = None if row is None else float(row[0])
    stderr = dict(zip(p.all_names, (float(v) for v in uncertainty["stderr"])))
    return FitResult(
        parameters=p.all_names,
        estimate=values,
        stderr=stderr,
        covariance=uncertainty["covariance"],
        correlations=uncertainty["correlations"],
        identifiable=dict(zip(p.all_names, uncertainty["identifiable"])),
        warnings=warnings,
        residual_rms=float(np.sqrt(np.mean((evaluation.h - data.h) ** 2))),
        weighted=data.sigma is not None,
        chi2=float(out[0] @ out[0]),
        dof=int(out[0].shape[0] - p.size),
        residual_variance=float(uncertainty["residual_variance"]),
        information_condition=float(uncertainty["information_condition"]),
        converged=final.success,
        message=final.message,
        scene=fitted,
        start=records[0]["start"],
        validity=validity,
        cost=dict(
            unknowns=p.size,
            iterations=sum(s.iterations for s in solves) + final.iterations,
            evaluations=sum(s.evaluations for s in solves) + final.evaluations,
            simulator_calls=film_model.calls,
            restitution_calls=restitution_calls[0],
            starts=len(solves),
            wall_s=wall_s,
            mode=jacobian_mode(mode, p.size, data.size),
            samples=data.size,
            grid_cells=grid.n_cells,
        ),
        starts=records,
        data=data,
        h_model=evaluation.h,
        times=data.times()[0],
        model_times=evaluation.model_times * float(scales(fitted).time),
        profiles=evaluation.profiles,
        radii=evaluation.radii,
        t_end=evaluation.t_end,
        restitution_model=restitution_model,
        grid=grid,
        config=config,
    )


def _forward(config: SolverConfig) -> SolverConfig:
    import diffrax as dfx
    import equinox as eqx

    return eqx.tree_at(lambda c: c.adjoint, config, dfx.ForwardMode())


def _validity(scene: Scene, grid: GridConfig, before: int, warnings: list) -> dict:
    """The model's validity for the fitted scene: the film's numbers, the solid's inertia, the
    grid against the automatic-resolution rule."""
    sc = scales(scene)
    n, stokes = float(scene.n), float(sc.stokes)
    out = dict(film=film_validity(scene, _Pinned(sc)), stokes=stokes, n=n)
    out["solid_inertia"] = solid_inertia(scene) if scene.density is not None else None
    if out["solid_inertia"] is not None and out["solid_inertia"]["level"] != "negligible":
        warnings.append(out["solid_inertia"]["message"])
    try:
        cells = auto_resolution(min(max(n, 1.0), 16.0), stokes, 0.01)[0].n_cells
    except ValueError:
        cells = None
    out["grid_cells"] = grid.n_cells
    out["cells_for_1pct_bubble"] = cells
    out["samples_before_start"] = before
    return out
