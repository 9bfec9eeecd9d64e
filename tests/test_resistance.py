"""Rigid-helix propulsion matrix through the binding and the CLI."""

from __future__ import annotations

import json
import math

import pytest
from click.testing import CliRunner

import flagellum
from flagellum_cli.main import main


def test_reference_helix_stokeslet() -> None:
    r = flagellum.resistance()
    assert r.hydrodynamics == "stokeslet"
    assert r.A > 0 and r.B > 0 and r.D > 0
    assert r.points == 120
    assert r.epsilon == pytest.approx(math.sqrt(math.e) * 0.06e-3, rel=1e-12)
    assert r.efficiency_bound == pytest.approx(r.B**2 / (4 * r.A * r.D), rel=1e-12)
    # Nonlocal thrust coupling is below Lighthill's RFT for this one-turn helix.
    rft = flagellum.resistance(hydrodynamics="rft-lighthill")
    assert rft.points is None and rft.epsilon is None
    assert 0.5 < r.B / rft.B < 0.9


def test_rft_matches_rft_matrix() -> None:
    rft = flagellum.resistance(hydrodynamics="rft-lighthill", axial_length=10e-3)
    m = flagellum.rft_matrix(waves=2.0)
    assert rft.A == pytest.approx(m["A"], rel=1e-12)
    assert rft.B == pytest.approx(m["B"], rel=1e-12)
    assert rft.D == pytest.approx(m["D"], rel=1e-12)


def test_handedness_and_doubling() -> None:
    right = flagellum.resistance()
    left = flagellum.resistance(handedness="left")
    assert left.B == pytest.approx(-right.B, rel=1e-10)
    assert left.A == pytest.approx(right.A, rel=1e-10)
    fine = flagellum.resistance(points_per_epsilon=4.0)
    for key in ("A", "B", "D"):
        assert getattr(fine, key) == pytest.approx(getattr(right, key), rel=0.01)


def test_wall_increases_drag() -> None:
    free = flagellum.resistance()
    wall = flagellum.resistance(walls=[((0.0, -1.0e-3, 0.0), (0.0, 1.0, 0.0))])
    assert wall.A > free.A and wall.D > free.D


@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"viscosity": -1.0}, "viscosity"),
        ({"axial_length": 0.0}, "axial_length"),
        ({"helix": flagellum.Helix(5e-3, 0.5e-3, 0.6e-3)}, "filament_radius"),
        ({"hydrodynamics": "magic"}, "hydrodynamics"),
        ({"points_per_epsilon": 0.01}, "points_per_epsilon"),
        ({"points_per_epsilon": 16.0}, "points_per_epsilon"),
        ({"points_per_epsilon": float("nan")}, "points_per_epsilon"),
        ({"walls": [((0.0, 0.0, 0.0), (0.0, 0.0, 0.0))]}, "wall_normal"),
        ({"walls": [((0.0, 0.0, 1e-3), (0.0, 0.0, 1.0))]}, "walls"),
    ],
)
def test_bad_input_names_the_parameter(kwargs: dict, name: str) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=name):
        flagellum.resistance(**kwargs)


def test_to_dict() -> None:
    d = flagellum.resistance(hydrodynamics="cox").to_dict()
    assert set(d) == {
        "A",
        "B",
        "D",
        "efficiency_bound",
        "hydrodynamics",
        "points",
        "epsilon",
        "spacing",
    }


def test_cli_json() -> None:
    result = CliRunner().invoke(
        main,
        [
            "resistance",
            "--wavelength",
            "5e-3",
            "--amplitude",
            "0.5e-3",
            "--filament-radius",
            "0.06e-3",
            "--axial-length",
            "5e-3",
            "--hydrodynamics",
            "stokeslet",
            "--viscosity",
            "1e-3",
            "--json",
        ],
    )
    assert result.exit_code == 0, result.output
    data = json.loads(result.output)
    assert data["points"] == 120
    assert data["A"] == pytest.approx(flagellum.resistance().A, rel=1e-12)


def test_cli_table_and_models() -> None:
    for model in ("rft-lighthill", "rft-gray-hancock", "cox"):
        result = CliRunner().invoke(main, ["resistance", "--hydrodynamics", model])
        assert result.exit_code == 0, result.output
        assert "N·s/m" in result.output


def test_cli_bad_input_exits_2() -> None:
    result = CliRunner().invoke(main, ["resistance", "--amplitude", "-1", "--json"])
    assert result.exit_code == 2
    assert "amplitude" in result.output
