"""``ehl-jax fit``: bad data and bad parameters get one 'error:' line and exit 2, before anything is
compiled and with nothing written; scene.json holds the flags that ``ehl-jax simulate --config``
reads back."""

import contextlib
import io
import json
import re

import pytest

from ehl_jax.cli import main
from ehl_jax.cli._fit import scene_flags
from ehl_jax.cli._main import _command_parser, build_parser

# the soft hemisphere in water (m = 0.85 g, E* = 1.41 MPa, V0 = 0.1 m/s): T = H / V0 = 0.88 ms
SCENE = [*"--n 2 --k 7.1e-3 --V 0.1 --mass 8.5e-4 --e-star 1.41e6 --eta 1e-3".split()]
GOOD_ROWS = "".join(
    f"{1e-4 * i:.6g},{r:.6g},{2e-5 + r * r / 0.0142:.6g}\n" for i in range(3) for r in (0, 2e-4, 4e-4)
)


def _run(argv):
    out, err = io.StringIO(), io.StringIO()
    with contextlib.redirect_stdout(out), contextlib.redirect_stderr(err):
        code = main(argv)
    return code, out.getvalue(), err.getvalue()


@pytest.mark.parametrize(
    "table, extra, message",
    [
        (
            "t_s,r_m,h_m\n1e-4,0,2e-5\n0,0,2e-5\n0,1e-4,2e-5\n",
            [],
            "row 3: t_s = 0.0 after 0.0001; the rows must be sorted",
        ),
        ("t_s,r_m,h_m\n0,0,2e-5\n1e-4,0,-1e-6\n2e-4,0,2e-5\n", [], "row 3: h_m = -1e-06; a gap must be > 0"),
        (
            "t_s,r_m,h_m\n0,0,2e-5\n1e-4,0,2e-5\n",
            [],
            r"2 sample\(s\) for 3 unknown\(s\) \(e_star, viscosity, t_offset\)",
        ),
        (
            "t_s,r_m,h_m\n" + GOOD_ROWS + "0.5,0,2e-5\n",
            [],
            "times: the data span 0.5 s, more than 3 times",
        ),
        ("t_s,r_m,h_m\n" + GOOD_ROWS, ["--fit", "e_star,young"], "fit='young': allowed are approach_speed"),
        (
            "t_s,r_m,h_m\n" + GOOD_ROWS,
            ["--bounds", "e_star=2e6:"],
            "the lower bound 2000000.0 must lie below",
        ),
        ("t_s,r_m,h_m\n" + GOOD_ROWS, ["--restitution", "0.8"], "restitution: give the gaps' sigma_m too"),
        ("t_s,r_m\n0,0\n", [], "row 1: header 't_s,r_m'; the columns must be"),
    ],
)
def test_bad_input_is_one_error_line_and_exit_2(tmp_path, table, extra, message):
    data = tmp_path / "film.csv"
    data.write_text(table)
    out = tmp_path / "out"
    code, text, err = _run(["fit", "--data", str(data), *SCENE, *extra, "--out", str(out)])
    errors = [line for line in err.splitlines() if line.startswith("error:")]
    assert code == 2 and len(errors) == 1, err
    assert re.search(message, errors[0]), errors[0]
    assert not out.exists()


def test_a_dimensionless_start_is_refused(tmp_path):
    data = tmp_path / "film.csv"
    data.write_text("t_s,r_m,h_m\n" + GOOD_ROWS)
    code, _, err = _run(["fit", "--data", str(data), "--stokes", "100", "--out", str(tmp_path / "o")])
    assert code == 2 and "fit: needs the start scene in full" in err


def test_scene_json_is_read_back_by_simulate(tmp_path):
    """The fitted scene's flags (radius dropped for k, the fit's own flags left out) parse as
    ``ehl-jax simulate --config`` defaults, the fitted values in place."""
    import ehl_jax

    parser = build_parser()
    argv = "fit --data x.csv --radius 7.1e-3 --V 0.1 --mass 8.5e-4 --e-star 1.4e6 --eta 1e-3 --grid 48"
    args = parser.parse_args(argv.split())
    from ehl_jax.cli._flags import flags_of

    flags = flags_of(args, _command_parser(parser, "fit"))
    fitted = ehl_jax.Scene(n=2.0, k=7.1e-3, approach_speed=0.1, mass=8.5e-4, e_star=1.61e6, viscosity=1.2e-3)
    path = tmp_path / "scene.json"
    path.write_text(json.dumps(scene_flags(flags, fitted)))
    from ehl_jax.cli._common import load_config

    loaded = load_config(str(path), _command_parser(parser, "simulate"))
    assert loaded["e_star"] == 1.61e6 and loaded["eta"] == 1.2e-3 and loaded["k"] == 7.1e-3
    assert loaded["grid"] == 48 and "radius" not in loaded and "data" not in loaded
