"""The design study: which buildable flexible tail keeps the rigid helix's thrust over the
operating range, computed afresh by ``flagellum design-study`` into ``docs/design.md``.

For each system (the thesis's reference micro-system in water, and the 20× bench tail of
silicone in oil) and each family of tails, `flagellum.optimize` searches the family's design
variables for the largest smallest thrust ratio over the rates, subject to a stable fixed point
and a helix error of at most 0.3 (`HELIX_ERROR_MAX`) at every rate. The best design of each
family is then checked: at ±30 % viscosity (robustness), free to swim at 2 DOF (its efficiency
against the rigid tail's), with regularized Stokeslets (the nonlocal model, for the thrust ratio
and the helix error), and on the bench, whose Stokes number reaches 0.1 at the top rates, with
the filament's inertia and added mass. A family without a feasible design is reported by the
design that came closest (the smallest worst-case helix error over every evaluation of every
start) and by the best thrust ratio among the designs the search visited: the evidence of the
bound, not a claim.

Model level: integrated Lighthill drag with N = 12 links, the level [limits.md](limits.md)
recommends for design questions (its thrust is within 0.3 % of N = 64 from N = 12 on, and the
taper effect has the sign and size of the Stokeslet model's; Cox's length-dependent coefficients
reverse the taper effect with N).
"""

from __future__ import annotations

import math
import time
import warnings
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from flagellum.errors import SolverError, ValidityWarning

__all__ = ["Family", "FamilyResult", "HELIX_ERROR_MAX", "families", "run_study", "write_page"]

HELIX_ERROR_MAX = 0.3
"""The helix-error bound of a design: the tail must form its helix (docs/design.md)."""

DESIGN_LEVEL: dict[str, Any] = {
    "tail.n_links": 12,
    "drag.law": "lighthill",
    "drag.application": "integrated",
}
"""The model level of the study (docs/limits.md, "Which model for which question")."""

STARTS = 4
"""Starts of each family's search: the base design and seeded uniform draws."""

VISCOSITY_FACTORS = (0.7, 1.3)
"""The robustness check: every rate at these factors on the fluid's viscosity."""


@dataclass(frozen=True)
class Family:
    """A family of tails: fixed changes to the system's base and the variables searched."""

    key: str
    title: str
    joint: str
    set: dict[str, Any]
    variables: dict[str, dict[str, Any]]
    buildable: bool = True


@dataclass(frozen=True)
class _System:
    key: str
    title: str
    base: str
    set: dict[str, Any]
    omega: tuple[float, ...]
    modulus: tuple[float, float]
    """Bounds of Young's modulus [Pa] (a manufacturable range at the system's scale)."""
    note: str


def _systems(quick: bool) -> list[_System]:
    import flagellum
    from flagellum.plots.curves import _small_system

    small = tuple(k * math.pi for k in ((2, 7) if quick else (2, 3, 4, 5, 6, 7)))
    w_ratio, _, _ = _small_system(flagellum.Model.preset("bench-flex-cyl"))
    out = [
        _System(
            "reference",
            "the reference micro-system (thesis-flex: λ = 5 mm, b = 0.5 mm, a = 60 µm, water)",
            "thesis-flex",
            {},
            small,
            (1.0e3, 1.0e7),
            "ω = 2π…7π rad/s; E from 1 kPa (soft hydrogels) to 10 MPa (stiff elastomers)",
        )
    ]
    if not quick:
        out.append(
            _System(
                "bench",
                "the 20× bench (bench-flex-cyl: silicone in oil, λ = 100 mm, a = 1.2 mm), free space",
                "bench-flex-cyl",
                {"walls": [], "gravity": [0.0, 0.0, 0.0]},
                tuple(w * w_ratio for w in small),
                (1.0e4, 1.0e8),
                f"the reference rates scaled by similitude (×{w_ratio:.4f}: ω = "
                f"{small[0] * w_ratio:.2f}…{small[-1] * w_ratio:.2f} rad/s); E from 10 kPa to "
                "100 MPa (silicones and polyurethanes); the tank's walls and gravity are left out "
                "of the search (a design property, not the tank's)",
            )
        )
    return out


def families(system: _System, quick: bool = False) -> list[Family]:
    """The families searched on ``system``."""
    low, high = system.modulus
    section = {
        "kind": "section",
        "youngs_modulus": math.sqrt(low * high),
        "section": {"kind": "circular"},
    }
    modulus = {"tail.stiffness.youngs_modulus": {"low": low, "high": high, "scale": "log"}}
    taper = {"tail.taper": {"low": -0.6, "high": 0.6}}
    profile = {"tail.taper_exponent": {"low": 0.3, "high": 4.0, "scale": "log"}}
    stop: dict[str, dict[str, Any]] = {
        # a stop of the same elastomer (a collar or a sleeve that closes): stiffening by geometry,
        # up to a hundredfold
        "tail.stiffness.stiff_ratio": {"low": 1.0, "high": 100.0, "scale": "log"},
        "tail.stiffness.switch_fraction": {"low": 0.3, "high": 1.5},
    }
    out: list[Family] = []
    if system.key == "reference":
        out.append(
            Family(
                "thesis",
                "the thesis's tuned springs (odd-power, Table 4.1), scaled, with taper",
                "revolute",
                {},
                {"tail.stiffness_scale": {"low": 0.3, "high": 3.0, "scale": "log"}, **taper},
                buildable=False,
            )
        )
    joints = ("revolute",) if quick else ("revolute", "universal")
    for joint in joints:
        out.append(
            Family(
                f"single-{joint}",
                f"one material, straight, tapered ({joint} joints)",
                joint,
                {"tail.stiffness": section, "tail.joint": joint},
                {**modulus, **taper},
            )
        )
    if quick:
        return out
    out.append(
        Family(
            "profile-revolute",
            "one material, a power-law radius profile (revolute joints)",
            "revolute",
            {"tail.stiffness": section, "tail.joint": "revolute"},
            {**modulus, **taper, **profile},
        )
    )
    for joint in ("revolute", "universal"):
        # with universal joints the stop acts on each bending axis alone: a square stop, not a
        # round one
        out.append(
            Family(
                f"stop-{joint}",
                "one material with a stiffening stop at a fraction of the design angle "
                f"({joint} joints{', a stop per bending axis' if joint == 'universal' else ''})",
                joint,
                {"tail.stiffness": section, "tail.joint": joint},
                {**modulus, **taper, **stop},
            )
        )
    return out


@dataclass
class FamilyResult:
    """One family's search on one system and the checks of its best (or closest) design."""

    system: str
    family: Family
    result: Any
    """The :class:`flagellum.search.OptimizeResult`."""
    design: dict[str, float]
    """The variables of the design checked: the best feasible one, else the closest."""
    closest_helix_error: float | None
    """The smallest worst-case helix error over every evaluation."""
    best_visited_ratio: float | None
    """The largest smallest thrust ratio over every evaluation that converged, any helix error."""
    curves: dict[str, list[float | None]] = field(default_factory=dict)
    robust: dict[float, tuple[float | None, float | None]] = field(default_factory=dict)
    efficiency: tuple[list[float | None], list[float | None]] | None = None
    stokeslet: tuple[list[float | None], list[float | None]] | None = None
    inertia: tuple[list[float | None], list[float | None]] | None = None
    """Thrust ratio and helix error with the filament's inertia and added mass (the bench, whose
    Stokes number reaches 0.1)."""
    warnings: list[str] = field(default_factory=list)
    """The validity warnings of the design's steady states at the system's rates."""
    wall_time: float = 0.0


def _spec(system: _System, family: Family, quick: bool) -> dict[str, Any]:
    return {
        "base": system.base,
        "omega": list(system.omega),
        "objective": "min_thrust_ratio",
        "set": {
            **system.set,
            **DESIGN_LEVEL,
            **({"tail.n_links": 8} if quick else {}),
            **family.set,
        },
        "variables": family.variables,
        "constraints": {"helix_error_max": HELIX_ERROR_MAX, "stable": True},
        "search": {
            "starts": 1 if quick else STARTS,
            "seed": 0,
            "max_iterations": 8 if quick else 60,
        },
    }


def _quiet_steady(model: Any) -> Any:
    import flagellum

    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        try:
            return flagellum.steady(model)
        except SolverError:
            return None


def _cases(
    model: Any, omega: tuple[float, ...]
) -> tuple[list[float | None], list[float | None], list[Any]]:
    """Thrust ratio, helix error and the states of ``model`` at each rate (None where the
    state is not a stable fixed point)."""
    ratios: list[float | None] = []
    errors: list[float | None] = []
    states = []
    rigid_model = model.rigid_reference()
    for w in omega:
        s = _quiet_steady(model.replace({"drive.omega": w}))
        r = _quiet_steady(rigid_model.replace({"drive.omega": w}))
        ok = s is not None and s.converged and not s.periodic and r is not None and r.converged
        ratios.append(s.propulsive_force / r.propulsive_force if ok else None)
        errors.append(s.helix_error if ok else None)
        states.append((s if ok else None, r))
    return ratios, errors, states


def _worst(values: list[float | None], lowest: bool) -> float | None:
    if not values or any(v is None for v in values):
        return None
    clean = [float(v) for v in values if v is not None]
    return min(clean) if lowest else max(clean)


def _family(
    system: _System, family: Family, quick: bool, progress: Callable[[str], None] | None
) -> FamilyResult:
    from flagellum.search import optimize

    clock = time.perf_counter()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        result = optimize(_spec(system, family, quick))
    history = result.history.to_pylist()
    names = list(family.variables)

    def worst_error(row: dict[str, Any]) -> float | None:
        return _worst(row["helix_error"], lowest=False)

    converged = [
        r for r in history if r["thrust_ratio_min"] is not None and worst_error(r) is not None
    ]
    closest = min(converged, key=lambda r: worst_error(r) or math.inf, default=None)
    best_visited = max((r["thrust_ratio_min"] for r in converged), default=None)
    if result.status == "ok":
        design = {p: float(v) for p, v in result.variables.items()}
    elif closest is not None:
        design = {p: float(closest[p]) for p in names}
    else:
        design = {}
    out = FamilyResult(
        system.key,
        family,
        result,
        design,
        worst_error(closest) if closest is not None else None,
        best_visited,
    )
    if design:
        _check(out, system, family, quick)
    out.wall_time = time.perf_counter() - clock
    if progress:
        status = "feasible" if result.status == "ok" else "no feasible design"
        progress(
            f"{system.key} / {family.key}: {status}, {result.evaluations} evaluations, {out.wall_time:.0f} s"
        )
    return out


def _check(out: FamilyResult, system: _System, family: Family, quick: bool) -> None:
    """The checks of the design: its curves, ±30 % viscosity, 2 DOF efficiency, Stokeslets."""
    import flagellum

    spec = _spec(system, family, quick)
    model = flagellum.Model.preset(system.base).replace(spec["set"]).replace(out.design)
    ratios, errors, states = _cases(model, system.omega)
    out.warnings = list(dict.fromkeys(w for s, _ in states if s is not None for w in s.warnings))
    out.curves = {
        "omega": list(system.omega),
        "thrust_ratio": ratios,
        "helix_error": errors,
        "propulsive_force": [s.propulsive_force if s is not None else None for s, _ in states],
        "rigid_propulsive_force": [
            r.propulsive_force if r is not None else None for _, r in states
        ],
    }
    if quick:
        return
    mu = float(model.get("fluid.viscosity"))
    for factor in VISCOSITY_FACTORS:
        r, e, _ = _cases(model.replace({"fluid.viscosity": mu * factor}), system.omega)
        out.robust[factor] = (_worst(r, lowest=True), _worst(e, lowest=False))
    free = model.replace({"dof": 2})
    rigid_free = free.rigid_reference()
    eta: list[float | None] = []
    eta_rigid: list[float | None] = []
    for w in system.omega:
        s = _quiet_steady(free.replace({"drive.omega": w}))
        r = _quiet_steady(rigid_free.replace({"drive.omega": w}))
        eta.append(s.efficiency if s is not None and s.converged and not s.periodic else None)
        eta_rigid.append(r.efficiency if r is not None and r.converged else None)
    out.efficiency = (eta, eta_rigid)
    stokeslet = model.replace({"hydrodynamics": "stokeslet"})
    out.stokeslet = _cases(stokeslet, system.omega)[:2]
    if system.key == "bench":
        inertial = model.replace({"inertia": True, "added_mass": True})
        out.inertia = _cases(inertial, system.omega)[:2]


def run_study(
    quick: bool = False, progress: Callable[[str], None] | None = None
) -> list[FamilyResult]:
    """Every family's search and checks on every system."""
    out: list[FamilyResult] = []
    for system in _systems(quick):
        for family in families(system, quick):
            out.append(_family(system, family, quick, progress))
    return out


def _fmt(v: float | None, digits: int = 3) -> str:
    return "—" if v is None else f"{v:.{digits}g}"


def _range(values: list[float | None] | None) -> str:
    if not values:
        return "—"
    if any(v is None for v in values):
        return "— (no fixed point at some rate)"
    clean = [float(v) for v in values if v is not None]
    return f"{min(clean):.3g}–{max(clean):.3g}"


def _at_bounds(r: FamilyResult) -> list[str]:
    """The design's variables at a bound of the search (within 1e-6 of the range)."""
    out = []
    for p, v in r.design.items():
        b = r.family.variables.get(p)
        if b is None:
            continue
        lo, hi = float(b["low"]), float(b["high"])
        tol = 1e-6 * (hi - lo)
        if abs(v - lo) <= tol or abs(v - hi) <= tol:
            out.append(
                f"{p.split('.')[-1]} at its {'lower' if abs(v - lo) <= tol else 'upper'} bound"
            )
    return out


def _variables(design: dict[str, float]) -> str:
    short = {
        "tail.stiffness.youngs_modulus": "E",
        "tail.stiffness_scale": "stiffness ×",
        "tail.taper": "taper",
        "tail.taper_exponent": "profile exponent",
        "tail.stiffness.stiff_ratio": "stop k_stiff/k_soft",
        "tail.stiffness.switch_fraction": "switch / design angle",
    }
    parts = []
    for p, v in design.items():
        name = short.get(p, p)
        parts.append(
            f"{name} = {v:.3g} Pa" if p.endswith("youngs_modulus") else f"{name} = {v:.3g}"
        )
    return ", ".join(parts) or "—"


def write_page(
    directory: str | Path, quick: bool = False, progress: Callable[[str], None] | None = None
) -> Path:
    """Run the study and write ``design.md`` (and its figures, when matplotlib is installed)
    into ``directory``; returns the page's path."""
    d = Path(directory)
    d.mkdir(parents=True, exist_ok=True)
    clock = time.perf_counter()
    results = run_study(quick, progress)
    systems = {s.key: s for s in _systems(quick)}
    lines = [
        "# Design study",
        "",
        "Generated by `flagellum design-study"
        + (" --quick" if quick else "")
        + "`; do not edit by "
        "hand. The search itself (spec, objectives, constraints, outputs) is described in "
        "[optimize.md](optimize.md).",
        "",
    ]
    from flagellum import design_study as me

    if me.__doc__:
        lines += [me.__doc__.strip().split("\n\n", 1)[1], ""]
    lines += [
        "**Thrust ratio** is the tail's propulsive force over that of the rigid tail of the same "
        "design helix (its joints locked at the design angles: the same links, radii, drag, crank "
        "and body). **Helix error** is the RMS distance of the joints from the design helix over "
        f"its radius; a design must keep it ≤ {HELIX_ERROR_MAX} at every rate, or it does not form "
        "its helix (a stiff straight tail tilted by the crank sweeps a cone and can push more than "
        "the helix: the thrust ratio alone does not make a design). Every search: SLSQP on the "
        "steady-state sensitivities, from the base design and seeded random starts.",
        "",
    ]
    for key, system in systems.items():
        rows = [r for r in results if r.system == key]
        lines += [f"## {system.title}", "", system.note + ".", ""]
        lines += [
            "| family | buildable | searched | status | evaluations | design | thrust ratio over the rates | helix error | closest worst helix error | best visited min thrust ratio |",
            "|---|---|---|---|---|---|---|---|---|---|",
        ]
        for r in rows:
            searched = ", ".join(
                f"{p.split('.')[-1]} ∈ [{v['low']:g}, {v['high']:g}]"
                for p, v in r.family.variables.items()
            )
            status = "feasible" if r.result.status == "ok" else "**no feasible design**"
            lines.append(
                f"| {r.family.title} | {'yes' if r.family.buildable else 'no'} | {searched} | {status} | "
                f"{r.result.evaluations} | {_variables(r.design)} | {_range(r.curves.get('thrust_ratio'))} | "
                f"{_range(r.curves.get('helix_error'))} | {_fmt(r.closest_helix_error)} | "
                f"{_fmt(r.best_visited_ratio)} |"
            )
        lines.append("")
        if not quick:
            lines += [
                "Checks of each family's design (the feasible best, else the closest):",
                "",
                "| family | min thrust ratio, μ × 0.7 / × 1.3 | max helix error, μ × 0.7 / × 1.3 | efficiency η at 2 DOF (rigid tail) | Stokeslets: thrust ratio | Stokeslets: helix error | with inertia: thrust ratio | with inertia: helix error |",
                "|---|---|---|---|---|---|---|---|",
            ]
            for r in rows:
                if not r.design:
                    continue
                lo, hi = (r.robust.get(f, (None, None)) for f in VISCOSITY_FACTORS)
                eta = "—"
                if r.efficiency is not None:
                    e, er = r.efficiency
                    eta = f"{_range(e)} ({_range(er)})"
                sl = r.stokeslet or (None, None)
                ine = r.inertia or (None, None)
                lines.append(
                    f"| {r.family.title} | {_fmt(lo[0])} / {_fmt(hi[0])} | {_fmt(lo[1])} / {_fmt(hi[1])} | "
                    f"{eta} | {_range(sl[0])} | {_range(sl[1])} | {_range(ine[0])} | {_range(ine[1])} |"
                )
            lines.append("")
        found = list(dict.fromkeys(w for r in rows for w in r.warnings))
        if found:
            lines += ["Validity warnings of these designs at the system's rates:", ""]
            lines += [f"* {w}" for w in found] + [""]
        lines += _answer(rows)
    lines += _similitude(results, systems)
    figures = _figures(results, systems, d)
    for title, name in figures:
        lines += [f"![{title}](images/{name})", ""]
    lines += [f"Computed in {time.perf_counter() - clock:.0f} s on this machine.", ""]
    page = d / "design.md"
    page.write_text("\n".join(lines), encoding="utf-8")
    return page


def _similitude(results: list[FamilyResult], systems: dict[str, _System]) -> list[str]:
    """The bench is the reference system scaled (thesis §5.1): a family's searches on the two
    should find the same dimensionless design, with E in the ratio that keeps the elastic to
    viscous torque, E a⁴ against μωλ⁴, the same."""
    import flagellum

    if not {"reference", "bench"} <= set(systems):
        return []
    ref, bench = (flagellum.Model.preset(systems[k].base) for k in ("reference", "bench"))

    def scale(m: Any, system: _System) -> float:
        mu = float(m.get("fluid.viscosity"))
        lam = float(m.get("tail.wavelength"))
        a = float(m.get("tail.filament_radius"))
        return mu * system.omega[0] * lam**4 / a**4

    expected = scale(bench, systems["bench"]) / scale(ref, systems["reference"])
    lines = [
        "## Similitude between the two systems",
        "",
        "The bench is the reference system scaled (thesis §5.1): the same family should find the same "
        "dimensionless design on both, with Young's modulus in the ratio that keeps the elastic "
        f"torque E·a⁴ against the viscous μωλ⁴, here {expected:.1f}. What the searches found:",
        "",
        "| family | E bench / E reference | other variables, reference → bench | smallest thrust ratio, reference → bench |",
        "|---|---|---|---|",
    ]
    by = {(r.system, r.family.key): r for r in results}
    for (system, key), r in by.items():
        other = by.get(("bench", key))
        if system != "reference" or other is None or not r.design or not other.design:
            continue
        e = "youngs_modulus"
        ratio = next((other.design[p] / v for p, v in r.design.items() if p.endswith(e)), None)
        rest = ", ".join(
            f"{p.split('.')[-1]} {v:.3g} → {other.design.get(p, math.nan):.3g}"
            for p, v in r.design.items()
            if not p.endswith(e)
        )
        t0 = _worst(r.curves.get("thrust_ratio", []), lowest=True)
        t1 = _worst(other.curves.get("thrust_ratio", []), lowest=True)
        lines.append(f"| {r.family.title} | {_fmt(ratio)} | {rest} | {_fmt(t0)} → {_fmt(t1)} |")
    return lines + [""]


def _answer(rows: list[FamilyResult]) -> list[str]:
    """The sentences the numbers support, per system."""
    buildable = [r for r in rows if r.family.buildable]
    feasible = [r for r in buildable if r.result.status == "ok"]
    lines: list[str] = []
    if not buildable:
        return lines
    if feasible:
        best = max(feasible, key=lambda r: r.result.thrust_ratio_min or -math.inf)
        text = (
            f"**Answer.** The best buildable design that forms its helix at every rate is "
            f"*{best.family.title}* ({_variables(best.design)}): its smallest thrust ratio over the "
            f"rates is {_fmt(best.result.thrust_ratio_min)}"
            + (
                " — at least 0.9 of the rigid helix at every rate."
                if (best.result.thrust_ratio_min or 0) >= 0.9
                else " — short of 0.9 of the rigid helix at some rate."
            )
        )
        bounds = _at_bounds(best)
        if bounds:
            text += f" The search stopped with {', '.join(bounds)}: the box, not the physics, limits it there."
        robust = [best.robust.get(f, (None, None)) for f in VISCOSITY_FACTORS]
        if best.robust:
            if all(t is not None and e is not None for t, e in robust):
                worst_t = min(t for t, _ in robust if t is not None)
                worst_e = max(e for _, e in robust if e is not None)
                text += (
                    f" At ±30 % viscosity its smallest thrust ratio is {_fmt(worst_t)} and its worst helix "
                    f"error {_fmt(worst_e)}"
                    + (
                        " (within the bound)."
                        if worst_e <= HELIX_ERROR_MAX * (1 + 1e-9)
                        else " (beyond the bound)."
                    )
                )
            else:
                text += " At ±30 % viscosity the steady solver finds no fixed point at some rate (see the checks)."
        if best.stokeslet is not None and best.stokeslet[0] and None not in best.stokeslet[0]:
            sl = [float(v) for v in best.stokeslet[0] if v is not None]
            text += f" With Stokeslets its thrust ratio is {min(sl):.3g}–{max(sl):.3g}."
        lines.append(text)
    else:
        closest = min(
            (r for r in buildable if r.closest_helix_error is not None),
            key=lambda r: r.closest_helix_error or math.inf,
            default=None,
        )
        text = "**Answer.** No buildable family has a design that forms its helix (helix error ≤ "
        text += f"{HELIX_ERROR_MAX}) at every rate"
        if closest is not None:
            text += (
                f"; the closest is *{closest.family.title}* with a worst-case helix error of "
                f"{_fmt(closest.closest_helix_error)} ({_variables(closest.design)})"
            )
        lines.append(text + ".")
    single = [r for r in feasible if r.family.key.startswith("single")]
    if not single:
        lines.append(
            "A constant-material straight filament (the thesis's preference) meets the bound at no "
            "evaluated design: a linear material deflects in proportion to its viscous load, which "
            "grows with ω, so it matches the design helix near one rate only."
        )
    lines.append("")
    return lines


def _figures(
    results: list[FamilyResult], systems: dict[str, _System], d: Path
) -> list[tuple[str, str]]:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return []
    images = d / "images"
    images.mkdir(parents=True, exist_ok=True)
    out: list[tuple[str, str]] = []
    keys = list(systems)
    # one colour per family on every panel
    names = list(dict.fromkeys(r.family.key for r in results))
    colour = {k: f"C{i}" for i, k in enumerate(names)}
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys):
        unit, factor = ("mN", 1e3) if key == "bench" else ("nN", 1e9)
        for r in (r for r in results if r.system == key and r.curves):
            w = np.array(r.curves["omega"]) / math.pi
            f = np.array(
                [np.nan if v is None else v for v in r.curves["propulsive_force"]], dtype=float
            )
            fr = np.array(
                [np.nan if v is None else v for v in r.curves["rigid_propulsive_force"]],
                dtype=float,
            )
            c = colour[r.family.key]
            ax.plot(w, f * factor, "o-", ms=3, color=c, label=r.family.key)
            ax.plot(w, fr * factor, "--", lw=1, color=c)
        ax.set_xlabel("ω/π (ω in rad/s)")
        ax.set_ylabel(f"propulsive force [{unit}]")
        ax.set_title(
            f"{systems[key].base}: each design (solid), its rigid tail (dashed)", fontsize=9
        )
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.append(
        (
            "Thrust of each family's design against the rigid helix",
            _save(fig, images, "design-thrust.png"),
        )
    )
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for r in (r for r in results if r.system == key):
            pts = []
            for row in r.result.history.to_pylist():
                e = _worst(row["helix_error"], lowest=False)
                t = row["thrust_ratio_min"]
                if e is not None and t is not None:
                    pts.append((e, t))
            if not pts:
                continue
            p = np.array(pts)
            order = np.argsort(p[:, 0])
            front = []
            best = -math.inf
            for i in order:
                if p[i, 1] > best:
                    best = p[i, 1]
                    front.append(p[i])
            c = colour[r.family.key]
            ax.plot(*np.array(front).T, "-", lw=1.5, color=c, label=r.family.key)
            ax.plot(p[:, 0], p[:, 1], ".", ms=2, alpha=0.4, color=c)
        ax.axvline(HELIX_ERROR_MAX, color="k", ls=":", lw=1)
        ax.set_xlim(0.0, 1.5)
        ax.set_xlabel("worst helix error over the rates")
        ax.set_ylabel("smallest thrust ratio over the rates")
        ax.set_title(f"{systems[key].base}: every evaluation, Pareto fronts")
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.append(
        (
            "Thrust ratio against helix error over every evaluation; lines: the Pareto fronts",
            _save(fig, images, "design-pareto.png"),
        )
    )
    fig, axes = plt.subplots(1, len(keys), figsize=(5.5 * len(keys), 4.2), squeeze=False)
    for ax, key in zip(axes[0], keys):
        for r in (r for r in results if r.system == key):
            rows = r.result.history.to_pylist()
            y = [row["thrust_ratio_min"] if row["feasible"] else np.nan for row in rows]
            c = colour[r.family.key]
            ax.plot(
                np.arange(len(rows)),
                np.array(y, dtype=float),
                ".",
                ms=3,
                color=c,
                label=r.family.key,
            )
        ax.set_xlabel("evaluation")
        ax.set_ylabel("smallest thrust ratio of a feasible design")
        ax.set_title(f"{systems[key].base}: the search")
        ax.legend(fontsize=7)
    fig.tight_layout()
    out.append(
        (
            "The objective over each family's search (feasible designs)",
            _save(fig, images, "design-search.png"),
        )
    )
    return out


def _save(fig: Any, images: Path, name: str) -> str:
    import matplotlib.pyplot as plt

    fig.savefig(images / name, dpi=110)
    plt.close(fig)
    return name
