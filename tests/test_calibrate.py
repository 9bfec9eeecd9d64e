"""Calibration: identifiability on data the model made, the statistics, bad data, the TOML."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pyarrow as pa
import pyarrow.csv as pacsv
import pytest

import flagellum
from flagellum.calibration import calibrate, model_toml

# the bench's cylindrical silicone filament (linear section springs, E·I/L) in free space, where
# thrust and torque over a range of rates pin down both the modulus and the drag scale (with the
# thesis tail's odd-power springs they hardly depend on the stiffness: correlation 0.99)
BASE = flagellum.Model.preset("bench-flex-cyl").replace({"walls": [], "gravity": None})
E0 = float(BASE.get("tail.stiffness.youngs_modulus"))
TRUE = {"tail.stiffness.youngs_modulus": 1.5 * E0, "drag.scale": 1.2}
OMEGA = np.linspace(0.3, 1.2, 6) * float(BASE.get("drive.omega"))


def _data(noise: float, seed: int = 1) -> dict[str, np.ndarray]:
    truth = BASE.replace(TRUE)
    rng = np.random.default_rng(seed)
    f, m = [], []
    for w in OMEGA:
        s = flagellum.steady(truth, omega=float(w))
        f.append(s.propulsive_force)
        m.append(s.motor_torque)
    f_arr, m_arr = np.array(f), np.array(m)
    sf, sm = noise * np.abs(f_arr), noise * np.abs(m_arr)
    return {
        "omega": OMEGA,
        "propulsive_force": f_arr + rng.normal(0, 1, f_arr.size) * sf,
        "propulsive_force_sigma": sf,
        "motor_torque": m_arr + rng.normal(0, 1, m_arr.size) * sm,
        "motor_torque_sigma": sm,
    }


def test_recovers_the_parameters_of_its_own_data_within_their_errors() -> None:
    """Noise of 1 % with its σ given: the fit lands within 3 standard errors of the truth, from
    a start 50 % and 20 % off, and χ²/dof is near 1."""
    cal = calibrate(BASE, _data(0.01), fit=list(TRUE))
    assert cal.status == "ok" and cal.method == "steady" and cal.sigma_given
    for p, true in TRUE.items():
        err = cal.standard_errors[p]
        assert err is not None and 0 < err < 0.05 * true
        assert abs(cal.parameters[p] - true) <= 3 * err, (p, cal.parameters[p], err)
    assert cal.chi2_dof is not None and 0.2 < cal.chi2_dof < 3.0
    assert len(cal.correlation) == 2 and cal.correlation[0][0] == pytest.approx(1.0)
    assert len(cal.residuals) == OMEGA.size * 2


def test_noise_free_data_give_the_truth() -> None:
    data = _data(0.0)
    data.pop("propulsive_force_sigma")
    data.pop("motor_torque_sigma")
    cal = calibrate(BASE, data, fit=list(TRUE))
    for p, true in TRUE.items():
        assert cal.parameters[p] == pytest.approx(true, rel=1e-6)
    assert not cal.sigma_given
    assert cal.chi2_dof is not None and cal.chi2_dof < 1e-10
    assert cal.model.get("drag.scale") == pytest.approx(1.2, rel=1e-6)


def test_reads_csv_and_the_cli_writes_json(tmp_path: Path) -> None:
    data = _data(0.01)
    (tmp_path / "base.toml").write_text(model_toml(BASE))
    path = tmp_path / "bench.csv"
    pacsv.write_csv(pa.table(data), path)
    out = tmp_path / "calibrated.toml"
    proc = subprocess.run(
        [
            sys.executable,
            "-m",
            "flagellum_cli.main",
            "calibrate",
            str(tmp_path / "base.toml"),
            "--data",
            str(path),
            "--fit",
            "tail.stiffness.youngs_modulus",
            "--fit",
            "drag.scale",
            "-o",
            str(out),
            "--json",
        ],
        capture_output=True,
        text=True,
    )
    assert proc.returncode == 0, proc.stderr
    result = json.loads(proc.stdout)
    assert set(result) >= {
        "parameters",
        "standard_errors",
        "correlation",
        "chi2_dof",
        "residuals",
        "model",
    }
    assert result["parameters"]["drag.scale"] == pytest.approx(1.2, rel=0.05)
    back = flagellum.Model.from_toml(out)
    assert back.get("drag.scale") == pytest.approx(result["parameters"]["drag.scale"])


@pytest.mark.parametrize("preset", flagellum.preset_names())
def test_model_toml_round_trips(preset: str, tmp_path: Path) -> None:
    m = flagellum.Model.preset(preset)
    path = tmp_path / "m.toml"
    path.write_text(model_toml(m))
    assert flagellum.Model.from_toml(path) == m


@pytest.mark.parametrize(
    "kwargs, name",
    [
        ({"fit": []}, "fit"),
        ({"fit": ["tail.n_links"]}, "fit"),
        ({"fit": ["drag.scale"], "data": {"propulsive_force": [1.0]}}, "data"),
        ({"fit": ["drag.scale"], "data": {"omega": [1.0]}}, "data"),
        (
            {"fit": ["drag.scale"], "data": {"omega": [0.0], "propulsive_force": [1.0]}},
            r"data\[omega\]",
        ),
        ({"fit": ["drag.scale"], "data": {"omega": [1.0], "thrust": [1.0]}}, "data"),
        ({"fit": ["drag.scale"], "data": "missing.csv"}, "data"),
        ({"fit": ["drag.scale"], "bounds": {"drag.scale": (2.0, 1.0)}}, r"bounds\[drag.scale\]"),
        ({"fit": ["drag.scale"], "method": "magic"}, "method"),
    ],
)
def test_bad_input_names_the_parameter(kwargs: dict, name: str) -> None:
    args = {"data": {"omega": [6.0], "propulsive_force": [1e-9]}, **kwargs}
    with pytest.raises(flagellum.InvalidParameterError, match=f"`{name}"):
        calibrate("thesis-flex", **args)


# the same filament in its tank (walls, gravity): no fixed point in the turning frame, so each
# row is predicted by a transient; short runs keep the test quick
TANK = flagellum.Model.preset("bench-flex-cyl").replace({"solver.revolutions": 4.0})
TANK_OMEGA = np.array([0.5, 1.0]) * float(TANK.get("drive.omega"))


def test_transient_batches_equal_single_runs() -> None:
    from flagellum.calibration import transient_outputs

    points = [{"drive.omega": float(w)} for w in TANK_OMEGA] + [
        {"drive.omega": float(TANK_OMEGA[0]), "tail.stiffness.youngs_modulus": 2 * E0}
    ]
    outputs = ["propulsive_force", "motor_torque"]
    batch = transient_outputs(TANK, points, outputs, threads=2)
    for point, row in zip(points, batch):
        s = flagellum.simulate(TANK.replace(point)).summary
        assert row.tolist() == [s.propulsive_force, s.motor_torque]


def test_recovers_the_modulus_from_transients_on_any_thread_count() -> None:
    """Transient data made at 1.5 E: the fit (method simulate, forward differences of runs)
    recovers it from the nominal E, and one thread and two give the same fit bit for bit."""
    truth = TANK.replace({"tail.stiffness.youngs_modulus": 1.5 * E0})
    data: dict[str, list[float]] = {"omega": [], "propulsive_force": []}
    for w in TANK_OMEGA:
        data["omega"].append(float(w))
        data["propulsive_force"].append(
            flagellum.simulate(truth, omega=float(w)).summary.propulsive_force
        )
    fit = ["tail.stiffness.youngs_modulus"]
    one = calibrate(TANK, data, fit=fit, threads=1)
    two = calibrate(TANK, data, fit=fit, threads=2)
    assert one.method == "simulate" and one.status == "ok"
    assert one.parameters[fit[0]] == pytest.approx(1.5 * E0, rel=1e-3)
    assert one.parameters == two.parameters and one.residuals == two.residuals


@pytest.mark.parametrize("threads", [0, True, 2.5, 10**6])
def test_bad_thread_counts_are_refused(threads: object) -> None:
    with pytest.raises(flagellum.InvalidParameterError, match="`threads`"):
        calibrate(
            TANK, {"omega": [1.0], "propulsive_force": [1e-3]}, fit=["drag.scale"], threads=threads
        )  # type: ignore[arg-type]


@pytest.mark.parametrize("name", ["bench-flex-cyl-thrust", "bench-flex-rec-thrust"])
def test_packaged_bench_datasets_are_the_table_b1_fits(name: str) -> None:
    """The shipped CSVs are the Table B.1 fits at as many rates as the thesis tested (9, 7),
    written by ``bench_dataset_table`` (the file cannot drift from the fits)."""
    from flagellum.calibration import BENCH_DATASETS
    from flagellum.validation import BENCH_SPEEDS, bench_dataset_table

    preset = name.removesuffix("-thrust")
    assert BENCH_DATASETS[name].read_text() == bench_dataset_table(preset)
    table = pacsv.read_csv(BENCH_DATASETS[name]).to_pydict()
    assert len(table["omega"]) == {"bench-flex-cyl": 9, "bench-flex-rec": 7}[preset]
    assert len(BENCH_SPEEDS[preset]) == len(table["omega"])
    # the rectangular tail's fit at ω = 2π on the small system, 1.78e-9·2 + 1.49e-10 N, on the
    # bench's scale (SPEC §8: F_A = F_B / 102 173, ω_B = 0.854 ω_A)
    if preset == "bench-flex-rec":
        k = 1
        assert table["omega"][k] == pytest.approx(2 * np.pi * 0.854, rel=2e-3)
        assert table["propulsive_force"][k] == pytest.approx(
            (1.78e-9 * 2 + 1.49e-10) * 102173, rel=2e-3
        )
        assert table["propulsive_force_sigma"][k] == pytest.approx(
            0.136 * table["propulsive_force"][k]
        )


def test_calibrates_on_a_packaged_dataset_by_name() -> None:
    short = flagellum.Model.preset("bench-flex-rec").replace({"solver.revolutions": 4.0})
    cal = calibrate(short, "bench-flex-rec-thrust", fit=["tail.stiffness_scale"])
    assert cal.status == "ok" and cal.method == "simulate" and cal.sigma_given
    assert len(cal.residuals) == 7
    with pytest.raises(flagellum.InvalidParameterError, match="bench-flex-cyl-thrust"):
        calibrate(short, "no-such-data", fit=["tail.stiffness_scale"])
