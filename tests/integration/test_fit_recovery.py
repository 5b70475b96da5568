"""Fits on data the fit did not make: film samples from an independent discretisation (Kvaerno5 at
rtol 1e-8 on a uniform 160-cell grid) with Gaussian noise of a stated sigma, fitted by ``ehl_jax.fit``
(Rodas4 on the clustered 48-cell grid) and by ``ehl-jax fit`` end to end.

Each fit compiles its residual program (30-60 s on the loaded 2-core machine): slow tests."""

import json
import warnings

import numpy as np
import pytest
from cli_helpers import strict_json

import ehl_jax
from ehl_jax.cli import main

pytestmark = pytest.mark.slow

OFFSET = 2.0e-3


def _truth():
    return ehl_jax.scenes.default_scene(n=2.0, viscosity=1.0e-3, approach_speed=0.1)


def _reference(scene, frames_T, radii_L, sigma, seed):
    """(t on the data clock, r, h + noise) of the independent discretisation."""
    sc = ehl_jax.scales(scene)
    T, H, L = float(sc.time), float(sc.height), float(sc.radius)
    config = ehl_jax.SolverConfig(
        solver=ehl_jax.kvaerno5_solver(),
        rtol=1e-8,
        atol=1e-8,
        max_steps=16384,
        save_times=tuple(float(t) for t in frames_T),
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = ehl_jax.simulate(scene, config=config, grid=ehl_jax.GridConfig(n_cells=160, clustered=False))
    assert result.ok
    gaps, centres = np.asarray(result.series.gap), np.asarray(result.r)
    h = np.concatenate([np.interp(radii_L, centres, g) for g in gaps]) * H
    t = np.repeat(np.asarray(frames_T) * T, len(radii_L)) + OFFSET
    r = np.tile(np.asarray(radii_L) * L, len(frames_T))
    rng = np.random.default_rng(seed)
    return t, r, h + sigma * rng.standard_normal(h.size)


def _start(truth, **factors):
    fields = dict(approach_speed=0.1, mass=float(truth.mass), e_star=float(truth.e_star), viscosity=1.0e-3)
    for name, factor in factors.items():
        fields[name] *= factor
    return ehl_jax.Scene(n=2.0, k=float(truth.k), **fields)


def test_one_parameter_fit_recovers_e_star_and_the_cli_writes_its_files(tmp_path):
    """E* from 6 frames x 10 radii at sigma = 0.5 um: the truth within 3 stderr (the 2-sigma
    coverage is the study's, docs/benchmarks.md), chi2/dof near 1 (the noise is what is left), and
    the command line gives the same estimate from the CSV; scene.json runs as a --config."""
    truth = _truth()
    sigma = 0.5e-6
    t, r, h = _reference(truth, np.linspace(0.4, 2.1, 6), np.linspace(0.0, 1.4, 10), sigma, seed=1)
    data = ehl_jax.film_data(t, r, h, sigma)
    grid = ehl_jax.GridConfig(n_cells=48)
    result = ehl_jax.fit(data, _start(truth, e_star=1.3), ("e_star",), grid=grid)
    assert result.converged and result.parameters == ("e_star", "t_offset")
    e, se = result.estimate["e_star"], result.stderr["e_star"]
    assert abs(e - float(truth.e_star)) < 3 * se and se < 0.05 * e
    assert abs(result.estimate["t_offset"] - OFFSET) < 3 * result.stderr["t_offset"]
    assert 0.5 < result.chi2 / result.dof < 2.0
    assert result.residual_rms == pytest.approx(np.sqrt(np.mean(result.residuals**2)))
    assert result.cost["mode"] == "forward" and result.cost["simulator_calls"] >= result.cost["iterations"]
    csv = tmp_path / "film.csv"
    csv.write_text(
        "t_s,r_m,h_m,sigma_m\n"
        + "".join(f"{float(a)!r},{float(b)!r},{float(c)!r},{sigma!r}\n" for a, b, c in zip(t, r, h))
    )
    out = tmp_path / "fit"
    argv = [
        "fit",
        "--data",
        str(csv),
        "--fit",
        "e_star",
        "--n",
        "2",
        "--k",
        repr(float(truth.k)),
        "--V",
        "0.1",
    ]
    argv += ["--mass", repr(float(truth.mass)), "--e-star", repr(1.3 * float(truth.e_star)), "--eta", "1e-3"]
    assert main([*argv, "--grid", "48", "--out", str(out)]) == 0
    record = strict_json(out / "fit.json")
    assert list(record)[:2] == ["estimate", "stderr"]
    assert record["estimate"]["e_star"] == pytest.approx(e, rel=1e-6)
    assert record["scene"]["e_star"] == pytest.approx(e, rel=1e-6)
    assert (out / "fit.png").stat().st_size > 10_000
    scene = json.loads((out / "scene.json").read_text())
    assert scene["e_star"] == pytest.approx(e, rel=1e-6) and "data" not in scene
    assert main(["simulate", "--config", str(out / "scene.json"), "--out", str(tmp_path / "sim")]) == 0


def test_three_parameter_fit_recovers_e_star_viscosity_and_speed():
    """E*, eta and V0 (and the offset) from 8 frames x 12 radii at sigma = 0.3 um, started 20-25 %
    off: each within 3 stderr of the truth; their correlations below 1 (identifiable)."""
    truth = _truth()
    sigma = 0.3e-6
    t, r, h = _reference(truth, np.linspace(0.4, 2.2, 8), np.linspace(0.0, 1.5, 12), sigma, seed=2)
    data = ehl_jax.film_data(t, r, h, sigma)
    names = ("e_star", "viscosity", "approach_speed")
    start = _start(truth, e_star=1.25, viscosity=0.8, approach_speed=1.2)
    result = ehl_jax.fit(data, start, names, grid=ehl_jax.GridConfig(n_cells=48))
    assert result.converged
    truths = dict(e_star=float(truth.e_star), viscosity=1.0e-3, approach_speed=0.1, t_offset=OFFSET)
    for name, value in truths.items():
        assert abs(result.estimate[name] - value) < 3 * result.stderr[name], (
            name,
            result.estimate,
            result.stderr,
        )
    off_diagonal = np.abs(result.correlations[np.triu_indices(4, 1)])
    assert np.all(off_diagonal < 0.999)
