"""Units of the bench result columns, and Arrow tables that carry them.

Kept here rather than in :data:`flagellum._tables.UNITS` so the bench columns do not crowd the
package-wide table; :func:`bench_table` builds on :func:`flagellum._tables.arrow_table`.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import pyarrow as pa

from flagellum._tables import arrow_table, unit_of

BENCH_UNITS: dict[str, str] = {
    "mass": "kg",
    "net_force": "N",
    "load_cell_force": "N",
    "load_cell_force_standard_error": "N",
    "start_time": "s",
    "end_time": "s",
    "speed_setpoint_rpm": "rpm",
    "motor_speed_rpm": "rpm",
    "omega_bench": "rad/s",
    "time_a": "s",
    "time_b": "s",
    "time_c": "s",
    "time_d": "s",
    "load_cell_off_before": "N",
    "load_cell_on": "N",
    "load_cell_off_after": "N",
    "load_cell_off_before_standard_error": "N",
    "load_cell_on_standard_error": "N",
    "load_cell_off_after_standard_error": "N",
    "load_cell_step": "N",
    "bench_propulsive_force": "N",
    "bench_propulsive_force_uncertainty": "N",
    "propulsive_force_uncertainty": "N",
    "propulsive_force_random_uncertainty": "N",
    "propulsive_force_beam_uncertainty": "N",
    "propulsive_force_drift_uncertainty": "N",
    "propulsive_force_expanded_uncertainty": "N",
    "coverage_factor": "1",
    "effective_dof": "1",
    "step_significance": "1",
    "nominal_voltage": "V",
    "nominal_voltage_standard_error": "V",
    "motor_current": "A",
    "net_torque": "N*m",
    "baseline_torque": "N*m",
    "baseline_torque_uncertainty": "N*m",
    "bench_motor_torque": "N*m",
    "bench_motor_torque_uncertainty": "N*m",
    "motor_torque_uncertainty": "N*m",
    "motor_torque_expanded_uncertainty": "N*m",
    "measured": "",
    "reference": "",
    "difference": "",
    "relative_difference": "1",
    "measured_standard_error": "",
    "mean_abs_relative_error": "1",
    "max_abs_relative_error": "1",
    "residual_std": "",
    "r_squared": "1",
}
"""Units of bench columns (SI except the ``*_rpm`` motor speeds)."""


def bench_table(
    columns: Mapping[str, Any],
    metadata: Mapping[str, Any] | None = None,
    units: Mapping[str, str] | None = None,
) -> pa.Table:
    """:func:`flagellum._tables.arrow_table` with the bench units (and ``units`` overrides)."""
    table = arrow_table(columns, metadata)
    extra = dict(units or {})
    fields = []
    for f in table.schema:
        unit = extra.get(f.name) or unit_of(f.name) or BENCH_UNITS.get(f.name, "")
        fields.append(f.with_metadata({"unit": unit}))
    return table.cast(pa.schema(fields, metadata=table.schema.metadata))
