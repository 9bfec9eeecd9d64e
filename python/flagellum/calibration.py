"""Calibration (:func:`flagellum.calibrate`): model fields fitted to measured outputs by weighted
least squares.

The data is a table (CSV or Parquet file, pyarrow Table, pandas DataFrame or a dict of columns)
with a column ``omega`` [rad/s, the model's own scale] and one or more output columns named as the
summary keys (``propulsive_force`` [N], ``motor_torque`` [N·m], ``swimming_speed`` [m/s],
``body_rotation_rate`` [rad/s], ``lateral_force`` [N], ``efficiency``, ``helix_error``), each
with an optional ``<name>_sigma`` (its standard uncertainty, same unit). Each row is predicted by
the model at that ω: the steady state where the set-up allows it (invariant under rotation about
the motor axis), else the summary of a transient (walls, gravity).

The fit minimizes χ² = Σ ((prediction − measurement)/σ)² over the chosen fields (scipy's
``least_squares``, trust-region reflective within the bounds). Without ``<name>_sigma`` a column
is weighted by the RMS of its own values (a relative fit) and the standard errors are scaled by
√(χ²/dof), the usual estimate when the measurement errors are unknown. The Jacobian of the steady
predictions is the core's steady-state sensitivities (implicit function theorem); of transient
predictions, forward differences of one more run per field and row; the transients of one
prediction (every row, and the runs of its differences) go to the core as one batch on
``threads`` threads. Standard errors and correlations come from (JᵀJ)⁻¹ at the optimum (the
linearized covariance). The flexible bench tails of the thesis are packaged datasets
(:data:`BENCH_DATASETS`).
"""

from __future__ import annotations

import json
import math
import os
import time
import warnings
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from os import PathLike
from pathlib import Path
from typing import Any

import numpy as np

from flagellum.errors import InvalidParameterError, ModelValidityError, SolverError, ValidityWarning
from flagellum.model import Model
from flagellum.simulation import FINISHED_STATUSES, resolve_model
from flagellum.steady import steady

__all__ = [
    "BENCH_DATASETS",
    "CALIBRATION_OUTPUTS",
    "Calibration",
    "calibrate",
    "model_toml",
    "transient_outputs",
    "transient_rows",
]

CALIBRATION_OUTPUTS: tuple[str, ...] = (
    "propulsive_force",
    "motor_torque",
    "lateral_force",
    "swimming_speed",
    "body_rotation_rate",
    "efficiency",
    "helix_error",
)
"""The output columns a calibration data table may have (with ``<name>_sigma``)."""


def _bad(name: str, value: Any, expected: str) -> InvalidParameterError:
    return InvalidParameterError(f"invalid parameter `{name}` = {value!r}: expected {expected}")


BENCH_DATASETS: dict[str, Path] = {
    f"{tail}-thrust": Path(__file__).parent / "data" / f"{tail}-thrust.csv"
    for tail in ("bench-flex-cyl", "bench-flex-rec")
}
"""The thesis's flexible bench tails as calibration data, by name (``flagellum calibrate
bench-flex-cyl --data bench-flex-cyl-thrust``): the fits of their measured thrust (Table B.1)
evaluated at as many rates as the thesis tested (9 and 7, §5.4; evenly over 2π…7π and π…7π on
the small system, since the thesis does not list the speeds), converted to the bench presets'
scale by similitude, σ the fits' average scatter (13.3 %, 13.6 %). They are fits, not the
measured points (``flagellum.validation.bench_dataset_table`` writes them)."""


def _columns(data: Any) -> dict[str, np.ndarray]:
    """The data as {column: float array}."""
    if isinstance(data, (str, PathLike)):
        p = Path(data)
        if not p.is_file() and str(data) in BENCH_DATASETS:
            p = BENCH_DATASETS[str(data)]
        if not p.is_file():
            raise _bad(
                "data",
                str(p),
                f"a CSV or Parquet file that exists, or a packaged dataset ({', '.join(BENCH_DATASETS)})",
            )
        if p.suffix.lower() == ".parquet":
            import pyarrow.parquet as pq

            data = pq.read_table(p)
        elif p.suffix.lower() == ".csv":
            import pyarrow.csv as pacsv

            data = pacsv.read_csv(p)
        else:
            raise _bad("data", str(p), "a .csv or .parquet file")
    if hasattr(data, "to_pydict"):
        data = data.to_pydict()
    elif hasattr(data, "to_dict") and hasattr(data, "columns"):
        data = {c: list(data[c]) for c in data.columns}
    if not isinstance(data, Mapping):
        raise _bad(
            "data", type(data).__name__, "a file, a pyarrow Table, a DataFrame or a dict of columns"
        )
    out = {}
    for name, values in data.items():
        try:
            arr = np.asarray([math.nan if v is None else v for v in values], dtype=float)
        except (TypeError, ValueError):
            raise _bad(f"data[{name}]", list(values)[:3], "numbers") from None
        out[str(name)] = arr
    return out


@dataclass(frozen=True)
class Calibration:
    """A calibration's result.

    ``parameters`` {path: value}, ``standard_errors`` {path: σ} and ``correlation`` (matrix in
    the order of ``parameters``); ``chi2_dof`` χ²/(rows·outputs − parameters) (None without
    degrees of freedom); ``residuals`` one dict per data row and output: ``omega``, ``output``,
    ``measured``, ``predicted``, ``sigma``, ``normalized`` ((predicted − measured)/σ);
    ``model`` the calibrated model; ``sigma_given`` whether the data had uncertainties (else the
    errors are scaled by √(χ²/dof)); ``method`` ``steady`` or ``simulate``; ``status`` and
    ``message`` from the least-squares solver; ``evaluations`` model predictions of the whole
    data set; ``wall_time`` [s].
    """

    parameters: dict[str, float]
    standard_errors: dict[str, float | None]
    correlation: list[list[float | None]]
    chi2_dof: float | None
    residuals: list[dict[str, Any]]
    model: Model
    sigma_given: bool
    method: str
    status: str
    message: str
    evaluations: int
    wall_time: float

    def to_dict(self) -> dict[str, Any]:
        """Plain data (the keys of ``flagellum calibrate --json``)."""
        return {
            "parameters": self.parameters,
            "standard_errors": self.standard_errors,
            "correlation": self.correlation,
            "chi2_dof": self.chi2_dof,
            "residuals": self.residuals,
            "model": self.model.to_dict(),
            "sigma_given": self.sigma_given,
            "method": self.method,
            "status": self.status,
            "message": self.message,
            "evaluations": self.evaluations,
            "wall_time": self.wall_time,
        }

    def model_toml(self) -> str:
        """The calibrated model as a TOML model file."""
        return model_toml(self.model)


class _Predictor:
    def __init__(
        self,
        model: Model,
        paths: list[str],
        omega: np.ndarray,
        outputs: list[str],
        method: str,
        threads: int | None,
        upper: list[float],
    ):
        self.model, self.paths, self.omega, self.outputs = model, paths, omega, outputs
        self.method, self.threads, self.upper = method, threads, upper
        self.calls = 0

    def at(self, values: np.ndarray) -> Model:
        return self.model.replace({p: float(v) for p, v in zip(self.paths, values)})

    def predict(
        self, values: np.ndarray, with_jacobian: bool, base: np.ndarray | None = None
    ) -> tuple[np.ndarray, np.ndarray | None]:
        """Predictions (rows × outputs, flattened row-major) and their Jacobian in the values.
        With transients the Jacobian is forward differences of one run per field and row, at
        a step of 1e-3 of the value (large against the runs' noise, small against the
        response's curvature); ``base``, the predictions at ``values`` when known, saves their
        runs."""
        self.calls += 1
        m = self.at(values)
        n, k = len(self.omega), len(self.paths)
        pred = np.empty((n, len(self.outputs)))
        jac = np.empty((n, len(self.outputs), k)) if with_jacobian else None
        if self.method == "steady":
            for i, w in enumerate(self.omega):
                mi = m.replace({"drive.omega": float(w)})
                s = steady(mi, sensitivities=self.paths if with_jacobian else None)
                if not s.converged or s.periodic:
                    raise SolverError(
                        f"no fixed point at ω = {w:g} rad/s with {dict(zip(self.paths, values.tolist()))} "
                        f"({'a cycle' if s.periodic else 'Newton did not converge'})"
                    )
                for j, name in enumerate(self.outputs):
                    v = getattr(s, name)
                    if v is None:
                        raise _bad(
                            "data",
                            name,
                            "an output the model defines (a held body has no speed or efficiency)",
                        )
                    pred[i, j] = v
                    if jac is not None:
                        assert s.sensitivities is not None
                        jac[i, j] = [s.sensitivities[p][name] or 0.0 for p in self.paths]
        else:
            points: list[dict[str, float]] = []
            # a step backwards at an upper bound
            steps = [
                _TRANSIENT_STEP
                * (abs(float(v)) or 1.0)
                * (-1.0 if v + _TRANSIENT_STEP * (abs(float(v)) or 1.0) > up else 1.0)
                for v, up in zip(values, self.upper)
            ]
            known = base is not None
            for w in self.omega:
                point = {"drive.omega": float(w)}
                if not known:
                    points.append(point)
                if jac is not None:
                    for p, v, h in zip(self.paths, values, steps):
                        points.append({**point, p: float(v + h)})
            runs = transient_outputs(m, points, self.outputs, self.threads)
            stride = (0 if known else 1) + (k if jac is not None else 0)
            for i in range(n):
                row = runs[i * stride : (i + 1) * stride]
                pred[i] = base.reshape(n, -1)[i] if base is not None else row[0]
                if jac is not None:
                    shifted = row[0 if known else 1 :]
                    for c, h in enumerate(steps):
                        jac[i, :, c] = (shifted[c] - pred[i]) / h
        return pred.reshape(-1), None if jac is None else jac.reshape(n * len(self.outputs), k)


_TOLERANCES: dict[str, dict[str, float]] = {
    "steady": {"xtol": 1e-12, "ftol": 1e-12, "gtol": 1e-12},
    "simulate": {"xtol": 1e-3, "ftol": 1e-4, "gtol": 1e-8},
}
"""Stopping tolerances of the least-squares fit per prediction method. A transient's summary
moves with its step-size and resistance-refresh decisions (about 1e-5 relative, more with
Stokeslets, whose resistances are refreshed at ``solver.resistance_tolerance``), so a fit on
transients stops when a step changes the fields by less than 1e-3 of their values, or χ² by
less than 1e-4 of itself — far inside any standard error — instead of chasing that noise to
1e-12."""

_TRANSIENT_STEP = 1e-3
"""The relative step of the forward differences of transient predictions."""


def transient_rows(
    model: Model, points: Sequence[Mapping[str, float]], threads: int | None = None
) -> list[dict[str, Any]]:
    """One transient of ``model`` per point ({dotted path: value} changes of it), run by the core
    as one batch on ``threads`` threads (None: every core; Ctrl-C stops it): a summary dict per
    point, with ``status`` and ``message``, in the order of ``points``."""
    from flagellum import _core

    if not points:
        return []
    texts = [json.dumps(dict(p)) for p in points]
    n = (os.cpu_count() or 1) if threads is None else threads
    return list(_core.run_point_overrides("simulate", model.to_json(), texts, n))


def transient_outputs(
    model: Model,
    points: Sequence[Mapping[str, float]],
    outputs: Sequence[str],
    threads: int | None = None,
) -> np.ndarray:
    """The summary ``outputs`` (rows: points, columns: outputs) of one transient of ``model`` per
    point, each point a {dotted path: value} change of it; the runs go to the core as one batch
    on ``threads`` threads (None: every core) and Ctrl-C stops them. A run that does not reach its
    end time raises :class:`SolverError` naming the point; an output the model does not define
    (a held body's speed) raises :class:`InvalidParameterError`."""
    rows = transient_rows(model, points, threads)
    out = np.empty((len(points), len(outputs)))
    for r, (point, row) in enumerate(zip(points, rows)):
        if row["status"] not in FINISHED_STATUSES:
            raise SolverError(
                f"the transient at {dict(point)} failed ({row['status']}: {row['message']})"
            )
        for j, name in enumerate(outputs):
            value = row.get(name)
            if value is None:
                raise _bad("data", name, "outputs the model defines (a held body has no speed)")
            out[r, j] = value
    return out


def calibrate(
    model: Model | str | Mapping[str, Any],
    data: Any,
    fit: Sequence[str],
    bounds: Mapping[str, tuple[float, float]] | None = None,
    method: str = "auto",
    threads: int | None = None,
) -> Calibration:
    """Fit the float fields ``fit`` (dotted paths) of ``model`` to the measured outputs in
    ``data`` (see the module docs). ``bounds`` {path: (low, high)} limits a field (default: its
    registry range, and for a positive field 1e-3…1e3 × its value). ``method`` is ``steady``,
    ``simulate`` or ``auto`` (steady where the set-up allows it). ``threads`` runs the transients
    of a prediction in parallel (None: every core; steady predictions run one after another)."""
    try:
        from scipy.optimize import least_squares
    except ImportError:  # pragma: no cover
        raise InvalidParameterError(
            "invalid parameter `calibrate`: calibration needs scipy; install it with pip install './[full]'"
        ) from None
    from flagellum import _core
    from flagellum.sweep import _check_threads

    clock = time.perf_counter()
    threads = _check_threads(threads)
    m = resolve_model(model)
    if isinstance(fit, str) or not isinstance(fit, Sequence) or not fit:
        raise _bad("fit", fit, "a non-empty list of dotted field paths")
    paths = list(dict.fromkeys(fit))
    x0 = []
    for p in paths:
        info = _core.field(p)
        if info["type"] != "float":
            raise _bad("fit", p, "float fields (an integer or a name cannot be fitted)")
        v = m.get(p)
        if not isinstance(v, (int, float)) or not math.isfinite(v):
            raise _bad("fit", p, "a field with a value in this model")
        x0.append(float(v))
    cols = _columns(data)
    if "omega" not in cols:
        raise _bad("data", sorted(cols), "a column `omega` [rad/s]")
    omega = cols["omega"]
    if omega.size == 0 or not np.all(np.isfinite(omega)) or np.any(omega == 0):
        raise _bad("data[omega]", omega.tolist()[:5], "finite non-zero rates [rad/s], one per row")
    outputs = [c for c in CALIBRATION_OUTPUTS if c in cols]
    if not outputs:
        raise _bad(
            "data", sorted(cols), f"one or more output columns ({', '.join(CALIBRATION_OUTPUTS)})"
        )
    unknown = sorted(
        c
        for c in cols
        if c != "omega" and c not in outputs and c.removesuffix("_sigma") not in outputs
    )
    if unknown:
        raise _bad(
            f"data[{unknown[0]}]",
            unknown[0],
            f"omega, outputs ({', '.join(CALIBRATION_OUTPUTS)}) and their _sigma",
        )
    y = np.stack([cols[o] for o in outputs], axis=1)
    if not np.all(np.isfinite(y)):
        raise _bad(
            "data", outputs, "finite measured values (a missing value belongs in another table)"
        )
    sigma_given = all(f"{o}_sigma" in cols for o in outputs)
    if sigma_given:
        sigma = np.stack([cols[f"{o}_sigma"] for o in outputs], axis=1)
        if not np.all(np.isfinite(sigma) & (sigma > 0)):
            raise _bad("data", [f"{o}_sigma" for o in outputs], "uncertainties > 0")
    else:
        rms = np.sqrt(np.mean(y**2, axis=0))
        sigma = np.broadcast_to(np.where(rms > 0, rms, 1.0), y.shape).copy()

    lo, hi = [], []
    for p, v in zip(paths, x0):
        info = _core.field(p)
        fmin = info.get("min")
        fmax = info.get("max")
        b = (bounds or {}).get(p)
        if b is not None:
            if (
                len(b) != 2
                or not all(isinstance(e, (int, float)) and math.isfinite(e) for e in b)
                or not b[0] < b[1]
            ):
                raise _bad(f"bounds[{p}]", b, "(low, high) with low < high")
            low, high = float(b[0]), float(b[1])
        elif v > 0 and (fmin is None or fmin >= 0):
            low, high = v * 1e-3, v * 1e3
        else:
            low, high = (
                (-math.inf if fmin is None else float(fmin)),
                (math.inf if fmax is None else float(fmax)),
            )
        if fmin is not None and low < fmin:
            raise _bad(
                f"bounds[{p}]", (low, high), f"bounds within the field's range ({info['expected']})"
            )
        if fmin is not None and low == fmin:
            low = math.nextafter(low, math.inf)
        if not low <= v <= high:
            raise _bad(f"bounds[{p}]", (low, high), f"bounds around the model's value {v:g}")
        lo.append(low)
        hi.append(high)

    if method not in ("auto", "steady", "simulate"):
        raise _bad("method", method, '"auto", "steady" or "simulate"')
    if method == "auto":
        try:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ValidityWarning)
                steady(m.replace({"drive.omega": float(omega[0])}))
            method = "steady"
        except ModelValidityError:
            method = "simulate"
    predictor = _Predictor(m, paths, omega, outputs, method, threads, hi)
    # a field with positive bounds is fitted in ln(value), the others scaled by their value:
    # stiffnesses and drag factors act multiplicatively, and in the logarithm the steps are
    # larger and fewer
    log = np.array([low > 0 for low in lo])
    scale = np.array([abs(v) or 1.0 for v in x0])

    def to_z(v: Any) -> np.ndarray:
        v = np.asarray(v, dtype=float)
        return np.where(log, np.log(np.where(log, v, 1.0)), v / scale)

    def to_values(z: np.ndarray) -> np.ndarray:
        return np.where(log, np.exp(np.where(log, z, 0.0)), z * scale)

    def dvalues_dz(z: np.ndarray) -> np.ndarray:
        return np.where(log, to_values(z), scale)

    w = 1.0 / sigma.reshape(-1)
    y_flat = y.reshape(-1)
    cache: dict[bytes, tuple[np.ndarray, np.ndarray | None]] = {}

    def evaluate(z: np.ndarray, with_jacobian: bool) -> tuple[np.ndarray, np.ndarray | None]:
        """Predictions at z, and their Jacobian in the fields when asked: least squares
        evaluates trial points it may reject, so the Jacobian (one more run per field and row
        with transients) is computed only where it asks for one."""
        key = np.asarray(z).tobytes()
        hit = cache.get(key)
        if hit is None or (with_jacobian and hit[1] is None):
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ValidityWarning)
                out = predictor.predict(
                    to_values(np.asarray(z)),
                    with_jacobian=with_jacobian,
                    base=None if hit is None else hit[0],
                )
                cache.clear()
                cache[key] = out
        return cache[key]

    def residual(z: np.ndarray) -> np.ndarray:
        pred, _ = evaluate(z, with_jacobian=False)
        out: np.ndarray = (pred - y_flat) * w
        return out

    def jacobian(z: np.ndarray) -> np.ndarray:
        _, jac = evaluate(z, with_jacobian=True)
        assert jac is not None
        out: np.ndarray = jac * w[:, None] * dvalues_dz(np.asarray(z))[None, :]
        return out

    fit_result = least_squares(
        residual,
        to_z(x0),
        jac=jacobian,
        bounds=(to_z(lo), to_z(hi)),
        method="trf",
        x_scale="jac",
        **_TOLERANCES[method],
        max_nfev=200,
    )
    values = to_values(fit_result.x)
    r = residual(fit_result.x)
    jac = jacobian(fit_result.x) / dvalues_dz(fit_result.x)[None, :]
    chi2 = float(r @ r)
    dof = r.size - len(paths)
    chi2_dof = chi2 / dof if dof > 0 else None
    try:
        cov = np.linalg.inv(jac.T @ jac)
        if not sigma_given and chi2_dof is not None:
            cov = cov * chi2_dof
        errors = np.sqrt(np.clip(np.diag(cov), 0, None))
        corr = cov / np.outer(errors, errors)
        stderr: dict[str, float | None] = {p: float(e) for p, e in zip(paths, errors)}
        correlation: list[list[float | None]] = [[float(c) for c in row] for row in corr]
    except np.linalg.LinAlgError:
        # not identifiable from these data: the fields move the outputs together
        stderr = {p: None for p in paths}
        correlation = [[None for _ in paths] for _ in paths]
    pred, _ = evaluate(fit_result.x, with_jacobian=False)
    rows = []
    for i, om in enumerate(omega):
        for j, name in enumerate(outputs):
            k = i * len(outputs) + j
            rows.append(
                {
                    "omega": float(om),
                    "output": name,
                    "measured": float(y[i, j]),
                    "predicted": float(pred[k]),
                    "sigma": float(sigma[i, j]),
                    "normalized": float(r[k]),
                }
            )
    return Calibration(
        parameters={p: float(v) for p, v in zip(paths, values)},
        standard_errors=stderr,
        correlation=correlation,
        chi2_dof=chi2_dof,
        residuals=rows,
        model=predictor.at(values),
        sigma_given=sigma_given,
        method=method,
        status="ok" if fit_result.success else "not_converged",
        message=str(fit_result.message),
        evaluations=predictor.calls,
        wall_time=time.perf_counter() - clock,
    )


def _toml_value(v: Any) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, int):
        return str(v)
    if isinstance(v, float):
        if not math.isfinite(v):
            raise _bad("model", v, "finite numbers")
        return repr(v)
    if isinstance(v, str):
        return '"' + v.replace("\\", "\\\\").replace('"', '\\"') + '"'
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(e) for e in v) + "]"
    if isinstance(v, Mapping):
        return (
            "{ "
            + ", ".join(f"{k} = {_toml_value(e)}" for k, e in v.items() if e is not None)
            + " }"
        )
    raise _bad("model", v, "TOML values")


def model_toml(model: Model) -> str:
    """A model as the text of a TOML model file (null fields left out: they take their
    defaults); ``Model.from_toml`` of the text gives the model back."""
    lines: list[str] = []

    def table(prefix: str, data: Mapping[str, Any]) -> None:
        scalars = {
            k: v
            for k, v in data.items()
            if v is not None
            and not isinstance(v, Mapping)
            and not (isinstance(v, list) and v and all(isinstance(e, Mapping) for e in v))
        }
        if prefix and (scalars or not data):
            lines.append(f"\n[{prefix}]")
        for k, v in scalars.items():
            lines.append(f"{k} = {_toml_value(v)}")
        for k, v in data.items():
            name = f"{prefix}.{k}" if prefix else k
            if isinstance(v, Mapping):
                table(name, v)
            elif isinstance(v, list) and v and all(isinstance(e, Mapping) for e in v):
                for e in v:
                    lines.append(f"\n[[{name}]]")
                    for kk, vv in e.items():
                        if vv is not None:
                            lines.append(f"{kk} = {_toml_value(vv)}")

    table("", model.to_dict())
    return "\n".join(lines).lstrip("\n") + "\n"
