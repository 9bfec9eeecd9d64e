"""``flagellum sweep``: a design grid to a Parquet dataset."""

from __future__ import annotations

import json
import math
import shlex
import sys
from pathlib import Path

import click

import flagellum
from flagellum.grid import MAX_THREADS
from flagellum.sweep import ANSWER_STATUSES, DASK_CONNECT_TIMEOUT, max_local_workers
from flagellum_cli.common import emit, handle_errors


def _check_threads(ctx: click.Context, param: click.Parameter, value: int | None) -> int | None:
    if value is not None and not 1 <= value <= MAX_THREADS:
        raise click.BadParameter(
            f"{value} is out of range: expected 1 to {MAX_THREADS}; omit it for the grid's "
            "`threads` or all cores",
            ctx=ctx,
            param=param,
        )
    return value


def _check_workers(ctx: click.Context, param: click.Parameter, value: int) -> int:
    limit = max_local_workers()
    if not 1 <= value <= limit:
        raise click.BadParameter(
            f"{value} is out of range: expected 1 to {limit} (4 × the cores)", ctx=ctx, param=param
        )
    return value


def _check_timeout(ctx: click.Context, param: click.Parameter, value: float) -> float:
    if not (math.isfinite(value) and 0 < value <= 3600):
        raise click.BadParameter(
            f"{value} is out of range: expected seconds in (0, 3600]", ctx=ctx, param=param
        )
    return value


@click.command("sweep")
@click.argument("grid_file", required=False, type=click.Path(dir_okay=False, path_type=Path))
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("results"),
    show_default=True,
    help="Dataset directory (one Parquet shard per chunk + _grid.json + _manifest.json).",
)
@click.option(
    "--threads",
    type=int,
    default=None,
    callback=_check_threads,
    help=f"Rust threads per chunk / per Dask worker, 1 to {MAX_THREADS} [default: the grid's "
    "`threads`, else all cores].",
)
@click.option(
    "--resume",
    is_flag=True,
    help="Keep the verified shards in OUTPUT and compute the rest (a shard that is unreadable, "
    "of another grid or short is moved to OUTPUT/_rejected/ and recomputed).",
)
@click.option(
    "--overwrite",
    is_flag=True,
    help="Replace an existing dataset in OUTPUT (refused, naming them, if other files are there).",
)
@click.option(
    "--executor",
    type=click.Choice(["local", "dask"]),
    default="local",
    show_default=True,
    help="local: this machine; dask: chunks as Dask tasks.",
)
@click.option("--address", default=None, help="Dask scheduler address, e.g. tcp://10.0.0.5:8786.")
@click.option(
    "--scheduler-file",
    type=click.Path(exists=True, dir_okay=False),
    default=None,
    help="Dask scheduler file (must exist).",
)
@click.option(
    "--workers",
    type=int,
    default=2,
    show_default=True,
    callback=_check_workers,
    help="Workers of the embedded LocalCluster (dask without --address), 1 to 4 × the cores.",
)
@click.option(
    "--connect-timeout",
    type=float,
    default=DASK_CONNECT_TIMEOUT,
    show_default=True,
    callback=_check_timeout,
    help="Seconds to wait for the Dask scheduler.",
)
@click.option(
    "--chunk-size",
    type=int,
    default=None,
    help="Points per shard (overrides the grid file; default by mode: simulate 32, steady, rft and lighthill 4096).",
)
@click.option(
    "--hydrodynamics",
    type=click.Choice(["local", "stokeslet"]),
    default=None,
    help="Override the base model's hydrodynamics (local drag or regularized Stokeslets).",
)
@click.option("--dry-run", is_flag=True, help="Print the grid's size and axes, compute nothing.")
@click.option(
    "--progress/--no-progress",
    default=None,
    help="Progress bar on stderr [default: when a terminal].",
)
@click.option("--json", "as_json", is_flag=True, help="Print exactly one JSON object on stdout.")
@handle_errors
def sweep(
    grid_file: Path | None,
    output: Path,
    threads: int | None,
    resume: bool,
    overwrite: bool,
    executor: str,
    address: str | None,
    scheduler_file: str | None,
    workers: int,
    connect_timeout: float,
    chunk_size: int | None,
    hydrodynamics: str | None,
    dry_run: bool,
    progress: bool | None,
    as_json: bool,
) -> None:
    """Run a design grid (TOML) to a Parquet dataset, in parallel and resumable.

    Without GRID_FILE, runs the built-in default: the thesis's taper question
    (examples/thesis-taper.toml: 11 tapers x 3 link counts x 7 rotation rates, from pi to
    7 pi rad/s, x 2 drag laws: 462 steady states).

    \b
    Grid file:
      base = "thesis-flex"        # preset or model TOML
      mode = "steady"             # steady | simulate | rft | lighthill
      dof  = 0
      threads = 4                 # optional default for --threads
      description = "..."         # optional, kept with the dataset
      [axes]                      # Cartesian product
      "drive.omega"  = { start = 1, stop = 7, num = 7, scale = "pi" }  # pi, 2 pi, ..., 7 pi
      "tail.taper"   = { start = -0.5, stop = 0.5, num = 11 }  # -0.5, -0.4, ..., 0.5
      "tail.n_links" = [8, 12, 16]
      [[zip]]                     # axes that vary together
      "fluid.viscosity" = [1e-3, 0.299]
      "fluid.density"   = [1000, 875]

    \b
    Statuses: ok, periodic and unstable are answers; every other status (not_steady,
    not_converged, invalid, ...) counts as failed. The summary gives the points
    per status.

    \b
    Exit codes: 0 every point answered; 3 finished with failed points (see the
    status column); 1 error (e.g. the Dask scheduler does not answer); 2 bad usage
    or grid, or OUTPUT is in use by another sweep (its _lock.json names the pid and
    host) or holds files this program did not write; 130 interrupted (finished
    shards are kept: rerun with --resume).

    \b
    Read the result with pyarrow, pandas, polars or DuckDB, e.g.
      python -c 'import flagellum; print(flagellum.read("results").to_pandas())'
    """
    grid = flagellum.Grid.from_toml(grid_file) if grid_file else flagellum.Grid.default()
    from dataclasses import replace

    if chunk_size is not None:
        grid = replace(grid, chunk_size=chunk_size)
    if hydrodynamics is not None:
        grid = replace(grid, base=grid.base.replace({"hydrodynamics": hydrodynamics}))
    if dry_run:
        emit(grid.describe(), as_json, title="Grid")
        return
    try:
        result = flagellum.sweep(
            grid,
            output,
            threads=threads,
            executor=executor,
            address=address,
            scheduler_file=scheduler_file,
            n_workers=workers,
            resume=resume,
            overwrite=overwrite,
            progress=progress,
            connect_timeout=connect_timeout,
        )
    except KeyboardInterrupt:
        click.echo(
            f"interrupted: finished shards are in {output}; rerun with --resume to complete",
            err=True,
        )
        sys.exit(130)
    except OSError as err:  # the scheduler does not answer, the directory cannot be written
        names = [str(n) for n in (err.filename, err.filename2) if n is not None]
        where = " -> ".join(repr(n) for n in names)
        click.echo(f"error: {where + ': ' if where else ''}{err.strerror or err}", err=True)
        sys.exit(1)
    if as_json:
        click.echo(json.dumps(result.to_dict()))
    else:
        title = f" ({result.description})" if result.description else ""
        done = (
            f"computed {result.computed_chunks} of them in {result.elapsed:.2f} s "
            f"({result.points_per_second:.0f} points/s)"
            if result.points_per_second is not None
            else "nothing left to compute"
        )
        click.echo(
            f"wrote {result.rows} rows in {result.chunks} shards to {result.output}/{title}: {done}"
        )
        click.echo("points by status: " + ", ".join(f"{k} {v}" for k, v in result.statuses.items()))
        if result.failed:
            unanswered = {k: v for k, v in result.statuses.items() if k not in ANSWER_STATUSES}
            click.echo(
                f"{result.failed} of {result.rows} points have no answer: "
                + ", ".join(f"{k} {v}" for k, v in unanswered.items())
                + " (the status and message columns say why)",
                err=True,
            )
        # a command that runs as printed, whatever the directory's name (quoted for the shell)
        code = (
            f"import flagellum; print(flagellum.read({json.dumps(str(result.output))}).to_pandas())"
        )
        click.echo(f"read it with: python -c {shlex.quote(code)}")
    if result.failed:
        sys.exit(3)
