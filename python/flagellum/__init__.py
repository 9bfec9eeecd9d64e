"""flagellum: propulsion design for swimming micro-robots at low Reynolds number.

A Rust core with a typed Python API for rigid and flexible helical tails: design quantities,
resistive-force theory, Lighthill's helical-Stokeslet model, similitude for scaled test benches,
and a lumped-link Stokes-flow simulator of flexible filaments.

Units are SI everywhere (m, s, kg, N, N·m, Pa·s); angles are radians. ω > 0 turns a tail in its
design sense; the propulsive force is positive when the tail pushes the body forward.
"""

from __future__ import annotations

from flagellum._core import __version__
from flagellum._tables import units
from flagellum.analytic import (
    RftResult,
    lighthill,
    lighthill_fixed,
    rft,
    rft_matrix,
    zero_thrust_speed_ratio,
)
from flagellum.calibration import Calibration, calibrate
from flagellum.design import (
    TELLUS_100,
    WATER,
    DesignQuantities,
    Fluid,
    Helix,
    design_quantities,
)
from flagellum.errors import (
    DatasetWarning,
    InternalError,
    InvalidParameterError,
    ModelValidityError,
    SolverError,
    ValidityWarning,
)
from flagellum.grid import Grid
from flagellum.model import Model, preset_names
from flagellum.resistance import HelixResistance, resistance
from flagellum.search import OptimizeResult, SearchSpec, optimize
from flagellum.similitude import Similitude, motor_speed_to_omega, pi_groups, similitude
from flagellum.simulation import Simulation, Summary, simulate
from flagellum.steady import Branch, SteadyState, continuation, steady
from flagellum.sweep import SweepResult, read, sweep

__all__ = [
    "__version__",
    "Branch",
    "Calibration",
    "Grid",
    "HelixResistance",
    "Model",
    "OptimizeResult",
    "SearchSpec",
    "Simulation",
    "SteadyState",
    "Summary",
    "SweepResult",
    "calibrate",
    "continuation",
    "optimize",
    "preset_names",
    "read",
    "resistance",
    "simulate",
    "steady",
    "sweep",
    "units",
    "DesignQuantities",
    "Fluid",
    "Helix",
    "InternalError",
    "DatasetWarning",
    "InvalidParameterError",
    "ModelValidityError",
    "RftResult",
    "Similitude",
    "SolverError",
    "TELLUS_100",
    "ValidityWarning",
    "WATER",
    "design_quantities",
    "motor_speed_to_omega",
    "pi_groups",
    "lighthill",
    "lighthill_fixed",
    "rft",
    "rft_matrix",
    "similitude",
    "zero_thrust_speed_ratio",
]
