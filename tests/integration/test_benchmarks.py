"""Every script's --quick preset runs and writes its JSON (so the scripts cannot rot): the timing
benchmarks of benchmarks/ and the studies of benchmarks/studies/, all on benchmarks/_harness.py.

They run in this process, one after another, so they share JAX's compilation cache. Their
numbers are not checked here: speed is measured in the scripts, never asserted in tests.
"""

import importlib.util
import json
import sys
from pathlib import Path

import pytest

BENCHMARKS = Path(__file__).resolve().parents[2] / "benchmarks"
SCRIPTS = {
    "forward": "forward.json",
    "convergence": "convergence_quick.json",
    "gradient": "gradient.json",
    "gradient_sweep": "gradient_sweep.json",
    "gradient_fd_table": "gradient_fd_table_quick.json",
    "baseline": "baseline_quick.json",
    "speed_accuracy": "speed_accuracy.json",
    "stability": "stability.json",
    "cost": "cost.json",
    "batch": "batch.json",
    "family_scan": "family_scan.json",
    "auto_resolution": "auto_resolution.json",
    "jacobian": "jacobian.json",
    "chord": "chord.json",
    "rosenbrock": "rosenbrock.json",
    "restitution": "restitution.json",
    "executor": "executor_quick.json",
    "bounce_energy": "bounce_energy.json",
    "gradient_solvers": "gradient_solvers.json",
    "default_run": "default_run.json",
    "cold_start": "cold_start_quick.json",
    "neck_resolution": "neck_resolution_quick.json",
    "peak_resolution": "peak_resolution_quick.json",
    "film_models": "film_models_quick.json",
    "film_choice": "film_choice_quick.json",
    "design_cost": "design_cost.json",
    "step_profile": "step_profile_quick.json",
    "slipping_neck": "slipping_neck_quick.json",
    "tight_tolerance": "tight_tolerance_quick.json",
    "suction_minimum": "suction_minimum_quick.json",
    "observed_order": "observed_order_quick.json",
    "bounce_status_map": "bounce_status_map_quick.json",
    "calibration_coverage": "calibration_coverage_quick.json",
    "refinement_cost": "refinement_cost_quick.json",
}
# the accuracy, convergence and physics studies (and the finished solver studies) live in benchmarks/studies/
STUDIES = {
    "convergence",
    "baseline",
    "neck_resolution",
    "peak_resolution",
    "auto_resolution",
    "stability",
    "restitution",
    "bounce_energy",
    "film_models",
    "film_choice",
    "family_scan",
    "gradient_fd_table",
    "gradient_sweep",
    "rosenbrock",
    "chord",
    "jacobian",
    "tight_tolerance",
    "slipping_neck",
    "suction_minimum",
    "observed_order",
    "bounce_status_map",
    "calibration_coverage",
    "refinement_cost",
}

# smaller still than the scripts' own quick presets, where they take the options
EXTRA = {"forward": ("--cells", "32", "48", "--repeats", "1")}


def _path(name) -> Path:
    return BENCHMARKS / ("studies" if name in STUDIES else "") / f"{name}.py"


def _load(name):
    sys.path.insert(0, str(BENCHMARKS))
    try:
        spec = importlib.util.spec_from_file_location(f"benchmark_{name}", _path(name))
        module = importlib.util.module_from_spec(spec)
        spec.loader.exec_module(module)
        return module
    finally:
        sys.path.remove(str(BENCHMARKS))


# quick presets over about a minute on the 2-core machine (step_profile: 13 s, over the default suite's
# time budget; speed_accuracy 34 s, gradient_sweep 22 s, bounce_status_map 23 s, convergence 18 s on one
# core): in the slow run (pytest -m slow)
SLOW = {
    "speed_accuracy",
    "gradient_sweep",
    "convergence",
    "rosenbrock",
    "restitution",
    "gradient",
    "gradient_fd_table",
    "auto_resolution",
    "bounce_energy",
    "gradient_solvers",
    "cost",
    "executor",
    "stability",
    "forward",
    "cold_start",
    "neck_resolution",
    "peak_resolution",
    "film_models",
    "chord",
    "film_choice",
    "design_cost",
    "step_profile",
    "slipping_neck",
    "tight_tolerance",
    "suction_minimum",
    "observed_order",
    "bounce_status_map",
    "calibration_coverage",
    "refinement_cost",
}


def test_every_script_is_run_here():
    """Every script of benchmarks/ and benchmarks/studies/ (but the harness, the phases child of
    cold_start and the Radau module they import) has its quick preset in SCRIPTS, at its place."""
    found = {p.stem for p in BENCHMARKS.glob("*.py")} | {
        p.stem for p in (BENCHMARKS / "studies").glob("*.py")
    }
    # cores.py times fresh processes round after round (minutes even in its quick preset): run by hand
    assert found - {"_harness", "_phases", "radau_baseline", "cores"} == set(SCRIPTS)
    assert all(_path(name).is_file() for name in SCRIPTS)


def test_preset_flag_is_the_quick_flag():
    """--preset quick and --quick parse alike (the harness folds one into the other)."""
    sys.path.insert(0, str(BENCHMARKS))
    try:
        from _harness import benchmark_parser
    finally:
        sys.path.remove(str(BENCHMARKS))
    parser = benchmark_parser("x", "quick")
    for argv, preset in (
        (["--quick"], "quick"),
        (["--preset", "quick"], "quick"),
        ([], "full"),
        (["--preset", "full"], "full"),
    ):
        args = parser.parse_args(argv)
        assert (args.preset, args.quick) == (preset, preset == "quick")


@pytest.mark.parametrize(
    "name", [pytest.param(n, marks=pytest.mark.slow) if n in SLOW else n for n in sorted(SCRIPTS)]
)
def test_quick_preset_writes_json(name, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    module = _load(name)
    code = module.main(["--quick", "--out", str(tmp_path), *EXTRA.get(name, ())])
    assert code in (0, None)
    data = json.loads((tmp_path / SCRIPTS[name]).read_text())
    assert data


@pytest.mark.skipif(not hasattr(__import__("os"), "sched_getaffinity"), reason="core affinity is Linux's")
def test_cold_start_spawns_pinned_children_without_forking_jax():
    """cold_start's children are pinned after they start, not by a preexec_fn: a preexec_fn makes
    Python run the fork hooks, and in this process, where JAX already runs, JAX's hook warns (an
    unraisable RuntimeWarning that the suite turns into a failure; the quick preset failed so
    whenever an earlier test had started JAX). The child runs on one core."""
    import jax.numpy as jnp

    float(jnp.ones(2).sum())  # JAX running in this process
    module = _load("cold_start")
    proc = module._run_pinned(
        [sys.executable, "-c", "import os; print(len(os.sched_getaffinity(0)))"], text=True
    )
    assert proc.returncode == 0 and proc.stdout.strip() == "1", proc
