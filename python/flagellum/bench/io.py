"""Reading bench records and the run manifest, with checks that name the file and the problem.

A run directory holds one file per run (CSV or Parquet) and a manifest (``manifest.csv`` or
``manifest.parquet``) with one row per run. See ``docs/bench.md`` for the columns.
"""

from __future__ import annotations

import json
import math
from collections.abc import Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import pyarrow as pa

from flagellum.errors import InvalidParameterError

__all__ = [
    "RECORD_KINDS",
    "STANDARD_GRAVITY",
    "BadFile",
    "BenchDataError",
    "Manifest",
    "ManifestEntry",
    "Record",
    "describe_table",
    "read_manifest",
    "read_record",
    "write_table",
]

FloatArray = npt.NDArray[np.float64]

STANDARD_GRAVITY = 9.80665
"""g [m/s²] used to turn known masses into tip loads."""

RECORD_KINDS: tuple[str, ...] = ("beam", "thrust", "torque")
"""Values of the manifest's ``kind`` column."""

REQUIRED_COLUMNS: dict[str, tuple[str, ...]] = {
    "beam": ("time", "force"),
    "thrust": ("time", "force"),
    "torque": ("time", "voltage"),
}
"""Columns each kind of record must have (time [s], force [N], voltage [V])."""

MIN_SAMPLES = 20


class BenchDataError(InvalidParameterError):
    """A bench file is unusable: the message starts with the file and says what is wrong.

    Attributes
    ----------
    path : str
        The offending file.
    problem : str
        What is wrong with it.
    """

    def __init__(self, path: str | Path, problem: str) -> None:
        super().__init__(f"{path}: {problem}")
        self.path = str(path)
        self.problem = problem


@dataclass(frozen=True)
class BadFile:
    """A file a batch could not use.

    Attributes
    ----------
    path : str
        The file.
    problem : str
        Why it was skipped.
    """

    path: str
    problem: str

    def to_dict(self) -> dict[str, str]:
        """``{"file": ..., "problem": ...}``."""
        return {"file": self.path, "problem": self.problem}


@dataclass(frozen=True)
class Record:
    """One bench record.

    Attributes
    ----------
    path : str
        Where it was read from ("" for in-memory records).
    time : ndarray
        Sample times [s], strictly increasing.
    columns : dict of str to ndarray
        The other numeric columns, e.g. ``force`` [N], ``voltage`` [V], ``motor_speed_rpm`` [rpm].
    """

    path: str
    time: FloatArray
    columns: dict[str, FloatArray] = field(default_factory=dict)

    def __getitem__(self, name: str) -> FloatArray:
        if name == "time":
            return self.time
        return self.columns[name]

    def __contains__(self, name: object) -> bool:
        return name == "time" or name in self.columns

    @property
    def sample_interval(self) -> float:
        """Median sample spacing [s]."""
        return float(np.median(np.diff(self.time)))


def _read_table(path: Path) -> pa.Table:
    suffix = path.suffix.lower()
    if not path.is_file():
        raise BenchDataError(path, "file not found")
    try:
        if suffix == ".csv":
            import pyarrow.csv as pacsv

            return pacsv.read_csv(path)
        if suffix in (".parquet", ".pq"):
            import pyarrow.parquet as pq

            return pq.read_table(path)
    except (pa.ArrowException, OSError) as err:
        raise BenchDataError(path, f"cannot be read as {suffix[1:]}: {err}") from None
    raise BenchDataError(path, f"unknown format {suffix!r}: expected .csv or .parquet")


TABLE_SUFFIXES = (".parquet", ".pq", ".csv")
"""Suffixes of the tables the bench pipeline reads and writes."""

_TABLE_KINDS = {
    "bench.thrust": "a thrust results table (`flagellum bench thrust`)",
    "bench.torque": "a torque results table (`flagellum bench torque`)",
    "bench.fits": "a table of fits (`flagellum bench fit --output`)",
    "bench.compare": "a comparison table",
    "bench.beam": "a table of beam plateau points",
    "bench.synth": "a synthetic bench's truth table",
}


def describe_table(table: pa.Table) -> str:
    """What a table is, from the metadata flagellum writes, for error messages."""
    raw = (table.schema.metadata or {}).get(b"flagellum")
    info: Any = None
    if raw:
        try:
            info = json.loads(raw)
        except (ValueError, UnicodeDecodeError):
            info = None
    if isinstance(info, dict):
        if info.get("kind") == "sweep":
            return f"a sweep dataset shard (`flagellum sweep`, mode {info.get('mode', '?')})"
        model = info.get("model")
        if isinstance(model, str) and model:
            return _TABLE_KINDS.get(model, f"a flagellum {model} table")
    names = table.column_names
    shown = ", ".join(names[:10]) + (", ..." if len(names) > 10 else "")
    return f"a table with {table.num_rows} row(s) and columns [{shown}]"


def _numeric_column(path: Path, table: pa.Table, name: str) -> FloatArray:
    column = table.column(name)
    if not (pa.types.is_integer(column.type) or pa.types.is_floating(column.type)):
        raise BenchDataError(path, f"column {name!r} is not numeric (type {column.type})")
    values = column.to_numpy(zero_copy_only=False).astype(np.float64)
    return np.asarray(values, dtype=np.float64)


def check_record(
    path: str | Path,
    time: npt.ArrayLike,
    columns: Mapping[str, npt.ArrayLike],
    required: Sequence[str] = (),
) -> Record:
    """Validate arrays as a record (finite, equal length, time strictly increasing).

    Raises
    ------
    BenchDataError
        Naming ``path`` and the problem.
    """
    t = np.asarray(time, dtype=np.float64)
    cols = {k: np.asarray(v, dtype=np.float64) for k, v in columns.items()}
    missing = [c for c in required if c != "time" and c not in cols]
    if missing:
        raise BenchDataError(path, f"missing column(s) {missing}; found {['time', *cols]}")
    if t.ndim != 1 or t.size < MIN_SAMPLES:
        raise BenchDataError(path, f"has {t.size} samples; at least {MIN_SAMPLES} are needed")
    for name, values in {"time": t, **cols}.items():
        if values.shape != t.shape:
            raise BenchDataError(
                path, f"column {name!r} has {values.size} values, time has {t.size}"
            )
        bad = np.flatnonzero(~np.isfinite(values))
        if bad.size and (name == "time" or name in required):
            raise BenchDataError(
                path,
                f"column {name!r} has {bad.size} missing or non-finite value(s), "
                f"first at row {int(bad[0])}",
            )
    steps = np.diff(t)
    if np.any(steps <= 0):
        row = int(np.flatnonzero(steps <= 0)[0]) + 1
        raise BenchDataError(
            path,
            f"time is not strictly increasing: row {row} has t = {t[row]:.6g} s after "
            f"t = {t[row - 1]:.6g} s",
        )
    return Record(str(path), t, cols)


def read_record(path: str | Path, required: Sequence[str] = ("time", "force")) -> Record:
    """Read one record (CSV or Parquet) and check its columns.

    Parameters
    ----------
    path : str or Path
        The file.
    required : sequence of str
        Columns that must be present, numeric and finite (``time`` always is).

    Returns
    -------
    Record
        Time [s] and every numeric column.

    Raises
    ------
    BenchDataError
        Missing file or columns, non-numeric or non-finite values, time not strictly increasing.
    """
    p = Path(path)
    table = _read_table(p)
    names = table.column_names
    missing = [c for c in ("time", *required) if c not in names]
    if missing:
        raise BenchDataError(
            p,
            f"missing column(s) {sorted(set(missing))}; found {names} "
            f"(it is {describe_table(table)}, not a bench record)",
        )
    if table.num_rows < MIN_SAMPLES:
        raise BenchDataError(p, f"has {table.num_rows} samples; at least {MIN_SAMPLES} are needed")
    time = _numeric_column(p, table, "time")
    columns: dict[str, FloatArray] = {}
    for name in names:
        if name == "time":
            continue
        column = table.column(name)
        if pa.types.is_integer(column.type) or pa.types.is_floating(column.type):
            columns[name] = _numeric_column(p, table, name)
        elif name in required:
            raise BenchDataError(p, f"column {name!r} is not numeric (type {column.type})")
    return check_record(p, time, columns, required)


@dataclass(frozen=True)
class ManifestEntry:
    """One row of the manifest.

    Attributes
    ----------
    file : Path
        The record (resolved against the run directory).
    kind : str
        ``beam``, ``thrust`` or ``torque``.
    tail : str
        Tail configuration (``none`` for the no-tail torque baseline).
    bench : str
        Bench identifier ("" when not given).
    mass : float
        Known mass placed on the beam [kg] (beam records; NaN otherwise).
    speed_setpoint_rpm : float
        Motor speed set-point [rpm] (NaN when not given).
    motor_speed_rpm : float
        Recorded actual motor speed [rpm] (NaN when not given).
    nominal_voltage : float
        Hand-read nominal resistor voltage [V] for torque runs (NaN: take it from the record).
    transitions : tuple of float or None
        Override of the transition times A, B, C, D [s] of a thrust run.
    """

    file: Path
    kind: str
    tail: str = ""
    bench: str = ""
    mass: float = math.nan
    speed_setpoint_rpm: float = math.nan
    motor_speed_rpm: float = math.nan
    nominal_voltage: float = math.nan
    transitions: tuple[float, float, float, float] | None = None

    @property
    def name(self) -> str:
        """The file's path as written in reports."""
        return str(self.file)


@dataclass(frozen=True)
class Manifest:
    """The runs of a directory.

    Attributes
    ----------
    path : Path
        The manifest file.
    entries : tuple of ManifestEntry
        Rows whose own fields are valid.
    bad : tuple of BadFile
        Rows that cannot be used (e.g. a beam row without a mass).
    """

    path: Path
    entries: tuple[ManifestEntry, ...]
    bad: tuple[BadFile, ...] = ()

    def of_kind(self, kind: str) -> tuple[list[ManifestEntry], list[BadFile]]:
        """Entries of one kind and the bad rows that claimed that kind."""
        return [e for e in self.entries if e.kind == kind], [
            b for b in self.bad if b.problem.startswith(f"[{kind}]")
        ]


MANIFEST_NAMES = ("manifest.csv", "manifest.parquet")


def _cell(row: Mapping[str, Any], name: str) -> Any:
    value = row.get(name)
    if value is None:
        return None
    if isinstance(value, float) and math.isnan(value):
        return None
    if isinstance(value, str) and value.strip() == "":
        return None
    return value


def _float_cell(row: Mapping[str, Any], name: str) -> float:
    value = _cell(row, name)
    if value is None:
        return math.nan
    try:
        return float(value)
    except (TypeError, ValueError):
        raise ValueError(f"column {name!r} is {value!r}, not a number") from None


def read_manifest(runs: str | Path) -> Manifest:
    """Read ``manifest.csv`` or ``manifest.parquet`` of a run directory (or the file itself).

    Required columns: ``file`` and ``kind``; optional ``tail``, ``bench``, ``mass`` [kg],
    ``speed_setpoint_rpm``, ``motor_speed_rpm``, ``nominal_voltage`` [V] and ``t_a``, ``t_b``,
    ``t_c``, ``t_d`` [s] (overrides of a thrust run's transition points).

    Raises
    ------
    BenchDataError
        When there is no manifest or it lacks the required columns.
    """
    p = Path(runs)
    if p.is_dir():
        found = [p / n for n in MANIFEST_NAMES if (p / n).is_file()]
        if not found:
            raise BenchDataError(p, f"no manifest: expected one of {list(MANIFEST_NAMES)}")
        p = found[0]
    table = _read_table(p)
    missing = [c for c in ("file", "kind") if c not in table.column_names]
    if missing:
        raise BenchDataError(
            p,
            f"not a manifest: it lacks column(s) {missing} (it is "
            f"{describe_table(table)}); see docs/bench.md for the manifest's "
            "columns",
        )
    base = p.parent
    entries: list[ManifestEntry] = []
    bad: list[BadFile] = []
    for index, row in enumerate(table.to_pylist()):
        file_cell = _cell(row, "file")
        kind = str(_cell(row, "kind") or "").strip().lower()
        where = str(base / str(file_cell)) if file_cell else f"{p} row {index + 1}"
        try:
            if kind not in RECORD_KINDS:
                raise ValueError(f"kind {kind!r} is not one of {list(RECORD_KINDS)}")
            nominal = _float_cell(row, "nominal_voltage")
            if file_cell is None and not (kind == "torque" and math.isfinite(nominal)):
                raise ValueError("no file given")
            times = [_float_cell(row, c) for c in ("t_a", "t_b", "t_c", "t_d")]
            transitions = None
            if any(math.isfinite(v) for v in times):
                if not all(math.isfinite(v) for v in times) or not times == sorted(times):
                    raise ValueError(
                        f"transition overrides t_a..t_d = {times} must be four increasing times [s]"
                    )
                transitions = (times[0], times[1], times[2], times[3])
            mass = _float_cell(row, "mass")
            if kind == "beam" and not (math.isfinite(mass) and mass >= 0):
                raise ValueError(
                    f"beam record needs a known mass >= 0 [kg], got {row.get('mass')!r}"
                )
            entry = ManifestEntry(
                file=base / str(file_cell) if file_cell is not None else Path(where),
                kind=kind,
                tail=str(_cell(row, "tail") or ""),
                bench=str(_cell(row, "bench") or ""),
                mass=mass,
                speed_setpoint_rpm=_float_cell(row, "speed_setpoint_rpm"),
                motor_speed_rpm=_float_cell(row, "motor_speed_rpm"),
                nominal_voltage=nominal,
                transitions=transitions,
            )
        except ValueError as err:
            bad.append(BadFile(where, f"[{kind or '?'}] manifest: {err}"))
            continue
        entries.append(entry)
    return Manifest(p, tuple(entries), tuple(bad))


def strip_kind(bad: Iterable[BadFile]) -> list[BadFile]:
    """Drop the ``[kind]`` tag the manifest reader puts on bad rows."""
    out = []
    for b in bad:
        problem = b.problem.split("] ", 1)[1] if b.problem.startswith("[") else b.problem
        out.append(BadFile(b.path, problem))
    return out


def _output_directory(p: Path) -> None:
    """Create ``p``'s directory, or a :class:`BenchDataError` when a file stands in the way."""
    for parent in (p.parent, *p.parent.parents):
        if parent.exists():
            if not parent.is_dir():
                raise BenchDataError(p, f"cannot be written: {parent} is a file, not a directory")
            break
    if p.is_dir():
        raise BenchDataError(p, "cannot be written: it is a directory; give a file name")
    p.parent.mkdir(parents=True, exist_ok=True)


def write_table(table: pa.Table, path: str | Path) -> Path:
    """Write an Arrow table as Parquet (``.parquet``, ``.pq``) or CSV (``.csv``).

    Raises
    ------
    InvalidParameterError
        For another suffix (nothing is written).
    """
    p = Path(path)
    check_table_suffix(p)
    _output_directory(p)
    # through OutputFile: a new file beside the target renamed over it when complete, so that a
    # failed write (pyarrow removes the file it was writing) never takes the user's file or a device
    from flagellum.simulation import OutputFile

    try:
        with OutputFile(p, "output") as out:
            if p.suffix.lower() == ".csv":
                import pyarrow.csv as pacsv

                out.write(lambda f: pacsv.write_csv(table, f), binary_file=True)
            else:
                import pyarrow.parquet as pq

                out.write(lambda f: pq.write_table(table, f), binary_file=True)
    except OSError as err:
        raise _write_failure(err, p) from None
    return p


def _write_failure(err: OSError, p: Path) -> OSError:
    """The same failure, with the file named (a failed write often names none)."""
    if err.filename:
        return err
    return OSError(err.errno, f"cannot be written: {err.strerror or err}", str(p))


def check_table_suffix(path: str | Path, parameter: str = "output") -> Path:
    """``path`` if it names a Parquet or CSV file, else :class:`InvalidParameterError`."""
    p = Path(path)
    if p.suffix.lower() not in TABLE_SUFFIXES:
        raise InvalidParameterError(
            f"invalid parameter `{parameter}` = {str(p)!r}: a table is written as Parquet or CSV, "
            f"so the file name must end in one of {list(TABLE_SUFFIXES)}"
        )
    return p


def read_results(path: str | Path) -> pa.Table:
    """Read a results table written by :func:`write_table` (Parquet or CSV)."""
    return _read_table(Path(path))


def json_dump(data: Mapping[str, Any], path: str | Path) -> Path:
    """Write JSON with non-finite numbers as null."""

    def clean(v: Any) -> Any:
        if isinstance(v, dict):
            return {k: clean(x) for k, x in v.items()}
        if isinstance(v, (list, tuple)):
            return [clean(x) for x in v]
        if isinstance(v, (np.floating, np.integer)):
            v = v.item()
        if isinstance(v, float) and not math.isfinite(v):
            return None
        return v

    p = Path(path)
    _output_directory(p)
    try:
        p.write_text(json.dumps(clean(dict(data)), indent=1))
    except OSError as err:
        raise _write_failure(err, p) from None
    return p
