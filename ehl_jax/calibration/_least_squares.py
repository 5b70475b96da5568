"""The least-squares solve: scipy's trust-region reflective Gauss-Newton / Levenberg-Marquardt
(``scipy.optimize.least_squares(method="trf")``) on the residual model's exact Jacobians, the
clock offset's start from a scan, and several starts where the fit is not convex
(docs/model.md#calibration).

Why scipy and not optimistix's ``LevenbergMarquardt``: every residual evaluation is one solve
of the simulator, already one compiled program with its Jacobian; the outer loop's own work is
a few small SVDs, so nothing is gained by tracing it too, while tracing it would compile the
solve inside a loop of unknown length. scipy's loop takes bounds (the optional bounds of the
fit), steps back from a trial point where the run fails or a sample falls past the run's end (a
non-finite residual shrinks its trust region), and lets each evaluation be counted.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable

import numpy as np
import scipy.optimize

from ._residuals import FilmModel

__all__ = ["Solve", "least_squares", "scan_offset", "start_points", "OFFSET_SCAN"]

# candidate offsets of the scan (the cost at each from one solve)
OFFSET_SCAN = 24


@dataclasses.dataclass
class Solve:
    """One least-squares solve from one start.

    Attributes:
        x0: the start.
        x: the end.
        cost: half the sum of the squared weighted residuals at the end.
        iterations: the Jacobian evaluations (one per accepted Gauss-Newton step, and the start).
        evaluations: the residual evaluations (trial points included).
        calls: the simulator runs (each a solve with its tangents), the scan's included.
        success: whether scipy met a tolerance (not the evaluation limit).
        message: scipy's message.
        wall_s: the wall time [s].
    """

    x0: np.ndarray
    x: np.ndarray
    cost: float
    iterations: int
    evaluations: int
    calls: int
    success: bool
    message: str
    wall_s: float


def least_squares(
    film_model: FilmModel,
    residuals: Callable,
    x0: np.ndarray,
    lower: np.ndarray,
    upper: np.ndarray,
    *,
    max_evaluations: int = 60,
    tolerance: float = 1e-8,
) -> Solve:
    """Minimise half the sum of squares of ``residuals(x)`` from ``x0`` (Gauss-Newton with a
    trust region, scipy's 'trf').

    Args:
        film_model: the residual model (for its call count).
        residuals: x -> (weighted residuals, their Jacobian), or None where the model fails at x.
        x0: the start.
        lower: lower bounds of x (-inf for none).
        upper: upper bounds of x (+inf for none).
        max_evaluations: the most residual evaluations.
        tolerance: scipy's ftol, xtol and gtol.

    Returns:
        The ``Solve``.

    Raises:
        ValueError: if the model fails at the start.
    """
    calls0 = film_model.calls
    started = time.perf_counter()
    first = residuals(x0)
    if first is None:
        raise ValueError(
            "the model fails at the start values (a sample falls past the run's end or the solve stops); "
            "give start values nearer the data"
        )
    size = first[0].shape[0]

    def fun(x):
        out = residuals(x)
        return np.full(size, np.inf) if out is None else out[0]

    def jac(x):
        out = residuals(x)
        return out[1]

    result = scipy.optimize.least_squares(
        fun,
        np.clip(x0, lower, upper),
        jac=jac,
        bounds=(lower, upper),
        method="trf",
        x_scale=1.0,
        ftol=tolerance,
        xtol=tolerance,
        gtol=tolerance,
        max_nfev=max_evaluations,
    )
    return Solve(
        x0=np.asarray(x0, dtype=np.float64),
        x=np.asarray(result.x, dtype=np.float64),
        cost=float(result.cost),
        iterations=int(result.njev),
        evaluations=int(result.nfev),
        calls=film_model.calls - calls0,
        success=bool(result.status > 0),
        message=str(result.message),
        wall_s=time.perf_counter() - started,
    )


def scan_offset(
    film_model: FilmModel, cost: Callable, x: np.ndarray, first_time: float, span: float
) -> np.ndarray:
    """x with the clock offset of least cost among ``OFFSET_SCAN`` candidates (the other unknowns
    kept).

    The first run starts the model at the first sample (offset = first sample time); its end
    t_end bounds the offsets for which every sample lies inside the run: [t_last - t_end,
    t_first].

    Args:
        film_model: the residual model (its last unknown is the offset).
        cost: x -> the cost (inf where the model fails).
        x: the unknowns; its offset is replaced.
        first_time: the first sample's time [s].
        span: the data's time span t_last - t_first [s].

    Returns:
        x with the best offset.

    Raises:
        ValueError: if the data span more time than the model's approach at these values.
    """
    p = film_model.parameters
    x = np.array(x, dtype=np.float64)
    x[-1] = (first_time - p.offset_start) / p.time_scale
    evaluation = film_model(x)
    if evaluation.status == "failed":
        raise ValueError("the model's run fails at the start values; give start values nearer the data")
    if span >= evaluation.t_end:
        raise ValueError(
            f"times: the data span {span:.4g} s, longer than the model's approach to rebound onset "
            f"({evaluation.t_end:.4g} s at the start values); the fit covers the approach only: drop the "
            "samples after rebound, or start nearer the values that made the data"
        )
    offsets = np.linspace(first_time + span - evaluation.t_end, first_time, OFFSET_SCAN + 1)[1:]
    best, best_cost = x, cost(x)
    for offset in offsets:
        trial = x.copy()
        trial[-1] = (offset - p.offset_start) / p.time_scale
        value = cost(trial)
        if value < best_cost:
            best, best_cost = trial, value
    return best


def start_points(
    x0: np.ndarray, count: int, lower: np.ndarray, upper: np.ndarray, scene_size: int, spread=math.log(2.0)
):
    """``count`` starts: ``x0``, then points about it (the scene parameters each scattered by a
    factor of about ``exp(spread)``, a fixed sequence, inside the bounds; the offset is scanned at
    each).

    Args:
        x0: the first start.
        count: how many (>= 1).
        lower: lower bounds of x.
        upper: upper bounds of x.
        scene_size: how many leading unknowns are scene parameters.
        spread: the standard deviation of the scatter in ln p.

    Returns:
        A list of ``count`` starts.
    """
    rng = np.random.default_rng(20240601)
    out = [np.array(x0, dtype=np.float64)]
    for _ in range(count - 1):
        x = np.array(x0, dtype=np.float64)
        x[:scene_size] += spread * rng.standard_normal(scene_size)
        out.append(np.clip(x, lower + 1e-9, upper - 1e-9))
    return out
