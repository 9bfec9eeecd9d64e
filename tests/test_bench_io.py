"""Bench inputs: every bad input is a clear error naming the file; batches keep going."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

from flagellum import bench
from flagellum_cli.main import main

CONFIG = bench.SynthConfig(
    masses=(0.024, 0.034, 0.043),
    beam_cycles=3,
    tails={"rigid": bench.THESIS_TAILS["rigid"]},
    omegas=(6.2832, 12.566, 18.85),
    repeats=2,
)


@pytest.fixture(scope="module")
def runs(tmp_path_factory) -> Path:
    out = tmp_path_factory.mktemp("bench") / "runs"
    bench.synthesize(out, CONFIG)
    return out


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def test_missing_columns(tmp_path) -> None:
    path = tmp_path / "r.csv"
    path.write_text("time,voltage\n0,1\n1,2\n")
    with pytest.raises(bench.BenchDataError, match=r"r\.csv: missing column\(s\) \['force'\]"):
        bench.read_record(path, ("time", "force"))


def test_non_monotonic_time(tmp_path) -> None:
    t = np.arange(100) / 100.0
    t[40] = t[38]
    path = tmp_path / "bad_time.csv"
    path.write_text("time,force\n" + "\n".join(f"{a},{1.0}" for a in t))
    with pytest.raises(
        bench.BenchDataError, match=r"bad_time\.csv: time is not strictly increasing: row 40"
    ):
        bench.read_record(path)


def test_too_few_plateaus(tmp_path) -> None:
    pts = [bench.BeamPoint("x.csv", 0.0, False, 0.0, 35.0, 0.0, 0, 1)]
    with pytest.raises(bench.BenchDataError, match="too few plateaus for a fit"):
        bench.fit_beam_line(pts, source="RUNS/manifest.csv")
    t = np.arange(2000) / 200.0
    record = bench.check_record(
        "flat_mass.csv",
        t,
        {"force": 35 + np.random.default_rng(0).normal(0, 0.02, t.size)},
        ("time", "force"),
    )
    with pytest.raises(bench.BenchDataError, match="flat_mass.csv: no loaded/unloaded plateaus"):
        bench.analyze_beam_record(record, 0.03)


def test_beam_from_another_bench(runs, tmp_path) -> None:
    beam = bench.characterize_beam(runs)
    other = tmp_path / "other_beam.json"
    beam.save(tmp_path / "b.json")
    data = json.loads((tmp_path / "b.json").read_text())
    data["bench"] = "bench-in-another-lab"
    other.write_text(json.dumps(data))
    with pytest.raises(
        bench.BenchDataError, match=r"other_beam\.json: .*no usable|other_beam\.json"
    ) as err:
        bench.thrust_runs(runs, other)
    assert "bench-in-another-lab" in str(err.value)
    # A line calibrated on a different load-cell range is caught even without bench names.
    data["bench"] = ""
    data["load_cell_range"] = [2.0, 3.0]
    other.write_text(json.dumps(data))
    with pytest.raises(bench.BenchDataError, match="another bench or set-up"):
        bench.thrust_runs(runs, other)
    (tmp_path / "junk.json").write_text(json.dumps({"format": "something else"}))
    with pytest.raises(bench.BenchDataError, match=r"junk\.json: not a beam file"):
        bench.load_beam(tmp_path / "junk.json")


def test_missing_manifest(tmp_path) -> None:
    code, _, err = run("bench", "thrust", str(tmp_path), "--beam", "x.json")
    assert code == 2
    assert "no manifest" in err or "beam file not found" in err


def test_cli_end_to_end(runs, tmp_path) -> None:
    beam_file = tmp_path / "beam.json"
    code, out, _ = run("bench", "characterize", str(runs), "--output", str(beam_file), "--json")
    assert code == 0
    beam = json.loads(out)
    assert beam["slope"] == pytest.approx(CONFIG.beam_slope, rel=1e-3)
    assert beam["slope_interval"][0] < beam["slope"] < beam["slope_interval"][1]
    assert beam_file.is_file() and beam["failures"] == []

    code, out, _ = run(
        "bench",
        "thrust",
        str(runs),
        "--beam",
        str(beam_file),
        "--output",
        str(tmp_path / "thrust.parquet"),
        "--json",
    )
    assert code == 0
    data = json.loads(out)
    assert data["n_runs"] == 6 and data["force_ratio"] == pytest.approx(102172.57, rel=1e-6)
    truth = {r["file"]: r for r in json.loads((runs / "truth.json").read_text())["runs"]}
    hits = [
        abs(
            r["propulsive_force"]
            - truth[str(Path(r["file"]).relative_to(runs))]["propulsive_force"]
        )
        <= r["propulsive_force_expanded_uncertainty"]
        for r in data["runs"]
    ]
    assert sum(hits) >= 5

    code, out, err = run(
        "bench", "torque", str(runs), "--output", str(tmp_path / "torque.parquet"), "--json"
    )
    assert code == 0
    data = json.loads(out)
    assert data["n_tail_runs"] == 6 and data["n_within_noise"] >= 4
    assert "within the noise" in err

    code, out, _ = run(
        "bench", "fit", str(tmp_path / "thrust.parquet"), "--compare", "rft", "--json"
    )
    assert code == 0
    fits = json.loads(out)
    assert {f["model"] for f in fits["fits"]} == {"linear", "linear0", "quadratic"}
    assert len(fits["comparison"]) == 3

    for args in (
        ["omega", str(tmp_path / "thrust.parquet"), "--compare", "rft"],
        ["beam", str(beam_file)],
        ["trace", str(runs / "thrust" / "rigid_w1_r0.csv")],
        ["trace", str(runs / "beam" / "mass_00.csv"), "--kind", "beam", "--mass", "0.024"],
    ):
        png = tmp_path / f"{args[0]}_{len(args)}.png"
        code, _, err = run("bench", "plot", *args, "--output", str(png))
        assert code == 0, err
        assert png.stat().st_size > 10_000


def test_batch_with_one_bad_file_processes_the_rest(runs, tmp_path) -> None:
    import shutil

    copy = tmp_path / "runs"
    shutil.copytree(runs, copy)
    (copy / "thrust" / "rigid_w0_r1.csv").write_text("time,volts\n0,1\n")
    t = np.arange(3000) / 200.0
    flat = 42.0 + np.random.default_rng(0).normal(0, 0.02, t.size)
    (copy / "thrust" / "flat.csv").write_text(
        "time,force\n" + "\n".join(f"{a},{b}" for a, b in zip(t, flat))
    )
    with (copy / "manifest.csv").open("a") as fh:
        fh.write("thrust/flat.csv,thrust,rigid,synthetic-20x,,3000.0,3000.0\n")
    beam_file = tmp_path / "beam.json"
    assert run("bench", "characterize", str(copy), "-o", str(beam_file))[0] == 0
    out_file = tmp_path / "thrust.parquet"
    code, out, err = run(
        "bench", "thrust", str(copy), "--beam", str(beam_file), "-o", str(out_file), "--json"
    )
    assert code == 3
    data = json.loads(out)
    assert data["n_runs"] == 5
    bad = {Path(f["file"]).name: f["problem"] for f in data["failures"]}
    assert "missing column" in bad["rigid_w0_r1.csv"]
    assert "no detectable motor-on segment" in bad["flat.csv"]
    assert "rigid_w0_r1.csv" in err and "flat.csv" in err
    import pyarrow.parquet as pq

    assert pq.read_table(out_file).num_rows == 5
