"""Smoothing, change-point detection and steady-segment statistics for bench records.

* :func:`moving_average` — the thesis's centred N-point moving average (N = 100).
* :func:`pelt` — the exact minimiser of the least-squares cost of a piecewise-constant mean plus a
  penalty per change point (PELT, Killick, Fearnhead & Eckley 2012, as implemented by
  ``ruptures``), for the on/off plateaus of a beam characterisation record.
* :func:`refine_step` — the best single change point of a short stretch (``ruptures``' binary
  segmentation with one break, which is exact for one break).
* :func:`detect_motor_on` — the off → on → off ("epidemic") change-point model with a linear
  drift of the baseline, fitted exactly by least squares over all pairs of change points
  (Levin & Kline 1985), with a significance test so that a record without a motor-on step is an
  error, not a guess. ``ruptures`` has neither the drift term nor the test, so this one is here.
* :func:`settling_index` — end of a transient: where the smoothed signal enters, for good, a band
  of a few noise standard deviations about its steady level.
* :func:`mean_with_uncertainty` — a segment mean and its standard error from the windowed
  integrated autocorrelation time, which stays honest for correlated noise.

Detection works on block means of the raw signal (blocks of ``window // 5`` samples), which are
close to independent and make the searches cheap; boundaries are then refined sample by sample.
``ruptures`` comes with the ``bench`` extra (``pip install 'flagellum[bench]'``).
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

import numpy as np
import numpy.typing as npt

from flagellum.bench._deps import require
from flagellum.errors import InvalidParameterError

__all__ = [
    "MotorOnStep",
    "SegmentMean",
    "block_means",
    "detect_motor_on",
    "mean_with_uncertainty",
    "moving_average",
    "pelt",
    "refine_step",
    "robust_noise_std",
    "settling_index",
    "steady_level",
]

FloatArray = npt.NDArray[np.float64]


def moving_average(values: npt.ArrayLike, window: int = 100) -> FloatArray:
    """Centred moving average over ``window`` samples; the window shrinks at the ends.

    Parameters
    ----------
    values : array_like
        The signal.
    window : int
        Number of samples averaged (the thesis uses 100).
    """
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    window = max(1, min(int(window), n))
    csum = np.concatenate(([0.0], np.cumsum(x)))
    idx = np.arange(n)
    lo = np.clip(idx - window // 2, 0, n)
    hi = np.clip(idx - window // 2 + window, 0, n)
    return (csum[hi] - csum[lo]) / (hi - lo)


def block_means(values: npt.ArrayLike, block: int) -> FloatArray:
    """Means of consecutive blocks of ``block`` samples (the last partial block dropped)."""
    x = np.asarray(values, dtype=np.float64)
    nb = x.size // block
    return x[: nb * block].reshape(nb, block).mean(axis=1)


def robust_noise_std(values: npt.ArrayLike) -> float:
    """Noise standard deviation from the median absolute first difference (robust to steps)."""
    d = np.diff(np.asarray(values, dtype=np.float64))
    if d.size == 0:
        return 0.0
    return float(np.median(np.abs(d - np.median(d))) * 1.482602218505602 / np.sqrt(2.0))


def _l2_cost() -> Any:
    """ruptures' least-squares ("l2") segment cost, evaluated in O(1) from cumulative sums.

    The value is ruptures' ``CostL2`` (``n·var`` of the segment) of a one-dimensional signal; the
    signal is centred first so the cumulative sums do not cancel for a large offset.
    """
    global _L2_COST
    if _L2_COST is None:
        rpt = require("ruptures", "change-point detection")

        class CostL2Cumulative(rpt.base.BaseCost):  # type: ignore[misc, name-defined]
            model = "l2_cumulative"
            min_size = 1

            def fit(self, signal: FloatArray) -> CostL2Cumulative:
                x = np.asarray(signal, dtype=np.float64).ravel()
                self.signal = x.reshape(-1, 1)
                d = x - x.mean()
                # Python floats: the search calls error() thousands of times per record.
                self._c1 = [0.0, *np.cumsum(d).tolist()]
                self._c2 = [0.0, *np.cumsum(d * d).tolist()]
                return self

            def error(self, start: int, end: int) -> float:
                if end - start < self.min_size:
                    raise rpt.costs.NotEnoughPoints
                total = self._c1[end] - self._c1[start]
                return float(self._c2[end] - self._c2[start] - total * total / (end - start))

        _L2_COST = CostL2Cumulative
    return _L2_COST


_L2_COST: Any = None


def pelt(values: npt.ArrayLike, penalty: float, min_size: int = 2) -> list[int]:
    """Optimal change points of a piecewise-constant mean (least squares + ``penalty`` each).

    ``ruptures.Pelt`` with the least-squares cost, every sample a candidate (``jump = 1``).

    Parameters
    ----------
    values : array_like
        The series (e.g. block means).
    penalty : float
        Cost added per change point, in the units of the squared signal (e.g. ``β σ² log n``);
        finite and > 0.
    min_size : int
        Shortest segment.

    Returns
    -------
    list of int
        Indices where new segments start (sorted; neither 0 nor ``len(values)``).
    """
    if not (math.isfinite(penalty) and penalty > 0):
        raise InvalidParameterError(
            f"invalid parameter `penalty` = {penalty}: expected a finite cost > 0 per change point"
        )
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    min_size = max(1, int(min_size))
    if n < 2 * min_size:
        return []
    rpt = require("ruptures", "change-point detection")
    search = rpt.Pelt(custom_cost=_l2_cost()(), min_size=min_size, jump=1)
    breaks = search.fit(x).predict(pen=float(penalty))
    return [int(b) for b in breaks if 0 < b < n]


@dataclass(frozen=True)
class MotorOnStep:
    """The best off → on → off split of a block series.

    Attributes
    ----------
    start_block, stop_block : int
        The motor-on blocks are ``start_block ≤ i < stop_block``.
    step : float
        Level change when the motor is on, relative to the drifting off baseline (signal units).
    significance : float
        ``|step|`` over its standard error (block noise from first differences).
    """

    start_block: int
    stop_block: int
    step: float
    significance: float


def detect_motor_on(values: npt.ArrayLike, min_blocks: int = 3) -> MotorOnStep:
    """Exact least-squares fit of ``a + b·i + δ·[start ≤ i < stop]`` over all (start, stop).

    The linear term absorbs a drifting baseline, so drift alone is not mistaken for a motor-on
    step. The significance is ``|δ| √q / σ`` with ``q`` the residual norm² of the box regressor and
    ``σ`` the robust block noise.
    """
    y = np.asarray(values, dtype=np.float64)
    n = y.size
    i_axis = np.arange(n, dtype=np.float64)
    t = (i_axis - i_axis.mean()) / max(n, 1)
    starts = np.arange(min_blocks, n - 2 * min_blocks + 1)
    stops = np.arange(2 * min_blocks, n - min_blocks + 1)
    if starts.size == 0 or stops.size == 0:
        return MotorOnStep(0, 0, 0.0, 0.0)
    # Orthonormal basis of the baseline a + b·t: the residual of y, and the part of every box
    # regressor [s ≤ i < e] the baseline explains (‖Qᵀbox‖², from cumulative sums of Q's rows).
    basis, _ = np.linalg.qr(np.column_stack([np.ones(n), t]))
    resid = y - basis @ (basis.T @ y)
    cy = np.concatenate(([0.0], np.cumsum(resid)))
    cq = np.concatenate((np.zeros((1, 2)), np.cumsum(basis, axis=0)))
    s, e = np.meshgrid(starts, stops, indexing="ij")
    valid = e - s >= min_blocks
    count = (e - s).astype(np.float64)
    sum_y = cy[e] - cy[s]
    explained = cq[e] - cq[s]
    projected = np.sum(explained * explained, axis=-1)
    q = np.where(valid, count - projected, np.nan)
    with np.errstate(invalid="ignore", divide="ignore"):
        reduction = np.where(valid & (q > 0), sum_y * sum_y / q, -np.inf)
    k = np.unravel_index(int(np.argmax(reduction)), reduction.shape)
    start, stop = int(s[k]), int(e[k])
    step = float(sum_y[k] / q[k])
    sigma = robust_noise_std(y)
    significance = float(abs(step) * np.sqrt(q[k]) / sigma) if sigma > 0 else float("inf")
    return MotorOnStep(start, stop, step, significance)


def refine_step(values: FloatArray, lo: int, hi: int) -> int:
    """Sample index in ``[lo, hi)`` that best splits ``values[lo:hi]`` into two constant means."""
    lo = max(0, lo)
    hi = min(values.size, hi)
    seg = np.asarray(values[lo:hi], dtype=np.float64)
    n = seg.size
    if n < 3:
        return lo + n // 2
    rpt = require("ruptures", "change-point detection")
    search = rpt.Binseg(custom_cost=_l2_cost()(), min_size=1, jump=1)
    breaks = search.fit(seg).predict(n_bkps=1)
    return lo + int(breaks[0])


def settling_index(
    smoothed: FloatArray, start: int, stop: int, level: float, band: float, search: float = 0.75
) -> int:
    """First index in ``[start, stop)`` after which ``smoothed`` stays within ``level ± band``.

    Only the first ``search`` fraction of the interval is searched for excursions, so a late noise
    spike does not push the end of the transient to the end of the segment.
    """
    end = start + max(1, int((stop - start) * search))
    outside = np.flatnonzero(np.abs(smoothed[start:end] - level) > band)
    return start if outside.size == 0 else start + int(outside[-1]) + 1


def steady_level(smoothed: FloatArray, start: int, stop: int) -> float:
    """Level a transient settles to: median of the last third of ``smoothed[start:stop]``."""
    return float(np.median(smoothed[stop - max(1, (stop - start) // 3) : stop]))


@dataclass(frozen=True)
class SegmentMean:
    """Mean of a steady segment.

    Attributes
    ----------
    mean : float
        Sample mean (signal units).
    standard_error : float
        Standard error (signal units), from the integrated autocorrelation time.
    dof : int
        Degrees of freedom of the standard error, ``n/(2M + 1)``.
    n_samples : int
        Samples averaged.
    centre_time : float
        Mean sample time [s].
    """

    mean: float
    standard_error: float
    dof: int
    n_samples: int
    centre_time: float


def mean_with_uncertainty(values: FloatArray, times: FloatArray, min_lag: int = 50) -> SegmentMean:
    """Mean of one segment and its standard error for correlated noise.

    The variance of the mean is ``γ₀ τ_int / n`` with the integrated autocorrelation time
    ``τ_int = 1 + 2 Σ_{k=1}^{M} ρ_k`` (Sokal's windowed estimator; the window ``M`` is the
    smallest lag with ``M ≥ 5 τ_int(M)``, and at least ``min_lag`` — half the moving-average
    window — so that slowly decaying correlation is not cut off). ``τ_int`` is kept ≥ 1. The
    degrees of freedom of the standard error are ``n / (2M + 1)`` (the variance of the windowed
    estimator, ``2(2M + 1)/n`` relative). The windowed sum is divided by ``1 − (2M + 1)/n`` to undo
    the bias that subtracting the sample mean leaves in it.
    """
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    mean = float(x.mean())
    centred = x - mean
    spectrum = np.fft.rfft(centred, 2 * n)
    acov = np.fft.irfft(spectrum * np.conj(spectrum), 2 * n)[:n] / n
    gamma0 = float(acov[0])
    if gamma0 <= 0 or n < 4:
        return SegmentMean(mean, 0.0, max(n - 1, 1), n, float(np.mean(times)))
    rho = acov / gamma0
    tau = 1.0 + 2.0 * np.cumsum(rho[1:])
    lags = np.arange(1, n)
    ok = lags >= 5.0 * tau
    window = int(lags[np.argmax(ok)]) if ok.any() else n - 1
    window = int(min(max(window, min_lag), n // 4 if n >= 8 else n - 1))
    # Subtracting the sample mean biases the windowed sum low by about (2M + 1)/n; undo that.
    tau_int = max(1.0, float(tau[window - 1])) / max(1.0 - (2 * window + 1) / n, 0.25)
    se = float(np.sqrt(gamma0 * tau_int / n))
    dof = max(1, int(n / (2 * window + 1)))
    return SegmentMean(mean, se, dof, n, float(np.mean(times)))
