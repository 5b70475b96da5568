"""The record of a fit: the estimate and its standard errors in SI units, the covariance and
correlations, the residuals, the cost, the fitted scene and the model's validity for it
(docs/model.md#calibration).
"""

from __future__ import annotations

import dataclasses

import numpy as np

from ._data import FilmData

__all__ = ["FitResult"]


def _matrix(names, values) -> dict:
    return {a: {b: float(values[i, j]) for j, b in enumerate(names)} for i, a in enumerate(names)}


@dataclasses.dataclass
class FitResult:
    """What a fit found (``ehl_jax.fit``).

    Attributes:
        parameters: the unknowns' names: the scene's parameters, then ``t_offset`` when fitted.
        estimate: {name: value} [SI: Pa, Pa s, m/s, kg, ...; the offset in s].
        stderr: {name: standard error} [SI], from the Gauss-Newton covariance.
        covariance: the covariance matrix of the unknowns (SI), in the order of ``parameters``.
        correlations: the correlation matrix.
        identifiable: {name: whether the data determine it} (``_uncertainty.covariance``).
        warnings: sentences on identifiability, convergence and validity.
        residual_rms: the RMS of h_model - h_data over the samples [m].
        weighted: whether the data gave sigmas (then chi2 is meaningful and s^2 = 1).
        chi2: the sum of the squared weighted residuals (residuals over sigma; over the median gap
            without sigmas).
        dof: samples (and restitution) minus unknowns.
        residual_variance: s^2, the scale of the covariance (1 with sigmas).
        information_condition: the condition number of J^T J in the unknowns x.
        converged: whether the last solve met its tolerance.
        message: scipy's message of the last solve.
        scene: the fitted ``Scene``.
        start: {name: start value} [SI].
        validity: the model's validity for the fitted scene (film, solid, grid, samples outside the run).
        cost: iterations, evaluations, simulator calls and wall time, with the Jacobian mode.
        starts: one record per start (start and end values, cost, iterations).
        data: the ``FilmData``.
        h_model: the model's gap at each sample [m].
        times: the distinct sample times [s] (data clock).
        model_times: the same on the model's clock [s] (from the run's start).
        profiles: the model's gap on the cell centres at each distinct time [m], (n_t, N).
        radii: the cell centres [m].
        t_end: the fitted run's rebound onset on the model's clock [s].
        restitution_model: the model's restitution at the estimate, when the data gave one.
        grid: the ``GridConfig`` of the fit.
        config: the ``SolverConfig`` of the fit.
    """

    parameters: tuple
    estimate: dict
    stderr: dict
    covariance: np.ndarray
    correlations: np.ndarray
    identifiable: dict
    warnings: list
    residual_rms: float
    weighted: bool
    chi2: float
    dof: int
    residual_variance: float
    information_condition: float
    converged: bool
    message: str
    scene: object
    start: dict
    validity: dict
    cost: dict
    starts: list
    data: FilmData
    h_model: np.ndarray
    times: np.ndarray
    model_times: np.ndarray
    profiles: np.ndarray
    radii: np.ndarray
    t_end: float
    restitution_model: float | None
    grid: object
    config: object

    @property
    def residuals(self) -> np.ndarray:
        """h_model - h_data at each sample [m]."""
        return self.h_model - self.data.h

    def interval(self, name: str, k: float = 2.0) -> tuple[float, float]:
        """The estimate of ``name`` plus and minus ``k`` standard errors.

        Args:
            name: a fitted parameter.
            k: the number of standard errors.

        Returns:
            (lower, upper) [SI].
        """
        return (self.estimate[name] - k * self.stderr[name], self.estimate[name] + k * self.stderr[name])

    def as_dict(self) -> dict:
        """fit.json's content (without the scene's settings, which ``ehl_jax.io.write_fit`` adds).

        Returns:
            A JSON-ready dict: ``estimate`` and ``stderr`` first (name -> SI value), then
            ``covariance`` and ``correlations`` (name -> name -> value), ``identifiable``,
            ``residual_rms_m``, the chi-square and degrees of freedom, ``warnings``,
            ``validity``, ``cost``, ``starts`` and ``data`` (sample count, time span, radii).
        """
        names = list(self.parameters)
        return dict(
            estimate=dict(self.estimate),
            stderr=dict(self.stderr),
            units={name: _unit(name) for name in names},
            covariance=_matrix(names, self.covariance),
            correlations=_matrix(names, self.correlations),
            identifiable=dict(self.identifiable),
            start=dict(self.start),
            residual_rms_m=self.residual_rms,
            weighted=self.weighted,
            chi2=self.chi2,
            dof=self.dof,
            reduced_chi2=self.chi2 / self.dof if self.dof > 0 else None,
            residual_variance=self.residual_variance,
            information_condition=self.information_condition,
            converged=self.converged,
            message=self.message,
            restitution_model=self.restitution_model,
            t_end_model_s=self.t_end,
            warnings=list(self.warnings),
            validity=self.validity,
            cost=dict(self.cost),
            starts=list(self.starts),
            data=dict(
                samples=self.data.size,
                frames=int(self.times.size),
                t_first_s=float(self.data.t[0]),
                t_last_s=float(self.data.t[-1]),
                r_max_m=float(np.max(self.data.r)),
                sigma_given=self.data.sigma is not None,
                restitution=None if self.data.restitution is None else list(self.data.restitution),
            ),
        )


_UNITS = dict(
    approach_speed="m/s",
    mass="kg",
    e_star="Pa",
    viscosity="Pa s",
    density="kg/m^3",
    poisson="1",
    body_radius="m",
    t_offset="s",
    n="1",
    k="m^(n-1)",
)


def _unit(name: str) -> str:
    return _UNITS.get(name, "SI")
