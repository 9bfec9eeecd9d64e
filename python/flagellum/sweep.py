"""Run a design grid to a Parquet dataset: chunked, resumable, parallel, optionally on Dask.

The dataset is a directory of shards ``part-NNNNN.parquet`` (one per chunk of the grid, written to
a hidden temporary name and renamed when complete), ``_grid.json`` (the grid's fingerprint and
description, written first) and ``_manifest.json`` (written last). Files starting with ``_`` or
``.`` are skipped by dataset readers. Each row is one design point: its index, the grid axes, the
resolved scalar inputs, the outputs of the mode, ``status`` and ``message``, and the wall time of
the point. Units, the base model, the grid file, package versions and the git revision are in the
schema metadata. pyarrow, pandas, polars and DuckDB read the directory without flagellum.

A sweep loses nothing it did not write:

* it holds ``_lock.json`` (pid, host, a random token) while it runs; a second sweep into the same
  directory is refused, and a lock whose pid no longer runs on this host is stale and taken over;
* ``overwrite`` deletes only files it can prove a sweep wrote (``_grid.json`` and
  ``_manifest.json`` records, shards named in the manifest or carrying a recorded fingerprint in
  their metadata, temporary files carrying the token of a dead sweep's lock); any other file in
  the directory makes it refuse, naming the files;
* ``resume`` verifies every shard (readable, this grid's columns, fingerprint, rows and points)
  and recomputes the ones that fail, after moving them to ``_rejected/`` (never deleting them);
* :func:`read` says (a warning, and ``expected_points``/``present_points``/``complete`` in the
  ``flagellum`` schema metadata) when points of the grid are missing.

Statuses: the rows whose ``status`` is in :data:`ANSWER_STATUSES` (``ok``, ``periodic``, ``unstable``) answer
the question; every other status, including ``not_steady``, counts as failed.
"""

from __future__ import annotations

import functools
import hashlib
import json
import math
import numbers
import os
import platform
import re
import secrets
import socket
import subprocess
import sys
import time
import warnings
import weakref
from collections import Counter, deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import FIRST_COMPLETED, Future, ThreadPoolExecutor, wait
from contextlib import contextmanager
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import pyarrow as pa
import pyarrow.compute as pc
import pyarrow.parquet as pq

from flagellum._tables import unit_of, units
from flagellum.errors import DatasetWarning, InvalidParameterError
from flagellum.grid import DERIVED_AXES, MAX_THREADS, Grid, column_name

__all__ = [
    "ANSWER_STATUSES",
    "OUTPUT_STATUSES",
    "SweepResult",
    "count_statuses",
    "failed_points",
    "metadata",
    "output_columns",
    "read",
    "run_chunk",
    "sweep",
]

MANIFEST = "_manifest.json"
GRID_FILE = "_grid.json"
LOCK_FILE = "_lock.json"
REJECTED_DIR = "_rejected"
# names starting with "_" or "." are skipped by pyarrow, pandas, polars and DuckDB dataset readers
_SHARD_NAME = re.compile(r"part-(\d{5,})\.parquet")
_TOKEN = re.compile(r"[0-9a-f]{12}")

#: Seconds to wait for a Dask scheduler (``address`` or ``scheduler_file``) to answer.
DASK_CONNECT_TIMEOUT = 10.0

ANSWER_STATUSES = ("ok", "periodic", "unstable")
"""Statuses whose row answers the question (an unstable steady state is still a steady state).
Every other status counts as failed: the sweep's ``failed`` count and the CLI's exit code 3."""
OUTPUT_STATUSES = (*ANSWER_STATUSES, "not_steady", "stalled")
"""Statuses whose row keeps the mode's outputs: the answers, ``not_steady`` (a transient that
never settled: the summary is over the last revolution, not an answer) and ``stalled`` (a torque
or motor drive that came to a stop: its rate is about 0)."""


def count_statuses(statuses: Iterable[Any]) -> dict[str, int]:
    """Points per status, most frequent first."""
    return dict(Counter(str(s) for s in statuses).most_common())


def failed_points(counts: Mapping[str, int]) -> int:
    """Points of ``counts`` (status → points) whose status is not an answer."""
    return sum(n for status, n in counts.items() if status not in ANSWER_STATUSES)


# Scalar inputs resolved for every row (path → column).
RESOLVED_INPUTS = {
    "drive.omega": "omega",
    "tail.n_links": "n_links",
    "tail.taper": "taper",
    "tail.filament_radius": "filament_radius",
    "tail.wavelength": "wavelength",
    "tail.amplitude": "amplitude",
    "tail.joint": "joint",
    "tail.stiffness_scale": "stiffness_scale",
    "drag.law": "drag_law",
    "fluid.viscosity": "viscosity",
    "fluid.density": "density",
    "dof": "dof",
}

_ARROW_TYPES = {
    "float": pa.float64(),
    "bool": pa.bool_(),
    "int": pa.int64(),
    "float_list": pa.list_(pa.float64()),
}


def output_columns(mode: str, dof: int) -> dict[str, pa.DataType]:
    """The output columns of a mode (same for every row, so every shard has one schema): the
    core's row schema (``_core.output_columns``), the one definition of it."""
    from flagellum import _core

    return {name: _ARROW_TYPES[kind] for name, kind, _unit in _core.output_columns(mode, int(dof))}


Evaluator = Callable[[str, list[dict[str, Any]], int], list[dict[str, Any]]]


@functools.lru_cache(maxsize=1)
def _git_revision() -> str | None:
    """The git revision of flagellum's own source tree (an editable install in a checkout), else
    None. Looked up once per process: every shard's schema carries it."""
    package = Path(__file__).resolve().parent
    try:
        top = subprocess.run(
            ["git", "-C", str(package), "rev-parse", "--show-toplevel"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        if top.returncode != 0 or not (Path(top.stdout.strip()) / "rust" / "core").is_dir():
            return None  # not flagellum's checkout (e.g. site-packages inside another repository)
        out = subprocess.run(
            ["git", "-C", str(package), "rev-parse", "HEAD"],
            capture_output=True,
            text=True,
            timeout=5,
        )
        return out.stdout.strip() or None if out.returncode == 0 else None
    except (OSError, subprocess.SubprocessError):
        return None


def versions() -> dict[str, str]:
    """Versions of flagellum and the libraries that shaped the data."""
    import flagellum

    return {
        "flagellum": flagellum.__version__,
        "numpy": np.__version__,
        "pyarrow": pa.__version__,
        "python": platform.python_version(),
    }


def _fingerprint(grid: Grid) -> str:
    text = json.dumps(
        {
            "base": grid.base.to_json(),
            "mode": grid.mode,
            "dof": grid.dof,
            "axes": grid.axes,
            "zips": grid.zips,
            "chunk_size": grid.shard_size,
        },
        sort_keys=True,
        default=str,
    )
    return hashlib.sha256(text.encode()).hexdigest()[:16]


def _schema(grid: Grid, dof: int) -> pa.Schema:
    """The schema of every shard of ``grid`` (made once per grid object and dof)."""
    store = _per_grid(grid)
    key = ("schema", int(dof))
    if key not in store:
        store[key] = _make_schema(grid, int(dof))
    schema: pa.Schema = store[key]
    return schema


def _make_schema(grid: Grid, dof: int) -> pa.Schema:
    fields = [pa.field("point", pa.int64(), metadata={"unit": ""})]
    base_values = {p: grid.base.get(p) for p in grid.varied}
    for path in grid.varied:
        sample = next(
            v
            for v in ([base_values[path]] if base_values[path] is not None else [])
            + _first_values(grid, path)
        )
        if isinstance(sample, bool):
            t = pa.bool_()
        elif isinstance(sample, int) and all(
            isinstance(v, int) and not isinstance(v, bool) for v in _first_values(grid, path)
        ):
            t = pa.int64()
        elif isinstance(sample, (int, float)):
            t = pa.float64()
        else:
            t = pa.string()
        fields.append(
            pa.field(column_name(path), t, metadata={"unit": _unit_of_path(path), "path": path})
        )
    for path, col in _resolved_inputs(grid).items():
        v = grid.base.get(path)
        t = (
            pa.string()
            if isinstance(v, str)
            else pa.int64()
            if (isinstance(v, int) and not isinstance(v, bool))
            else pa.float64()
        )
        fields.append(pa.field(col, t, metadata={"unit": _unit_of_path(path), "path": path}))
    for name, t in output_columns(grid.mode, dof).items():
        fields.append(pa.field(name, t, metadata={"unit": unit_of(name)}))
    fields.append(pa.field("status", pa.string(), metadata={"unit": ""}))
    fields.append(pa.field("message", pa.string(), metadata={"unit": ""}))
    fields.append(pa.field("within_validity", pa.bool_(), metadata={"unit": ""}))
    fields.append(pa.field("model_level", pa.string(), metadata={"unit": ""}))
    fields.append(pa.field("wall_time", pa.float64(), metadata={"unit": "s"}))
    meta = {
        "flagellum": json.dumps(
            {
                "kind": "sweep",
                "mode": grid.mode,
                "dof": dof,
                "base": grid.base_name,
                "base_model": grid.base.to_dict(),
                "grid": grid.source,
                "axes": grid.varied,
                "versions": versions(),
                "git_revision": _git_revision(),
                "fingerprint": _fingerprint(grid),
            },
            default=str,
        ),
    }
    return pa.schema(fields, metadata=meta)


def _first_values(grid: Grid, path: str) -> list[Any]:
    if path in grid.axes:
        return grid.axes[path]
    for z in grid.zips:
        if path in z:
            return z[path]
    return []


def _unit_of_path(path: str) -> str:
    """The unit of a model field column, by its last name (the core's unit table)."""
    return unit_of(path.split(".")[-1])


def _finite_or_none(value: Any) -> Any:
    """A non-finite float becomes a null (the status column says why)."""
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def _typed(values: list[Any]) -> np.ndarray:
    """Axis values as the array the core takes whole: float64, int64 or bool when every value
    has that type, else an object array (mixed types kept value by value, e.g. ``[1, 2.5]``
    stays an int and a float, as in the model file)."""
    if values and all(isinstance(v, bool) for v in values):
        return np.array(values, dtype=bool)
    if values and all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        if all(-(2**63) <= v < 2**63 for v in values):
            return np.array(values, dtype=np.int64)
    elif values and all(isinstance(v, float) for v in values):
        return np.array(values, dtype=np.float64)
    out = np.empty(len(values), dtype=object)
    out[:] = values
    return out


_PER_GRID: dict[int, tuple[weakref.ref[Grid], dict[Any, Any]]] = {}


def _per_grid(grid: Grid) -> dict[Any, Any]:
    """A store of what is made once per grid object (a grid is immutable): its typed axes and
    its shard schema, which every chunk needs; dropped with the grid."""
    hit = _PER_GRID.get(id(grid))
    if hit is not None and hit[0]() is grid:
        return hit[1]
    store: dict[Any, Any] = {}
    _PER_GRID[id(grid)] = (weakref.ref(grid), store)
    weakref.finalize(grid, _PER_GRID.pop, id(grid), None)
    return store


def _typed_axes(grid: Grid) -> dict[str, np.ndarray]:
    """:func:`_typed` of every axis and zip list of ``grid``, made once per grid object."""
    store = _per_grid(grid)
    if "axes" not in store:
        store["axes"] = {
            p: _typed(v) for group in [grid.axes, *grid.zips] for p, v in group.items()
        }
    arrays: dict[str, np.ndarray] = store["axes"]
    return arrays


def _axis_columns(grid: Grid, start: int, stop: int) -> dict[str, np.ndarray]:
    """The value of every varied path at points ``start`` … ``stop − 1``, one array per path,
    by index arithmetic over the grid's factors (the axes in order, then each zip group; the last
    fastest, as :meth:`Grid.points`): no Python work per point."""
    factors: list[tuple[list[str], dict[str, list[Any]]]] = [
        ([p], {p: v}) for p, v in grid.axes.items()
    ]
    factors += [(list(z), dict(z)) for z in grid.zips]
    typed = _typed_axes(grid)
    index = np.arange(start, stop, dtype=np.int64)
    out: dict[str, np.ndarray] = {}
    stride = 1
    for paths, values in reversed(factors):
        size = len(values[paths[0]])
        which = (index // stride) % size
        for path in paths:
            out[path] = typed[path][which]
        stride *= size
    return {p: out[p] for p in grid.varied}


def _changes(
    grid: Grid, start: int, stop: int
) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray], list[tuple[int, str]]]:
    """The axis columns, the override columns (dotted path → one value per point) and the
    points refused by :meth:`Grid.overrides_for` (index in the chunk, message) of a chunk."""
    axes = _axis_columns(grid, start, stop)
    n = stop - start
    if not any(p in DERIVED_AXES for p in grid.varied):
        # the changes are the axis values and the grid's dof (Grid.overrides_for), as columns
        changes = dict(axes)
        if grid.dof is not None:
            changes["dof"] = np.full(n, int(grid.dof), dtype=np.int64)
        return axes, changes, []
    # a derived axis sets fields by a design rule: the grid's own overrides, point by point
    rows: list[dict[str, Any] | None] = []
    rejected: list[tuple[int, str]] = []
    for i, point in enumerate(grid.points(start, stop)):
        try:
            rows.append(grid.overrides_for(point))
        except InvalidParameterError as err:
            rejected.append((i, str(err)))
            rows.append(None)
    valid = [r for r in rows if r is not None]
    paths = list(valid[0]) if valid else []
    changes = {}
    for path in paths:
        filler = valid[0][path]  # a refused point is not evaluated: any value of the type
        changes[path] = _typed([r[path] if r is not None else filler for r in rows])
    return axes, changes, rejected


def _strings(length: int, buffers: tuple[np.ndarray, np.ndarray]) -> pa.Array:
    offsets, data = buffers
    return pa.StringArray.from_buffers(length, pa.py_buffer(offsets), pa.py_buffer(data))


def _column(kind: str, payload: Any, keep: np.ndarray) -> pa.Array:
    """An output column from the core's arrays, null where the core says so or where the
    point's status keeps no outputs (``keep`` false)."""
    if kind == "float_list":
        offsets, values, valid = payload
        return pa.ListArray.from_arrays(
            pa.array(offsets, type=pa.int32()),
            pa.array(values, type=pa.float64(), from_pandas=True),
            mask=pa.array(~(valid & keep)),
        )
    values, valid = payload
    return pa.array(values, type=_ARROW_TYPES[kind], mask=~(valid & keep))


def run_chunk(
    grid: Grid,
    chunk: int,
    threads: int = 1,
    evaluator: Evaluator | None = None,
    cancel: Any = None,
    progress: Any = None,
) -> pa.Table:
    """Compute one chunk of the grid as an Arrow table (the unit of work, local or on Dask).

    By default the points go to the core as columns of overrides of the base model (one array
    per varied path), are evaluated in parallel there and come back as columns
    (``_core.run_point_columns``); the table is built from those arrays whole, with no Python
    work per point. ``evaluator(mode, models, threads)`` replaces that with a function of the
    full model dicts (each result a dict with ``status``, ``message``, ``wall_time`` and the
    mode's outputs). ``cancel`` (a ``_core.BatchCancel``) stops the chunk from another thread
    (KeyboardInterrupt is raised here when it does); ``progress`` (a ``_core.BatchProgress``)
    counts the chunk's finished points while it runs."""
    start = chunk * grid.shard_size
    stop = min(len(grid), start + grid.shard_size)
    dof = grid.dof if grid.dof is not None else int(grid.base["dof"])
    schema = _schema(grid, dof)
    if evaluator is not None:
        return _rows_table(grid, schema, dof, start, stop, threads, evaluator)
    from flagellum import _core

    n = stop - start
    axes, changes, rejected = _changes(grid, start, stop)
    out = _core.run_point_columns(
        grid.mode,
        int(dof),
        grid.base.to_json(),
        n,
        list(changes.items()),
        rejected,
        int(threads),
        cancel,
        progress,
    )
    status = _strings(n, out["status"])
    keep = pc.is_in(status, value_set=pa.array(OUTPUT_STATUSES)).to_numpy(zero_copy_only=False)
    kinds = {name: kind for name, kind, _unit in _core.output_columns(grid.mode, int(dof))}
    columns: dict[str, pa.Array] = {"point": pa.array(np.arange(start, stop, dtype=np.int64))}
    for path in grid.varied:
        name = column_name(path)
        columns[name] = pa.array(axes[path], type=schema.field(name).type)
    for path, col in _resolved_inputs(grid).items():
        t = schema.field(col).type
        if path in changes:
            # a refused point has no resolved inputs beyond its axis values
            mask = np.zeros(n, dtype=bool)
            mask[[i for i, _ in rejected]] = True
            columns[col] = pa.array(changes[path], type=t, mask=mask)
        else:
            columns[col] = pa.repeat(pa.scalar(grid.base.get(path), type=t), n)
    everything = np.ones(n, dtype=bool)
    for name, kind in kinds.items():
        columns[name] = _column(kind, out[name], keep)
    columns["status"] = status
    columns["message"] = _strings(n, out["message"])
    columns["within_validity"] = _column("bool", out["within_validity"], everything)
    level = _strings(n, out["model_level"])
    # null where the point's model was refused
    columns["model_level"] = pc.if_else(pc.equal(level, ""), pa.scalar(None, pa.string()), level)
    columns["wall_time"] = pa.array(out["wall_time"], type=pa.float64())
    return pa.Table.from_arrays([columns[f.name] for f in schema], schema=schema)


def _rows_table(
    grid: Grid,
    schema: pa.Schema,
    dof: int,
    start: int,
    stop: int,
    threads: int,
    evaluator: Evaluator,
) -> pa.Table:
    """A chunk from an evaluator's result dicts, one per point (the table :func:`run_chunk`
    builds from the core's columns, made row by row)."""
    points = list(grid.points(start, stop))
    changes, invalid = _point_changes(grid, points)
    results = list(evaluator(grid.mode, [grid.model_for(p) for p in points], threads))
    for i, message in invalid.items():
        results[i] = {"status": "invalid", "message": message, "wall_time": 0.0}
    return rows_table(grid, schema, dof, start, points, changes, invalid, results)


def _point_changes(
    grid: Grid, points: list[dict[str, Any]]
) -> tuple[list[dict[str, Any]], dict[int, str]]:
    """Each point's overrides of the base model, and the refusals (point index → message) of
    the points whose values the grid refuses (those get ``{}``)."""
    changes: list[dict[str, Any]] = []
    invalid: dict[int, str] = {}
    for i, point in enumerate(points):
        try:
            changes.append(grid.overrides_for(point))
        except InvalidParameterError as err:
            invalid[i] = str(err)
            changes.append({})
    return changes, invalid


def per_point_chunk(grid: Grid, chunk: int, threads: int = 1) -> pa.Table:
    """Chunk ``chunk`` by the per-point path: one JSON text of overrides per point in, one dict
    per point out (``_core.run_point_overrides``), the table built row by row. The reference
    that :func:`run_chunk`'s columns are tested and measured against."""
    from flagellum import _core

    start, stop = _chunk_rows(grid, chunk)
    dof = grid.dof if grid.dof is not None else int(grid.base["dof"])
    points = list(grid.points(start, stop))
    changes, invalid = _point_changes(grid, points)
    texts = [json.dumps(c) for c in changes]
    results = list(_core.run_point_overrides(grid.mode, grid.base.to_json(), texts, int(threads)))
    for i, message in invalid.items():
        results[i] = {"status": "invalid", "message": message, "wall_time": 0.0}
    return rows_table(grid, _schema(grid, dof), dof, start, points, changes, invalid, results)


def rows_table(
    grid: Grid,
    schema: pa.Schema,
    dof: int,
    start: int,
    points: list[dict[str, Any]],
    changes: list[dict[str, Any]],
    invalid: Mapping[int, str],
    results: list[dict[str, Any]],
) -> pa.Table:
    """The table of a chunk from one result dict per point (``status``, ``message``,
    ``within_validity``, ``model_level``, ``wall_time`` and the mode's outputs, as ``_core.run_point_overrides``
    returns them) and the changes of each point (:meth:`Grid.overrides_for`; the points of
    ``invalid`` were refused there)."""
    outputs = output_columns(grid.mode, dof)
    columns: dict[str, list[Any]] = {"point": list(range(start, start + len(points)))}
    for path in grid.varied:
        columns[column_name(path)] = [point[path] for point in points]
    changed = {p for c in changes for p in c}
    for path, col in _resolved_inputs(grid).items():
        base_value = grid.base.get(path)
        # a refused point has no resolved inputs beyond its axis values
        columns[col] = [
            None if i in invalid and path in changed else change.get(path, base_value)
            for i, change in enumerate(changes)
        ]
    statuses = [str(r.get("status", "error")) for r in results]
    keep = [s in OUTPUT_STATUSES for s in statuses]
    for name in outputs:
        columns[name] = [_finite_or_none(r.get(name)) if k else None for r, k in zip(results, keep)]
    columns["status"] = statuses
    columns["message"] = [str(r.get("message", "")) for r in results]
    # null where the point was not evaluated (the status says why)
    columns["within_validity"] = [r.get("within_validity") for r in results]
    columns["model_level"] = [r.get("model_level") for r in results]
    columns["wall_time"] = [float(r.get("wall_time", 0.0)) for r in results]
    arrays = [pa.array(columns[f.name], type=f.type) for f in schema]
    return pa.Table.from_arrays(arrays, schema=schema)


def _resolved_inputs(grid: Grid) -> dict[str, str]:
    """The resolved scalar inputs of the grid's rows (path → column): every one of
    :data:`RESOLVED_INPUTS` whose path is not varied (a varied field is its axis column, once)."""
    varied = set(grid.varied)
    axis_columns = {column_name(p) for p in grid.varied}
    return {
        path: col
        for path, col in RESOLVED_INPUTS.items()
        if path not in varied and col not in axis_columns
    }


@dataclass(frozen=True)
class SweepResult:
    """Summary of a sweep.

    ``failed`` counts the points whose status is not an answer (:data:`ANSWER_STATUSES`);
    ``statuses`` counts the points per status; ``rejected`` lists the shards (and records) that
    ``resume`` found unusable, moved to ``_rejected/`` and recomputed, with the reason.
    ``points_per_second`` is None when nothing was computed."""

    output: str
    rows: int
    failed: int
    chunks: int
    computed_chunks: int
    elapsed: float
    points_per_second: float | None
    versions: dict[str, str]
    statuses: dict[str, int] = field(default_factory=dict)
    rejected: list[dict[str, str]] = field(default_factory=list)
    threads: int | None = None
    description: str = ""

    def to_dict(self) -> dict[str, Any]:
        """JSON-ready dict."""
        return asdict(self)


def _shard(out: Path, chunk: int) -> Path:
    return out / f"part-{chunk:05d}.parquet"


def _temp(final: Path, token: str) -> Path:
    """The hidden temporary name of ``final`` for the sweep holding lock ``token``."""
    return final.with_name(f".{final.name}.{token}.tmp")


def _dictionary_columns(table: pa.Table) -> list[str]:
    """The columns worth dictionary-encoding in a shard: the strings (status, message, names),
    which repeat; floats rarely do, and encoding them costs more than it saves."""
    return [f.name for f in table.schema if pa.types.is_string(f.type)]


def _write_shard(out: Path, chunk: int, table: pa.Table, token: str | None = None) -> None:
    final = _shard(out, chunk)
    tmp = _temp(final, token or secrets.token_hex(6))
    try:
        pq.write_table(table, tmp, compression="zstd", use_dictionary=_dictionary_columns(table))
        if final.exists() or final.is_symlink():
            raise FileExistsError(
                f"{final}: a file appeared in a shard's place during the sweep; "
                "it is left alone and the sweep stops"
            )
        os.replace(tmp, final)
    finally:
        tmp.unlink(missing_ok=True)


def _write_json(path: Path, data: Mapping[str, Any], token: str) -> None:
    tmp = _temp(path, token)
    try:
        tmp.write_text(json.dumps(data, indent=2, default=str))
        os.replace(tmp, path)
    finally:
        tmp.unlink(missing_ok=True)


def _remove_temps(out: Path, token: str) -> None:
    """Delete the temporary files of the sweep whose lock held ``token`` (and only those)."""
    if not _TOKEN.fullmatch(token):
        return
    for tmp in out.glob(f".*.{token}.tmp"):
        if tmp.is_file() and not tmp.is_symlink():
            tmp.unlink(missing_ok=True)


# the lock -----------------------------------------------------------------------------------
def _process_start(pid: int) -> str | None:
    """The start time of process ``pid`` (Linux /proc), to tell a reused pid from its owner."""
    try:
        text = Path(f"/proc/{pid}/stat").read_text()
        return text.rsplit(")", 1)[1].split()[19]
    except (OSError, IndexError):
        return None


def _pid_running(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's process
    return True


def _read_lock(lock: Path) -> dict[str, Any] | None:
    try:
        info = json.loads(lock.read_text())
    except (OSError, ValueError):
        return None
    ok = (
        isinstance(info, dict)
        and isinstance(info.get("pid"), int)
        and info["pid"] > 0
        and isinstance(info.get("host"), str)
        and isinstance(info.get("token"), str)
    )
    return info if ok else None


def _lock_is_stale(info: Mapping[str, Any]) -> bool:
    """True for a lock of a process of this host that no longer runs (or whose pid now belongs
    to another process)."""
    if info["host"] != socket.gethostname():
        return False  # cannot tell
    pid = int(info["pid"])
    if not _pid_running(pid):
        return True
    started = info.get("process_start")
    return started is not None and _process_start(pid) not in (None, started)


@contextmanager
def _directory_guard(out: Path) -> Iterator[None]:
    """Serialise lock taking between processes of this host (flock on the directory, where the
    platform and file system have it)."""
    try:
        import fcntl
    except ImportError:  # pragma: no cover
        yield
        return
    try:
        fd = os.open(out, os.O_RDONLY)
    except OSError:  # pragma: no cover
        yield
        return
    try:
        try:
            fcntl.flock(fd, fcntl.LOCK_EX)
        except OSError:  # pragma: no cover (e.g. a file system without flock)
            pass
        yield
    finally:
        os.close(fd)  # releases the flock


def _acquire(out: Path) -> str:
    """Take ``out/_lock.json`` and return this sweep's token; refuse a directory another sweep
    is writing."""
    lock = out / LOCK_FILE
    token = secrets.token_hex(6)
    info = {
        "pid": os.getpid(),
        "host": socket.gethostname(),
        "token": token,
        "process_start": _process_start(os.getpid()),
        "created": time.strftime("%Y-%m-%dT%H:%M:%S%z"),
    }
    with _directory_guard(out):
        for _ in range(3):
            try:
                fd = os.open(lock, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o644)
            except FileExistsError:
                held = _read_lock(lock)
                if held is None:
                    raise InvalidParameterError(
                        f"invalid parameter `output` = {str(out)!r}: its lock file {str(lock)!r} is "
                        "not a sweep's lock (unreadable); if no sweep is writing this directory, "
                        "delete the lock file and rerun"
                    ) from None
                if not _lock_is_stale(held):
                    here = held["host"] == socket.gethostname()
                    raise InvalidParameterError(
                        f"invalid parameter `output` = {str(out)!r}: another sweep is writing this "
                        f"directory (pid {held['pid']} on host {held['host']!r}, since "
                        f"{held.get('created', '?')}; lock file {str(lock)!r}); wait for it to "
                        "finish or choose another directory"
                        + (
                            ""
                            if here
                            else "; that host cannot be checked from here: if no sweep "
                            "runs there, delete the lock file"
                        )
                    ) from None
                # a sweep of this host that no longer runs: its temporary files go, its lock too
                _remove_temps(out, str(held["token"]))
                lock.unlink(missing_ok=True)
                continue
            with os.fdopen(fd, "w") as f:
                json.dump(info, f)
            return token
    raise InvalidParameterError(  # pragma: no cover (the lock changed hands three times)
        f"invalid parameter `output` = {str(out)!r}: could not take the lock {str(lock)!r}"
    )


def _release(out: Path, token: str) -> None:
    lock = out / LOCK_FILE
    held = _read_lock(lock)
    if held is not None and held.get("token") == token:
        lock.unlink(missing_ok=True)


# what is in the directory -------------------------------------------------------------------
def _json_record(path: Path) -> tuple[dict[str, Any] | None, str | None]:
    """A ``_grid.json``/``_manifest.json`` record written by a sweep (a JSON object with a
    ``fingerprint``), else None and why not."""
    try:
        data = json.loads(path.read_text())
    except FileNotFoundError:
        return None, "missing"
    except (OSError, ValueError) as err:
        return None, f"not valid JSON ({err})"
    if not isinstance(data, dict) or not isinstance(data.get("fingerprint"), str):
        return None, "not a sweep's record (no fingerprint)"
    return data, None


def _shard_fingerprint(path: Path) -> str | None:
    try:
        raw = (pq.read_schema(path).metadata or {}).get(b"flagellum")
        meta = json.loads(raw) if raw else {}
    except (pa.ArrowInvalid, OSError, ValueError):
        return None
    fp = meta.get("fingerprint") if isinstance(meta, dict) and meta.get("kind") == "sweep" else None
    return fp if isinstance(fp, str) else None


def _is_plain_file(path: Path) -> bool:
    return path.is_file() and not path.is_symlink()


def _names(paths: list[Path], out: Path) -> str:
    shown = [
        str(p.relative_to(out)) + ("/" if p.is_dir() and not p.is_symlink() else "")
        for p in sorted(paths)
    ]
    more = f" and {len(shown) - 10} more" if len(shown) > 10 else ""
    return ", ".join(shown[:10]) + more


def _plan_overwrite(out: Path, fingerprint: str) -> list[Path]:
    """The dataset files a sweep wrote in ``out`` (to delete); refuse if anything else is
    there."""
    grid_rec, _ = _json_record(out / GRID_FILE)
    manifest, _ = _json_record(out / MANIFEST)
    fingerprints = {fingerprint} | {r["fingerprint"] for r in (grid_rec, manifest) if r}
    listed = manifest.get("shards") if manifest else None
    listed = {n for n in listed if isinstance(n, str)} if isinstance(listed, list) else set()
    ours: list[Path] = []
    foreign: list[Path] = []
    for entry in out.iterdir():
        name = entry.name
        if name == LOCK_FILE:
            continue
        if not _is_plain_file(entry):
            foreign.append(entry)
        elif (name == GRID_FILE and grid_rec) or (name == MANIFEST and manifest):
            ours.append(entry)
        elif _SHARD_NAME.fullmatch(name) and (
            name in listed or _shard_fingerprint(entry) in fingerprints
        ):
            ours.append(entry)
        else:
            foreign.append(entry)
    if foreign:
        raise InvalidParameterError(
            f"invalid parameter `output` = {str(out)!r}: overwrite deletes only the files a sweep "
            f"wrote there, and the directory also holds {len(foreign)} other "
            f"{'entry' if len(foreign) == 1 else 'entries'}: {_names(foreign, out)}; move or delete "
            "them, or choose another directory"
        )
    return ours


def _chunk_rows(grid: Grid, chunk: int) -> tuple[int, int]:
    start = chunk * grid.shard_size
    return start, min(len(grid), start + grid.shard_size)


def _verify_shard(
    path: Path, grid: Grid, chunk: int, schema: pa.Schema, fingerprint: str
) -> tuple[str | None, dict[str, int]]:
    """Why the shard of ``chunk`` cannot be kept (None if it can), and its status counts."""
    if not _is_plain_file(path):
        return "not a regular file", {}
    try:
        shard = pq.ParquetFile(path)
        found = shard.schema_arrow
    except (pa.ArrowInvalid, OSError) as err:
        return f"not a readable Parquet file ({str(err).splitlines()[0]})", {}
    try:
        raw = (found.metadata or {}).get(b"flagellum")
        fp = json.loads(raw).get("fingerprint") if raw else None
    except (ValueError, AttributeError):
        fp = None
    if fp != fingerprint:
        return (
            f"written for another grid (fingerprint {fp}, this grid's {fingerprint})"
            if fp
            else "not a shard of a flagellum sweep (no fingerprint in its metadata)"
        ), {}
    if not found.equals(schema, check_metadata=False):
        return "its columns differ from this grid's", {}
    start, stop = _chunk_rows(grid, chunk)
    if shard.metadata.num_rows != stop - start:
        return f"{shard.metadata.num_rows} rows where the chunk has {stop - start}", {}
    try:
        table = shard.read()
    except (pa.ArrowInvalid, OSError) as err:
        return f"its data cannot be read ({str(err).splitlines()[0]})", {}
    if table.column("point").to_pylist() != list(range(start, stop)):
        return f"its points are not {start} … {stop - 1}", {}
    return None, count_statuses(table.column("status").to_pylist())


def _move_aside(out: Path, path: Path) -> Path:
    """Move ``path`` into ``out/_rejected/`` under an unused name; return the new path."""
    folder = out / REJECTED_DIR
    folder.mkdir(exist_ok=True)
    target = folder / path.name
    n = 1
    while target.exists() or target.is_symlink():
        target = folder / f"{path.name}.{n}"
        n += 1
    os.replace(path, target)
    return target


def _plan_resume(
    out: Path, grid: Grid, fingerprint: str, schema: pa.Schema
) -> tuple[dict[int, dict[str, int]], list[tuple[Path, str]], list[Path]]:
    """Inspect ``out`` for resuming ``grid`` (changing nothing): the kept chunks with their
    status counts, the entries to move aside with the reason, the records of this grid to drop."""
    rejected: list[tuple[Path, str]] = []
    drop: list[Path] = []
    foreign: list[Path] = []
    for name in (GRID_FILE, MANIFEST):
        path = out / name
        if not (path.exists() or path.is_symlink()):
            continue
        if not _is_plain_file(path):
            foreign.append(path)
            continue
        record, why = _json_record(path)
        if record is None:
            rejected.append((path, str(why)))
        elif record["fingerprint"] != fingerprint:
            raise InvalidParameterError(
                f"invalid parameter `output` = {str(out)!r}: it holds a dataset of another grid "
                f"({name} has fingerprint {record['fingerprint']}, this grid {fingerprint}); "
                "choose another directory or pass overwrite"
            )
        elif name == MANIFEST:
            drop.append(path)  # rewritten last; until then the dataset is not complete
    names = {_shard(out, c).name: c for c in range(grid.n_chunks)}
    done: dict[int, dict[str, int]] = {}
    for entry in sorted(out.iterdir()):
        name = entry.name
        if name in (LOCK_FILE, GRID_FILE, MANIFEST, REJECTED_DIR):
            continue
        if name in names and _is_plain_file(entry):
            why, counts = _verify_shard(entry, grid, names[name], schema, fingerprint)
            if why is None:
                done[names[name]] = counts
            else:
                rejected.append((entry, why))
        elif not name.startswith((".", "_")):
            foreign.append(entry)  # dataset readers would mix it in
    if foreign:
        raise InvalidParameterError(
            f"invalid parameter `output` = {str(out)!r}: resume completes a dataset, and the "
            f"directory holds {len(foreign)} {'entry' if len(foreign) == 1 else 'entries'} that "
            f"are not this grid's shards: {_names(foreign, out)}; move them out (dataset readers "
            "would mix them in) or choose another directory"
        )
    return done, rejected, drop


# running -----------------------------------------------------------------------------------
def _check_threads(threads: Any) -> int | None:
    if threads is None:
        return None
    if (
        isinstance(threads, bool)
        or not isinstance(threads, numbers.Integral)
        or not 1 <= int(threads) <= MAX_THREADS
    ):
        raise InvalidParameterError(
            f"invalid parameter `threads` = {threads!r}: expected an integer from 1 to "
            f"{MAX_THREADS} (omit it, None, for all cores)"
        )
    return int(threads)


def max_local_workers() -> int:
    """The most workers an embedded Dask ``LocalCluster`` may have: 4 × the cores."""
    return 4 * (os.cpu_count() or 1)


def _check_workers(n_workers: Any) -> int:
    limit = max_local_workers()
    if (
        isinstance(n_workers, bool)
        or not isinstance(n_workers, numbers.Integral)
        or not 1 <= int(n_workers) <= limit
    ):
        raise InvalidParameterError(
            f"invalid parameter `n_workers` = {n_workers!r}: expected an integer from 1 to {limit} "
            "(4 × the cores) for the embedded Dask cluster"
        )
    return int(n_workers)


def _check_scheduler_file(scheduler_file: str | os.PathLike[str]) -> str:
    path = Path(scheduler_file)
    if not path.is_file():
        raise InvalidParameterError(
            f"invalid parameter `scheduler_file` = {str(path)!r}: no such file (start the scheduler "
            "with `dask scheduler --scheduler-file PATH` first, or pass its address)"
        )
    try:
        data = json.loads(path.read_text())
    except (OSError, ValueError) as err:
        raise InvalidParameterError(
            f"invalid parameter `scheduler_file` = {str(path)!r}: not a Dask scheduler file ({err})"
        ) from None
    if not isinstance(data, dict) or not isinstance(data.get("address"), str):
        raise InvalidParameterError(
            f"invalid parameter `scheduler_file` = {str(path)!r}: not a Dask scheduler file "
            "(no `address`)"
        )
    return str(path)


def sweep(
    grid: Grid,
    output: str | Path,
    *,
    threads: int | None = None,
    executor: str = "local",
    address: str | None = None,
    scheduler_file: str | None = None,
    n_workers: int = 2,
    resume: bool = False,
    overwrite: bool = False,
    progress: bool | None = None,
    evaluator: Evaluator | None = None,
    connect_timeout: float = DASK_CONNECT_TIMEOUT,
) -> SweepResult:
    """Run ``grid`` and write the dataset directory ``output``.

    Parameters
    ----------
    grid : Grid
        The design grid (:meth:`Grid.from_toml`, :meth:`Grid.default`).
    output : path
        Dataset directory (created). While the sweep runs it holds ``_lock.json``; a second sweep
        into it is refused (a lock left by a process of this host that no longer runs is taken
        over).
    threads : int, optional
        Rust threads per chunk (local) or per Dask worker, 1 to ``MAX_THREADS`` (1024); default
        (None): the grid's ``threads``, else all cores. 0 is refused.
    executor : {"local", "dask"}
        ``dask`` sends chunks as tasks to the scheduler at ``address`` or in ``scheduler_file``,
        or to an embedded ``LocalCluster`` of ``n_workers`` workers (1 to 4 × the cores) when
        neither is given.
    resume : bool
        Keep the verified shards already on disk (readable, this grid's columns, fingerprint,
        rows and points) and compute the rest. A shard that fails the check is moved to
        ``_rejected/`` and recomputed, with a warning naming it and the reason.
    overwrite : bool
        Delete an existing dataset at ``output`` first: only files a sweep provably wrote; any
        other file there makes the sweep refuse, naming it.
    progress : bool, optional
        Progress bar on stderr (default: when stderr is a terminal). On the local executor it
        counts finished points, within a shard too (read every :data:`PROGRESS_INTERVAL`
        seconds); on Dask it moves by whole shards.
    connect_timeout : float
        Seconds to wait for the Dask scheduler (``address``, ``scheduler_file``).

    Returns
    -------
    SweepResult
        Output path, rows, failed rows (status not in :data:`ANSWER_STATUSES`), points per
        status, chunks, elapsed seconds, points per second, versions, rejected shards.

    Raises
    ------
    InvalidParameterError
        For bad arguments, an existing output without ``resume``/``overwrite``, a dataset of
        another grid, foreign files in ``output``, or a directory another sweep is writing.
    ConnectionError
        When the Dask scheduler does not answer within ``connect_timeout`` seconds.
    OSError
        When ``output`` cannot be created or written.
    KeyboardInterrupt
        After Ctrl-C; every chunk finished before it is on disk and ``resume`` continues.
    """
    out = Path(output)
    threads = _check_threads(threads)
    if threads is None:
        threads = grid.threads or min(os.cpu_count() or 1, MAX_THREADS)
    if executor not in ("local", "dask"):
        raise InvalidParameterError(
            f"invalid parameter `executor` = {executor!r}: expected `local` or `dask`"
        )
    if resume and overwrite:
        raise InvalidParameterError(
            "invalid parameters `resume` and `overwrite`: both given; resume keeps the shards "
            "on disk, overwrite deletes them; pass one"
        )
    if executor == "dask":
        if address is None and scheduler_file is None:
            _check_workers(n_workers)
        if scheduler_file is not None:
            scheduler_file = _check_scheduler_file(scheduler_file)
        if (
            isinstance(connect_timeout, bool)
            or not isinstance(connect_timeout, numbers.Real)
            or not 0 < connect_timeout <= 3600
        ):
            raise InvalidParameterError(
                f"invalid parameter `connect_timeout` = {connect_timeout!r}: expected seconds in "
                "(0, 3600]"
            )
    if out.exists() and not out.is_dir():
        raise InvalidParameterError(
            f"invalid parameter `output` = {str(out)!r}: a file, not a directory"
        )
    fingerprint = _fingerprint(grid)
    dof = grid.dof if grid.dof is not None else int(grid.base["dof"])
    created = not out.exists()
    out.mkdir(parents=True, exist_ok=True)
    token = _acquire(out)
    try:
        return _sweep_locked(
            grid,
            out,
            token,
            fingerprint,
            dof,
            threads,
            executor,
            address,
            scheduler_file,
            n_workers,
            resume,
            overwrite,
            progress,
            evaluator,
            float(connect_timeout),
        )
    finally:
        _remove_temps(out, token)
        _release(out, token)
        if created:
            try:
                out.rmdir()  # made for this sweep and still empty (e.g. the scheduler did not answer)
            except OSError:
                pass  # not empty: the dataset


def _sweep_locked(
    grid: Grid,
    out: Path,
    token: str,
    fingerprint: str,
    dof: int,
    threads: int,
    executor: str,
    address: str | None,
    scheduler_file: str | None,
    n_workers: int,
    resume: bool,
    overwrite: bool,
    progress: bool | None,
    evaluator: Evaluator | None,
    connect_timeout: float,
) -> SweepResult:
    # 1. look (change nothing yet)
    occupied = any(e.name != LOCK_FILE for e in out.iterdir())
    done: dict[int, dict[str, int]] = {}
    rejected: list[tuple[Path, str]] = []
    drop: list[Path] = []
    if occupied and resume:
        done, rejected, drop = _plan_resume(out, grid, fingerprint, _schema(grid, dof))
    elif occupied and overwrite:
        drop = _plan_overwrite(out, fingerprint)
    elif occupied:
        raise InvalidParameterError(
            f"invalid parameter `output` = {str(out)!r}: the directory is not empty; pass "
            "resume=True (--resume) to finish it or overwrite=True (--overwrite) to replace it"
        )
    todo = [c for c in range(grid.n_chunks) if c not in done]
    with _executor(executor, address, scheduler_file, n_workers, connect_timeout) as client:
        # 2. change: delete what a sweep wrote and is replaced, set aside what fails, record the grid
        moved = []
        for path, why in rejected:
            target = _move_aside(out, path)
            moved.append(
                {"file": path.name, "reason": why, "moved_to": str(target.relative_to(out))}
            )
        for path in drop:
            path.unlink(missing_ok=True)
        if moved:
            warnings.warn(
                f"resume of {out}: "
                + "; ".join(f"{m['file']} {m['reason']}: moved to {m['moved_to']}" for m in moved)
                + (
                    f"; {sum(1 for m in moved if _SHARD_NAME.fullmatch(m['file']))} shard(s) recomputed"
                ),
                DatasetWarning,
                stacklevel=3,
            )
        _write_json(
            out / GRID_FILE,
            {"fingerprint": fingerprint, **grid.describe(), "grid": grid.source},
            token,
        )

        # 3. compute
        t0 = time.perf_counter()
        show = sys.stderr.isatty() if progress is None else progress
        bar = _progress_bar(len(grid), show)
        counts: Counter[str] = Counter()
        for c, chunk_counts in done.items():
            start, stop = _chunk_rows(grid, c)
            bar.update(stop - start)
            counts.update(chunk_counts)
        computed_points = 0
        # shards are written on background threads while the next chunks are computed
        # (pyarrow writes without the GIL): as many writes pending as chunks in flight, so the
        # chunks that finish together at the end are written together; a write's error stops
        # the sweep at the next chunk
        writers = LOCAL_CHUNKS_IN_FLIGHT
        writer = ThreadPoolExecutor(
            max_workers=writers, thread_name_prefix="flagellum-shard-writer"
        )
        pending: deque[Future[None]] = deque()
        shown = [0]  # points of this run the bar shows

        def advance(points: int) -> None:
            # the bar moves with the points finished, within a chunk too; never back
            if points > shown[0]:
                bar.update(points - shown[0])
                shown[0] = points

        results = _run(client, grid, todo, threads, evaluator, advance)
        try:
            for chunk, table in results:
                while len(pending) >= writers or (pending and pending[0].done()):
                    pending.popleft().result()
                pending.append(writer.submit(_write_shard, out, chunk, table, token))
                statuses_here = pc.value_counts(table.column("status"))
                counts.update(
                    {str(v["values"]): int(v["counts"]) for v in statuses_here.to_pylist()}
                )
                computed_points += table.num_rows
                advance(computed_points)
                bar.set_postfix(failed=failed_points(counts), refresh=False)
            while pending:
                pending.popleft().result()
        finally:
            # the chunks in flight stop, and a write in flight finishes (or fails and removes
            # its temporary file), before the lock is released
            close = getattr(results, "close", None)
            if close is not None:
                close()
            writer.shutdown(wait=True)
            bar.close()
    elapsed = time.perf_counter() - t0
    statuses = dict(counts.most_common())
    result = SweepResult(
        output=str(out),
        rows=len(grid),
        failed=failed_points(statuses),
        chunks=grid.n_chunks,
        computed_chunks=len(todo),
        elapsed=elapsed,
        points_per_second=computed_points / elapsed if computed_points and elapsed > 0 else None,
        versions=versions(),
        statuses=statuses,
        rejected=moved,
        threads=threads,
        description=grid.description,
    )
    manifest = {
        **result.to_dict(),
        "fingerprint": fingerprint,
        "complete": True,
        "answer_statuses": list(ANSWER_STATUSES),
        "shards": [_shard(out, c).name for c in range(grid.n_chunks)],
        # {column: unit} of every shard (the field metadata too), for readers without flagellum
        "units": units(_schema(grid, dof)),
    }
    _write_json(out / MANIFEST, manifest, token)
    return result


@contextmanager
def _executor(
    executor: str,
    address: str | None,
    scheduler_file: str | None,
    n_workers: int,
    connect_timeout: float,
) -> Iterator[Any]:
    """None for the local executor, else a connected Dask client (closed on exit)."""
    if executor == "local":
        yield None
        return
    try:
        from dask.distributed import Client, LocalCluster
    except ImportError:  # pragma: no cover
        raise InvalidParameterError(
            "invalid parameter `executor` = 'dask': dask.distributed is not installed; "
            "install it with pip install './[dask]'"
        ) from None
    cluster = None
    where = (
        f"`address` = {address!r}"
        if address is not None
        else f"`scheduler_file` = {scheduler_file!r}"
    )
    try:
        if address is None and scheduler_file is None:
            cluster = LocalCluster(
                n_workers=n_workers,
                threads_per_worker=1,
                processes=True,
                dashboard_address=None,
                host="127.0.0.1",
            )
            client = Client(cluster)
        elif scheduler_file is not None:
            client = Client(scheduler_file=scheduler_file, timeout=connect_timeout)
        else:
            client = Client(address, timeout=connect_timeout)
    except ValueError as err:
        if cluster is not None:
            cluster.close()
        raise InvalidParameterError(f"invalid parameter {where}: {err}") from None
    except OSError as err:
        if cluster is not None:
            cluster.close()
        raise ConnectionError(
            f"cannot reach the Dask scheduler at {where} within {connect_timeout:g} s ({err}); "
            "check that it runs and the address, or raise connect_timeout (--connect-timeout)"
        ) from None
    try:
        yield client
    finally:
        client.close()
        if cluster is not None:
            cluster.close()


def _run(
    client: Any,
    grid: Grid,
    chunks: list[int],
    threads: int,
    evaluator: Evaluator | None,
    on_progress: Callable[[int], None] | None = None,
) -> Iterable[tuple[int, pa.Table]]:
    """The computed chunks as (chunk, table), in the order they finish; a local run also tells
    ``on_progress`` the points it has finished so far, within the chunks too (a Dask run only
    by the chunks it yields)."""
    if client is None:
        yield from _run_local(grid, chunks, threads, evaluator, on_progress)
        return
    from dask.distributed import as_completed

    key = _fingerprint(grid)
    futures = {
        client.submit(
            run_chunk,
            grid,
            c,
            threads,
            evaluator,
            retries=2,
            pure=False,
            key=f"flagellum-chunk-{key}-{c}",
        ): c
        for c in chunks
    }
    for future in as_completed(futures):
        yield futures[future], future.result()


LOCAL_CHUNKS_IN_FLIGHT = 2
"""Chunks a local sweep computes at once: the next chunk's points keep every thread busy while
the last points of a chunk finish (they share one pool of ``threads`` threads, so the machine
is not oversubscribed). The pool serves them in order: every thread takes points of the first
chunk until none is left, then of the next, so a chunk's table is built and written while the
next one is computed, and only the last chunk's remains when the points are done."""


PROGRESS_INTERVAL = 0.2
"""Seconds between two readings of the points a local sweep's chunks in flight have finished."""


def _run_local(
    grid: Grid,
    chunks: list[int],
    threads: int,
    evaluator: Evaluator | None,
    on_progress: Callable[[int], None] | None = None,
) -> Iterator[tuple[int, pa.Table]]:
    """The chunks, computed :data:`LOCAL_CHUNKS_IN_FLIGHT` at a time on worker threads, each
    yielded as soon as it is done (the next one submitted first), so that its shard is written
    while the others are computed. Every :data:`PROGRESS_INTERVAL` seconds, and before each
    chunk is yielded, ``on_progress`` gets the points finished so far (the chunks yielded and the
    finished points of those in flight). Ctrl-C reaches the main thread only: it cancels the
    chunks in flight (their points not yet started come back cancelled and are not written) and
    is re-raised."""
    finished = 0
    if evaluator is not None:
        for c in chunks:
            table = run_chunk(grid, c, threads, evaluator)
            finished += table.num_rows
            if on_progress is not None:
                on_progress(finished)
            yield c, table
        return
    if not chunks:
        return
    from flagellum import _core

    cancel = _core.BatchCancel()
    pool = ThreadPoolExecutor(
        max_workers=LOCAL_CHUNKS_IN_FLIGHT, thread_name_prefix="flagellum-chunk"
    )
    futures: dict[Future[pa.Table], tuple[int, Any]] = {}
    todo = iter(chunks)

    def submit() -> None:
        c = next(todo, None)
        if c is not None:
            progress = _core.BatchProgress()
            future = pool.submit(run_chunk, grid, c, threads, None, cancel, progress)
            futures[future] = (c, progress)

    def report() -> None:
        if on_progress is not None:
            on_progress(finished + sum(p.done for _, p in futures.values()))

    try:
        for _ in range(LOCAL_CHUNKS_IN_FLIGHT):
            submit()
        while futures:
            done, _ = wait(futures, timeout=PROGRESS_INTERVAL, return_when=FIRST_COMPLETED)
            if not done:
                report()
                continue
            for future in sorted(done, key=lambda f: futures[f][0]):
                c, _ = futures.pop(future)
                table = future.result()
                finished += table.num_rows
                submit()
                report()
                yield c, table
    except BaseException:
        # Ctrl-C, a failed chunk, or the sweep stopping early (GeneratorExit): stop the rest
        cancel.cancel()
        raise
    finally:
        pool.shutdown(wait=True, cancel_futures=True)


class _NoBar:
    def update(self, n: int) -> None:
        pass

    def set_postfix(self, **kwargs: Any) -> None:
        pass

    def close(self) -> None:
        pass


def _progress_bar(total: int, show: bool) -> Any:
    if not show:
        return _NoBar()
    from tqdm import tqdm

    return tqdm(total=total, unit="pt", file=sys.stderr, dynamic_ncols=True, desc="sweep")


# reading -----------------------------------------------------------------------------------
def read(path: str | Path) -> pa.Table:
    """Read a sweep dataset (directory) or a single Parquet file, rows in point order.

    For a dataset the ``flagellum`` schema metadata of the result also holds
    ``expected_points`` (the grid's points, from ``_grid.json``; None when unknown),
    ``present_points`` (rows read), ``complete`` (every point present; None when unknown) and
    the grid's ``description``. An incomplete dataset (an interrupted sweep) is read with a
    :class:`~flagellum.errors.DatasetWarning` that says how many points are present. A shard that cannot be read or
    comes from another grid raises :class:`InvalidParameterError` naming it."""
    p = Path(path)
    if p.is_dir():
        return _read_dataset(p)
    if p.exists():
        table = pq.read_table(p)
    else:
        raise InvalidParameterError(
            f"invalid parameter `path` = {str(p)!r}: no such file or directory"
        )
    if "point" in table.column_names:
        table = table.sort_by("point")
    return table


def _read_dataset(p: Path) -> pa.Table:
    shards = sorted(e for e in p.iterdir() if _SHARD_NAME.fullmatch(e.name) and e.is_file())
    if not shards:
        raise InvalidParameterError(
            f"invalid parameter `path` = {str(p)!r}: no part-*.parquet shards in the directory"
        )
    grid_rec, _ = _json_record(p / GRID_FILE)
    manifest, _ = _json_record(p / MANIFEST)
    expected_fp = (grid_rec or manifest or {}).get("fingerprint")
    tables: list[pa.Table] = []
    for shard in shards:
        try:
            table = pq.read_table(shard)
        except (pa.ArrowInvalid, OSError) as err:
            raise InvalidParameterError(
                f"invalid parameter `path` = {str(shard)!r}: not a readable Parquet shard "
                f"({str(err).splitlines()[0]}); rerun the sweep with --resume to recompute it"
            ) from None
        raw = (table.schema.metadata or {}).get(b"flagellum")
        try:
            fp = json.loads(raw).get("fingerprint") if raw else None
        except (ValueError, AttributeError):
            fp = None
        if expected_fp is None and not tables:
            expected_fp = fp
        if fp != expected_fp:
            raise InvalidParameterError(
                f"invalid parameter `path` = {str(shard)!r}: a shard of another grid (fingerprint "
                f"{fp}, the dataset's {expected_fp}); rerun the sweep with --resume to recompute it"
            )
        tables.append(table)
    try:
        table = pa.concat_tables(tables)
    except pa.ArrowInvalid as err:
        raise InvalidParameterError(
            f"invalid parameter `path` = {str(p)!r}: its shards have different columns "
            f"({str(err).splitlines()[0]})"
        ) from None
    if "point" in table.column_names:
        table = table.sort_by("point")
    record = grid_rec or manifest or {}
    expected = record.get("points", record.get("rows"))
    expected = expected if isinstance(expected, int) and not isinstance(expected, bool) else None
    present = table.num_rows
    complete = None if expected is None else present == expected
    raw = (table.schema.metadata or {}).get(b"flagellum")
    try:
        meta = json.loads(raw) if raw else {}
    except ValueError:
        meta = {}
    if isinstance(meta, dict):
        meta.update(
            expected_points=expected,
            present_points=present,
            complete=complete,
            description=record.get("description", ""),
        )
        table = table.replace_schema_metadata(
            {**(table.schema.metadata or {}), b"flagellum": json.dumps(meta, default=str)}
        )
    if complete is None:
        warnings.warn(
            f"the dataset {p} has no _grid.json: {present} points are present, and without the "
            "grid's size it cannot tell whether the sweep finished",
            DatasetWarning,
            stacklevel=3,
        )
    elif not complete:
        warnings.warn(
            f"the dataset {p} is incomplete: {present} of the grid's {expected} points are present "
            "(the sweep was interrupted or still runs); finish it with `flagellum sweep GRID -o "
            f"{p} --resume`",
            DatasetWarning,
            stacklevel=3,
        )
    return table


def metadata(table_or_path: pa.Table | str | Path) -> Mapping[str, Any]:
    """The ``flagellum`` schema metadata of a dataset or table."""
    table = table_or_path if isinstance(table_or_path, pa.Table) else read(table_or_path)
    raw = (table.schema.metadata or {}).get(b"flagellum")
    return json.loads(raw) if raw else {}
