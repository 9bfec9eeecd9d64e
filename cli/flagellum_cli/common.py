"""Options, parsing and output shared by every command."""

from __future__ import annotations

import functools
import json
import math
import os
import sys
import traceback
import warnings
from collections.abc import Callable
from pathlib import Path
from typing import Any, NoReturn, TypeVar

import click
import numpy as np

import flagellum
from flagellum.fields import SHORTCUTS as SHORTCUTS
from flagellum.simulation import OutputFile, WriteError

F = TypeVar("F", bound=Callable[..., Any])

REFERENCE = {
    "wavelength": 5e-3,
    "amplitude": 0.5e-3,
    "filament_radius": 0.06e-3,
    "body_radius": 0.5e-3,
    "viscosity": 1e-3,
    "density": 1000.0,
    "n_links": 8,
}


def geometry_options(func: F) -> F:
    """The helix, body and fluid flags, defaulting to the thesis's reference system."""
    options = [
        click.option(
            "--wavelength",
            type=float,
            default=REFERENCE["wavelength"],
            show_default=True,
            help="Helix pitch λ [m].",
        ),
        click.option(
            "--amplitude",
            type=float,
            default=REFERENCE["amplitude"],
            show_default=True,
            help="Helix radius b [m].",
        ),
        click.option(
            "--filament-radius",
            type=float,
            default=REFERENCE["filament_radius"],
            show_default=True,
            help="Filament radius a [m]; must be < amplitude.",
        ),
        click.option(
            "--body-radius",
            type=float,
            default=REFERENCE["body_radius"],
            show_default=True,
            help="Spherical body radius R [m].",
        ),
        click.option(
            "--viscosity",
            type=float,
            default=REFERENCE["viscosity"],
            show_default=True,
            help="Fluid viscosity μ [Pa·s].",
        ),
        click.option(
            "--density",
            type=float,
            default=REFERENCE["density"],
            show_default=True,
            help="Fluid density ρ [kg/m³].",
        ),
        click.option(
            "--n-links",
            type=int,
            default=REFERENCE["n_links"],
            show_default=True,
            help="Links the filament is cut into.",
        ),
    ]
    for option in reversed(options):
        func = option(func)
    return func


def units_for(*names: str) -> dict[str, str]:
    """Display units of the named outputs, from the core's one table (``flagellum._tables``)."""
    from flagellum._tables import display_unit, unit_of

    return {n: display_unit(unit_of(n)) for n in names}


json_option = click.option(
    "--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout (SI, radians)."
)


MAX_RATES = 1_000_000
"""The most rates one analytic command evaluates (the core's limit too)."""


def parse_omega(text: str) -> float | np.ndarray:
    """``W`` or ``start:stop:num`` (inclusive, like numpy.linspace) in rad/s."""
    parts = text.split(":")
    try:
        if len(parts) == 1:
            return float(parts[0])
        if len(parts) == 3:
            start, stop, num = float(parts[0]), float(parts[1]), int(parts[2])
            if num > MAX_RATES:
                raise click.BadParameter(
                    f"{text!r} asks for {num} rates: at most {MAX_RATES} in one call",
                    param_hint="--omega",
                )
            if num < 1 or not (math.isfinite(start) and math.isfinite(stop)):
                raise ValueError
            return np.linspace(start, stop, num)
    except ValueError:
        pass
    raise click.BadParameter(
        f"{text!r} is not a rate: give W (rad/s) or a range start:stop:num, e.g. 0:21.99:8",
        param_hint="--omega",
    )


DEBUG_VARIABLE = "FLAGELLUM_DEBUG"
"""Set it (to anything but 0 or empty) to see the Python traceback of an internal error."""


def _debug() -> bool:
    return os.environ.get(DEBUG_VARIABLE, "") not in ("", "0")


def fail(err: BaseException) -> NoReturn:
    """Report ``err`` in one paragraph on stderr and exit: 2 bad input, 1 a failed run or an
    input/output failure or an internal error, 130 interrupted. Never a traceback unless
    ``FLAGELLUM_DEBUG`` is set."""
    if isinstance(err, KeyboardInterrupt):
        click.echo("interrupted", err=True)
        sys.exit(130)
    if isinstance(err, (flagellum.InvalidParameterError, flagellum.ModelValidityError)):
        click.echo(f"error: {err}", err=True)
        sys.exit(2)
    if isinstance(err, (flagellum.SolverError, flagellum.InternalError)):
        click.echo(f"error: {err}", err=True)
        sys.exit(1)
    if isinstance(err, WriteError):
        click.echo(f"error: {err}", err=True)
        sys.exit(1)
    if isinstance(err, ModuleNotFoundError):
        # an optional package (matplotlib, dask, scipy, ruptures) that this command needs
        click.echo(
            f"error: {err}. Install what the command needs, e.g. pip install 'flagellum[plot,dask,bench]'",
            err=True,
        )
        sys.exit(1)
    if isinstance(err, OSError):
        reason = err.strerror or str(err) or type(err).__name__
        names = [str(n) for n in (err.filename, err.filename2) if n is not None]
        where = " -> ".join(repr(n) for n in names)
        click.echo(f"error: {where + ': ' if where else ''}{reason}", err=True)
        sys.exit(1)
    if _debug():
        traceback.print_exception(err)
    text = str(err).strip().replace("\n", " ") or "(no message)"
    click.echo(
        f"internal error: {type(err).__name__}: {text}. This is a bug in flagellum, not in your input; "
        f"please report it with the command line. Set {DEBUG_VARIABLE}=1 to see where it happened.",
        err=True,
    )
    sys.exit(1)


# click's own: usage errors (exit 2), exits, and a closed stdout (``| head``: exit 1 quietly)
_PASS_THROUGH = (
    click.exceptions.ClickException,
    click.exceptions.Exit,
    click.exceptions.Abort,
    SystemExit,
    BrokenPipeError,
)


def handle_errors(func: F) -> F:
    """Turn any exception into a one-paragraph message and an exit code (:func:`fail`), and show
    the warnings raised on the way as ``warning: ...`` lines on stderr."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("always")
                try:
                    return func(*args, **kwargs)
                finally:
                    # each warning once (a file read twice, the same point twice)
                    for text in dict.fromkeys(str(w.message) for w in caught):
                        click.echo(f"warning: {text}", err=True)
        except _PASS_THROUGH:
            raise
        except (Exception, KeyboardInterrupt) as err:
            fail(err)

    return wrapper  # type: ignore[return-value]


class Group(click.Group):
    """A command group whose every command, wrapped or not, reports errors through :func:`fail`."""

    def invoke(self, ctx: click.Context) -> Any:
        try:
            return super().invoke(ctx)
        except _PASS_THROUGH:
            raise
        except (Exception, KeyboardInterrupt) as err:
            fail(err)


def finite(ctx: click.Context, param: click.Parameter, value: float | None) -> float | None:
    """Option callback: refuse NaN and infinities, naming the option."""
    if value is not None and not math.isfinite(value):
        raise click.BadParameter(f"{value} is not a finite number", ctx=ctx, param=param)
    return value


def at_least(
    low: float, *, open_: bool = False
) -> Callable[[click.Context, click.Parameter, Any], Any]:
    """Option callback: a finite number >= ``low`` (> ``low`` with ``open_``), naming the option,
    without changing the option's help text."""

    def check(ctx: click.Context, param: click.Parameter, value: Any) -> Any:
        if value is None:
            return value
        if isinstance(value, float) and not math.isfinite(value):
            raise click.BadParameter(f"{value} is not a finite number", ctx=ctx, param=param)
        if value < low or (open_ and value == low):
            bound = f"> {low:g}" if open_ else f">= {low:g}"
            kind = "an integer" if isinstance(value, int) else "a number"
            raise click.BadParameter(
                f"{value} is out of range: expected {kind} {bound}", ctx=ctx, param=param
            )
        return value

    return check


def output_file(path: Path | None, option: str = "--output") -> OutputFile | None:
    """The checked destination of ``option`` (see :class:`flagellum.simulation.OutputFile`), made
    before a computation so that it does not end in a failed write; None without a path."""
    return None if path is None else OutputFile(path, option)


def write_table(dest: OutputFile, table: Any) -> Path:
    """Write an Arrow table to ``dest`` as Parquet."""
    import pyarrow.parquet as pq

    return dest.write(lambda f: pq.write_table(table, f), binary_file=True)


def output_dir(path: Path, option: str = "--output") -> Path:
    """Make the directory of ``option`` (and its parents) before a computation and prove it
    writable with a file of its own, which it removes again; refuse a path that is a file."""
    import secrets

    where = f"invalid parameter `{option}` = {str(path)!r}"
    if path.exists() and not path.is_dir():
        raise flagellum.InvalidParameterError(f"{where}: a file, expected a directory")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as err:
        raise flagellum.InvalidParameterError(
            f"{where}: cannot create it ({err.strerror or err})"
        ) from None
    probe = path / f".flagellum-probe-{secrets.token_hex(4)}"
    try:
        fd = os.open(probe, os.O_WRONLY | os.O_CREAT | os.O_EXCL, 0o600)
    except OSError as err:
        raise flagellum.InvalidParameterError(
            f"{where}: cannot write in it ({err.strerror or err})"
        ) from None
    os.close(fd)
    probe.unlink()
    return path


def _plain(value: Any) -> Any:
    if isinstance(value, np.ndarray):
        return [_plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, dict):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (np.floating, np.integer)):
        value = value.item()
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def emit(
    data: dict[str, Any],
    as_json: bool,
    units: dict[str, str] | None = None,
    title: str | None = None,
) -> None:
    """Print ``data`` as one JSON object or as a readable table with units."""
    if as_json:
        click.echo(json.dumps(_plain(data)))
        return
    units = units or {}
    if title:
        click.echo(title)
    lists = {k: v for k, v in data.items() if isinstance(v, (list, np.ndarray)) and k in units}
    scalars = {k: v for k, v in data.items() if k not in lists}
    width = max((len(k) for k in scalars), default=0)
    for key, value in scalars.items():
        unit = units.get(key, "")
        if value is None:  # undefined here (η of a held body, a run that never settled)
            shown, unit = "undefined", ""
        else:
            shown = f"{value:.6g}" if isinstance(value, float) else str(value)
        click.echo(f"  {key:<{width}}  {shown} {unit}".rstrip())
    if lists:
        names = list(lists)
        header = "  ".join(
            f"{n + (' [' + units[n] + ']' if units.get(n) else ''):>22}" for n in names
        )
        click.echo(header)
        for row in zip(*(list(lists[n]) for n in names)):
            click.echo(
                "  ".join(f"{'undefined':>22}" if v is None else f"{float(v):>22.6g}" for v in row)
            )
