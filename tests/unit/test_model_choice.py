"""The film-model chooser and the quasi-static solid check (docs/model.md#film-choice): the
decisions on hand-made groups at and across each threshold, physical scenes, and the CLI."""

import math

import pytest

import ehl_jax
from ehl_jax._checks import INERTIA_LIMITS
from ehl_jax._model import film_choice as mc
from ehl_jax._model import film_spec as fs

# relative step across a threshold: far above rounding (1e-16), far below any threshold's size
STEP = 1e-9
R = 7.1e-3
SOLID = dict(
    n=2.0,
    k=R,
    mass=(2 / 3) * math.pi * 1140.0 * R**3,
    e_star=1.4e6 / (1 - 0.47**2),
    density=1140.0,
    poisson=0.47,
)


def _gas(ratio, knudsen, accuracy=0.01):
    return mc.film_from_groups(
        True,
        dict(pressure_over_ambient=ratio, knudsen_estimate=knudsen, stokes=1000.0),
        accuracy=accuracy,
        bounce=False,
    )


def test_gas_thresholds_at_and_across():
    acc = 0.01
    ratio = acc / (mc.MARGIN * mc.A_COMPRESSIBILITY)  # compressibility change == accuracy
    knudsen = acc / (mc.MARGIN * mc.B_SLIP)  # slip change == accuracy
    assert _gas(ratio, 0.0).film == "incompressible"  # at the threshold: the change meets the accuracy
    across = _gas(ratio * (1 + STEP), 0.0)
    assert (across.film, across.slip) == ("gas", "none")
    assert _gas(ratio * (1 + STEP), knudsen).slip == "none"
    across = _gas(0.0, knudsen * (1 + STEP))
    assert (across.film, across.slip) == ("gas", "first-order")  # slip alone needs the gas film
    assert across.groups["slip_change"] == pytest.approx(acc * (1 + STEP), rel=1e-12)
    assert "Kn > 0.1" not in across.reason and "Kn > 0.1" in _gas(0.0, 0.2).reason
    # the slip model is the one valid at the slipping neck, Kn exp(A Kn) (Kn = 0.2: 0.30 > 0.1)
    assert across.groups["knudsen_neck_estimate"] == pytest.approx(knudsen * math.exp(mc.A_NECK * knudsen))
    assert _gas(0.0, 0.2).slip == "veijola"
    at = _gas(0.0, 0.09)  # 0.09 e^(0.18) = 0.108: first-order slip's neck leaves its validity
    assert (at.slip, _gas(0.0, 0.08).slip) == ("veijola", "first-order")
    assert at.groups["knudsen_neck_estimate"] == pytest.approx(
        0.09 * math.exp(0.09 * mc.A_NECK + 0.09**2 * mc.C_NECK)
    )
    # a looser accuracy moves both thresholds in proportion
    assert _gas(10 * ratio, 10 * knudsen, accuracy=10 * acc).film == "incompressible"


def _liquid(room, accuracy=0.01, bounce=True, stokes=100.0):
    return mc.film_from_groups(False, dict(room=room, stokes=stokes), accuracy=accuracy, bounce=bounce)


def test_liquid_thresholds_at_and_across():
    suction = mc.SUCTION_MARGIN * mc.S_MAX
    assert _liquid(suction).film == "incompressible" and "stays intact" in _liquid(suction).reason
    assert "cavitates" in _liquid(suction / (1 + STEP)).reason
    acc = 0.01
    # change = MARGIN D (suction / room - 1) == accuracy at this room
    room = suction / (1 + acc / (mc.MARGIN * mc.D_CAVITATION))
    assert _liquid(room * (1 + STEP)).film == "incompressible"
    assert _liquid(room * (1 - STEP)).film == "cavitating"
    assert _liquid(room * (1 - STEP), bounce=False).film == "incompressible"  # the approach never cavitates
    assert _liquid(room, stokes=1e4).groups["extrapolated"] and not _liquid(room).groups["extrapolated"]


def test_scenes_liquid_with_small_phi_is_incompressible_air_is_gas():
    water = ehl_jax.Scene(**SOLID, approach_speed=0.05, viscosity=1.002e-3)
    assert ehl_jax.solid_inertia(water)["level"] == "negligible"
    for bounce in (False, True):
        assert ehl_jax.choose_film(water, "water", bounce=bounce).film == "incompressible"
    # the room (p_atm - p_v) / P equals the scales' own
    groups = ehl_jax.choose_film(water, "water", bounce=True).groups
    assert groups["room"] == pytest.approx(
        (101325.0 - 2339.0) / float(ehl_jax.scales(water).pressure), rel=1e-12
    )
    air = ehl_jax.Scene(**SOLID, approach_speed=0.05, viscosity=1.81e-5)
    choice = ehl_jax.choose_film(air, "air")
    # the slip needed (Kn ~ 1 at the incompressible neck) is far outside first-order slip's validity
    # (Kn <= 0.1) at the slipping neck: the chooser picks the Veijola flow factor, valid to Kn 880
    assert (choice.film, choice.slip) == ("gas", "veijola")
    assert 0.1 < choice.groups["knudsen_estimate"] < choice.groups["knudsen_neck_estimate"] < 880
    # Kn = lambda / (h_min H) with the fitted h_min(St)
    h_min = mc.estimated_h_min(choice.groups["stokes"])
    assert choice.groups["knudsen_estimate"] == pytest.approx(
        68e-9 / (h_min * float(ehl_jax.scales(air).height))
    )
    with pytest.raises(ValueError, match="fluid='mercury'"):
        ehl_jax.choose_film(air, "mercury")
    with pytest.raises(ValueError, match="accuracy"):
        ehl_jax.choose_film(air, "air", accuracy=0.0)


def test_solid_inertia_levels_at_and_across():
    say, warn, refuse = INERTIA_LIMITS
    assert [
        mc.inertia_level(x)[0]
        for x in (say * (1 - STEP), say, warn, warn * (1 + STEP), refuse, refuse * (1 + STEP))
    ] == ["negligible", "small", "small", "large", "large", "refused"]
    scene = ehl_jax.Scene(**SOLID, approach_speed=0.05, viscosity=1.81e-5)
    check = ehl_jax.solid_inertia(scene)
    assert check["ratio"] == pytest.approx(float(ehl_jax.quasi_static_phi(scene)) ** 1.2, rel=1e-12)


AIR = ["--n", "2", "--k", "7.1e-3", "--V", "0.05", "--mass", "1.7e-3", "--e-star", "1.4e6"]


def test_cli_writes_the_choice_and_its_reason(tmp_path):
    from cli_helpers import run_cli, strict_json

    code, text = run_cli(
        [
            "simulate",
            *AIR,
            "--fluid",
            "water",
            "--density",
            "1140",
            "--grid",
            "32",
            "--out",
            str(tmp_path / "out"),
        ]
    )
    assert code == 0 and "(chosen)" in text and "why " in text and "phi^(6/5)" in text
    data = strict_json(tmp_path / "out" / "result.json")
    choice = data["validity"]["film_choice"]
    assert data["film_model"]["name"] == choice["film"] == "incompressible"
    assert "approach" in choice["reason"] and choice["groups"]["room"] > 0
    assert data["validity"]["solid_inertia"]["level"] == "negligible"


def test_cli_refuses_solid_inertia_above_one_with_the_numbers(tmp_path, capsys):
    from ehl_jax.cli import main

    fast = [a if a != "0.05" else "20" for a in AIR]
    assert (
        main(["simulate", *fast, "--eta", "1.81e-5", "--density", "1140", "--out", str(tmp_path / "out")])
        == 2
    )
    err = capsys.readouterr().err
    scene = ehl_jax.Scene(
        n=2.0, k=7.1e-3, approach_speed=20.0, mass=1.7e-3, e_star=1.4e6, viscosity=1.81e-5, density=1140.0
    )
    ratio = float(ehl_jax.quasi_static_phi(scene)) ** 1.2
    assert err.count("error:") == 1 and "--force" in err and f"{ratio:.3g}" in err and ratio > 1, err
    assert not (tmp_path / "out").exists()


def test_film_warnings_at_and_across_the_slip_limit():
    limit = mc.SLIP_KNUDSEN_LIMIT
    gas = dict(name="gas", slip="first-order")
    assert fs.film_warnings({**gas, "knudsen_max_end": limit}) == []  # at the limit: it holds
    (text,) = fs.film_warnings({**gas, "knudsen_max_end": limit * (1 + STEP)})
    assert text.startswith(
        "the film model (gas, first-order slip) is outside its validity: Kn = 0.1 at the neck"
    )
    assert "> 0.1, the limit of first-order slip" in text
    assert fs.film_warnings({**gas, "slip": "none", "knudsen_max_end": 1.0}) == []  # no slip model to leave
    assert fs.film_warnings(dict(name="incompressible")) == []
    choice = _gas(0.0, 0.95)  # Kn = 0.95 at the incompressible neck: the slipping neck's estimate is higher
    neck = choice.groups["knudsen_neck_estimate"]
    assert neck == mc.estimated_neck_knudsen(0.95, choice.slip) and neck > 0.95
    (text,) = fs.film_warnings({**gas, "slip": choice.slip} if choice.slip == "first-order" else gas, choice)
    assert f"Kn = {neck:.3g} at the neck (the chooser's estimate)" in text  # no run: the estimate
    (text,) = fs.film_warnings({**gas, "knudsen_max_end": 0.5}, choice)
    assert f"Kn = 0.5 at the neck (the end state's largest; the chooser estimated {neck:.3g})" in text
    veijola = dict(name="gas", slip="veijola")
    assert fs.film_warnings({**veijola, "knudsen_max_end": 880.0}) == []  # the fit's range
    (text,) = fs.film_warnings({**veijola, "knudsen_max_end": 1000.0})
    assert "(gas, veijola slip) is outside its validity: Kn = 1e+03" in text and "> 880" in text


def test_cli_warns_when_first_order_slip_is_outside_its_validity(tmp_path, capsys):
    """The air scene with first-order slip forced (the chooser itself picks the Veijola factor
    there, docs/model.md#film-choice): a 'warning:' line with Kn and the limit, recorded in
    result.json."""
    import json

    from ehl_jax.cli import main

    out = tmp_path / "out"
    argv = [
        "simulate",
        *AIR,
        "--fluid",
        "air",
        "--film",
        "gas",
        "--slip",
        "first-order",
        "--grid",
        "32",
        "--no-refine",
    ]
    assert main([*argv, "--out", str(out)]) == 0
    err = capsys.readouterr().err
    lines = [line for line in err.splitlines() if "first-order slip" in line]
    assert len(lines) == 1 and lines[0].startswith(
        "warning: the film model (gas, first-order slip) is outside"
    )
    record = json.loads((out / "result.json").read_text())["film_model"]
    kn = record["knudsen_max_end"]
    assert kn > mc.SLIP_KNUDSEN_LIMIT and f"Kn = {kn:.3g} at the neck" in lines[0] and "> 0.1" in lines[0]
    assert record["warnings"] == [lines[0].removeprefix("warning: ")]
