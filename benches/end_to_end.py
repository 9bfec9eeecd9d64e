"""End-to-end benchmarks of flagellum (not a test: it only measures and prints).

Each figure is reported next to a baseline measured in the same process, as a ratio:

* steady state vs the 10-revolution transient that reaches the same answer (thesis-flex, 0 DOF);
* sweep throughput with 2 threads vs 1 thread (parallel efficiency): the steady thesis-flex grid
  (ω = 3…12 rad/s) and a mixed grid (ω = 3…20 × stiffness ×0.5…4, some points need fallbacks);
* the machine's own ceiling for that efficiency: the same steady sweep on 1 thread in two
  processes at once against one alone (no shared state at all: what two cores give this work);
* the same efficiency against a 1-thread sweep pinned to one CPU (the textbook baseline: a
  1-thread sweep on two cores runs its table and Parquet work on the idle core);
* the sweep's own serial work per point o (the table built from the core's columns, the shard
  written) against the core's time per point c: its share o/(c + o), and the scaling of the two
  cores themselves that the ceiling implies, ceiling × (c + o)/c (a 1-thread process alone runs
  o on the idle core, two processes at once have to carry it, so the ceiling is at most
  c/(c + o) even on cores that scale perfectly);
* the analytic grids (rft and lighthill, thesis-rigid, ω × amplitude) on 1 and 2 threads;
* the chunk path (overrides in and results out as columns, ``run_chunk``) vs the per-point path
  (one JSON text of overrides in and one dict out per point, the table built row by row), on the
  same grids in the same run;
* Parquet write rate of the sweep shards vs the compute rate;
* peak memory of grid expansion for 1e4 and 1e6 points (lazy: independent of grid size), and the
  peak RSS of whole rft sweeps of 1e4 and 1e5 points, each in a fresh process (flat in grid size).

Run: ``python benches/end_to_end.py`` (add ``--quick`` for a short run; ``--steady-sweep`` for
the steady sweep and its machine ceiling alone, ``--rounds N`` for N alternations of it,
``--points N`` for a steady grid of N points instead of 2000: a 2000-point sweep takes about a
tenth of a second, of which the sweep's fixed costs — lock, records, schema, about 7.5 ms on
either thread count — are a twentieth; 20 000 points measure the throughput of a design grid).
Results are printed as one JSON object and a readable table; record them in benches/RESULTS.md.
"""

from __future__ import annotations

import argparse
import json
import math
import os
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import flagellum


def best_of(fn, repeat: int) -> float:
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        fn()
        times.append(time.perf_counter() - t0)
    return min(times)


def chunk_rates(grid, threads: int, repeat: int) -> tuple[float, float]:
    """Points per second of every chunk of ``grid`` (no Parquet): columns, per point."""
    from flagellum.sweep import per_point_chunk, run_chunk

    chunks = range(grid.n_chunks)
    t_columns = best_of(lambda: [run_chunk(grid, c, threads) for c in chunks], repeat)
    t_rows = best_of(lambda: [per_point_chunk(grid, c, threads) for c in chunks], repeat)
    return len(grid) / t_columns, len(grid) / t_rows


def analytic_grid(mode: str, n_omega: int, n_amplitude: int = 100):
    return flagellum.Grid.from_toml_text(f"""
base = "thesis-rigid"
mode = "{mode}"
dof = 2
[axes]
"drive.omega" = {{ start = 1.0, stop = 20.0, num = {n_omega} }}
"tail.amplitude" = {{ start = 4e-4, stop = 6e-4, num = {n_amplitude} }}
""")


SWEEP_RSS = r"""
import sys, tempfile
from pathlib import Path
import flagellum
n = int(sys.argv[1])
g = flagellum.Grid.from_dict({
    "base": "thesis-rigid", "mode": "rft", "dof": 2,
    "axes": {"drive.omega": {"start": 1.0, "stop": 20.0, "num": n // 100},
             "tail.amplitude": {"start": 4e-4, "stop": 6e-4, "num": 100}},
})
with tempfile.TemporaryDirectory() as tmp:
    flagellum.sweep(g, Path(tmp) / "out", threads=2, progress=False)
# VmHWM: this process's peak (ru_maxrss would carry the parent's over exec)
print(next(int(l.split()[1]) for l in open("/proc/self/status") if l.startswith("VmHWM")) / 1024)
"""


SWEEP_ALONE = r"""
import os, sys, tempfile, time
if len(sys.argv) > 3:
    # pinned to one CPU before any thread exists: the whole sweep (workers, Python, Parquet) on
    # one core, the baseline of a parallel efficiency in its textbook sense, T(1 core) / (p T(p))
    os.sched_setaffinity(0, {int(sys.argv[3])})
from pathlib import Path
import flagellum
n, start = int(sys.argv[1]), float(sys.argv[2])
g = flagellum.Grid.from_dict({
    "base": "thesis-flex", "mode": "steady", "dof": 0,
    "axes": {"drive.omega": {"start": 3.0, "stop": 12.0, "num": n}},
})
with tempfile.TemporaryDirectory() as tmp:
    flagellum.sweep(g, Path(tmp) / "warm", threads=1, progress=False)
    while time.time() < start:
        time.sleep(0.001)
    best = 0.0
    for i in range(3):
        r = flagellum.sweep(g, Path(tmp) / f"o{i}", threads=1, progress=False)
        best = max(best, r.points_per_second)
print(best)
"""


def machine_ceiling(n: int) -> tuple[float, float]:
    """Steady-sweep points per second of one 1-thread process alone, and the mean of two such
    processes started together (each its best of 3; best of 2 tries of each)."""

    def run(copies: int) -> list[float]:
        start = time.time() + 3.0
        procs = [
            subprocess.Popen(
                [sys.executable, "-c", SWEEP_ALONE, str(n), str(start)],
                stdout=subprocess.PIPE,
                text=True,
            )
            for _ in range(copies)
        ]
        return [float(p.communicate()[0]) for p in procs]

    alone = max(run(1)[0] for _ in range(2))
    together = max(sum(run(2)) / 2 for _ in range(2))
    return alone, together


def one_core_rate(n: int) -> float:
    """Steady-sweep points per second of one 1-thread process pinned to one CPU (best of 3 in
    it): every part of the sweep on one core, where a 1-thread sweep on two cores runs its table
    and Parquet work on the idle one."""
    cpu = min(os.sched_getaffinity(0))
    proc = subprocess.run(
        [sys.executable, "-c", SWEEP_ALONE, str(n), str(time.time()), str(cpu)],
        capture_output=True,
        text=True,
        check=True,
    )
    return float(proc.stdout)


def _steady_grid(n: int):
    return flagellum.Grid.from_toml_text(f"""
base = "thesis-flex"
mode = "steady"
dof = 0
[axes]
"drive.omega" = {{ start = 3.0, stop = 12.0, num = {n} }}
""")


def serial_work(grid, repeat: int) -> tuple[float, float, float]:
    """Seconds per point of the core (``_core.run_point_columns`` on 1 thread), of the rest of
    building each chunk's table (:func:`flagellum.sweep.run_chunk` less the core), and of writing
    the shards (``_write_shard``): best of ``repeat`` passes over every chunk of ``grid``."""
    import importlib

    from flagellum import _core

    sweep_module = importlib.import_module("flagellum.sweep")
    core_call = _core.run_point_columns
    spent = [0.0]

    def timed(*args, **kwargs):
        t0 = time.perf_counter()
        try:
            return core_call(*args, **kwargs)
        finally:
            spent[0] += time.perf_counter() - t0

    best = (math.inf, math.inf, math.inf)
    _core.run_point_columns = timed
    try:
        for _ in range(repeat):
            spent[0] = 0.0
            t0 = time.perf_counter()
            tables = [sweep_module.run_chunk(grid, c, 1) for c in range(grid.n_chunks)]
            total = time.perf_counter() - t0
            with tempfile.TemporaryDirectory() as tmp:
                t1 = time.perf_counter()
                for c, table in enumerate(tables):
                    sweep_module._write_shard(Path(tmp), c, table)
                write = time.perf_counter() - t1
            n = len(grid)
            here = (spent[0] / n, (total - spent[0]) / n, write / n)
            best = tuple(min(a, b) for a, b in zip(best, here))
    finally:
        _core.run_point_columns = core_call
    return best


def steady_sweep(n_steady: int, rounds: int) -> dict[str, float]:
    """The steady sweep of the throughput target (thesis-flex, 0 DOF, omega = 3…12 rad/s,
    default shards): best points per second of ``rounds`` alternating 2- and 1-thread sweeps,
    their parallel efficiency (of the best of each, and the median over the rounds of each
    round's own pair), and the machine's ceiling for it (:func:`machine_ceiling`)."""
    steady_grid = _steady_grid(n_steady)
    steady_rates: dict[int, float] = {1: 0.0, 2: 0.0}
    one_core = 0.0
    round_efficiencies = []
    for k in range(rounds):
        here = {}
        # the order alternates, so that a machine speeding up or slowing down within a round
        # favours neither thread count in the median
        for threads in (2, 1) if k % 2 == 0 else (1, 2):
            with tempfile.TemporaryDirectory() as tmp:
                r = flagellum.sweep(steady_grid, Path(tmp) / "out", threads=threads, progress=False)
                steady_rates[threads] = max(steady_rates[threads], r.points_per_second)
                here[threads] = r.points_per_second
        # the two sweeps of a round ran seconds apart: their ratio is less exposed to a machine
        # whose speed drifts between rounds than the ratio of the best of each
        round_efficiencies.append(here[2] / (2 * here[1]))
        one_core = max(one_core, one_core_rate(n_steady))
    out = dict(
        steady_sweep_points=len(steady_grid),
        steady_sweep_pps_1_thread=steady_rates[1],
        steady_sweep_pps_2_threads=steady_rates[2],
        steady_sweep_efficiency=steady_rates[2] / (2 * steady_rates[1]),
        steady_sweep_efficiency_median_of_rounds=statistics.median(round_efficiencies),
        steady_sweep_pps_1_core=one_core,
        steady_sweep_efficiency_vs_1_core=steady_rates[2] / (2 * one_core),
    )
    alone, together = machine_ceiling(n_steady)
    core, table, write = serial_work(steady_grid, rounds)
    ceiling = together / alone
    out.update(
        steady_sweep_pps_1_process_alone=alone,
        steady_sweep_pps_each_of_2_processes=together,
        machine_two_core_ceiling=ceiling,
        steady_sweep_core_us_per_point=core * 1e6,
        steady_sweep_table_us_per_point=table * 1e6,
        steady_sweep_write_us_per_point=write * 1e6,
        steady_sweep_serial_share=(table + write) / (core + table + write),
        steady_sweep_core_scaling=ceiling * (core + table + write) / core,
    )
    return out


def report(out: dict[str, float]) -> None:
    json.dump(out, sys.stdout, indent=None)
    print()
    for k, v in out.items():
        print(f"  {k:<28} {v:.4g}")


def main() -> None:
    ap = argparse.ArgumentParser(
        description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter
    )
    ap.add_argument("--quick", action="store_true", help="fewer repetitions and a smaller grid")
    ap.add_argument(
        "--steady-sweep",
        action="store_true",
        help="only the steady sweep of the throughput target and the machine's ceiling for it",
    )
    ap.add_argument(
        "--rounds",
        type=int,
        default=3,
        help="alternating 2-thread / 1-thread sweeps of the steady grid (best of each; default 3)",
    )
    ap.add_argument(
        "--points",
        type=int,
        default=None,
        help="points of the steady grid (default 2000, 400 with --quick)",
    )
    args = ap.parse_args()
    n_steady = args.points or (400 if args.quick else 2000)
    repeat = 3 if args.quick else 10
    out: dict[str, float] = {}
    if args.steady_sweep:
        out.update(steady_sweep(n_steady, args.rounds))
        report(out)
        return

    omega = 2 * math.pi
    t_transient = best_of(
        lambda: flagellum.simulate("thesis-flex", omega=omega, revolutions=10), repeat
    )
    t_steady = best_of(lambda: flagellum.steady("thesis-flex", omega=omega), repeat * 10)
    core_steady = min(
        flagellum.steady("thesis-flex", omega=omega).wall_time for _ in range(repeat * 10)
    )
    core_transient = min(
        flagellum.simulate("thesis-flex", omega=omega, revolutions=10).summary.wall_time
        for _ in range(repeat)
    )
    out.update(
        transient_10rev_s=t_transient,
        steady_s=t_steady,
        steady_core_s=core_steady,
        transient_core_s=core_transient,
        steady_speedup=core_transient / core_steady,
    )
    t_rigid = best_of(lambda: flagellum.simulate("thesis-rigid", omega=math.pi), repeat * 10)
    out["rigid_transient_s"] = t_rigid

    out.update(steady_sweep(n_steady, args.rounds))
    steady_grid = _steady_grid(n_steady)

    n_omega = 50 if args.quick else 250
    grid_text = f"""
base = "thesis-flex"
mode = "steady"
dof = 0
chunk_size = 256
[axes]
"drive.omega" = {{ start = 3.0, stop = 20.0, num = {n_omega} }}
"tail.stiffness_scale" = [0.5, 1.0, 2.0, 4.0]
"""
    grid = flagellum.Grid.from_toml_text(grid_text)
    rates: dict[int, float] = {1: 0.0, 2: 0.0}
    for threads in (2, 1, 2, 1, 2, 1):  # the first run warms up; best of the rest
        with tempfile.TemporaryDirectory() as tmp:
            r = flagellum.sweep(grid, Path(tmp) / "out", threads=threads, progress=False)
            rates[threads] = max(rates[threads], r.points_per_second)
    out.update(
        mixed_sweep_points=len(grid),
        sweep_pps_1_thread=rates[1],
        sweep_pps_2_threads=rates[2],
        parallel_efficiency=rates[2] / (2 * rates[1]),
    )

    # the chunk path vs the per-point path on the same grids (compute and table, no Parquet)
    for label, g in (("steady", steady_grid), ("mixed", grid)):
        for threads in (1, 2):
            columns, rows = chunk_rates(g, threads, 1 if args.quick else 2)
            out[f"{label}_chunks_pps_{threads}_threads_columns"] = columns
            out[f"{label}_chunks_pps_{threads}_threads_per_point"] = rows
            out[f"{label}_chunks_{threads}_threads_columns_over_per_point"] = columns / rows

    # the analytic grids: rft and lighthill, ω × amplitude, default shards (4096 points)
    n_analytic = 40 if args.quick else 200
    for mode in ("rft", "lighthill"):
        g = analytic_grid(mode, n_analytic)
        pps: dict[int, float] = {1: 0.0, 2: 0.0}
        for threads in (2, 1, 2, 1, 2, 1):
            with tempfile.TemporaryDirectory() as tmp:
                r = flagellum.sweep(g, Path(tmp) / "out", threads=threads, progress=False)
                pps[threads] = max(pps[threads], r.points_per_second)
        out.update(
            {
                f"{mode}_sweep_points": len(g),
                f"{mode}_sweep_pps_1_thread": pps[1],
                f"{mode}_sweep_pps_2_threads": pps[2],
                f"{mode}_sweep_efficiency": pps[2] / (2 * pps[1]),
            }
        )
        for threads in (1, 2):
            columns, rows = chunk_rates(g, threads, 1 if args.quick else 3)
            out[f"{mode}_chunks_pps_{threads}_threads_columns"] = columns
            out[f"{mode}_chunks_pps_{threads}_threads_per_point"] = rows
            out[f"{mode}_chunks_{threads}_threads_columns_over_per_point"] = columns / rows

    # peak memory of whole sweeps, each in a fresh process: flat in grid size
    for n in (10_000, 100_000):
        rss = subprocess.run(
            [sys.executable, "-c", SWEEP_RSS, str(n)], capture_output=True, text=True, check=True
        ).stdout.split()[-1]
        out[f"rft_sweep_{n}_peak_rss_mb"] = float(rss)

    # Parquet write rate on an already computed chunk
    from flagellum.sweep import _write_shard, run_chunk

    table = run_chunk(grid, 0, 2)
    shards = iter(range(10**6))  # a new shard each time: a sweep never replaces a finished one
    with tempfile.TemporaryDirectory() as tmp:
        t_write = best_of(lambda: _write_shard(Path(tmp), next(shards), table), repeat)
    out["parquet_rows_per_s"] = table.num_rows / t_write

    # lazy expansion: peak RSS while iterating grids of 1e4 and 1e6 points
    for n in (10_000, 1_000_000):
        g = flagellum.Grid.from_toml_text(
            f'base = "thesis-rigid"\nmode = "rft"\n[axes]\n"drive.omega" = {{ start = 1, stop = 2, num = {n // 100} }}\n'
            '"tail.amplitude" = { start = 4e-4, stop = 6e-4, num = 100 }\n'
        )
        count = sum(1 for _ in g.points())
        out[f"grid_{count}_peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    report(out)


if __name__ == "__main__":
    main()
