"""The uncertainty of a fit: the covariance from the Gauss-Newton information, correlations,
and whether each parameter is identifiable from the data given (docs/model.md#calibration).

With J the Jacobian of the weighted residuals in the unknowns x (at the estimate), the
information is J^T J and

    Cov_x = s^2 (J^T J)^-1,   s^2 = 1 with the data's sigmas,  s^2 = |r|^2 / (m - p) without,

from the SVD J = U S V^T (Cov_x = s^2 V S^-2 V^T); the SI covariance is D Cov_x D with D the
map's derivatives (p for a log-mapped parameter, T0 for the offset). A parameter is flagged
not identifiable when the information is near-singular (its condition number above
``CONDITION_LIMIT``), when its relative standard error exceeds ``RELATIVE_LIMIT``, or when it
is correlated above ``CORRELATION_LIMIT`` with another.
"""

from __future__ import annotations

import numpy as np

__all__ = ["CONDITION_LIMIT", "CORRELATION_LIMIT", "RELATIVE_LIMIT", "covariance"]

CONDITION_LIMIT = 1e10
CORRELATION_LIMIT = 0.99
RELATIVE_LIMIT = 1.0


def covariance(jacobian, residuals, names, derivatives, *, weighted: bool, log_mapped: int) -> dict:
    """Covariance, standard errors, correlations and identifiability of the unknowns.

    Args:
        jacobian (np.ndarray): d(weighted residual)/dx at the estimate, (m, p).
        residuals (np.ndarray): the weighted residuals at the estimate, (m,).
        names (Sequence[str]): the unknowns' names (p).
        derivatives (np.ndarray): d(SI value)/dx of each unknown (p).
        weighted: whether the residuals are divided by the data's sigmas (then s^2 = 1).
        log_mapped: how many leading unknowns are log-mapped (their relative error is their
            standard error in x).

    Returns:
        A dict: ``covariance`` (p x p, SI), ``stderr`` (p, SI), ``correlations`` (p x p),
        ``information_condition`` (cond of J^T J), ``residual_variance`` s^2, ``dof`` m - p,
        ``identifiable`` (p booleans) and ``warnings`` (sentences).
    """
    jacobian = np.asarray(jacobian, dtype=np.float64)
    residuals = np.asarray(residuals, dtype=np.float64)
    m, p = jacobian.shape
    dof = m - p
    s2 = 1.0 if weighted else float(residuals @ residuals) / max(dof, 1)
    _, sv, vt = np.linalg.svd(jacobian, full_matrices=False)
    top = sv[0] if sv.size and sv[0] > 0 else 1.0
    condition = float((top / sv[-1]) ** 2) if sv[-1] > 0 else float("inf")
    inverse = np.where(sv > top * 1e-15, 1.0 / np.where(sv > 0, sv, 1.0) ** 2, np.inf)
    with np.errstate(invalid="ignore"):
        cov_x = (vt.T * inverse) @ vt * s2 if np.all(np.isfinite(inverse)) else np.full((p, p), np.inf)
    d = np.asarray(derivatives, dtype=np.float64)
    cov = cov_x * np.outer(d, d)
    stderr = np.sqrt(np.abs(np.diag(cov)))
    with np.errstate(invalid="ignore", divide="ignore"):
        corr = cov / np.outer(stderr, stderr)
    warnings = []
    identifiable = [True] * p
    if condition > CONDITION_LIMIT:
        weakest = vt[-1]
        involved = [names[i] for i in np.argsort(-np.abs(weakest)) if abs(weakest[i]) > 0.3]
        warnings.append(
            f"the information J^T J is near-singular (condition {condition:.3g} > {CONDITION_LIMIT:g}): the "
            f"data do not determine {' and '.join(involved)} (its least-determined direction)"
        )
        for name in involved:
            identifiable[names.index(name)] = False
    relative = np.sqrt(np.abs(np.diag(cov_x)))
    for i in range(min(log_mapped, p)):
        if not relative[i] <= RELATIVE_LIMIT:
            identifiable[i] = False
            warnings.append(
                f"{names[i]}: relative standard error {relative[i]:.3g} > {RELATIVE_LIMIT:g}: not "
                "identifiable from these data"
            )
    for i in range(p):
        for j in range(i + 1, p):
            if abs(corr[i, j]) > CORRELATION_LIMIT:
                identifiable[i] = identifiable[j] = False
                warnings.append(
                    f"{names[i]} and {names[j]} are correlated {corr[i, j]:+.4f} (|c| > {CORRELATION_LIMIT}):"
                    " the data determine a combination of them, not each"
                )
    return dict(
        covariance=cov,
        stderr=stderr,
        correlations=corr,
        information_condition=condition,
        residual_variance=s2,
        dof=dof,
        identifiable=identifiable,
        warnings=warnings,
    )
