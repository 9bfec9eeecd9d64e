"""`flagellum bench` against wrong files and out-of-range options, as real subprocesses.

Every refusal exits 2 (bad input) or 1 (a missing package, an I/O failure) with a message that
names the option or the file, and never a traceback.
"""

from __future__ import annotations

import dataclasses
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import flagellum
from flagellum import bench

CONFIG = dataclasses.replace(
    bench.SynthConfig(),
    masses=(0.024, 0.043),
    beam_cycles=2,
    tails={"rigid": bench.THESIS_TAILS["rigid"]},
    omegas=(6.2832, 12.566, 18.85),
    repeats=1,
)


def cli(*args: str | Path, hide: str | None = None) -> subprocess.CompletedProcess[str]:
    """``flagellum bench ARGS`` in a fresh interpreter (``hide``: a package made unimportable)."""
    code = "from flagellum_cli.main import main; main()"
    if hide is not None:
        code = f"import sys; sys.modules[{hide!r}] = None; " + code
    return subprocess.run(
        [sys.executable, "-c", code, "bench", *map(str, args)],
        capture_output=True,
        text=True,
        timeout=60,
    )


def refused(proc: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    assert proc.returncode == code, (proc.returncode, proc.stderr)
    assert "Traceback" not in proc.stderr, proc.stderr
    for needle in needles:
        assert needle in proc.stderr, (needle, proc.stderr)


@pytest.fixture(scope="module")
def files(tmp_path_factory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("hostile")
    bench.synthesize(d / "runs", CONFIG, kinds=("beam", "thrust"))
    beam = bench.characterize_beam(d / "runs")
    beam.save(d / "beam.json")
    bench.thrust_runs(d / "runs", beam).write(d / "thrust.parquet")
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-rigid"\nmode = "rft"\ndof = 0\n[axes]\n"drive.omega" = [1.0, 2.0, 3.0]\n'
    )
    flagellum.sweep(grid, d / "sweep", threads=1, progress=False)
    shards = sorted((d / "sweep").glob("*.parquet"))
    assert shards
    data = json.loads((d / "beam.json").read_text())
    data["points"] = []
    (d / "no_points.json").write_text(json.dumps(data))
    (d / "empty.csv").write_text("")
    (d / "header_only.csv").write_text("tail,omega,propulsive_force\n")
    (d / "no_omega.csv").write_text("tail,propulsive_force\nrigid,1e-9\nrigid,2e-9\n")
    (d / "a_dir").mkdir()
    (d / "a_file").write_text("not a directory\n")
    return {
        "dir": d,
        "runs": d / "runs",
        "beam": d / "beam.json",
        "thrust": d / "thrust.parquet",
        "shard": shards[0],
        **{
            k: d / n
            for k, n in (
                ("no_points", "no_points.json"),
                ("empty", "empty.csv"),
                ("header_only", "header_only.csv"),
                ("no_omega", "no_omega.csv"),
                ("a_dir", "a_dir"),
                ("a_file", "a_file"),
            )
        },
    }


# --- A results file that is not a bench results table ---------------------------------------


@pytest.mark.parametrize("command", [["fit"], ["plot", "omega"]])
def test_a_sweep_shard_is_named_as_such(files, command) -> None:
    extra = ["--output", files["dir"] / "x.png"] if command[0] == "plot" else []
    proc = cli(*command, files["shard"], *extra)
    refused(proc, 2, files["shard"].name, "sweep dataset shard", "tail", "flagellum bench thrust")


def test_a_table_without_omega_is_not_blamed_on_quantity(files) -> None:
    for command in (["fit"], ["plot", "omega"]):
        extra = ["--output", files["dir"] / "x.png"] if command[0] == "plot" else []
        proc = cli(*command, files["no_omega"], *extra)
        refused(proc, 2, "no_omega.csv", "lacks column(s) ['omega']")
        assert "`quantity`" not in proc.stderr


@pytest.mark.parametrize(
    "name, needle",
    [
        ("empty", "cannot be read as csv"),
        ("header_only", "has no rows"),
        ("beam", "unknown format '.json'"),
    ],
)
def test_fit_refuses_empty_and_wrong_kinds_of_file(files, name, needle) -> None:
    refused(cli("fit", files[name]), 2, files[name].name, needle)


@pytest.mark.parametrize(
    "quantity, needle",
    [
        ("tail", "is string, not a number"),
        ("detected", "is bool, not a number"),
        ("no_such_column", "has no such column"),
    ],
)
def test_fit_quantity_must_be_a_numeric_column(files, quantity, needle) -> None:
    refused(
        cli("fit", files["thrust"], "--quantity", quantity), 2, "`quantity`", repr(quantity), needle
    )


def test_compare_names_a_bad_reference(files) -> None:
    refused(cli("fit", files["thrust"], "--compare", "RFT"), 2, "--compare", "'RFT'", "'rft'")
    refused(
        cli("fit", files["thrust"], "--compare", files["no_omega"]),
        2,
        "no_omega.csv",
        "reference dataset",
        "omega",
    )


def test_a_sweep_is_a_valid_reference_and_too_few_speeds_skip_the_quadratic(files) -> None:
    # A sweep of the model is a valid reference: it has omega and propulsive_force.
    ok = cli(
        "fit",
        files["thrust"],
        "--compare",
        files["shard"],
        "--quantity",
        "propulsive_force",
        "--json",
    )
    assert ok.returncode == 0, ok.stderr
    data = json.loads(ok.stdout)
    assert len(data["comparison"]) == 3
    # Three speeds are too few for a quadratic: that fit is skipped, the others are made.
    assert {f["model"] for f in data["fits"]} == {"linear", "linear0"}
    assert data["skipped"][0]["model"] == "quadratic"
    assert "warning: no quadratic fit for tail 'rigid'" in ok.stderr


def test_a_single_model_with_too_few_points_is_an_error_naming_the_file(files) -> None:
    single = cli("fit", files["thrust"], "--model", "quadratic")
    refused(single, 2, "thrust.parquet", "too few points for a quadratic fit")


# --- Numeric options out of their range ------------------------------------------------------


OUT_OF_RANGE = [
    (["thrust", "{runs}", "--beam", "{beam}"], "--min-significance", ["-1", "0", "nan", "inf"]),
    (["thrust", "{runs}", "--beam", "{beam}"], "--gear-ratio", ["0", "-64"]),
    (["thrust", "{runs}", "--beam", "{beam}"], "--window", ["0"]),
    (["thrust", "{runs}", "--beam", "{beam}"], "--scale", ["-20", "inf"]),
    (["thrust", "{runs}", "--beam", "{beam}"], "--density-b", ["nan", "0"]),
    (["thrust", "{runs}", "--beam", "{beam}"], "--viscosity-b", ["0"]),
    (["torque", "{runs}"], "--torque-constant", ["0"]),
    (["torque", "{runs}"], "--motor-efficiency", ["1.5", "0"]),
    (["torque", "{runs}"], "--gear-efficiency", ["-0.7"]),
    (["torque", "{runs}"], "--gear-ratio", ["inf"]),
    (["torque", "{runs}"], "--resistance", ["-1"]),
    (["synth", "--output", "{dir}/never_written"], "--seed", ["-1"]),
    (["synth", "--output", "{dir}/never_written"], "--repeats", ["0"]),
    (["synth", "--output", "{dir}/never_written"], "--torque-noise", ["-1e-4", "nan"]),
    (
        ["plot", "trace", "{runs}/beam/mass_00.csv", "--kind", "beam", "-o", "{dir}/t.png"],
        "--mass",
        ["-0.01", "nan"],
    ),
    (["plot", "trace", "{runs}/beam/mass_00.csv", "-o", "{dir}/t.png"], "--window", ["0"]),
    (["characterize", "{runs}"], "--window", ["-3"]),
]


def test_every_numeric_option_refuses_values_out_of_its_range(files) -> None:
    from click.testing import CliRunner

    from flagellum_cli.main import main

    for command, option, values in OUT_OF_RANGE:
        args = [a.format(**files) for a in command]
        for value in values:
            result = CliRunner().invoke(main, ["bench", *args, option, value])
            assert result.exit_code == 2, (args, option, value, result.output)
            assert option in result.stderr and "Traceback" not in result.stderr
    assert not (files["dir"] / "never_written").exists()


@pytest.mark.parametrize(
    "command, option, value",
    [
        (["thrust", "{runs}", "--beam", "{beam}"], "--min-significance", "-1"),
        (["thrust", "{runs}", "--beam", "{beam}"], "--min-significance", "nan"),
        (["torque", "{runs}"], "--motor-efficiency", "1.5"),
        (["synth", "--output", "{dir}/never_written"], "--seed", "-1"),
        (
            ["plot", "trace", "{runs}/beam/mass_00.csv", "--kind", "beam", "-o", "{dir}/t.png"],
            "--mass",
            "-0.01",
        ),
    ],
)
def test_out_of_range_options_in_a_real_process(files, command, option, value) -> None:
    args = [a.format(**files) for a in command]
    refused(cli(*args, option, value), 2, option, value)


def test_the_api_refuses_a_bad_min_significance(files) -> None:
    for value in (-1.0, 0.0, math.nan, math.inf):
        with pytest.raises(flagellum.InvalidParameterError, match="min_significance"):
            bench.thrust_runs(files["runs"], files["beam"], min_significance=value)
    t = np.arange(3000) / 200.0
    with pytest.raises(flagellum.InvalidParameterError, match="min_significance"):
        bench.detect_thrust_segments(t, np.zeros(t.size), min_significance=-1.0)
    with pytest.raises(flagellum.InvalidParameterError, match="seed"):
        bench.SynthConfig(seed=-1)
    record = bench.read_record(files["runs"] / "beam" / "mass_00.csv")
    with pytest.raises(flagellum.InvalidParameterError, match="mass"):
        bench.analyze_beam_record(record, -0.02)
    with pytest.raises(flagellum.InvalidParameterError, match="penalty"):
        bench.detect_plateaus(record.time, record["force"], penalty=0.0)


# --- Wrong files in the other file arguments ---------------------------------------------------


@pytest.mark.parametrize(
    "name, needle",
    [
        ("thrust", "not a beam file"),
        ("a_dir", "is a directory, not a beam file"),
        ("empty", "not a beam file"),
    ],
)
def test_thrust_refuses_a_file_that_is_not_a_beam_file(files, name, needle) -> None:
    refused(cli("thrust", files["runs"], "--beam", files[name]), 2, files[name].name, needle)


def test_a_results_table_is_not_a_run_directory(files) -> None:
    refused(
        cli("thrust", files["shard"], "--beam", files["beam"]),
        2,
        files["shard"].name,
        "not a manifest",
        "sweep dataset shard",
    )
    refused(cli("characterize", files["thrust"]), 2, "thrust.parquet", "not a manifest")


def test_plot_trace_refuses_a_table_that_is_not_a_record(files) -> None:
    refused(
        cli("plot", "trace", files["shard"], "--output", files["dir"] / "t.png"),
        2,
        files["shard"].name,
        "missing column(s)",
        "not a bench record",
    )


def test_plot_beam_refuses_a_beam_file_without_points(files) -> None:
    refused(
        cli("plot", "beam", files["no_points"], "--output", files["dir"] / "b.png"),
        2,
        "no_points.json",
        "no plateau points",
    )


# --- Outputs -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    "command",
    [
        ["thrust", "{runs}", "--beam", "{beam}"],
        ["fit", "{thrust}"],
    ],
)
def test_a_table_output_needs_a_table_suffix(files, command) -> None:
    args = [str(a).format(**files) for a in command]
    out = files["dir"] / "table.json"
    refused(cli(*args, "--output", out), 2, "--output", "table.json", ".parquet")
    assert not out.exists()
    refused(cli(*args, "--output", files["a_dir"]), 2, "--output", "is a directory")


def test_a_figure_output_needs_a_format_matplotlib_writes(files) -> None:
    out = files["dir"] / "figure.xyz"
    refused(cli("plot", "omega", files["thrust"], "--output", out), 2, "--output", "figure.xyz")
    refused(
        cli("plot", "beam", files["beam"], "--output", files["a_dir"]),
        2,
        "--output",
        "is a directory",
    )


def test_an_output_under_a_file_is_refused(files) -> None:
    refused(
        cli("characterize", files["runs"], "--output", files["a_file"] / "beam.json"),
        2,
        "a_file is a file, not a directory",
    )


def test_a_failing_write_exits_1_naming_the_file(files) -> None:
    refused(cli("characterize", files["runs"], "--output", "/dev/full"), 1, "/dev/full")


def test_synth_does_not_overwrite_a_directory_it_did_not_write(files) -> None:
    foreign = files["dir"] / "real_runs"
    foreign.mkdir()
    (foreign / "manifest.csv").write_text("file,kind\nmy_record.csv,thrust\n")
    refused(cli("synth", "--output", foreign), 2, "real_runs", "truth.json")
    assert (foreign / "manifest.csv").read_text() == "file,kind\nmy_record.csv,thrust\n"
    refused(cli("synth", "--output", files["a_file"]), 2, "--output", "a_file")


def test_synth_may_write_again_into_a_directory_it_wrote(files) -> None:
    earlier = files["dir"] / "synth_twice"
    bench.synthesize(earlier, CONFIG, kinds=("beam",))
    again = cli("synth", "--output", earlier, "--repeats", "1", "--json")
    assert again.returncode == 0, again.stderr
    assert json.loads((earlier / "truth.json").read_text())["format"] == "flagellum.bench.synth/1"


# --- Missing optional packages -----------------------------------------------------------------


@pytest.mark.parametrize(
    "hide, command",
    [
        ("scipy", ["fit", "{thrust}"]),
        ("scipy", ["synth", "--output", "{dir}/synth_without_scipy"]),
        ("scipy", ["characterize", "{runs}"]),
        ("ruptures", ["characterize", "{runs}"]),
    ],
)
def test_a_missing_bench_package_says_how_to_install_it(files, hide, command) -> None:
    args = [str(a).format(**files) for a in command]
    proc = cli(*args, hide=hide)
    refused(proc, 1, hide, "pip install 'flagellum[bench]'")
    assert "internal error" not in proc.stderr


def test_the_python_api_names_the_bench_extra_when_scipy_is_missing() -> None:
    code = (
        "import sys; sys.modules['scipy'] = None\n"
        "from flagellum import bench\n"
        "try:\n"
        "    bench.fit_curve([1.0, 2.0, 3.0], [1.0, 2.0, 3.5])\n"
        "except bench.MissingDependencyError as err:\n"
        "    print(isinstance(err, ImportError), err)\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    assert proc.stdout.startswith("True ") and "pip install 'flagellum[bench]'" in proc.stdout


def test_nothing_outside_bench_imports_scipy_or_ruptures() -> None:
    code = (
        "import sys; sys.modules['scipy'] = None; sys.modules['ruptures'] = None\n"
        "import flagellum, flagellum.bench, flagellum_cli.main\n"
        "print('ok')\n"
    )
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0 and proc.stdout.strip() == "ok", proc.stderr


def test_a_bench_results_table_round_trips_through_the_checks(files) -> None:
    table = pq.read_table(files["thrust"])
    fits = bench.fit_by_tail(table, "propulsive_force", ("linear",))
    assert [f.tail for f in fits.fits] == ["rigid"]
    shard = pa.table({"omega": [1.0, 2.0], "propulsive_force": [1.0, 2.0]})
    with pytest.raises(bench.BenchDataError, match=r"my_table: is a table with 2 row\(s\)"):
        bench.fit_by_tail(shard, source="my_table")


def test_a_beam_trace_without_a_mass_shows_no_made_up_mass(files) -> None:
    pytest.importorskip("matplotlib")
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from flagellum.bench import plots

    record = bench.read_record(files["runs"] / "beam" / "mass_00.csv")
    analysis = bench.analyze_beam_record(record, math.nan)
    assert analysis.plateaus and all(math.isnan(p.net_force) for p in analysis.points if p.loaded)
    ax = plots.plot_beam_trace(record, analysis)
    assert ax.get_title().startswith("unknown mass")
    plt.close(ax.figure)
