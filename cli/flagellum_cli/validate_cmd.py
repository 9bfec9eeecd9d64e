"""`flagellum validate`: regenerate the validation page (flagellum.validation)."""

from __future__ import annotations

from pathlib import Path

import click

from flagellum_cli.common import handle_errors, output_dir


@click.command("validate")
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("docs"),
    show_default=True,
    help="Directory for validation.md and its figure (images/validation-bench.png).",
)
@click.option(
    "--quick",
    is_flag=True,
    help="A subset of rates and model levels, no held-out calibration (about a minute).",
)
@click.option("--quiet", is_flag=True, help="No progress lines on stderr.")
@handle_errors
def validate(output: Path, quick: bool, quiet: bool) -> None:
    """Compute every validation case of the project afresh and write the validation page: the
    analytic models against the thesis's RFT results, the simulator against the thesis's ADAMS
    fits and joint deflections, and the three bench tails at each model level (centroid Cox,
    integrated Lighthill; without --quick also regularized Stokeslets, with and without the
    body's surface, and inertia for the flexible tails) against the fits of the measured thrust
    (Table B.1), and without --quick the held-out calibration of the silicone's modulus at each
    level (about 20 minutes on 2 idle cores, most of it the Stokeslet transients). Each row: case,
    source, model level, flagellum's value, the reference and the relative error. The figure
    needs matplotlib.

    \b
    Examples:
      flagellum validate                  # rewrites docs/validation.md
      flagellum validate -o out/ --quick
    """
    from flagellum.validation import write_page

    directory = output_dir(output)
    page = write_page(
        directory, quick=quick, progress=None if quiet else lambda s: click.echo(s, err=True)
    )
    click.echo(f"wrote {page}")
