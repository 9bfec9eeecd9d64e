"""The 20×-scale test bench's data pipeline (thesis chapter 5): records in, scaled results out.

``from flagellum import bench`` — not imported by ``import flagellum``.

* :func:`characterize_beam` — plateaus of known-mass records → the beam line F_net = c₁F + c₀
  (§5.3.1, eq 5.15) with residual statistics and confidence intervals.
* :func:`thrust_runs` / :func:`analyze_thrust_record` — off → on → off load-cell records →
  transition points A–D by change-point detection → F_R0B → F_R0A, ω_A (§5.3.2, eqs 5.6, 5.7,
  5.16) with uncertainties.
* :func:`torque_runs` / :func:`analyze_torque` — resistor voltages and motor speeds → M_net
  (eq 5.14) − no-tail baseline → M_R0A (eq 5.8), flagged when within the noise (§5.3.3).
* :func:`fit_curve`, :func:`fit_by_tail`, :func:`compare` — fits across speeds (linear, through
  zero, quadratic; Tables A.5, B.1) and comparison with the package's models.
* :func:`synthesize` — a synthetic bench with known true values.
* :mod:`flagellum.bench.plots` — figures (needs matplotlib).

Inputs and outputs are documented in ``docs/bench.md``. The pipeline needs ``scipy`` and
``ruptures``, from the ``bench`` extra: ``pip install 'flagellum[bench]'``; without them a function
that needs one raises :class:`MissingDependencyError` saying so.
"""

from __future__ import annotations

from flagellum.bench._deps import MissingDependencyError
from flagellum.bench.beam import (
    BEAM_FORMAT,
    BeamCharacterization,
    BeamPoint,
    BeamRecordAnalysis,
    Plateau,
    analyze_beam_record,
    characterize_beam,
    detect_plateaus,
    fit_beam_line,
    load_beam,
)
from flagellum.bench.fits import (
    FIT_MODELS,
    Comparison,
    CurveFit,
    CurveFits,
    compare,
    fit_by_tail,
    fit_curve,
)
from flagellum.bench.io import (
    BadFile,
    BenchDataError,
    Manifest,
    ManifestEntry,
    Record,
    check_record,
    read_manifest,
    read_record,
    read_results,
)
from flagellum.bench.segments import SegmentMean, moving_average, pelt
from flagellum.bench.synth import (
    THESIS_TAILS,
    SynthConfig,
    SynthTruth,
    TailLaw,
    synthesize,
)
from flagellum.bench.thrust import (
    ThrustResults,
    ThrustRun,
    ThrustSegments,
    analyze_thrust_record,
    detect_thrust_segments,
    segments_from_times,
    thrust_runs,
)
from flagellum.bench.torque import (
    FAULHABER_0816,
    BaselineFit,
    MotorConstants,
    TorqueResults,
    TorqueRun,
    analyze_torque,
    nominal_voltage,
    torque_runs,
)

__all__ = [
    "BEAM_FORMAT",
    "FAULHABER_0816",
    "FIT_MODELS",
    "THESIS_TAILS",
    "BadFile",
    "BaselineFit",
    "BeamCharacterization",
    "BeamPoint",
    "BeamRecordAnalysis",
    "BenchDataError",
    "Comparison",
    "CurveFit",
    "CurveFits",
    "Manifest",
    "ManifestEntry",
    "MissingDependencyError",
    "MotorConstants",
    "Plateau",
    "Record",
    "SegmentMean",
    "SynthConfig",
    "SynthTruth",
    "TailLaw",
    "ThrustResults",
    "ThrustRun",
    "ThrustSegments",
    "TorqueResults",
    "TorqueRun",
    "analyze_beam_record",
    "analyze_thrust_record",
    "analyze_torque",
    "characterize_beam",
    "check_record",
    "compare",
    "detect_plateaus",
    "detect_thrust_segments",
    "fit_beam_line",
    "fit_by_tail",
    "fit_curve",
    "load_beam",
    "moving_average",
    "nominal_voltage",
    "pelt",
    "read_manifest",
    "read_record",
    "read_results",
    "segments_from_times",
    "synthesize",
    "thrust_runs",
    "torque_runs",
]
