"""Helpers shared by result classes: Arrow/pandas conversion with units in the schema."""

from __future__ import annotations

import json
from collections.abc import Mapping
from typing import Any

import numpy as np
import pyarrow as pa

from flagellum import _core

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
