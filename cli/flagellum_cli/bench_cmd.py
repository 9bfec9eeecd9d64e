"""``flagellum bench``: the test-bench data pipeline (thesis §5.3) — parsing and printing only."""

from __future__ import annotations

import functools
import math
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import click

from flagellum_cli.common import emit, handle_errors, json_option

F = TypeVar("F", bound=Callable[..., Any])

RUNS = click.argument("runs", type=click.Path(exists=True, path_type=Path))
TABLE_SUFFIXES = (".parquet", ".pq", ".csv")


def _guard(func: F) -> F:
    """A missing bench dependency: its message (how to install it) and exit 1, no traceback."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        from flagellum.bench._deps import MissingDependencyError

        try:
            return func(*args, **kwargs)
        except MissingDependencyError as err:
            click.echo(f"error: {err}", err=True)
            sys.exit(1)

    return wrapper  # type: ignore[return-value]


def _number(
    low: float | None = None, *, low_open: bool = False, high: float | None = None, what: str = ""
) -> Callable[[click.Context, click.Parameter, Any], Any]:
    """Option callback: a finite number in [low, high] (low excluded with ``low_open``)."""

    def check(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        if value is None:
            return value
        ok = math.isfinite(value)
        if ok and low is not None:
            ok = value > low if low_open else value >= low
        if ok and high is not None:
            ok = value <= high
        if not ok:
            bounds = []
            if low is not None:
                bounds.append(f"{'>' if low_open else '>='} {low:g}")
            if high is not None:
                bounds.append(f"<= {high:g}")
            expected = "a finite number" + (" " + " and ".join(bounds) if bounds else "")
            raise click.BadParameter(f"{value!r}: expected {expected}{what}")
        return value

    return check


POSITIVE = _number(0.0, low_open=True)


def _table_output(ctx: click.Context, param: click.Parameter, value: Path | None) -> Path | None:
    if value is not None and value.suffix.lower() not in TABLE_SUFFIXES:
        raise click.BadParameter(
            f"{str(value)!r}: a table is written as Parquet or CSV; the file name must end in one "
            f"of {', '.join(TABLE_SUFFIXES)}"
        )
    return value


def _reference(ctx: click.Context, param: click.Parameter, value: str | None) -> str | None:
    if value is None or value == "rft":
        return value
    if not Path(value).is_file():
        raise click.BadParameter(
            f"{value!r}: expected 'rft' or an existing dataset file (.parquet or .csv with the "
            "columns omega and the fitted quantity)"
        )
    return value


def _default_quantity(table: Any, path: Path) -> str:
    """propulsive_force, or motor_torque for torque tables; an error naming the file otherwise."""
    from flagellum.bench.io import BenchDataError, describe_table

    for name in ("motor_torque", "propulsive_force"):
        if name in table.column_names:
            return name
    raise BenchDataError(
        path,
        f"is {describe_table(table)}, not a bench results table from `flagellum bench "
        "thrust` or `flagellum bench torque`: it has neither propulsive_force nor motor_torque "
        "(name another column with --quantity)",
    )


def _similitude_options(func: Any) -> Any:
    options = [
        click.option(
            "--scale",
            type=float,
            default=20.0,
            show_default=True,
            callback=POSITIVE,
            help="L_B/L_A.",
        ),
        click.option(
            "--density-b",
            type=float,
            default=875.0,
            show_default=True,
            callback=POSITIVE,
            help="Bench fluid density [kg/m³] (Shell Tellus 100).",
        ),
        click.option(
            "--viscosity-b",
            type=float,
            default=0.299,
            show_default=True,
            callback=POSITIVE,
            help="Bench fluid viscosity [Pa·s].",
        ),
    ]
    for option in reversed(options):
        func = option(func)
    return func


WINDOW = click.option(
    "--window",
    type=click.IntRange(min=1),
    default=100,
    show_default=True,
    help="Moving-average length [samples].",
)


def _fluid(density_b: float, viscosity_b: float) -> Any:
    import flagellum

    return flagellum.Fluid(viscosity_b, density_b)


def _finish(failures: list[dict[str, str]]) -> None:
    """Report bad files on stderr and exit 3 when a batch had some."""
    for f in failures:
        click.echo(f"error: {f['file']}: {f['problem']}", err=True)
    if failures:
        click.echo(f"{len(failures)} bad file(s) skipped; the others were processed", err=True)
        sys.exit(3)


@click.group()
def bench() -> None:
    """Test-bench data pipeline: load-cell and motor records → scaled thrust and torque.

    A run directory holds one CSV or Parquet file per run and a manifest.csv (columns file, kind
    = beam|thrust|torque, tail, bench, mass [kg], speed_setpoint_rpm, motor_speed_rpm; see
    docs/bench.md). A batch processes every good file, reports each bad one on stderr and exits
    with status 3 when some were bad.

    \b
    Examples:
      flagellum bench synth --output RUNS/
      flagellum bench characterize RUNS/ --output beam.json --json
      flagellum bench thrust RUNS/ --beam beam.json --output thrust.parquet --json
      flagellum bench torque RUNS/ --output torque.parquet --json
      flagellum bench fit thrust.parquet --compare rft --json
      flagellum bench plot omega thrust.parquet --output thrust.png
    """


@bench.command()
@RUNS
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    help="Write the beam file (JSON) here.",
)
@WINDOW
@json_option
@handle_errors
@_guard
def characterize(runs: Path, output: Path | None, window: int, as_json: bool) -> None:
    """Beam characterisation (§5.3.1): plateaus of the known-mass records → eq 5.15.

    Prints the line F_net = c₁·F_loadcell + c₀ with 95 % intervals and the residual statistics.
    """
    from flagellum import bench as api

    beam = api.characterize_beam(runs, window=window)
    if output is not None:
        beam.save(output)
    data = beam.to_dict()
    data["output"] = str(output) if output else None
    emit(
        data,
        as_json,
        {
            "intercept": "N",
            "mean_abs_residual": "N",
            "max_abs_residual": "N",
            "rms_residual": "N",
            "gravity": "m/s²",
        },
        title="Beam characterisation",
    )
    _finish(data["failures"])


@bench.command()
@RUNS
@click.option(
    "--beam",
    "beam_file",
    type=click.Path(path_type=Path),
    required=True,
    help="Beam file from `flagellum bench characterize`.",
)
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    callback=_table_output,
    help="Write the per-run table (.parquet or .csv).",
)
@WINDOW
@click.option(
    "--baseline",
    type=click.Choice(["mean", "interpolated"]),
    default="mean",
    show_default=True,
    help="Off level: thesis mean, or interpolated (removes drift).",
)
@click.option(
    "--min-significance",
    type=float,
    default=7.0,
    show_default=True,
    callback=_number(0.0, low_open=True, what=" (standard errors of the motor-on step)"),
    help="Detection threshold of the motor-on step [standard errors], > 0.",
)
@click.option(
    "--gear-ratio", type=float, default=64.0, show_default=True, callback=POSITIVE, help="G_r."
)
@_similitude_options
@json_option
@handle_errors
@_guard
def thrust(
    runs: Path,
    beam_file: Path,
    output: Path | None,
    window: int,
    baseline: str,
    min_significance: float,
    gear_ratio: float,
    scale: float,
    density_b: float,
    viscosity_b: float,
    as_json: bool,
) -> None:
    """Thrust runs (§5.3.2): A–D detection → F_R0B → F_R0A [N] at ω_A [rad/s]."""
    from flagellum import bench as api

    result = api.thrust_runs(
        runs,
        beam_file,
        window=window,
        baseline=baseline,  # type: ignore[arg-type]
        min_significance=min_significance,
        scale=scale,
        fluid_b=_fluid(density_b, viscosity_b),
        gear_ratio=gear_ratio,
    )
    if output is not None:
        result.write(output)
    data = result.summary()
    data["output"] = str(output) if output else None
    data["runs"] = [
        {
            k: r.row()[k]
            for k in (
                "file",
                "tail",
                "omega",
                "propulsive_force",
                "propulsive_force_expanded_uncertainty",
            )
        }
        for r in result.runs
    ]
    if not as_json:
        data.pop("runs")
    emit(data, as_json, {"force_ratio": "", "omega_ratio": ""}, title="Thrust runs")
    _finish(data["failures"])


@bench.command()
@RUNS
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    callback=_table_output,
    help="Write the per-run table (.parquet or .csv).",
)
@click.option(
    "--baseline-tail", default="none", show_default=True, help="Tail name of the no-tail runs."
)
@click.option(
    "--torque-constant",
    type=float,
    default=3.35e-3,
    show_default=True,
    callback=POSITIVE,
    help="k_M [N·m/A].",
)
@click.option(
    "--motor-efficiency",
    type=float,
    default=0.51,
    show_default=True,
    callback=_number(0.0, low_open=True, high=1.0),
    help="η_m, in (0, 1].",
)
@click.option(
    "--gear-ratio", type=float, default=64.0, show_default=True, callback=POSITIVE, help="G_r."
)
@click.option(
    "--gear-efficiency",
    type=float,
    default=0.7,
    show_default=True,
    callback=_number(0.0, low_open=True, high=1.0),
    help="η_g, in (0, 1].",
)
@click.option(
    "--resistance",
    type=float,
    default=1.118,
    show_default=True,
    callback=POSITIVE,
    help="Series resistor R [Ω].",
)
@_similitude_options
@json_option
@handle_errors
@_guard
def torque(
    runs: Path,
    output: Path | None,
    baseline_tail: str,
    torque_constant: float,
    motor_efficiency: float,
    gear_ratio: float,
    gear_efficiency: float,
    resistance: float,
    scale: float,
    density_b: float,
    viscosity_b: float,
    as_json: bool,
) -> None:
    """Torque runs (§5.3.3): eq 5.14 − no-tail baseline → M_R0A [N·m], flagged within noise."""
    from flagellum import bench as api

    motor = api.MotorConstants(
        torque_constant, motor_efficiency, gear_ratio, gear_efficiency, resistance
    )
    result = api.torque_runs(runs, motor, baseline_tail, scale, _fluid(density_b, viscosity_b))
    if output is not None:
        result.write(output)
    data = result.summary()
    data["output"] = str(output) if output else None
    emit(
        data,
        as_json,
        {"baseline_slope": "N·m/rpm", "baseline_intercept": "N·m", "baseline_residual_std": "N·m"},
        title="Torque runs",
    )
    if data["n_within_noise"]:
        click.echo(
            f"warning: {data['n_within_noise']} of {data['n_tail_runs']} tail torques are "
            "within the noise of the no-tail baseline (column within_noise)",
            err=True,
        )
    _finish(data["failures"])


@bench.command()
@click.option(
    "--output",
    "-o",
    type=click.Path(file_okay=False, path_type=Path),
    required=True,
    help="Directory to write the records, manifest.csv and truth.json into (new, empty,"
    " or an earlier synthetic bench).",
)
@click.option("--seed", type=click.IntRange(min=0), default=0, show_default=True)
@click.option(
    "--repeats",
    type=click.IntRange(min=1),
    default=3,
    show_default=True,
    help="Runs per tail and speed.",
)
@click.option(
    "--torque-noise",
    type=float,
    default=1.5e-4,
    show_default=True,
    callback=_number(0.0),
    help="Run-to-run torque scatter at the gearhead [N·m].",
)
@click.option(
    "--format",
    "file_format",
    type=click.Choice(["csv", "parquet"]),
    default="csv",
    show_default=True,
)
@json_option
@handle_errors
@_guard
def synth(
    output: Path, seed: int, repeats: int, torque_noise: float, file_format: str, as_json: bool
) -> None:
    """Write a synthetic run directory with known true values (truth.json)."""
    from flagellum import bench as api

    config = api.SynthConfig(
        seed=seed, repeats=repeats, torque_noise=torque_noise, file_format=file_format
    )
    truth = api.synthesize(output, config)
    kinds: dict[str, int] = {}
    for r in truth.runs:
        kinds[r["kind"]] = kinds.get(r["kind"], 0) + 1
    emit(
        {
            "output": str(output),
            "beam_records": len(config.masses),
            "thrust_records": kinds.get("thrust", 0),
            "torque_records": kinds.get("torque", 0),
            "beam_slope": truth.beam_slope,
            "beam_intercept": truth.beam_intercept,
        },
        as_json,
        {"beam_intercept": "N"},
        title="Synthetic bench",
    )


@bench.command()
@click.argument("results", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option(
    "--quantity",
    default=None,
    help="Column to fit (default: propulsive_force, or motor_torque for torque tables).",
)
@click.option(
    "--model",
    type=click.Choice(["linear", "linear0", "quadratic", "all"]),
    default="all",
    show_default=True,
)
@click.option(
    "--compare",
    "reference",
    default=None,
    callback=_reference,
    help="'rft' or a dataset file (.parquet/.csv with omega and the quantity).",
)
@click.option(
    "--output",
    "-o",
    type=click.Path(dir_okay=False, path_type=Path),
    default=None,
    callback=_table_output,
    help="Write the fits table (.parquet or .csv).",
)
@json_option
@handle_errors
@_guard
def fit(
    results: Path,
    quantity: str | None,
    model: str,
    reference: str | None,
    output: Path | None,
    as_json: bool,
) -> None:
    """Fits per tail across speeds (Tables A.5, B.1) and comparison with a model."""
    from flagellum import bench as api
    from flagellum.bench.io import write_table

    table = api.read_results(results)
    if quantity is None:
        quantity = _default_quantity(table, results)
    models = ("linear", "linear0", "quadratic") if model == "all" else (model,)
    fits = api.fit_by_tail(table, quantity, models, source=str(results))
    if output is not None:
        write_table(fits.to_arrow(), output)
    data: dict[str, Any] = {
        "quantity": quantity,
        "fits": [f.to_dict() for f in fits.fits],
        "skipped": [{"tail": t, "model": m, "reason": r} for t, m, r in fits.skipped],
    }
    for t, m, r in fits.skipped:
        click.echo(f"warning: no {m} fit for tail {t!r}: {r}", err=True)
    if reference is not None:
        ref: Any = reference if reference == "rft" else Path(reference)
        data["comparison"] = list(api.compare(table, ref, quantity, source=str(results)).rows)
    if as_json:
        emit(data, True)
        return
    click.echo(f"Fits of {quantity} against ω/π")
    for f in fits.fits:
        click.echo(
            f"  {f.tail:<12} {f.model:<9} {f.equation():<50} avg {100 * f.mean_abs_relative_error:5.1f} %"
            f"  max {100 * f.max_abs_relative_error:5.1f} %"
        )
    for row in data.get("comparison", []):
        click.echo(
            f"  {row['tail']:<12} ω = {row['omega']:8.4g} rad/s  measured {row['measured']:.4g}"
            f"  reference {row['reference']:.4g}  ({100 * row['relative_difference']:+.1f} %)"
        )


@bench.group()
def plot() -> None:
    """Figures: raw traces with detected segments, the beam line, results against ω."""


def _image_output(output: Path) -> None:
    """Refuse an image name matplotlib cannot write (after :func:`_matplotlib`)."""
    from matplotlib.backend_bases import FigureCanvasBase

    formats = FigureCanvasBase.get_supported_filetypes()
    if output.suffix.lower().lstrip(".") not in formats:
        raise click.BadParameter(
            f"{str(output)!r}: the figure format comes from the file name; it must end in one of "
            f"{', '.join('.' + f for f in sorted(formats))}",
            param_hint="'--output' / '-o'",
        )


def _save(ax: Any, output: Path) -> None:
    ax.figure.tight_layout()
    ax.figure.savefig(output, dpi=120)
    import matplotlib.pyplot as plt

    plt.close(ax.figure)


def _matplotlib() -> None:
    try:
        import matplotlib
    except ImportError:
        raise click.ClickException("plots need matplotlib: pip install 'flagellum[plot]'") from None
    matplotlib.use("Agg")


@plot.command("trace")
@click.argument("record", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--kind", type=click.Choice(["thrust", "beam"]), default="thrust", show_default=True)
@click.option(
    "--mass",
    type=float,
    default=None,
    callback=_number(0.0, what=" [kg]"),
    help="Known mass of a beam record [kg] (shown in the title; default: unknown).",
)
@WINDOW
@click.option("--output", "-o", type=click.Path(dir_okay=False, path_type=Path), required=True)
@handle_errors
@_guard
def plot_trace(record: Path, kind: str, mass: float | None, window: int, output: Path) -> None:
    """A raw record with its detected segments A–D (Fig. 5.12) or plateaus (Fig. 5.10)."""
    _matplotlib()
    _image_output(output)
    from flagellum import bench as api
    from flagellum.bench import plots

    rec = api.read_record(record, ("time", "force"))
    if kind == "thrust":
        seg = api.detect_thrust_segments(rec.time, rec["force"], window, path=str(record))
        ax = plots.plot_thrust_trace(rec, seg, window)
    else:
        analysis = api.analyze_beam_record(rec, math.nan if mass is None else mass, window)
        ax = plots.plot_beam_trace(rec, analysis, window)
    _save(ax, output)
    click.echo(str(output))


@plot.command("beam")
@click.argument("beam_file", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--output", "-o", type=click.Path(dir_okay=False, path_type=Path), required=True)
@handle_errors
@_guard
def plot_beam(beam_file: Path, output: Path) -> None:
    """Tip force against load-cell force with the characteristic line (Fig. 5.11)."""
    _matplotlib()
    _image_output(output)
    from flagellum import bench as api
    from flagellum.bench import plots

    beam = api.load_beam(beam_file)
    if not beam.points:
        raise api.BenchDataError(beam_file, "the beam file has no plateau points to plot")
    _save(plots.plot_beam_line(beam), output)
    click.echo(str(output))


@plot.command("omega")
@click.argument("results", type=click.Path(exists=True, dir_okay=False, path_type=Path))
@click.option("--quantity", default=None, help="Column (default: propulsive_force/motor_torque).")
@click.option(
    "--model",
    type=click.Choice(["linear", "linear0", "quadratic", "none"]),
    default="linear",
    show_default=True,
)
@click.option(
    "--compare", "reference", default=None, callback=_reference, help="'rft' or a dataset file."
)
@click.option("--output", "-o", type=click.Path(dir_okay=False, path_type=Path), required=True)
@handle_errors
@_guard
def plot_omega(
    results: Path, quantity: str | None, model: str, reference: str | None, output: Path
) -> None:
    """Thrust (or torque) against ω_A per tail with fits (Figs 5.15, 5.26)."""
    _matplotlib()
    _image_output(output)
    from flagellum import bench as api
    from flagellum.bench import plots

    table = api.read_results(results)
    if quantity is None:
        quantity = _default_quantity(table, results)
    fits = (
        None if model == "none" else api.fit_by_tail(table, quantity, (model,), source=str(results))
    )
    ref: Any = None if reference is None else (reference if reference == "rft" else Path(reference))
    ax = plots.plot_against_omega(table, quantity, fits, ref, (model,), source=str(results))
    _save(ax, output)
    click.echo(str(output))
