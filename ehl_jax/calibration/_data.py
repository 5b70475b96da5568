"""The measured film: samples (t, r, h[, sigma]) of the gap, checked at the door
(docs/model.md#calibration).

A laboratory's film measurement (interferometry, a capacitance probe on the axis) gives the gap
h at radii r and times t on its own clock; the clock's origin is arbitrary (its offset from the
model's start is a nuisance parameter of the fit). A central-gap time series is the special case
r = 0 at every sample.
"""

from __future__ import annotations

import math

import equinox as eqx
import numpy as np

__all__ = ["OFFSET", "FilmData", "film_data", "check_restitution"]

# the name of the data clock's offset among the fitted parameters: the model's t = 0 on the data's clock [s]
OFFSET = "t_offset"


class FilmData(eqx.Module):
    """Samples of the measured gap, sorted by time (docs/model.md#calibration).

    Build one with ``film_data`` (which checks it) or ``ehl_jax.io.read_film_csv``.

    Attributes:
        t: the sample times on the data's clock [s], non-decreasing, shape (m,).
        r: the radii from the axis [m], >= 0, shape (m,).
        h: the measured gaps [m], > 0, shape (m,).
        sigma: the standard deviation of each gap [m] (> 0), shape (m,), or None when the data give
            none (the fit then scales the covariance by the residual variance).
        restitution: a measured coefficient of restitution and its standard deviation, (e, sigma_e),
            or None.
    """

    t: np.ndarray
    r: np.ndarray
    h: np.ndarray
    sigma: np.ndarray | None = None
    restitution: tuple[float, float] | None = None

    @property
    def size(self) -> int:
        """m, the number of gap samples."""
        return int(self.t.shape[0])

    def times(self) -> tuple[np.ndarray, np.ndarray]:
        """The distinct sample times and the index of each sample's time among them.

        Returns:
            (times [s], shape (n_t,); index into them, shape (m,)).
        """
        times, index = np.unique(self.t, return_inverse=True)
        return times, index.astype(np.int32)


def _column(name: str, values, unit: str) -> np.ndarray:
    try:
        array = np.asarray(values, dtype=np.float64)
    except (TypeError, ValueError):
        raise ValueError(f"{name}: must be a sequence of numbers (in {unit})") from None
    if array.ndim != 1:
        raise ValueError(f"{name}: must be one column of numbers (in {unit}), got shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise ValueError(f"{name}[{bad[0]}] = {float(array[bad[0]])!r}: not a finite number (in {unit})")
    return array


def check_restitution(restitution) -> tuple[float, float] | None:
    """A measured restitution coefficient (e, sigma_e), checked.

    Args:
        restitution (tuple | float | None): e, or (e, sigma_e), or None. A lone e gets sigma_e = 0.01.

    Returns:
        (e, sigma_e) as floats, or None.

    Raises:
        ValueError: if e is not in (0, 1) or sigma_e is not > 0.
    """
    if restitution is None:
        return None
    values = (restitution, 0.01) if np.ndim(restitution) == 0 else tuple(restitution)
    if len(values) != 2:
        raise ValueError(f"restitution={restitution!r}: give e or (e, sigma_e)")
    e, sigma = (float(v) for v in values)
    if not (math.isfinite(e) and 0.0 < e < 1.0):
        raise ValueError(f"restitution={e!r}: the coefficient e must lie in (0, 1)")
    if not (math.isfinite(sigma) and sigma > 0.0):
        raise ValueError(f"restitution sigma={sigma!r}: must be a number > 0")
    return (e, sigma)


def film_data(t_s, r_m, h_m, sigma_m=None, *, restitution=None) -> FilmData:
    """The measured film from its columns, checked (docs/model.md#calibration).

    Args:
        t_s (ArrayLike): the sample times [s] on any clock, sorted (non-decreasing); samples at one time are
            one frame.
        r_m (ArrayLike): the radius of each sample [m] (>= 0; 0 is the axis).
        h_m (ArrayLike): the measured gap of each sample [m] (> 0).
        sigma_m (ArrayLike | float | None): the standard deviation of each gap [m] (> 0), a number
            for all of them, or None.
        restitution (float | tuple | None): a measured coefficient of restitution e, or (e, sigma_e), or None.

    Returns:
        The ``FilmData``.

    Raises:
        ValueError: naming the column and the sample (0-based): columns of different lengths, a
            value that is not a finite number, times not sorted, a negative radius, a gap or
            sigma not > 0, or fewer than 2 samples.
    """
    t = _column("t_s", t_s, "s")
    r = _column("r_m", r_m, "m")
    h = _column("h_m", h_m, "m")
    lengths = {len(t), len(r), len(h)}
    if len(lengths) != 1:
        raise ValueError(f"t_s, r_m, h_m: columns of different lengths ({len(t)}, {len(r)}, {len(h)})")
    if len(t) < 2:
        raise ValueError(f"data: {len(t)} sample(s); a fit needs at least 2 (and more than it fits)")
    unsorted = np.flatnonzero(np.diff(t) < 0)
    if unsorted.size:
        i = unsorted[0] + 1
        raise ValueError(
            f"t_s[{i}] = {float(t[i])!r} after {float(t[i - 1])!r}: the samples must be sorted by time"
        )
    for name, column, strict in (("r_m", r, False), ("h_m", h, True)):
        bad = np.flatnonzero(column <= 0 if strict else column < 0)
        if bad.size:
            what = "a gap must be > 0" if strict else "a radius must be >= 0"
            raise ValueError(f"{name}[{bad[0]}] = {float(column[bad[0]])!r}: {what} (in m)")
    sigma = None
    if sigma_m is not None:
        sigma = _column("sigma_m", np.broadcast_to(np.asarray(sigma_m, dtype=np.float64), t.shape), "m")
        bad = np.flatnonzero(sigma <= 0)
        if bad.size:
            raise ValueError(
                f"sigma_m[{bad[0]}] = {float(sigma[bad[0]])!r}: a standard deviation must be > 0 (in m)"
            )
        sigma = np.array(sigma)
    return FilmData(t, r, h, sigma, check_restitution(restitution))
