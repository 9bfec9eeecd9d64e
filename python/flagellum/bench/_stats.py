"""Small statistics helpers: Student-t coverage factors, Welch–Satterthwaite degrees of freedom,
and linear least squares with a covariance computed from a QR factorisation."""

from __future__ import annotations

import math
from collections.abc import Iterable
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from flagellum.bench._deps import require

CONFIDENCE = 0.95
"""Confidence level of every interval and expanded uncertainty in the bench pipeline."""

FloatArray = npt.NDArray[np.float64]


def coverage_factor(dof: float, confidence: float = CONFIDENCE) -> float:
    """Two-sided Student-t quantile ``t_{(1+p)/2, ν}`` (normal quantile for ν = ∞)."""
    stats = require("scipy.stats", "Student-t coverage factors")
    if not math.isfinite(dof) or dof > 1e7:
        return float(stats.norm.ppf(0.5 + confidence / 2))
    return float(stats.t.ppf(0.5 + confidence / 2, max(dof, 1.0)))


def welch_satterthwaite(terms: Iterable[tuple[float, float]]) -> float:
    """Effective degrees of freedom of a sum of independent contributions.

    Parameters
    ----------
    terms : iterable of (u_i, ν_i)
        Each contribution's standard uncertainty (already multiplied by its sensitivity) and its
        degrees of freedom (``inf`` for a type-B term).
    """
    items = [(float(u), float(v)) for u, v in terms]
    total = sum(u * u for u, _ in items)
    denom = sum(u**4 / v for u, v in items if math.isfinite(v) and v > 0 and u > 0)
    if total == 0.0:
        return math.inf
    return math.inf if denom == 0.0 else total * total / denom


@dataclass(frozen=True)
class LeastSquares:
    """An ordinary least-squares fit ``y ≈ X·β``.

    Attributes
    ----------
    coefficients : ndarray
        β, in the order of the design's columns.
    unscaled_covariance : ndarray
        ``(XᵀX)⁻¹``, computed as ``R⁻¹R⁻ᵀ`` from the QR factorisation of the column-equilibrated
        design (its relative error grows like cond(X), not cond(X)² as ``inv(XᵀX)``'s does).
    residuals : ndarray
        ``y − X·β``.
    dof : int
        Residual degrees of freedom, points − coefficients.
    residual_variance : float
        ``‖y − X·β‖² / dof`` (0 when ``dof`` is 0).
    """

    coefficients: FloatArray
    unscaled_covariance: FloatArray
    residuals: FloatArray
    dof: int
    residual_variance: float

    @property
    def covariance(self) -> FloatArray:
        """Covariance of the coefficients, ``s²·(XᵀX)⁻¹``."""
        return self.residual_variance * self.unscaled_covariance


def least_squares(design: npt.ArrayLike, values: npt.ArrayLike) -> LeastSquares:
    """Least squares by QR (columns scaled to unit norm first, as ``numpy.polyfit`` does).

    Raises
    ------
    ValueError
        When the design's columns are linearly dependent (numerically), so the covariance is
        undefined.
    """
    x = np.asarray(design, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    n, p = x.shape
    scale = np.sqrt(np.sum(x * x, axis=0))
    scale[scale == 0] = 1.0
    q, r = np.linalg.qr(x / scale)
    diag = np.abs(np.diag(r))
    if p == 0 or diag.min() <= max(n, p) * np.finfo(np.float64).eps * diag.max():
        raise ValueError(f"the {n}×{p} design matrix is rank deficient")
    # R is upper triangular and well scaled: solving with it keeps the conditioning of X.
    r_inv = np.linalg.solve(r, np.eye(p))
    coef = (r_inv @ (q.T @ y)) / scale
    cov = (r_inv @ r_inv.T) / np.outer(scale, scale)
    resid = y - q @ (q.T @ y)
    dof = n - p
    s2 = float(resid @ resid) / dof if dof > 0 else 0.0
    return LeastSquares(coef, cov, resid, dof, s2)
