"""`flagellum calibrate`: model fields fitted to measured outputs (flagellum.calibrate)."""

from __future__ import annotations

import sys
from pathlib import Path
from typing import Any

import click

from flagellum.grid import MAX_THREADS
from flagellum_cli.common import emit, handle_errors, output_file


def _check_threads(ctx: click.Context, param: click.Parameter, value: int | None) -> int | None:
    if value is not None and not 1 <= value <= MAX_THREADS:
        raise click.BadParameter(
            f"{value} is out of range: expected 1 to {MAX_THREADS}; omit it for all cores",
            ctx=ctx,
            param=param,
        )
    return value


def _bounds(items: tuple[str, ...]) -> dict[str, tuple[float, float]]:
    out: dict[str, tuple[float, float]] = {}
    for item in items:
        path, sep, rest = item.partition("=")
        low, sep2, high = rest.partition(",")
        try:
            if not (sep and sep2):
                raise ValueError
            out[path.strip()] = (float(low), float(high))
        except ValueError:
            raise click.BadParameter(
                f"{item!r}: give PATH=LOW,HIGH, e.g. tail.stiffness.youngs_modulus=1e5,1e7",
                param_hint="--bounds",
            ) from None
    return out


@click.command("calibrate")
@click.argument("model")
@click.option(
    "--data",
    type=click.Path(dir_okay=False, path_type=Path),
    required=True,
    help="CSV or Parquet table: `omega` [rad/s] and output columns named as the summary keys "
    "(propulsive_force, motor_torque, ...), each with an optional <name>_sigma; or a packaged "
    "dataset: bench-flex-cyl-thrust, bench-flex-rec-thrust (the thesis's bench fits).",
)
@click.option(
    "--fit",
    "fit",
    multiple=True,
    required=True,
    metavar="PATH",
    help="A float field to fit, by dotted path (repeatable), e.g. tail.stiffness.youngs_modulus.",
)
@click.option(
    "--bounds",
    "bounds",
    multiple=True,
    metavar="PATH=LOW,HIGH",
    help="Bounds of a fitted field (repeatable; default 1e-3…1e3 × its value for a positive field).",
)
@click.option(
    "--method",
    type=click.Choice(["auto", "steady", "simulate"]),
    default="auto",
    show_default=True,
    help="Predict each row by a steady state (set-ups invariant about the motor axis) or a "
    "transient; auto picks steady where the set-up allows it.",
)
@click.option(
    "--threads",
    type=int,
    default=None,
    callback=_check_threads,
    help=f"Threads for the transients of a prediction, 1 to {MAX_THREADS} [default: all cores]; "
    "steady predictions run one after another.",
)
@click.option(
    "-o",
    "--output",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the calibrated model as a TOML model file.",
)
@click.option("--json", "as_json", is_flag=True, help="Print the result as one JSON object.")
@handle_errors
def calibrate(
    model: str,
    data: Path,
    fit: tuple[str, ...],
    bounds: tuple[str, ...],
    method: str,
    threads: int | None,
    output: Path | None,
    as_json: bool,
) -> None:
    """Fit model fields to measured outputs by weighted least squares: each data row is
    predicted at its ω, the fields are moved within their bounds to minimize
    χ² = Σ((predicted − measured)/σ)², and the fitted values come with standard errors and
    correlations. Without <name>_sigma columns a column is weighted by its own RMS and the errors
    are scaled by √(χ²/dof). Needs scipy (the `full` extra).

    Exit 0 when the fit converged, 1 when it did not (or a prediction failed), 2 for bad input.

    \b
    Example:
      flagellum calibrate bench-flex-cyl --data bench.csv --fit tail.stiffness.youngs_modulus --json
      flagellum calibrate bench-flex-cyl --data bench-flex-cyl-thrust --fit tail.stiffness.youngs_modulus
    """
    import flagellum.calibration as cal

    dest = output_file(output)
    try:
        result = cal.calibrate(model, data, list(fit), _bounds(bounds), method, threads)
        if dest is not None:
            text = result.model_toml()
            dest.write(lambda f: f.write(text.encode()), binary_file=True)
    finally:
        if dest is not None:
            dest.discard()
    d = result.to_dict()
    if as_json:
        emit(d, True)
    else:
        shown: dict[str, Any] = {"status": d["status"], "method": d["method"]}
        for p, v in d["parameters"].items():
            err = d["standard_errors"][p]
            shown[p] = f"{v:.6g} ± {err:.2g}" if err is not None else f"{v:.6g} (not identifiable)"
        shown["chi2_dof"] = d["chi2_dof"]
        shown["sigma_given"] = d["sigma_given"]
        shown["evaluations"] = d["evaluations"]
        shown["wall_time"] = d["wall_time"]
        emit(shown, False, {"wall_time": "s"}, title=f"calibrate {model} on {data}")
        for row in d["residuals"]:
            click.echo(
                f"  ω = {row['omega']:8.4g} rad/s  {row['output']:<18} measured {row['measured']:.4g}"
                f"  predicted {row['predicted']:.4g}  ({row['normalized']:+.2f} σ)"
            )
    if result.status != "ok":
        sys.exit(1)
