"""The validation page: a quick run writes every section, and its errors are the rows' own."""

from __future__ import annotations

import math
import subprocess
import sys
from pathlib import Path

import pytest

from flagellum.validation import validation_rows


def test_quick_rows_cover_every_section_and_compute_their_errors() -> None:
    rows = validation_rows(quick=True)
    assert {r.section for r in rows} == {
        "analytic",
        "ADAMS",
        "bench",
        "convergence",
        "rotating rod",
    }
    # two drives, one curve: the torque branch's folds are the rate branch's torque extrema
    for r in rows:
        if r.section == "rotating rod" and "fold torque" in r.quantity:
            assert r.error is not None and abs(r.error) < 1e-4, r
    for r in rows:
        if r.value is not None and r.reference != 0:
            assert r.error == pytest.approx((r.value - r.reference) / abs(r.reference))
    # the analytic RFT reproduces the thesis's own numbers (SPEC §10: within a few per cent)
    for r in rows:
        if r.section == "analytic":
            assert r.error is not None and abs(r.error) < 0.03, r
    # the bench fits are the thesis's Table B.1 evaluated at the row's rate
    cyl = [r for r in rows if r.case.startswith("bench-flex-cyl, 0 DOF, ω = 2π")]
    x = 2.0
    assert cyl and all(
        r.reference == pytest.approx(-3.96e-10 * x**2 + 5.11e-9 * x - 4.75e-9) for r in cyl
    )
    levels = {r.level for r in rows if r.section == "bench"}
    assert levels == {
        "local Cox (centroid)",
        "Lighthill (integrated)",
        "local Cox (centroid), ribbon section",
        "Lighthill (integrated), ribbon section",
    }
    # the ribbon section is the rectangular tail's only, and changes its thrust
    ribbon = [r for r in rows if r.section == "bench" and r.level.endswith("ribbon section")]
    assert ribbon and all(r.case.startswith("bench-flex-rec,") for r in ribbon)
    for r in ribbon:
        plain = next(
            p
            for p in rows
            if p.case == r.case and p.level == r.level.removesuffix(", ribbon section")
        )
        assert r.value is not None and plain.value is not None
        assert abs(r.value / plain.value - 1) > 1e-3, (r, plain)
    assert all(math.isfinite(r.value) for r in rows if r.value is not None)
    # integrated Lighthill converges in N (thrust and torque within 1 % of N = 32 from N = 16),
    # and a stiffer tail of the thesis keeps its shape closer to the design helix: its thrust
    # changes by a few per cent at most
    light = [r for r in rows if r.section == "convergence" and r.level.startswith("Lighthill")]
    for r in light:
        if "N = 16" in r.case and r.quantity in ("propulsive_force", "motor_torque"):
            assert r.error is not None and abs(r.error) < 0.01, r
        if r.quantity == "stiffness_effect":
            assert r.value is not None and abs(r.value) < 0.05, r
    assert {r.quantity for r in light} == {
        "propulsive_force",
        "motor_torque",
        "taper_effect",
        "stiffness_effect",
    }


def test_cli_writes_the_page(tmp_path: Path) -> None:
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "flagellum_cli.main",
            "validate",
            "-o",
            str(tmp_path),
            "--quick",
            "--quiet",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    page = (tmp_path / "validation.md").read_text()
    for heading in ("## analytic", "## ADAMS", "## bench", "## Bench summary"):
        assert heading in page
    assert (tmp_path / "images" / "validation-bench.png").is_file()


def test_convergence_separates_the_drag_laws() -> None:
    """Lighthill's thrust has converged by N = 16 (within 1 % of N = 32); Cox's does not (its
    taper effect changes by more than a factor 5 between N = 8 and 16, and N = 32 is refused:
    its links are no longer slender) — the breakdown the validation page documents."""
    rows = [r for r in validation_rows(quick=True) if r.section == "convergence"]
    light = {r.case: r for r in rows if r.level.startswith("Lighthill")}
    cox = {r.case: r for r in rows if r.level.startswith("local Cox")}
    n16 = "thesis-flex, 0 DOF, ω = 4π, N = 16, taper −0.5"
    assert light[n16].error is not None and abs(light[n16].error) < 0.01
    effect = "thesis-flex, 0 DOF, ω = 4π, N = {}, thrust change taper −0.5 → +0.5"
    e8, e16 = cox[effect.format(8)].value, cox[effect.format(16)].value
    assert e8 is not None and e16 is not None and abs(e16) > 5 * abs(e8)
    assert cox["thesis-flex, 0 DOF, ω = 4π, N = 32"].value is None
