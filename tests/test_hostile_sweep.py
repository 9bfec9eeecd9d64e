"""Sweeps that lose nothing: foreign files, damaged shards, concurrent runs, Dask misconfiguration,
hostile grid files, and status counting."""

from __future__ import annotations

import json
import os
import socket
import subprocess
import sys
import time
from pathlib import Path

import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import flagellum
from flagellum.grid import MAX_AXIS_VALUES, MAX_CHUNK_SIZE, MAX_THREADS
from flagellum.sweep import ANSWER_STATUSES, LOCK_FILE, metadata

# 20 analytic points in 5 shards: a dataset in a few milliseconds
GRID = """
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
OTHER_GRID = GRID.replace("num = 5", "num = 6")

CLI = [sys.executable, "-c", "from flagellum_cli.main import main; main()"]


def cli(*args: object, timeout: float = 60) -> subprocess.CompletedProcess[str]:
    return subprocess.run([*CLI, *map(str, args)], capture_output=True, text=True, timeout=timeout)


def assert_refused(res: subprocess.CompletedProcess[str], code: int, *needles: str) -> None:
    assert res.returncode == code, res.stderr
    assert "Traceback" not in res.stderr
    for needle in needles:
        assert needle in res.stderr, (needle, res.stderr)


def grid_file(tmp_path: Path, text: str = GRID, name: str = "grid.toml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def dataset(tmp_path: Path, name: str = "out", text: str = GRID) -> Path:
    out = tmp_path / name
    flagellum.sweep(flagellum.Grid.from_toml_text(text), out, threads=1)
    return out


def rows(out: Path) -> list[dict[str, object]]:
    return flagellum.read(out).drop_columns(["wall_time"]).to_pylist()


def listing(out: Path) -> dict[str, bytes | None]:
    return {
        str(p.relative_to(out)): (p.read_bytes() if p.is_file() else None)
        for p in sorted(out.rglob("*"))
    }


def dead_pid() -> int:
    proc = subprocess.Popen([sys.executable, "-c", "pass"])
    proc.wait()
    return proc.pid


# --- overwrite deletes only what a sweep wrote --------------------------------------------------
def test_overwrite_refuses_foreign_files_and_deletes_nothing(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "part-mine.txt").write_text("my notes")
    (out / ".secret.tmp").write_text("mine too")
    (out / "part-dir").mkdir()
    (out / "part-dir" / "inside.txt").write_text("keep")
    before = listing(out)
    res = cli("sweep", grid_file(tmp_path), "-o", out, "--overwrite")
    assert_refused(res, 2, "part-mine.txt", ".secret.tmp", "part-dir/", "overwrite")
    assert listing(out) == before


def test_overwrite_refuses_a_parquet_file_it_did_not_write(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    pq.write_table(
        pa.table({"x": [1, 2]}), out / "part-00042.parquet"
    )  # a shard's name, not a shard
    with pytest.raises(flagellum.InvalidParameterError, match="part-00042.parquet"):
        flagellum.sweep(flagellum.Grid.from_toml_text(OTHER_GRID), out, overwrite=True)
    assert (out / "part-00042.parquet").exists() and (out / "part-00000.parquet").exists()


def test_overwrite_replaces_an_interrupted_dataset_of_another_grid(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()  # killed before the end: _grid.json records the grid
    r = flagellum.sweep(flagellum.Grid.from_toml_text(OTHER_GRID), out, overwrite=True)
    assert r.rows == 24 and r.failed == 0
    assert sorted(p.name for p in out.iterdir()) == ["_grid.json", "_manifest.json"] + [
        f"part-{c:05d}.parquet" for c in range(6)
    ]


def test_overwrite_without_any_record_of_the_grid_deletes_nothing(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()
    (out / "_grid.json").unlink()  # nothing says which grid the shards are of
    before = listing(out)
    with pytest.raises(flagellum.InvalidParameterError, match="part-00000.parquet"):
        flagellum.sweep(flagellum.Grid.from_toml_text(OTHER_GRID), out, overwrite=True)
    assert listing(out) == before
    # shards of the grid being run are its own
    assert flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, overwrite=True).rows == 20


def test_resume_and_overwrite_together_are_refused(tmp_path: Path) -> None:
    res = cli("sweep", grid_file(tmp_path), "-o", tmp_path / "out", "--resume", "--overwrite")
    assert_refused(res, 2, "resume", "overwrite")


def test_output_that_is_a_file_is_refused(tmp_path: Path) -> None:
    path = tmp_path / "results"
    path.write_text("not a directory")
    with pytest.raises(flagellum.InvalidParameterError, match="not a directory"):
        flagellum.sweep(flagellum.Grid.from_toml_text(GRID), path)
    assert path.read_text() == "not a directory"


# --- resume verifies what it keeps --------------------------------------------------------------
def test_resume_leaves_hidden_files_of_others_alone(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()
    (out / ".secret.tmp").write_text("mine")
    (out / ".part-00001.parquet.tmp").write_text("not this sweep's")
    (out / "_notes.txt").write_text("notes")
    r = flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, resume=True)
    assert r.computed_chunks == 0 and r.rejected == []
    assert (out / ".secret.tmp").read_text() == "mine"
    assert (out / ".part-00001.parquet.tmp").read_text() == "not this sweep's"
    assert (out / "_notes.txt").read_text() == "notes"


def test_resume_refuses_files_that_readers_would_mix_in(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "part-mine.txt").write_text("my notes")
    (out / "part-dir").mkdir()
    res = cli("sweep", grid_file(tmp_path), "-o", out, "--resume")
    assert_refused(res, 2, "part-mine.txt", "part-dir/")
    assert (out / "part-mine.txt").read_text() == "my notes"


def _damage(out: Path, how: str, tmp_path: Path) -> None:
    shard = out / "part-00001.parquet"
    if how == "empty":
        shard.write_bytes(b"")
    elif how == "truncated":
        shard.write_bytes(shard.read_bytes()[:200])
    elif how == "random":
        shard.write_bytes(os.urandom(3000))
    elif how == "other_grid":
        other = dataset(tmp_path, "other", OTHER_GRID)
        shard.write_bytes((other / "part-00001.parquet").read_bytes())
    elif how == "short":
        table = pq.read_table(shard)
        pq.write_table(table.slice(0, 2), shard)
    elif how == "wrong_points":
        pq.write_table(pq.read_table(out / "part-00002.parquet"), shard)


DAMAGE = ["empty", "truncated", "random", "other_grid", "short", "wrong_points"]


@pytest.mark.parametrize("how", DAMAGE)
def test_resume_recomputes_a_damaged_shard_and_keeps_it_aside(how: str, tmp_path: Path) -> None:
    full = dataset(tmp_path, "full")
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()
    _damage(out, how, tmp_path)
    damaged = (out / "part-00001.parquet").read_bytes()
    with pytest.warns(UserWarning, match="part-00001.parquet .*recomputed"):
        r = flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, resume=True)
    assert r.computed_chunks == 1
    assert [m["file"] for m in r.rejected] == ["part-00001.parquet"]
    assert (out / "_rejected" / "part-00001.parquet").read_bytes() == damaged  # nothing lost
    assert rows(out) == rows(full)


def test_resume_of_damaged_shards_from_the_cli_says_so(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "part-00001.parquet").write_bytes(b"")
    (out / "part-00003.parquet").write_bytes(os.urandom(100))
    res = cli("sweep", grid_file(tmp_path), "-o", out, "--resume", "--json")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr
    assert (
        "warning:" in res.stderr
        and "part-00001.parquet" in res.stderr
        and "part-00003.parquet" in res.stderr
    )
    data = json.loads(res.stdout)
    assert data["computed_chunks"] == 2 and len(data["rejected"]) == 2
    assert flagellum.read(out).num_rows == 20


def test_a_second_rejection_of_the_same_shard_keeps_the_first(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    g = flagellum.Grid.from_toml_text(GRID)
    for content in (b"first", b"second"):
        (out / "part-00000.parquet").write_bytes(content)
        with pytest.warns(UserWarning, match="part-00000.parquet"):
            flagellum.sweep(g, out, resume=True)
    assert (out / "_rejected" / "part-00000.parquet").read_bytes() == b"first"
    assert (out / "_rejected" / "part-00000.parquet.1").read_bytes() == b"second"


def test_resume_with_a_corrupted_grid_record(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_grid.json").write_text("{")
    res = cli("sweep", grid_file(tmp_path), "-o", out, "--resume", "--json")
    assert res.returncode == 0, res.stderr
    assert "Traceback" not in res.stderr and "_grid.json" in res.stderr
    assert json.loads(res.stdout)["computed_chunks"] == 0
    assert (out / "_rejected" / "_grid.json").read_text() == "{"
    assert json.loads((out / "_grid.json").read_text())["points"] == 20


def test_resume_with_a_deleted_grid_record_checks_the_shards(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_grid.json").unlink()
    (out / "_manifest.json").unlink()
    res = cli("sweep", grid_file(tmp_path), "-o", out, "--resume", "--json")
    assert res.returncode == 0, res.stderr
    assert "fingerprints differ" not in res.stderr
    assert json.loads(res.stdout)["computed_chunks"] == 0
    # but shards of another grid are still not taken for this one's
    other = grid_file(tmp_path, OTHER_GRID, "other.toml")
    (out / "_grid.json").unlink()
    (out / "_manifest.json").unlink()
    res = cli("sweep", other, "-o", out, "--resume", "--json")
    assert res.returncode == 0, res.stderr
    assert json.loads(res.stdout)["computed_chunks"] == 6
    assert flagellum.read(out).num_rows == 24


def test_resume_of_another_grids_dataset_is_refused(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    res = cli("sweep", grid_file(tmp_path, OTHER_GRID), "-o", out, "--resume")
    assert_refused(res, 2, "another grid", str(out))


# --- one sweep per directory ---------------------------------------------------------------------
def write_lock(out: Path, pid: int, host: str | None = None, token: str = "0123456789ab") -> None:
    out.mkdir(exist_ok=True)
    (out / LOCK_FILE).write_text(
        json.dumps(
            {"pid": pid, "host": host or socket.gethostname(), "token": token, "created": "earlier"}
        )
    )


@pytest.mark.parametrize("flag", [[], ["--resume"], ["--overwrite"]])
def test_a_directory_another_sweep_holds_is_refused(flag: list[str], tmp_path: Path) -> None:
    out = dataset(tmp_path)
    write_lock(out, os.getpid())  # this test's process: alive, on this host
    before = listing(out)
    res = cli("sweep", grid_file(tmp_path), "-o", out, *flag)
    assert_refused(res, 2, "another sweep", f"pid {os.getpid()}", LOCK_FILE)
    assert listing(out) == before


def test_a_lock_of_another_host_is_refused_with_advice(tmp_path: Path) -> None:
    out = tmp_path / "out"
    write_lock(out, 12345, host="elsewhere.invalid")
    with pytest.raises(
        flagellum.InvalidParameterError, match="elsewhere.invalid.*delete the lock file"
    ):
        flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out)
    assert (out / LOCK_FILE).exists()


def test_an_unreadable_lock_is_refused(tmp_path: Path) -> None:
    out = tmp_path / "out"
    out.mkdir()
    (out / LOCK_FILE).write_text("")
    with pytest.raises(
        flagellum.InvalidParameterError, match="not a sweep's lock.*delete the lock file"
    ):
        flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, resume=True)
    assert (out / LOCK_FILE).read_text() == ""


def test_a_stale_lock_is_taken_over_and_only_its_temporary_files_go(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()
    write_lock(out, dead_pid(), token="deadbeef0000")
    (out / ".part-00002.parquet.deadbeef0000.tmp").write_bytes(b"half a shard")
    (out / ".part-00002.parquet.tmp").write_bytes(b"someone else's")
    (out / ".part-00002.parquet.feedbeef0000.tmp").write_bytes(b"another live writer's")
    r = flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, resume=True)
    assert r.computed_chunks == 0
    assert not (out / ".part-00002.parquet.deadbeef0000.tmp").exists()
    assert (out / ".part-00002.parquet.tmp").read_bytes() == b"someone else's"
    assert (out / ".part-00002.parquet.feedbeef0000.tmp").exists()
    assert not (out / LOCK_FILE).exists()


RUN_HOLDING = """
import pathlib, sys, time
import flagellum
release = pathlib.Path(sys.argv[2])
def evaluator(mode, models, threads):
    while not release.exists():
        time.sleep(0.01)
    return [{"status": "ok", "message": "", "wall_time": 0.0} for _ in models]
flagellum.sweep(flagellum.Grid.from_toml_text(sys.argv[3]), sys.argv[1], threads=1, evaluator=evaluator)
"""


def test_two_sweeps_into_one_directory_at_once(tmp_path: Path) -> None:
    out, release = tmp_path / "out", tmp_path / "release"
    first = subprocess.Popen(
        [sys.executable, "-c", RUN_HOLDING, str(out), str(release), GRID],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
    )
    try:
        deadline = time.time() + 30
        while time.time() < deadline and not (out / LOCK_FILE).exists():
            time.sleep(0.01)
        assert (out / LOCK_FILE).exists()
        second = cli("sweep", grid_file(tmp_path), "-o", out)
        assert_refused(second, 2, "another sweep", f"pid {first.pid}")
        second = cli("sweep", grid_file(tmp_path), "-o", out, "--resume")
        assert_refused(second, 2, "another sweep")
    finally:
        release.touch()
        _, err = first.communicate(timeout=60)
    assert first.returncode == 0, err
    assert flagellum.read(out).num_rows == 20
    assert not (out / LOCK_FILE).exists()
    assert not list(out.glob(".*.tmp"))


def test_the_lock_and_temporary_files_go_after_an_interrupt(tmp_path: Path) -> None:
    calls = []

    def evaluator(mode, models, threads):
        calls.append(1)
        if len(calls) == 3:
            raise KeyboardInterrupt
        return [{"status": "ok", "message": "", "wall_time": 0.0} for _ in models]

    out = tmp_path / "out"
    with pytest.raises(KeyboardInterrupt):
        flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, evaluator=evaluator)
    assert sorted(p.name for p in out.iterdir()) == [
        "_grid.json",
        "part-00000.parquet",
        "part-00001.parquet",
    ]
    r = flagellum.sweep(flagellum.Grid.from_toml_text(GRID), out, resume=True)
    assert r.computed_chunks == 3


# --- read says what is missing -------------------------------------------------------------------
def test_read_of_an_incomplete_dataset_warns_and_says_how_many(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()
    (out / "part-00004.parquet").unlink()
    (out / "part-00002.parquet").unlink()
    with pytest.warns(UserWarning, match="12 of the grid's 20 points"):
        table = flagellum.read(out)
    meta = metadata(table)
    assert (meta["expected_points"], meta["present_points"], meta["complete"]) == (20, 12, False)


def test_read_of_a_complete_dataset_is_silent_and_says_complete(tmp_path: Path) -> None:
    out = dataset(tmp_path, text=GRID.replace("dof = 2", 'dof = 2\ndescription = "two helices"'))
    meta = metadata(flagellum.read(out))  # filterwarnings = error: no warning
    assert (meta["expected_points"], meta["present_points"], meta["complete"]) == (20, 20, True)
    assert meta["description"] == "two helices"


def test_read_without_the_grid_record_cannot_tell(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "_manifest.json").unlink()
    (out / "_grid.json").unlink()
    with pytest.warns(UserWarning, match="cannot tell"):
        table = flagellum.read(out)
    assert metadata(table)["complete"] is None and metadata(table)["expected_points"] is None


def test_plot_of_an_incomplete_dataset_warns(tmp_path: Path) -> None:
    pytest.importorskip("matplotlib")
    out = dataset(tmp_path)
    (out / "part-00004.parquet").unlink()
    res = cli("plot", out, "-o", tmp_path / "figs")
    assert res.returncode == 0, res.stderr
    assert "warning:" in res.stderr and "16 of the grid's 20 points" in res.stderr
    assert res.stderr.count("16 of the grid's 20 points") == 1, res.stderr  # said once


@pytest.mark.parametrize("how", ["empty", "other_grid"])
def test_read_names_a_shard_it_cannot_use(how: str, tmp_path: Path) -> None:
    out = dataset(tmp_path)
    _damage(out, how, tmp_path)
    with pytest.raises(flagellum.InvalidParameterError, match="part-00001.parquet"):
        flagellum.read(out)


def test_read_skips_a_folder_with_a_shards_name(tmp_path: Path) -> None:
    out = dataset(tmp_path)
    (out / "part-99999.parquet").mkdir()
    assert flagellum.read(out).num_rows == 20


# --- Dask ------------------------------------------------------------------------------------------
def test_dask_scheduler_that_does_not_answer_fails_fast(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    out = tmp_path / "out"
    t0 = time.time()
    res = cli(
        "sweep",
        grid_file(tmp_path),
        "-o",
        out,
        "--executor",
        "dask",
        "--address",
        "tcp://127.0.0.1:1",
        "--connect-timeout",
        "0.5",
    )
    assert time.time() - t0 < 20
    assert_refused(res, 1, "tcp://127.0.0.1:1", "address")
    assert not out.exists()  # nothing written, so a plain rerun works


def test_dask_address_that_is_not_an_address(tmp_path: Path) -> None:
    pytest.importorskip("dask.distributed")
    res = cli(
        "sweep",
        grid_file(tmp_path),
        "-o",
        tmp_path / "out",
        "--executor",
        "dask",
        "--address",
        "nonsense",
    )
    assert_refused(res, 2, "address", "nonsense")


@pytest.mark.parametrize("workers", ["0", "-1", "100000"])
def test_dask_worker_count_out_of_range(workers: str, tmp_path: Path) -> None:
    res = cli(
        "sweep",
        grid_file(tmp_path),
        "-o",
        tmp_path / "out",
        "--executor",
        "dask",
        "--workers",
        workers,
    )
    assert_refused(res, 2, "--workers", workers)


@pytest.mark.parametrize("n", [0, -1, 10**6, 2.0])
def test_dask_worker_count_out_of_range_in_the_api(n: object, tmp_path: Path) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="n_workers"):
        flagellum.sweep(
            flagellum.Grid.from_toml_text(GRID), tmp_path / "out", executor="dask", n_workers=n
        )  # type: ignore[arg-type]
    assert not (tmp_path / "out").exists()


def test_dask_scheduler_file_must_exist(tmp_path: Path) -> None:
    missing = tmp_path / "scheduler.json"
    res = cli(
        "sweep",
        grid_file(tmp_path),
        "-o",
        tmp_path / "out",
        "--executor",
        "dask",
        "--scheduler-file",
        missing,
        timeout=20,
    )
    assert_refused(res, 2, "--scheduler-file", str(missing))
    with pytest.raises(flagellum.InvalidParameterError, match="scheduler_file.*scheduler.json"):
        flagellum.sweep(
            flagellum.Grid.from_toml_text(GRID),
            tmp_path / "out",
            executor="dask",
            scheduler_file=str(missing),
        )
    missing.write_text("not json")
    with pytest.raises(flagellum.InvalidParameterError, match="not a Dask scheduler file"):
        flagellum.sweep(
            flagellum.Grid.from_toml_text(GRID),
            tmp_path / "out",
            executor="dask",
            scheduler_file=str(missing),
        )


@pytest.mark.parametrize("value", ["0", "-1", "nan", "1e9"])
def test_connect_timeout_out_of_range(value: str, tmp_path: Path) -> None:
    res = cli("sweep", grid_file(tmp_path), "-o", tmp_path / "out", "--connect-timeout", value)
    assert_refused(res, 2, "--connect-timeout")


# --- grid files --------------------------------------------------------------------------------
@pytest.mark.parametrize(
    "values, shown", [("[1.0, nan]", "nan"), ("[inf]", "inf"), ("[1.0, -inf]", "-inf")]
)
def test_non_finite_axis_value_names_the_axis_and_the_value(
    values: str, shown: str, tmp_path: Path
) -> None:
    text = f'base = "thesis-rigid"\nmode = "rft"\n[axes]\n"drive.omega" = {values}\n'
    with pytest.raises(flagellum.InvalidParameterError, match=f"axes.drive.omega` = {shown}"):
        flagellum.Grid.from_toml_text(text)
    res = cli("sweep", grid_file(tmp_path, text), "-o", tmp_path / "out")
    assert_refused(res, 2, "axes.drive.omega", shown)
    assert "overrides" not in res.stderr
    zipped = 'base = "thesis-rigid"\nmode = "rft"\n[[zip]]\n"fluid.viscosity" = [1e-3, nan]\n"fluid.density" = [1000.0, 900.0]\n'
    with pytest.raises(flagellum.InvalidParameterError, match=r"zip\[0\].fluid.viscosity` = nan"):
        flagellum.Grid.from_toml_text(zipped)


def test_non_finite_axis_value_in_the_api(tmp_path: Path) -> None:
    import numpy as np

    base = flagellum.Model.preset("thesis-rigid")
    with pytest.raises(flagellum.InvalidParameterError, match="axes.drive.omega` = nan"):
        flagellum.Grid(base, mode="rft", axes={"drive.omega": np.array([1.0, np.nan])})
    g = flagellum.Grid(base, mode="rft", axes={"drive.omega": np.linspace(1.0, 2.0, 3)})
    assert g.axes["drive.omega"] == [1.0, 1.5, 2.0] and type(g.axes["drive.omega"][0]) is float


DOUBLED = [
    ('[axes]\n"drive.omega" = [1.0, 2.0]\n[axes.drive]\nomega = [3.0]\n', "axes.drive.omega"),
    ('[[zip]]\n"drive.omega" = [1.0, 2.0]\ndrive = { omega = [3.0, 4.0] }\n', "zip[0].drive.omega"),
    ('[overrides]\n"drive.omega" = 1.0\n[overrides.drive]\nomega = 2.0\n', "overrides.drive.omega"),
    (
        '[overrides]\n"drive.omega" = 1.0\n[axes]\n"drive.omega" = [2.0, 3.0]\n',
        "overrides.drive.omega",
    ),
]


@pytest.mark.parametrize("body, field", DOUBLED, ids=[d[1] + str(i) for i, d in enumerate(DOUBLED)])
def test_a_field_named_twice_is_refused(body: str, field: str, tmp_path: Path) -> None:
    text = 'base = "thesis-rigid"\nmode = "rft"\n' + body
    with pytest.raises(
        flagellum.InvalidParameterError, match=field.replace("[", r"\[").replace("]", r"\]")
    ):
        flagellum.Grid.from_toml_text(text)
    res = cli("sweep", grid_file(tmp_path, text), "--dry-run")
    assert_refused(res, 2, field)


def test_grid_threads_and_description_are_honoured(tmp_path: Path) -> None:
    text = GRID.replace("dof = 2", 'dof = 2\nthreads = 1\ndescription = "thin and thick helices"')
    g = flagellum.Grid.from_toml_text(text)
    assert g.threads == 1 and g.description == "thin and thick helices"
    assert g.describe()["description"] == "thin and thick helices"
    assert flagellum.sweep(g, tmp_path / "a").threads == 1  # the grid's default
    assert flagellum.sweep(g, tmp_path / "b", threads=2).threads == 2  # the caller's count wins
    # neither changes the data nor the fingerprint: resume with the plain grid works
    assert (
        flagellum.sweep(
            flagellum.Grid.from_toml_text(GRID), tmp_path / "a", resume=True
        ).computed_chunks
        == 0
    )
    res = cli("sweep", grid_file(tmp_path, text), "-o", tmp_path / "c")
    assert res.returncode == 0, res.stderr
    assert "thin and thick helices" in res.stdout
    manifest = json.loads((tmp_path / "c" / "_manifest.json").read_text())
    assert manifest["description"] == "thin and thick helices" and manifest["threads"] == 1
    res = cli("sweep", grid_file(tmp_path, text), "--dry-run", "--json")
    assert json.loads(res.stdout)["description"] == "thin and thick helices"


@pytest.mark.parametrize(
    "line, needle",
    [
        ("threads = 0", "threads"),
        ("threads = 100000", "threads"),
        ('threads = "all"', "threads"),
        ("threads = true", "threads"),
        ("description = 3", "description"),
    ],
)
def test_bad_threads_or_description_in_a_grid(line: str, needle: str, tmp_path: Path) -> None:
    text = GRID.replace("dof = 2", f"dof = 2\n{line}")
    with pytest.raises(flagellum.InvalidParameterError, match=needle):
        flagellum.Grid.from_toml_text(text)
    assert_refused(cli("sweep", grid_file(tmp_path, text), "--dry-run"), 2, needle)


def test_sizes_are_bounded_before_anything_is_allocated(tmp_path: Path) -> None:
    huge = 'base = "thesis-rigid"\nmode = "rft"\n[axes]\n"drive.omega" = { start = 1.0, stop = 2.0, num = 1000000000000 }\n'
    res = cli("sweep", grid_file(tmp_path, huge), "--dry-run", timeout=20)
    assert_refused(res, 2, "axes.drive.omega.num", "1000000000000")
    product = (
        'base = "thesis-rigid"\nmode = "rft"\nchunk_size = 100000\n[axes]\n'
        '"drive.omega" = { start = 1.0, stop = 2.0, num = 100000 }\n'
        '"tail.amplitude" = { start = 1e-4, stop = 4e-4, num = 100000 }\n'
    )
    with pytest.raises(flagellum.InvalidParameterError, match="points"):
        flagellum.Grid.from_toml_text(product)
    base = flagellum.Model.preset("thesis-rigid")
    with pytest.raises(flagellum.InvalidParameterError, match="at most"):
        flagellum.Grid(base, mode="rft", axes={"drive.omega": range(1, MAX_AXIS_VALUES + 2)})
    with pytest.raises(flagellum.InvalidParameterError, match="chunk_size"):
        flagellum.Grid(base, mode="rft", chunk_size=MAX_CHUNK_SIZE + 1)
    many_shards = (
        'base = "thesis-rigid"\nmode = "rft"\nchunk_size = 1\n[axes]\n'
        '"drive.omega" = { start = 1.0, stop = 2.0, num = 500001 }\n"tail.amplitude" = [1e-4, 2e-4]\n'
    )
    with pytest.raises(flagellum.InvalidParameterError, match="chunk_size.*shards"):
        flagellum.Grid.from_toml_text(many_shards)


@pytest.mark.parametrize("threads", ["0", "-2", str(MAX_THREADS + 1), "100000"])
def test_thread_count_out_of_range_cli(threads: str, tmp_path: Path) -> None:
    res = cli("sweep", grid_file(tmp_path), "-o", tmp_path / "out", "--threads", threads)
    assert_refused(res, 2, "--threads", threads)
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("threads", [0, -1, MAX_THREADS + 1, 2.5, True])
def test_thread_count_out_of_range_api(threads: object, tmp_path: Path) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="threads.*all cores"):
        flagellum.sweep(flagellum.Grid.from_toml_text(GRID), tmp_path / "out", threads=threads)  # type: ignore[arg-type]


# --- statuses ------------------------------------------------------------------------------------
def test_answer_statuses_are_ok_periodic_and_unstable() -> None:
    assert ANSWER_STATUSES == ("ok", "periodic", "unstable")


def test_not_steady_is_counted_as_failed_and_keeps_its_outputs(tmp_path: Path) -> None:
    cycle = ["ok", "unstable", "not_steady", "not_converged", "ok"]
    seen: list[int] = []

    def evaluator(mode, models, threads):
        out = []
        for _ in models:
            out.append(
                {
                    "status": cycle[len(seen) % len(cycle)],
                    "message": "",
                    "wall_time": 0.0,
                    "propulsive_force": 1.0,
                    "motor_torque": 2.0,
                }
            )
            seen.append(1)
        return out

    g = flagellum.Grid.from_toml_text(GRID)
    r = flagellum.sweep(g, tmp_path / "out", evaluator=evaluator)
    table = flagellum.read(tmp_path / "out")
    statuses = table.column("status").to_pylist()
    expected = {s: statuses.count(s) for s in set(statuses)}
    assert r.statuses == expected and sum(r.statuses.values()) == 20
    assert expected == {"ok": 8, "unstable": 4, "not_steady": 4, "not_converged": 4}
    assert r.failed == 8
    by_status = {row["status"]: row["propulsive_force"] for row in table.to_pylist()}
    assert by_status["not_steady"] == 1.0 and by_status["unstable"] == 1.0
    assert by_status["not_converged"] is None
    manifest = json.loads((tmp_path / "out" / "_manifest.json").read_text())
    assert manifest["statuses"] == expected and manifest["failed"] == r.failed
    # a resume counts the kept shards the same way
    (tmp_path / "out" / "_manifest.json").unlink()
    again = flagellum.sweep(g, tmp_path / "out", resume=True)
    assert again.statuses == expected and again.failed == r.failed


FAKE_CORE = """
import json, sys
import flagellum._core as core
status = sys.argv.pop(1)
def fake(mode, base, overrides, threads):
    return [{"status": status, "message": "", "wall_time": 0.0, "propulsive_force": 1.0}
            for _ in overrides]
core.run_point_overrides = fake
import numpy as np
def fake_columns(mode, dof, base, n, overrides, rejected, threads, cancel=None, progress=None):
    out = {}
    for name, kind, _unit in core.output_columns(mode, dof):
        valid = np.full(n, name == "propulsive_force")
        if kind == "float_list":
            out[name] = (np.zeros(n + 1, np.int32), np.zeros(0), valid)
        else:
            out[name] = (np.full(n, 1.0).astype({"float": float, "int": np.int64, "bool": bool}[kind]), valid)
    text = status.encode()
    out["status"] = (np.arange(n + 1, dtype=np.int32) * len(text), np.frombuffer(text * n, np.uint8))
    out["message"] = (np.zeros(n + 1, np.int32), np.zeros(0, np.uint8))
    out["within_validity"] = (np.ones(n, bool), np.ones(n, bool))
    out["model_level"] = (np.zeros(n + 1, np.int32), np.zeros(0, np.uint8))
    out["wall_time"] = np.zeros(n)
    return out
core.run_point_columns = fake_columns
from flagellum_cli.main import main
main()
"""


@pytest.mark.parametrize(
    "status, code", [("not_steady", 3), ("unstable", 0), ("ok", 0), ("max_steps", 3)]
)
def test_exit_code_counts_statuses_that_are_not_answers(
    status: str, code: int, tmp_path: Path
) -> None:
    res = subprocess.run(
        [
            sys.executable,
            "-c",
            FAKE_CORE,
            status,
            "sweep",
            str(grid_file(tmp_path)),
            "-o",
            str(tmp_path / "out"),
        ],
        capture_output=True,
        text=True,
        timeout=60,
    )
    assert res.returncode == code, res.stderr
    assert "Traceback" not in res.stderr
    assert f"points by status: {status} 20" in res.stdout
    if code == 3:
        assert f"20 of 20 points have no answer: {status} 20" in res.stderr


def test_help_names_the_answer_statuses() -> None:
    text = " ".join(cli("sweep", "--help").stdout.split())
    assert "ok, periodic and unstable are answers" in text and "not_steady" in text
    assert "1 to 1024" in text and "_lock.json" in text
