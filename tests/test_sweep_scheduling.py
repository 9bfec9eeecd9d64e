"""A sweep's rows do not depend on how its points are scheduled: thread count, shard size and
the order in which the threads take the points give the same table, value for value."""

from __future__ import annotations

from pathlib import Path

import pyarrow as pa
import pytest

import flagellum
from flagellum.sweep import run_chunk

# stiffness × rate: soft tails bend far from the design helix, so the points differ in cost (and
# a thread that takes the stiff ones finishes its share sooner)
GRID = """
base = "thesis-flex"
mode = "steady"
dof = 0
chunk_size = {chunk}
[axes]
"tail.stiffness_scale" = [0.25, 1.0, 4.0]
"drive.omega" = {{ start = 3.0, stop = 20.0, num = 23 }}
"""


def _rows(table: pa.Table) -> list[dict[str, object]]:
    # wall_time is the one column that is a measurement
    rows: list[dict[str, object]] = table.drop_columns(["wall_time"]).to_pylist()
    return rows


def _sweep(tmp_path: Path, chunk: int, threads: int) -> pa.Table:
    grid = flagellum.Grid.from_toml_text(GRID.format(chunk=chunk))
    out = tmp_path / f"c{chunk}-t{threads}"
    flagellum.sweep(grid, out, threads=threads, progress=False)
    return flagellum.read(out)


def test_threads_and_shard_size_do_not_change_a_value(tmp_path: Path) -> None:
    reference = _sweep(tmp_path, 1024, 1)
    assert reference.num_rows == 69
    assert list(reference.column("point").to_pylist()) == list(range(69))
    statuses = set(reference.column("status").to_pylist())
    assert "ok" in statuses
    forces = reference.column("propulsive_force").to_pylist()
    assert all(f is not None and f > 0 for f in forces)
    # the rows are distinct designs: a row put in another's place would show
    assert len(set(forces)) == len(forces)
    expected = _rows(reference)
    for chunk, threads in [(1024, 2), (7, 1), (7, 2), (1, 2), (16, 3)]:
        got = _rows(_sweep(tmp_path, chunk, threads))
        assert got == expected, f"chunk_size {chunk}, {threads} threads"


@pytest.mark.parametrize("mode", ["rft", "lighthill"])
def test_analytic_blocks_do_not_change_a_value(mode: str) -> None:
    # the analytic modes hand out points in blocks; a chunk that is not a multiple of a block
    grid = flagellum.Grid.from_toml_text(f"""
base = "thesis-rigid"
mode = "{mode}"
dof = 2
chunk_size = 1000
[axes]
"drive.omega" = {{ start = 1.0, stop = 20.0, num = 37 }}
"tail.amplitude" = {{ start = 4e-4, stop = 6e-4, num = 27 }}
""")
    one, two, three = (run_chunk(grid, 0, threads) for threads in (1, 2, 3))
    assert one.num_rows == 999
    assert set(one.column("status").to_pylist()) == {"ok"}
    assert _rows(one) == _rows(two) == _rows(three)


def test_two_chunks_at_once_on_one_pool_equal_each_alone() -> None:
    # a local sweep keeps two chunks in flight on one pool: the same rows as one at a time
    from concurrent.futures import ThreadPoolExecutor

    grid = flagellum.Grid.from_toml_text(GRID.format(chunk=20))
    alone = [_rows(run_chunk(grid, c, 2)) for c in range(grid.n_chunks)]
    with ThreadPoolExecutor(max_workers=grid.n_chunks) as pool:
        together = list(pool.map(lambda c: _rows(run_chunk(grid, c, 2)), range(grid.n_chunks)))
    assert together == alone
    assert sum(len(rows) for rows in alone) == 69


class _RecordingBar:
    """A progress bar that keeps the position after every update."""

    def __init__(self) -> None:
        self.positions: list[int] = []

    def update(self, n: int) -> None:
        assert n > 0, "the bar never moves back or stands still on an update"
        self.positions.append((self.positions[-1] if self.positions else 0) + n)

    def set_postfix(self, **kwargs: object) -> None:
        pass

    def close(self) -> None:
        pass


def test_the_bar_moves_within_a_shard(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    # one shard of transients (tens of milliseconds each) read every 5 ms: the bar must show
    # finished points before the shard is done, and end at the grid's size
    import importlib

    sweep_module = importlib.import_module("flagellum.sweep")
    bar = _RecordingBar()
    monkeypatch.setattr(sweep_module, "_progress_bar", lambda total, show: bar)
    monkeypatch.setattr(sweep_module, "PROGRESS_INTERVAL", 0.005)
    grid = flagellum.Grid.from_toml_text("""
base = "thesis-flex"
mode = "simulate"
dof = 0
chunk_size = 64
[overrides]
"solver.revolutions" = 2
[axes]
"drive.omega" = { start = 3.0, stop = 12.0, num = 24 }
""")
    assert grid.n_chunks == 1
    result = flagellum.sweep(grid, tmp_path / "out", threads=1, progress=True)
    assert result.rows == 24
    assert bar.positions[-1] == 24
    within = [p for p in bar.positions if 0 < p < 24]
    assert within, f"the bar moved only when the shard was done: {bar.positions}"
    assert bar.positions == sorted(bar.positions)
