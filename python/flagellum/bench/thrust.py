"""Thrust runs (thesis §5.3.2, eqs 5.6, 5.7, 5.15, 5.16).

A record of load-cell force with the motor off → on → off is smoothed (100-point moving average),
its four transition points A–D are found by change-point detection (:func:`detect_thrust_segments`;
overridable), the three steady segments are averaged, and

    F_R0B = c₁·(mean(F̄_off,before, F̄_off,after) − F̄_on)          (eq 5.15; c₀ cancels)
    F_R0A = F_R0B / (F_B/F_A),  ω_A = rpm/60/G_r/(ω_B/ω_A)·2π        (eqs 5.7, 5.16)

The uncertainty combines the autocorrelation-corrected standard errors of the three segment means, the slope
uncertainty of the beam line and (for the thesis's plain mean of the two "off" segments) the bias
an estimated linear drift would leave; the expanded uncertainty uses a Student-t factor with
Welch–Satterthwaite degrees of freedom (95 %).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any, Literal

import numpy as np
import numpy.typing as npt

from flagellum.bench._stats import CONFIDENCE, coverage_factor, welch_satterthwaite
from flagellum.bench._units import bench_table
from flagellum.bench.beam import BeamCharacterization, load_beam
from flagellum.bench.io import (
    BadFile,
    BenchDataError,
    ManifestEntry,
    Record,
    check_record,
    read_manifest,
    read_record,
    strip_kind,
    write_table,
)
from flagellum.bench.segments import (
    SegmentMean,
    block_means,
    detect_motor_on,
    mean_with_uncertainty,
    moving_average,
    refine_step,
    robust_noise_std,
    settling_index,
    steady_level,
)
from flagellum.design import TELLUS_100, WATER, Fluid
from flagellum.errors import InvalidParameterError
from flagellum.similitude import BENCH_GEAR_RATIO, motor_speed_to_omega, similitude

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = [
    "ThrustResults",
    "ThrustRun",
    "ThrustSegments",
    "analyze_thrust_record",
    "detect_thrust_segments",
    "segments_from_times",
    "thrust_record",
    "thrust_runs",
]

Baseline = Literal["mean", "interpolated"]
FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class ThrustSegments:
    """The transition points of a thrust run (thesis §5.3.2).

    Samples ``[0, index_a)`` are the first "motor off" stage, ``[index_b, index_c)`` the steady
    "motor on" stage and ``[index_d, n)`` the steady second "motor off" stage.

    Attributes
    ----------
    index_a, index_b, index_c, index_d : int
        Sample indices of A (end of first off), B (end of the on transient), C (end of on) and
        D (end of the off transient).
    time_a, time_b, time_c, time_d : float
        The same points in time [s].
    step_significance : float
        Motor-on step over its standard error in the detection (NaN when overridden).
    detected : bool
        False when the points were given by hand.
    """

    index_a: int
    index_b: int
    index_c: int
    index_d: int
    time_a: float
    time_b: float
    time_c: float
    time_d: float
    step_significance: float = math.nan
    detected: bool = True


def _check_window(window: int) -> int:
    if int(window) < 1:
        raise InvalidParameterError(
            f"invalid parameter `window` = {window}: expected a moving-average length >= 1 sample"
        )
    return int(window)


def _check_significance(min_significance: float) -> float:
    value = float(min_significance)
    if not (math.isfinite(value) and value > 0):
        raise InvalidParameterError(
            f"invalid parameter `min_significance` = {min_significance}: expected a finite "
            "threshold > 0, in standard errors of the motor-on step (default 7; a step below it "
            "is no detection)"
        )
    return value


def _segments(
    time: FloatArray,
    idx: tuple[int, int, int, int],
    sig: float,
    detected: bool,
    path: str,
    window: int,
) -> ThrustSegments:
    a, b, c, d = idx
    n = time.size
    shortest = max(10, window // 2)
    lengths = {"first motor-off": a, "motor-on": c - b, "second motor-off": n - d}
    short = {k: v for k, v in lengths.items() if v < shortest}
    if short:
        name, length = next(iter(short.items()))
        raise BenchDataError(
            path,
            f"the steady {name} segment has {max(length, 0)} samples after removing "
            f"transients (A–D at samples {a}, {b}, {c}, {d}); at least {shortest} are needed",
        )
    return ThrustSegments(
        a,
        b,
        c,
        d,
        float(time[a]),
        float(time[b]),
        float(time[c - 1]),
        float(time[d]),
        sig,
        detected,
    )


def detect_thrust_segments(
    time: npt.ArrayLike,
    force: npt.ArrayLike,
    window: int = 100,
    min_significance: float = 7.0,
    path: str = "",
) -> ThrustSegments:
    """Find A–D of an off → on → off record automatically.

    1. Block means of ``window // 5`` samples; the exact least-squares off/on/off split with a
       linear baseline drift (:func:`~flagellum.bench.segments.detect_motor_on`).
    2. The switching samples are refined on the raw record.
    3. B and D: where the ``window``-point moving average settles within
       ``max(4σ, 5 % of the step)`` of the next steady level (σ: noise of the moving average).
    4. A and C stop ``window // 2`` samples before each switch; B and D start one ``window``
       after each settling point, so no averaged sample sees a transition through the smoothing.

    Raises
    ------
    BenchDataError
        When no motor-on step stands out of the noise (significance below ``min_significance``)
        or a steady segment is too short.
    """
    window = _check_window(window)
    min_significance = _check_significance(min_significance)
    t = np.asarray(time, dtype=np.float64)
    x = np.asarray(force, dtype=np.float64)
    block = max(1, window // 5)
    blocks = block_means(x, block)
    min_blocks = max(3, (2 * window) // block)
    if blocks.size < 3 * min_blocks + 1:
        raise BenchDataError(
            path,
            f"record too short ({x.size} samples) for off/on/off segments of "
            f">= {2 * window} samples each",
        )
    step = detect_motor_on(blocks, min_blocks)
    if not step.significance >= min_significance:
        raise BenchDataError(
            path,
            f"no detectable motor-on segment: the best off/on/off split changes the load "
            f"cell by {step.step:.3g} N, {step.significance:.3g} times its standard error "
            f"(need >= {min_significance:g})",
        )
    i_on = refine_step(x, (step.start_block - 2) * block, (step.start_block + 2) * block)
    i_off = refine_step(x, (step.stop_block - 2) * block, (step.stop_block + 2) * block)
    smoothed = moving_average(x, window)
    sigma = robust_noise_std(blocks) * math.sqrt(block / window)
    band = max(4.0 * sigma, 0.05 * abs(step.step))
    n = x.size
    level_on = steady_level(smoothed, i_on, i_off)
    level_off = steady_level(smoothed, i_off, n)
    settle_on = settling_index(smoothed, i_on, i_off, level_on, band)
    settle_off = settling_index(smoothed, i_off, n, level_off, band)
    guard = window // 2
    idx = (i_on - guard, settle_on + 2 * guard, i_off - guard, min(settle_off + 2 * guard, n - 1))
    return _segments(t, idx, step.significance, True, path, window)


def segments_from_times(
    time: npt.ArrayLike, transitions: Sequence[float], path: str = "", window: int = 100
) -> ThrustSegments:
    """A–D from hand-picked times [s] (the thesis's manual procedure)."""
    t = np.asarray(time, dtype=np.float64)
    if len(transitions) != 4 or list(transitions) != sorted(transitions):
        raise BenchDataError(
            path,
            f"transition overrides {list(transitions)} must be four "
            "increasing times A <= B <= C <= D [s]",
        )
    idx = tuple(int(np.searchsorted(t, v)) for v in transitions)
    a, b, c, d = idx
    return _segments(t, (a, b, c, d), math.nan, False, path, window)


@dataclass(frozen=True)
class ThrustRun:
    """One reduced thrust run.

    Attributes
    ----------
    file, tail, bench : str
        Source and configuration.
    speed_setpoint_rpm, motor_speed_rpm : float
        Motor speed set-point and recorded speed [rpm].
    omega_bench, omega : float
        Tail rate on the bench ω_B and in the small system ω_A [rad/s] (eq 5.16).
    segments : ThrustSegments
        A–D.
    load_cell_off_before, load_cell_on, load_cell_off_after : SegmentMean
        Steady load-cell means [N].
    load_cell_step : float
        Off minus on load-cell force [N] (drift-corrected for ``baseline="interpolated"``).
    bench_propulsive_force, bench_propulsive_force_uncertainty : float
        F_R0B and its standard uncertainty [N].
    propulsive_force : float
        F_R0A = F_R0B/(F_B/F_A) [N] (eq 5.7).
    propulsive_force_uncertainty : float
        Standard uncertainty of F_R0A [N].
    propulsive_force_random_uncertainty, propulsive_force_beam_uncertainty,
    propulsive_force_drift_uncertainty : float
        Its parts: segment means, beam slope, drift [N].
    propulsive_force_expanded_uncertainty : float
        95 % expanded uncertainty of F_R0A [N].
    coverage_factor, effective_dof : float
        Student-t factor and Welch–Satterthwaite degrees of freedom.
    baseline : str
        ``mean`` (the thesis) or ``interpolated``.
    """

    file: str
    tail: str
    bench: str
    speed_setpoint_rpm: float
    motor_speed_rpm: float
    omega_bench: float
    omega: float
    segments: ThrustSegments
    load_cell_off_before: SegmentMean
    load_cell_on: SegmentMean
    load_cell_off_after: SegmentMean
    load_cell_step: float
    bench_propulsive_force: float
    bench_propulsive_force_uncertainty: float
    propulsive_force: float
    propulsive_force_uncertainty: float
    propulsive_force_random_uncertainty: float
    propulsive_force_beam_uncertainty: float
    propulsive_force_drift_uncertainty: float
    propulsive_force_expanded_uncertainty: float
    coverage_factor: float
    effective_dof: float
    baseline: str

    def row(self) -> dict[str, Any]:
        """Flat dict of the table columns."""
        seg = self.segments
        out: dict[str, Any] = {
            "file": self.file,
            "tail": self.tail,
            "bench": self.bench,
            "speed_setpoint_rpm": self.speed_setpoint_rpm,
            "motor_speed_rpm": self.motor_speed_rpm,
            "omega_bench": self.omega_bench,
            "omega": self.omega,
            "time_a": seg.time_a,
            "time_b": seg.time_b,
            "time_c": seg.time_c,
            "time_d": seg.time_d,
            "step_significance": seg.step_significance,
            "detected": seg.detected,
        }
        for name in ("load_cell_off_before", "load_cell_on", "load_cell_off_after"):
            m: SegmentMean = getattr(self, name)
            out[name] = m.mean
            out[name + "_standard_error"] = m.standard_error
        for name in (
            "load_cell_step",
            "bench_propulsive_force",
            "bench_propulsive_force_uncertainty",
            "propulsive_force",
            "propulsive_force_uncertainty",
            "propulsive_force_random_uncertainty",
            "propulsive_force_beam_uncertainty",
            "propulsive_force_drift_uncertainty",
            "propulsive_force_expanded_uncertainty",
            "coverage_factor",
            "effective_dof",
            "baseline",
        ):
            out[name] = getattr(self, name)
        return out


def analyze_thrust_record(
    record: Record,
    beam: BeamCharacterization,
    motor_speed_rpm: float,
    *,
    tail: str = "",
    bench: str = "",
    speed_setpoint_rpm: float = math.nan,
    window: int = 100,
    transitions: Sequence[float] | None = None,
    baseline: Baseline = "mean",
    min_significance: float = 7.0,
    scale: float = 20.0,
    fluid_b: Fluid = TELLUS_100,
    fluid_a: Fluid = WATER,
    gear_ratio: float = BENCH_GEAR_RATIO,
    beam_source: str = "beam",
) -> ThrustRun:
    """Reduce one thrust record to F_R0B, F_R0A and ω_A with uncertainties.

    Parameters
    ----------
    record : Record
        ``time`` [s] and ``force`` [N] (load cell).
    beam : BeamCharacterization
        The beam line (eq 5.15).
    motor_speed_rpm : float
        Recorded motor speed [rpm].
    transitions : sequence of 4 float, optional
        Override A, B, C, D [s]; detected when omitted.
    baseline : {"mean", "interpolated"}
        ``mean``: the thesis's mean of the two off segments (an estimated drift bias is added to
        the uncertainty); ``interpolated``: the off level interpolated linearly to the centre of
        the on segment, which removes a linear drift.
    min_significance : float
        Detection threshold for the motor-on step, in standard errors of the step (finite, > 0).
    scale, fluid_b, fluid_a, gear_ratio
        Similitude and gearbox (defaults: the thesis bench).
    beam_source : str
        Name of the beam file in errors.

    Raises
    ------
    BenchDataError
        No motor-on segment, segments too short, no motor speed, or a beam line that does not
        belong to this bench.
    """
    if baseline not in ("mean", "interpolated"):
        raise InvalidParameterError(
            f"invalid parameter `baseline` = {baseline!r}: expected 'mean' or 'interpolated'"
        )
    min_significance = _check_significance(min_significance)
    if beam.bench and bench and beam.bench != bench:
        raise BenchDataError(
            beam_source,
            f"beam line calibrated on bench {beam.bench!r}, but {record.path} was "
            f"recorded on bench {bench!r}: use the beam file of that bench",
        )
    if not (math.isfinite(motor_speed_rpm) and motor_speed_rpm > 0):
        raise BenchDataError(
            record.path,
            "no motor speed: give motor_speed_rpm or "
            "speed_setpoint_rpm in the manifest, or a motor_speed_rpm column",
        )
    t, x = record.time, record["force"]
    if transitions is None:
        seg = detect_thrust_segments(t, x, window, min_significance, record.path)
    else:
        seg = segments_from_times(t, transitions, record.path, window)
    m1 = mean_with_uncertainty(x[: seg.index_a], t[: seg.index_a])
    m2 = mean_with_uncertainty(x[seg.index_b : seg.index_c], t[seg.index_b : seg.index_c])
    m3 = mean_with_uncertainty(x[seg.index_d :], t[seg.index_d :])
    lo, hi = beam.load_cell_range
    span = hi - lo
    for m in (m1, m3):
        if math.isfinite(span) and not (
            lo - 0.5 * span - 1e-12 <= m.mean <= hi + 0.5 * span + 1e-12
        ):
            raise BenchDataError(
                beam_source,
                f"beam line calibrated for load-cell forces {lo:.4g}–{hi:.4g} N, but "
                f"the motor-off level of {record.path} is {m.mean:.4g} N: the beam file is from "
                "another bench or set-up",
            )
    c1 = beam.slope
    if baseline == "mean":
        step = 0.5 * (m1.mean + m3.mean) - m2.mean
        terms = [
            (0.5 * m1.standard_error, m1.dof),
            (0.5 * m3.standard_error, m3.dof),
            (m2.standard_error, m2.dof),
        ]
        rate = (m3.mean - m1.mean) / (m3.centre_time - m1.centre_time)
        drift = abs(rate * (m2.centre_time - 0.5 * (m1.centre_time + m3.centre_time)))
    else:
        w3 = (m2.centre_time - m1.centre_time) / (m3.centre_time - m1.centre_time)
        w1 = 1.0 - w3
        step = w1 * m1.mean + w3 * m3.mean - m2.mean
        terms = [
            (w1 * m1.standard_error, m1.dof),
            (w3 * m3.standard_error, m3.dof),
            (m2.standard_error, m2.dof),
        ]
        drift = 0.0
    random_u = abs(c1) * math.sqrt(sum(u * u for u, _ in terms))
    drift_u = abs(c1) * drift
    beam_u = abs(step) * beam.slope_uncertainty
    force_b = c1 * step
    u_b = math.sqrt(random_u**2 + drift_u**2 + beam_u**2)
    dof = welch_satterthwaite(
        [(abs(c1) * u, v) for u, v in terms] + [(drift_u, math.inf), (beam_u, float(beam.dof))]
    )
    k = coverage_factor(dof)
    sim = similitude(scale, fluid_b, fluid_a)
    omega = motor_speed_to_omega(motor_speed_rpm, gear_ratio, sim.omega_ratio)
    fr = sim.force_ratio
    return ThrustRun(
        file=record.path,
        tail=tail,
        bench=bench,
        speed_setpoint_rpm=speed_setpoint_rpm,
        motor_speed_rpm=motor_speed_rpm,
        omega_bench=omega * sim.omega_ratio,
        omega=omega,
        segments=seg,
        load_cell_off_before=m1,
        load_cell_on=m2,
        load_cell_off_after=m3,
        load_cell_step=step,
        bench_propulsive_force=force_b,
        bench_propulsive_force_uncertainty=u_b,
        propulsive_force=force_b / fr,
        propulsive_force_uncertainty=u_b / fr,
        propulsive_force_random_uncertainty=random_u / fr,
        propulsive_force_beam_uncertainty=beam_u / fr,
        propulsive_force_drift_uncertainty=drift_u / fr,
        propulsive_force_expanded_uncertainty=k * u_b / fr,
        coverage_factor=k,
        effective_dof=dof,
        baseline=baseline,
    )


def thrust_record(time: npt.ArrayLike, force: npt.ArrayLike, path: str = "") -> Record:
    """A checked in-memory thrust record."""
    return check_record(path, time, {"force": force}, ("time", "force"))


@dataclass(frozen=True)
class ThrustResults:
    """All reduced thrust runs of a directory.

    Attributes
    ----------
    runs : tuple of ThrustRun
        Good runs in manifest order.
    beam : BeamCharacterization
        The beam line used.
    force_ratio, omega_ratio : float
        Similitude ratios F_B/F_A and ω_B/ω_A used.
    failures : tuple of BadFile
        Files skipped, with the reason.
    """

    runs: tuple[ThrustRun, ...]
    beam: BeamCharacterization
    force_ratio: float
    omega_ratio: float
    failures: tuple[BadFile, ...] = field(default=(), compare=False)

    def to_arrow(self) -> pa.Table:
        """One row per run; the beam line and similitude in the schema metadata."""
        import pyarrow as pa

        rows = [r.row() for r in self.runs]
        names = list(rows[0]) if rows else list(ThrustRun.__dataclass_fields__)
        cols: dict[str, Any] = {}
        for name in names:
            values = [row.get(name) for row in rows]
            if name in ("file", "tail", "bench", "baseline"):
                cols[name] = pa.array(values, pa.string())
            elif name == "detected":
                cols[name] = pa.array(values, pa.bool_())
            else:
                cols[name] = np.array(values, dtype=np.float64)
        meta = {
            "model": "bench.thrust",
            "beam_slope": self.beam.slope,
            "beam_intercept": self.beam.intercept,
            "beam_bench": self.beam.bench,
            "force_ratio": self.force_ratio,
            "omega_ratio": self.omega_ratio,
            "confidence": CONFIDENCE,
            "failures": [f.to_dict() for f in self.failures],
        }
        return bench_table(cols, meta)

    def to_pandas(self) -> pd.DataFrame:
        """One row per run (needs pandas)."""
        return self.to_arrow().to_pandas()

    def write(self, path: str | Path) -> Path:
        """Write the table (Parquet or CSV by suffix)."""
        return write_table(self.to_arrow(), path)

    def summary(self) -> dict[str, Any]:
        """Counts, ratios and failures, for the command line."""
        return {
            "n_runs": len(self.runs),
            "tails": sorted({r.tail for r in self.runs}),
            "force_ratio": self.force_ratio,
            "omega_ratio": self.omega_ratio,
            "beam_slope": self.beam.slope,
            "failures": [f.to_dict() for f in self.failures],
        }


def _motor_speed(entry: ManifestEntry, record: Record) -> float:
    if math.isfinite(entry.motor_speed_rpm):
        return entry.motor_speed_rpm
    if "motor_speed_rpm" in record:
        values = record["motor_speed_rpm"]
        if np.isfinite(values).any():
            return float(np.nanmean(values))
    return entry.speed_setpoint_rpm


def thrust_runs(
    runs: str | Path,
    beam: BeamCharacterization | str | Path,
    *,
    window: int = 100,
    baseline: Baseline = "mean",
    min_significance: float = 7.0,
    scale: float = 20.0,
    fluid_b: Fluid = TELLUS_100,
    fluid_a: Fluid = WATER,
    gear_ratio: float = BENCH_GEAR_RATIO,
) -> ThrustResults:
    """Reduce the ``kind = thrust`` rows of a run directory; bad files are listed, not fatal.

    Raises
    ------
    BenchDataError
        Unreadable beam file, no thrust rows, or no usable run at all.
    """
    window = _check_window(window)
    min_significance = _check_significance(min_significance)
    if baseline not in ("mean", "interpolated"):
        raise InvalidParameterError(
            f"invalid parameter `baseline` = {baseline!r}: expected 'mean' or 'interpolated'"
        )
    if isinstance(beam, BeamCharacterization):
        line, source = beam, "beam"
    else:
        line, source = load_beam(beam), str(beam)
    manifest = read_manifest(runs)
    entries, bad_rows = manifest.of_kind("thrust")
    failures = strip_kind(bad_rows)
    if not entries and not failures:
        raise BenchDataError(manifest.path, "no thrust records (kind = thrust) in the manifest")
    results = []
    for entry in entries:
        try:
            record = read_record(entry.file, ("time", "force"))
            results.append(
                analyze_thrust_record(
                    record,
                    line,
                    _motor_speed(entry, record),
                    tail=entry.tail,
                    bench=entry.bench,
                    speed_setpoint_rpm=entry.speed_setpoint_rpm,
                    window=window,
                    transitions=entry.transitions,
                    baseline=baseline,
                    min_significance=min_significance,
                    scale=scale,
                    fluid_b=fluid_b,
                    fluid_a=fluid_a,
                    gear_ratio=gear_ratio,
                    beam_source=source,
                )
            )
        except BenchDataError as err:
            failures.append(BadFile(err.path, err.problem))
    if not results:
        detail = "; ".join(f"{f.path}: {f.problem}" for f in failures)
        raise BenchDataError(manifest.path, f"no usable thrust record ({detail})")
    sim = similitude(scale, fluid_b, fluid_a)
    return ThrustResults(tuple(results), line, sim.force_ratio, sim.omega_ratio, tuple(failures))


def run_dict(run: ThrustRun) -> dict[str, Any]:
    """Nested dict of a run (segments and means included)."""
    return asdict(run)
