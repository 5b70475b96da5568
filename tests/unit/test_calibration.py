"""The calibration's pure parts (ehl_jax.calibration, ehl_jax.io.read_film_csv): the data's checks,
the parameter map, and the Gauss-Newton covariance against the closed form of linear least squares."""

import math

import numpy as np
import pytest

import ehl_jax
from ehl_jax.calibration import film_data
from ehl_jax.calibration._parameters import parameters
from ehl_jax.calibration._residuals import jacobian_mode
from ehl_jax.calibration._uncertainty import covariance
from ehl_jax.io import read_film_csv


def _scene():
    return ehl_jax.Scene(n=2.0, k=7.1e-3, approach_speed=0.1, mass=8.5e-4, e_star=1.4e6, viscosity=1e-3)


@pytest.mark.parametrize(
    "columns, message",
    [
        (
            ([0.0, 2.0, 1.0], [0, 1e-4, 2e-4], [1e-5] * 3),
            r"t_s\[2\] = 1.0 after 2.0: the samples must be sorted",
        ),
        (([0.0, 1.0, 2.0], [0, 1e-4, 2e-4], [1e-5, -1e-6, 1e-5]), r"h_m\[1\] = -1e-06: a gap must be > 0"),
        (([0.0, 1.0, 2.0], [0, -1e-4, 2e-4], [1e-5] * 3), r"r_m\[1\] = -0.0001: a radius must be >= 0"),
        (([0.0], [0.0], [1e-5]), r"1 sample\(s\); a fit needs at least 2"),
        (([0.0, 1.0], [0.0, 1e-4, 2e-4], [1e-5] * 2), "columns of different lengths"),
        (([0.0, float("nan")], [0.0, 1e-4], [1e-5] * 2), r"t_s\[1\] = nan: not a finite number"),
    ],
)
def test_bad_data_is_refused_naming_the_sample(columns, message):
    with pytest.raises(ValueError, match=message):
        film_data(*columns)


def test_sigma_and_restitution_checks():
    with pytest.raises(ValueError, match=r"sigma_m\[0\] = 0.0: a standard deviation must be > 0"):
        film_data([0.0, 1.0], [0.0, 0.0], [1e-5, 1e-5], 0.0)
    with pytest.raises(ValueError, match=r"restitution=1.5: the coefficient e must lie in \(0, 1\)"):
        film_data([0.0, 1.0], [0.0, 0.0], [1e-5, 1e-5], restitution=1.5)
    data = film_data([0.0, 1.0, 1.0], [0.0, 0.0, 1e-4], [1e-5, 2e-5, 3e-5], 1e-7, restitution=(0.8, 0.02))
    assert data.sigma.tolist() == [1e-7] * 3 and data.restitution == (0.8, 0.02)
    times, index = data.times()
    assert times.tolist() == [0.0, 1.0] and index.tolist() == [0, 1, 1]


def test_parameter_map_round_trips_and_maps_bounds():
    scene = _scene()
    p = parameters(
        scene,
        ("e_star", "viscosity"),
        offset=0.01,
        time_scale=1e-3,
        bounds={"e_star": (1e6, None), "t_offset": (None, 0.02)},
    )
    assert p.all_names == ("e_star", "viscosity", "t_offset")
    values = {"e_star": 2.0e6, "viscosity": 5e-4, "t_offset": 0.0125}
    x = p.x_of(values)
    assert x == pytest.approx([math.log(2.0e6 / 1.4e6), math.log(0.5), 2.5], rel=1e-14)
    assert p.values(x) == pytest.approx(values, rel=1e-14)
    assert p.si_derivatives(x) == pytest.approx([2.0e6, 5e-4, 1e-3], rel=1e-14)
    assert p.lower[0] == pytest.approx(math.log(1e6 / 1.4e6)) and p.upper[2] == pytest.approx(10.0)
    assert np.isinf(p.upper[0]) and np.isinf(p.lower[1])
    fitted = p.scene_at(scene, values)
    assert float(fitted.e_star) == 2.0e6 and float(fitted.viscosity) == 5e-4 and float(fitted.mass) == 8.5e-4


@pytest.mark.parametrize(
    "fit, kwargs, message",
    [
        (("young",), {}, r"fit='young': allowed are approach_speed, mass, e_star, viscosity"),
        ((), {"fit_offset": False}, "name at least one scene field"),
        (("e_star", "e_star"), {}, "named twice"),
        (("e_star",), {"bounds": {"mass": (1e-4, 1e-3)}}, r"bounds\['mass'\]: not a fitted parameter"),
        (
            ("e_star",),
            {"bounds": {"e_star": (2e6, None)}},
            "the lower bound 2000000.0 must lie below the start value",
        ),
    ],
)
def test_bad_parameters_are_refused(fit, kwargs, message):
    with pytest.raises(ValueError, match=message):
        parameters(_scene(), fit, offset=0.0, time_scale=1e-3, **kwargs)


def test_covariance_is_the_linear_least_squares_one():
    """y = a + b x + noise: the Gauss-Newton covariance of a linear model is s^2 (X^T X)^-1 with
    s^2 = RSS / (m - 2) exactly (Cov of the OLS estimator), and (X^T W X)^-1 with given sigmas."""
    rng = np.random.default_rng(3)
    x = np.linspace(0, 1, 30)
    design = np.column_stack([np.ones_like(x), x])
    y = 1.0 + 2.0 * x + 0.1 * rng.standard_normal(x.size)
    coef, *_ = np.linalg.lstsq(design, y, rcond=None)
    r = design @ coef - y
    out = covariance(design, r, ["a", "b"], np.ones(2), weighted=False, log_mapped=0)
    s2 = r @ r / (x.size - 2)
    expected = s2 * np.linalg.inv(design.T @ design)
    assert out["covariance"] == pytest.approx(expected, rel=1e-10)
    assert out["dof"] == 28 and out["residual_variance"] == pytest.approx(s2, rel=1e-12)
    assert out["correlations"][0, 1] == pytest.approx(
        expected[0, 1] / math.sqrt(expected[0, 0] * expected[1, 1])
    )
    assert out["warnings"] == [] and all(out["identifiable"])
    # weighted: the sigmas set the scale, s^2 = 1; the SI map scales the covariance by D Cov D
    sigma = 0.1
    out = covariance(design / sigma, r / sigma, ["a", "b"], np.array([3.0, 0.5]), weighted=True, log_mapped=0)
    expected = np.linalg.inv(design.T @ design) * sigma**2 * np.outer([3.0, 0.5], [3.0, 0.5])
    assert out["covariance"] == pytest.approx(expected, rel=1e-10)


def test_collinear_and_insensitive_parameters_are_flagged():
    x = np.linspace(0, 1, 20)
    r = 0.01 * np.sin(7 * x)
    near = np.column_stack([x, x * (1 + 1e-3 * np.cos(x))])
    out = covariance(near, r, ["e_star", "viscosity"], np.ones(2), weighted=True, log_mapped=2)
    assert not any(out["identifiable"])
    assert any("correlated" in w and "e_star and viscosity" in w for w in out["warnings"])
    flat = np.column_stack([x, 1e-9 * np.ones_like(x)])
    out = covariance(flat, r, ["e_star", "density"], np.ones(2), weighted=True, log_mapped=2)
    assert out["identifiable"] == [True, False]
    assert any("near-singular" in w and "density" in w for w in out["warnings"])


def test_jacobian_mode_by_size():
    assert jacobian_mode("auto", 3, 100) == "forward"
    assert jacobian_mode("auto", 5, 4) == "reverse"
    assert jacobian_mode("reverse", 3, 100) == "reverse"
    with pytest.raises(ValueError, match="mode='sideways': allowed are auto, forward, reverse"):
        jacobian_mode("sideways", 1, 1)


def test_read_film_csv(tmp_path):
    path = tmp_path / "film.csv"
    path.write_text(
        "# interferometry, frame rate 20 kHz\nt_s,r_m,h_m,sigma_m\n"
        "0.0,0,1e-5,1e-7\n0.0,1e-4,2e-5,1e-7\n5e-5,0,9e-6,2e-7\n"
    )
    data = read_film_csv(path)
    assert data.size == 3 and data.sigma.tolist() == [1e-7, 1e-7, 2e-7] and data.h[2] == 9e-6
    path.write_text("0.0,0,1e-5\n1e-5,0,1e-5\n")
    assert read_film_csv(path).sigma is None


@pytest.mark.parametrize(
    "text, message",
    [
        ("t,r,h\n0,0,1e-5\n", r"row 1: header 't,r,h'; the columns must be t_s,r_m,h_m"),
        ("t_s,r_m,h_m\n0,0,1e-5\n1,0,1e-5,1e-7\n", "row 3: 4 columns; need 3"),
        ("t_s,r_m,h_m\n1,0,1e-5\n0,0,1e-5\n", r"row 3: t_s = 0.0 after 1.0; the rows must be sorted by time"),
        ("t_s,r_m,h_m\n0,0,1e-5\n1,0,-2e-6\n", r"row 3: h_m = -2e-06; a gap must be > 0"),
        ("t_s,r_m,h_m\n0,0,1e-5\n", r"1 sample\(s\); a fit needs at least 2"),
        ("t_s,r_m,h_m\n0,0,1e-5\n1,x,1e-5\n", "row 3: '1,x,1e-5' is not 3 numbers"),
    ],
)
def test_read_film_csv_names_the_row(tmp_path, text, message):
    path = tmp_path / "film.csv"
    path.write_text(text)
    with pytest.raises(ValueError, match=message):
        read_film_csv(path)
