"""Calibration from measurements: a scene fitted to a measured film, with uncertainties
(docs/tasks/calibrate.md, docs/model.md#calibration).

``fit(data, scene, fit=("e_star", "viscosity"))`` adjusts the named scene fields or profile
parameters (and the data clock's offset) so that the model's gap h(r, t) matches the measured
samples in the least-squares sense, and reports the estimate, its covariance from the
Gauss-Newton information and whether each parameter is identifiable from the data given. Pure: no
files are read or written here (``ehl_jax.io.read_film_csv`` and ``ehl_jax.io.write_fit`` do that).
"""

from ._data import OFFSET, FilmData, film_data
from ._fit import fit
from ._record import FitResult

__all__ = ["OFFSET", "FilmData", "FitResult", "film_data", "fit"]
