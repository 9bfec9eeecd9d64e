"""The validation page (`flagellum validate`): every reference the project checks itself against,
computed afresh, one row each: the case, its source, the model level, the value flagellum gives,
the reference value and the relative error.

Sections:

* **analytic** — resistive-force theory with Lighthill's coefficients on the reference helix
  against the thesis's own RFT results (§4.1.3; SPEC §10): the coefficients of ω/π.
* **ADAMS** — the lumped-link simulator's thesis presets (centroid Cox drag, the thesis's model)
  against the thesis's ADAMS fits (Table A.5) and steady joint deflections (Tables A.2–A.4).
* **bench** — the three 20× bench tails (presets ``bench-rigid``, ``bench-flex-cyl``,
  ``bench-flex-rec``: Shell Tellus 100, container walls, gravity; transients), converted to the
  small system by similitude (thesis §5.1), against the fits of the measured thrust (Table B.1,
  whose average scatter is 4.7 %, 13.3 % and 13.6 %), at each model level: centroid Cox (the
  presets' default), integrated Lighthill and, not with ``quick``, regularized Stokeslets with
  the walls' images and gravity (the held body apart from the tail, in its exact-sphere block),
  the same with the body's surface coupled to the tail (``couple_body``; at 2π and 5π, each
  transient of a flexible tail taking 1–2 minutes), and the flexible tails with their inertia.
  The rectangular tail also at both local levels with the ribbon drag section
  (``drag.section = "ribbon"``: the drag of its 2.5 × 1.25 mm section's slender-body equivalent
  radius, 1.093 mm, instead of the preset's 1.2 mm cylinder of equal surface area;
  docs/model.md), its springs the same.

* **convergence** — thrust, motor torque, the taper effect (the thrust change from taper −0.5 to
  +0.5) and the stiffness effect (the thrust change with springs twice as stiff) at ω = 4π
  against the number of links N, per drag law, each against the finest chain that law takes:
  whether a design conclusion survives refinement. On the thesis tail and (not with ``quick``)
  on the bench's cylindrical silicone filament in free space, whose springs follow each link's
  own section (E·I/L), so that a taper changes stiffness and drag at once.
* **rotating rod** — a straight elastic rod clamped at 30° to the motor axis and turned in a
  viscous fluid (``python/flagellum/data/rotating-rod.toml``, reduced units: length, bending
  stiffness A and viscosity 1, so a torque is τL/A and a rate ωμL⁴/A; Lighthill drag, universal
  joints). Driven at a torque its branch is S-shaped (docs/drive.md): the rows check that the
  torque branch's folds are the extrema of the torque–rate curve of a rate drive (two drives, one
  curve), and how the fold torques, the loop width and the rate jump at the upper fold converge
  in N, each against the finest chain. The published experiments on this set-up (Qian, Powers &
  Breuer, PRL 100, 078101, 2008; Coq et al., Phys. Fluids 20, 051703, 2008) could not be
  compared number by number: the rod, fluid and tilt they used and their measured critical torque
  and forces are not in any source this project could read (their abstracts only). What the
  abstracts report — an abrupt rise of the rate at a critical torque as the rod forms a helix
  with a much larger propulsive force, an unstable branch of the force–torque relation — the
  model shows (the force ratio across the jump is a row).
* **held-out** (not with ``quick``) — the two flexible tails are the same silicone: its Young's
  modulus calibrated on one tail (``flagellum.calibrate`` on the Table B.1 fit at 2π…7π, σ the
  fit's average scatter) predicts the other; calibrated on 2π…4π it predicts 5π…7π; at each
  local model level, with the filament's inertia (``inertia = true``, centroid Cox drag as in
  the presets) and with regularized Stokeslets (walls, gravity; the transients of a prediction
  run in parallel, about 5 s each). The rectangular tail's springs are E·I/L at E = 2.6 MPa in
  its preset, so its fitted stiffness scale times 2.6 MPa is its modulus; it is calibrated also
  with the ribbon drag section (then its section law's modulus itself). The Stokeslet level's
  calibrated models are run once more with the body's surface coupled (at 2π and 5π): the body
  is left out of the fit itself because a transient with it costs 1–2 minutes, and a
  calibration needs about a hundred.

The bench references are fits to the measured points, not the points themselves; the thesis
does not list its tested speeds, so the rows are at multiples of π across the fitted range
(π…7π; from 2π for the cylindrical tail, whose fitted parabola crosses zero near π).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from flagellum.errors import SolverError, ValidityWarning

__all__ = ["ValidationRow", "validation_rows", "write_page"]


@dataclass(frozen=True)
class ValidationRow:
    """One validation case: ``value`` (flagellum) against ``reference``, ``error`` =
    (value − reference)/|reference| (None without a reference value)."""

    section: str
    case: str
    source: str
    level: str
    quantity: str
    unit: str
    value: float | None
    reference: float
    note: str = ""

    @property
    def error(self) -> float | None:
        if self.value is None or self.reference == 0 or not math.isfinite(self.value):
            return None
        return (self.value - self.reference) / abs(self.reference)


def _fit(coefficients: tuple[float, ...], omega: float) -> float:
    """A thesis fit in powers of ω/π (constant first)."""
    x = omega / math.pi
    return float(sum(c * x**k for k, c in enumerate(coefficients)))


def _analytic() -> list[ValidationRow]:
    import flagellum
    from flagellum.design import Helix

    rows = []
    refs0 = {"propulsive_force": (6.43e-9, "N"), "motor_torque": (1.59e-11, "N*m")}
    refs2 = {
        "swimming_speed": (1.01e-4, "m/s"),
        "body_rotation_rate": (1.91, "rad/s"),
        "propulsive_force": (9.53e-10, "N"),
        "motor_torque": (6.00e-12, "N*m"),
    }
    for dof, refs in ((0, refs0), (2, refs2)):
        r = flagellum.rft(np.array([math.pi]), dof=dof, helix=Helix())
        for q, (ref, unit) in refs.items():
            rows.append(
                ValidationRow(
                    "analytic",
                    f"RFT, reference helix, {dof} DOF, ω = π",
                    "thesis §4.1.3",
                    "RFT (Lighthill coefficients)",
                    q,
                    unit,
                    float(r.columns[q][0]),
                    ref,
                )
            )
    return rows


def _adams(quick: bool) -> list[ValidationRow]:
    import flagellum
    from flagellum.plots import thesis as t

    rows = []
    omegas = (2 * math.pi,) if quick else (2 * math.pi, 4 * math.pi)
    for line in t.LINES:
        if line.source not in ("ADAMS flexible", "ADAMS 6 DOF"):
            continue
        for w in omegas:
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ValidityWarning)
                s = flagellum.steady("thesis-flex", omega=w, dof=line.dof)
            value = getattr(s, line.quantity)
            rows.append(
                ValidationRow(
                    "ADAMS",
                    f"thesis-flex, {line.dof} DOF, ω = {w / math.pi:g}π",
                    line.table,
                    "local Cox (centroid)",
                    line.quantity,
                    _unit(line.quantity),
                    None if value is None else float(value),
                    _fit(line.coefficients, w),
                )
            )
    for dof, angles in t.JOINT_ANGLES_DEG.items():
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ValidityWarning)
            s = flagellum.steady("thesis-flex", omega=2 * math.pi, dof=dof)
        ours = np.degrees(np.abs(np.array(s.joint_angles[: len(angles)])))
        rows.append(
            ValidationRow(
                "ADAMS",
                f"thesis-flex, {dof} DOF, ω = 2π, mean joint deflection",
                t.JOINT_ANGLE_TABLES[dof],
                "local Cox (centroid)",
                "joint_angles",
                "deg",
                float(np.mean(ours)),
                float(np.mean(angles)),
                note=f"RMS joint-by-joint difference {float(np.sqrt(np.mean((ours - np.array(angles)) ** 2))):.2f}°",
            )
        )
    return rows


def _unit(quantity: str) -> str:
    from flagellum._tables import unit_of

    return unit_of(quantity)


_BENCH = (
    ("bench-rigid", "experiment rigid"),
    ("bench-flex-cyl", "experiment Flex Tail: Cyl"),
    ("bench-flex-rec", "experiment Flex Tail: Rec"),
)

_LEVELS: dict[str, Callable[[Any], Any]] = {
    "local Cox (centroid)": lambda m: m,
    "Lighthill (integrated)": lambda m: m.replace(
        {"drag.law": "lighthill", "drag.application": "integrated"}
    ),
}


def _on_ribbon(make: Callable[[Any], Any]) -> Callable[[Any], Any]:
    """The level ``make`` applied to the rectangular tail's ribbon variant."""
    return lambda m: make(ribbon_variant(m))


STOKESLETS = "Stokeslets (walls, gravity)"
"""The nonlocal level of the bench rows: regularized Stokeslets with the presets' wall images
and gravity; the held body keeps its own exact-sphere block, apart from the tail."""

BODY_COUPLED = "Stokeslets (walls, gravity, body coupled)"
"""The same with the body's surface in the tail's resistance (``couple_body``): its no-slip
surface acts on the tail. A transient of a flexible bench tail takes 1–2 minutes this way."""

BODY_RATES = (2.0, 5.0)
"""The rates (small system, × π) of the body-coupled bench rows."""


def _bench_levels(preset: str, quick: bool) -> dict[str, Callable[[Any], Any]]:
    """The model levels of a bench tail's rows."""
    levels = dict(_LEVELS)
    if preset == "bench-flex-rec":
        for name, make_level in _LEVELS.items():
            levels[f"{name}, ribbon section"] = _on_ribbon(make_level)
    if not quick:
        levels[STOKESLETS] = lambda m: m.replace({"hydrodynamics": "stokeslet"})
        levels[BODY_COUPLED] = lambda m: m.replace(
            {"hydrodynamics": "stokeslet", "couple_body": True}
        )
        if preset != "bench-rigid":
            levels["local Cox with inertia"] = lambda m: m.replace({"inertia": True})
    return levels


def _bench(quick: bool) -> list[ValidationRow]:
    import flagellum
    from flagellum.plots import thesis as t
    from flagellum.plots.curves import _small_system

    rows = []
    omega = math.pi * np.array([2.0, 5.0] if quick else [1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0])
    for preset, source in _BENCH:
        line = next(ln for ln in t.LINES if ln.source == source)
        base = flagellum.Model.preset(preset)
        w_ratio, f_ratio, _ = _small_system(base)
        # the cylindrical tail's parabola crosses zero near ω = π (−3.6e-11 N there): no
        # reference below 2π
        rates = omega[omega >= 2 * math.pi - 1e-9] if preset == "bench-flex-cyl" else omega
        for level, make in _bench_levels(preset, quick).items():
            at = rates
            if level == BODY_COUPLED:
                at = np.array(
                    [w for w in rates if any(abs(w - k * math.pi) < 1e-9 for k in BODY_RATES)]
                )
            try:
                m = make(base)
            except flagellum.InvalidParameterError as err:
                rows.append(
                    ValidationRow(
                        "bench",
                        preset,
                        line.table,
                        level,
                        "propulsive_force",
                        "N",
                        None,
                        0.0,
                        str(err),
                    )
                )
                continue
            # the bench presets have walls and gravity: transients, one batch per level
            forces = _predict(m, at * w_ratio)
            for w, f in zip(at, forces):
                rows.append(
                    ValidationRow(
                        "bench",
                        f"{preset}, 0 DOF, ω = {w / math.pi:g}π (small system)",
                        f"{line.table} (fit of the measured thrust)",
                        level,
                        "propulsive_force",
                        "N",
                        None if f is None or not math.isfinite(f) else f / f_ratio,
                        _fit(line.coefficients, float(w)),
                    )
                )
    return rows


E_NOMINAL = 2.6e6
"""Young's modulus of the bench's Dow Corning 3112 silicone as the thesis assumes it [Pa]
(thesis §4.2.1 and §5.4, after Ngai et al.): the rectangular tail's joint springs are
k = E·I/L with it."""

_SCATTER = {"bench-flex-cyl": 0.133, "bench-flex-rec": 0.136}
"""The average scatter of the measured thrust about the Table B.1 fits (the σ of a data row)."""


def bench_data(preset: str, omega_small: Any) -> dict[str, np.ndarray]:
    """The Table B.1 fit of a flexible bench tail as calibration data on the preset's own scale:
    ``omega`` and ``propulsive_force`` converted from the small system by similitude, and
    ``propulsive_force_sigma`` the fit's average scatter (13.3 %, 13.6 %) of each value. These are
    the fits evaluated at the given rates, not measured points."""
    import flagellum
    from flagellum.plots import thesis as t
    from flagellum.plots.curves import _small_system

    source = dict(_BENCH)[preset]
    line = next(ln for ln in t.LINES if ln.source == source)
    w_ratio, f_ratio, _ = _small_system(flagellum.Model.preset(preset))
    w = np.asarray(omega_small, dtype=float)
    f = np.array([_fit(line.coefficients, float(x)) for x in w]) * f_ratio
    return {
        "omega": w * w_ratio,
        "propulsive_force": f,
        "propulsive_force_sigma": _SCATTER[preset] * np.abs(f),
    }


BENCH_SPEEDS: dict[str, tuple[float, ...]] = {
    "bench-flex-cyl": tuple(float(x) for x in np.linspace(2.0, 7.0, 9)),
    "bench-flex-rec": tuple(float(x) for x in np.linspace(1.0, 7.0, 7)),
}
"""The rates (small system, × π) of the packaged bench datasets: as many as the thesis tested
(§5.4: 9 speeds for the cylindrical tail, 7 for the rectangular one), evenly over the range of
the validation rows, because the thesis does not list the speeds themselves."""


def bench_dataset_table(preset: str) -> str:
    """The packaged dataset of a flexible bench tail as CSV text: :func:`bench_data` at
    :data:`BENCH_SPEEDS` (bench scale; the Table B.1 fit evaluated there, σ its average
    scatter; fits, not measured points)."""
    data = bench_data(preset, math.pi * np.array(BENCH_SPEEDS[preset]))
    names = ("omega", "propulsive_force", "propulsive_force_sigma")
    lines = [",".join(names)]
    lines += [",".join(repr(float(data[n][i])) for n in names) for i in range(len(data["omega"]))]
    return "\n".join(lines) + "\n"


def _modulus_path(preset: str) -> tuple[str, float]:
    """The fitted field of a tail and the factor from its value to Young's modulus [Pa]: the
    cylindrical tail's section modulus itself; the rectangular tail's stiffness scale, its
    springs being E·I/L at E_NOMINAL."""
    if preset == "bench-flex-cyl":
        return "tail.stiffness.youngs_modulus", 1.0
    return "tail.stiffness_scale", E_NOMINAL


def _predict(model: Any, omega: Any) -> list[float | None]:
    """The propulsive force [N] of a transient of ``model`` at each rate of ``omega`` (one batch on
    every core); None where a run did not reach its end."""
    from flagellum.calibration import transient_rows
    from flagellum.simulation import FINISHED_STATUSES

    rows = transient_rows(model, [{"drive.omega": float(w)} for w in omega])
    return [r["propulsive_force"] if r["status"] in FINISHED_STATUSES else None for r in rows]


@dataclass(frozen=True)
class _Tail:
    """A flexible bench tail of the held-out study: its label, preset, the change that makes it
    (the ribbon variant), the fitted field and the factor from that field to E [Pa]."""

    label: str
    preset: str
    make: Callable[[Any], Any]
    path: str
    factor: float


def _same(m: Any) -> Any:
    """The tail as its preset has it."""
    return m


def _heldout_tails() -> tuple[_Tail, ...]:
    cyl_path, cyl_factor = _modulus_path("bench-flex-cyl")
    rec_path, rec_factor = _modulus_path("bench-flex-rec")
    return (
        _Tail("bench-flex-cyl", "bench-flex-cyl", _same, cyl_path, cyl_factor),
        _Tail("bench-flex-rec", "bench-flex-rec", _same, rec_path, rec_factor),
        _Tail(
            "bench-flex-rec (ribbon section)",
            "bench-flex-rec",
            ribbon_variant,
            "tail.stiffness.youngs_modulus",
            1.0,
        ),
    )


HELDOUT_LEVELS: dict[str, Callable[[Any], Any]] = {
    **_LEVELS,
    "local Cox with inertia": lambda m: m.replace({"inertia": True}),
    STOKESLETS: lambda m: m.replace({"hydrodynamics": "stokeslet"}),
}
"""The model levels of the held-out study: the two local levels, the filament's inertia (with
the presets' centroid Cox drag, as in the bench rows) and regularized Stokeslets with the walls
and gravity. At the Stokeslet level the calibrated model is also run with the body coupled
(:data:`BODY_COUPLED`, at :data:`BODY_RATES`): what the body's surface changes in the fit."""


def _heldout(progress: Callable[[str], None] | None) -> list[ValidationRow]:
    """The silicone's modulus calibrated on one flexible tail predicts the other; and on the
    low half of the rates, the high half. Each level of HELDOUT_LEVELS; the rectangular tail
    also with the ribbon drag section."""
    import flagellum
    from flagellum.calibration import calibrate

    rows: list[ValidationRow] = []
    low = math.pi * np.array([2.0, 3.0, 4.0])
    high = math.pi * np.array([5.0, 6.0, 7.0])
    every = np.concatenate([low, high])
    tails = _heldout_tails()
    for level, make in HELDOUT_LEVELS.items():
        fitted: dict[str, float] = {}
        for tail in tails:
            path, factor = tail.path, tail.factor
            model = make(tail.make(flagellum.Model.preset(tail.preset)))
            t0 = time.perf_counter()
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", ValidityWarning)
                cal = calibrate(model, bench_data(tail.preset, every), fit=[path])
                half = calibrate(model, bench_data(tail.preset, low), fit=[path])
            err = cal.standard_errors[path]
            fitted[tail.label] = cal.parameters[path] * factor
            note = (
                f"± {err * factor:.2g} Pa, χ²/dof {cal.chi2_dof:.3g}; reference: the nominal 2.6 MPa"
                if err is not None and cal.chi2_dof is not None
                else "not identifiable"
            )
            rows.append(
                ValidationRow(
                    "held-out",
                    f"{tail.label}: E calibrated on 2π…7π",
                    "Table B.1",
                    level,
                    "youngs_modulus",
                    "Pa",
                    fitted[tail.label],
                    E_NOMINAL,
                    note=note,
                )
            )
            data = bench_data(tail.preset, high)
            predictions = _predict(half.model, data["omega"])
            for w, f, predicted in zip(data["omega"], data["propulsive_force"], predictions):
                rows.append(
                    ValidationRow(
                        "held-out",
                        f"{tail.label}: calibrated on 2π…4π, predicted at ω = {w:.3g} rad/s (bench)",
                        "Table B.1",
                        level,
                        "propulsive_force",
                        "N",
                        predicted,
                        float(f),
                        note=f"E = {half.parameters[path] * factor:.3g} Pa",
                    )
                )
            if level == STOKESLETS and tail.make is _same:
                data = bench_data(tail.preset, math.pi * np.array(BODY_RATES))
                coupled = cal.model.replace({"couple_body": True})
                predictions = _predict(coupled, data["omega"])
                for w, f, predicted in zip(data["omega"], data["propulsive_force"], predictions):
                    rows.append(
                        ValidationRow(
                            "held-out",
                            f"{tail.label}: E calibrated on 2π…7π without the body's surface, "
                            f"predicted with the body coupled at ω = {w:.3g} rad/s (bench)",
                            "Table B.1",
                            BODY_COUPLED,
                            "propulsive_force",
                            "N",
                            predicted,
                            float(f),
                            note=f"E = {fitted[tail.label]:.3g} Pa",
                        )
                    )
            if progress is not None:
                progress(f"held-out {tail.label}, {level}: {time.perf_counter() - t0:.1f} s")
        cyl, rec, ribbon = tails
        for tail, other in ((cyl, rec), (rec, cyl), (cyl, ribbon), (ribbon, cyl)):
            model = make(tail.make(flagellum.Model.preset(tail.preset))).replace(
                {tail.path: fitted[other.label] / tail.factor}
            )
            data = bench_data(tail.preset, every)
            predictions = _predict(model, data["omega"])
            for w, f, predicted in zip(data["omega"], data["propulsive_force"], predictions):
                rows.append(
                    ValidationRow(
                        "held-out",
                        f"{tail.label} with E from {other.label}, ω = {w:.3g} rad/s (bench)",
                        "Table B.1",
                        level,
                        "propulsive_force",
                        "N",
                        predicted,
                        float(f),
                        note=f"E = {fitted[other.label]:.3g} Pa",
                    )
                )
    return rows


@dataclass(frozen=True)
class _Filament:
    """A tail of the convergence rows: its label (the case's prefix), the model at ω and the
    number of links, and the change whose thrust ratio is its "stiffness effect"."""

    label: str
    model: Callable[[], Any]
    stiffer: dict[str, Any]


def _filaments() -> tuple[_Filament, ...]:
    import flagellum

    def thesis() -> Any:
        return flagellum.Model.preset("thesis-flex").replace({"drive.omega": 4 * math.pi})

    def section() -> Any:
        # the bench's cylindrical silicone filament (springs E·I/L of each link's own section, so
        # a taper changes stiffness and drag at once) in free space, at the bench rate of 4π
        m = flagellum.Model.preset("bench-flex-cyl").replace({"walls": [], "gravity": None})
        from flagellum.plots.curves import _small_system

        return m.replace({"drive.omega": 4 * math.pi * _small_system(m)[0]})

    return (
        _Filament("thesis-flex, 0 DOF, ω = 4π", thesis, {"tail.stiffness_scale": 2.0}),
        _Filament(
            "bench-flex-cyl in free space (E·I/L springs), 0 DOF, ω = 4π (small system)",
            section,
            {"tail.stiffness.youngs_modulus": 2 * E_NOMINAL},
        ),
    )


def _convergence(quick: bool) -> list[ValidationRow]:
    """Thrust, torque, the taper effect (the thrust change from taper −0.5 to +0.5) and the
    stiffness effect (the thrust change when the springs are twice as stiff, at taper −0.5)
    against the number of links, per drag law, on the thesis tail and on a filament whose
    springs follow its section (E·I/L: a taper changes stiffness and drag at once): each value
    against that of the finest chain the law can take (the error column is then the distance
    from it). Cox's coefficients need slender links (L/a > 2.24 to be positive, > 10 to be
    trusted), so its chain stops early and its thrust changes sign with N."""
    import flagellum

    rows: list[ValidationRow] = []
    counts = (8, 16, 32) if quick else (8, 12, 16, 24, 32, 48, 64)
    laws: dict[str, dict[str, Any]] = {
        "local Cox (centroid)": {"drag.law": "cox", "drag.application": "centroid"},
        "Lighthill (integrated)": {"drag.law": "lighthill", "drag.application": "integrated"},
    }
    if not quick:
        laws["Stokeslets"] = {"hydrodynamics": "stokeslet"}
    quantities = (
        ("propulsive_force", "N", ", taper −0.5"),
        ("motor_torque", "N*m", ", taper −0.5"),
        ("taper_effect", "1", ", thrust change taper −0.5 → +0.5"),
        ("stiffness_effect", "1", ", thrust change with springs twice as stiff"),
    )
    for filament in _filaments() if not quick else _filaments()[:1]:
        base = filament.model()
        for level, changes in laws.items():
            results: dict[int, dict[str, float] | str] = {}
            for n in counts:
                if level == "Stokeslets" and n > 32:
                    continue
                try:
                    states = []
                    for extra in (
                        {"tail.taper": -0.5},
                        {"tail.taper": 0.5},
                        {"tail.taper": -0.5, **filament.stiffer},
                    ):
                        m = base.replace({**changes, "tail.n_links": n, **extra})
                        with warnings.catch_warnings():
                            warnings.simplefilter("ignore", ValidityWarning)
                            states.append(flagellum.steady(m))
                    f = [st.propulsive_force if st.converged else math.nan for st in states]
                    torque = states[0].motor_torque if states[0].converged else math.nan
                    results[n] = {
                        "propulsive_force": f[0],
                        "motor_torque": math.nan if torque is None else float(torque),
                        "taper_effect": f[1] / f[0] - 1 if f[0] else math.nan,
                        "stiffness_effect": f[2] / f[0] - 1 if f[0] else math.nan,
                    }
                except flagellum.InvalidParameterError as err:
                    results[n] = str(err).split(": expected")[0]
            valid = [n for n, r in results.items() if not isinstance(r, str)]
            if not valid:
                continue
            finest = max(valid)
            ref = results[finest]
            assert not isinstance(ref, str)
            for n, r in results.items():
                case = f"{filament.label}, N = {n}"
                source = f"the same law at N = {finest}"
                if isinstance(r, str):
                    rows.append(
                        ValidationRow(
                            "convergence",
                            case,
                            source,
                            level,
                            "propulsive_force",
                            "N",
                            None,
                            ref["propulsive_force"],
                            note=r,
                        )
                    )
                    continue
                for quantity, unit, suffix in quantities:
                    value = r[quantity]
                    rows.append(
                        ValidationRow(
                            "convergence",
                            case + suffix,
                            source,
                            level,
                            quantity,
                            unit,
                            value if math.isfinite(value) else None,
                            ref[quantity],
                        )
                    )
    return rows


ROD_MODEL = Path(__file__).parent / "data" / "rotating-rod.toml"
"""The rotating rod of the validation page (reduced units; see the file's comments)."""


def _vertex(x: np.ndarray, y: np.ndarray, i: int) -> tuple[float, float]:
    """The vertex (x*, y*) of the parabola through points i − 1, i, i + 1 (x monotonic)."""
    x0, x1, x2 = x[i - 1 : i + 2]
    y0, y1, y2 = y[i - 1 : i + 2]
    d1 = (y1 - y0) / (x1 - x0)
    d2 = ((y2 - y1) / (x2 - x1) - d1) / (x2 - x0)
    xv = 0.5 * (x0 + x1) - d1 / (2 * d2)
    return float(xv), float(y0 + d1 * (xv - x0) + d2 * (xv - x0) * (xv - x1))


def _rod_case(n: int) -> dict[str, float]:
    """Fold torques of the rod's torque branch, the extrema of its rate branch's T(ω), the rate
    jump and the force ratio at the upper fold, at N links."""
    import flagellum

    base = flagellum.Model.load(ROD_MODEL).replace({"drag.law": "lighthill", "tail.n_links": n})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        rate = flagellum.continuation(
            base, param="drive.omega", start=1.0, stop=200.0, max_step=0.004
        )
        torque_model = base.replace({"drive.mode": "torque", "drive.torque": 0.1})
        branch = flagellum.continuation(
            torque_model, param="drive.torque", start=0.1, stop=1.0, max_step=0.01
        )
    w = np.asarray(rate.values, dtype=float)
    t = np.array([s.motor_torque for s in rate.states])
    d = np.sign(np.diff(t))
    turns = [i for i in range(1, len(d)) if d[i] != d[i - 1]]
    if len(turns) < 2 or len(branch.folds) < 2:
        raise SolverError(
            f"the rod at N = {n} has no S-shaped branch (turns {turns}, folds {branch.folds})"
        )
    (w_max, t_max), (w_min, t_min) = _vertex(w, t, turns[0]), _vertex(w, t, turns[1])
    upper, lower = branch.folds[0], branch.folds[1]
    # the far (fast) branch at the upper fold torque: after the second fold, where T passes `upper`
    p = np.asarray(branch.values, dtype=float)
    rates = np.array([s.motor_rate for s in branch.states])
    forces = np.array([s.propulsive_force for s in branch.states])
    second = int(np.nonzero(branch.fold)[0][1])
    after = np.arange(second, len(p))
    j = after[np.searchsorted(p[after], upper)]
    f = (upper - p[j - 1]) / (p[j] - p[j - 1])
    fast_rate = rates[j - 1] + f * (rates[j] - rates[j - 1])
    fast_force = forces[j - 1] + f * (forces[j] - forces[j - 1])
    first = int(np.nonzero(branch.fold)[0][0])
    slow_force = float(np.interp(w_max, rates[: first + 1], forces[: first + 1]))
    return {
        "upper": upper,
        "lower": lower,
        "t_max": t_max,
        "t_min": t_min,
        "w_max": w_max,
        "w_min": w_min,
        "jump": float(fast_rate / w_max),
        "force_ratio": float(fast_force / slow_force),
        "width": upper - lower,
    }


def _rotating_rod(quick: bool) -> list[ValidationRow]:
    counts = (16, 32) if quick else (16, 32, 64)
    cases = {n: _rod_case(n) for n in counts}
    finest = max(counts)
    rows: list[ValidationRow] = []
    level = "local Lighthill"
    for n, c in cases.items():
        case = f"rotating rod, 30°, N = {n}"
        for key, ref_key, quantity, note in (
            ("upper", "t_max", "upper fold torque τL/A", f"at ω = {c['w_max']:.4g} (ωμL⁴/A)"),
            ("lower", "t_min", "lower fold torque τL/A", f"at ω = {c['w_min']:.4g} (ωμL⁴/A)"),
        ):
            rows.append(
                ValidationRow(
                    "rotating rod",
                    case,
                    "the extremum of T(ω) of a rate drive, the same N",
                    level,
                    quantity,
                    "1",
                    c[key],
                    c[ref_key],
                    note=note,
                )
            )
    ref = cases[finest]
    for n, c in cases.items():
        case = f"rotating rod, 30°, N = {n}"
        for key, quantity, unit, note in (
            ("width", "loop width τL/A", "1", "upper − lower fold torque"),
            ("jump", "rate jump at the upper fold", "1", "fast-branch rate over the fold's rate"),
            (
                "force_ratio",
                "propulsive force ratio across the jump",
                "1",
                "helical over bent branch",
            ),
        ):
            rows.append(
                ValidationRow(
                    "rotating rod",
                    case,
                    f"the same at N = {finest}",
                    level,
                    quantity,
                    unit,
                    c[key],
                    ref[key],
                    note=note,
                )
            )
    return rows


RIBBON_SECTION = (2.5e-3, 1.25e-3)
"""Width and height of the rectangular bench tail's silicone section [m] (thesis §5.4)."""


def ribbon_variant(model: Any) -> Any:
    """The rectangular bench tail with its section given (``tail.stiffness`` a rectangular
    section law at E_NOMINAL, the same springs E·I/L with k₁ = 2k as the preset's linear law) and
    the drag of that section's equivalent radius (``drag.section = "ribbon"``, docs/model.md)
    instead of the 1.2 mm cylinder of equal surface area."""
    width, height = RIBBON_SECTION
    return model.replace(
        {
            "tail.stiffness": {
                "kind": "section",
                "youngs_modulus": E_NOMINAL,
                "poisson": 0.5,
                "section": {"kind": "rectangular", "width": width, "height": height},
                "first_joint_factor": 2.0,
            },
            "drag.section": "ribbon",
        }
    )


def validation_rows(
    quick: bool = False, progress: Callable[[str], None] | None = None
) -> list[ValidationRow]:
    """Every validation case, computed now (``quick``: a subset of rates and levels)."""
    out: list[ValidationRow] = []
    sections: list[tuple[str, Callable[[], list[ValidationRow]]]] = [
        ("analytic", _analytic),
        ("ADAMS", lambda: _adams(quick)),
        ("bench", lambda: _bench(quick)),
        ("convergence", lambda: _convergence(quick)),
        ("rotating rod", lambda: _rotating_rod(quick)),
    ]
    if not quick:
        sections.append(("held-out", lambda: _heldout(progress)))
    for name, make in sections:
        t0 = time.perf_counter()
        out += make()
        if progress is not None:
            progress(f"{name}: {time.perf_counter() - t0:.1f} s")
    return out


def _fmt(v: float | None) -> str:
    return "—" if v is None else f"{v:.4g}"


def write_page(
    directory: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None
) -> Path:
    """Compute every case and write ``validation.md`` (and its figure, when matplotlib is
    installed) into ``directory``; returns the page's path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    rows = validation_rows(quick, progress)
    lines = [
        "# Validation",
        "",
        "Generated by `flagellum validate"
        + (" --quick" if quick else "")
        + "`; do not edit by hand. Every row is computed afresh: the value flagellum gives, the "
        "reference and the relative error (value − reference)/|reference|.",
        "",
    ]
    from flagellum import validation as me

    lines += [me.__doc__.split("Sections:", 1)[1].strip(), ""] if me.__doc__ else []
    for section in dict.fromkeys(r.section for r in rows):
        lines += [
            f"## {section}",
            "",
            "| case | source | model level | quantity | flagellum | reference | error | note |",
        ]
        lines += ["|---|---|---|---|---|---|---|---|"]
        for r in rows:
            if r.section != section:
                continue
            err = r.error
            lines.append(
                f"| {r.case} | {r.source} | {r.level} | {r.quantity} [{r.unit}] | {_fmt(r.value)} | "
                f"{_fmt(r.reference)} | {'—' if err is None else f'{100 * err:+.1f} %'} | {r.note} |"
            )
        lines.append("")
    bench = [r for r in rows if r.section == "bench" and r.error is not None]
    if bench:
        lines += [
            "## Bench summary",
            "",
            "| tail | model level | mean absolute error | worst error |",
            "|---|---|---|---|",
        ]
        for preset, _ in _BENCH:
            for level in dict.fromkeys(r.level for r in bench):
                errs = [
                    abs(r.error)
                    for r in bench
                    if r.case.startswith(preset + ",") and r.level == level and r.error is not None
                ]
                if errs:
                    lines.append(
                        f"| {preset} | {level} | {100 * np.mean(errs):.1f} % | {100 * max(errs):.1f} % |"
                    )
        lines.append("")
    figure = _figure(rows, d)
    if figure is not None:
        lines += [
            "![Bench thrust at each model level against the fits of the measurements]("
            + figure
            + ")",
            "",
        ]
    if any(r.section == "rotating rod" for r in rows):
        rod = _rod_figure(d, 32)
        if rod is not None:
            lines += [
                "![The rotating rod's torque branch: the rate and the propulsive force jump at the "
                "upper fold and fall back at the lower one](" + rod + ")",
                "",
            ]
    page = d / "validation.md"
    page.write_text("\n".join(lines))
    return page


def _figure(rows: list[ValidationRow], d: Path) -> str | None:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    from flagellum.plots import thesis as t

    fig, axes = plt.subplots(1, 3, figsize=(14, 4.2))
    for ax, (preset, source) in zip(axes, _BENCH):
        line = next(ln for ln in t.LINES if ln.source == source)
        w = np.linspace(math.pi, 7 * math.pi, 50)
        ax.plot(
            w / math.pi,
            [_fit(line.coefficients, x) * 1e9 for x in w],
            "k--",
            label=f"{line.table} fit",
        )
        for k, level in enumerate(dict.fromkeys(r.level for r in rows if r.section == "bench")):
            pts = [
                r
                for r in rows
                if r.section == "bench" and r.case.startswith(preset + ",") and r.level == level
            ]
            if not pts or all(r.value is None for r in pts):
                continue
            xs = [float(r.case.split("ω = ")[1].split("π")[0]) for r in pts]
            ys = [np.nan if r.value is None else r.value * 1e9 for r in pts]
            ax.plot(xs, ys, "o-", color=f"C{k}", label=level)
        ax.set_title(preset)
        ax.set_xlabel("ω/π (small system)")
        ax.set_ylabel("propulsive force F_R0 [nN]")
        ax.grid(True, alpha=0.3)
        ax.legend(fontsize="x-small")
    return _save(fig, d, "validation-bench.png")


def _rod_figure(d: Path, n: int) -> str | None:
    """The rod's torque branch at N links: the rate and the propulsive force against the torque,
    stable solid, unstable dashed, folds marked; the jump and the return as arrows."""
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return None
    import flagellum

    m = flagellum.Model.load(ROD_MODEL).replace(
        {"drag.law": "lighthill", "tail.n_links": n, "drive.mode": "torque", "drive.torque": 0.1}
    )
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        b = flagellum.continuation(m, param="drive.torque", start=0.1, stop=1.0, max_step=0.01)
    p = np.asarray(b.values, dtype=float)
    stable = np.array([s.stable for s in b.states])
    series = {
        "motor rate ωμL⁴/A": np.array([s.motor_rate for s in b.states]),
        "propulsive force FL²/A": np.array([s.propulsive_force for s in b.states]),
    }
    fig, axes = plt.subplots(1, 2, figsize=(10, 4.2))
    for ax, (label, y) in zip(axes, series.items()):
        # runs of equal stability, each drawn as one line (stable solid, unstable dashed red)
        start = 0
        for k in range(1, len(p) + 1):
            if k == len(p) or stable[k] != stable[start]:
                sl = slice(max(start - 1, 0), k)
                if stable[start]:
                    ax.plot(p[sl], y[sl], "-", color="C0", lw=1.6)
                else:
                    ax.plot(p[sl], y[sl], "--", color="C3", lw=1.6)
                start = k
        for f in b.folds:
            ax.axvline(f, color="0.6", lw=0.8)
        ax.set_xlabel("motor torque τL/A")
        ax.set_ylabel(label)
        ax.set_yscale("log")
        ax.grid(True, alpha=0.3)
    axes[0].set_title(f"rotating rod, 30°, N = {n}: stable (blue), unstable (red dashed)")
    return _save(fig, d, "validation-rod.png")


def _save(fig: Any, d: Path, name: str) -> str:
    """Write `fig` to ``d/images/name`` and close it; the page's relative link."""
    import matplotlib.pyplot as plt

    fig.tight_layout()
    images = d / "images"
    images.mkdir(exist_ok=True)
    fig.savefig(images / name, dpi=110)
    plt.close(fig)
    return f"images/{name}"
