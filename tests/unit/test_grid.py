"""The clustered grid: its axis part for sharp tips (docs/model.md#grid).

The axis part resolves the peak pressure of sharp tips where it sits, on the axis; blunt tips
and the parabola (n >= 2) keep the three-part grid bit for bit; the density stays smooth
(neighbouring cells within the ratio the three-part grid has at the same N).
"""

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import ehl_jax
from ehl_jax._model.discretise import (
    AXIS_EXTENT,
    default_axis_fraction,
    default_axis_width,
    default_rim_width,
    discretise,
    dry_rim_radius,
    outer_radius,
)


def _three_part_faces(n_cells, r_out, r_rim, rim_width):
    """The clustered grid's faces before the axis part (its code as it was, verbatim)."""
    r = np.linspace(0.0, r_out, 200_001)
    plateau = 1.0 / (1.0 + np.exp((r - r_rim) / 0.1))
    bump = 1.0 / (1.0 + ((r - r_rim) / rim_width) ** 2)
    parts = [np.ones_like(r), plateau, bump]
    shares = [0.30000000000000004, 0.35, 0.35]  # 1 - 0.35 - 0.35 as the old code computed it
    density = sum(s * q / np.trapezoid(q, r) for s, q in zip(shares, parts))
    cumulative = np.concatenate([[0.0], np.cumsum(0.5 * (density[1:] + density[:-1]) * np.diff(r))])
    cumulative /= cumulative[-1]
    faces = np.interp(np.linspace(0.0, 1.0, n_cells + 1), cumulative, r)
    faces[0], faces[-1] = 0.0, r_out
    return faces


def _old_faces(n, stokes, n_cells):
    grid = ehl_jax.GridConfig(n_cells=n_cells)
    return _three_part_faces(n_cells, outer_radius(grid, n), dry_rim_radius(n), default_rim_width(stokes))


def _faces(n, stokes, **grid):
    return np.asarray(discretise(ehl_jax.GridConfig(**grid), n, stokes).grid.faces)


def _max_ratio(faces):
    sizes = np.diff(faces)
    ratios = sizes[1:] / sizes[:-1]
    return float(np.max(np.maximum(ratios, 1.0 / ratios)))


@pytest.mark.parametrize("n", [2.0, 2.5, 3.0, 4.0, 6.0, 8.0])
@pytest.mark.parametrize("n_cells,stokes", [(64, 1000.0), (200, 100.0), (200, 1000.0), (200, 1e4)])
def test_blunt_tip_grids_are_unchanged(n, n_cells, stokes):
    """n >= 2: no axis part, the faces of the three-part grid exactly (recorded results rest on them)."""
    assert default_axis_fraction(n) == 0.0
    np.testing.assert_array_equal(_faces(n, stokes, n_cells=n_cells), _old_faces(n, stokes, n_cells))


def test_exponent_a_rounding_error_below_two_keeps_the_three_part_grid():
    """A fitted table's exponent 2 - 1e-12 (the tabulated paraboloid): no axis part, no refusal."""
    n = 2.0 - 1e-12
    assert default_axis_fraction(n) == 0.0
    np.testing.assert_array_equal(_faces(n, 1000.0, n_cells=64), _old_faces(n, 1000.0, 64))
    assert 0.0 < default_axis_fraction(1.9999) < 1e-6 and default_axis_width(1.9999, 200) < AXIS_EXTENT


def test_axis_fraction_zero_is_the_three_part_grid_for_sharp_tips():
    np.testing.assert_array_equal(
        _faces(1.2, 1000.0, n_cells=200, axis_fraction=0.0), _old_faces(1.2, 1000.0, 200)
    )


def test_axis_share_is_smooth_in_n():
    """Full share up to n = 1.5, a C^1 ramp to 0 at n = 2; the core widens to AXIS_EXTENT with it."""
    shares = [default_axis_fraction(n) for n in np.linspace(1.0, 2.2, 121)]
    assert shares[0] == shares[50] == 0.2 and shares[100] == shares[-1] == 0.0
    assert np.all(np.diff(shares) <= 0) and np.max(np.abs(np.diff(shares))) < 0.2 * 1.5 * 0.01 / 0.5 + 1e-12
    assert default_axis_width(1.2, 200) == 1e-3 and default_axis_width(1.2, 400) == 2e-3
    assert default_axis_width(1.99, 200) == pytest.approx(AXIS_EXTENT, rel=0.01)


@settings(max_examples=25, deadline=None)
@given(n=st.floats(1.0, 2.0), n_cells=st.integers(64, 800), stokes=st.floats(10.0, 1e5))
def test_axis_part_keeps_neighbouring_cells_within_a_small_ratio(n, n_cells, stokes):
    """The faces rise strictly from 0 and neighbouring cells differ by at most 1.25 times the
    three-part grid's largest ratio at the same N and St (measured worst 1.22, at 64 cells and
    St = 1e5, where the plateau's smaller share leaves the rim Lorentzian's tails less damped; 1.07
    at 200 cells): the axis grading's own ratio is exp(ln(b / a) / (N share)), 1.14 at 200 cells."""
    faces = _faces(n, stokes, n_cells=n_cells)
    assert faces[0] == 0.0 and np.all(np.diff(faces) > 0)
    assert _max_ratio(faces) <= 1.25 * _max_ratio(_old_faces(n, stokes, n_cells))
    if default_axis_fraction(n) == 0.2:  # the sharpest tips: a first cell near 1.4e-4 L from 200 cells up
        assert faces[1] < 1.5e-4 * max(1.0, 200 / n_cells) * 1.3


@pytest.mark.parametrize("n", [1.1, 1.3, 1.5, 1.7, 1.9])
def test_default_grid_keeps_the_three_part_grid_s_ratio(n):
    """At the default (200 cells, St = 1000) the axis part does not raise the largest ratio (1.19)."""
    assert _max_ratio(_faces(n, 1000.0)) <= 1.005 * _max_ratio(_old_faces(n, 1000.0, 200))


def test_explicit_axis_part_and_its_refusals():
    grid = ehl_jax.clustered_grid(
        100, 6.0, r_rim=1.0, contact_fraction=0.2, axis_fraction=0.15, axis_width=1e-3
    )
    assert float(grid.faces[1]) < 1e-3 and grid.size == 100
    for bad in (
        {"axis_fraction": -0.1},
        {"axis_fraction": 0.2, "axis_width": 0.3, "axis_extent": 0.2},
        {"axis_fraction": 0.2, "axis_width": 0.0},
    ):
        with pytest.raises(ValueError, match="axis"):
            ehl_jax.clustered_grid(100, 6.0, **bad)
    for name, value in (
        ("axis_fraction", 0.35),
        ("axis_fraction", -0.01),
        ("axis_width", 0.0),
        ("axis_width", 0.3),
    ):
        with pytest.raises(ValueError, match=f"^{name}="):
            ehl_jax.simulate_dimensionless(1.2, 1000.0, grid=ehl_jax.GridConfig(**{name: value}))


def _peak(n, **grid):
    run = ehl_jax.simulate_dimensionless(
        n, 1000.0, grid=ehl_jax.GridConfig(**grid), config=ehl_jax.SolverConfig(max_steps=16384)
    )
    assert run.status == "rebound"
    return run


def test_default_grid_resolves_the_peak_pressure_where_it_sits():
    """The default run's peak within 2 % of a fine grid's, on the axis (n = 1.2) and off it
    (n = 4); without the axis part the sharp tip's peak was 16 % low (benchmarks/studies/peak_resolution.py:
    -0.15 % and +0.01 % against 800 cells at rtol 1e-8)."""
    sharp = _peak(1.2)
    fine = _peak(1.2, n_cells=400, axis_fraction=0.25, axis_width=3e-3)
    assert sharp.r_p_max < 1e-3 and fine.r_p_max < 1e-3  # on the axis
    assert sharp.observables.p_peak == pytest.approx(fine.observables.p_peak, rel=0.02)
    assert _peak(1.2, axis_fraction=0.0).observables.p_peak < 0.9 * fine.observables.p_peak
    blunt, blunt_fine = _peak(4.0), _peak(4.0, n_cells=400)
    assert blunt.r_p_max > 0.5  # towards the rim
    assert blunt.observables.p_peak == pytest.approx(blunt_fine.observables.p_peak, rel=0.02)


@pytest.mark.parametrize("n", [2.0, 3.0, 4.0])
@pytest.mark.parametrize("n_cells", [200, 300, 400])
def test_bounce_grid_puts_cells_on_the_axis_of_blunt_tips(n, n_cells):
    """``ehl_jax.bounce_grid``: the axis part (share 0.2, core 2e-3 up to 400 cells) where the
    default grid of n >= 2 has none; the first cell from about 1e-2 L down to the axis part's
    (2.4e-4 at 200 cells, 1.2e-4 at 400: above the ~1e-4 floor of default_axis_width), the cells
    graded within the three-part grid's ratio bound of the sharp tips' test (1.25 times it)."""
    stokes = 100.0
    grid = ehl_jax.bounce_grid(n, stokes, n_cells)
    assert (grid.n_cells, grid.axis_fraction, grid.axis_width) == (n_cells, 0.2, 2e-3)
    faces = np.asarray(discretise(grid, n, stokes).grid.faces)
    plain = _faces(n, stokes, n_cells=n_cells)
    assert faces.size == plain.size and faces[-1] == pytest.approx(plain[-1], rel=1e-12)
    assert plain[1] > 4e-3 and 1.1e-4 < faces[1] < 2.5e-4
    assert np.all(np.diff(faces) > 0) and _max_ratio(faces) <= 1.25 * _max_ratio(plain)


def test_bounce_grid_of_sharp_tips_is_the_default_and_its_refusals():
    """n <= 1.5: the default grid's axis part is finer than the bounce grid's, so the cells are
    the default's exactly; the core grows with N above 400 (first cell kept near 1e-4 L); below
    200 cells the default grid (GridConfig(N) itself); bad n or St: ValueError naming it."""
    for n_cells in (200, 800):
        grid = ehl_jax.bounce_grid(1.2, 1000.0, n_cells)
        np.testing.assert_array_equal(
            np.asarray(discretise(grid, 1.2, 1000.0).grid.faces), _faces(1.2, 1000.0, n_cells=n_cells)
        )
    assert ehl_jax.bounce_grid(3.0, 100.0, 800).axis_width == pytest.approx(4e-3, rel=1e-12)
    assert ehl_jax.bounce_grid(3.0, 100.0, 199) == ehl_jax.GridConfig(n_cells=199)
    assert ehl_jax.bounce_grid(1.2, 100.0, 64) == ehl_jax.GridConfig(n_cells=64)
    for name, args in (("n", (0.0, 100.0)), ("n", (float("nan"), 100.0)), ("stokes", (2.0, -1.0))):
        with pytest.raises(ValueError, match=f"^{name}="):
            ehl_jax.bounce_grid(*args)
