"""Sweep chunks as columns from the core: the same rows as the per-point path, nulls, units."""

from __future__ import annotations

import json
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest

import flagellum
from flagellum import _core
from flagellum.errors import InvalidParameterError
from flagellum.sweep import output_columns, run_chunk
from flagellum.sweep import per_point_chunk as reference_chunk


def _rows(table: pa.Table) -> list[dict[str, Any]]:
    return table.drop_columns(["wall_time"]).to_pylist()


def _grid(mode: str, dof: int, extra: str = "", axes: str = "") -> flagellum.Grid:
    base = "thesis-rigid" if mode in ("rft", "lighthill") else "thesis-flex"
    return flagellum.Grid.from_toml_text(
        f'base = "{base}"\nmode = "{mode}"\ndof = {dof}\nchunk_size = 3\n{extra}\n[axes]\n'
        + (axes or '"drive.omega" = [3.0, 6, 9.5]\n')
        + '[[zip]]\n"fluid.viscosity" = [1e-3, -1e-3]\n"fluid.density" = [1000.0, 1000.0]\n'
    )


MODE_DOFS = [(m, d) for m, dofs in _core.point_modes() for d in dofs]


@pytest.mark.parametrize("mode, dof", MODE_DOFS, ids=[f"{m}-{d}" for m, d in MODE_DOFS])
def test_columns_equal_the_per_point_path(mode: str, dof: int) -> None:
    # a negative viscosity is invalid in the core (a row naming the field); ω mixes ints and floats
    extra = '[overrides]\n"solver.revolutions" = 2\n' if mode == "simulate" else ""
    grid = _grid(mode, dof, extra)
    assert len(grid) == 6 and grid.n_chunks == 2
    for chunk in range(grid.n_chunks):
        for threads in (1, 2):
            got = run_chunk(grid, chunk, threads)
            want = reference_chunk(grid, chunk, threads)
            assert got.schema.equals(want.schema, check_metadata=True)
            assert _rows(got) == _rows(want)
    statuses = [r["status"] for c in range(2) for r in run_chunk(grid, c).to_pylist()]
    assert statuses.count("invalid") == 3, statuses
    bad = [r for c in range(2) for r in run_chunk(grid, c).to_pylist() if r["status"] == "invalid"]
    assert all("fluid.viscosity" in r["message"] for r in bad)
    assert all(r["within_validity"] is None for r in bad)
    outputs = output_columns(mode, dof)
    assert all(r[name] is None for r in bad for name in outputs)


def test_points_refused_by_the_grid_and_failed_points() -> None:
    # a derived axis (slenderness) with a refused value, and a transient that runs out of steps
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-flex"\nmode = "simulate"\ndof = 0\nchunk_size = 4\n'
        '[overrides]\n"solver.revolutions" = 2\n'
        '[axes]\n"tail.slenderness" = [20.0, -1.0]\n"solver.max_steps" = [5, 100000]\n'
    )
    got, want = run_chunk(grid, 0, 2), reference_chunk(grid, 0, 2)
    assert _rows(got) == _rows(want)
    rows = got.to_pylist()
    assert [r["status"] for r in rows][2:] == ["invalid", "invalid"]
    assert "tail.slenderness" in rows[2]["message"]
    assert rows[2]["filament_radius"] is None and rows[2]["wall_time"] == 0.0
    assert rows[0]["status"] == "max_steps" and rows[0]["propulsive_force"] is None
    assert rows[0]["joint_angles"] is None and rows[0]["within_validity"] is not None
    assert rows[1]["status"] == "not_steady" and rows[1]["propulsive_force"] > 0
    assert rows[1]["filament_radius"] == grid.overrides_for(grid.point(1))["tail.filament_radius"]


def test_axis_columns_are_the_grid_points() -> None:
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-rigid"\nmode = "rft"\ndof = 2\nchunk_size = 7\n[axes]\n'
        '"drive.omega" = { start = 1.0, stop = 10.0, num = 5 }\n"tail.n_links" = [8, 12]\n'
        '"drag.law" = ["cox", "lighthill"]\n'
        '[[zip]]\n"fluid.viscosity" = [1e-3, 4e-3, 1e-2]\n"fluid.density" = [1000, 1000.5, 900]\n'
    )
    names = {p: p.replace(".", "_") for p in grid.varied}
    for chunk in range(grid.n_chunks):
        start = chunk * grid.chunk_size
        table = run_chunk(grid, chunk)
        expected = list(grid.points(start, start + grid.chunk_size))
        got = [{p: row[names[p]] for p in grid.varied} for row in table.to_pylist()]
        assert got == expected
        assert table.column("point").to_pylist() == list(range(start, start + len(expected)))
        assert _rows(table) == _rows(reference_chunk(grid, chunk))


def test_one_column_per_quantity() -> None:
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-flex"\nmode = "steady"\ndof = 0\n[axes]\n"tail.taper" = [-0.3, 0.0]\n'
        '"drive.omega" = [3.0]\n"dof" = [0]\n'
    )
    names = run_chunk(grid, 0).column_names
    assert len(names) == len(set(names))
    assert "tail_taper" in names and "taper" not in names
    assert "drive_omega" in names and "omega" not in names
    assert names.count("dof") == 1
    assert "n_links" in names  # a resolved input that is not varied


def test_undefined_outputs_are_null_not_zero() -> None:
    for dof in (0, 2):
        grid = _grid("steady", dof, axes='"drive.omega" = [6.0]\n')
        row = run_chunk(grid, 0).to_pylist()[0]
        assert row["status"] == "ok", row["message"]
        for name in ("efficiency", "swimming_speed", "body_rotation_rate"):
            assert (row[name] is None) == (dof == 0), (dof, name, row[name])
        assert row["propulsive_force"] > 0


def test_joint_angles_as_in_steady() -> None:
    grid = _grid("steady", 0, axes='"drive.omega" = [6.0, 9.0]\n')
    table = run_chunk(grid, 0)
    assert table.schema.field("joint_angles").type == pa.list_(pa.float64())
    assert table.schema.field("joint_angles").metadata[b"unit"] == b"rad"
    ok = [r for r in table.to_pylist() if r["status"] == "ok"]
    assert len(ok) == 2
    for row in ok:
        s = flagellum.steady("thesis-flex", omega=row["drive_omega"])
        assert row["joint_angles"] == list(s.joint_angles)
        assert row["propulsive_force"] == s.propulsive_force


def test_joint_angles_one_shape_in_every_table() -> None:
    """Sweeps, simulations and branches all carry the angles as one ``list<float64>`` column
    [rad] whose rows are the solver's arrays, and the plots read them back from it."""
    from flagellum._tables import joint_angle_matrix

    sweep_type = run_chunk(_grid("steady", 0), 0).schema.field("joint_angles").type
    sim = flagellum.simulate("thesis-flex", revolutions=2)
    sim_table = sim.to_arrow()
    branch = flagellum.continuation("thesis-flex", start=5.0, stop=7.0, max_points=6)
    branch_table = branch.to_arrow()
    for table in (sim_table, branch_table):
        field = table.schema.field("joint_angles")
        assert field.type == sweep_type == pa.list_(pa.float64())
        assert field.metadata[b"unit"] == b"rad"
        assert not any(c.startswith("joint_angle_") for c in table.column_names)
    assert np.array_equal(joint_angle_matrix(sim_table), sim.joint_angles)
    assert sim_table.column("joint_angles").to_pylist()[-1] == list(sim.joint_angles[-1])
    assert branch_table.column("joint_angles").to_pylist() == [
        list(s.joint_angles) for s in branch.states
    ]
    # files of the spread form (flagellum 0.1) read back the same
    spread = sim_table.drop_columns(["joint_angles"])
    for j in range(sim.joint_angles.shape[1]):
        spread = spread.append_column(f"joint_angle_{j + 1}", pa.array(sim.joint_angles[:, j]))
    assert np.array_equal(joint_angle_matrix(spread), sim.joint_angles)


def test_units_of_tables_and_datasets(tmp_path: Path) -> None:
    grid = _grid("rft", 2)
    flagellum.sweep(grid, tmp_path / "out", threads=1, progress=False)
    table = flagellum.read(tmp_path / "out")
    u = flagellum.units(table)
    assert list(u) == table.column_names
    assert u["propulsive_force"] == "N" and u["drive_omega"] == "rad/s"
    assert u["motor_torque"] == _core.output_columns("rft", 2)[1][2]
    assert u["status"] == "" and u["wall_time"] == "s"
    manifest = json.loads((tmp_path / "out" / "_manifest.json").read_text())
    assert manifest["units"] == u
    assert flagellum.units(tmp_path / "out") == u
    assert flagellum.units(tmp_path / "out" / "part-00000.parquet") == u
    assert flagellum.units(table.schema) == u
    # a table whose field metadata was dropped: the core's table by name
    bare = pa.table({"propulsive_force": [1.0], "swimming_speed": [2.0], "colour": ["red"]})
    core = dict(_core.units())
    assert flagellum.units(bare) == {
        "propulsive_force": core["propulsive_force"],
        "swimming_speed": core["swimming_speed"],
        "colour": "",
    }
    (tmp_path / "out" / "_manifest.json").unlink()
    assert flagellum.units(tmp_path / "out") == u  # the first shard's schema
    pq.write_table(bare, tmp_path / "bare.parquet")
    assert flagellum.units(tmp_path / "bare.parquet")["swimming_speed"] == core["swimming_speed"]
    with pytest.raises(InvalidParameterError, match="data"):
        flagellum.units(3)  # type: ignore[arg-type]
    with pytest.raises(InvalidParameterError, match="data"):
        flagellum.units(tmp_path / "nothing-here.parquet")


def test_core_column_batches_refuse_bad_input() -> None:
    base = flagellum.Model.load("thesis-rigid").to_json()
    omega = np.array([1.0, 2.0])
    with pytest.raises(
        InvalidParameterError, match=r"overrides\[drive.omega\].*one value per point"
    ):
        _core.run_point_columns("rft", 2, base, 3, [("drive.omega", omega)], [], 1)
    with pytest.raises(InvalidParameterError, match=r"overrides\[drive.omega\]"):
        _core.run_point_columns("rft", 2, base, 1, [("drive.omega", [[1.0]])], [], 1)
    with pytest.raises(InvalidParameterError, match=r"overrides\[drive.omega\]"):
        _core.run_point_columns("rft", 2, base, 1, [("drive.omega", "fast")], [], 1)
    with pytest.raises(InvalidParameterError, match="rejected"):
        _core.run_point_columns("rft", 2, base, 1, [], [(5, "no")], 1)
    with pytest.raises(InvalidParameterError, match="threads"):
        _core.run_point_columns("rft", 2, base, 1, [], [], 0)
    with pytest.raises(InvalidParameterError, match="dof"):
        _core.run_point_columns("lighthill", 0, base, 1, [], [], 1)
    # a value of the wrong type is the point's error, naming the field
    out = _core.run_point_columns("rft", 2, base, 2, [("tail.n_links", [8, 2.5])], [], 1)
    status = pa.StringArray.from_buffers(
        2, pa.py_buffer(out["status"][0]), pa.py_buffer(out["status"][1])
    )
    assert status.to_pylist() == ["ok", "invalid"]
