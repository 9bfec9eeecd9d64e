"""Hostile input: every failure is a clear message naming what is wrong, never a traceback.

The command-line cases run the CLI as a real subprocess and check the exit code (2 bad input, 1
a failed run or write, 130 interrupted), that stderr names the parameter or path, and that no
traceback reaches the user. Files are written only where a test can prove they were wanted.
"""

from __future__ import annotations

import json
import os
import signal
import stat
import subprocess
import sys
import textwrap
import time
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import flagellum
from flagellum import _core
from flagellum.simulation import OutputFile, Summary, WriteError, fields_from_core
from flagellum.steady import CONTINUATION_PARAMETERS, SteadyState

CLI = [sys.executable, "-m", "flagellum_cli.main"]
LONG_RUN = [
    "--revolutions",
    "100000",
    "--set",
    "solver.max_steps=100000000",
]  # minutes if it ever started
IDENTITY = [[1.0 if i == j else 0.0 for j in range(6)] for i in range(6)]


def cli(
    *args: str, cwd: Path | None = None, env: dict[str, str] | None = None, timeout: float = 60
) -> subprocess.CompletedProcess[str]:
    return subprocess.run(
        [*CLI, *args],
        capture_output=True,
        text=True,
        cwd=cwd,
        timeout=timeout,
        env={**os.environ, **(env or {})},
    )


def refused(proc: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in proc.stderr, (needle, proc.stderr)


def python_cli(code: str, env: dict[str, str] | None = None) -> subprocess.CompletedProcess[str]:
    """Run the CLI in a subprocess after ``code`` has broken something on purpose."""
    script = textwrap.dedent(code) + "\nimport flagellum_cli.main as m\nm.main()\n"
    return subprocess.run(
        [sys.executable, "-c", script],
        capture_output=True,
        text=True,
        timeout=60,
        env={**os.environ, **(env or {})},
    )


def is_char_device(path: str) -> bool:
    try:
        return stat.S_ISCHR(os.stat(path).st_mode)
    except OSError:
        return False


@pytest.fixture
def dev_full() -> str:
    if not is_char_device("/dev/full"):
        pytest.skip("no /dev/full device")
    return "/dev/full"


@pytest.fixture
def unwritable_dir(tmp_path: Path) -> Path:
    """A folder nothing can be written into (a read-only folder, or sysfs for root)."""
    d = tmp_path / "locked"
    d.mkdir()
    d.chmod(0o555)
    try:
        (d / "probe").touch()
    except OSError:
        yield d
    else:
        (d / "probe").unlink()
        try:
            (Path("/sys") / "flagellum-probe").touch()
        except OSError:
            yield Path("/sys")
        else:  # pragma: no cover
            pytest.skip("no unwritable folder available")
    finally:
        d.chmod(0o755)


def leftovers(folder: Path) -> list[str]:
    return sorted(p.name for p in folder.iterdir() if p.name.startswith("."))


# --- the class of defect: nothing escapes as a traceback ---------------------------------------


def test_an_unexpected_exception_is_one_paragraph_with_a_debug_hint() -> None:
    breaker = """
    import flagellum
    def broken(*args, **kwargs):
        raise ZeroDivisionError("deliberately broken for the test")
    flagellum.design_quantities = broken
    import sys; sys.argv = ["flagellum", "design"]
    """
    proc = python_cli(breaker)
    refused(proc, 1, "internal error: ZeroDivisionError: deliberately broken", "FLAGELLUM_DEBUG=1")
    assert len(proc.stderr.strip().splitlines()) == 1
    debug = python_cli(breaker, env={"FLAGELLUM_DEBUG": "1"})
    assert (
        debug.returncode == 1
        and "Traceback" in debug.stderr
        and "ZeroDivisionError" in debug.stderr
    )


def test_a_command_without_its_own_handler_is_caught_by_the_group() -> None:
    proc = python_cli("""
    import click, sys
    import flagellum_cli.main as m
    @m.main.command("explode")
    def explode():
        raise LookupError("nobody caught me")
    sys.argv = ["flagellum", "explode"]
    """)
    refused(proc, 1, "internal error: LookupError: nobody caught me")


def test_an_os_error_names_the_path_and_the_reason() -> None:
    proc = python_cli("""
    import flagellum, sys
    def denied(*args, **kwargs):
        raise PermissionError(13, "Permission denied", "/some/where.parquet")
    flagellum.design_quantities = denied
    sys.argv = ["flagellum", "design"]
    """)
    refused(proc, 1, "/some/where.parquet", "Permission denied")


def test_keyboard_interrupt_exits_130() -> None:
    proc = python_cli("""
    import flagellum, sys
    def stop(*args, **kwargs):
        raise KeyboardInterrupt
    flagellum.design_quantities = stop
    sys.argv = ["flagellum", "design"]
    """)
    refused(proc, 130, "interrupted")


def test_ctrl_c_during_a_run_exits_130_and_leaves_no_file(tmp_path: Path) -> None:
    out = tmp_path / "run.parquet"
    proc = subprocess.Popen(
        [*CLI, "simulate", "thesis-flex", *LONG_RUN, "-o", str(out)],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        deadline = time.monotonic() + 20
        while not leftovers(tmp_path) and time.monotonic() < deadline:
            time.sleep(0.02)  # the destination is checked (its new file made) just before the run
        assert leftovers(tmp_path), "the destination was not prepared"
        time.sleep(0.2)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert proc.returncode == 130, err
    assert "interrupted" in err and "Traceback" not in err
    assert list(tmp_path.iterdir()) == []


def test_every_command_reports_warnings_and_errors_itself() -> None:
    import click

    from flagellum_cli.common import Group
    from flagellum_cli.main import main

    assert isinstance(main, Group)

    def leaves(cmd: click.Command, name: str) -> list[tuple[str, click.Command]]:
        if isinstance(cmd, click.Group):
            return [leaf for sub, c in cmd.commands.items() for leaf in leaves(c, f"{name} {sub}")]
        return [(name, cmd)]

    unwrapped = [
        name for name, cmd in leaves(main, "flagellum") if not hasattr(cmd.callback, "__wrapped__")
    ]
    assert not unwrapped, f"commands without handle_errors: {unwrapped}"


# --- output destinations ------------------------------------------------------------------------


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "thesis-flex", *LONG_RUN],
        ["continue", "thesis-flex", "--from", "1", "--to", "2"],
        ["animate", "thesis-flex", "--revolutions", "1000"],
    ],
)
def test_a_missing_folder_is_refused_before_computing(tmp_path: Path, command: list[str]) -> None:
    target = tmp_path / "no" / "such" / ("a.gif" if command[0] == "animate" else "a.parquet")
    refused(
        cli(*command, "-o", str(target), timeout=30),
        2,
        "--output",
        str(tmp_path / "no" / "such"),
        "does not exist",
    )
    assert not (tmp_path / "no").exists()


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "thesis-flex", *LONG_RUN],
        ["continue", "thesis-flex", "--from", "1", "--to", "2"],
        ["animate", "thesis-flex", "--revolutions", "1000"],
    ],
)
def test_an_unwritable_folder_is_refused_before_computing(
    unwritable_dir: Path, command: list[str]
) -> None:
    target = unwritable_dir / ("a.gif" if command[0] == "animate" else "a.parquet")
    refused(
        cli(*command, "-o", str(target), timeout=30),
        2,
        "--output",
        str(unwritable_dir),
        "cannot write",
    )


@pytest.mark.parametrize(
    "command",
    [["simulate", "thesis-rigid"], ["continue", "thesis-flex", "--from", "1", "--to", "2"]],
)
def test_a_directory_as_the_output_file_is_refused(tmp_path: Path, command: list[str]) -> None:
    refused(cli(*command, "-o", str(tmp_path)), 2, "--output", "directory")


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "thesis-rigid", "--revolutions", "0.1"],
        ["continue", "thesis-flex", "--from", "1", "--to", "1.5", "--max-points", "3"],
    ],
)
def test_a_full_disk_is_a_clear_failure_and_the_device_stays(
    dev_full: str, command: list[str]
) -> None:
    refused(cli(*command, "-o", dev_full), 1, "cannot write '/dev/full'", "No space left on device")
    assert is_char_device(dev_full), "a failed write must never remove its destination"


def test_animate_on_a_full_disk(tmp_path: Path, dev_full: str) -> None:
    link = tmp_path / "tail.gif"
    link.symlink_to(dev_full)
    refused(
        cli("animate", "thesis-rigid", "--revolutions", "0.1", "--frames", "3", "-o", str(link)),
        1,
        "cannot write",
        "tail.gif",
        "No space left on device",
    )
    assert is_char_device(dev_full) and link.is_symlink()


@pytest.mark.parametrize(
    "command",
    [
        ["simulate", "thesis-rigid", "--revolutions", "0.1"],
        ["continue", "thesis-flex", "--from", "1", "--to", "1.5", "--max-points", "3"],
    ],
)
def test_dev_null_is_accepted_as_a_place_to_discard_the_result(command: list[str]) -> None:
    if not is_char_device(os.devnull):
        pytest.skip("no null device")
    proc = cli(*command, "-o", os.devnull, "--json")
    assert proc.returncode == 0, proc.stderr
    assert json.loads(proc.stdout)["output"] == os.devnull
    assert is_char_device(os.devnull)


def test_animate_refuses_a_file_that_is_not_a_gif_before_computing(tmp_path: Path) -> None:
    refused(
        cli("animate", "thesis-flex", "--revolutions", "1000", "-o", os.devnull, timeout=30),
        2,
        "--output",
        ".gif",
    )
    refused(
        cli(
            "animate",
            "thesis-flex",
            "--revolutions",
            "1000",
            "-o",
            str(tmp_path / "a.png"),
            timeout=30,
        ),
        2,
        "--output",
        ".gif",
    )


@pytest.mark.parametrize("flag, value", [("--frames", "1"), ("--fps", "0")])
def test_animate_names_the_bad_flag(flag: str, value: str) -> None:
    refused(cli("animate", "thesis-rigid", flag, value, "-o", "x.gif"), 2, flag)


def test_simulate_writes_a_whole_file_and_nothing_else(tmp_path: Path) -> None:
    out = tmp_path / "run.parquet"
    out.write_bytes(b"old")
    proc = cli("simulate", "thesis-rigid", "--revolutions", "0.2", "-o", str(out), "--json")
    assert proc.returncode == 0, proc.stderr
    assert pq.read_table(out).num_rows > 1
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet"]


@pytest.fixture
def run_file(tmp_path: Path) -> Path:
    pytest.importorskip("matplotlib")
    run = tmp_path / "run.parquet"
    flagellum.simulate("thesis-rigid", revolutions=0.2).to_parquet(run)
    return run


def test_plot_checks_its_folder_first(run_file: Path, unwritable_dir: Path) -> None:
    refused(cli("plot", str(run_file), "-o", str(unwritable_dir / "figs")), 2, "--output", "figs")
    refused(cli("plot", str(run_file), "-o", str(run_file)), 2, "--output")


def test_plot_refuses_a_foreign_file_before_making_its_folder(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    junk = tmp_path / "junk.parquet"
    junk.write_text("not parquet")
    refused(cli("plot", str(junk), "-o", str(tmp_path / "figs")), 2, "results")
    assert not (tmp_path / "figs").exists()


def test_report_checks_its_folder_before_drawing(unwritable_dir: Path) -> None:
    pytest.importorskip("matplotlib")
    refused(
        cli("report", "--quick", "-o", str(unwritable_dir / "report"), timeout=30),
        2,
        "--output",
        "report",
    )


def test_a_failed_write_leaves_the_old_file_and_no_partial_one(tmp_path: Path) -> None:
    out = tmp_path / "run.parquet"
    out.write_bytes(b"the previous result")

    def fill_the_disk(f: object) -> None:
        f.write(b"half a table")  # type: ignore[attr-defined]
        raise OSError(28, "No space left on device")

    with (
        pytest.raises(WriteError, match="cannot write .*run.parquet.*No space left"),
        OutputFile(out) as dest,
    ):
        dest.write(fill_the_disk, binary_file=True)
    assert out.read_bytes() == b"the previous result"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet"]


def test_to_parquet_refuses_bad_destinations(tmp_path: Path) -> None:
    sim = flagellum.simulate("thesis-rigid", revolutions=0.1)
    with pytest.raises(flagellum.InvalidParameterError, match="does not exist"):
        sim.to_parquet(tmp_path / "missing" / "run.parquet")
    with pytest.raises(flagellum.InvalidParameterError, match="directory"):
        sim.to_parquet(tmp_path)
    sim.to_parquet(tmp_path / "run.parquet")
    assert pq.read_table(tmp_path / "run.parquet").num_rows == len(sim.time)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["run.parquet"]


def test_to_parquet_on_a_full_disk_keeps_the_device(dev_full: str) -> None:
    sim = flagellum.simulate("thesis-rigid", revolutions=0.1)
    with pytest.raises(OSError, match="No space left"):
        sim.to_parquet(dev_full)
    assert is_char_device(dev_full)
    branch = flagellum.continuation("thesis-flex", start=1.0, stop=1.5, max_points=3)
    with pytest.raises(OSError, match="No space left"):
        branch.to_parquet(dev_full)
    assert is_char_device(dev_full)


# --- clear errors -------------------------------------------------------------------------------


@pytest.mark.parametrize("guess", ["a,b,c", "0.1,,0.2", "0.1,nan"])
def test_steady_guess_that_is_not_numbers(guess: str) -> None:
    refused(cli("steady", "thesis-flex", "--guess", guess), 2, "--guess")


def test_nan_inside_a_nested_list_is_named(tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    m.write_text(
        'base = "thesis-flex"\n[body]\nkind = "resistance"\n'
        "matrix = [[1,0,0,0,0,0],[0,1,0,0,0,0],[0,0,1,0,0,0],[0,0,0,nan,0,0],[0,0,0,0,1,0],[0,0,0,0,0,1]]\n"
    )
    refused(cli("simulate", str(m)), 2, "body.matrix[3][3]", "finite")
    with pytest.raises(flagellum.InvalidParameterError, match=r"walls\[0\]\.point\[1\]"):
        flagellum.Model.preset("thesis-rigid").replace(
            {
                "walls": [
                    {"point": [0.0, float("inf"), 0.0], "normal": [1.0, 0.0, 0.0], "kind": "side"}
                ]
            }
        )


def test_a_model_file_that_is_not_utf8(tmp_path: Path) -> None:
    m = tmp_path / "latin1.toml"
    m.write_bytes('base = "thesis-flex"\n# Viskosität\ndof = 2\n'.encode("latin-1"))
    refused(cli("steady", str(m)), 2, str(m), "UTF-8", "line 2")


def test_a_model_file_that_is_a_directory(tmp_path: Path) -> None:
    d = tmp_path / "model.toml"
    d.mkdir()
    refused(cli("simulate", str(d)), 2, "model.toml", "directory")


def test_a_model_built_on_itself(tmp_path: Path) -> None:
    (tmp_path / "self.toml").write_text('base = "self.toml"\n')
    refused(cli("simulate", "self.toml", cwd=tmp_path), 2, "base", "circle")
    (tmp_path / "a.toml").write_text('base = "b.toml"\ndof = 2\n')
    (tmp_path / "b.toml").write_text('base = "a.toml"\n')
    refused(cli("steady", str(tmp_path / "a.toml")), 2, "base", "circle", "a.toml", "b.toml")


def test_a_missing_base_file_names_the_file_that_names_it(tmp_path: Path) -> None:
    (tmp_path / "m.toml").write_text('base = "nowhere.toml"\n')
    refused(cli("simulate", str(tmp_path / "m.toml")), 2, "nowhere.toml", "m.toml")


@pytest.mark.parametrize(
    "args, flag",
    [
        (["--max-points", "0"], "--max-points"),
        (["--max-points", "-3"], "--max-points"),
        (["--max-step", "-1"], "--max-step"),
        (["--max-step", "0"], "--max-step"),
        (["--max-step", "nan"], "--max-step"),
        (["--max-step", "inf"], "--max-step"),
    ],
)
def test_continue_checks_its_numbers(args: list[str], flag: str) -> None:
    refused(cli("continue", "thesis-flex", "--from", "1", "--to", "2", *args), 2, flag)


@pytest.mark.parametrize(
    "start, stop, flag", [("nan", "2", "--from"), ("1", "inf", "--to"), ("2", "2", "--to")]
)
def test_continue_checks_its_range(start: str, stop: str, flag: str) -> None:
    refused(cli("continue", "thesis-flex", "--from", start, "--to", stop), 2, flag)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"max_points": 0}, "max_points"),
        ({"max_points": 2.5}, "max_points"),
        ({"max_points": True}, "max_points"),
        ({"max_step": -1.0}, "max_step"),
        ({"max_step": float("nan")}, "max_step"),
        ({"start": float("nan")}, "start"),
        ({"stop": 1.0}, "stop"),
        ({"stop": "2"}, "stop"),
        ({"param": 3}, "param"),
        ({"guess": "0.1"}, "guess"),
        ({"guess": [0.1, "x"]}, r"guess\[1\]"),
    ],
)
def test_continuation_names_its_bad_arguments(kwargs: dict, name: str) -> None:
    args = {"start": 1.0, "stop": 2.0, **kwargs}
    with pytest.raises(flagellum.InvalidParameterError, match=f"`{name}`"):
        flagellum.continuation("thesis-flex", **args)


@pytest.mark.parametrize(
    "param, start, stop",
    [
        ("fluid.viscosity", 1.0, -1.0),
        ("fluid.viscosity", -1.0, 1.0),
        ("tail.stiffness_scale", 1.0, 0.0),
        ("tail.filament_radius", 1e-4, -1e-4),
    ],
)
def test_continuation_ends_within_the_fields_range(param: str, start: float, stop: float) -> None:
    """A branch end outside the field's range is refused by the field's own name and range
    (the registry's words, as an override would be), before any solve."""
    bad = stop if stop <= 0 else start
    with pytest.raises(
        flagellum.InvalidParameterError, match=f"`{param}` = {bad:g}: expected a number > 0"
    ):
        flagellum.continuation("thesis-flex", param=param, start=start, stop=stop, max_points=3)


def test_scale_blames_the_scale() -> None:
    for value in ("1e200", "1e-200"):
        proc = cli("scale", "--scale", value)
        refused(proc, 2, "`scale`")
        assert "`omega`" not in proc.stderr
    with pytest.raises(flagellum.InvalidParameterError, match="`scale`"):
        flagellum.similitude(1e200)


@pytest.mark.parametrize(
    "args, flag",
    [
        (["--omega-a", "nan"], "--omega-a"),
        (["--omega-a", "-1"], "--omega-a"),
        (["--length-a", "0"], "--length-a"),
        (["--length-a", "1e300"], "--length-a"),
    ],
)
def test_scale_names_its_flags(args: list[str], flag: str) -> None:
    refused(cli("scale", *args), 2, flag)
    with pytest.raises(flagellum.InvalidParameterError, match="`length`"):
        flagellum.pi_groups(flagellum.WATER, 3.0, 1e300)


def test_a_negative_link_count_names_the_flag() -> None:
    refused(cli("simulate", "thesis-rigid", "--n-links", "-1"), 2, "--n-links")


def test_numpy_numbers_are_numbers() -> None:
    sim = flagellum.simulate(
        "thesis-rigid",
        omega=np.float32(3.0),
        dof=np.int64(2),
        revolutions=np.float64(0.1),
        crank__drag=np.bool_(True),
        tail__locked_angles=np.full(8, 0.4),
        gravity=[np.float32(0.0), 0, np.int32(0)],
    )
    assert (
        sim.model["drive.omega"] == 3.0
        and sim.model["dof"] == 2
        and sim.model["crank.drag"] is True
    )
    assert sim.model["tail.locked_angles"] == [0.4] * 8
    m = flagellum.Model.preset("thesis-flex").replace(
        {"drive.omega": np.array(5.0), "tail.n_links": np.int16(8)}
    )
    assert m["drive.omega"] == 5.0 and isinstance(m["tail.n_links"], int)
    m = flagellum.Model.from_dict(
        {
            "base": "thesis-flex",
            "drive": {"omega": np.float16(4.0)},
            "tail": {"stiffness": {"m": np.linspace(0.7, 1.5, 8)}},
        }
    )
    assert m["drive.omega"] == 4.0 and len(m["tail.stiffness.m"]) == 8
    st = flagellum.steady(
        "thesis-flex", omega=np.float32(6.0), guess=np.full(8, 0.4, dtype=np.float32)
    )
    assert st.converged
    assert flagellum.design_quantities(n_links=np.int64(8)).link_length == pytest.approx(
        0.738e-3, rel=1e-3
    )
    r = flagellum.rft(
        np.float32(3.0),
        dof=np.int64(2),
        body_radius=np.float32(5e-4),
        waves=np.array(1.0),
        eukaryotic=np.bool_(False),
        helix=flagellum.Helix(np.float32(5e-3)),
    )
    assert r.swimming_speed[0] > 0
    json.loads(r.to_arrow().schema.metadata[b"flagellum"])
    assert (
        flagellum.resistance(
            flagellum.Helix(), np.float32(5e-3), "rft-lighthill", np.float64(1e-3)
        ).A
        > 0
    )
    assert flagellum.similitude(np.int64(20)).omega_ratio == pytest.approx(0.854, abs=5e-4)
    assert flagellum.pi_groups(flagellum.WATER, np.float32(3.0), np.int64(1))["pi_viscous"] > 0
    assert flagellum.motor_speed_to_omega(np.float32(100.0), np.int64(64)) > 0
    b = flagellum.continuation(
        "thesis-flex",
        start=np.float32(1.0),
        stop=np.float64(1.5),
        max_points=np.int64(3),
        max_step=np.float32(0.02),
    )
    assert len(b) >= 1


@pytest.mark.parametrize(
    "call, name",
    [
        (lambda: flagellum.simulate(123), "model"),
        (lambda: flagellum.simulate(["thesis-flex"]), "model"),
        (lambda: flagellum.steady(None), "model"),
        (lambda: flagellum.Model(42), "model"),
        (lambda: flagellum.Model.from_dict({"base": 7}), "base"),
        (lambda: flagellum.simulate("thesis-rigid", omega="fast"), "drive.omega"),
        (lambda: flagellum.simulate("thesis-rigid", omega=object()), "drive.omega"),
        (
            lambda: flagellum.simulate("thesis-rigid", tail__locked_angles=[0.1, float("nan")]),
            r"tail.locked_angles\[1\]",
        ),
        (lambda: flagellum.Model.preset("thesis-flex").replace(["drive.omega"]), "changes"),
        (
            lambda: flagellum.Model.preset("thesis-flex").replace({"drive..omega": 1.0}),
            "drive..omega",
        ),
        (lambda: flagellum.steady("thesis-flex", guess=5), "guess"),
        (lambda: flagellum.steady("thesis-flex", guess=["a"]), r"guess\[0\]"),
        (lambda: flagellum.design_quantities(n_links=2.5), "n_links"),
        (lambda: flagellum.design_quantities(helix="reference"), "helix"),
        (lambda: flagellum.Helix("5e-3"), "wavelength"),
        (lambda: flagellum.Fluid(viscosity=None), "viscosity"),
        (lambda: flagellum.rft(3.0, dof="two"), "dof"),
        (lambda: flagellum.rft(3.0, dof=2.5), "dof"),
        (lambda: flagellum.rft("fast"), "omega"),
        (lambda: flagellum.rft(3.0, coefficients=None), "coefficients"),
        (lambda: flagellum.lighthill(3.0, chi="x"), "chi"),
        (lambda: flagellum.resistance(axial_length="5mm"), "axial_length"),
        (lambda: flagellum.resistance(walls=[(1.0, 2.0)]), r"walls\[0\]\.point"),
        (lambda: flagellum.similitude("20"), "scale"),
        (lambda: flagellum.pi_groups(flagellum.WATER, "3", 1.0), "omega"),
    ],
)
def test_the_api_names_what_it_cannot_take(call: object, name: str) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=name):
        call()  # type: ignore[operator]


def test_a_model_may_be_a_path_object(tmp_path: Path) -> None:
    p = tmp_path / "m.toml"
    p.write_text('base = "thesis-rigid"\n[solver]\nrevolutions = 0.1\n')
    assert flagellum.simulate(p).model["solver.revolutions"] == 0.1


# --- model files ---------------------------------------------------------------------------------


def test_a_changed_body_kind_replaces_the_body_table(tmp_path: Path) -> None:
    m = tmp_path / "m.toml"
    rows = ",".join("[" + ",".join(str(v * 1e-6) for v in row) + "]" for row in IDENTITY)
    # the matrix first: the order of keys in the file does not matter
    m.write_text(
        f'base = "thesis-rigid"\n[body]\nmatrix = [{rows}]\nkind = "resistance"\n[solver]\nrevolutions = 0.1\n'
    )
    model = flagellum.Model.from_toml(m)
    assert model["body.kind"] == "resistance" and "radius" not in model["body"]
    proc = cli("simulate", str(m), "--json")
    assert proc.returncode == 0, proc.stderr
    back = model.replace({"body.kind": "sphere", "body.radius": 1e-3})
    assert back["body"] == {"kind": "sphere", "radius": 1e-3}


def test_a_changed_stiffness_kind_replaces_the_stiffness_table(tmp_path: Path) -> None:
    flex = flagellum.Model.preset("thesis-flex")
    linear = flex.replace({"tail.stiffness.kind": "linear", "tail.stiffness.k": [1e-6] * 8})
    assert linear["tail.stiffness"] == {
        "kind": "linear",
        "k": [1e-6] * 8,
        "k2": None,
        "k_twist": None,
    }
    section = flex.replace(
        {
            "tail.stiffness.section.kind": "rectangular",
            "tail.stiffness.kind": "section",
            "tail.stiffness.youngs_modulus": 2.6e6,
            "tail.stiffness.section.width": 1e-4,
            "tail.stiffness.section.height": 5e-5,
        }
    )
    assert section["tail.stiffness.section"] == {
        "kind": "rectangular",
        "width": 1e-4,
        "height": 5e-5,
    }
    # the same kind keeps the other fields
    assert (
        flex.replace({"tail.stiffness.kind": "odd-power", "tail.stiffness.j": 5})[
            "tail.stiffness.m"
        ]
        == flex["tail.stiffness.m"]
    )
    # a nested tagged table switched on its own
    cyl = flagellum.Model.preset("bench-flex-cyl")
    rect = cyl.replace(
        {
            "tail.stiffness.section.kind": "rectangular",
            "tail.stiffness.section.width": 2e-3,
            "tail.stiffness.section.height": 1e-3,
        }
    )
    assert rect["tail.stiffness.section.kind"] == "rectangular"
    m = tmp_path / "m.toml"
    m.write_text('base = "thesis-flex"\n[tail.stiffness]\nkind = "linear"\nk = [1e-6, 1e-6]\n')
    assert flagellum.Model.load(m)["tail.stiffness.kind"] == "linear"
    proc = cli("steady", str(m), "--json")
    assert proc.returncode == 0, proc.stderr


def test_the_order_of_the_changes_does_not_matter() -> None:
    from flagellum.model import set_paths

    flex = flagellum.Model.preset("thesis-flex")
    # "k" sorts before "kind": the new kind must still not drop it
    changes = {"tail.stiffness.k": [1e-6] * 8, "tail.stiffness.kind": "linear"}
    assert flex.replace(changes)["tail.stiffness.k"] == [1e-6] * 8
    data = set_paths(flex.to_dict(), changes)
    assert data["tail"]["stiffness"] == {"kind": "linear", "k": [1e-6] * 8}
    assert flagellum.Model(data) == flex.replace(changes)


def test_a_named_start_becomes_a_table_of_angles() -> None:
    m = flagellum.Model.preset("thesis-flex").replace({"tail.start.angles": [0.1] * 8})
    assert m["tail.start"] == {"angles": [0.1] * 8}
    assert m.replace({"tail.start": "design"})["tail.start"] == "design"


def test_a_relative_base_is_taken_from_the_files_folder(tmp_path: Path) -> None:
    sub = tmp_path / "models"
    sub.mkdir()
    (sub / "common.toml").write_text(
        'base = "thesis-rigid"\ndof = 2\n[solver]\nrevolutions = 0.1\n'
    )
    (sub / "run.toml").write_text('base = "common.toml"\n[drive]\nomega = 2.0\n')
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    (elsewhere / "common.toml").write_text('base = "thesis-flex"\n')  # must not be used
    proc = cli("simulate", str(sub / "run.toml"), "--json", cwd=elsewhere)
    assert proc.returncode == 0, proc.stderr
    m = flagellum.Model.load(sub / "run.toml")
    assert m["dof"] == 2 and m["drive.omega"] == 2.0 and m["tail.joint"] == "locked"


def test_toml_can_remove_gravity_walls_and_container(tmp_path: Path) -> None:
    bench = flagellum.Model.preset("bench-rigid")
    assert bench["gravity"] is not None and bench["walls"]
    m = tmp_path / "free.toml"
    m.write_text('base = "bench-rigid"\ngravity = [0, 0, 0]\nwalls = []\n')
    free = flagellum.Model.load(m)
    assert free["gravity"] is None and free["walls"] == []
    boxed = tmp_path / "boxed.toml"
    boxed.write_text('base = "thesis-flex"\n[container]\nradius = 0.01\n')
    assert flagellum.Model.load(boxed)["container"] == {"radius": 0.01}
    unboxed = tmp_path / "unboxed.toml"
    unboxed.write_text('base = "boxed.toml"\ncontainer = {}\n')
    assert flagellum.Model.load(unboxed)["container"] is None
    # an empty table elsewhere changes nothing
    empty = tmp_path / "empty.toml"
    empty.write_text('base = "thesis-flex"\n[tail]\n')
    assert flagellum.Model.load(empty) == flagellum.Model.preset("thesis-flex")


def test_zero_gravity_is_no_gravity_for_steady() -> None:
    st = flagellum.steady("thesis-flex", gravity=[0.0, 0.0, 0.0])
    assert st.converged
    proc = cli("steady", "thesis-flex", "--set", "gravity=[0,0,0]", "--json")
    assert proc.returncode == 0, proc.stderr
    refused(cli("steady", "thesis-flex", "--set", "gravity=[0,0,9.81]"), 2, "gravity")


# --- results keep what the core sends ------------------------------------------------------------


def test_every_core_output_has_a_python_field() -> None:
    sims = [flagellum.simulate("thesis-rigid", revolutions=0.2, dof=d) for d in (0, 2, 6)]
    sims.append(flagellum.simulate("thesis-flex", solver__max_steps=5))  # a failed run
    for sim in sims:
        assert sim.extra == {} and sim.summary.extra == {}, "a core output without a Python field"
    states = [flagellum.steady("thesis-flex", dof=d) for d in (0, 2)]
    branch = flagellum.continuation("thesis-flex", start=1.0, stop=1.5, max_points=3)
    states += branch.states
    for st in states:
        assert st.extra == {}, "a core output without a Python field"
    assert branch.extra == {}


def test_an_unknown_core_output_is_kept_and_a_missing_one_is_an_error() -> None:
    raw = json.loads(
        _core.simulate(
            flagellum.Model.preset("thesis-rigid").replace({"solver.revolutions": 0.1}).to_json()
        )["summary"]
    )
    s = Summary._from_core({**raw, "brand_new_output": 1.5})
    assert s.extra == {"brand_new_output": 1.5} and s.to_dict()["brand_new_output"] == 1.5
    incomplete = {k: v for k, v in raw.items() if k != "body_drag_force"}
    with pytest.raises(flagellum.InternalError, match="body_drag_force"):
        Summary._from_core(incomplete)
    st = json.loads(_core.steady(flagellum.Model.preset("thesis-flex").to_json()))
    assert SteadyState._from_core({**st, "newton_damping": 0.5}).to_dict()["newton_damping"] == 0.5
    with pytest.raises(flagellum.InternalError, match="eigenvalues"):
        fields_from_core(
            SteadyState, {k: v for k, v in st.items() if k != "eigenvalues"}, "steady state"
        )


def test_the_continuation_parameters_are_the_cores() -> None:
    with pytest.raises(flagellum.InvalidParameterError) as err:
        _core.continue_branch_json(
            flagellum.Model.preset("thesis-flex").to_json(), "no.such", 1.0, 2.0, 2, 0.02
        )
    listed = str(err.value).split("one of ", 1)[1]
    assert tuple(p.strip() for p in listed.split(",")) == CONTINUATION_PARAMETERS
    proc = cli("continue", "--help")
    help_text = " ".join(proc.stdout.split())
    assert f"({', '.join(CONTINUATION_PARAMETERS)})" in help_text


def test_arrow_metadata_of_results_is_json() -> None:
    table = flagellum.simulate("thesis-rigid", revolutions=0.1, omega=np.float32(3.0)).to_arrow()
    assert isinstance(table, pa.Table)
    meta = json.loads(table.schema.metadata[b"flagellum"])
    assert meta["model"]["drive"]["omega"] == 3.0
