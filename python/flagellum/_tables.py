"""Helpers shared by result classes: Arrow/pandas conversion with units in the schema."""

from __future__ import annotations

import json
import re
from collections.abc import Mapping
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa

from flagellum import _core
from flagellum.errors import InvalidParameterError

UNITS: dict[str, str] = dict(_core.units())
"""Units of the columns that results and datasets carry (SI; angles in rad; "1" dimensionless):
the core's table (``rust/core/src/units.rs``), the one source."""


def display_unit(unit: str) -> str:
    """A unit as a person reads it: ``N*m`` → ``N·m``, ``kg/m^3`` → ``kg/m³``, ``1`` → ``""``."""
    if unit == "1":
        return ""
    return unit.replace("*", "·").replace("^3", "³").replace("^2", "²")


def unit_of(name: str) -> str:
    """Unit of a column name ("" when unknown)."""
    if name in UNITS:
        return UNITS[name]
    if name.startswith("joint_angle"):
        return "rad"
    return ""


def joint_angle_matrix(table: pa.Table) -> np.ndarray:
    """The joint angles of a results table as a (rows × joint coordinates) float array [rad]:
    from its ``joint_angles`` list column (simulations, branches and sweeps), or from the
    ``joint_angle_1..`` columns that files written by flagellum 0.1 spread them over. A null
    (undefined) angle is NaN; rows with no list (a failed sweep point) are all NaN."""
    if "joint_angles" in table.column_names:
        rows = table.column("joint_angles").to_pylist()
        n = max((len(r) for r in rows if r is not None), default=0)
        out = np.full((len(rows), n), np.nan)
        for i, r in enumerate(rows):
            if r is not None:
                out[i, : len(r)] = [np.nan if v is None else v for v in r]
        return out
    spread = sorted(
        (c for c in table.column_names if re.fullmatch(r"joint_angle_\d+", c)),
        key=lambda c: int(c.rsplit("_", 1)[1]),
    )
    if not spread:
        return np.zeros((table.num_rows, 0))
    return np.stack(
        [np.asarray(table.column(c).to_numpy(zero_copy_only=False), dtype=float) for c in spread],
        axis=1,
    )


def units(data: pa.Table | pa.Schema | pa.RecordBatch | str | PathLike[str]) -> dict[str, str]:
    """The unit of every column of a table, {column: unit} in column order (SI; angles in rad;
    ``"1"`` dimensionless; ``""`` for a column without one, such as ``status``).

    ``data`` is an Arrow table, schema or record batch, or the path of a Parquet file or of a
    sweep dataset (a directory: its ``_manifest.json`` ``units`` when present, else the schema of
    its first shard). The unit comes from each field's ``unit`` metadata, which flagellum writes
    into every table and shard; a field without that key (a table made elsewhere, or changed by a
    library that drops field metadata) falls back to the core's table by column name
    (``flagellum._core.units()``)."""
    if isinstance(data, (str, PathLike)):
        schema = _schema_at(Path(data))
        if isinstance(schema, dict):
            return schema
    elif isinstance(data, pa.Schema):
        schema = data
    elif isinstance(data, (pa.Table, pa.RecordBatch)):
        schema = data.schema
    else:
        raise InvalidParameterError(
            f"invalid parameter `data` = {type(data).__name__}: expected a pyarrow Table, Schema or "
            "RecordBatch, or the path of a Parquet file or sweep dataset"
        )
    out: dict[str, str] = {}
    for f in schema:
        meta = f.metadata or {}
        out[f.name] = meta[b"unit"].decode() if b"unit" in meta else unit_of(f.name)
    return out


def _schema_at(path: Path) -> pa.Schema | dict[str, str]:
    import pyarrow.parquet as pq

    if path.is_dir():
        manifest = path / "_manifest.json"
        try:
            recorded = json.loads(manifest.read_text()).get("units")
        except (OSError, ValueError, AttributeError):
            recorded = None
        if isinstance(recorded, dict) and all(isinstance(v, str) for v in recorded.values()):
            return {str(k): v for k, v in recorded.items()}
        shards = sorted(path.glob("part-*.parquet"))
        if not shards:
            raise InvalidParameterError(
                f"invalid parameter `data` = {str(path)!r}: a directory without part-*.parquet "
                "shards or a _manifest.json with units"
            )
        path = shards[0]
    try:
        return pq.read_schema(path)
    except (OSError, pa.ArrowInvalid) as err:
        raise InvalidParameterError(
            f"invalid parameter `data` = {str(path)!r}: not a readable Parquet file "
            f"({str(err).splitlines()[0]})"
        ) from None


def arrow_table(columns: Mapping[str, Any], metadata: Mapping[str, Any] | None = None) -> pa.Table:
    """Build an Arrow table whose fields carry their unit in the field metadata."""
    fields = []
    arrays = []
    for name, values in columns.items():
        arr = pa.array(np.asarray(values)) if not isinstance(values, pa.Array) else values
        fields.append(pa.field(name, arr.type, metadata={"unit": unit_of(name)}))
        arrays.append(arr)
    meta = {"flagellum": json.dumps(dict(metadata or {}), default=str)}
    return pa.Table.from_arrays(arrays, schema=pa.schema(fields, metadata=meta))
