"""A synthetic test bench with known true values (for tests, demos and checking the pipeline).

The generator reproduces what makes the real records hard (thesis §5.3, Figs 5.10, 5.12–5.14):
white and correlated load-cell noise, a slow drift, the under-damped beam's ringing after every
change of load, a hand disturbance when a mass is placed, motor vibration at the tail's rotation
frequency, run-to-run scatter of the nominal resistor voltage, and the spikes a switching power
supply puts on the oscilloscope trace. Thrust runs are built from a known *small-system* thrust
F_R0A(ω_A), scaled up with the similitude (eqs 5.6, 5.7, 5.16) and turned into load-cell force with
a known beam line (eq 5.15), so the pipeline's output can be checked against the truth.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt

from flagellum.bench._deps import require
from flagellum.bench._units import bench_table
from flagellum.bench.io import STANDARD_GRAVITY, BenchDataError, json_dump, write_table
from flagellum.bench.torque import FAULHABER_0816, MotorConstants
from flagellum.design import TELLUS_100, WATER, Fluid
from flagellum.errors import InvalidParameterError
from flagellum.similitude import BENCH_GEAR_RATIO, motor_speed_to_omega, similitude

__all__ = [
    "TABLE_5_2_MASSES",
    "THESIS_TAILS",
    "SynthConfig",
    "SynthTruth",
    "TailLaw",
    "setpoint_rpm",
    "synth_beam_record",
    "synth_thrust_record",
    "synth_torque_record",
    "synthesize",
]

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class TailLaw:
    """True small-system behaviour of one tail, as polynomials in ω/π (highest power first).

    Attributes
    ----------
    propulsive_force : tuple of float
        F_R0A(ω/π) [N] at 0 DOF.
    motor_torque : tuple of float
        M_R0A(ω/π) [N·m] at 0 DOF.
    """

    propulsive_force: tuple[float, ...]
    motor_torque: tuple[float, ...]

    def thrust(self, omega: npt.ArrayLike) -> FloatArray:
        """F_R0A [N] at small-system rates ω [rad/s]."""
        return np.polyval(self.propulsive_force, np.asarray(omega, dtype=np.float64) / math.pi)

    def torque(self, omega: npt.ArrayLike) -> FloatArray:
        """M_R0A [N·m] at small-system rates ω [rad/s]."""
        return np.polyval(self.motor_torque, np.asarray(omega, dtype=np.float64) / math.pi)


THESIS_TAILS: dict[str, TailLaw] = {
    "rigid": TailLaw((5.21e-9, -4.77e-11), (1.59e-11, 0.0)),
    "flex_cyl": TailLaw((-3.96e-10, 5.11e-9, -4.75e-9), (2.17e-11, -4.75e-13)),
    "flex_rec": TailLaw((1.78e-9, 1.49e-10), (1.2e-11, 0.0)),
}
"""The thesis's experimental thrust fits (Table B.1) with RFT/ADAMS-like torques (Table A.5)."""

TABLE_5_2_MASSES: tuple[float, ...] = (
    0.02386,
    0.02490,
    0.02594,
    0.02803,
    0.03489,
    0.03626,
    0.04322,
)
"""The known masses of thesis Table 5.2 [kg]."""


@dataclass(frozen=True)
class SynthConfig:
    """Parameters of the synthetic bench (defaults: a bench like the thesis's).

    Attributes
    ----------
    seed : int
        Seed of the random generator.
    bench : str
        Bench identifier written in the manifest.
    beam_slope, beam_intercept : float
        True beam line c₁ [-], c₀ [N] (eq 5.15; thesis 0.0347, −1.22).
    sample_rate : float
        Load-cell sampling rate [Hz].
    load_cell_noise : float
        White noise standard deviation [N].
    correlated_noise : float
        Standard deviation of AR(1) noise [N] with correlation time ``correlation_time`` [s].
    correlation_time : float
        [s].
    drift_rate : float
        Standard deviation of the linear drift rate of each record [N/s].
    beam_frequency : float
        Natural frequency of the beam ringing [Hz].
    beam_damping : float
        Damping ratio of the beam ringing [-].
    vibration : float
        Load-cell vibration amplitude at the tail's rotation frequency when the motor runs at
        10 000 rpm [N]; it grows with the square of the speed (an unbalanced tail).
    motor_mass : float
        Mass of motor, tail and housing at the tip [kg] (thesis ≈ 25 g).
    masses : tuple of float
        Known masses of the characterisation records [kg].
    beam_cycles : int
        Load/unload cycles per characterisation record.
    plateau_duration : float
        Mean plateau length [s].
    segment_duration : float
        Mean length of each of the off / on / off stages of a thrust run [s].
    tails : dict of str to TailLaw
        True behaviour of each tail.
    omegas : tuple of float
        Small-system rates ω_A [rad/s] at which each tail is run.
    repeats : int
        Runs per tail and rate.
    speed_scatter : float
        Relative scatter of the actual motor speed about its set-point [-].
    baseline_torque : tuple of float
        No-tail torque at the gearhead output, c₀ + c₁·rpm [N·m, N·m/rpm].
    torque_noise : float
        Run-to-run scatter of the measured torque at the gearhead output [N·m].
    voltage_noise : float
        White noise on the oscilloscope trace [V].
    ripple_amplitude : float
        Height of the switching-supply spikes relative to the nominal voltage [-].
    ripple_period : int
        Samples between spikes.
    motor : MotorConstants
        Motor chain of eq 5.14.
    scale : float
        L_B/L_A.
    fluid_b : Fluid
        Bench fluid.
    gear_ratio : float
        G_r.
    file_format : str
        ``csv`` or ``parquet``.
    """

    seed: int = 0
    bench: str = "synthetic-20x"
    beam_slope: float = 0.0347
    beam_intercept: float = -1.22
    sample_rate: float = 200.0
    load_cell_noise: float = 0.02
    correlated_noise: float = 0.004
    correlation_time: float = 0.04
    drift_rate: float = 0.001
    beam_frequency: float = 2.0
    beam_damping: float = 0.4
    vibration: float = 0.01
    motor_mass: float = 0.025
    masses: tuple[float, ...] = TABLE_5_2_MASSES
    beam_cycles: int = 6
    plateau_duration: float = 4.0
    segment_duration: float = 5.0
    tails: Mapping[str, TailLaw] = field(default_factory=lambda: dict(THESIS_TAILS))
    omegas: tuple[float, ...] = tuple(math.pi * k for k in (2, 3, 4, 5, 6))
    repeats: int = 3
    speed_scatter: float = 0.003
    baseline_torque: tuple[float, float] = (1.0e-3, 1.0e-7)
    torque_noise: float = 1.5e-4
    voltage_noise: float = 2e-4
    ripple_amplitude: float = 3.0
    ripple_period: int = 16
    motor: MotorConstants = FAULHABER_0816
    scale: float = 20.0
    fluid_b: Fluid = TELLUS_100
    gear_ratio: float = BENCH_GEAR_RATIO
    file_format: str = "csv"

    def __post_init__(self) -> None:
        if (
            isinstance(self.seed, bool)
            or not isinstance(self.seed, (int, np.integer))
            or self.seed < 0
        ):
            raise InvalidParameterError(
                f"invalid parameter `seed` = {self.seed!r}: expected an integer >= 0"
            )
        for name in (
            "sample_rate",
            "beam_frequency",
            "segment_duration",
            "plateau_duration",
            "scale",
            "gear_ratio",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value > 0):
                raise InvalidParameterError(
                    f"invalid parameter `{name}` = {value}: expected a finite value > 0"
                )
        for name in (
            "load_cell_noise",
            "correlated_noise",
            "drift_rate",
            "vibration",
            "torque_noise",
            "voltage_noise",
            "ripple_amplitude",
            "speed_scatter",
        ):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise InvalidParameterError(
                    f"invalid parameter `{name}` = {value}: expected a finite value >= 0"
                )
        if not 0 < self.beam_damping < 1:
            raise InvalidParameterError(
                f"invalid parameter `beam_damping` = {self.beam_damping}: expected 0 < ζ < 1"
            )
        for name in ("repeats", "beam_cycles"):
            if getattr(self, name) < 1:
                raise InvalidParameterError(
                    f"invalid parameter `{name}` = {getattr(self, name)}: expected an integer >= 1"
                )
        if self.file_format not in ("csv", "parquet"):
            raise InvalidParameterError(
                f"invalid parameter `file_format` = {self.file_format!r}: expected csv or parquet"
            )


def setpoint_rpm(omega: float, config: SynthConfig = SynthConfig()) -> float:
    """Motor speed [rpm] for a small-system rate ω_A [rad/s] (eq 5.16 inverted)."""
    ratio = similitude(config.scale, config.fluid_b, WATER).omega_ratio
    return omega * ratio * config.gear_ratio * 60.0 / (2.0 * math.pi)


def _correlated(rng: np.random.Generator, n: int, config: SynthConfig) -> FloatArray:
    lfilter = require("scipy.signal", "the synthetic bench's correlated noise").lfilter
    white = rng.standard_normal(n) * config.load_cell_noise
    if config.correlated_noise == 0:
        return white
    phi = math.exp(-1.0 / (config.sample_rate * config.correlation_time))
    innovations = rng.standard_normal(n) * config.correlated_noise * math.sqrt(1 - phi * phi)
    ar, _ = lfilter(
        [1.0], [1.0, -phi], innovations, zi=[rng.standard_normal() * config.correlated_noise * phi]
    )
    return white + ar


def _ringing(tau: FloatArray, config: SynthConfig) -> FloatArray:
    """Unit step response of the beam (second order, under-damped); 0 before the step."""
    wn = 2 * math.pi * config.beam_frequency
    z = config.beam_damping
    wd = wn * math.sqrt(1 - z * z)
    s = 1 - np.exp(-z * wn * tau) * (np.cos(wd * tau) + z / math.sqrt(1 - z * z) * np.sin(wd * tau))
    return np.where(tau > 0, s, 0.0)


def synth_beam_record(
    rng: np.random.Generator, config: SynthConfig, mass: float
) -> tuple[FloatArray, FloatArray]:
    """Time [s] and load-cell force [N] of one characterisation record with ``mass`` [kg]."""
    c1, c0 = config.beam_slope, config.beam_intercept
    step = mass * STANDARD_GRAVITY / c1
    durations = config.plateau_duration * rng.uniform(0.8, 1.2, 2 * config.beam_cycles + 1)
    edges = np.concatenate(([0.0], np.cumsum(durations)))
    n = int(edges[-1] * config.sample_rate)
    t = np.arange(n) / config.sample_rate
    force = np.full(n, -c0 / c1)
    for k, edge in enumerate(edges[1:-1]):
        sign = 1.0 if k % 2 == 0 else -1.0
        force += sign * step * _ringing(t - edge, config)
        # The hand that places or lifts the basket: a short push of random size.
        bump = rng.uniform(0.1, 0.5) * step * np.exp(-0.5 * ((t - edge - 0.05) / 0.05) ** 2)
        force += bump
    force += rng.normal(0, config.drift_rate) * (t - t.mean())
    force += _correlated(rng, n, config)
    return t, force


def synth_thrust_record(
    rng: np.random.Generator, config: SynthConfig, bench_thrust: float, motor_rpm: float
) -> tuple[FloatArray, FloatArray, dict[str, float]]:
    """One off → on → off run whose true bench thrust is ``bench_thrust`` F_R0B [N].

    Returns time [s], load-cell force [N] and the true switching times ``t_on``, ``t_off`` [s].
    """
    c1, c0 = config.beam_slope, config.beam_intercept
    d = config.segment_duration
    durations = d * rng.uniform(0.85, 1.15, 3)
    t_on, t_off = durations[0], durations[0] + durations[1]
    n = int(durations.sum() * config.sample_rate)
    t = np.arange(n) / config.sample_rate
    off_level = (config.motor_mass * STANDARD_GRAVITY - c0) / c1
    step = bench_thrust / c1
    on = _ringing(t - t_on, config) - _ringing(t - t_off, config)
    force = off_level - step * on
    tail_rate = motor_rpm / 60.0 / config.gear_ratio  # [rev/s]
    running = (t > t_on) & (t < t_off)
    force += (
        running
        * config.vibration
        * (motor_rpm / 1e4) ** 2
        * np.sin(2 * math.pi * tail_rate * t + rng.uniform(0, 6.3))
    )
    force += rng.normal(0, config.drift_rate) * (t - t.mean())
    force += _correlated(rng, n, config)
    return t, force, {"t_on": float(t_on), "t_off": float(t_off)}


def synth_torque_record(
    rng: np.random.Generator,
    config: SynthConfig,
    output_torque: float,
    motor_rpm: float,
    n_samples: int = 2000,
) -> tuple[FloatArray, FloatArray, FloatArray]:
    """Oscilloscope trace for a true gearhead-output torque ``output_torque`` [N·m].

    Returns time [s], resistor voltage [V] (with run-to-run scatter, white noise and
    switching-supply spikes) and the Motion-Manager speed snapshot [rpm] on the same time base.
    """
    measured = output_torque + rng.normal(0, config.torque_noise)
    nominal = measured / config.motor.torque_per_volt
    t = np.arange(n_samples) * 1e-6
    voltage = nominal + rng.normal(0, config.voltage_noise, n_samples)
    phase = int(rng.integers(0, config.ripple_period))
    spikes = np.zeros(n_samples)
    idx = np.arange(phase, n_samples, config.ripple_period)
    spikes[idx] = config.ripple_amplitude * abs(nominal) * rng.uniform(0.5, 1.0, idx.size)
    spikes[np.clip(idx + 1, 0, n_samples - 1)] -= 0.4 * spikes[idx]
    voltage += spikes
    speed = np.round((motor_rpm + rng.normal(0, 15.0, n_samples)) / 5.0) * 5.0
    return t, voltage, speed


@dataclass(frozen=True)
class SynthTruth:
    """The true values behind a synthetic run directory.

    Attributes
    ----------
    config : SynthConfig
        The generator's parameters.
    beam_slope, beam_intercept : float
        True c₁ [-], c₀ [N].
    runs : list of dict
        One entry per thrust and torque run: ``file``, ``kind``, ``tail``, ``motor_speed_rpm``,
        ``omega`` (ω_A [rad/s]), and ``propulsive_force`` / ``bench_propulsive_force`` [N] or
        ``motor_torque`` / ``bench_motor_torque`` [N·m].
    """

    config: SynthConfig
    beam_slope: float
    beam_intercept: float
    runs: list[dict[str, Any]]

    def to_arrow(self) -> Any:
        """The runs as an Arrow table."""
        import pyarrow as pa

        keys = sorted({k for r in self.runs for k in r})
        cols: dict[str, Any] = {}
        for k in keys:
            vals = [r.get(k) for r in self.runs]
            if all(isinstance(v, str) or v is None for v in vals):
                cols[k] = pa.array([v or "" for v in vals], pa.string())
            else:
                cols[k] = np.array([math.nan if v is None else v for v in vals], dtype=np.float64)
        return bench_table(
            cols,
            {
                "model": "bench.synth",
                "beam_slope": self.beam_slope,
                "beam_intercept": self.beam_intercept,
            },
        )

    def to_pandas(self) -> Any:
        """The runs as a pandas DataFrame (needs pandas)."""
        return self.to_arrow().to_pandas()


SYNTH_FORMAT = "flagellum.bench.synth/1"
"""Value of the ``format`` key of the ``truth.json`` that :func:`synthesize` writes."""


def _is_synthetic_directory(out: Path) -> bool:
    """Whether ``out`` holds a ``truth.json`` that :func:`synthesize` wrote."""
    try:
        data = json.loads((out / "truth.json").read_text())
    except (OSError, UnicodeDecodeError, ValueError):
        return False
    if not isinstance(data, dict):
        return False
    legacy = {"beam_slope", "beam_intercept", "config", "runs"} <= set(data)
    return data.get("format") == SYNTH_FORMAT or ("format" not in data and legacy)


def _check_output(out: Path) -> None:
    if out.exists() and not out.is_dir():
        raise BenchDataError(
            out, "exists and is not a directory: give a directory for the synthetic records"
        )
    if out.is_dir() and any(out.iterdir()) and not _is_synthetic_directory(out):
        raise BenchDataError(
            out,
            "is not empty and holds no synthetic bench (no truth.json written by "
            "`flagellum bench synth`): its files could be overwritten, so choose a new or empty "
            "directory",
        )


def _write_record(path: Path, columns: dict[str, FloatArray], config: SynthConfig) -> None:
    write_table(bench_table(columns), path)


def synthesize(
    output: str | Path,
    config: SynthConfig = SynthConfig(),
    kinds: tuple[str, ...] = ("beam", "thrust", "torque"),
) -> SynthTruth:
    """Write a complete synthetic run directory: records, ``manifest.csv`` and ``truth.json``.

    Parameters
    ----------
    output : str or Path
        Directory to create: new, empty, or one this function wrote before (its files are
        overwritten).
    config : SynthConfig
        Generator parameters.
    kinds : tuple of str
        Which record kinds to write.

    Returns
    -------
    SynthTruth
        The true values.

    Raises
    ------
    BenchDataError
        When ``output`` is a file, or a non-empty directory that is not a synthetic bench.
    """
    out = Path(output)
    _check_output(out)
    out.mkdir(parents=True, exist_ok=True)
    rng = np.random.default_rng(config.seed)
    ext = config.file_format
    sim = similitude(config.scale, config.fluid_b, WATER)
    manifest: list[dict[str, Any]] = []
    truth: list[dict[str, Any]] = []
    if "beam" in kinds:
        for k, mass in enumerate(config.masses):
            t, f = synth_beam_record(rng, config, mass)
            name = f"beam/mass_{k:02d}.{ext}"
            _write_record(out / name, {"time": t, "force": f}, config)
            manifest.append({"file": name, "kind": "beam", "bench": config.bench, "mass": mass})
    for tail, law in config.tails.items():
        for j, omega_nominal in enumerate(config.omegas):
            setpoint = setpoint_rpm(omega_nominal, config)
            for r in range(config.repeats):
                actual = setpoint * (1 + rng.normal(0, config.speed_scatter))
                omega = motor_speed_to_omega(actual, config.gear_ratio, sim.omega_ratio)
                if "thrust" in kinds:
                    force_a = float(law.thrust(omega))
                    force_b = force_a * sim.force_ratio
                    t, f, times = synth_thrust_record(rng, config, force_b, actual)
                    name = f"thrust/{tail}_w{j}_r{r}.{ext}"
                    _write_record(out / name, {"time": t, "force": f}, config)
                    row = {
                        "file": name,
                        "kind": "thrust",
                        "tail": tail,
                        "bench": config.bench,
                        "speed_setpoint_rpm": setpoint,
                        "motor_speed_rpm": actual,
                    }
                    manifest.append(row)
                    truth.append(
                        {
                            **row,
                            "omega": omega,
                            "propulsive_force": force_a,
                            "bench_propulsive_force": force_b,
                            **times,
                        }
                    )
    if "torque" in kinds:
        configs: dict[str, TailLaw | None] = {"none": None, **config.tails}
        for tail, torque_law in configs.items():
            for j, omega_nominal in enumerate(config.omegas):
                setpoint = setpoint_rpm(omega_nominal, config)
                for r in range(config.repeats):
                    actual = setpoint * (1 + rng.normal(0, config.speed_scatter))
                    omega = motor_speed_to_omega(actual, config.gear_ratio, sim.omega_ratio)
                    torque_a = 0.0 if torque_law is None else float(torque_law.torque(omega))
                    torque_b = torque_a * sim.torque_ratio
                    baseline = config.baseline_torque[0] + config.baseline_torque[1] * actual
                    t, v, speed = synth_torque_record(rng, config, baseline + torque_b, actual)
                    name = f"torque/{tail}_w{j}_r{r}.{ext}"
                    _write_record(
                        out / name, {"time": t, "voltage": v, "motor_speed_rpm": speed}, config
                    )
                    row = {
                        "file": name,
                        "kind": "torque",
                        "tail": tail,
                        "bench": config.bench,
                        "speed_setpoint_rpm": setpoint,
                    }
                    manifest.append(row)
                    truth.append(
                        {
                            **row,
                            "motor_speed_rpm": actual,
                            "omega": omega,
                            "motor_torque": torque_a,
                            "bench_motor_torque": torque_b,
                            "baseline_torque": baseline,
                        }
                    )
    keys = ["file", "kind", "tail", "bench", "mass", "speed_setpoint_rpm", "motor_speed_rpm"]
    lines = [",".join(keys)]
    for row in manifest:
        cells = []
        for key in keys:
            value = row.get(key, "")
            cells.append(repr(float(value)) if isinstance(value, float) else str(value))
        lines.append(",".join(cells))
    (out / "manifest.csv").write_text("\n".join(lines) + "\n")
    result = SynthTruth(config, config.beam_slope, config.beam_intercept, truth)
    cfg = asdict(config)
    json_dump(
        {
            "format": SYNTH_FORMAT,
            "beam_slope": config.beam_slope,
            "beam_intercept": config.beam_intercept,
            "config": cfg,
            "runs": truth,
        },
        out / "truth.json",
    )
    return result
