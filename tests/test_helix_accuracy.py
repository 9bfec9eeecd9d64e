"""Accuracy of the Stokeslet propulsion matrix of long-pitch, few-turn rigid helices
(docs/helix-accuracy.md): resolution, symmetry, the axial shaft, the container, bad input."""

from __future__ import annotations

import math

import pytest

import flagellum
from flagellum import Helix, InvalidParameterError

B = 1.0e-3
# λ/b = 8, a/b = 0.1: the long-pitch end of macroscopic experiments.
HELIX = Helix(wavelength=8 * B, amplitude=B, filament_radius=0.1 * B)


def abd(turns: float = 1.0, **kw: object) -> tuple[float, float, float]:
    r = flagellum.resistance(HELIX, turns * 8 * B, viscosity=1.0, **kw)  # type: ignore[arg-type]
    return (r.A, r.B, r.D)


def test_the_points_dependence_is_an_end_effect_and_the_second_turn_converges() -> None:
    # At fixed ε the coefficients creep up with the points (no limiting force density for the
    # first-kind equation of a line of regularized Stokeslets) by about the same absolute
    # amount for 1 and 2 turns: an end effect. The increment of the second turn, free of the
    # ends, is resolved already at ppe 2.
    ppe = (1.0, 2.0, 4.0, 8.0)
    one = [abd(1.0, points_per_epsilon=p) for p in ppe]
    two = [abd(2.0, points_per_epsilon=p) for p in ppe]
    for k in range(3):
        second = [t[k] - o[k] for t, o in zip(two, one)]
        for i in range(3):
            assert one[i + 1][k] > one[i][k] and two[i + 1][k] > two[i][k]
            if i == 0:
                continue  # ppe 1 → 2 also resolves the line integral along the whole length
            total_change = one[i + 1][k] / one[i][k] - 1.0
            assert total_change > 0.003, (k, i)
            # 2 turns: about the same absolute change over twice the length.
            rel_two = two[i + 1][k] / two[i][k] - 1.0
            assert 0.3 * total_change < rel_two < 0.75 * total_change, (k, i)
            assert abs(second[i + 1] / second[i] - 1.0) < 0.002, (k, i)


def test_a_left_handed_helix_flips_b_and_keeps_a_and_d() -> None:
    for kw in ({}, {"shaft_length": 10 * B}, {"container_radius": 5 * B}):
        right = abd(2.0, **kw)
        left = abd(2.0, handedness="left", **kw)
        assert right[1] > 0.0
        assert left[0] == pytest.approx(right[0], rel=1e-12)
        assert left[2] == pytest.approx(right[2], rel=1e-12)
        assert left[1] == pytest.approx(-right[1], rel=1e-12)


def test_defaults_are_the_bare_helix_in_free_space() -> None:
    bare = abd(1.0)
    assert abd(1.0, shaft_length=0.0) == bare
    assert abd(1.0, shaft_length=0.0, shaft_radius=0.05 * B) == bare
    assert abd(1.0, container_radius=None) == bare


def test_a_long_shaft_adds_its_spin_drag_to_d_and_its_axial_drag_to_a() -> None:
    bare = abd(1.0)
    length, radius = 60 * B, 0.3 * B
    with_shaft = abd(1.0, shaft_length=length, shaft_radius=radius)
    spin = 4 * math.pi * radius**2 * length  # μ = 1
    axial = 2 * math.pi * length / (math.log(length / radius) - 1.5 + math.log(2.0))
    assert with_shaft[2] - bare[2] == pytest.approx(spin, rel=0.05)
    assert 0.6 * axial < with_shaft[0] - bare[0] < axial
    # The rod sits in the axial flow the turning helix drives and takes a share of its thrust.
    share = 1.0 - with_shaft[1] / bare[1]
    estimate = math.log(length / B) / (2 * math.log(length / radius))
    assert 0.5 * estimate < share < 1.5 * estimate
    # A thicker rod of the same length: D grows as a_s².
    thick = abd(1.0, shaft_length=length, shaft_radius=2 * radius)
    assert (thick[2] - bare[2]) / (with_shaft[2] - bare[2]) == pytest.approx(4.0, rel=0.06)


def test_a_container_raises_a_and_d_and_tends_to_free_space_as_1_over_r() -> None:
    free = abd(1.0)
    effects = []
    for radius in (5.0, 10.0, 20.0, 40.0):
        walled = abd(1.0, container_radius=radius * B)
        effects.append([w / f - 1.0 for w, f in zip(walled, free)])
    for e in effects:
        assert e[0] > 0.0 and e[2] > 0.0
    for prev, nxt in zip(effects[:-1], effects[1:]):
        # A as 1/R (the far field of a Stokeslet's image), D at least as fast.
        assert 0.3 * prev[0] < nxt[0] < 0.7 * prev[0]
        assert 0.1 * prev[2] < nxt[2] < 0.7 * prev[2]
    assert effects[-1][0] < 0.03 and effects[-1][2] < 0.01
    # A bottom beyond the free end adds to it.
    bottom = [((0.0, 0.0, 18 * B), (0.0, 0.0, -1.0))]
    both = abd(1.0, container_radius=10 * B, walls=bottom)
    cyl = abd(1.0, container_radius=10 * B)
    assert both[0] > cyl[0] and both[2] > cyl[2]


@pytest.mark.parametrize(
    ("kw", "name"),
    [
        ({"shaft_length": -1e-3}, "shaft_length"),
        ({"shaft_length": math.nan}, "shaft_length"),
        ({"shaft_length": "long"}, "shaft_length"),
        ({"shaft_length": 10.0}, "points"),
        ({"shaft_length": 1e-3, "shaft_radius": 0.0}, "shaft_radius"),
        ({"shaft_length": 1e-3, "shaft_radius": 0.9 * B}, "shaft_radius"),
        ({"shaft_radius": math.inf}, "shaft_radius"),
        ({"container_radius": 1.1 * B}, "container_radius"),
        ({"container_radius": -5 * B}, "container_radius"),
        ({"container_radius": math.nan}, "container_radius"),
        ({"shaft_length": 1e-3, "hydrodynamics": "rft-lighthill"}, "shaft_length"),
        ({"container_radius": 5 * B, "hydrodynamics": "cox"}, "container_radius"),
    ],
)
def test_bad_shaft_and_container_are_refused_by_name(kw: dict[str, object], name: str) -> None:
    with pytest.raises(InvalidParameterError, match=f"`?{name}`?"):
        flagellum.resistance(HELIX, 8 * B, **kw)  # type: ignore[arg-type]


def test_the_command_line_passes_the_shaft_and_container_and_refuses_bad_values() -> None:
    import json

    from click.testing import CliRunner

    from flagellum_cli.main import main

    runner = CliRunner()
    args = ["resistance", "--wavelength", "8e-3", "--amplitude", "1e-3"]
    args += ["--filament-radius", "1e-4", "--axial-length", "8e-3", "--viscosity", "1"]
    out = runner.invoke(
        main, [*args, "--shaft-length", "0.01", "--container-radius", "0.005", "--json"]
    )
    assert out.exit_code == 0, out.output
    got = json.loads(out.stdout)
    ref = flagellum.resistance(
        HELIX, 8 * B, viscosity=1.0, shaft_length=0.01, container_radius=5 * B
    )
    assert (got["A"], got["B"], got["D"]) == (ref.A, ref.B, ref.D)
    bad = runner.invoke(main, [*args, "--shaft-radius", "1", "--json"])
    assert bad.exit_code == 2
    assert "shaft_radius" in bad.output
