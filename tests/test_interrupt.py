"""Ctrl-C stops every long call of the core promptly, as KeyboardInterrupt (never pyo3's
PanicException), and the process goes on."""

from __future__ import annotations

import signal
import subprocess
import sys
import time

import pytest

# each call takes far longer than the test waits (tens of seconds to minutes)
CALLS = {
    "simulate": "flagellum.simulate('thesis-flex', revolutions=20000, solver__max_steps=10**8)",
    "stokeslet simulate": "flagellum.simulate('thesis-flex', hydrodynamics='stokeslet', revolutions=50)",
    "continuation": "flagellum.continuation('thesis-flex', param='drive.omega', start=1.0, stop=1e4, "
    "max_points=10**6, max_step=1e-5)",
    "sweep": 'flagellum.sweep(flagellum.Grid.from_toml_text(\'base = "thesis-flex"\\nmode = "simulate"\\n'
    '[overrides]\\n"solver.revolutions" = 20000.0\\n"solver.max_steps" = 100000000\\n'
    '[axes]\\n"drive.omega" = [5.0, 6.0]\\n\'), sys.argv[1], threads=2, progress=False)',
    # several chunks in flight on worker threads, where Ctrl-C does not arrive
    "sweep of chunks": 'flagellum.sweep(flagellum.Grid.from_toml_text(\'base = "thesis-flex"\\n'
    'mode = "simulate"\\nchunk_size = 1\\n[overrides]\\n"solver.revolutions" = 20000.0\\n'
    '"solver.max_steps" = 100000000\\n[axes]\\n"drive.omega" = [5.0, 6.0, 7.0]\\n\'), sys.argv[1], '
    "threads=1, progress=False)",
    # Python loops around many core calls: the search, the fit and the design study
    "optimize": "flagellum.optimize({'base': 'thesis-flex', 'omega': [6.283, 12.566, 18.85], "
    "'variables': {'tail.stiffness_scale': {'low': 0.3, 'high': 3.0, 'scale': 'log'}, "
    "'tail.taper': {'low': -0.5, 'high': 0.5}}, 'search': {'starts': 1000, 'max_iterations': 1000}})",
    # transients (walls, gravity) of 2000 revolutions, run as a batch on the core's threads
    "calibrate": "flagellum.calibrate(flagellum.Model.preset('bench-flex-cyl').replace("
    "{'solver.revolutions': 2000.0, 'solver.max_steps': 10**8}), {'omega': [5.0, 6.0, 7.0], "
    "'propulsive_force': [3e-4, 4e-4, 5e-4]}, ['tail.stiffness.youngs_modulus'])",
    "design study": "__import__('flagellum.design_study').design_study.run_study()",
}

SCRIPT = """
import sys, time, warnings
warnings.simplefilter("ignore")
import flagellum
print("started", flush=True)
try:
    {call}
    print("finished")
except KeyboardInterrupt:
    print("KeyboardInterrupt")
except BaseException as err:
    print("other", type(err).__name__, err)
"""


@pytest.mark.parametrize("name", list(CALLS))
def test_ctrl_c_stops_a_long_call_promptly(name: str, tmp_path: object) -> None:
    proc = subprocess.Popen(
        [sys.executable, "-c", SCRIPT.format(call=CALLS[name]), f"{tmp_path}/out"],
        stdout=subprocess.PIPE,
        stderr=subprocess.PIPE,
        text=True,
        # a child of a shell in the background inherits an ignored SIGINT: restore the default
        preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL),
    )
    try:
        assert proc.stdout is not None
        assert proc.stdout.readline().strip() == "started"
        time.sleep(1.0)  # well inside the call
        sent = time.monotonic()
        proc.send_signal(signal.SIGINT)
        out, err = proc.communicate(timeout=30)
        elapsed = time.monotonic() - sent
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    assert out.strip() == "KeyboardInterrupt", (out, err)
    assert "PanicException" not in err and "Traceback" not in err, err
    assert elapsed < 5.0, f"stopped {elapsed:.2f} s after Ctrl-C"
