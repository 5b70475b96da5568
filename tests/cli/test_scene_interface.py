"""One scene interface: the same scene, fluid/film and numerics flags in ``ehl-jax simulate``,
``bounce``, ``gradient``, ``sweep`` and ``ehl-optimize``; --config and the run's config.json;
--version; --help without JAX."""

import json
import subprocess
import sys
from pathlib import Path

import pytest
from cli_helpers import run_cli, run_optimize, strict_json

import ehl_jax
from ehl_jax.cli import _scene_args
from ehl_jax.cli import main as ehl_jax_main
from ehl_jax.cli._flags import COMMON_FLAGS
from ehl_jax.cli._main import _command_parser, build_parser
from optimize.cli import build_parser as optimize_parser

ROOT = Path(__file__).resolve().parents[2]
COMMANDS = ("simulate", "bounce", "gradient", "sweep")
# flags whose default and choices are the same in every command (--accuracy, --n, --V, --density and
# --poisson differ where the command must: said in its --help)
SAME_DEFAULT = (
    "--radius",
    "--mass",
    "--e-star",
    "--eta",
    "--fluid",
    "--film",
    "--ambient-pressure",
    "--mean-free-path",
    "--cavitation-pressure",
    "--grid",
    "--solver",
    "--uniform",
    "--rtol",
    "--atol",
    "--config",
    "--no-cache",
    "--cores",
)


def _parsers():
    parser = build_parser()
    out = {name: _command_parser(parser, name) for name in COMMANDS}
    out["ehl-optimize"] = optimize_parser()
    return out


def _options(parser) -> dict:
    return {flag: action for action in parser._actions for flag in action.option_strings}


def test_every_command_takes_the_common_flags_with_the_same_defaults():
    parsers = {name: _options(p) for name, p in _parsers().items()}
    for name, options in parsers.items():
        missing = [flag for flag in COMMON_FLAGS if flag not in options]
        assert not missing, (name, missing)
    reference = parsers["simulate"]
    for name, options in parsers.items():
        for flag in SAME_DEFAULT:
            ours, theirs = options[flag], reference[flag]
            assert (ours.dest, ours.default, ours.choices, ours.type) == (
                theirs.dest,
                theirs.default,
                theirs.choices,
                theirs.type,
            ), (name, flag)
    # the help of every command parses: the same names in --help as in the parser
    for name, parser in _parsers().items():
        text = parser.format_help()
        assert all(flag in text for flag in COMMON_FLAGS), name


def _scene_of(argv):
    parser = build_parser()
    args = parser.parse_args(argv)
    return _scene_args._scene(args), args


def _profile_csv(path, radius=0.01):
    rows = "\n".join(f"{r:.6e},{r * r / (2 * radius):.6e}" for r in [i * radius / 40 for i in range(41)])
    path.write_text("r,z\n" + rows + "\n")
    return path


def test_fluid_sets_eta_for_every_scene_kind(tmp_path):
    water = 1.002e-3  # ehl_jax._operators.films.FLUIDS["water"], 20 C
    material = ["--V", "2", "--mass", "1e-3", "--e-star", "1e6", "--fluid", "water"]
    csv = _profile_csv(tmp_path / "tip.csv")
    for shape in (["--k", "0.01"], ["--radius", "0.01"], ["--profile", str(csv)]):
        scene, _ = _scene_of(["simulate", *shape, *material])
        assert (
            float(scene.viscosity) == pytest.approx(1.0e-3, rel=3e-3) and float(scene.viscosity) == water
        ), shape
    # --eta wins over the fluid's
    scene, _ = _scene_of(["simulate", "--profile", str(csv), *material, "--eta", "2e-3"])
    assert float(scene.viscosity) == 2e-3
    # --radius R at n = 2 is the sphere of radius R: k = R
    scene, _ = _scene_of(["simulate", "--radius", "0.01", *material])
    assert float(scene.k) == 0.01


def test_radius_and_k_together_are_refused(tmp_path, capsys):
    code = ehl_jax_main(
        [
            "simulate",
            "--radius",
            "0.01",
            "--k",
            "0.01",
            "--V",
            "2",
            "--mass",
            "1e-3",
            "--e-star",
            "1e6",
            "--eta",
            "1e-3",
            "--out",
            str(tmp_path / "o"),
        ]
    )
    err = capsys.readouterr().err
    assert code == 2 and err.count("error:") == 1 and "--radius" in err and "--k" in err


def test_sweep_chooses_the_film_as_simulate_does():
    from ehl_jax.cli._sweep import _films, _sweep_inputs
    from ehl_jax.distributed._tasks import physical_scene, scene_of

    parser = build_parser()
    args = parser.parse_args(["sweep", "--n", "2", "--V", "0.05,2", "--radius", "5e-3", "--fluid", "air"])
    args.cache_dir = None
    exponents, speeds, _, _ = _sweep_inputs(args)
    films = _films(args, exponents, speeds)
    names = set()
    for (n, speed), spec in films.items():
        scene = scene_of(physical_scene(n, speed, args.material))
        assert float(scene.viscosity) == 1.81e-5  # --fluid air set the sweep's eta
        flags = [
            "simulate",
            "--n",
            repr(n),
            "--radius",
            "5e-3",
            "--V",
            repr(speed),
            "--mass",
            repr(float(scene.mass)),
            "--e-star",
            repr(float(scene.e_star)),
            "--density",
            repr(float(scene.density)),
            "--poisson",
            repr(float(scene.poisson)),
            "--fluid",
            "air",
        ]
        ours, sim_args = _scene_of(flags)
        for field in ("n", "k", "approach_speed", "mass", "e_star", "viscosity", "density", "poisson"):
            assert float(getattr(ours, field)) == pytest.approx(float(getattr(scene, field)), rel=1e-14), (
                field
            )
        simulated = _scene_args._film(sim_args, ours)
        assert (spec.name, spec.slip) == (simulated.name, simulated.slip), (n, speed)
        assert spec.choice.reason == simulated.choice.reason
        names.add(spec.name)
    assert "gas" in names  # the air film is chosen, not taken for an incompressible one


def test_optimize_radius_is_the_old_normalise():
    from optimize.arguments import _radius

    parser = optimize_parser()
    assert _radius(parser.parse_args(["--radius", "5e-3"])) == 5e-3
    assert _radius(parser.parse_args(["--normalise", "R=5e-3"])) == 5e-3
    assert _radius(parser.parse_args([])) == ehl_jax._names.SCENE_DEFAULTS["radius"]
    assert _radius(parser.parse_args(["--normalise", "none"])) is None
    assert _radius(parser.parse_args(["--k", "7e-3"])) is None  # k given: not normalised
    with pytest.raises(ValueError, match="--radius"):
        _radius(parser.parse_args(["--normalise", "R=5e-3", "--radius", "5e-3"]))


def test_config_roundtrip_reproduces_the_run(tmp_path):
    first, second = tmp_path / "first", tmp_path / "second"
    argv = [
        "simulate",
        "--n",
        "2",
        "--radius",
        "0.01",
        "--V",
        "2",
        "--mass",
        "1e-3",
        "--e-star",
        "1e6",
        "--fluid",
        "water",
        "--grid",
        "32",
        "--no-refine",  # one grid: the refinement's record holds wall times, which differ run to run
        "--out",
        str(first),
    ]
    code, _ = run_cli(argv)
    assert code == 0
    config = strict_json(first / "config.json")
    parser = _command_parser(build_parser(), "simulate")
    dests = {a.dest for a in parser._actions} - {"help", "config", "func"}
    assert set(config) == dests
    assert (
        config["radius"] == 0.01
        and config["fluid"] == "water"
        and config["grid"] == 32
        and config["eta"] is None
    )
    code, _ = run_cli(["simulate", "--config", str(first / "config.json"), "--out", str(second)])
    assert code == 0
    a, b = strict_json(first / "result.json"), strict_json(second / "result.json")
    for data in (a, b):
        data.pop("wall_s"), data.pop("versions")
    assert a == b  # every observable, the scene, the film and its validity
    assert a["config"]["scene"]["viscosity"] == 1.002e-3
    assert strict_json(second / "config.json") == {**config, "out": str(second)}


@pytest.mark.parametrize(
    "text, words",
    [
        ('{"gird": 32}', ["unknown field 'gird'"]),
        ('{"grid": "many"}', ["'grid'", "integer"]),
        ('{"solver": "euler"}', ["'solver'", "rodas4"]),
        ('{"uniform": 1}', ["'uniform'", "true or false"]),
        ("[1, 2]", ["top level"]),
        ("{", ["not valid JSON"]),
    ],
)
def test_a_bad_config_is_one_error_line_and_exit_2(tmp_path, capsys, text, words):
    path = tmp_path / "c.json"
    path.write_text(text)
    for main, argv in ((ehl_jax_main, ["simulate"]), (ehl_jax_main, ["sweep"]), (None, [])):
        out = tmp_path / "out"
        if main is None:
            code, _, err = run_optimize(["--config", str(path), "--out", str(out)])
        else:
            code = main([*argv, "--config", str(path), "--out", str(out)])
            err = capsys.readouterr().err
        lines = err.strip().splitlines()
        assert code == 2 and len(lines) == 1 and lines[0].startswith("error: --config"), err
        assert all(word in lines[0] for word in words), err
        assert not out.exists()


def test_version_on_both_commands():
    for module in ("ehl_jax.cli", "optimize.cli"):
        done = subprocess.run(
            [sys.executable, "-m", module, "--version"],
            cwd=ROOT,
            capture_output=True,
            text=True,
            timeout=60,
            env={"PYTHONPATH": str(ROOT)},
        )
        assert done.returncode == 0 and done.stdout.split()[-1] == ehl_jax.__version__, done


def test_help_needs_no_jax_and_is_fast():
    """--help of every computing command builds without importing JAX, the import and the help
    in under 0.3 s (measured inside the process, best of three: the machine may be busy; an idle
    one takes 0.16-0.25 s from the interpreter's start)."""
    calls = [f"from ehl_jax.cli import main; code = main([{name!r}, '--help'])" for name in COMMANDS]
    calls.append("from optimize.cli import main; code = main(['--help'])")
    for call in calls:
        script = (
            f"import sys, time\nstart = time.perf_counter()\n{call}\n"
            "print('seconds', time.perf_counter() - start)\n"
            "assert code == 0 and 'jax' not in sys.modules, sorted(sys.modules)\n"
        )
        best = float("inf")
        for _ in range(3):
            done = subprocess.run(
                [sys.executable, "-c", script],
                cwd=ROOT,
                capture_output=True,
                text=True,
                timeout=60,
                env={"PYTHONPATH": str(ROOT)},
            )
            assert done.returncode == 0 and "usage:" in done.stdout, done
            best = min(best, float(done.stdout.split("seconds")[-1]))
        assert best < 0.3, (call, best)


def test_config_json_has_the_flags_of_every_command(tmp_path):
    """The flags a config.json holds are the command's destinations: each one is accepted back."""
    for name, parser in _parsers().items():
        from ehl_jax.cli._common import load_config
        from ehl_jax.cli._flags import flags_of

        args = parser.parse_args([])
        flags = flags_of(args, parser)
        path = tmp_path / f"{name}.json"
        path.write_text(json.dumps(flags))
        assert load_config(str(path), parser) == {k: v for k, v in flags.items() if v is not None}, name
