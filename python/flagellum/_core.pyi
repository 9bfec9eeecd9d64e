# Type stubs of the Rust extension module (rust/py). Kept by hand; checked by `python -m mypy.stubtest
# flagellum._core` (make lint) and tests/test_stubs.py.
from typing import Any, final

import numpy as np
import numpy.typing as npt

__all__ = [
    "__version__",
    "CoreModel",
    "check_field",
    "field",
    "fields",
    "steady_state",
    "InvalidParameterError",
    "ModelValidityError",
    "SolverError",
    "InternalError",
    "_panic_for_tests",
    "design_quantities",
    "max_body_diameter",
    "omega_max",
    "bejan_marden",
    "lighthill",
    "lighthill_a1",
    "THESIS_REFERENCE_CHI",
    "rft",
    "rft_matrix",
    "zero_thrust_speed_ratio",
    "similitude",
    "pi_groups",
    "motor_speed_to_omega",
    "adams_scaling",
    "SLENDER_BODY_EPSILON_RATIO",
    "helix_resistance",
    "preset_names",
    "preset",
    "normalise_model",
    "simulate",
    "output_columns",
    "point_modes",
    "units",
    "run_point_overrides",
    "run_point_columns",
    "BatchCancel",
    "BatchProgress",
    "continuation_parameters",
    "rotating_frame_rates",
    "steady",
    "continue_branch_json",
]

__version__: str
THESIS_REFERENCE_CHI: float
SLENDER_BODY_EPSILON_RATIO: float

class InvalidParameterError(ValueError): ...
class ModelValidityError(ValueError): ...
class SolverError(RuntimeError): ...
class InternalError(Exception): ...

_F = npt.NDArray[np.float64]

@final
class CoreModel:
    """A validated core model (immutable)."""

    @staticmethod
    def from_json(text: str) -> CoreModel: ...
    def with_paths(self, changes: dict[str, Any]) -> CoreModel: ...
    def replace(self, path: str, value: Any) -> CoreModel: ...
    def rigid_reference(self) -> CoreModel: ...
    def get(self, path: str) -> Any: ...
    def to_json(self) -> str: ...
    @property
    def warnings(self) -> list[str]: ...
    def __eq__(self, value: object, /) -> bool: ...
    def __hash__(self) -> int: ...
    def __reduce__(self) -> tuple[Any, tuple[str]]: ...

def fields() -> list[dict[str, Any]]: ...
def field(path: str) -> dict[str, Any]: ...
def check_field(path: str, value: Any) -> None: ...
def _panic_for_tests() -> None: ...
def adams_scaling() -> list[tuple[str, float]]: ...
def bejan_marden(
    body_radius: float, body_density: float, viscosity: float, density: float
) -> tuple[float, float, float]: ...
def continue_branch_json(
    text: str | CoreModel,
    param: str,
    start: float,
    stop: float,
    max_points: int = 2000,
    max_step: float = 0.02,
    guess: list[float] | None = None,
) -> str: ...
def design_quantities(
    wavelength: float,
    amplitude: float,
    filament_radius: float,
    body_radius: float,
    viscosity: float,
    density: float,
    n_links: int,
) -> dict[str, float]: ...
def helix_resistance(
    *,
    wavelength: float,
    amplitude: float,
    filament_radius: float,
    axial_length: float,
    viscosity: float = 1.0e-3,
    hydrodynamics: str = "stokeslet",
    handedness: str = "right",
    points_per_epsilon: float = 2.0,
    epsilon_factor: float | None = None,
    walls: Any = ...,
    shaft_length: float = 0.0,
    shaft_radius: float | None = None,
    container_radius: float | None = None,
) -> dict[str, Any]: ...
def lighthill(
    omega: _F,
    *,
    wavelength: float,
    amplitude: float,
    filament_radius: float,
    body_radius: float,
    viscosity: float,
    density: float,
    waves: float = 1.0,
    handedness: str = "right",
    chi: float = ...,
) -> dict[str, _F]: ...
def lighthill_a1(alpha: float) -> float: ...
def max_body_diameter(
    viscosity: float, density: float, body_lengths_per_second: float
) -> float: ...
def motor_speed_to_omega(motor_rpm: float, gear_ratio: float, omega_ratio: float) -> float: ...
def normalise_model(text: str) -> str: ...
def omega_max(
    wavelength: float, amplitude: float, filament_radius: float, viscosity: float, density: float
) -> float: ...
def pi_groups(
    viscosity: float, density: float, omega: float, length: float, force: float, torque: float
) -> tuple[float, float, float]: ...
def preset(name: str) -> str: ...
def preset_names() -> list[str]: ...
def rft(
    omega: _F,
    *,
    dof: int,
    wavelength: float,
    amplitude: float,
    filament_radius: float,
    body_radius: float,
    viscosity: float,
    density: float,
    waves: float = 1.0,
    coefficients: str = "lighthill",
    gamma: float | None = None,
    tangential_drag: float | None = None,
    normal_drag: float | None = None,
    handedness: str = "right",
    eukaryotic: bool = False,
) -> dict[str, _F]: ...
def rft_matrix(
    *,
    wavelength: float,
    amplitude: float,
    filament_radius: float,
    viscosity: float,
    density: float = 1000.0,
    waves: float = 1.0,
    coefficients: str = "lighthill",
    gamma: float | None = None,
    tangential_drag: float | None = None,
    normal_drag: float | None = None,
    handedness: str = "right",
) -> dict[str, float]: ...
def rotating_frame_rates(text: str | CoreModel, joint_angles: list[float]) -> list[float]: ...
def run_point_overrides(
    mode: str, base: str, overrides: list[str], threads: int
) -> list[dict[str, Any]]: ...
def run_point_columns(
    mode: str,
    dof: int,
    base: str,
    points: int,
    overrides: list[tuple[str, Any]],
    rejected: list[tuple[int, str]],
    threads: int,
    cancel: BatchCancel | None = None,
    progress: BatchProgress | None = None,
) -> dict[str, Any]: ...

@final
class BatchCancel:
    def __init__(self) -> None: ...
    def cancel(self) -> None: ...
    @property
    def cancelled(self) -> bool: ...

@final
class BatchProgress:
    def __init__(self) -> None: ...
    @property
    def done(self) -> int: ...

def output_columns(mode: str, dof: int) -> list[tuple[str, str, str]]: ...
def point_modes() -> list[tuple[str, list[int]]]: ...
def units() -> list[tuple[str, str]]: ...
def continuation_parameters() -> list[str]: ...
def similitude(
    scale: float, viscosity_a: float, density_a: float, viscosity_b: float, density_b: float
) -> tuple[float, float, float]: ...
def simulate(text: str | CoreModel) -> dict[str, Any]: ...
def steady(text: str | CoreModel, guess: list[float] | None = None) -> str: ...
def steady_state(
    model: str | CoreModel,
    guess: list[float] | None = None,
    sensitivities: list[str] | None = None,
    full_spectrum: bool = False,
) -> dict[str, Any]: ...
def zero_thrust_speed_ratio(pitch_angle: float, drag_ratio: float) -> float: ...
