"""The command line, through click's CliRunner and once as a real subprocess."""

from __future__ import annotations

import json
import math
import shutil
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from flagellum_cli.main import main


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def test_design_json_keys() -> None:
    code, out, _ = run("design", "--json")
    assert code == 0
    data = json.loads(out)
    for key in (
        "centreline_wavelength",
        "torsion",
        "twist_turns",
        "curvature_radius",
        "pitch_angle",
        "link_length",
        "joint_twist",
        "joint_deflection",
        "first_joint_deflection",
        "omega_max",
    ):
        assert key in data
    assert data["torsion"] == pytest.approx(900.95, rel=1e-4)
    assert data["pitch_angle"] == pytest.approx(math.radians(32.14), rel=1e-3)


def test_design_table_has_units() -> None:
    code, out, _ = run("design")
    assert code == 0
    assert "torsion" in out and "1/m" in out and "deg" in out


def test_rft_0dof_and_2dof() -> None:
    code, out, _ = run("analytic", "rft", "--omega", str(math.pi), "--dof", "0", "--json")
    assert code == 0
    d = json.loads(out)
    assert set(d) >= {"propulsive_force", "motor_torque"}
    assert d["propulsive_force"] == pytest.approx(6.43e-9, rel=4e-3)
    code, out, _ = run("analytic", "rft", "--omega", str(math.pi), "--dof", "2", "--json")
    d = json.loads(out)
    assert set(d) >= {
        "swimming_speed",
        "body_rotation_rate",
        "propulsive_force",
        "motor_torque",
        "efficiency",
    }
    assert d["swimming_speed"] == pytest.approx(1.011e-4, rel=1e-3)


def test_rft_range_gives_lists() -> None:
    code, out, _ = run("analytic", "rft", "--omega", "0:21.99:8", "--json")
    assert code == 0
    d = json.loads(out)
    assert len(d["omega"]) == 8 and len(d["propulsive_force"]) == 8
    assert d["propulsive_force"][0] == 0.0


def test_scale_json() -> None:
    code, out, _ = run(
        "scale", "--scale", "20", "--density-b", "875", "--viscosity-b", "0.299", "--json"
    )
    assert code == 0
    d = json.loads(out)
    assert d["omega_ratio"] == pytest.approx(0.854, abs=5e-4)
    assert d["force_ratio"] == pytest.approx(102173, abs=1)
    assert d["torque_ratio"] == pytest.approx(2043451, abs=1)
    assert d["pi_viscous_a"] == pytest.approx(d["pi_viscous_b"], rel=1e-12)


@pytest.mark.parametrize(
    "args, needle",
    [
        (["design", "--filament-radius", "1e-3"], "filament_radius"),
        (["design", "--viscosity", "-1"], "viscosity"),
        (["analytic", "rft", "--omega", "1", "--wavelength", "0"], "wavelength"),
        (["analytic", "rft", "--omega", "abc"], "--omega"),
        (["scale", "--scale", "0"], "scale"),
    ],
)
def test_bad_input_exits_2_with_a_message(args: list[str], needle: str) -> None:
    code, out, err = run(*args)
    assert code == 2
    assert needle in err
    assert "Traceback" not in err + out


def test_warning_above_low_re_limit() -> None:
    code, out, err = run("analytic", "rft", "--omega", "30", "--json")
    assert code == 0
    json.loads(out)  # stdout stays one JSON object
    assert "warning:" in err and "low-Reynolds" in err


def test_real_subprocess() -> None:
    exe = shutil.which("flagellum")
    assert exe is not None, "the flagellum console script is installed"
    proc = subprocess.run(
        [exe, "analytic", "rft", "--omega", "3.14159", "--json"], capture_output=True, text=True
    )
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["motor_torque"] == pytest.approx(1.59e-11, rel=4e-3)
    bad = subprocess.run([exe, "design", "--amplitude", "nan"], capture_output=True, text=True)
    assert bad.returncode == 2 and "amplitude" in bad.stderr and "Traceback" not in bad.stderr


def test_the_sweep_hint_runs_as_printed_whatever_the_directory(tmp_path: Path) -> None:
    """The `read it with:` line after a sweep is a shell command that works when pasted, for a
    directory with a space and a quote in its name as for `results`."""
    pytest.importorskip("pandas")
    grid = tmp_path / "grid.toml"
    grid.write_text(
        'base = "thesis-rigid"\nmode = "rft"\ndof = 0\n[axes]\n'
        '"drive.omega" = { start = 1, stop = 2, num = 2, scale = "pi" }\n'
    )
    out_dir = "it's my results"
    code, out, err = run("sweep", str(grid), "-o", str(tmp_path / out_dir), "--no-progress")
    assert code == 0, err
    hint = next(line for line in out.splitlines() if line.startswith("read it with: "))
    command = hint.removeprefix("read it with: ")
    assert command.startswith("python -c ")
    shell = shutil.which("sh")
    assert shell is not None
    proc = subprocess.run(
        [shell, "-c", f'python() {{ "{sys.executable}" "$@"; }}; {command}'],
        capture_output=True,
        text=True,
        cwd=tmp_path,
    )
    assert proc.returncode == 0, proc.stderr
    assert "[2 rows x " in proc.stdout and "3.14159" in proc.stdout
