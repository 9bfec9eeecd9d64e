"""Transient simulation of a lumped-link tail (SPEC §2–§5).

:func:`simulate` integrates the inertialess balance of the body, crank and N links in Stokes flow
from the start position and returns the time series and a steady summary over the last full
revolution. Runs that fail (step-size underflow, non-finite state, wall contact) return a
``status`` and a ``message`` instead of numbers.
"""

from __future__ import annotations

import functools
import json
import os
import secrets
import stat
import warnings
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field
from os import PathLike
from pathlib import Path
from types import TracebackType
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from flagellum import _core
from flagellum._tables import arrow_table
from flagellum.errors import InternalError, InvalidParameterError, ValidityWarning
from flagellum.fields import resolve_overrides
from flagellum.model import Model, preset_names

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = ["OutputFile", "WriteError", "Summary", "Simulation", "simulate", "resolve_model"]

FloatArray = npt.NDArray[np.float64]


def fields_from_core(cls: type, data: Mapping[str, Any], what: str) -> dict[str, Any]:
    """The keyword arguments of dataclass ``cls`` from a result of the core.

    A key the core sends without a field here goes to ``extra`` (never silently dropped; the
    tests require ``extra`` to stay empty, so a new core output gets its field); a field the core
    did not send is a mismatch between the core and this package (:class:`InternalError`), not a
    default that would pass for a result.
    """
    names = _field_names(cls)
    try:
        kwargs = {n: data[n] for n in names}
    except KeyError:
        missing = [n for n in names if n not in data]
        raise InternalError(
            f"the core's {what} lacks {', '.join(missing)}: the installed extension flagellum._core does not "
            "match this flagellum package; reinstall both from one build"
        ) from None
    # every field is there: any further key is an output without a field
    kwargs["extra"] = (
        {k: v for k, v in data.items() if k not in kwargs} if len(data) > len(names) else {}
    )
    return kwargs


@functools.cache
def _field_names(cls: type) -> tuple[str, ...]:
    return tuple(n for n in cls.__dataclass_fields__ if n != "extra")  # type: ignore[attr-defined]


class WriteError(OSError):
    """Writing a result failed (a full disk, a lost device): ``filename`` is the destination,
    ``strerror`` the reason. A regular file destination is left as it was."""

    def __str__(self) -> str:
        return f"cannot write {self.filename!r}: {self.strerror}"


class OutputFile:
    """A file destination checked before a computation and written after it.

    The check refuses a directory, a missing or non-folder parent and an unwritable folder or
    file (:class:`InvalidParameterError` naming ``name``), so that a long computation does not
    end in a failed write. A regular file is written to a new file beside it and renamed over it
    only once complete, so a failed write (a full disk) leaves the old file as it was and no
    partial file; an existing device or pipe (``/dev/null``) is written directly and never
    removed. A failed write raises :class:`WriteError` (an :class:`OSError`) naming the
    destination.

    >>> with OutputFile("run.parquet") as out:          # doctest: +SKIP
    ...     result = compute()
    ...     out.write(lambda f: result.save(f), binary_file=True)
    """

    def __init__(self, path: str | PathLike[str], name: str = "path") -> None:
        if not isinstance(path, (str, PathLike)) or not str(path):
            raise InvalidParameterError(
                f"invalid parameter `{name}` = {path!r}: expected a file path"
            )
        self.path = Path(path)
        self.name = name
        self._temp: Path | None = None
        self._done = False
        where = f"invalid parameter `{name}` = {str(self.path)!r}"
        real = Path(os.path.realpath(self.path))
        try:
            st: os.stat_result | None = real.stat()
        except FileNotFoundError:
            st = None
        except OSError as err:
            raise InvalidParameterError(
                f"{where}: cannot reach it ({err.strerror or err})"
            ) from None
        if st is not None and stat.S_ISDIR(st.st_mode):
            raise InvalidParameterError(f"{where}: a directory; give the path of a file to write")
        self._device = st is not None and not stat.S_ISREG(st.st_mode)
        if self._device:
            if not os.access(real, os.W_OK):
                raise InvalidParameterError(f"{where}: not writable")
            self._target = self.path  # written through the name given (a link keeps its suffix)
            return
        folder = real.parent
        if not folder.exists():
            raise InvalidParameterError(
                f"{where}: the folder {str(folder)!r} does not exist; create it first or choose another path"
            )
        if not folder.is_dir():
            raise InvalidParameterError(f"{where}: {str(folder)!r} is not a folder")
        if st is not None and not os.access(real, os.W_OK):
            raise InvalidParameterError(f"{where}: the file exists and is not writable")
        self._target = real
        # the probe is the new file itself: it proves the folder writable (access() does not for
        # root, nor on a read-only file system)
        temp = folder / f".{real.name}.{secrets.token_hex(4)}{real.suffix}"
        try:
            fd = os.open(temp, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o666)
        except OSError as err:
            raise InvalidParameterError(
                f"{where}: cannot write in the folder {str(folder)!r} ({err.strerror or err})"
            ) from None
        os.close(fd)
        self._temp = temp

    def write(self, writer: Callable[[Any], None], *, binary_file: bool = False) -> Path:
        """Call ``writer`` with the place to write (a path string, or with ``binary_file`` an
        open binary file) and put the result in place; returns the destination path."""
        if self._done:
            raise InternalError(f"{self.path} is already written")
        place = self._target if self._temp is None else self._temp
        try:
            if binary_file:
                with open(place, "wb") as f:
                    writer(f)
                    f.flush()
                    if self._temp is not None:
                        os.fsync(f.fileno())
            else:
                writer(str(place))
                if self._temp is not None:
                    with open(place, "rb+") as f:
                        os.fsync(f.fileno())
            if self._temp is not None:
                if self._target.exists():
                    _copy_mode(self._target, self._temp)
                os.replace(self._temp, self._target)
                self._temp = None
        except OSError as err:
            self.discard()
            raise WriteError(err.errno, err.strerror or str(err), str(self.path)) from None
        except BaseException:
            self.discard()
            raise
        self._done = True
        return self.path

    def discard(self) -> None:
        """Remove the unfinished new file (the one this object created); the destination stays."""
        if self._temp is not None:
            try:
                self._temp.unlink()
            except FileNotFoundError:
                pass
            self._temp = None

    def __enter__(self) -> OutputFile:
        return self

    def __exit__(
        self,
        kind: type[BaseException] | None,
        value: BaseException | None,
        tb: TracebackType | None,
    ) -> None:
        self.discard()


def _copy_mode(source: Path, dest: Path) -> None:
    try:
        os.chmod(dest, stat.S_IMODE(source.stat().st_mode))
    except OSError:
        pass


def write_parquet(table: Any, path: str | PathLike[str], name: str = "path") -> Path:
    """Write an Arrow table to a Parquet file through :class:`OutputFile` (pyarrow removes the
    file it was given when a write fails, which must never be the user's file or a device)."""
    import pyarrow.parquet as pq

    with OutputFile(path, name) as out:
        return out.write(lambda f: pq.write_table(table, f), binary_file=True)


@dataclass(frozen=True)
class Summary:
    """Steady summary of a run: means over the last full revolution (SI, rad).

    Attributes
    ----------
    propulsive_force : float
        Axial force of the fluid on the tail toward the body [N]; positive = forward push.
    motor_torque : float
        Torque the motor applies to the tail [N·m].
    motor_rate : float
        Mean motor rate relative to the body [rad/s]: the prescribed ω of a rate drive, the
        operating rate of a torque or motor drive (``drive.mode``).
    drive_power : float
        Mean power the drive draws [W]: Tθ̇ for a rate or torque drive, the motor's electrical
        input T_m·ω₀ for a motor drive (docs/drive.md).
    motor_efficiency : float or None
        Mechanical efficiency of motor and gearhead, mean Tθ̇ over ``drive_power`` [-]; None
        unless ``drive.mode = "motor"``.
    lateral_force : float
        Magnitude of the fluid force on the tail across the axis [N].
    swimming_speed : float
        Body speed forward [m/s] (2 DOF along the axis, 6 DOF along the screw axis; 0 at 0 DOF).
    body_rotation_rate : float
        Counter-rotation rate of the body [rad/s] (0 at 0 DOF).
    efficiency : float
        η = F_R·U/(M_R·ω) with F_R = 6πμRU, M_R = 8πμR³Ω [-] (0 at 0 DOF).
    joint_angles : list of float
        Final joint coordinates [rad].
    helix_error : float
        RMS relative deviation of the final bending angles from the design deflections [-].
    revolutions_to_steady : float or None
        Revolutions until every joint angle stays within the steady tolerance; None if never.
    wall_time : float
        Seconds spent solving (model set-up excluded).
    reynolds_number, stokes_number : float
        Filament Reynolds number 2ρ_f|ω|bαa/μ and Stokes number ρ_s|ω|a²/μ of the run [-].
    """

    propulsive_force: float
    motor_torque: float
    lateral_force: float
    swimming_speed: float
    body_rotation_rate: float
    efficiency: float
    joint_angles: list[float]
    helix_error: float
    revolutions_to_steady: float | None
    wall_time: float
    motor_rate: float = 0.0
    drive_power: float = 0.0
    motor_efficiency: float | None = None
    body_drag_force: float = 0.0
    body_drag_torque: float = 0.0
    travel_direction: list[float] | None = None
    reynolds_number: float = 0.0
    stokes_number: float = 0.0
    extra: dict[str, Any] = field(default_factory=dict)
    """Outputs of the core that this version has no field for (kept, not dropped)."""

    @classmethod
    def _from_core(cls, data: Mapping[str, Any]) -> Summary:
        return cls(**fields_from_core(cls, data, "simulation summary"))

    def to_dict(self) -> dict[str, Any]:
        """Plain dict (outputs without a field of their own at the top level too)."""
        d = asdict(self)
        d.update(d.pop("extra"))
        return d


def _angle_lists(angles: np.ndarray) -> pa.Array:
    """Rows of joint angles [rad] as a ``list<float64>`` column (a NaN is a null element)."""
    import pyarrow as pa

    flat = np.ascontiguousarray(angles, dtype=float).reshape(-1)
    values = pa.array(flat, type=pa.float64(), from_pandas=True)
    width = angles.shape[1] if angles.ndim == 2 else 0
    offsets = pa.array(np.arange(angles.shape[0] + 1, dtype=np.int32) * width, type=pa.int32())
    return pa.ListArray.from_arrays(offsets, values)


FINISHED_STATUSES: tuple[str, ...] = ("ok", "not_steady", "stalled")
"""The statuses of a transient that reached its end time (:attr:`Simulation.finished`)."""


@dataclass(frozen=True)
class Simulation:
    """Time series and summary of one run.

    Arrays (n output times): ``time`` [s], ``motor_angle`` [rad], ``joint_angles`` (n × joint
    coordinates) [rad], ``link_points`` (n × (N+2) × 3, crank base, crank end and link ends) [m],
    ``body_position`` (n × 3) [m], ``body_orientation`` (n × 4 unit quaternion w, x, y, z),
    ``propulsive_force`` [N], ``lateral_force`` [N], ``motor_torque`` [N·m], ``motor_rate``
    [rad/s] (prescribed, or the output of a torque or motor drive), ``swimming_speed`` [m/s],
    ``body_rotation_rate`` [rad/s].
    """

    time: FloatArray
    motor_angle: FloatArray
    joint_angles: FloatArray
    link_points: FloatArray
    body_position: FloatArray
    body_orientation: FloatArray
    propulsive_force: FloatArray
    lateral_force: FloatArray
    motor_torque: FloatArray
    motor_rate: FloatArray
    swimming_speed: FloatArray
    body_rotation_rate: FloatArray
    summary: Summary
    stats: dict[str, int]
    status: str
    message: str
    model: Model
    warnings: list[str] = field(default_factory=list)
    extra: dict[str, Any] = field(default_factory=dict)
    """Outputs of the core that this version has no field for (kept, not dropped)."""

    @property
    def ok(self) -> bool:
        """True when the run finished and settled (status ``ok``): the summary is a steady one."""
        return self.status == "ok"

    @property
    def finished(self) -> bool:
        """True when the run reached its end time: status ``ok``, ``not_steady`` (the motion
        had not settled, or the run is shorter than a revolution) or ``stalled`` (a torque-driven
        motor came to a stop); the time series is complete."""
        return self.status in FINISHED_STATUSES

    def to_arrow(self) -> pa.Table:
        """The time series as an Arrow table (one row per output time), with units in the
        field metadata and the model, summary and status in the schema metadata."""
        cols: dict[str, Any] = {
            "time": self.time,
            "motor_angle": self.motor_angle,
        }
        # one list per row [rad], the same shape as in sweeps and branches
        cols["joint_angles"] = _angle_lists(self.joint_angles)
        for k, axis in enumerate("xyz"):
            cols[f"body_position_{axis}"] = self.body_position[:, k]
        for k, comp in enumerate("wxyz"):
            cols[f"body_orientation_{comp}"] = self.body_orientation[:, k]
        for name in (
            "propulsive_force",
            "lateral_force",
            "motor_torque",
            "motor_rate",
            "swimming_speed",
            "body_rotation_rate",
        ):
            cols[name] = getattr(self, name)
        for p in range(self.link_points.shape[1]):
            for k, axis in enumerate("xyz"):
                cols[f"point_{p}_{axis}"] = self.link_points[:, p, k]
        meta = {
            "kind": "simulation",
            "model": self.model.to_dict(),
            "summary": self.summary.to_dict(),
            "status": self.status,
            "message": self.message,
            "stats": self.stats,
        }
        return arrow_table(cols, meta)

    def to_pandas(self) -> pd.DataFrame:
        """The time series as a pandas DataFrame."""
        return self.to_arrow().to_pandas()

    def to_parquet(self, path: str | PathLike[str]) -> None:
        """Write the time series (with metadata) to a Parquet file (whole or not at all: a
        failed write leaves no partial file; see :class:`OutputFile`)."""
        write_parquet(self.to_arrow(), path)


def resolve_model(
    model: Model | str | Mapping[str, Any], overrides: Mapping[str, Any] | None = None
) -> Model:
    """A :class:`Model` from a model, a preset name / TOML path, or a dict, with overrides by path."""
    if isinstance(model, Model):
        m = model
    elif isinstance(model, (str, PathLike)):
        m = Model.load(model)
    elif isinstance(model, Mapping):
        m = Model.from_dict(model)
    else:
        raise InvalidParameterError(
            f"invalid parameter `model` = {model!r} (a {type(model).__name__}): expected a Model, a preset name "
            f"({', '.join(preset_names())}), the path of a TOML model file, or a dict of model fields"
        )
    changes = {k: v for k, v in (overrides or {}).items() if v is not None}
    return m.replace(changes) if changes else m


def simulate(
    model: Model | str | Mapping[str, Any] = "thesis-flex",
    *,
    dof: int | None = None,
    omega: float | None = None,
    revolutions: float | None = None,
    **overrides: Any,
) -> Simulation:
    """Integrate one model from its start position.

    Parameters
    ----------
    model : Model, str or dict
        A model, a preset name (``thesis-flex``, ``thesis-rigid``, ...) or a TOML path.
    dof : {0, 2, 6}, optional
        Body freedom: 0 held, 2 along and about the axis, 6 free.
    omega : float, optional
        Motor rate [rad/s] (``drive.omega``).
    revolutions : float, optional
        Length of the run in motor revolutions (``solver.revolutions``).
    **overrides
        Further fields: the command line's shortcuts (``n_links``, ``taper``, ``drag``,
        ``application``, ``hydrodynamics``; :data:`flagellum.fields.SHORTCUTS`) or any field by
        dotted path with ``__`` for the dots, e.g. ``tail__stiffness_scale=2``. An unknown
        keyword is refused with the closest form that works.

    Returns
    -------
    Simulation
        Check ``status`` (``ok``, ``not_steady``, ``step_underflow``, ``non_finite``,
        ``max_steps``, ``wall_contact``) before using the numbers.

    Warns
    -----
    ValidityWarning
        For inputs near a model's limits (Cox drag with L/a < 10, ω above the low-Re limit).
    """
    changes: dict[str, Any] = {"dof": dof, "drive.omega": omega, "solver.revolutions": revolutions}
    changes.update(resolve_overrides(overrides))
    m = resolve_model(model, changes)
    raw = _core.simulate(m.core)
    for w in raw["warnings"]:
        warnings.warn(w, ValidityWarning, stacklevel=2)
    return _simulation_from_core(raw, m)


def _simulation_from_core(raw: Mapping[str, Any], m: Model) -> Simulation:
    data = dict(raw)
    data["summary"] = Summary._from_core(json.loads(raw["summary"]))
    data["stats"] = json.loads(raw["stats"])
    data["warnings"] = list(raw["warnings"])
    data["model"] = m
    return Simulation(**fields_from_core(Simulation, data, "simulation"))
