"""Cantilever-beam characterisation (thesis §5.3.1, eq 5.15).

Known masses are placed on and taken off the beam tip; each record alternates between an unloaded
and a loaded plateau. The plateaus are found automatically (:func:`detect_plateaus`), averaged, and
the characteristic line ``F_net = c₁·F_loadcell + c₀`` (eq 5.15) is fitted to every plateau of every
record (:func:`fit_beam_line`, :func:`characterize_beam`).

The masses are known exactly and the load cell carries the noise, so the line is fitted as a
calibration curve, ``F_loadcell = a + b·F_net`` by ordinary least squares, and inverted:
``c₁ = 1/b``, ``c₀ = −a/b``, with the covariance carried by the delta method.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import asdict, dataclass, field
from itertools import pairwise
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from flagellum.bench._stats import CONFIDENCE, coverage_factor, least_squares
from flagellum.bench._units import bench_table
from flagellum.bench.io import (
    STANDARD_GRAVITY,
    BadFile,
    BenchDataError,
    ManifestEntry,
    Record,
    check_record,
    json_dump,
    read_manifest,
    read_record,
    strip_kind,
)
from flagellum.bench.segments import (
    SegmentMean,
    block_means,
    mean_with_uncertainty,
    moving_average,
    pelt,
    robust_noise_std,
    settling_index,
    steady_level,
)
from flagellum.errors import InvalidParameterError

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = [
    "BEAM_FORMAT",
    "BeamCharacterization",
    "BeamPoint",
    "BeamRecordAnalysis",
    "Plateau",
    "analyze_beam_record",
    "characterize_beam",
    "detect_plateaus",
    "fit_beam_line",
    "load_beam",
]

BEAM_FORMAT = "flagellum.bench.beam/1"
"""Value of the ``format`` key of a beam file."""

FloatArray = npt.NDArray[np.float64]


@dataclass(frozen=True)
class Plateau:
    """A steady stretch of a characterisation record.

    Attributes
    ----------
    start_index, end_index : int
        Samples ``start_index ≤ i < end_index`` are averaged (transients trimmed).
    start_time, end_time : float
        Times of those samples [s].
    loaded : bool
        True on the loaded level (the higher load-cell force).
    load_cell : SegmentMean
        Mean load-cell force [N] with its standard error.
    """

    start_index: int
    end_index: int
    start_time: float
    end_time: float
    loaded: bool
    load_cell: SegmentMean


def _check_window(window: int) -> int:
    if int(window) < 1:
        raise InvalidParameterError(
            f"invalid parameter `window` = {window}: expected a moving-average length >= 1 sample"
        )
    return int(window)


def _two_means(values: FloatArray, weights: FloatArray) -> tuple[float, float]:
    lo, hi = float(np.percentile(values, 10)), float(np.percentile(values, 90))
    for _ in range(50):
        upper = np.abs(values - hi) < np.abs(values - lo)
        if upper.all() or not upper.any():
            break
        new_lo = float(np.average(values[~upper], weights=weights[~upper]))
        new_hi = float(np.average(values[upper], weights=weights[upper]))
        if new_lo == lo and new_hi == hi:
            break
        lo, hi = new_lo, new_hi
    return lo, hi


def detect_plateaus(
    time: npt.ArrayLike,
    force: npt.ArrayLike,
    window: int = 100,
    penalty: float = 3.0,
    min_plateau: int | None = None,
    path: str = "",
) -> tuple[Plateau, ...]:
    """Find the loaded and unloaded plateaus of a two-level record.

    Parameters
    ----------
    time, force : array_like
        Sample times [s] and load-cell force [N].
    window : int
        Moving-average length [samples] (thesis: 100); blocks of ``window // 5`` samples are used
        for the change-point search and ``window // 2`` samples are trimmed at every edge.
    penalty : float
        PELT penalty per change point in units of ``σ_block² ln(n_blocks)``.
    min_plateau : int, optional
        Shortest plateau kept [samples] (default ``2·window``).
    path : str
        Named in errors.

    Returns
    -------
    tuple of Plateau
        In time order, alternating between the two levels.

    Raises
    ------
    BenchDataError
        When the record does not show two distinct levels.
    """
    window = _check_window(window)
    if not (math.isfinite(penalty) and penalty > 0):
        raise InvalidParameterError(
            f"invalid parameter `penalty` = {penalty}: expected a finite value > 0 (units of "
            "σ_block² ln(n_blocks); default 3)"
        )
    t = np.asarray(time, dtype=np.float64)
    x = np.asarray(force, dtype=np.float64)
    block = max(1, window // 5)
    blocks = block_means(x, block)
    nb = blocks.size
    if nb < 8:
        raise BenchDataError(
            path, f"record too short ({x.size} samples) for a {window}-point window"
        )
    sigma_block = robust_noise_std(blocks)
    if sigma_block <= 0:
        sigma_block = float(np.std(blocks)) * 1e-3 + 1e-300
    points = pelt(blocks, penalty * sigma_block**2 * math.log(nb), min_size=2)
    bounds = [0, *points, nb]
    means = np.array([blocks[a:b].mean() for a, b in pairwise(bounds)])
    lengths = np.diff(bounds).astype(np.float64)
    lo, hi = _two_means(means, lengths) if means.size > 1 else (means[0], means[0])
    separation = hi - lo
    if not separation > 10.0 * sigma_block:
        raise BenchDataError(
            path,
            f"no loaded/unloaded plateaus detected: the levels differ by {separation:.3g} N, "
            f"within the noise ({sigma_block:.3g} N per {block}-sample block)",
        )
    labels = []
    for m in means:
        nearest_hi = abs(m - hi) < abs(m - lo)
        off = min(abs(m - hi), abs(m - lo))
        labels.append(None if off > 0.25 * separation else bool(nearest_hi))
    min_blocks = max(2, (2 * window if min_plateau is None else int(min_plateau)) // block)
    runs: list[tuple[int, int, bool | None]] = []
    for (a, b), label in zip(pairwise(bounds), labels):
        if runs and runs[-1][2] == label:
            runs[-1] = (runs[-1][0], b, label)
        else:
            runs.append((a, b, label))
    steady = [(a, b, lab) for a, b, lab in runs if lab is not None and b - a >= min_blocks]
    merged: list[tuple[int, int, bool]] = []
    for a, b, lab in steady:
        if merged and merged[-1][2] == lab:
            merged[-1] = (merged[-1][0], b, lab)
        else:
            merged.append((a, b, bool(lab)))
    smoothed = moving_average(x, window)
    sigma_smoothed = sigma_block * math.sqrt(block / window)
    band = 3.0 * sigma_smoothed
    guard = window // 2
    plateaus = []
    for a, b, lab in merged:
        start, stop = a * block, min(b * block, x.size)
        if b == nb:
            stop = x.size
        level = steady_level(smoothed, start, stop)
        first = settling_index(smoothed, start, stop, level, band)
        i0 = first + (guard if start > 0 else 0)
        i1 = stop - (guard if stop < x.size else 0)
        if i1 - i0 < max(10, window // 2):
            continue
        plateaus.append(
            Plateau(
                i0,
                i1,
                float(t[i0]),
                float(t[i1 - 1]),
                lab,
                mean_with_uncertainty(x[i0:i1], t[i0:i1]),
            )
        )
    return tuple(plateaus)


@dataclass(frozen=True)
class BeamPoint:
    """One averaged plateau: a point of the characteristic line.

    Attributes
    ----------
    file : str
        The record.
    mass : float
        Known mass of the record [kg].
    loaded : bool
        Whether the mass was on the beam.
    net_force : float
        Tip load F_net = m·g when loaded, 0 when not [N].
    load_cell_force : float
        Mean load-cell force [N].
    load_cell_force_standard_error : float
        Its standard error [N].
    start_time, end_time : float
        The averaged stretch [s].
    """

    file: str
    mass: float
    loaded: bool
    net_force: float
    load_cell_force: float
    load_cell_force_standard_error: float
    start_time: float
    end_time: float


@dataclass(frozen=True)
class BeamRecordAnalysis:
    """The plateaus of one characterisation record and the points they give.

    Attributes
    ----------
    file : str
        The record.
    mass : float
        Known mass [kg].
    plateaus : tuple of Plateau
        Detected plateaus in time order.
    points : tuple of BeamPoint
        One per plateau.
    """

    file: str
    mass: float
    plateaus: tuple[Plateau, ...]
    points: tuple[BeamPoint, ...]


def analyze_beam_record(
    record: Record,
    mass: float,
    window: int = 100,
    gravity: float = STANDARD_GRAVITY,
    penalty: float = 3.0,
) -> BeamRecordAnalysis:
    """Plateaus and line points of one record with a known ``mass`` [kg].

    A record with ``mass == 0`` is one unloaded plateau. A record with a mass needs at least one
    loaded and one unloaded plateau. ``mass = nan`` means unknown: the plateaus are found and the
    points' tip force is NaN.
    """
    if not (math.isnan(mass) or (math.isfinite(mass) and mass >= 0)):
        raise InvalidParameterError(
            f"invalid parameter `mass` = {mass}: expected the known mass on the beam in kg, a "
            "finite value >= 0 (0 for an unloaded record)"
        )
    x = record["force"]
    if mass == 0.0:
        whole = mean_with_uncertainty(x, record.time)
        plateaus: tuple[Plateau, ...] = (
            Plateau(0, x.size, float(record.time[0]), float(record.time[-1]), False, whole),
        )
    else:
        plateaus = detect_plateaus(record.time, x, window, penalty, path=record.path)
        kinds = {p.loaded for p in plateaus}
        if kinds != {True, False}:
            raise BenchDataError(
                record.path,
                f"found {len(plateaus)} plateau(s), all "
                f"{'loaded' if True in kinds else 'unloaded'}: a mass record needs both levels",
            )
    points = tuple(
        BeamPoint(
            record.path,
            float(mass),
            p.loaded,
            float(mass) * gravity if p.loaded else 0.0,
            p.load_cell.mean,
            p.load_cell.standard_error,
            p.start_time,
            p.end_time,
        )
        for p in plateaus
    )
    return BeamRecordAnalysis(record.path, float(mass), plateaus, points)


@dataclass(frozen=True)
class BeamCharacterization:
    """The beam's characteristic line F_net = c₁·F_loadcell + c₀ (eq 5.15) and its statistics.

    Attributes
    ----------
    slope : float
        c₁ [-] (tip force per load-cell force).
    intercept : float
        c₀ [N].
    covariance : tuple of tuple of float
        Covariance of (c₁, c₀) [-², -·N; N·-, N²].
    dof : int
        Residual degrees of freedom (points − 2).
    confidence : float
        Level of the intervals.
    slope_interval, intercept_interval : tuple of float
        Confidence intervals of c₁ [-] and c₀ [N].
    mean_abs_residual, max_abs_residual, rms_residual : float
        Differences between actual and fitted tip force [N].
    mean_relative_difference, max_relative_difference : float
        Average and maximum |difference| between actual and fitted load-cell force, relative to
        the measured load-cell force [-] (the thesis's 0.25 % and 0.93 %; the tip force is zero on
        unloaded plateaus, so it cannot be the denominator).
    n_points : int
        Plateaus fitted.
    bench : str
        Bench identifier the records came from.
    gravity : float
        g used for the tip loads [m/s²].
    load_cell_range : tuple of float
        Smallest and largest plateau load-cell force [N] (the calibrated range).
    points : tuple of BeamPoint
        The fitted points.
    failures : tuple of BadFile
        Records that were skipped, with the reason.
    """

    slope: float
    intercept: float
    covariance: tuple[tuple[float, float], tuple[float, float]]
    dof: int
    confidence: float
    slope_interval: tuple[float, float]
    intercept_interval: tuple[float, float]
    mean_abs_residual: float
    max_abs_residual: float
    rms_residual: float
    mean_relative_difference: float
    max_relative_difference: float
    n_points: int
    bench: str = ""
    gravity: float = STANDARD_GRAVITY
    load_cell_range: tuple[float, float] = (math.nan, math.nan)
    points: tuple[BeamPoint, ...] = ()
    failures: tuple[BadFile, ...] = field(default=(), compare=False)

    @property
    def slope_uncertainty(self) -> float:
        """Standard uncertainty of c₁ [-]."""
        return math.sqrt(self.covariance[0][0])

    @property
    def intercept_uncertainty(self) -> float:
        """Standard uncertainty of c₀ [N]."""
        return math.sqrt(self.covariance[1][1])

    def net_force(self, load_cell_force: npt.ArrayLike) -> FloatArray:
        """F_net = c₁·F_loadcell + c₀ [N] (eq 5.15)."""
        return self.slope * np.asarray(load_cell_force, dtype=np.float64) + self.intercept

    def equation(self) -> str:
        """The line as the thesis prints it."""
        sign = "-" if self.intercept < 0 else "+"
        return f"F_net = {self.slope:.4g}(F_loadcell) {sign} {abs(self.intercept):.4g}"

    def to_dict(self) -> dict[str, Any]:
        """Everything but the points, as plain values."""
        d = {k: v for k, v in asdict(self).items() if k not in ("points", "failures")}
        d["covariance"] = [list(r) for r in self.covariance]
        d["slope_uncertainty"] = self.slope_uncertainty
        d["intercept_uncertainty"] = self.intercept_uncertainty
        d["equation"] = self.equation()
        d["failures"] = [f.to_dict() for f in self.failures]
        return d

    def to_arrow(self) -> pa.Table:
        """The fitted points, one row per plateau, with the line in the schema metadata."""
        cols: dict[str, Any] = {
            "file": [p.file for p in self.points],
            "mass": np.array([p.mass for p in self.points]),
            "loaded": np.array([p.loaded for p in self.points]),
            "net_force": np.array([p.net_force for p in self.points]),
            "load_cell_force": np.array([p.load_cell_force for p in self.points]),
            "load_cell_force_standard_error": np.array(
                [p.load_cell_force_standard_error for p in self.points]
            ),
            "start_time": np.array([p.start_time for p in self.points]),
            "end_time": np.array([p.end_time for p in self.points]),
        }
        import pyarrow as pa

        cols["file"] = pa.array(cols["file"], pa.string())
        return bench_table(cols, {"model": "bench.beam", **self.to_dict()})

    def to_pandas(self) -> pd.DataFrame:
        """The points as a pandas DataFrame (needs pandas)."""
        return self.to_arrow().to_pandas()

    def save(self, path: str | Path) -> Path:
        """Write the beam file (JSON) that ``thrust`` runs read."""
        data = {"format": BEAM_FORMAT, **self.to_dict(), "points": [asdict(p) for p in self.points]}
        return json_dump(data, path)


def load_beam(path: str | Path) -> BeamCharacterization:
    """Read a beam file written by :meth:`BeamCharacterization.save`.

    Raises
    ------
    BenchDataError
        When the file is missing, not JSON, not a beam file, or lacks a key.
    """
    p = Path(path)
    if p.is_dir():
        raise BenchDataError(
            p,
            "is a directory, not a beam file (the JSON written by "
            "`flagellum bench characterize --output`)",
        )
    if not p.is_file():
        raise BenchDataError(p, "beam file not found")
    try:
        data = json.loads(p.read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as err:
        raise BenchDataError(
            p,
            f"not a beam file (the JSON written by `flagellum bench characterize --output`): {err}",
        ) from None
    if not isinstance(data, dict) or data.get("format") != BEAM_FORMAT:
        found = data.get("format") if isinstance(data, dict) else type(data).__name__
        raise BenchDataError(p, f"not a beam file: format is {found!r}, expected {BEAM_FORMAT!r}")
    try:
        cov = tuple(tuple(float(v) for v in row) for row in data["covariance"])
        points = tuple(BeamPoint(**pt) for pt in data.get("points", []))
        return BeamCharacterization(
            slope=float(data["slope"]),
            intercept=float(data["intercept"]),
            covariance=(cov[0], cov[1]),  # type: ignore[arg-type]
            dof=int(data["dof"]),
            confidence=float(data["confidence"]),
            slope_interval=tuple(data["slope_interval"]),  # type: ignore[arg-type]
            intercept_interval=tuple(data["intercept_interval"]),  # type: ignore[arg-type]
            mean_abs_residual=float(data["mean_abs_residual"]),
            max_abs_residual=float(data["max_abs_residual"]),
            rms_residual=float(data["rms_residual"]),
            mean_relative_difference=float(data["mean_relative_difference"]),
            max_relative_difference=float(data["max_relative_difference"]),
            n_points=int(data["n_points"]),
            bench=str(data.get("bench", "")),
            gravity=float(data.get("gravity", STANDARD_GRAVITY)),
            load_cell_range=tuple(data["load_cell_range"]),  # type: ignore[arg-type]
            points=points,
        )
    except (KeyError, TypeError, ValueError, IndexError) as err:
        raise BenchDataError(p, f"beam file is incomplete or malformed ({err!r})") from None


def fit_beam_line(
    points: Sequence[BeamPoint],
    bench: str = "",
    gravity: float = STANDARD_GRAVITY,
    source: str = "",
    failures: Sequence[BadFile] = (),
) -> BeamCharacterization:
    """Fit eq 5.15 to plateau points.

    Raises
    ------
    BenchDataError
        With fewer than 3 points or fewer than 2 distinct tip loads ("too few plateaus").
    """
    pts = list(points)
    net = np.array([p.net_force for p in pts], dtype=np.float64)
    cell = np.array([p.load_cell_force for p in pts], dtype=np.float64)
    if len(pts) < 3 or np.unique(net).size < 2:
        raise BenchDataError(
            source or "beam records",
            f"too few plateaus for a fit: {len(pts)} point(s) at "
            f"{np.unique(net).size} distinct tip load(s); need >= 3 points at >= 2 loads",
        )
    try:
        fit = least_squares(np.column_stack([np.ones_like(net), net]), cell)
    except ValueError:
        raise BenchDataError(
            source or "beam records",
            f"the tip loads {np.unique(net).tolist()} N cannot determine a line",
        ) from None
    a, b = float(fit.coefficients[0]), float(fit.coefficients[1])
    residual_cell = fit.residuals
    dof = fit.dof
    cov_ab = fit.covariance
    if b == 0.0:
        raise BenchDataError(
            source or "beam records", "the load cell does not respond to the masses"
        )
    jac = np.array([[0.0, -1.0 / b**2], [-1.0 / b, a / b**2]])
    cov = jac @ cov_ab @ jac.T
    slope, intercept = 1.0 / b, -a / b
    k = coverage_factor(dof)
    u1, u0 = math.sqrt(cov[0, 0]), math.sqrt(cov[1, 1])
    residual_net = net - (slope * cell + intercept)
    rel = np.abs(residual_cell) / np.abs(cell)
    return BeamCharacterization(
        slope=slope,
        intercept=intercept,
        covariance=((float(cov[0, 0]), float(cov[0, 1])), (float(cov[1, 0]), float(cov[1, 1]))),
        dof=dof,
        confidence=CONFIDENCE,
        slope_interval=(slope - k * u1, slope + k * u1),
        intercept_interval=(intercept - k * u0, intercept + k * u0),
        mean_abs_residual=float(np.mean(np.abs(residual_net))),
        max_abs_residual=float(np.max(np.abs(residual_net))),
        rms_residual=float(np.sqrt(np.mean(residual_net**2))),
        mean_relative_difference=float(np.mean(rel)),
        max_relative_difference=float(np.max(rel)),
        n_points=len(pts),
        bench=bench,
        gravity=gravity,
        load_cell_range=(float(cell.min()), float(cell.max())),
        points=tuple(pts),
        failures=tuple(failures),
    )


def characterize_beam(
    runs: str | Path,
    window: int = 100,
    gravity: float = STANDARD_GRAVITY,
    penalty: float = 3.0,
) -> BeamCharacterization:
    """Characterise the beam from the ``kind = beam`` rows of a run directory's manifest.

    Every record is analysed; a bad record is listed in ``failures`` and the rest are fitted.

    Raises
    ------
    BenchDataError
        No beam records, records from more than one bench, or too few plateaus overall.
    """
    window = _check_window(window)
    manifest = read_manifest(runs)
    entries, bad_rows = manifest.of_kind("beam")
    failures = strip_kind(bad_rows)
    if not entries and not failures:
        raise BenchDataError(manifest.path, "no beam records (kind = beam) in the manifest")
    benches = sorted({e.bench for e in entries})
    if len(benches) > 1:
        raise BenchDataError(manifest.path, f"beam records come from several benches {benches}")
    points: list[BeamPoint] = []
    for entry in entries:
        try:
            analysis = analyze_entry(entry, window, gravity, penalty)
        except BenchDataError as err:
            failures.append(BadFile(err.path, err.problem))
            continue
        points.extend(analysis.points)
    if not points:
        detail = "; ".join(f"{f.path}: {f.problem}" for f in failures)
        raise BenchDataError(manifest.path, f"no usable beam record ({detail})")
    return fit_beam_line(
        points, benches[0] if benches else "", gravity, str(manifest.path), failures
    )


def analyze_entry(
    entry: ManifestEntry, window: int = 100, gravity: float = STANDARD_GRAVITY, penalty: float = 3.0
) -> BeamRecordAnalysis:
    """Read and analyse the record of one beam manifest row."""
    record = read_record(entry.file, ("time", "force"))
    return analyze_beam_record(record, entry.mass, window, gravity, penalty)


def beam_record_from_arrays(time: npt.ArrayLike, force: npt.ArrayLike, path: str = "") -> Record:
    """A checked in-memory beam record."""
    return check_record(path, time, {"force": force}, ("time", "force"))
