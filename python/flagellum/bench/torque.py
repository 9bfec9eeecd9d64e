"""Driving-torque runs (thesis §5.3.3, eqs 5.8, 5.14, 5.16).

A resistor R in series with the motor gives the current; the torque at the gearhead output is
``M_net = (V/R)·k_M·η_m·G_r·η_g`` (eq 5.14). The no-tail runs give the motor and gearhead's own
torque M_G(rpm), fitted as a straight line in motor speed; a tail's torque is
``M_R0B = M_net − M_G`` at the run's speed, scaled to the small system with eq 5.8 and paired with
ω_A from eq 5.16. A result whose difference from the baseline is within the noise — within the
95 % prediction interval of a single no-tail run at that speed — is flagged ``within_noise``: the
thesis's own torque data were of this kind (the baseline was two orders of magnitude larger).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from flagellum.bench._stats import CONFIDENCE, coverage_factor, least_squares
from flagellum.bench._units import bench_table
from flagellum.bench.io import (
    BadFile,
    BenchDataError,
    ManifestEntry,
    Record,
    read_manifest,
    read_record,
    strip_kind,
    write_table,
)
from flagellum.bench.segments import mean_with_uncertainty
from flagellum.design import TELLUS_100, WATER, Fluid
from flagellum.errors import InvalidParameterError
from flagellum.similitude import motor_speed_to_omega, similitude

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = [
    "FAULHABER_0816",
    "BaselineFit",
    "MotorConstants",
    "NominalVoltage",
    "TorqueResults",
    "TorqueRun",
    "analyze_torque",
    "nominal_voltage",
    "torque_runs",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class MotorConstants:
    """The motor chain of eq 5.14.

    Attributes
    ----------
    torque_constant : float
        k_M [N·m/A].
    motor_efficiency : float
        η_m [-].
    gear_ratio : float
        G_r [-].
    gear_efficiency : float
        η_g [-].
    resistance : float
        Series resistor R [Ω].
    """

    torque_constant: float = 3.35e-3
    motor_efficiency: float = 0.51
    gear_ratio: float = 64.0
    gear_efficiency: float = 0.7
    resistance: float = 1.118

    def __post_init__(self) -> None:
        for name in (
            "torque_constant",
            "motor_efficiency",
            "gear_ratio",
            "gear_efficiency",
            "resistance",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidParameterError(
                    f"invalid parameter `{name}` = {value}: expected a finite value > 0"
                )
        for name in ("motor_efficiency", "gear_efficiency"):
            if getattr(self, name) > 1:
                raise InvalidParameterError(
                    f"invalid parameter `{name}` = {getattr(self, name)}: expected 0 < η <= 1"
                )

    @property
    def torque_per_volt(self) -> float:
        """M_net/V = k_M η_m G_r η_g / R [N·m/V] (eq 5.14)."""
        return (
            self.torque_constant
            * self.motor_efficiency
            * self.gear_ratio
            * self.gear_efficiency
            / self.resistance
        )

    def net_torque(self, voltage: npt.ArrayLike) -> FloatArray:
        """M_net [N·m] at the gearhead output for resistor voltages V [V] (eq 5.14)."""
        return np.asarray(voltage, dtype=np.float64) * self.torque_per_volt


FAULHABER_0816 = MotorConstants()
"""Faulhaber 0816P006S with the 08/1 64:1 gearhead and the thesis's 1.118 Ω resistor (§5.2.5)."""


@dataclass(frozen=True)
class NominalVoltage:
    """Nominal level of an oscilloscope trace.

    Attributes
    ----------
    value : float
        Mean of the samples left after clipping the supply spikes [V].
    standard_error : float
        Its standard error [V] (autocorrelation-corrected).
    clipped_fraction : float
        Share of samples rejected as spikes [-].
    """

    value: float
    standard_error: float
    clipped_fraction: float


def nominal_voltage(voltage: npt.ArrayLike, clip: float = 4.0) -> NominalVoltage:
    """The trace level without switching-supply spikes (Fig. 5.13): iterative σ-clipping.

    Samples further than ``clip`` robust standard deviations (1.4826·MAD) from the median are
    dropped, repeatedly, and the rest averaged — what reading the "nominal" level off the scope
    does by eye.
    """
    v = np.asarray(voltage, dtype=np.float64)
    keep = np.ones(v.size, dtype=bool)
    for _ in range(10):
        centre = np.median(v[keep])
        spread = 1.482602218505602 * np.median(np.abs(v[keep] - centre))
        if spread == 0:
            break
        new = np.abs(v - centre) <= clip * spread
        if np.array_equal(new, keep):
            break
        keep = new
    kept = v[keep]
    seg = mean_with_uncertainty(kept, np.arange(kept.size, dtype=np.float64))
    return NominalVoltage(seg.mean, seg.standard_error, 1.0 - kept.size / v.size)


@dataclass(frozen=True)
class BaselineFit:
    """The no-tail torque M_G = c₀ + c₁·rpm at the gearhead output.

    Attributes
    ----------
    coefficients : tuple of float
        (c₁ [N·m/rpm], c₀ [N·m]).
    covariance : tuple of tuple of float
        Their covariance.
    residual_std : float
        Scatter of single no-tail runs about the line [N·m].
    dof : int
        Runs − 2.
    n_runs : int
        No-tail runs.
    speed_range : tuple of float
        Motor speeds covered [rpm].
    """

    coefficients: tuple[float, float]
    covariance: tuple[tuple[float, float], tuple[float, float]]
    residual_std: float
    dof: int
    n_runs: int
    speed_range: tuple[float, float]

    def torque(self, motor_rpm: npt.ArrayLike) -> FloatArray:
        """M_G [N·m] at motor speeds [rpm]."""
        return np.polyval(self.coefficients, np.asarray(motor_rpm, dtype=np.float64))

    def standard_error(self, motor_rpm: npt.ArrayLike) -> FloatArray:
        """Standard error of the fitted line at motor speeds [rpm] [N·m]."""
        x = np.asarray(motor_rpm, dtype=np.float64)
        c = np.asarray(self.covariance)
        return np.sqrt(c[0, 0] * x * x + 2 * c[0, 1] * x + c[1, 1])


def fit_baseline(motor_rpm: FloatArray, torque: FloatArray, source: str = "") -> BaselineFit:
    """Straight-line fit of the no-tail torque against motor speed."""
    x = np.asarray(motor_rpm, dtype=np.float64)
    y = np.asarray(torque, dtype=np.float64)
    if x.size < 3 or np.unique(np.round(x, 6)).size < 2:
        raise BenchDataError(
            source,
            f"too few no-tail (baseline) runs for the baseline fit: {x.size} run(s); "
            "need >= 3 at >= 2 speeds",
        )
    try:
        fit = least_squares(np.column_stack([x, np.ones_like(x)]), y)
    except ValueError:
        raise BenchDataError(
            source,
            f"the no-tail (baseline) runs at motor speeds "
            f"{np.unique(x).tolist()} rpm cannot determine a line",
        ) from None
    coef, dof, s2, cov = fit.coefficients, fit.dof, fit.residual_variance, fit.covariance
    return BaselineFit(
        (float(coef[0]), float(coef[1])),
        ((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
        math.sqrt(s2),
        dof,
        int(x.size),
        (float(x.min()), float(x.max())),
    )


@dataclass(frozen=True)
class TorqueRun:
    """One torque run, reduced (eqs 5.14, 5.8, 5.16).

    Attributes
    ----------
    file, tail, bench : str
        Source and configuration.
    speed_setpoint_rpm, motor_speed_rpm : float
        Set-point and mean actual motor speed [rpm].
    omega_bench, omega : float
        Tail rate on the bench ω_B and in the small system ω_A [rad/s].
    nominal_voltage, nominal_voltage_standard_error : float
        Resistor voltage [V].
    motor_current : float
        V/R [A].
    net_torque : float
        M_net at the gearhead output [N·m] (eq 5.14).
    baseline_torque, baseline_torque_uncertainty : float
        M_G at this speed from the no-tail fit, and its standard error [N·m] (NaN for no-tail runs).
    bench_motor_torque, bench_motor_torque_uncertainty : float
        M_R0B = M_net − M_G and the standard uncertainty of one run's difference [N·m].
    motor_torque, motor_torque_uncertainty, motor_torque_expanded_uncertainty : float
        M_R0A = M_R0B / (M_B/M_A) (eq 5.8) with standard and 95 % expanded uncertainty [N·m].
    within_noise : bool
        |M_R0B| is inside the 95 % prediction band of the baseline: not distinguishable from zero.
    """

    file: str
    tail: str
    bench: str
    speed_setpoint_rpm: float
    motor_speed_rpm: float
    omega_bench: float
    omega: float
    nominal_voltage: float
    nominal_voltage_standard_error: float
    motor_current: float
    net_torque: float
    baseline_torque: float
    baseline_torque_uncertainty: float
    bench_motor_torque: float
    bench_motor_torque_uncertainty: float
    motor_torque: float
    motor_torque_uncertainty: float
    motor_torque_expanded_uncertainty: float
    within_noise: bool


@dataclass(frozen=True)
class TorqueResults:
    """All reduced torque runs of a directory.

    Attributes
    ----------
    runs : tuple of TorqueRun
        Tail runs and (with NaN torque differences) the baseline runs.
    baseline : BaselineFit
        The no-tail line.
    baseline_tail : str
        Tail name of the no-tail configuration.
    motor : MotorConstants
        The constants used.
    failures : tuple of BadFile
        Files skipped, with the reason.
    """

    runs: tuple[TorqueRun, ...]
    baseline: BaselineFit
    baseline_tail: str
    motor: MotorConstants
    torque_ratio: float
    omega_ratio: float
    failures: tuple[BadFile, ...] = field(default=(), compare=False)

    def to_arrow(self) -> pa.Table:
        """One row per run; the motor constants and baseline fit in the schema metadata."""
        import pyarrow as pa

        cols: dict[str, Any] = {}
        for name in TorqueRun.__dataclass_fields__:
            values = [getattr(r, name) for r in self.runs]
            if name in ("file", "tail", "bench"):
                cols[name] = pa.array(values, pa.string())
            elif name == "within_noise":
                cols[name] = pa.array(values, pa.bool_())
            else:
                cols[name] = np.array(values, dtype=np.float64)
        meta = {
            "model": "bench.torque",
            "motor": asdict(self.motor),
            "baseline": asdict(self.baseline),
            "baseline_tail": self.baseline_tail,
            "torque_ratio": self.torque_ratio,
            "omega_ratio": self.omega_ratio,
            "confidence": CONFIDENCE,
            "failures": [f.to_dict() for f in self.failures],
        }
        return bench_table(cols, meta, units={"net_torque": "N*m"})

    def to_pandas(self) -> pd.DataFrame:
        """One row per run (needs pandas)."""
        return self.to_arrow().to_pandas()

    def write(self, path: str | Path) -> Path:
        """Write the table (Parquet or CSV by suffix)."""
        return write_table(self.to_arrow(), path)

    def summary(self) -> dict[str, Any]:
        """Counts and the baseline fit, for the command line."""
        tails = [r for r in self.runs if r.tail != self.baseline_tail]
        return {
            "n_runs": len(self.runs),
            "n_tail_runs": len(tails),
            "n_within_noise": int(sum(r.within_noise for r in tails)),
            "baseline_slope": self.baseline.coefficients[0],
            "baseline_intercept": self.baseline.coefficients[1],
            "baseline_residual_std": self.baseline.residual_std,
            "failures": [f.to_dict() for f in self.failures],
        }


@dataclass(frozen=True)
class _Reading:
    entry: ManifestEntry
    voltage: NominalVoltage
    motor_rpm: float


def _read_torque(entry: ManifestEntry) -> _Reading:
    speed = entry.motor_speed_rpm
    if math.isfinite(entry.nominal_voltage):
        volts = NominalVoltage(entry.nominal_voltage, 0.0, 0.0)
        if entry.file.is_file():
            record = read_record(entry.file, ("time",))
            if "motor_speed_rpm" in record and not math.isfinite(speed):
                speed = float(np.nanmean(record["motor_speed_rpm"]))
    else:
        record = read_record(entry.file, ("time", "voltage"))
        volts = nominal_voltage(record["voltage"])
        if "motor_speed_rpm" in record:
            speed = float(np.nanmean(record["motor_speed_rpm"]))
    if not math.isfinite(speed):
        speed = entry.speed_setpoint_rpm
    if not (math.isfinite(speed) and speed > 0):
        raise BenchDataError(
            entry.name,
            "no motor speed: give a motor_speed_rpm column in the "
            "record, or motor_speed_rpm / speed_setpoint_rpm in the manifest",
        )
    return _Reading(entry, volts, float(speed))


def analyze_torque(
    readings: list[tuple[str, str, str, float, float, float, float]],
    motor: MotorConstants = FAULHABER_0816,
    baseline_tail: str = "none",
    scale: float = 20.0,
    fluid_b: Fluid = TELLUS_100,
    fluid_a: Fluid = WATER,
    failures: tuple[BadFile, ...] = (),
    source: str = "",
) -> TorqueResults:
    """Reduce nominal voltages and speeds (no files needed).

    Parameters
    ----------
    readings : list of tuple
        ``(file, tail, bench, speed_setpoint_rpm, motor_speed_rpm, nominal_voltage [V],
        nominal_voltage_standard_error [V])`` per run.
    motor : MotorConstants
        Constants of eq 5.14 (default: the thesis's Faulhaber 0816).
    baseline_tail : str
        Tail name of the no-tail runs.
    scale, fluid_b, fluid_a
        Similitude (defaults: the thesis bench).
    """
    sim = similitude(scale, fluid_b, fluid_a)
    base = [r for r in readings if r[1] == baseline_tail]
    if not base:
        tails = sorted({r[1] for r in readings})
        raise BenchDataError(
            source,
            f"no no-tail (baseline) runs with tail = {baseline_tail!r}; the torque runs' "
            f"tails are {tails}: set `baseline_tail` (--baseline-tail) to the no-tail one",
        )
    fit = fit_baseline(
        np.array([r[4] for r in base]), motor.net_torque(np.array([r[5] for r in base])), source
    )
    k = coverage_factor(fit.dof)
    runs = []
    for file, tail, bench_id, setpoint, rpm, volts, volts_se in readings:
        net = float(motor.net_torque(volts))
        omega = motor_speed_to_omega(rpm, motor.gear_ratio, sim.omega_ratio)
        if tail == baseline_tail:
            g, ug, diff, udiff = math.nan, math.nan, math.nan, math.nan
            within = False
        else:
            g = float(fit.torque(rpm))
            ug = float(fit.standard_error(rpm))
            diff = net - g
            # One run's difference scatters like one no-tail run about its line, plus the line.
            udiff = math.sqrt(fit.residual_std**2 + ug**2 + (volts_se * motor.torque_per_volt) ** 2)
            within = bool(abs(diff) <= k * udiff)
        runs.append(
            TorqueRun(
                file=file,
                tail=tail,
                bench=bench_id,
                speed_setpoint_rpm=setpoint,
                motor_speed_rpm=rpm,
                omega_bench=omega * sim.omega_ratio,
                omega=omega,
                nominal_voltage=volts,
                nominal_voltage_standard_error=volts_se,
                motor_current=volts / motor.resistance,
                net_torque=net,
                baseline_torque=g,
                baseline_torque_uncertainty=ug,
                bench_motor_torque=diff,
                bench_motor_torque_uncertainty=udiff,
                motor_torque=diff / sim.torque_ratio,
                motor_torque_uncertainty=udiff / sim.torque_ratio,
                motor_torque_expanded_uncertainty=k * udiff / sim.torque_ratio,
                within_noise=within,
            )
        )
    return TorqueResults(
        tuple(runs), fit, baseline_tail, motor, sim.torque_ratio, sim.omega_ratio, failures
    )


def torque_runs(
    runs: str | Path,
    motor: MotorConstants = FAULHABER_0816,
    baseline_tail: str = "none",
    scale: float = 20.0,
    fluid_b: Fluid = TELLUS_100,
    fluid_a: Fluid = WATER,
) -> TorqueResults:
    """Reduce the ``kind = torque`` rows of a run directory (bad files listed, others kept).

    Raises
    ------
    BenchDataError
        No torque rows, no usable baseline runs, or no usable runs at all.
    """
    manifest = read_manifest(runs)
    entries, bad_rows = manifest.of_kind("torque")
    failures = strip_kind(bad_rows)
    if not entries and not failures:
        raise BenchDataError(manifest.path, "no torque records (kind = torque) in the manifest")
    readings = []
    for entry in entries:
        try:
            r = _read_torque(entry)
        except BenchDataError as err:
            failures.append(BadFile(err.path, err.problem))
            continue
        readings.append(
            (
                entry.name,
                entry.tail,
                entry.bench,
                entry.speed_setpoint_rpm,
                r.motor_rpm,
                r.voltage.value,
                r.voltage.standard_error,
            )
        )
    if not readings:
        detail = "; ".join(f"{f.path}: {f.problem}" for f in failures)
        raise BenchDataError(manifest.path, f"no usable torque record ({detail})")
    return analyze_torque(
        readings, motor, baseline_tail, scale, fluid_b, fluid_a, tuple(failures), str(manifest.path)
    )


def torque_reading_from_record(record: Record) -> NominalVoltage:
    """Nominal voltage of an in-memory record with a ``voltage`` column."""
    return nominal_voltage(record["voltage"])
