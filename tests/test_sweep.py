"""Design grids to Parquet: expansion, schema, resume, threads, Dask, failures."""

from __future__ import annotations

import json
import math
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from click.testing import CliRunner

import flagellum
from flagellum_cli.main import main

RFT_GRID = """
base = "thesis-rigid"
mode = "rft"
dof = 2
chunk_size = 4
[axes]
"drive.omega" = { start = 1.0, stop = 10.0, num = 5 }
"tail.amplitude" = [0.4e-3, 0.5e-3]
[[zip]]
"fluid.viscosity" = [1e-3, 4e-3]
"fluid.density" = [1000.0, 1000.0]
"""

STEADY_GRID = """
base = "thesis-flex"
mode = "steady"
dof = 0
chunk_size = 3
[axes]
"tail.taper" = { start = -0.3, stop = 0.3, num = 3 }
"drive.omega" = [3.0, 6.0, 9.0, 12.0]
"""


# 24 transient runs, one per shard: slow enough to interrupt a sweep of it part-way (a loose
# steady tolerance, so that every run settles within its revolutions: status ok, exit 0)
SLOW_GRID = (
    STEADY_GRID.replace(
        '"drive.omega" = [3.0, 6.0, 9.0, 12.0]',
        '"drive.omega" = [3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 9.0, 10.0]',
    )
    .replace("chunk_size = 3", 'chunk_size = 1\n[overrides]\n"solver.steady_tolerance" = 5e-2')
    .replace('mode = "steady"', 'mode = "simulate"')
)


def _without_timing(table):
    return table.drop_columns(["wall_time"]).to_pylist()


def test_grid_expansion_products_and_zips() -> None:
    g = flagellum.Grid.from_toml_text(RFT_GRID)
    assert len(g) == 5 * 2 * 2
    pts = list(g.points())
    assert len(pts) == 20
    assert pts[0] == {
        "drive.omega": 1.0,
        "tail.amplitude": 0.4e-3,
        "fluid.viscosity": 1e-3,
        "fluid.density": 1000.0,
    }
    # zipped axes vary together, last factor fastest
    assert pts[1]["fluid.viscosity"] == 4e-3 and pts[1]["drive.omega"] == 1.0
    assert all(g.point(i) == p for i, p in enumerate(pts))
    assert pts[-1]["drive.omega"] == pytest.approx(10.0)


def test_log_axis_and_derived_slenderness() -> None:
    g = flagellum.Grid.from_toml_text(
        'base = "thesis-rigid"\nmode = "rft"\n[axes]\n"fluid.viscosity" = { start = 1e-3, stop = 1e-1, num = 3, scale = "log" }\n'
        '"tail.slenderness" = [10.0, 20.0]\n'
    )
    vis = sorted({p["fluid.viscosity"] for p in g.points()})
    assert vis == pytest.approx([1e-3, 1e-2, 1e-1])
    m = g.model_for({"fluid.viscosity": 1e-3, "tail.slenderness": 10.0})
    link = math.sqrt(5e-3**2 + 4 * math.pi**2 * 0.5e-3**2) / 8
    assert m["tail"]["filament_radius"] == pytest.approx(link / 10.0)


BAD_GRIDS = [
    ('mode = "rft"\n', "base"),
    ('base = "nope"\n', "nope"),
    ('base = "thesis-flex"\nmode = "fast"\n', "mode"),
    ('base = "thesis-flex"\ndof = 3\n', "dof"),
    ('base = "thesis-flex"\ndof = "two"\n', "dof"),
    ('base = "thesis-flex"\ncolour = 1\n', "colour"),
    ('base = "thesis-flex"\n[axes]\n"drive.omega" = []\n', "drive.omega"),
    ('base = "thesis-flex"\n[axes]\n"drive.omega" = { start = 1, stop = 2 }\n', "num"),
    ('base = "thesis-flex"\n[axes]\n"drive.omega" = { start = 1, stop = 2, num = 0 }\n', "num"),
    ('base = "thesis-flex"\n[axes]\n"drive.omega" = { start = "a", stop = 2, num = 3 }\n', "start"),
    (
        'base = "thesis-flex"\n[axes]\n"drive.omega" = { start = 1, stop = 2, num = 3, scale = "cubic" }\n',
        "scale",
    ),
    (
        'base = "thesis-flex"\n[axes]\n"drive.omega" = { start = -1, stop = 2, num = 3, scale = "log" }\n',
        "log",
    ),
    ('base = "thesis-flex"\n[axes]\n"drive.omegaa" = [1.0]\n', "drive.omegaa"),
    ('base = "thesis-flex"\n[axes]\n"drive.omega" = ["fast"]\n', "a number"),
    ('base = "thesis-flex"\n[axes]\n"drag.law" = [3]\n', "a string"),
    ('base = "thesis-flex"\n[axes]\n"drive.omega" = [[1.0]]\n', "scalar"),
    (
        'base = "thesis-flex"\n[axes]\n"drive.omega" = [1.0]\n[[zip]]\n"drive.omega" = [1.0]\n',
        "twice",
    ),
    (
        'base = "thesis-flex"\n[[zip]]\n"fluid.viscosity" = [1e-3, 2e-3]\n"fluid.density" = [1000.0]\n',
        "lengths",
    ),
    ('base = "thesis-flex"\nchunk_size = 0\n', "chunk_size"),
    ('base = "thesis-flex"\n[axes\n', "TOML"),
    ('base = "thesis-flex"\nmode = "lighthill"\ndof = 0\n', "fixed-body"),
    ('base = "thesis-flex"\n[overrides]\n"nothing.here" = 1\n', "nothing.here"),
]


@pytest.mark.parametrize("text, needle", BAD_GRIDS, ids=[n for _, n in BAD_GRIDS])
def test_bad_grid_files_get_clear_errors(text: str, needle: str, tmp_path: Path) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match=needle):
        flagellum.Grid.from_toml_text(text)
    path = tmp_path / "grid.toml"
    path.write_text(text)
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(tmp_path / "out")])
    assert res.exit_code == 2, res.output
    assert needle in res.stderr and "Traceback" not in res.stderr


def test_missing_grid_file(tmp_path: Path) -> None:
    res = CliRunner().invoke(
        main, ["sweep", str(tmp_path / "none.toml"), "-o", str(tmp_path / "o")]
    )
    assert res.exit_code == 2 and "grid" in res.stderr


def test_schema_units_and_metadata(tmp_path: Path) -> None:
    g = flagellum.Grid.from_toml_text(RFT_GRID)
    r = flagellum.sweep(g, tmp_path / "out", threads=1)
    assert r.rows == 20 and r.failed == 0 and r.chunks == 5
    t = flagellum.read(tmp_path / "out")
    assert t.num_rows == 20 and t.column("point").to_pylist() == list(range(20))
    assert t.schema.field("propulsive_force").metadata[b"unit"] == b"N"
    assert t.schema.field("drive_omega").metadata[b"unit"] == b"rad/s"
    from flagellum.sweep import metadata

    meta = metadata(tmp_path / "out")
    assert meta == json.loads(t.schema.metadata[b"flagellum"])
    assert meta["kind"] == "sweep" and meta["mode"] == "rft" and "thesis-rigid" in meta["grid"]
    assert meta["base_model"]["tail"]["n_links"] == 8 and "flagellum" in meta["versions"]
    manifest = json.loads((tmp_path / "out" / "_manifest.json").read_text())
    assert manifest["complete"] and manifest["rows"] == 20
    # the values are the analytic model's
    row = t.slice(0, 1).to_pylist()[0]
    ref = flagellum.rft(
        row["drive_omega"],
        dof=2,
        helix=flagellum.Helix(5e-3, row["tail_amplitude"], 0.06e-3),
        fluid=flagellum.Fluid(row["fluid_viscosity"], 1000.0),
        coefficients="cox",
    )
    assert row["swimming_speed"] == pytest.approx(ref.swimming_speed[0], rel=1e-12)
    # readable without flagellum
    import pandas as pd

    df = pd.read_parquet(tmp_path / "out")
    assert len(df) == 20


def test_existing_output_needs_resume_or_overwrite(tmp_path: Path) -> None:
    g = flagellum.Grid.from_toml_text(RFT_GRID)
    flagellum.sweep(g, tmp_path / "out")
    with pytest.raises(flagellum.InvalidParameterError, match="resume"):
        flagellum.sweep(g, tmp_path / "out")
    other = flagellum.Grid.from_toml_text(RFT_GRID.replace("num = 5", "num = 6"))
    with pytest.raises(flagellum.InvalidParameterError, match="another grid"):
        flagellum.sweep(other, tmp_path / "out", resume=True)
    assert flagellum.sweep(other, tmp_path / "out", overwrite=True).rows == 24


def test_thread_count_does_not_change_the_data(tmp_path: Path) -> None:
    g = flagellum.Grid.from_toml_text(STEADY_GRID)
    flagellum.sweep(g, tmp_path / "one", threads=1)
    flagellum.sweep(g, tmp_path / "two", threads=2)
    a, b = flagellum.read(tmp_path / "one"), flagellum.read(tmp_path / "two")
    assert _without_timing(a) == _without_timing(b)
    assert set(a.column("status").to_pylist()) == {"ok"}


def test_a_failing_point_is_a_row(tmp_path: Path) -> None:
    text = RFT_GRID.replace('"fluid.viscosity" = [1e-3, 4e-3]', '"fluid.viscosity" = [1e-3, -4e-3]')
    g = flagellum.Grid.from_toml_text(text)
    r = flagellum.sweep(g, tmp_path / "out")
    t = flagellum.read(tmp_path / "out")
    assert t.num_rows == 20 and r.failed == 10
    bad = [row for row in t.to_pylist() if row["status"] != "ok"]
    assert all(
        row["status"] == "invalid"
        and "viscosity" in row["message"]
        and row["swimming_speed"] is None
        for row in bad
    )
    path = tmp_path / "g.toml"
    path.write_text(text)
    res = CliRunner().invoke(main, ["sweep", str(path), "-o", str(tmp_path / "cli"), "--json"])
    assert res.exit_code == 3
    assert json.loads(res.stdout)["failed"] == 10


def test_resume_after_sigkill_equals_an_uninterrupted_run(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text(SLOW_GRID)
    out = tmp_path / "killed"
    exe = [sys.executable, "-c", "from flagellum_cli.main import main; main()"]
    proc = subprocess.Popen(
        exe + ["sweep", str(grid), "-o", str(out), "--threads", "1"],
        stdout=subprocess.DEVNULL,
        stderr=subprocess.DEVNULL,
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list(out.glob("part-*.parquet"))) < 3:
        time.sleep(0.02)
    os.kill(proc.pid, signal.SIGKILL)
    proc.wait()
    done = len(list(out.glob("part-*.parquet")))
    assert 3 <= done < 24, f"{done} shards before the kill"
    assert not (out / "_manifest.json").exists()
    res = subprocess.run(
        exe + ["sweep", str(grid), "-o", str(out), "--resume", "--json"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["computed_chunks"] == 24 - done
    full = tmp_path / "full"
    subprocess.run(exe + ["sweep", str(grid), "-o", str(full)], check=True, capture_output=True)
    assert _without_timing(flagellum.read(out)) == _without_timing(flagellum.read(full))


def test_dask_local_cluster_gives_the_same_dataset(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    g = flagellum.Grid.from_toml_text(STEADY_GRID)
    flagellum.sweep(g, tmp_path / "local", threads=1)
    flagellum.sweep(g, tmp_path / "dask", executor="dask", n_workers=2, threads=1)
    assert _without_timing(flagellum.read(tmp_path / "local")) == _without_timing(
        flagellum.read(tmp_path / "dask")
    )


def test_default_grid_dry_run_and_shipped_example() -> None:
    res = CliRunner().invoke(main, ["sweep", "--dry-run", "--json"])
    assert res.exit_code == 0
    d = json.loads(res.stdout)
    assert d["points"] == len(flagellum.Grid.default()) and d["mode"] == "steady"
    example = Path(__file__).parents[1] / "examples" / "thesis-taper.toml"
    assert flagellum.Grid.from_toml(example).describe() == flagellum.Grid.default().describe()


def test_ctrl_c_stops_cleanly_with_exit_130_and_resume_finishes(tmp_path: Path) -> None:
    grid = tmp_path / "grid.toml"
    grid.write_text(SLOW_GRID)
    out = tmp_path / "interrupted"
    exe = [sys.executable, "-c", "from flagellum_cli.main import main; main()"]
    proc = subprocess.Popen(
        exe + ["sweep", str(grid), "-o", str(out), "--threads", "1"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    deadline = time.time() + 60
    while time.time() < deadline and len(list(out.glob("part-*.parquet"))) < 2:
        time.sleep(0.02)
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130, err
    assert "--resume" in err and "Traceback" not in err
    done = len(list(out.glob("part-*.parquet")))
    assert 2 <= done < 24
    res = subprocess.run(
        exe + ["sweep", str(grid), "-o", str(out), "--resume", "--json"],
        capture_output=True,
        text=True,
    )
    assert res.returncode == 0, res.stderr
    assert flagellum.read(out).num_rows == 24


def test_the_main_job_answers_every_point_of_the_default_grid(tmp_path: Path) -> None:
    """`flagellum sweep -o results/` (the README's first command): every one of the 462 designs
    is answered (tapered 16-link tails that settle only after 17 revolutions included: the
    transient fallback goes on past its first 12), so it exits 0."""
    res = subprocess.run(
        [sys.executable, "-m", "flagellum_cli.main", "sweep", "-o", str(tmp_path / "results")],
        capture_output=True,
        text=True,
        timeout=600,
    )
    assert res.returncode == 0, res.stderr + res.stdout
    table = flagellum.read(tmp_path / "results")
    statuses = set(table.column("status").to_pylist())
    assert table.num_rows == len(flagellum.Grid.default()) == 462
    assert statuses == {"ok"}, statuses
