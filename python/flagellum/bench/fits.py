"""Curve fits per tail across speeds and comparison with the package's models.

Fits are polynomials in ω/π, as in thesis Tables A.5 and B.1: ``linear`` (a·x + b),
``linear0`` (a·x, through zero) and ``quadratic`` (a·x² + b·x + c), by ordinary least squares.
The error statistics are the thesis's: "Avg. Error" and "Max. Error" are the mean and largest
|y − ŷ|/|y| over the data points.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np
import numpy.typing as npt

from flagellum.bench._stats import CONFIDENCE, coverage_factor, least_squares
from flagellum.bench._units import bench_table
from flagellum.bench.io import BenchDataError, describe_table
from flagellum.errors import InvalidParameterError

if TYPE_CHECKING:
    import pandas as pd
    import pyarrow as pa

__all__ = [
    "FIT_MODELS",
    "Comparison",
    "CurveFit",
    "CurveFits",
    "compare",
    "fit_by_tail",
    "fit_curve",
    "results_table",
]

FIT_MODELS: tuple[str, ...] = ("linear", "linear0", "quadratic")
"""Fit models: a·x + b, a·x, a·x² + b·x + c with x = ω/π."""

_POWERS = {"linear": (1, 0), "linear0": (1,), "quadratic": (2, 1, 0)}
FloatArray = npt.NDArray[np.float64]


def _unit(quantity: str) -> str:
    """The unit of a fitted quantity: the core's table, then the bench's own quantities."""
    from flagellum._tables import unit_of
    from flagellum.bench._units import BENCH_UNITS

    return unit_of(quantity) or BENCH_UNITS.get(quantity, "")


@dataclass(frozen=True)
class CurveFit:
    """A least-squares curve y(ω) = Σ cₖ (ω/π)^k for one tail.

    Attributes
    ----------
    tail : str
        Tail configuration.
    quantity : str
        Fitted column (e.g. ``propulsive_force`` [N]).
    model : str
        ``linear``, ``linear0`` or ``quadratic``.
    powers : tuple of int
        Powers of ω/π of the coefficients.
    coefficients : tuple of float
        cₖ in the order of ``powers`` (highest first) [unit of y].
    standard_errors : tuple of float
        Their standard errors.
    covariance : tuple of tuple of float
        Their covariance.
    intervals : tuple of tuple of float
        95 % confidence intervals of the coefficients.
    n_points, dof : int
        Points and residual degrees of freedom.
    residual_std : float
        Residual standard deviation [unit of y].
    r_squared : float
        Coefficient of determination [-].
    mean_abs_relative_error, max_abs_relative_error : float
        Thesis "Avg. Error" / "Max. Error": mean and max of |y − ŷ|/|y| [-].
    mean_abs_error, max_abs_error : float
        Mean and max |y − ŷ| [unit of y].
    x_scale : float
        x = ω/x_scale (π).
    """

    tail: str
    quantity: str
    model: str
    powers: tuple[int, ...]
    coefficients: tuple[float, ...]
    standard_errors: tuple[float, ...]
    covariance: tuple[tuple[float, ...], ...]
    intervals: tuple[tuple[float, float], ...]
    n_points: int
    dof: int
    residual_std: float
    r_squared: float
    mean_abs_relative_error: float
    max_abs_relative_error: float
    mean_abs_error: float
    max_abs_error: float
    x_scale: float = math.pi

    def predict(self, omega: npt.ArrayLike) -> FloatArray:
        """ŷ at small-system rates ω [rad/s]."""
        x = np.asarray(omega, dtype=np.float64) / self.x_scale
        return sum(c * x**p for c, p in zip(self.coefficients, self.powers))  # type: ignore[return-value]

    def prediction_standard_error(self, omega: npt.ArrayLike) -> FloatArray:
        """Standard error of the fitted curve at ω [rad/s]."""
        x = np.atleast_1d(np.asarray(omega, dtype=np.float64)) / self.x_scale
        basis = np.column_stack([x**p for p in self.powers])
        cov = np.asarray(self.covariance)
        return np.sqrt(np.einsum("ij,jk,ik->i", basis, cov, basis))

    def equation(self) -> str:
        """E.g. ``F_R0 = 5.21e-09(ω/π) - 4.77e-11``."""
        symbol = {"propulsive_force": "F_R0", "motor_torque": "M_R0"}.get(
            self.quantity, self.quantity
        )
        parts = []
        for c, p in zip(self.coefficients, self.powers):
            term = f"{abs(c):.3g}" + {0: "", 1: "(ω/π)"}.get(p, f"(ω/π)^{p}")
            sign = "-" if c < 0 else "+"
            parts.append((sign, term))
        text = ("-" if parts[0][0] == "-" else "") + parts[0][1]
        for sign, term in parts[1:]:
            text += f" {sign} {term}"
        return f"{symbol} = {text}"

    def to_dict(self) -> dict[str, Any]:
        """Plain values, with the equation."""
        return {
            "tail": self.tail,
            "quantity": self.quantity,
            "model": self.model,
            "equation": self.equation(),
            "powers": list(self.powers),
            "coefficients": list(self.coefficients),
            "standard_errors": list(self.standard_errors),
            "intervals": [list(i) for i in self.intervals],
            "n_points": self.n_points,
            "dof": self.dof,
            "residual_std": self.residual_std,
            "r_squared": self.r_squared,
            "mean_abs_relative_error": self.mean_abs_relative_error,
            "max_abs_relative_error": self.max_abs_relative_error,
            "mean_abs_error": self.mean_abs_error,
            "max_abs_error": self.max_abs_error,
        }


def fit_curve(
    omega: npt.ArrayLike,
    values: npt.ArrayLike,
    model: str = "linear",
    *,
    tail: str = "",
    quantity: str = "propulsive_force",
    x_scale: float = math.pi,
) -> CurveFit:
    """Least-squares fit of ``values`` against ω/π.

    Raises
    ------
    InvalidParameterError
        Unknown model, or not more points than coefficients.
    """
    if model not in _POWERS:
        raise InvalidParameterError(
            f"invalid parameter `model` = {model!r}: expected one of {list(FIT_MODELS)}"
        )
    w = np.asarray(omega, dtype=np.float64)
    y = np.asarray(values, dtype=np.float64)
    keep = np.isfinite(w) & np.isfinite(y)
    w, y = w[keep], y[keep]
    powers = _POWERS[model]
    if y.size <= len(powers) or np.unique(w).size < len(powers):
        raise InvalidParameterError(
            f"invalid parameter `values`: too few points for a {model} fit of "
            f"{quantity}{' for tail ' + repr(tail) if tail else ''}: {y.size} finite point(s) at "
            f"{np.unique(w).size} rate(s); a {model} fit needs more than {len(powers)} points at "
            f">= {len(powers)} rates"
        )
    x = w / x_scale
    basis = np.column_stack([x**p for p in powers])
    try:
        fit = least_squares(basis, y)
    except ValueError:
        raise InvalidParameterError(
            f"invalid parameter `omega` ({tail or quantity}): the rates "
            f"{np.unique(w).tolist()} cannot determine a {model} fit"
        ) from None
    coef, resid, dof, s2 = fit.coefficients, fit.residuals, fit.dof, fit.residual_variance
    cov = fit.covariance
    se = np.sqrt(np.diag(cov))
    k = coverage_factor(dof)
    ss_tot = float(np.sum((y - y.mean()) ** 2))
    with np.errstate(divide="ignore", invalid="ignore"):
        rel = np.abs(resid) / np.abs(y)
    rel = rel[np.isfinite(rel)]
    return CurveFit(
        tail=tail,
        quantity=quantity,
        model=model,
        powers=powers,
        coefficients=tuple(float(c) for c in coef),
        standard_errors=tuple(float(s) for s in se),
        covariance=tuple(tuple(float(v) for v in row) for row in cov),
        intervals=tuple((float(c - k * s), float(c + k * s)) for c, s in zip(coef, se)),
        n_points=int(y.size),
        dof=dof,
        residual_std=math.sqrt(s2),
        r_squared=1.0 - float(resid @ resid) / ss_tot if ss_tot > 0 else math.nan,
        mean_abs_relative_error=float(np.mean(rel)) if rel.size else math.nan,
        max_abs_relative_error=float(np.max(rel)) if rel.size else math.nan,
        mean_abs_error=float(np.mean(np.abs(resid))),
        max_abs_error=float(np.max(np.abs(resid))),
        x_scale=x_scale,
    )


def results_table(results: Any) -> pa.Table:
    """An Arrow table from results (ThrustResults, TorqueResults), a DataFrame or a file path."""
    import pyarrow as pa

    if isinstance(results, (str, Path)):
        from flagellum.bench.io import read_results

        return read_results(results)
    if isinstance(results, pa.Table):
        return results
    if hasattr(results, "to_arrow"):
        return results.to_arrow()  # type: ignore[no-any-return]
    return pa.Table.from_pandas(results, preserve_index=False)


@dataclass(frozen=True)
class CurveFits:
    """Fits of several tails and models.

    Attributes
    ----------
    fits : tuple of CurveFit
        One per tail and model.
    skipped : tuple of (tail, model, reason)
        Fits that were asked for among several models but have too few points.
    """

    fits: tuple[CurveFit, ...]
    skipped: tuple[tuple[str, str, str], ...] = ()

    def get(self, tail: str, model: str = "linear") -> CurveFit:
        """The fit of one tail and model."""
        for f in self.fits:
            if f.tail == tail and f.model == model:
                return f
        raise KeyError(f"no {model} fit for tail {tail!r}")

    def to_arrow(self) -> pa.Table:
        """One row per fit; coefficients as ``coefficient_2``, ``coefficient_1``, ``coefficient_0``."""
        import pyarrow as pa

        cols: dict[str, Any] = {
            "tail": pa.array([f.tail for f in self.fits], pa.string()),
            "quantity": pa.array([f.quantity for f in self.fits], pa.string()),
            "model": pa.array([f.model for f in self.fits], pa.string()),
            "equation": pa.array([f.equation() for f in self.fits], pa.string()),
        }
        units: dict[str, str] = {}
        for p in (2, 1, 0):
            for suffix in ("", "_standard_error"):
                name = f"coefficient_{p}{suffix}"
                vals = []
                for f in self.fits:
                    src = f.coefficients if suffix == "" else f.standard_errors
                    vals.append(src[f.powers.index(p)] if p in f.powers else math.nan)
                cols[name] = np.array(vals, dtype=np.float64)
        for name in ("n_points", "dof"):
            cols[name] = np.array([getattr(f, name) for f in self.fits], dtype=np.int64)
        for name in (
            "residual_std",
            "r_squared",
            "mean_abs_relative_error",
            "max_abs_relative_error",
            "mean_abs_error",
            "max_abs_error",
        ):
            cols[name] = np.array([getattr(f, name) for f in self.fits], dtype=np.float64)
        if self.fits:
            unit = _unit(self.fits[0].quantity)
            for name in ("residual_std", "mean_abs_error", "max_abs_error") + tuple(
                f"coefficient_{p}{s}" for p in (2, 1, 0) for s in ("", "_standard_error")
            ):
                units[name] = unit
        return bench_table(
            cols, {"model": "bench.fits", "x": "omega/pi", "confidence": CONFIDENCE}, units
        )

    def to_pandas(self) -> pd.DataFrame:
        """One row per fit (needs pandas)."""
        return self.to_arrow().to_pandas()


_PRODUCERS = "`flagellum bench thrust` or `flagellum bench torque`"


def _source(results: Any, source: str, default: str) -> str:
    if source:
        return source
    return str(results) if isinstance(results, (str, Path)) else default


def _is_numeric(table: pa.Table, name: str) -> bool:
    import pyarrow as pa

    kind = table.schema.field(name).type
    return bool(pa.types.is_integer(kind) or pa.types.is_floating(kind))


def _checked_columns(
    table: pa.Table, source: str, quantity: str, omega_column: str, role: str
) -> None:
    """Refuse a table that lacks the ω or tail column, or whose ``quantity`` is not numeric.

    ``role`` is ``results`` (needs ``tail``) or ``reference`` (a dataset: ω and the quantity).
    """
    structural = [omega_column] + (["tail"] if role == "results" else [])
    names = table.column_names
    missing = [c for c in structural if c not in names]
    if missing:
        lacking = missing + ([quantity] if quantity not in names else [])
        expected = (
            f"a bench results table from {_PRODUCERS} (columns tail, {omega_column} and {quantity})"
            if role == "results"
            else f"a reference dataset with columns {omega_column} and {quantity} (e.g. a "
            "sweep or an rft table)"
        )
        raise BenchDataError(
            source, f"is {describe_table(table)}, not {expected}: it lacks column(s) {lacking}"
        )
    if table.num_rows == 0:
        raise BenchDataError(source, f"has no rows (columns {names})")
    numeric = [c for c in names if _is_numeric(table, c)]
    if quantity not in names:
        raise InvalidParameterError(
            f"invalid parameter `quantity` = {quantity!r}: {source} has no such column; its "
            f"numeric columns are {numeric}"
        )
    if not _is_numeric(table, quantity):
        raise InvalidParameterError(
            f"invalid parameter `quantity` = {quantity!r}: column {quantity!r} of {source} is "
            f"{table.schema.field(quantity).type}, not a number; numeric columns: {numeric}"
        )
    if not _is_numeric(table, omega_column):
        raise BenchDataError(
            source,
            f"column {omega_column!r} is "
            f"{table.schema.field(omega_column).type}, not a rate [rad/s]",
        )


def _column(table: pa.Table, name: str) -> FloatArray:
    return np.asarray(table.column(name).to_numpy(zero_copy_only=False), dtype=np.float64)


def fit_by_tail(
    results: Any,
    quantity: str = "propulsive_force",
    models: Sequence[str] = FIT_MODELS,
    omega_column: str = "omega",
    *,
    source: str = "",
) -> CurveFits:
    """Fit every tail of a results table with each model (rows with NaN values are skipped).

    Parameters
    ----------
    results : ThrustResults, TorqueResults, Arrow table, DataFrame or path
        Needs ``tail``, ``omega_column`` and ``quantity``.
    source : str
        Name of the results in errors (default: the path, or "results").

    A tail with too few points for one of several ``models`` is listed in ``skipped``; with a
    single model it is an error.

    Raises
    ------
    BenchDataError
        When ``results`` is not a bench results table (e.g. a sweep shard), has no finite
        ``quantity``, or too few points for any fit.
    InvalidParameterError
        When ``quantity`` is not a numeric column, or a model is unknown.
    """
    for model in models:
        if model not in _POWERS:
            raise InvalidParameterError(
                f"invalid parameter `model` = {model!r}: expected one of {list(FIT_MODELS)}"
            )
    table = results_table(results)
    source = _source(results, source, "results")
    _checked_columns(table, source, quantity, omega_column, "results")
    omega = _column(table, omega_column)
    values = _column(table, quantity)
    tails = np.asarray([str(t) for t in table.column("tail").to_pylist()], dtype=object)
    finite = np.isfinite(values) & np.isfinite(omega)
    if not finite.any():
        raise BenchDataError(
            source,
            f"has no row with a finite {omega_column} and {quantity} ({table.num_rows} row(s))",
        )
    fits = []
    skipped = []
    for tail in sorted(set(tails[finite])):
        sel = (tails == tail) & finite
        for model in models:
            try:
                fits.append(
                    fit_curve(omega[sel], values[sel], model, tail=str(tail), quantity=quantity)
                )
            except InvalidParameterError as err:
                if len(models) == 1:
                    raise BenchDataError(source, str(err).split(": ", 1)[-1]) from None
                skipped.append((str(tail), model, str(err).split(": ", 1)[-1]))
    if not fits:
        detail = "; ".join(reason for _, _, reason in skipped)
        raise BenchDataError(source, f"no fit is possible ({detail})")
    return CurveFits(tuple(fits), tuple(skipped))


@dataclass(frozen=True)
class Comparison:
    """Measured means per tail and speed against a model at the same small-system rates.

    Attributes
    ----------
    quantity : str
        Compared column.
    reference_name : str
        What the reference is (e.g. ``rft``).
    rows : tuple of dict
        ``tail``, ``omega`` [rad/s], ``n``, ``measured``, ``measured_standard_error``,
        ``reference``, ``difference`` (measured − reference), ``relative_difference`` [-].
    """

    quantity: str
    reference_name: str
    rows: tuple[dict[str, Any], ...]

    def to_arrow(self) -> pa.Table:
        """One row per tail and speed."""
        import pyarrow as pa

        keys = [
            "tail",
            "omega",
            "n",
            "measured",
            "measured_standard_error",
            "reference",
            "difference",
            "relative_difference",
        ]
        cols: dict[str, Any] = {"tail": pa.array([r["tail"] for r in self.rows], pa.string())}
        for k in keys[1:]:
            cols[k] = np.array(
                [r[k] for r in self.rows], dtype=np.int64 if k == "n" else np.float64
            )
        unit = _unit(self.quantity)
        return bench_table(
            cols,
            {"model": "bench.compare", "quantity": self.quantity, "reference": self.reference_name},
            {k: unit for k in ("measured", "measured_standard_error", "reference", "difference")},
        )

    def to_pandas(self) -> pd.DataFrame:
        """One row per tail and speed (needs pandas)."""
        return self.to_arrow().to_pandas()


def _reference_function(
    reference: Any, quantity: str
) -> tuple[Callable[[FloatArray], FloatArray], str]:
    if isinstance(reference, str) and reference in ("rft",):
        import flagellum

        def rft_values(w: FloatArray) -> FloatArray:
            return np.asarray(getattr(flagellum.rft(w, dof=0), quantity))

        return rft_values, "rft (Lighthill coefficients, reference helix, 0 DOF)"
    if callable(reference):
        return (lambda w: np.asarray(reference(w), dtype=np.float64)), getattr(
            reference, "__name__", "callable"
        )
    if hasattr(reference, "omega") and hasattr(reference, "columns"):
        if quantity not in reference.columns:
            raise InvalidParameterError(
                f"invalid parameter `reference`: the dataset has no {quantity!r}; it has "
                f"{sorted(reference.columns)}"
            )
        w_ref = np.asarray(reference.omega, dtype=np.float64)
        y_ref = np.asarray(reference.columns[quantity], dtype=np.float64)
        name = "dataset"
    else:
        table = results_table(reference)
        name = str(reference) if isinstance(reference, (str, Path)) else "dataset"
        # a sweep that varies ω has it once, as its axis column `drive_omega`
        names = table.column_names
        omega = "drive_omega" if "omega" not in names and "drive_omega" in names else "omega"
        _checked_columns(
            table,
            name if name != "dataset" else "the reference dataset",
            quantity,
            omega,
            "reference",
        )
        w_ref = _column(table, omega)
        y_ref = _column(table, quantity)
    keep = np.isfinite(w_ref) & np.isfinite(y_ref)
    w_ref, y_ref = w_ref[keep], y_ref[keep]
    if w_ref.size == 0:
        raise InvalidParameterError(
            f"invalid parameter `reference` ({name}): no row with a finite omega and {quantity}"
        )
    order = np.argsort(w_ref)
    w_ref, y_ref = w_ref[order], y_ref[order]

    def interpolated(w: FloatArray) -> FloatArray:
        out = np.interp(w, w_ref, y_ref)
        return np.where((w >= w_ref[0]) & (w <= w_ref[-1]), out, np.nan)

    return interpolated, name


def compare(
    results: Any, reference: Any = "rft", quantity: str = "propulsive_force", *, source: str = ""
) -> Comparison:
    """Compare measured means per tail and speed set-point with a reference at the same ω_A.

    Parameters
    ----------
    results : ThrustResults, TorqueResults, Arrow table, DataFrame or path
        Needs ``tail``, ``omega`` and ``quantity`` (and ``speed_setpoint_rpm`` to group runs).
    reference : "rft", RftResult, table/DataFrame/path with ``omega`` and ``quantity``, or callable
        ``"rft"`` evaluates :func:`flagellum.rft` (0 DOF) exactly at the measured rates; datasets
        are interpolated linearly (NaN outside their range).
    quantity : str
        ``propulsive_force`` [N] or ``motor_torque`` [N·m].
    source : str
        Name of the results in errors (default: the path, or "results").
    """
    table = results_table(results)
    _checked_columns(table, _source(results, source, "results"), quantity, "omega", "results")
    omega = _column(table, "omega")
    values = _column(table, quantity)
    tails = table.column("tail").to_pylist()
    if "speed_setpoint_rpm" in table.column_names and _is_numeric(table, "speed_setpoint_rpm"):
        keys = _column(table, "speed_setpoint_rpm")
        keys = np.where(np.isfinite(keys), keys, np.round(omega, 3))
    else:
        keys = np.round(omega, 3)
    func, name = _reference_function(reference, quantity)
    groups: dict[tuple[str, float], list[int]] = {}
    for i, (tail, key, v) in enumerate(zip(tails, keys, values)):
        if np.isfinite(v):
            groups.setdefault((tail, float(key)), []).append(i)
    rows: list[dict[str, Any]] = []
    for (tail, _), idx in sorted(groups.items(), key=lambda kv: (kv[0][0], np.mean(omega[kv[1]]))):
        w = float(np.mean(omega[idx]))
        y = values[idx]
        se = float(np.std(y, ddof=1) / math.sqrt(y.size)) if y.size > 1 else math.nan
        rows.append(
            {
                "tail": tail,
                "omega": w,
                "n": int(y.size),
                "measured": float(y.mean()),
                "measured_standard_error": se,
            }
        )
    ref = func(np.array([r["omega"] for r in rows])) if rows else np.array([])
    for r, value in zip(rows, ref):
        r["reference"] = float(value)
        r["difference"] = r["measured"] - float(value)
        r["relative_difference"] = r["difference"] / float(value) if value != 0 else math.nan
    return Comparison(quantity, name, tuple(rows))
