"""Bench pipeline: statistics and physics on synthetic data with known true values."""

from __future__ import annotations

import dataclasses
import math
import subprocess
import sys

import numpy as np
import pytest

import flagellum
from flagellum import bench
from flagellum.bench import beam as beam_mod
from flagellum.bench import synth
from flagellum.bench import thrust as thrust_mod
from flagellum.bench.segments import (
    block_means,
    detect_motor_on,
    moving_average,
    pelt,
    refine_step,
)

SIM = flagellum.similitude()
SMALL_BEAM = bench.SynthConfig(masses=(0.024, 0.030, 0.036, 0.043), beam_cycles=3)


def characterize_in_memory(config: bench.SynthConfig, rng: np.random.Generator):
    points = []
    for mass in config.masses:
        t, f = synth.synth_beam_record(rng, config, mass)
        record = beam_mod.beam_record_from_arrays(t, f, f"mass_{mass}")
        points.extend(beam_mod.analyze_beam_record(record, mass).points)
    return bench.fit_beam_line(points)


@pytest.fixture(scope="module")
def estimated_beam():
    return characterize_in_memory(bench.SynthConfig(), np.random.default_rng(12345))


def rigid_thrust(omega: float) -> float:
    return float(bench.THESIS_TAILS["rigid"].thrust(omega))


def test_beam_line_recovered_within_its_intervals_on_100_seeds() -> None:
    cfg = SMALL_BEAM
    slope_hits, intercept_hits, rel_errors = [], [], []
    for seed in range(100):
        line = characterize_in_memory(cfg, np.random.default_rng(seed))
        slope_hits.append(line.slope_interval[0] <= cfg.beam_slope <= line.slope_interval[1])
        intercept_hits.append(
            line.intercept_interval[0] <= cfg.beam_intercept <= line.intercept_interval[1]
        )
        rel_errors.append(line.slope / cfg.beam_slope - 1)
    assert np.mean(slope_hits) >= 0.95
    assert np.mean(intercept_hits) >= 0.95
    assert np.sqrt(np.mean(np.square(rel_errors))) < 5e-4


def test_beam_statistics_are_the_thesis_kind(estimated_beam) -> None:
    b = estimated_beam
    # 7 masses × 6 cycles → 13 plateaus per record, like Fig. 5.10 (12 + 1).
    assert b.n_points == 7 * 13
    assert b.dof == b.n_points - 2
    assert b.slope == pytest.approx(0.0347, rel=1e-3)
    assert b.intercept == pytest.approx(-1.22, rel=2e-3)
    assert 0 < b.mean_relative_difference < b.max_relative_difference < 0.0093
    assert b.slope_interval[0] < b.slope < b.slope_interval[1]
    assert b.mean_abs_residual <= b.rms_residual <= b.max_abs_residual


def test_thrust_recovered_within_stated_uncertainty_on_200_seeds(estimated_beam) -> None:
    cfg = bench.SynthConfig()
    hits, rel_errors = [], []
    for seed in range(200):
        rng = np.random.default_rng(10_000 + seed)
        omega = rng.uniform(2 * math.pi, 6 * math.pi)
        truth = rigid_thrust(omega)
        rpm = synth.setpoint_rpm(omega, cfg)
        t, f, _ = synth.synth_thrust_record(rng, cfg, truth * SIM.force_ratio, rpm)
        run = bench.analyze_thrust_record(thrust_mod.thrust_record(t, f), estimated_beam, rpm)
        assert run.omega == pytest.approx(omega, rel=1e-12)
        hits.append(abs(run.propulsive_force - truth) <= run.propulsive_force_expanded_uncertainty)
        rel_errors.append(run.propulsive_force / truth - 1)
    coverage = float(np.mean(hits))
    assert coverage >= 0.95, coverage
    assert abs(np.mean(rel_errors)) < 0.01
    assert np.sqrt(np.mean(np.square(rel_errors))) < 0.05


def test_interpolated_baseline_removes_a_strong_drift(estimated_beam) -> None:
    cfg = bench.SynthConfig(drift_rate=0.01)
    errors = {"mean": [], "interpolated": []}
    for seed in range(40):
        rng = np.random.default_rng(seed)
        t, f, _ = synth.synth_thrust_record(
            rng,
            cfg,
            rigid_thrust(4 * math.pi) * SIM.force_ratio,
            synth.setpoint_rpm(4 * math.pi, cfg),
        )
        rec = thrust_mod.thrust_record(t, f)
        for baseline, found in errors.items():
            run = bench.analyze_thrust_record(rec, estimated_beam, 5000.0, baseline=baseline)
            found.append(
                abs(run.bench_propulsive_force - rigid_thrust(4 * math.pi) * SIM.force_ratio)
            )
    assert np.mean(errors["interpolated"]) < np.mean(errors["mean"])


def test_small_system_thrust_comes_back_through_eqs_5_6_5_7_5_16() -> None:
    cfg = bench.SynthConfig(
        load_cell_noise=0.0, correlated_noise=0.0, drift_rate=0.0, vibration=0.0
    )
    exact = bench.fit_beam_line(
        [
            bench.BeamPoint("a", 0.0, False, 0.0, -cfg.beam_intercept / cfg.beam_slope, 0, 0, 1),
            bench.BeamPoint(
                "a",
                0.03,
                True,
                0.03 * 9.80665,
                (0.03 * 9.80665 - cfg.beam_intercept) / cfg.beam_slope,
                0,
                0,
                1,
            ),
            bench.BeamPoint("a", 0.0, False, 0.0, -cfg.beam_intercept / cfg.beam_slope, 0, 0, 1),
        ]
    )
    omega_a = 3 * math.pi
    force_a = 1.6e-8
    rpm = omega_a * 0.8542857142857143 * 64 * 60 / (2 * math.pi)
    t, f, _ = synth.synth_thrust_record(np.random.default_rng(1), cfg, force_a * 102172.5714, rpm)
    run = bench.analyze_thrust_record(thrust_mod.thrust_record(t, f), exact, rpm)
    assert run.omega == pytest.approx(omega_a, rel=1e-9)
    assert run.omega_bench == pytest.approx(0.8542857 * omega_a, rel=1e-6)
    assert run.bench_propulsive_force == pytest.approx(force_a * 102172.5714, rel=2e-3)
    assert run.propulsive_force == pytest.approx(force_a, rel=2e-3)
    assert run.segments.time_a < run.segments.time_b < run.segments.time_c < run.segments.time_d


def test_record_without_motor_on_is_an_error_naming_the_file(estimated_beam) -> None:
    cfg = bench.SynthConfig()
    for seed in range(20):
        t, f, _ = synth.synth_thrust_record(np.random.default_rng(seed), cfg, 0.0, 1.0)
        with pytest.raises(bench.BenchDataError, match="flat.csv: no detectable motor-on"):
            bench.analyze_thrust_record(
                thrust_mod.thrust_record(t, f, "flat.csv"), estimated_beam, 3000.0
            )


def test_transition_overrides_are_used(estimated_beam) -> None:
    cfg = bench.SynthConfig()
    t, f, times = synth.synth_thrust_record(np.random.default_rng(3), cfg, 3e-3, 5000.0)
    rec = thrust_mod.thrust_record(t, f)
    picks = (times["t_on"] - 0.3, times["t_on"] + 1.5, times["t_off"] - 0.3, times["t_off"] + 1.5)
    manual = bench.analyze_thrust_record(rec, estimated_beam, 5000.0, transitions=picks)
    auto = bench.analyze_thrust_record(rec, estimated_beam, 5000.0)
    assert not manual.segments.detected and auto.segments.detected
    assert manual.segments.time_b == pytest.approx(picks[1], abs=0.01)
    assert manual.bench_propulsive_force == pytest.approx(
        3e-3, abs=3 * manual.bench_propulsive_force_uncertainty
    )
    # Detected switching points are within a window of the true ones.
    assert abs(auto.segments.time_a - times["t_on"]) < 0.6
    assert abs(auto.segments.time_c - times["t_off"]) < 0.6


def test_torque_within_noise_is_flagged_and_a_clear_signal_is_not() -> None:
    cfg = bench.SynthConfig()
    motor = bench.FAULHABER_0816
    assert motor.torque_per_volt == pytest.approx(3.35e-3 * 0.51 * 64 * 0.7 / 1.118)

    def readings(torque_noise: float, tail_torque_b: float, seed: int):
        c = dataclasses.replace(cfg, torque_noise=torque_noise)
        rng = np.random.default_rng(seed)
        out = []
        for tail, extra in (("none", 0.0), ("rigid", tail_torque_b)):
            for rpm in (2000.0, 4000.0, 6000.0, 8000.0, 10000.0):
                for r in range(3):
                    base = c.baseline_torque[0] + c.baseline_torque[1] * rpm
                    _, v, speed = synth.synth_torque_record(rng, c, base + extra * rpm / 1e4, rpm)
                    nominal = bench.nominal_voltage(v)
                    out.append(
                        (
                            f"{tail}_{rpm}_{r}",
                            tail,
                            "",
                            rpm,
                            float(speed.mean()),
                            nominal.value,
                            nominal.standard_error,
                        )
                    )
        return out

    # Tail torque (≤ 3e-5 N·m) far below the run-to-run noise (3e-4 N·m): all within noise.
    noisy = bench.analyze_torque(readings(3e-4, 3e-5, 0))
    tails = [r for r in noisy.runs if r.tail == "rigid"]
    assert all(r.within_noise for r in tails)
    # Same tail with quiet runs: detected and recovered within the stated uncertainty.
    quiet = bench.analyze_torque(readings(1e-6, 3e-4, 1))
    tails = [r for r in quiet.runs if r.tail == "rigid"]
    assert not any(r.within_noise for r in tails)
    truth = np.array([3e-4 * r.motor_speed_rpm / 1e4 for r in tails])  # speed noise is small
    measured = np.array([r.bench_motor_torque for r in tails])
    assert np.all(
        np.abs(measured - truth)
        < 4 * np.array([r.bench_motor_torque_uncertainty for r in tails]) + 2e-6
    )
    r0 = tails[0]
    assert r0.motor_torque == pytest.approx(r0.bench_motor_torque / SIM.torque_ratio)


def test_nominal_voltage_ignores_switching_spikes() -> None:
    cfg = bench.SynthConfig(torque_noise=0.0)
    _, v, _ = synth.synth_torque_record(np.random.default_rng(0), cfg, 2e-3, 5000.0)
    nominal = bench.nominal_voltage(v)
    assert nominal.value == pytest.approx(2e-3 / cfg.motor.torque_per_volt, rel=2e-3)
    assert abs(float(np.mean(v)) - 2e-3 / cfg.motor.torque_per_volt) > 10 * nominal.standard_error
    assert 0.05 < nominal.clipped_fraction < 0.2


def test_pelt_finds_exact_change_points() -> None:
    rng = np.random.default_rng(0)
    x = np.concatenate([np.zeros(50), np.full(30, 5.0), np.zeros(40), np.full(60, -3.0)])
    x = x + rng.normal(0, 0.3, x.size)
    assert pelt(x, 3 * 0.09 * math.log(x.size), 2) == [50, 80, 120]
    assert pelt(rng.normal(0, 0.3, 200), 3 * 0.09 * math.log(200), 2) == []


def test_drift_alone_is_not_a_motor_on_step() -> None:
    t = np.arange(3000) / 200.0
    x = 0.01 * t + np.random.default_rng(0).normal(0, 0.02, t.size)
    assert detect_motor_on(block_means(x, 20), 10).significance < 7


def test_moving_average_is_centred_and_exact_on_lines() -> None:
    x = np.arange(1000.0)
    assert np.allclose(moving_average(x, 100)[100:-100], x[100:-100] - 0.5)


def test_fits_have_the_table_b1_statistics() -> None:
    omega = np.repeat(np.pi * np.arange(1, 8), 3)
    y = 5.21e-9 * omega / np.pi - 4.77e-11
    lin = bench.fit_curve(omega, y, "linear")
    assert lin.coefficients == pytest.approx((5.21e-9, -4.77e-11), rel=1e-9)
    assert lin.mean_abs_relative_error < 1e-9
    quad = bench.fit_curve(
        omega, -3.96e-10 * (omega / np.pi) ** 2 + 5.11e-9 * omega / np.pi - 4.75e-9, "quadratic"
    )
    assert quad.coefficients == pytest.approx((-3.96e-10, 5.11e-9, -4.75e-9), rel=1e-8)
    through_zero = bench.fit_curve(omega, 2.0 * omega, "linear0")
    assert through_zero.powers == (1,) and through_zero.coefficients[0] == pytest.approx(2 * np.pi)
    noisy = y * (1 + 0.1 * np.resize([1, -1, 0.5], y.size))
    fit = bench.fit_curve(omega, noisy, "linear")
    rel = np.abs(noisy - fit.predict(omega)) / np.abs(noisy)
    assert fit.mean_abs_relative_error == pytest.approx(rel.mean())
    assert fit.max_abs_relative_error == pytest.approx(rel.max())
    assert fit.equation().startswith("F_R0 = ")
    with pytest.raises(flagellum.InvalidParameterError, match="model"):
        bench.fit_curve(omega, y, "cubic")


def test_comparison_with_rft_at_the_same_rates(tmp_path) -> None:
    truth = bench.synthesize(
        tmp_path / "runs",
        dataclasses.replace(
            bench.SynthConfig(), tails={"rigid": bench.THESIS_TAILS["rigid"]}, repeats=2
        ),
        kinds=("beam", "thrust"),
    )
    results = bench.thrust_runs(tmp_path / "runs", bench.characterize_beam(tmp_path / "runs"))
    assert len(results.runs) == len(truth.runs)
    table = bench.compare(results, "rft")
    rows = table.rows
    assert len(rows) == 5 and all(r["n"] == 2 for r in rows)
    rft = flagellum.rft([r["omega"] for r in rows])
    assert [r["reference"] for r in rows] == pytest.approx(list(rft.propulsive_force))
    # The thesis's rigid tail measured ≈ 20 % below RFT.
    assert np.mean([r["relative_difference"] for r in rows]) == pytest.approx(-0.19, abs=0.06)
    # A dataset is interpolated to the same rates.
    dataset = flagellum.rft(np.linspace(5, 19, 50))
    other = bench.compare(results, dataset)
    assert [r["reference"] for r in other.rows] == pytest.approx(
        [r["reference"] for r in rows], rel=2e-3
    )
    df = results.to_pandas()
    assert {
        "omega",
        "propulsive_force",
        "propulsive_force_expanded_uncertainty",
        "time_a",
        "time_d",
    } <= set(df.columns)
    assert results.to_arrow().schema.field("propulsive_force").metadata[b"unit"] == b"N"


def test_import_flagellum_stays_light() -> None:
    code = (
        "import sys, flagellum; "
        "print(any(m in sys.modules for m in ('matplotlib', 'click', 'flagellum.bench')))"
    )
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# --- Change points: ruptures against a reference PELT and an exhaustive search ---------------


def reference_pelt(values, penalty: float, min_size: int = 2) -> list[int]:
    """The hand-written PELT the pipeline used before ruptures (cumulative-sum cost, K = 0)."""
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    if n < 2 * min_size:
        return []
    c1 = np.concatenate(([0.0], np.cumsum(x)))
    c2 = np.concatenate(([0.0], np.cumsum(x * x)))

    def cost(s, t):
        total = c1[t] - c1[s]
        return (c2[t] - c2[s]) - total * total / (t - s)

    best = np.full(n + 1, np.inf)
    best[0] = -penalty
    last = np.zeros(n + 1, dtype=np.int64)
    candidates = np.array([0], dtype=np.int64)
    for t in range(min_size, n + 1):
        eligible = candidates[t - candidates >= min_size]
        if eligible.size:
            totals = best[eligible] + cost(eligible, t) + penalty
            k = int(np.argmin(totals))
            best[t], last[t] = totals[k], eligible[k]
            keep = (t - candidates < min_size) | (best[candidates] + cost(candidates, t) <= best[t])
            candidates = candidates[keep]
        if t <= n - min_size:
            candidates = np.append(candidates, t)
    points, t = [], n
    while t > 0:
        s = int(last[t])
        if s > 0:
            points.append(s)
        t = s
    return sorted(points)


def exhaustive_segmentation(values, penalty: float, min_size: int = 2) -> tuple[list[int], float]:
    """Optimal partitioning by dynamic programming over every segment (no pruning), and its cost."""
    x = np.asarray(values, dtype=np.float64)
    n = x.size
    best = [0.0] + [math.inf] * n
    last = [0] * (n + 1)
    for t in range(min_size, n + 1):
        for s in range(0, t - min_size + 1):
            if s != 0 and s < min_size:
                continue
            seg = x[s:t]
            total = best[s] + float(np.sum((seg - seg.mean()) ** 2)) + (penalty if s > 0 else 0.0)
            if total < best[t]:
                best[t], last[t] = total, s
    points, t = [], n
    while t > 0:
        points.append(last[t])
        t = last[t]
    return sorted(p for p in points if p > 0), best[n]


def segmentation_cost(values, points: list[int], penalty: float) -> float:
    x = np.asarray(values, dtype=np.float64)
    bounds = [0, *points, x.size]
    return sum(
        float(np.sum((x[a:b] - x[a:b].mean()) ** 2)) for a, b in zip(bounds, bounds[1:])
    ) + penalty * len(points)


def random_steps(rng: np.random.Generator, n: int, n_changes: int, noise: float):
    true = sorted(rng.choice(np.arange(8, n - 8), n_changes, replace=False).tolist())
    while np.any(np.diff([0, *true, n]) < 8):
        true = sorted(rng.choice(np.arange(8, n - 8), n_changes, replace=False).tolist())
    levels = np.cumsum(
        rng.choice([-1.0, 1.0], n_changes + 1) * rng.uniform(2.0, 5.0, n_changes + 1)
    )
    x = np.repeat(levels, np.diff([0, *true, n])) + rng.normal(0, noise, n)
    return x, true


def test_pelt_is_the_exact_optimum_and_agrees_with_the_reference_pelt() -> None:
    rng = np.random.default_rng(7)
    for trial in range(12):
        noise = 0.5
        x, true = random_steps(rng, 70, int(rng.integers(1, 5)), noise)
        x = x + (1e4 if trial % 3 == 0 else 0.0)  # a large offset must not change the answer
        penalty = 3 * noise**2 * math.log(x.size)
        found = pelt(x, penalty, 2)
        optimum, optimal_cost = exhaustive_segmentation(x, penalty, 2)
        assert segmentation_cost(x, found, penalty) == pytest.approx(optimal_cost, rel=1e-9)
        assert found == optimum
        assert found == reference_pelt(x - x.mean(), penalty, 2)
        assert len(found) == len(true)
        assert max(abs(a - b) for a, b in zip(found, true)) <= 2


def test_pelt_finds_the_true_change_points_of_a_long_record() -> None:
    rng = np.random.default_rng(3)
    x, true = random_steps(rng, 600, 9, 0.4)
    penalty = 3 * 0.16 * math.log(x.size)
    found = pelt(x, penalty, 2)
    assert found == reference_pelt(x, penalty, 2)
    assert len(found) == len(true)
    assert max(abs(a - b) for a, b in zip(found, true)) <= 2
    with pytest.raises(flagellum.InvalidParameterError, match="penalty"):
        pelt(x, -1.0)


def test_the_cumulative_cost_is_ruptures_l2_cost() -> None:
    import ruptures

    from flagellum.bench.segments import _l2_cost

    x = 35.0 + np.random.default_rng(0).normal(0, 0.02, 300)
    ours = _l2_cost()().fit(x)
    theirs = ruptures.costs.CostL2().fit(x)
    for start, end in ((0, 300), (10, 11), (17, 250), (299, 300), (5, 105)):
        assert ours.error(start, end) == pytest.approx(
            theirs.error(start, end), rel=1e-9, abs=1e-15
        )


def test_refine_step_is_the_best_single_split() -> None:
    rng = np.random.default_rng(5)
    for _ in range(10):
        x = np.concatenate([np.zeros(int(rng.integers(5, 40))), np.ones(int(rng.integers(5, 40)))])
        x = x + rng.normal(0, 0.3, x.size)
        costs = [
            float(np.sum((x[:k] - x[:k].mean()) ** 2) + np.sum((x[k:] - x[k:].mean()) ** 2))
            for k in range(1, x.size)
        ]
        assert refine_step(np.concatenate([np.zeros(3), x]), 3, 3 + x.size) == 3 + 1 + int(
            np.argmin(costs)
        )


def test_detect_motor_on_is_the_least_squares_optimum_with_drift() -> None:
    rng = np.random.default_rng(11)
    n, m = 36, 3
    i = np.arange(n, dtype=np.float64)
    y = 50.0 + 0.02 * i - 1.5 * ((i >= 11) & (i < 24)) + rng.normal(0, 0.2, n)
    best, best_rss = None, math.inf
    for s in range(m, n - 2 * m + 1):
        for e in range(2 * m, n - m + 1):
            if e - s < m:
                continue
            design = np.column_stack([np.ones(n), i, ((i >= s) & (i < e)).astype(float)])
            coef, rss, *_ = np.linalg.lstsq(design, y, rcond=None)
            if float(rss[0]) < best_rss:
                best, best_rss = (s, e, float(coef[2])), float(rss[0])
    step = detect_motor_on(y, m)
    assert (step.start_block, step.stop_block) == best[:2] == (11, 24)
    assert step.step == pytest.approx(best[2], rel=1e-9)


# --- Fit covariances on an ill-conditioned design, against exact rational arithmetic ---------


def exact_least_squares(design, values):
    """β, s² and (XᵀX)⁻¹ of the float inputs, in exact rational arithmetic."""
    from fractions import Fraction

    x = [[Fraction(float(v)) for v in row] for row in np.asarray(design)]
    y = [Fraction(float(v)) for v in values]
    n, p = len(x), len(x[0])
    gram = [[sum(x[k][i] * x[k][j] for k in range(n)) for j in range(p)] for i in range(p)]
    aug = [gram[i] + [Fraction(int(i == j)) for j in range(p)] for i in range(p)]
    for c in range(p):
        pivot = next(r for r in range(c, p) if aug[r][c] != 0)
        aug[c], aug[pivot] = aug[pivot], aug[c]
        aug[c] = [v / aug[c][c] for v in aug[c]]
        for r in range(p):
            if r != c and aug[r][c] != 0:
                f = aug[r][c]
                aug[r] = [a - f * b for a, b in zip(aug[r], aug[c])]
    inverse = [row[p:] for row in aug]
    xty = [sum(x[k][i] * y[k] for k in range(n)) for i in range(p)]
    beta = [sum(inverse[i][j] * xty[j] for j in range(p)) for i in range(p)]
    resid = [y[k] - sum(x[k][i] * beta[i] for i in range(p)) for k in range(n)]
    s2 = sum(r * r for r in resid) / (n - p)
    return beta, s2, inverse


def as_float(matrix) -> np.ndarray:
    return np.array([[float(v) for v in row] for row in matrix])


def max_rel(a, b) -> float:
    a, b = np.asarray(a, dtype=float), np.asarray(b, dtype=float)
    return float(np.max(np.abs(a - b) / np.abs(b)))


def test_curve_fit_covariance_is_exact_for_a_polynomial_in_raw_omega_near_1e3() -> None:
    omega = 1000.0 + np.linspace(0.0, 1.0, 7)
    values = 2e-9 * omega**2 - 3e-6 * omega + 1e-3 + 1e-10 * np.array([1, -2, 0.5, 3, -1, 2, -3.5])
    fit = bench.fit_curve(omega, values, "quadratic", x_scale=1.0)
    design = np.column_stack([omega**2, omega, np.ones_like(omega)])
    beta, s2, inverse = exact_least_squares(design, values)
    exact_cov = as_float([[s2 * v for v in row] for row in inverse])
    # The normal-matrix formula loses most digits here; the QR covariance keeps them.
    assert max_rel(float(s2) * np.linalg.inv(design.T @ design), exact_cov) > 1e-3
    assert max_rel(fit.covariance, exact_cov) < 1e-6
    assert max_rel(fit.standard_errors, np.sqrt(np.diag(exact_cov))) < 1e-6
    assert fit.residual_std == pytest.approx(math.sqrt(float(s2)), rel=1e-6)
    assert max_rel(fit.coefficients, [float(b) for b in beta]) < 1e-6


def test_baseline_and_beam_covariances_are_exact_on_ill_conditioned_designs() -> None:
    from fractions import Fraction

    from flagellum.bench.torque import fit_baseline

    rng = np.random.default_rng(0)
    rpm = 1e6 + np.linspace(0.0, 1.0, 6)
    torque = 3e-3 + 1e-7 * rpm + rng.normal(0, 1e-6, rpm.size)
    line = fit_baseline(rpm, torque)
    design = np.column_stack([rpm, np.ones_like(rpm)])
    _, s2, inverse = exact_least_squares(design, torque)
    exact_cov = as_float([[s2 * v for v in row] for row in inverse])
    assert max_rel(float(s2) * np.linalg.inv(design.T @ design), exact_cov) > 1e-4
    assert max_rel(line.covariance, exact_cov) < 1e-6

    net = 1e6 + np.linspace(0.0, 1.0, 6)
    cell = 35.0 + 28.8 * net + rng.normal(0, 1.0, net.size)
    points = [
        bench.BeamPoint("x", 0.0, True, float(f), float(c), 0.0, 0.0, 1.0)
        for f, c in zip(net, cell)
    ]
    beam = bench.fit_beam_line(points)
    (a, b), s2, inverse = exact_least_squares(np.column_stack([np.ones_like(net), net]), cell)
    cov_ab = [[s2 * v for v in row] for row in inverse]
    jac = [[Fraction(0), -1 / b**2], [-1 / b, a / b**2]]
    exact = [
        [
            sum(jac[i][k] * cov_ab[k][m] * jac[j][m] for k in range(2) for m in range(2))
            for j in range(2)
        ]
        for i in range(2)
    ]
    assert max_rel(beam.covariance, as_float(exact)) < 1e-6
    assert beam.slope == pytest.approx(float(1 / b), rel=1e-9)
