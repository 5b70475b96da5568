"""Calibration on data it did not produce: coverage of the fit's 2-sigma intervals.

Synthetic film measurements of a soft hemisphere landing in water (R = 7.1 mm, E* = 1.41 MPa,
m = 0.85 g, V0 = 0.1 m/s, eta = 1.0e-3 Pa s; St = 90) are made by an independent discretisation:
Kvaerno5 (ESDIRK) at rtol = atol = 1e-8 on a uniform 200-cell grid, its gap interpolated to the
samples by a cubic spline in r. The fit (``ehl_jax.fit``) runs Rodas4 at its default tolerance on
the clustered 64-cell grid. Frames at 8 times over the approach (0.4 T to 2.2 T), 13 radii on
[0, 1.5 L], the data clock offset by 5 ms; Gaussian noise of a stated sigma is added (samples
whose gap is below 4 um, four times the largest sigma, are left out), and each fit is given the
sigmas. For each noise level and each of the fits (1 parameter: e_star; 3
parameters: e_star, viscosity, approach_speed; the clock offset always fitted) the study counts
the draws whose true values lie within estimate +- 2 stderr, and the intervals' mean width. The
noise-free fit measures the model's own error (its bias against the reference). A profile
likelihood of e_star (the 1-parameter fit's cost at fixed e_star, the offset refitted) checks
the Gauss-Newton interval on one draw. Cost (iterations, simulator calls, wall time) per fit is
recorded. Writes calibration_coverage.json and .png.

    python benchmarks/studies/calibration_coverage.py [--quick] [--draws 20] [--draws3 K]
        [--levels 1.0,...] [--levels3 1.0,...] [--grid N]

--levels runs a subset of the noise levels (each level's draws are the same whichever levels
run); --draws3 and --levels3 run the 3-parameter fit on fewer draws and levels than the
1-parameter one (a reduced preset for a slower machine, e.g. --draws3 8 --levels3 1.0); --grid
sets the fit's cells (default the fit's 64; the outputs then end in _gridN).
"""

from __future__ import annotations

import sys  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402
from pathlib import Path  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # benchmarks/: the shared harness
import matplotlib.pyplot as plt  # noqa: E402
import numpy as np  # noqa: E402
from _harness import benchmark_parser, machine_info, pin_one_core, run, write_json  # noqa: E402
from scipy.interpolate import CubicSpline  # noqa: E402

import ehl_jax  # noqa: E402
from ehl_jax._model.scenes import default_scene  # noqa: E402

OFFSET = 5.0e-3  # the data clock's reading at the model's t = 0 [s]
FRAMES_T = np.linspace(0.4, 2.2, 8)  # frame times in T of the true scene
RADII_L = np.linspace(0.0, 1.5, 13)  # sample radii in L of the true scene
NOISE_UM = (1.0, 0.5, 0.25)  # the noise levels: sigma [um]
FITS = {"1": ("e_star",), "3": ("e_star", "viscosity", "approach_speed")}
START_FACTOR = {"e_star": 1.25, "viscosity": 0.8, "approach_speed": 1.1}


def truth_scene():
    """The scene that makes the data (SI)."""
    return default_scene(n=2.0, viscosity=1.0e-3, approach_speed=0.1)


def reference_film(scene, t_model, r, cells: int = 200) -> np.ndarray:
    """The gap [m] at (t_model [s, from the run's start], r [m]) from an independent
    discretisation: Kvaerno5 at rtol = atol = 1e-8 on a uniform grid of ``cells`` cells, its
    cell-centre gaps interpolated by a cubic spline in r (symmetric about the axis)."""
    sc = ehl_jax.scales(scene)
    T, H, L = float(sc.time), float(sc.height), float(sc.radius)
    times, index = np.unique(t_model, return_inverse=True)
    config = ehl_jax.SolverConfig(
        solver=ehl_jax.kvaerno5_solver(),
        rtol=1e-8,
        atol=1e-8,
        max_steps=16384,
        save_times=tuple(float(t) for t in times / T),
    )
    grid = ehl_jax.GridConfig(n_cells=cells, clustered=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        result = ehl_jax.simulate(scene, config=config, grid=grid)
    assert result.ok, result.message
    gaps = np.asarray(result.series.gap)
    centres = np.asarray(result.r)
    out = np.empty(len(r))
    for k in range(len(times)):
        spline = CubicSpline(
            np.concatenate([-centres[::-1], centres]), np.concatenate([gaps[k][::-1], gaps[k]])
        )
        mask = index == k
        out[mask] = spline(np.asarray(r)[mask] / L) * H
    return out


def samples(scene):
    """(t on the data clock [s], t from the run's start [s], r [m]) of every sample."""
    sc = ehl_jax.scales(scene)
    t_model = np.repeat(FRAMES_T * float(sc.time), RADII_L.size)
    r = np.tile(RADII_L * float(sc.radius), FRAMES_T.size)
    return t_model + OFFSET, t_model, r


def start_scene(truth, names):
    fields = dict(
        approach_speed=float(truth.approach_speed),
        mass=float(truth.mass),
        e_star=float(truth.e_star),
        viscosity=float(truth.viscosity),
    )
    for name in names:
        fields[name] *= START_FACTOR[name]
    return ehl_jax.Scene(
        n=2.0, k=float(truth.k), density=float(truth.density), poisson=float(truth.poisson), **fields
    )


def one_fit(data, truth, names, truths, grid=None):
    start = time.perf_counter()
    result = ehl_jax.fit(data, start_scene(truth, names), names, grid=grid)
    wall = time.perf_counter() - start
    inside = {
        name: bool(abs(result.estimate[name] - truths[name]) <= 2 * result.stderr[name]) for name in truths
    }
    return dict(
        estimate=result.estimate,
        stderr=result.stderr,
        inside=inside,
        residual_rms_m=result.residual_rms,
        chi2=result.chi2,
        dof=result.dof,
        converged=result.converged,
        iterations=result.cost["iterations"],
        simulator_calls=result.cost["simulator_calls"],
        wall_s=wall,
        warnings=result.warnings,
        correlations=result.correlations.tolist(),
    ), result


def profile_likelihood(data, truth, result, points: int = 7, grid=None):
    """The 1-parameter fit's chi2 at fixed e_star over estimate +- 3 stderr (the offset refitted):
    where chi2 - chi2_min = 4, the profile's 2-sigma interval."""
    e_hat, se = result.estimate["e_star"], result.stderr["e_star"]
    values = e_hat + se * np.linspace(-3, 3, points)
    chi2 = []
    for value in values:
        scene = ehl_jax.Scene(
            n=2.0,
            k=float(truth.k),
            approach_speed=float(truth.approach_speed),
            mass=float(truth.mass),
            e_star=float(value),
            viscosity=float(truth.viscosity),
        )
        fixed = ehl_jax.fit(data, scene, ("t_offset",), offset=result.estimate["t_offset"], grid=grid)
        chi2.append(fixed.chi2)
    chi2 = np.array(chi2)
    # the 2-sigma interval of the profile: the quadratic fitted to chi2(e) crossing its minimum + 4
    a, b, c = np.polyfit(values - e_hat, chi2, 2)
    vertex = -b / (2 * a)
    half = np.sqrt(4.0 / a)
    return dict(
        values=values.tolist(),
        chi2=chi2.tolist(),
        quadratic=[float(a), float(b), float(c)],
        interval_profile=[float(e_hat + vertex - half), float(e_hat + vertex + half)],
        interval_gauss_newton=[float(e_hat - 2 * se), float(e_hat + 2 * se)],
    )


def main(argv=None) -> int:
    parser = benchmark_parser(__doc__.splitlines()[0], "3 draws at one noise level, the 1-parameter fit")
    parser.add_argument("--draws", type=int, default=20, help="noise draws per level (default 20)")
    parser.add_argument(
        "--draws3", type=int, default=None, help="draws per level of the 3-parameter fit (default --draws)"
    )
    parser.add_argument(
        "--levels3",
        default=None,
        help="noise levels [um] of the 3-parameter fit, comma-separated (default all of "
        + str(NOISE_UM)
        + ")",
    )
    parser.add_argument(
        "--levels", default=None, help="the noise levels [um] run, a subset of " + str(NOISE_UM)
    )
    parser.add_argument("--grid", type=int, default=None, help="the fit's cells (default the fit's own)")
    args = parser.parse_args(argv)
    ehl_jax.enable_float64()
    pin_one_core()
    draws = 3 if args.quick else args.draws
    noise_levels = NOISE_UM[:1] if args.quick else NOISE_UM
    if args.levels is not None:
        noise_levels = tuple(v for v in NOISE_UM if v in {float(q) for q in args.levels.split(",")})
    fits = {"1": FITS["1"]} if args.quick else FITS
    draws_of = {"1": draws, "3": draws if args.draws3 is None else args.draws3}
    levels3 = noise_levels if args.levels3 is None else tuple(float(v) for v in args.levels3.split(","))
    levels_of = {"1": noise_levels, "3": tuple(v for v in noise_levels if v in levels3)}
    cells = ehl_jax.calibration._fit.DEFAULT_FIT_GRID if args.grid is None else args.grid
    grid = ehl_jax.GridConfig(n_cells=cells)
    truth = truth_scene()
    sc = ehl_jax.scales(truth)
    t_data, t_model, r = samples(truth)
    started = time.perf_counter()
    clean = reference_film(truth, t_model, r)
    reference_s = time.perf_counter() - started
    # a gap below 4 times the largest noise would be measured as noise: such samples are left out
    keep = clean > 4e-6 * max(NOISE_UM)
    t_data, t_model, r, clean = t_data[keep], t_model[keep], r[keep], clean[keep]
    truths_all = dict(
        e_star=float(truth.e_star),
        viscosity=float(truth.viscosity),
        approach_speed=float(truth.approach_speed),
        t_offset=OFFSET,
    )
    out = dict(
        machine=machine_info(),
        preset=args.preset,
        scene=dict(truths_all, mass=float(truth.mass), k=float(truth.k), stokes=float(sc.stokes)),
        scales=dict(H=float(sc.height), L=float(sc.radius), T=float(sc.time)),
        samples=int(r.size),
        frames_T=FRAMES_T.tolist(),
        radii_L=RADII_L.tolist(),
        reference=dict(solver="Kvaerno5", rtol=1e-8, cells=200, grid="uniform", wall_s=reference_s),
        fit_grid=cells,
        noise_um=list(noise_levels),
        draws=draws,
        draws_per_fit={key: draws_of[key] for key in fits},
        noise_um_per_fit={key: list(levels_of[key]) for key in fits},
        fits={},
        complete=False,
    )
    stem = "calibration_coverage" + ("_quick" if args.quick else "") + (f"_grid{cells}" if args.grid else "")
    rng = np.random.default_rng(7)
    # the draws of every level, whichever levels run (the same draws in a run of fewer levels)
    noise = {level: rng.standard_normal((max(draws_of.values()), r.size)) for level in NOISE_UM}
    profile_done = False
    for key, names in fits.items():
        truths = {name: truths_all[name] for name in names + ("t_offset",)}
        # the model's own error: the fit to the noise-free reference (sigma 0.25 um for the weights)
        data = ehl_jax.film_data(t_data, r, clean, NOISE_UM[-1] * 1e-6)
        noise_free, _ = one_fit(data, truth, names, truths, grid)
        record = dict(parameters=list(names), noise_free=noise_free, levels={})
        print(
            f"fit {key}: noise-free estimate {noise_free['estimate']} ({noise_free['wall_s']:.1f} s)",
            flush=True,
        )
        for level in levels_of[key]:
            rows = []
            for d in range(draws_of[key]):
                h = clean + level * 1e-6 * noise[level][d]
                data = ehl_jax.film_data(t_data, r, h, level * 1e-6)
                row, result = one_fit(data, truth, names, truths, grid)
                rows.append(row)
                record["levels"][str(level)] = dict(partial=True, draws=rows)
                out["fits"][key] = record
                write_json(args.out / f"{stem}.json", out)  # a run stopped early keeps its draws
                print(
                    f"  fit {key} sigma {level} um draw {d}: inside {row['inside']} "
                    f"estimate {row['estimate']} stderr {row['stderr']} "
                    f"({row['iterations']} it, {row['simulator_calls']} calls, {row['wall_s']:.1f} s)",
                    flush=True,
                )
                if key == "1" and not profile_done:
                    record["profile_likelihood"] = profile_likelihood(data, truth, result, grid=grid)
                    profile_done = True
            coverage = {name: float(np.mean([row["inside"][name] for row in rows])) for name in truths}
            width = {name: float(np.mean([4 * row["stderr"][name] for row in rows])) for name in truths}
            record["levels"][str(level)] = dict(
                draws_count=len(rows),
                inside_count={name: int(sum(row["inside"][name] for row in rows)) for name in truths},
                converged_count=int(sum(row["converged"] for row in rows)),
                coverage=coverage,
                mean_interval_width=width,
                mean_relative_width={name: width[name] / truths[name] for name in names},
                iterations_mean=float(np.mean([row["iterations"] for row in rows])),
                simulator_calls_mean=float(np.mean([row["simulator_calls"] for row in rows])),
                wall_s_mean=float(np.mean([row["wall_s"] for row in rows])),
                wall_s_median=float(np.median([row["wall_s"] for row in rows])),
                draws=rows,
            )
            out["fits"][key] = record
            # written after every level, so that a run stopped early keeps what it measured
            out["wall_s"] = time.perf_counter() - started
            write_json(args.out / f"{stem}.json", out)
        out["fits"][key] = record
    out["wall_s"] = time.perf_counter() - started
    out["complete"] = True
    path = write_json(args.out / f"{stem}.json", out)
    _figure(out, args.out / f"{stem}.png")
    print(f"wrote {path}")
    return 0


def _figure(out, path):
    fig, axes = plt.subplots(1, 2, figsize=(10, 4))
    for key, record in out["fits"].items():
        levels = [float(v) for v in record["levels"]]
        for name in record["parameters"]:
            widths = [record["levels"][str(v)]["mean_relative_width"][name] for v in levels]
            axes[0].loglog(levels, widths, "o-", label=f"{key}-parameter fit: {name}")
            cover = [record["levels"][str(v)]["coverage"][name] for v in levels]
            axes[1].plot(levels, cover, "o-", label=f"{key}-parameter fit: {name}")
    axes[0].set_xlabel("noise sigma [um]")
    axes[0].set_ylabel("mean 2-sigma interval width / true value")
    axes[0].legend(fontsize=7)
    axes[1].axhline(0.9, color="k", lw=0.7, ls="--")
    axes[1].set_ylim(0, 1.05)
    axes[1].set_xscale("log")
    axes[1].set_xlabel("noise sigma [um]")
    counts = ", ".join(f"{key}-parameter {n}" for key, n in out["draws_per_fit"].items())
    axes[1].set_ylabel(f"coverage of the 2-sigma interval (draws: {counts})", fontsize=8)
    fig.tight_layout()
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=120)
    plt.close(fig)


if __name__ == "__main__":
    run(main)
