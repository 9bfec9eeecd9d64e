"""`flagellum design-study`: regenerate the design page (flagellum.design_study)."""

from __future__ import annotations

from pathlib import Path

import click

from flagellum_cli.common import handle_errors, output_dir


@click.command("design-study")
@click.option(
    "-o",
    "--output",
    type=click.Path(file_okay=False, path_type=Path),
    default=Path("docs"),
    show_default=True,
    help="Directory for design.md and its figures (images/design-*.png).",
)
@click.option(
    "--quick",
    is_flag=True,
    help="The reference system only, two rates, two families, one start each (seconds).",
)
@click.option("--quiet", is_flag=True, help="No progress lines on stderr.")
@handle_errors
def design_study(output: Path, quick: bool, quiet: bool) -> None:
    """Search every family of flexible tails for the design that keeps the rigid helix's thrust
    over the operating range, and write the design page. Families: the thesis's tuned springs
    (not buildable: the reference), one material with taper (revolute and universal joints), one
    material with a power-law radius profile, and one material with a stiffening stop at a
    fraction of the design angle (revolute and universal joints). Systems: the thesis's reference micro-system and the 20× bench
    tail. Each family's best design (or, without a feasible one, the closest) is checked at ±30 %
    viscosity, free to swim at 2 DOF, and with regularized Stokeslets. The figures need
    matplotlib. A full run takes tens of minutes on 2 cores.

    \b
    Examples:
      flagellum design-study                  # rewrites docs/design.md
      flagellum design-study -o out/ --quick
    """
    from flagellum.design_study import write_page

    directory = output_dir(output)
    page = write_page(
        directory, quick=quick, progress=None if quiet else lambda s: click.echo(s, err=True)
    )
    click.echo(f"wrote {page}")
