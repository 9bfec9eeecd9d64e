"""Outputs against the motor rate ω: analytic models, lumped-link presets and the thesis's lines.

:func:`model_curve` computes one preset's steady outputs over ω (steady solver, or the transient
when the set-up has walls or gravity; bench presets are scaled to the small system by
similitude). :func:`curves` draws one quantity for any mix of analytic models, presets and
thesis lines (:mod:`flagellum.plots.thesis`).
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from typing import Any

import numpy as np

from flagellum.design import Fluid, Helix
from flagellum.errors import InvalidParameterError, ModelValidityError, SolverError, ValidityWarning
from flagellum.model import Model
from flagellum.plots import thesis as _thesis
from flagellum.plots._base import Plot, Series, new_figure, quantity_label

__all__ = ["DEFAULT_OMEGA", "OMEGA_LIMIT", "analytic_curve", "curves", "model_curve"]

DEFAULT_OMEGA = np.linspace(math.pi / 2, 7 * math.pi, 14)
"""ω grid of the thesis's figures, π/2 … 7π rad/s."""

OMEGA_LIMIT = 19.68
"""Low-Reynolds-number limit of the reference helix in water, eq 4.47 [rad/s]."""

OUTPUTS = (
    "propulsive_force",
    "motor_torque",
    "lateral_force",
    "swimming_speed",
    "body_rotation_rate",
    "efficiency",
    "helix_error",
)

PresetSpec = str | Model | tuple[Any, int]

_REFERENCE_WAVELENGTH = 5e-3
_WATER = Fluid(1e-3, 1000.0)


def _model_of(spec: PresetSpec, dof: int) -> tuple[Model, str, int]:
    if isinstance(spec, tuple):
        spec, dof = spec
    m = spec if isinstance(spec, Model) else Model.load(str(spec))
    name = str(spec) if not isinstance(spec, Model) else "model"
    return m.replace({"dof": int(dof)}), name, int(dof)


def _small_system(m: Model) -> tuple[float, float, float]:
    """(ω ratio, force ratio, torque ratio) B/A of a scaled model against the thesis's small
    system in water; (1, 1, 1) for a model at the reference scale in water."""
    from flagellum.similitude import similitude

    scale = float(m["tail.wavelength"]) / _REFERENCE_WAVELENGTH
    fluid = Fluid(float(m["fluid.viscosity"]), float(m["fluid.density"]))
    if abs(scale - 1.0) < 1e-9 and fluid == _WATER:
        return 1.0, 1.0, 1.0
    s = similitude(scale, fluid, _WATER)
    return s.omega_ratio, s.force_ratio, s.torque_ratio


def model_curve(
    model: PresetSpec,
    dof: int = 0,
    omega: Any = None,
    *,
    solver: str = "auto",
    revolutions: float | None = None,
    small_system: bool = True,
) -> dict[str, np.ndarray]:
    """Steady outputs of a lumped-link model over ω.

    Parameters
    ----------
    model : str, Model or (model, dof)
        Preset name, TOML path or model.
    dof : {0, 2, 6}
    omega : array_like, optional
        Rates of the small system [rad/s]; default :data:`DEFAULT_OMEGA`. For a scaled model
        (bench presets) each is converted to the model's own rate by similitude, and its forces
        and torques back to the small system (thesis §5.1).
    solver : {"auto", "steady", "simulate"}
        ``auto``: the steady solver, or the transient when the set-up is not invariant under
        rotation (walls, gravity).
    revolutions : float, optional
        Length of transient runs.

    Returns
    -------
    dict
        ``omega`` [rad/s] and the outputs of :data:`OUTPUTS` in SI (NaN where a point failed),
        plus ``ok`` (bool per point) and ``solver`` (``steady`` or ``transient``).
    """
    import flagellum

    m, _, dof = _model_of(model, dof)
    w = np.asarray(DEFAULT_OMEGA if omega is None else omega, dtype=float)
    w_ratio, f_ratio, m_ratio = _small_system(m) if small_system else (1.0, 1.0, 1.0)
    out: dict[str, np.ndarray] = {k: np.full(w.shape, np.nan) for k in OUTPUTS}
    ok = np.zeros(w.shape, dtype=bool)
    use = solver
    for i, wa in enumerate(w):
        mi = m.replace({"drive.omega": float(wa) * w_ratio})
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", ValidityWarning)
            res: Any = None
            if use in ("auto", "steady"):
                try:
                    st = flagellum.steady(mi)
                    res = st if st.converged else None
                except ModelValidityError:
                    if use == "steady":
                        raise
                    use = "simulate"
            if use == "simulate":
                try:
                    sim = flagellum.simulate(mi, revolutions=revolutions)
                    res = sim.summary if sim.status in ("ok", "not_steady") else None
                except SolverError:
                    res = None
        if res is None:
            continue
        ok[i] = True
        for k in OUTPUTS:
            value = getattr(res, k)
            out[k][i] = np.nan if value is None else float(value)  # undefined (η at 0 DOF): a gap
    out["propulsive_force"] /= f_ratio
    out["lateral_force"] /= f_ratio
    out["motor_torque"] /= m_ratio
    out["swimming_speed"] /= w_ratio * float(m["tail.wavelength"]) / _REFERENCE_WAVELENGTH
    out["body_rotation_rate"] /= w_ratio
    out["omega"] = w
    out["ok"] = ok
    out["solver"] = np.array("steady" if use != "simulate" else "transient")
    return out


def analytic_curve(name: str, quantity: str, dof: int, omega: Any = None) -> np.ndarray | None:
    """``rft`` or ``lighthill`` for the reference helix (thesis §4.1.3); None when the model has
    no such output (Lighthill gives no fixed-body thrust)."""
    import flagellum

    w = np.asarray(DEFAULT_OMEGA if omega is None else omega, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", ValidityWarning)
        if name == "rft":
            r = flagellum.rft(w, dof=0 if dof == 0 else 2, helix=Helix())
            return r.columns.get(quantity)
        if name == "lighthill":
            r = flagellum.lighthill(w)
            if dof == 0:
                return r.columns["fixed_motor_torque"] if quantity == "motor_torque" else None
            return r.columns.get(quantity)
    raise InvalidParameterError(
        f"invalid parameter `analytic` = {name!r}: expected rft or lighthill"
    )


_ANALYTIC_STYLE = {
    "rft": ("C0", "RFT, Lighthill coefficients"),
    "lighthill": ("C1", "Lighthill helical Stokeslets, χ = 0.24"),
}
_THESIS_STYLE = {
    "RFT": ("C0", (0, (1, 1.5))),
    "ADAMS rigid": ("C2", (0, (5, 2))),
    "ADAMS flexible": ("C3", (0, (5, 2))),
    "ADAMS 6 DOF": ("C4", (0, (5, 2))),
    "experiment rigid": ("k", (0, (3, 1, 1, 1))),
    "experiment Flex Tail: Cyl": ("C5", (0, (3, 1, 1, 1, 1, 1))),
    "experiment Flex Tail: Rec": ("C6", (0, (6, 2))),
}
_PRESET_COLOURS = ("C2", "C3", "C4", "C5", "C6", "C8", "C9")
# a preset takes the colour of the thesis series it corresponds to
_MATCHING = (
    ("bench-rigid", "k"),
    ("bench-flex-cyl", "C5"),
    ("bench-flex-rec", "C6"),
    ("thesis-rigid", "C2"),
    ("thesis-flex", "C3"),
)


def _preset_colour(label: str, k: int) -> str:
    if label.startswith("thesis-flex") and "6 DOF" in label:
        return "C4"
    for prefix, colour in _MATCHING:
        if label.startswith(prefix):
            return colour
    return _PRESET_COLOURS[k % len(_PRESET_COLOURS)]


def curves(
    quantity: str,
    dof: int,
    omega: Any = None,
    *,
    analytic: Sequence[str] = ("rft", "lighthill"),
    presets: Sequence[PresetSpec] = (),
    thesis: Sequence[Any] | None = None,
    title: str | None = None,
    name: str | None = None,
    solver: str = "auto",
    ax: Any = None,
    caption: str = "",
) -> Plot:
    """One output against ω with analytic overlays, presets and the thesis's fitted lines.

    Parameters
    ----------
    quantity : str
        ``propulsive_force``, ``motor_torque``, ``swimming_speed``, ``body_rotation_rate``,
        ``efficiency``, ``lateral_force`` or ``helix_error``.
    dof : {0, 2, 6}
        Body freedom of the presets (analytic models use 2 DOF for 6).
    omega : array_like, optional
        Rates [rad/s]; default π/2 … 7π.
    analytic : sequence of {"rft", "lighthill"}
    presets : sequence
        Preset names, TOML paths, models or (model, dof) pairs, drawn as markers and lines.
    thesis : sequence, optional
        Thesis lines (:class:`~flagellum.plots.thesis.ThesisLine` or source names such as
        ``"ADAMS flexible"``); default every line of this quantity and DOF.
    """
    w = np.asarray(DEFAULT_OMEGA if omega is None else omega, dtype=float)
    if ax is None:
        fig, ax = new_figure()
    else:
        fig = ax.figure
    series: list[Series] = []
    notes: list[str] = []
    for a in analytic:
        y = analytic_curve(a, quantity, dof, w)
        if y is None:
            notes.append("Lighthill's model gives no fixed-body thrust F_R0 (thesis §4.1.3).")
            continue
        label = _ANALYTIC_STYLE[a][1] + (" (2 DOF)" if dof == 6 else "")
        series.append(Series(label, w, np.asarray(y, float), "model", quantity))
    for spec in presets:
        m, pname, pdof = _model_of(spec, dof)
        data = model_curve(m, pdof, w, solver=solver)
        how = str(data["solver"])
        label = f"{pname} ({how}, {pdof} DOF)"
        if float(m["tail.wavelength"]) != _REFERENCE_WAVELENGTH:
            label += ", scaled to the small system"
        series.append(
            Series(
                label,
                w,
                data[quantity],
                "preset",
                quantity,
                note="" if data["ok"].all() else f"{int((~data['ok']).sum())} points failed",
            )
        )
    if thesis is None:
        lines = _thesis.lines_for(quantity, dof)
    else:
        lines = []
        for t in thesis:
            if isinstance(t, _thesis.ThesisLine):
                lines.append(t)
            else:
                found = [
                    ln
                    for ln in _thesis.LINES
                    if ln.source == t and ln.quantity == quantity and ln.dof == dof
                ]
                lines.extend(found)
    for ln in lines:
        dense = np.linspace(0.0, float(w.max()), 60)
        label = ln.label if ln.dof == dof else ln.label[:-1] + f", {ln.dof} DOF)"
        series.append(Series(label, dense, ln(dense), "thesis", quantity, note=ln.equation()))
    if not series:
        raise InvalidParameterError(f"nothing to draw for {quantity!r} at {dof} DOF")
    allv = np.concatenate([s.y for s in series])
    ylabel, factor = quantity_label(quantity, allv, dof)
    for s in series:
        if s.kind == "model":
            colour = "C0" if s.label.startswith("RFT") else "C1"
            ax.plot(s.x, s.y / factor, "-", color=colour, lw=1.8, label=s.label)
        elif s.kind == "preset":
            colour = _preset_colour(
                s.label, len([t for t in series[: series.index(s)] if t.kind == "preset"])
            )
            ax.plot(s.x, s.y / factor, "o-", color=colour, ms=4, lw=1.2, label=s.label)
        else:
            src = s.label.replace("thesis ", "").replace("≈ ", "").rsplit(" (", 1)[0]
            colour, dash = _THESIS_STYLE.get(src, ("0.4", (0, (4, 2))))
            ax.plot(s.x, s.y / factor, color=colour, ls=dash, lw=1.4, label=s.label)
    ax.axhline(0.0, color="0.85", lw=0.8, zorder=0)
    if w.max() > OMEGA_LIMIT:
        ax.axvline(OMEGA_LIMIT, color="0.6", lw=0.8, ls=":")
        ax.annotate(
            "low-Re limit (eq 4.47)",
            (OMEGA_LIMIT, 0.02),
            xycoords=("data", "axes fraction"),
            rotation=90,
            ha="right",
            va="bottom",
            fontsize="x-small",
            color="0.4",
        )
    ax.set_xlabel("motor rate ω [rad/s]")
    ax.set_ylabel(ylabel)
    ax.set_xlim(0.0, float(w.max()) * 1.02)
    ax.grid(True, alpha=0.3)
    ax.legend(loc="best", fontsize="x-small", framealpha=0.9)
    ax.set_title(
        title or f"{quantity_label(quantity, None, dof)[0].split(' [')[0]}, {dof} DOF",
        fontsize="medium",
    )
    return Plot(fig, name or f"{quantity}_{dof}dof", caption, series, notes)
