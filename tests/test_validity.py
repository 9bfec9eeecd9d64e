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
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert "Traceback" not in out.stderr
    lines = [ln for ln in out.stderr.splitlines() if "low-Reynolds-number limit" in ln]
    assert len(lines) == 1, out.stderr
    assert lines[0].startswith("warning:") and "1e12 rad/s" in lines[0], lines[0]


def test_sweep_rows_carry_the_warning_and_a_validity_column(tmp_path: object) -> None:
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-flex"\nmode = "steady"\n[axes]\n"drive.omega" = [6.0, 25.0]\n'
    )
    flagellum.sweep(grid, f"{tmp_path}/out", threads=1, progress=False)
    table = flagellum.read(f"{tmp_path}/out")
    assert table.schema.field("within_validity").type == "bool"
    rows = table.sort_by("drive_omega").to_pylist()
    assert [r["within_validity"] for r in rows] == [True, False]
    assert rows[0]["message"] == ""
    assert "low-Reynolds-number limit" in rows[1]["message"]
    assert rows[1]["status"] == "ok"  # an answer, labelled


def test_a_refused_point_has_no_validity() -> None:
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-flex"\nmode = "rft"\n[axes]\n"fluid.viscosity" = [1e-3, -1.0]\n'
    )
    from flagellum.sweep import run_chunk

    table = run_chunk(grid, 0)
    rows = table.sort_by("point").to_pylist()
    assert rows[0]["within_validity"] is True and rows[1]["within_validity"] is None
    assert rows[1]["status"] == "invalid"
