"""Figures: every kind from a small real run, valid non-blank images, units on the axes, the
report's full figure set, and clear errors for bad input."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

import flagellum

pytest.importorskip("matplotlib")

from flagellum import plots  # noqa: E402
from flagellum.plots import thesis  # noqa: E402
from flagellum_cli.main import main  # noqa: E402

SOFT = {"tail.stiffness": {"kind": "linear", "k": [2e-11] * 8}}


def run(*args: str) -> tuple[int, str, str]:
    result = CliRunner().invoke(main, list(args))
    return result.exit_code, result.stdout, result.stderr


def assert_image(path: Path, min_size: tuple[int, int] = (300, 200)) -> None:
    from PIL import Image

    assert path.exists() and path.stat().st_size > 2000, path
    with Image.open(path) as im:
        im.verify()
    with Image.open(path) as im:
        assert im.size[0] >= min_size[0] and im.size[1] >= min_size[1], (path, im.size)
        pixels = np.asarray(im.convert("L"), dtype=float)
    assert pixels.std() > 8.0, f"{path} looks blank (pixel std {pixels.std():.2f})"


def assert_units(plot: plots.Plot) -> None:
    """Every visible axis has labels, and each label names a unit in brackets."""
    for ax in plot.figure.axes:
        if not ax.get_visible() or ax.get_label() == "<colorbar>":
            continue
        xlabel = ax.get_xlabel()
        if not xlabel:  # panels sharing x: the bottom one carries the label
            xlabel = next(
                (a.get_xlabel() for a in ax.get_shared_x_axes().get_siblings(ax) if a.get_xlabel()),
                "",
            )
        labels = [xlabel, ax.get_ylabel()]
        if hasattr(ax, "get_zlabel"):
            labels.append(ax.get_zlabel())
        for text in labels:
            assert text and "[" in text and text.rstrip().endswith("]"), (plot.name, text)


@pytest.fixture(scope="module")
def files(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    d = tmp_path_factory.mktemp("results")
    out: dict[str, Path] = {}
    flagellum.simulate("thesis-flex", dof=0, omega=2 * math.pi, revolutions=3).to_parquet(
        str(d / "held.parquet")
    )
    out["held"] = d / "held.parquet"
    flagellum.simulate("thesis-flex", dof=6, omega=2 * math.pi, revolutions=3).to_parquet(
        str(d / "free.parquet")
    )
    out["free"] = d / "free.parquet"
    model = flagellum.Model.preset("thesis-flex").replace(SOFT)
    branch = flagellum.continuation(
        model, param="drive.omega", start=1.0, stop=16.0, max_points=600
    )
    pq.write_table(branch.to_arrow(), d / "branch.parquet")
    out["branch"] = d / "branch.parquet"
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-flex"\nmode = "steady"\ndof = 0\n[axes]\n'
        '"tail.taper" = [-0.5, 0.0, 0.5]\n"tail.n_links" = [8, 16]\n"drive.omega" = [6.283, 15.71]\n'
    )
    flagellum.sweep(grid, d / "sweep", progress=False)
    out["sweep"] = d / "sweep"
    pq.write_table(flagellum.rft(np.linspace(1, 19, 7), dof=2).to_arrow(), d / "rft.parquet")
    out["rft"] = d / "rft.parquet"
    from flagellum import bench

    cfg = dataclasses.replace(
        bench.SynthConfig(),
        tails={"rigid": bench.THESIS_TAILS["rigid"]},
        repeats=1,
        omegas=(6.0, 12.0, 18.0),
    )
    bench.synthesize(d / "runs", cfg, kinds=("beam", "thrust"))
    results = bench.thrust_runs(d / "runs", bench.characterize_beam(d / "runs"))
    results.write(d / "thrust.parquet")
    out["thrust"] = d / "thrust.parquet"
    return out


def test_import_flagellum_and_plots_do_not_import_matplotlib() -> None:
    code = (
        "import sys, flagellum, flagellum.plots, flagellum.plots.thesis; "
        "print('matplotlib' in sys.modules)"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


def test_thesis_lines_are_the_tables() -> None:
    flex = thesis.lines_for("propulsive_force", 0, ("ADAMS flexible",))[0]
    assert flex.table == "Table A.5"
    assert flex(math.pi) == pytest.approx(4.32e-9 - 6.88e-11)
    cyl = thesis.lines_for("propulsive_force", 0, ("experiment Flex Tail: Cyl",))[0]
    assert cyl(2 * math.pi) == pytest.approx(-3.96e-10 * 4 + 5.11e-9 * 2 - 4.75e-9)
    assert "Table B.1" in cyl.label
    assert thesis.JOINT_ANGLES_DEG[0][0] == 14.44 and len(thesis.JOINT_ANGLES_DEG[6]) == 8
    # the thesis's RFT numbers are the package's RFT at ω = π
    r0, r2 = flagellum.rft(math.pi, dof=0), flagellum.rft(math.pi, dof=2)
    for ln in thesis.lines_for("propulsive_force", 0, ("RFT",)) + thesis.lines_for(
        "swimming_speed", 2, ("RFT",)
    ):
        value = (r0 if ln.dof == 0 else r2).columns[ln.quantity][0]
        assert value == pytest.approx(ln.slope, rel=0.01)


@pytest.mark.parametrize(
    "quantity,dof", [("propulsive_force", 0), ("body_rotation_rate", 2), ("motor_torque", 6)]
)
def test_curves_against_omega_with_analytic_and_thesis_lines(
    tmp_path: Path, quantity: str, dof: int
) -> None:
    omega = np.linspace(1.0, 21.0, 4)
    p = plots.curves(quantity, dof, omega, presets=("thesis-rigid", ("thesis-flex", dof)))
    kinds = {s.kind for s in p.series}
    assert kinds == {"model", "preset", "thesis"}
    assert any("Table A.5" in s.label for s in p.series)
    assert_units(p)
    assert "[" in p.figure.axes[0].get_ylabel() and "DOF" in p.figure.axes[0].get_title()
    legend = [t.get_text() for t in p.figure.axes[0].get_legend().get_texts()]
    assert any("thesis-rigid" in t for t in legend) and any(
        "thesis" in t and "Table" in t for t in legend
    )
    path = p.save(tmp_path)[0]
    assert_image(path)


def test_bench_presets_are_scaled_to_the_small_system() -> None:
    data = plots.model_curve("bench-rigid", 0, [2 * math.pi])
    assert str(data["solver"]) == "transient"
    # within a factor of two of the thesis's experimental rigid tail (Table B.1)
    exp = thesis.lines_for("propulsive_force", 0, ("experiment rigid",))[0](2 * math.pi)
    assert 0.5 < data["propulsive_force"][0] / exp < 2.0


@pytest.mark.parametrize(
    "name,kinds",
    [
        ("held", ("joints", "shape", "forces")),
        ("free", ("joints", "shape", "trajectory", "forces")),
        ("branch", ("bifurcation",)),
        ("sweep", ("map",)),
        ("rft", ("curves",)),
        ("thrust", ("omega",)),
    ],
)
def test_every_kind_from_a_real_file(
    files: dict[str, Path], tmp_path: Path, name: str, kinds: tuple[str, ...]
) -> None:
    table = plots.files.load(files[name])
    made = plots.plots_for(table, kinds)
    assert len(made) == len(kinds)
    for p in made:
        assert_units(p)
        for path in p.save(tmp_path, svg=True):
            if path.suffix == ".png":
                assert_image(path)
            else:
                assert path.read_text().lstrip().startswith(("<?xml", "<svg"))


def test_default_kinds_skip_the_trajectory_of_a_held_body(
    files: dict[str, Path], tmp_path: Path
) -> None:
    paths = plots.plot_file(files["held"], tmp_path)
    assert [p.name for p in paths] == [
        "held-joint_angles.png",
        "held-tail_shape.png",
        "held-forces.png",
    ]


def test_joint_angles_carry_design_and_table(files: dict[str, Path]) -> None:
    p = plots.joint_angles(plots.files.load(files["held"]), thesis_dof=0)
    legend = " ".join(t.get_text() for t in p.figure.axes[0].get_legend().get_texts())
    assert "design φ₁ = 12.06°" in legend and "Table A.2" in legend
    assert any("Table A.2" in n for n in p.notes)
    p.close()


def test_bifurcation_marks_folds_and_unstable_parts(files: dict[str, Path]) -> None:
    table = plots.files.load(files["branch"])
    stable = np.asarray(table.column("stable").to_pylist())
    assert table.column("fold").to_pylist().count(True) > 0 and not stable.all()
    p = plots.bifurcation(table)
    styles = {ln.get_linestyle() for ln in p.figure.axes[0].get_lines()}
    assert "-" in styles and "--" in styles
    legend = [t.get_text() for t in p.figure.axes[0].get_legend().get_texts()]
    assert {"stable", "unstable", "fold"} <= set(legend)
    p.close()


def test_sweep_map_marks_failed_points(files: dict[str, Path]) -> None:
    table = plots.files.load(files["sweep"])
    status = table.column("status").to_pylist()
    before = sum(s != "ok" for s in status)
    status[0] = "ok" if status[0] != "ok" else "not_converged"
    after = sum(s != "ok" for s in status)
    idx = table.schema.get_field_index("status")
    broken = table.set_column(idx, table.schema.field("status"), pa.array(status))
    p = plots.sweep_map(
        broken, "propulsive_force", x="tail_taper", y="tail_n_links", facet="drive_omega"
    )
    assert len([a for a in p.figure.axes if a.get_label() != "<colorbar>"]) == 2
    assert after != before and p.notes == ([f"{after} failed points marked ×"] if after else [])
    p.close()


def test_cli_plot_writes_png_and_svg(files: dict[str, Path], tmp_path: Path) -> None:
    code, out, err = run(
        "plot", str(files["free"]), "--output", str(tmp_path), "--kind", "trajectory", "--svg"
    )
    assert code == 0, err
    assert (tmp_path / "free-trajectory.png").exists() and (
        tmp_path / "free-trajectory.svg"
    ).exists()
    code, out, err = run(
        "plot", str(files["sweep"]), "-o", str(tmp_path), "--value", "motor_torque", "--json"
    )
    assert code == 0, err and '"kind": "sweep"' in out
    assert_image(tmp_path / "sweep-map_motor_torque.png")


def test_cli_bad_input_gets_a_clear_message(files: dict[str, Path], tmp_path: Path) -> None:
    plain = tmp_path / "plain.parquet"
    pq.write_table(pa.table({"a": [1.0, 2.0]}), plain)
    code, _, err = run("plot", str(plain), "-o", str(tmp_path))
    assert code == 2 and "not written by flagellum" in err and "Traceback" not in err
    junk = tmp_path / "junk.parquet"
    junk.write_text("time,force\n0,1\n")
    code, _, err = run("plot", str(junk), "-o", str(tmp_path))
    assert code == 2 and "not a Parquet file" in err
    code, _, err = run("plot", str(files["held"]), "-o", str(tmp_path), "--kind", "map")
    assert code == 2 and "does not fit a simulation" in err
    code, _, err = run("plot", str(files["held"]), "-o", str(tmp_path), "--kind", "trajectory")
    assert code == 2 and "body is held" in err
    code, _, err = run("plot", str(files["sweep"]), "-o", str(tmp_path), "--value", "nope")
    assert code == 2 and "no such column" in err
    code, _, err = run("plot", str(tmp_path / "missing.parquet"), "-o", str(tmp_path))
    assert code == 2 and "no such file" in err


def test_cli_animate_writes_an_animated_gif(tmp_path: Path) -> None:
    from PIL import Image

    gif = tmp_path / "tail.gif"
    code, out, err = run(
        "animate",
        "thesis-flex",
        "--omega",
        "6.283",
        "--revolutions",
        "2",
        "--frames",
        "8",
        "--output",
        str(gif),
    )
    assert code == 0, err
    with Image.open(gif) as im:
        assert im.format == "GIF" and im.n_frames == 8 and im.size[0] >= 300
    assert_image(gif)
    code, _, err = run("animate", "thesis-flex", "--output", str(tmp_path / "tail.png"))
    assert code == 2 and ".gif" in err


def test_report_produces_every_figure_it_lists(tmp_path: Path) -> None:
    code, out, err = run("report", "--output", str(tmp_path), "--quick", "--json")
    assert code == 0, err
    import html
    import json

    result = json.loads(out)
    assert result["failed"] == {}
    index = (tmp_path / "index.html").read_text()
    for spec in plots.FIGURES:
        png = tmp_path / f"{spec.name}.png"
        assert_image(png)
        assert (tmp_path / f"{spec.name}.csv").exists()
        assert f"src='{spec.name}.png'" in index and html.escape(spec.caption[:40]) in index
    assert_image(tmp_path / "helix-formation.gif")
    assert "Table A.5" in index and "Table B.1" in index and "slope per ω/π" in index
    code, out, _ = run("report", "--list")
    assert code == 0 and len(out.strip().splitlines()) == len(plots.FIGURES)
    code, _, err = run("report", "-o", str(tmp_path), "--only", "fig9_99")
    assert code == 2 and "not a figure" in err


# --- sweep maps: every slice, explicit selections, units ----------------------------------------

WIDE_GRID = """
base = "thesis-rigid"
mode = "rft"
dof = 0
[axes]
"tail.wavelength" = [4e-3, 5e-3]
"drive.omega" = { start = 1, stop = 3, num = 3, scale = "pi" }
"tail.amplitude" = [0.4e-3, 0.5e-3]
"drag.law" = ["cox", "lighthill"]
[[zip]]
"fluid.viscosity" = [1e-3, 2e-3]
"fluid.density" = [1000.0, 1100.0]
"""


@pytest.fixture(scope="module")
def wide(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """A sweep with five varied axes (one a string, two zipped): more than a map draws."""
    out = tmp_path_factory.mktemp("wide") / "wide"
    flagellum.sweep(flagellum.Grid.from_toml_text(WIDE_GRID), out, progress=False)
    return out


def drawn_values(made: list[plots.Plot]) -> list[float]:
    return sorted(float(v) for p in made for s in p.series for v in s.y if np.isfinite(v))


def test_a_map_refuses_to_drop_slices_and_names_the_open_axes(wide: Path) -> None:
    table = plots.files.load(wide)
    with pytest.raises(flagellum.InvalidParameterError) as err:
        plots.sweep_map(table, "propulsive_force")
    msg = str(err.value)
    # x, y, facet are wavelength, ω, amplitude; the law and the zipped fluid are open
    assert "drag_law: cox, lighthill" in msg and "fluid_viscosity" in msg and "fluid_density" in msg
    with pytest.raises(flagellum.InvalidParameterError, match="drag_law holds 'cox', 'lighthill'"):
        plots.sweep_map(table, where={"drag_law": "gamma", "fluid_viscosity": 1e-3})
    with pytest.raises(flagellum.InvalidParameterError, match="not an axis of this sweep"):
        plots.sweep_map(table, where={"n_links": 8})


def test_every_slice_is_drawn_once_with_its_own_name(wide: Path, tmp_path: Path) -> None:
    table = plots.files.load(wide)
    made = plots.sweep_maps(table, "propulsive_force")
    # law × (viscosity, density) as zipped: 2 × 2 slices, not the 2 × 2 × 2 product
    assert len(made) == 4
    names = [p.name for p in made]
    assert len(set(names)) == 4
    assert "map_propulsive_force-drag_law=cox-fluid_viscosity=0.001-fluid_density=1000" in names
    # every point of the dataset is in exactly one panel of one figure
    force = table.column("propulsive_force").to_pylist()
    assert drawn_values(made) == sorted(force) and len(force) == 48
    for p in made:
        assert_units(p)
        assert_image(p.save(tmp_path)[0])


def test_a_selection_draws_exactly_its_rows(wide: Path) -> None:
    table = plots.files.load(wide)
    where = plots.maps.parse_where(table, ["drag_law=lighthill", "fluid_viscosity=0.002"])
    assert where == {"drag_law": "lighthill", "fluid_viscosity": 0.002}
    p = plots.sweep_map(table, "motor_torque", where={**where, "fluid_density": 1100.0})
    rows = [
        r["motor_torque"]
        for r in table.to_pylist()
        if r["drag_law"] == "lighthill" and r["fluid_viscosity"] == 0.002
    ]
    assert drawn_values([p]) == sorted(rows) and len(rows) == 12
    # the fixed axes are named in the title, with their units
    assert "drag law = lighthill" in p.figure._suptitle.get_text()
    assert "μ = 0.002 Pa*s" in p.figure._suptitle.get_text()
    # panel titles (the facet) and axis labels carry units from the dataset's field metadata
    panels = [a for a in p.figure.axes if a.get_label() != "<colorbar>" and a.get_visible()]
    assert [a.get_title() for a in panels] == ["b = 0.0004 m", "b = 0.0005 m"]
    assert panels[0].get_xlabel() == "helix wavelength λ [m]"
    assert panels[0].get_ylabel() == "motor rate ω [rad/s]"
    p.close()


@pytest.mark.parametrize(
    "items,needle",
    [
        (["drag_law"], "expected COLUMN=VALUE"),
        (["nope=1"], "axes: tail_wavelength, drive_omega, tail_amplitude, drag_law"),
        (["drag_law=gamma"], "drag_law holds 'cox', 'lighthill'"),
        (["tail_wavelength=abc"], "tail_wavelength holds 0.004, 0.005"),
        (["tail_wavelength=0.0045"], "tail_wavelength holds 0.004, 0.005"),
        (["drag_law=cox", "drag_law=lighthill"], "selected twice"),
    ],
)
def test_where_text_is_checked_against_the_columns(
    wide: Path, items: list[str], needle: str
) -> None:
    with pytest.raises(flagellum.InvalidParameterError) as err:
        plots.maps.parse_where(plots.files.load(wide), items)
    assert needle in str(err.value)


def test_where_numbers_match_by_value(wide: Path) -> None:
    table = plots.files.load(wide)
    got = plots.maps.parse_where(table, ["drive_omega=6.28318530718", "tail_wavelength=4e-3"])
    assert got == {"drive_omega": 2 * math.pi, "tail_wavelength": 0.004}


def test_a_long_facet_is_split_over_figures(tmp_path: Path) -> None:
    grid = flagellum.Grid.from_toml_text(
        'base = "thesis-rigid"\nmode = "rft"\ndof = 0\n[axes]\n'
        '"tail.wavelength" = [4e-3, 5e-3]\n"tail.amplitude" = [0.4e-3, 0.5e-3]\n'
        '"drive.omega" = { start = 1, stop = 14, num = 14 }\n'
    )
    flagellum.sweep(grid, tmp_path / "long", progress=False)
    table = plots.files.load(tmp_path / "long")
    with pytest.raises(flagellum.InvalidParameterError, match="14 values, more panels than"):
        plots.sweep_map(table)
    made = plots.sweep_maps(table)
    assert [p.name for p in made] == [
        "map_propulsive_force-panels1-12",
        "map_propulsive_force-panels13-14",
    ]
    assert drawn_values(made) == sorted(table.column("propulsive_force").to_pylist())
    for p in made:
        p.close()


def test_cli_plot_writes_every_slice_or_the_selected_one(wide: Path, tmp_path: Path) -> None:
    code, out, err = run("plot", str(wide), "-o", str(tmp_path / "all"), "--json")
    assert code == 0, err
    import json

    files = json.loads(out)["files"]
    assert len(files) == len(set(files)) == 4
    assert all("drag_law=" in f and "fluid_viscosity=" in f for f in files)
    code, out, err = run(
        "plot",
        str(wide),
        "-o",
        str(tmp_path / "one"),
        "--where",
        "drag_law=lighthill",
        "--where",
        "fluid_density=1100",
    )
    assert code == 0, err
    assert [Path(f).name for f in out.split()] == [
        "wide-map_propulsive_force-drag_law=lighthill-fluid_density=1100-fluid_viscosity=0.002.png"
    ]


def test_cli_plot_where_errors_exit_2_with_the_choices(
    files: dict[str, Path], wide: Path, tmp_path: Path
) -> None:
    code, _, err = run("plot", str(wide), "-o", str(tmp_path / "a"), "--where", "drag_law=gamma")
    assert code == 2 and "drag_law holds 'cox', 'lighthill'" in err and "Traceback" not in err
    assert not (tmp_path / "a").exists()
    code, _, err = run("plot", str(wide), "-o", str(tmp_path), "--where", "law=cox")
    assert code == 2 and "not an axis of this sweep; axes: tail_wavelength" in err
    code, _, err = run("plot", str(files["held"]), "-o", str(tmp_path), "--where", "a=1")
    assert code == 2 and "this is a simulation file" in err


def test_report_tells_its_progress_unless_quiet(tmp_path: Path) -> None:
    lines: list[str] = []
    name = "fig4_05_propulsive_force_0dof"
    result = plots.report(tmp_path / "py", only=[name], gif=False, progress=lines.append)
    assert result["failed"] == {} and len(lines) == 1
    assert lines[0].startswith(f"[1/1] {name}: ") and lines[0].endswith(" s")
    code, _, err = run("report", "-o", str(tmp_path / "cli"), "--only", name, "--no-gif")
    assert code == 0 and f"[1/1] {name}: " in err
    code, _, err = run("report", "-o", str(tmp_path / "q"), "--only", name, "--quiet")
    assert code == 0 and "[1/1]" not in err
