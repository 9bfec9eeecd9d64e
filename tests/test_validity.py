"""Inputs outside the range where the physics holds are said to be so, in every mode: a
ValidityWarning from the API, a `warning:` line from the command line (once), and in sweeps the
row's message and its `within_validity` column."""

from __future__ import annotations

import subprocess
import sys

import pytest

import flagellum
from flagellum import ValidityWarning

FAST = 25.0  # rad/s, above the reference system's low-Re limit μ/(2ρbαa) = 19.68 rad/s


def test_steady_simulate_and_continuation_warn_above_the_low_reynolds_limit() -> None:
    with pytest.warns(ValidityWarning, match="low-Reynolds-number limit"):
        flagellum.steady("thesis-flex", omega=FAST)
    with pytest.warns(ValidityWarning, match="low-Reynolds-number limit"):
        flagellum.simulate("thesis-rigid", omega=FAST, revolutions=1)
    with pytest.warns(ValidityWarning, match="low-Reynolds-number limit") as record:
        flagellum.continuation("thesis-flex", param="drive.omega", start=18.0, stop=21.0)
    assert sum("low-Reynolds" in str(w.message) for w in record) == 1  # once per branch


def test_below_the_limit_nothing_is_said() -> None:
    state = flagellum.steady("thesis-flex", omega=6.0)  # filterwarnings = error: a warning fails
    assert state.warnings == []


def test_the_command_line_says_it_once() -> None:
    out = subprocess.run(
        [sys.executable, "-m", "flagellum_cli.main", "steady", "thesis-flex", "--omega", "1e12"],
        capture_output=True, text=True, timeout=120,
    )
    assert "Traceback" not in out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "low-Reynolds-number limit" in ln]
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("warning:") and "1e12 rad/s" in lines[0], lines[0]
