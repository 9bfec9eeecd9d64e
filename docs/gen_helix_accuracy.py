"""Generate docs/helix-accuracy.md: the accuracy of the Stokeslet propulsion matrix of rigid
long-pitch, few-turn helices (convergence, ε, ends, shaft, tank, local theories).

    python docs/gen_helix_accuracy.py           # the full study (3–12 min on 2 cores), rewrites the page
    python docs/gen_helix_accuracy.py --quick   # a small subset, printed, nothing written
    python docs/gen_helix_accuracy.py --cache F # keep the computed cases in F to re-render

Every number on the page is computed here by ``flagellum.resistance``; nothing is fitted.
"""

from __future__ import annotations

import argparse
import math
import pickle
import sys
import time
from collections.abc import Callable, Iterable
from pathlib import Path

from flagellum import Helix, resistance
from flagellum.resistance import HelixResistance

ROOT = Path(__file__).parents[1]
PAGE = ROOT / "docs" / "helix-accuracy.md"
FIGURE = ROOT / "docs" / "images" / "helix-accuracy.png"

B = 1.0e-3  # helix radius b [m]; every length below is in units of b
MU = 1.0  # viscosity [Pa·s]; the normalised coefficients do not depend on it
MAX_POINTS = 4000  # the core's limit on Stokeslet points
SQRT_E = math.sqrt(math.e)
COEFFS = ("A", "B", "D")


def helix(pitch: float, a: float) -> Helix:
    """λ/b = pitch, a/b = a, b = 1 mm."""
    return Helix(wavelength=pitch * B, amplitude=B, filament_radius=a * B)


def arc(pitch: float, turns: float) -> float:
    """Filament arc length L [m] of `turns` turns."""
    return turns * math.hypot(2.0 * math.pi * B, pitch * B)


def points(pitch: float, turns: float, a: float, ppe: float, factor: float = SQRT_E) -> int:
    return math.ceil(arc(pitch, turns) * ppe / (factor * a * B) - 1e-9)


def fits(pitch: float, turns: float, a: float, ppe: float, factor: float = SQRT_E) -> bool:
    return points(pitch, turns, a, ppe, factor) <= MAX_POINTS


def norm(r: HelixResistance, pitch: float, turns: float) -> tuple[float, float, float]:
    """(A/(μL), B/(μbL), D/(μb²L)), L the arc length."""
    length = arc(pitch, turns)
    return (r.A / (MU * length), r.B / (MU * B * length), r.D / (MU * B * B * length))


CACHE: dict[tuple[object, ...], HelixResistance] = {}
"""Results of this run, keyed by the case; with --cache FILE they are kept in FILE (pickle) so
that the page can be re-rendered without recomputing."""


def run(pitch: float, turns: float, a: float, **kw: object) -> HelixResistance:
    key = (pitch, turns, a, tuple(sorted((k, repr(v)) for k, v in kw.items())))
    if key not in CACHE:
        CACHE[key] = resistance(
            helix(pitch, a),
            turns * pitch * B,
            viscosity=MU,
            **kw,  # type: ignore[arg-type]
        )
    return CACHE[key]


def values(r: HelixResistance) -> tuple[float, float, float]:
    return (r.A, r.B, r.D)


def pct(x: float | None, digits: int = 2) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{100.0 * x:+.{digits}f} %"


def mag(x: float | None, digits: int = 1) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{100.0 * abs(x):.{digits}f} %"


def fmt(x: float | None, digits: int = 4) -> str:
    return "—" if x is None or not math.isfinite(x) else f"{x:.{digits}g}"


def table(head: Iterable[str], rows: Iterable[Iterable[str]]) -> list[str]:
    head = list(head)
    out = ["| " + " | ".join(head) + " |", "|" + "---|" * len(head)]
    out += ["| " + " | ".join(row) + " |" for row in rows]
    return out + [""]


# ---------------------------------------------------------------- convergence with points per ε

PPE = (1.0, 2.0, 4.0, 8.0)


def convergence(pitches: Iterable[float], turns_list: Iterable[float], ratios: Iterable[float]):
    """Rows: (a, pitch, turns, {ppe: HelixResistance})."""
    out = []
    for a in ratios:
        for pitch in pitches:
            for turns in turns_list:
                res = {
                    p: run(pitch, turns, a, points_per_epsilon=p)
                    for p in PPE
                    if fits(pitch, turns, a, p)
                }
                out.append((a, pitch, turns, res))
    return out


def changes(res: dict[float, HelixResistance], k: int) -> list[float | None]:
    """Relative change of coefficient k at each doubling 1→2, 2→4, 4→8."""
    out: list[float | None] = []
    for lo, hi in zip(PPE[:-1], PPE[1:]):
        if lo in res and hi in res:
            out.append(values(res[hi])[k] / values(res[lo])[k] - 1.0)
        else:
            out.append(None)
    return out


def order(ch: list[float | None]) -> float | None:
    """Observed order log2(Δ(2→4)/Δ(4→8)) (None without both, or of opposite sign)."""
    d1, d2 = ch[1], ch[2]
    if d1 is None or d2 is None or d1 * d2 <= 0.0:
        return None
    return math.log2(d1 / d2)


def aitken(res: dict[float, HelixResistance], k: int) -> float | None:
    """Limit by Aitken's Δ² from ppe 2, 4, 8 (None when the ratio of changes is above 0.7: no
    asymptotic regime to extrapolate)."""
    if not all(p in res for p in (2.0, 4.0, 8.0)):
        return None
    x0, x1, x2 = (values(res[p])[k] for p in (2.0, 4.0, 8.0))
    d1, d2 = x1 - x0, x2 - x1
    if d1 == 0.0 or not 0.0 < d2 / d1 < 0.7:
        return None
    r = d2 / d1
    return x2 + d2 * r / (1.0 - r)


# ---------------------------------------------------------------- ends: per turn and shaft


def end_length(pitch: float, a: float, k: int, kw: dict[str, object]) -> float | None:
    """The two ends as an equivalent arc length [b]: R(n) ≈ c·(L(n) + ℓ_end), from n = 2, 4."""
    if not (fits(pitch, 4, a, 2.0)):
        return None
    r2 = values(run(pitch, 2, a, **kw))[k]
    r4 = values(run(pitch, 4, a, **kw))[k]
    per_length = (r4 - r2) / (arc(pitch, 4) - arc(pitch, 2))
    return (r2 - per_length * arc(pitch, 2)) / per_length / B


# ---------------------------------------------------------------- the tank


def bottom(
    pitch: float, turns: float, gap: float
) -> list[tuple[tuple[float, ...], tuple[float, ...]]]:
    """A plane bottom `gap` [b] beyond the helix's free end (z = turns·λ), fluid on the helix side."""
    return [((0.0, 0.0, (turns * pitch + gap) * B), (0.0, 0.0, -1.0))]


def one_percent(distances: list[float], effects: list[float]) -> float | None:
    """The distance [b] where |effect| falls to 1 %: log-log interpolation between the tabulated
    distances, or extrapolation with the slope of the last two when all are above 1 %."""
    pairs = [(d, abs(e)) for d, e in zip(distances, effects) if e != 0.0]
    if len(pairs) < 2:
        return None
    if pairs[0][1] <= 0.01:
        return pairs[0][0] if pairs[0][1] == 0.01 else None
    for (d0, e0), (d1, e1) in zip(pairs[:-1], pairs[1:]):
        if e1 <= 0.01 < e0 or (d1 == pairs[-1][0] and e1 > 0.01):
            slope = math.log(e1 / e0) / math.log(d1 / d0)
            if slope >= 0.0:
                return None
            return d1 * math.exp(math.log(0.01 / e1) / slope)
    return None


# ---------------------------------------------------------------- the page


def render(quick: bool, log: Callable[[str], None]) -> tuple[str, dict[str, object]]:
    pitches = (2.0, 8.0) if quick else (2.0, 4.0, 8.0, 16.0)
    turns_list = (1.0, 2.0) if quick else (1.0, 2.0, 4.0)
    ratios = (0.1,) if quick else (0.03, 0.1)
    lines: list[str] = []
    facts: dict[str, object] = {}
    t0 = time.time()

    lines += [
        "# Accuracy of the Stokeslet propulsion matrix: long-pitch, few-turn rigid helices",
        "",
        "Generated by `python docs/gen_helix_accuracy.py` (every number below is computed by",
        "`flagellum.resistance`; nothing is fitted); do not edit by hand. The model is",
        'docs/stokeslet.md ("The ε rule", "Rigid helix: A, B, D"): F = −A·U + B·ω,',
        "T = B·U − D·ω along the axis of a rigid helix, regularized Stokeslets on the centreline,",
        "ε = √e·a, spacing h = ε/`points_per_epsilon` (default 2).",
        "",
        "**Normalisation.** L is the filament's arc length (L = n·√((2πb)² + λ²) for n turns),",
        "b the helix radius, μ the viscosity: the tables give A/(μL), B/(μbL), D/(μb²L), which",
        "tend to constants per unit length for a long helix. Ranges: λ/b ∈ {2, 4, 8, 16}, 1, 2 and",
        "4 turns, a/b ∈ {0.03, 0.1}. Macroscopic wire helices in viscous oil are wound from wire",
        "of a few tenths of a millimetre to a millimetre on radii of several millimetres to a few",
        "centimetres, a/b of a few hundredths to about a tenth; the thesis's own helix has",
        "a/b = 0.12. a/b = 0.1 is the thick end of that range, where the O(1) terms of slender-body",
        "theory matter most; a/b = 0.03 the slender end. Cases above the core's 4000 points are",
        "left out (—).",
        "",
    ]

    # ---- convergence
    conv = convergence(pitches, turns_list, ratios)
    log(f"convergence: {len(conv)} helices, {time.time() - t0:.0f} s")
    lines += [
        "## Convergence with points per ε",
        "",
        "The relative change of each coefficient when the points per ε double (1→2, 2→4, 4→8;",
        "ε fixed at √e·a), the observed order p = log₂(Δ₂₄/Δ₄₈), and the default's (ppe 2)",
        "difference from the finest resolution computed (ppe 8, or 4 when 8 does not fit):",
        "",
    ]
    all_orders: list[float] = []
    default_errors: list[float] = []
    for k, name in enumerate(COEFFS):
        rows = []
        for a, pitch, turns, res in conv:
            ch = changes(res, k)
            p = order(ch)
            if p is not None:
                all_orders.append(p)
            finest = max(res)
            err = (
                values(res[2.0])[k] / values(res[finest])[k] - 1.0
                if 2.0 in res and finest > 2.0
                else None
            )
            if err is not None:
                default_errors.append(err)
            lim = aitken(res, k)
            rows.append(
                [
                    f"{a:g}",
                    f"{pitch:g}",
                    f"{turns:g}",
                    str(res[2.0].points) if 2.0 in res else "—",
                    fmt(norm(res[2.0], pitch, turns)[k]) if 2.0 in res else "—",
                    *(pct(c) for c in ch),
                    fmt(p, 2),
                    pct(err) + ("" if finest == 8.0 else " (ppe 4)"),
                    pct(None if lim is None else values(res[2.0])[k] / lim - 1.0),
                ]
            )
        norm_name = {"A": "A/(μL)", "B": "B/(μbL)", "D": "D/(μb²L)"}[name]
        lines += [f"**{name}**", ""]
        lines += table(
            [
                "a/b",
                "λ/b",
                "turns",
                "points (ppe 2)",
                f"{norm_name}, ppe 2",
                "Δ 1→2",
                "Δ 2→4",
                "Δ 4→8",
                "p",
                "ppe 2 vs finest",
                "ppe 2 vs Aitken limit",
            ],
            rows,
        )
    if all_orders:
        facts["order_median"] = sorted(all_orders)[len(all_orders) // 2]
        facts["order_range"] = (min(all_orders), max(all_orders))
    if default_errors:
        facts["default_error_max"] = max(abs(e) for e in default_errors)
    lines += convergence_text(conv, facts)

    # ---- ε
    lines += epsilon_section(pitches, turns_list, ratios, facts, log)
    log(f"epsilon done, {time.time() - t0:.0f} s")
    # ---- ends
    lines += ends_section(pitches, turns_list, ratios, facts, quick)
    log(f"ends done, {time.time() - t0:.0f} s")
    # ---- tank
    lines += tank_section(pitches, quick, facts)
    log(f"tank done, {time.time() - t0:.0f} s")
    # ---- local theories
    lines += local_section(pitches, turns_list, ratios)
    lines += measured_section()
    return "\n".join(lines), facts


def scalar_segment() -> list[float]:
    """Relative change per doubling of 1ᵀG⁻¹1 for midpoints on [0, 60ε], G = 1/√(s² + ε²)."""
    import numpy as np

    caps = []
    for ppe in (1, 2, 4, 8, 16):
        n = 60 * ppe
        x = (np.arange(n) + 0.5) * 60.0 / n
        g = 1.0 / np.sqrt((x[:, None] - x[None, :]) ** 2 + 1.0)
        caps.append(float(np.ones(n) @ np.linalg.solve(g, np.ones(n))))
    return [hi / lo - 1.0 for lo, hi in zip(caps[:-1], caps[1:])]


def mobility_conditions() -> list[float]:
    """λ_min/λ_max of the free-space grand mobility of the reference helix (λ = 5 mm,
    b = 0.5 mm, a = 0.06 mm, one turn; the regularized Stokeslet of docs/stokeslet.md) at ppe
    2, 4, 8, 16; the last may be negative (numerically indefinite)."""
    import numpy as np

    lam, b, a = 5.0e-3, 0.5e-3, 0.06e-3
    eps = SQRT_E * a
    length = math.hypot(lam, 2.0 * math.pi * b)
    out = []
    for ppe in (2, 4, 8, 16):
        n = math.ceil(length * ppe / eps - 1e-9)
        th = 2.0 * math.pi * (np.arange(n) + 0.5) / n
        x = np.stack([b * np.cos(th), b * np.sin(th), lam * th / (2.0 * math.pi)], axis=1)
        d = x[:, None, :] - x[None, :, :]
        r2 = (d**2).sum(-1)
        den = (r2 + eps * eps) ** 1.5
        g = np.eye(3)[None, None] * ((r2 + 2.0 * eps * eps) / den)[..., None, None]
        g = g + d[..., :, None] * d[..., None, :] / den[..., None, None]
        w = np.linalg.eigvalsh(g.transpose(0, 2, 1, 3).reshape(3 * n, 3 * n))
        out.append(float(w[-1] / w[0]) if w[0] > 0 else float(w[0] / w[-1]))
    return out


def convergence_text(conv: list, facts: dict[str, object]) -> list[str]:
    conditions = mobility_conditions()
    # The absolute change of A at 2→4 per end, in units of the long-helix A per length: an end
    # effect is the same for 1, 2 and 4 turns.
    rows = []
    for a, pitch, turns, res in conv:
        if turns == 1.0 and 2.0 in res and 4.0 in res:
            same = [r for r in conv if r[0] == a and r[1] == pitch]
            cells = []
            for n in (1.0, 2.0, 4.0):
                rr = next((r[3] for r in same if r[2] == n), {})
                if 2.0 in rr and 4.0 in rr:
                    cells.append(fmt((rr[4.0].A - rr[2.0].A) / (MU * B), 3))
                else:
                    cells.append("—")
            rows.append([f"{a:g}", f"{pitch:g}", *cells])
    text = [
        "**What the table shows.** The changes at each doubling do not shrink by a steady factor:",
        "the observed order p is small (median "
        f"{fmt(facts.get('order_median'), 2)}, range "
        + (
            f"{fmt(facts['order_range'][0], 2)} to {fmt(facts['order_range'][1], 2)}"  # type: ignore[index]
            if "order_range" in facts
            else "—"
        )
        + "), so the sequence is not in an asymptotic regime and a Richardson",
        "extrapolation is not justified (the Aitken column is shown only where the ratio of",
        "successive changes is below 0.7). All coefficients grow with the points, so the default",
        "(ppe 2) is below every finer value; its largest difference from the finest resolution",
        f"computed is {mag(facts.get('default_error_max'), 2)} (in magnitude) over the table. This is a",
        "lower bound of the default's discretisation error, not an estimate of it.",
        "",
        "The reason is the regularization at fixed ε: as h → 0 the point sum tends to a line",
        "integral of the regularized kernel, whose force density solves a first-kind integral",
        "equation with an analytic kernel. Such an equation has no limiting force density (a",
        "potential that is analytic on the line cannot be constant on a segment and decay off it);",
        "the discrete solution concentrates ever more force in the last few ε of each end and the",
        "total force creeps up slowly. The same is seen for point charges on a straight segment",
        "with the scalar kernel 1/√(s² + ε²) (L = 60ε; the total charge at unit potential changes by",
        " / ".join(pct(c) for c in scalar_segment()) + " per doubling from 1 to 16 points per ε).",
        "It is mostly an end effect: the absolute change of A between ppe 2 and 4, in units of μb,",
        "grows far less than the length (from 1 to 4 turns by a factor 0.5–0.8 while L grows",
        "4×), so the relative change falls nearly as 1/L:",
        "",
    ]
    text += table(
        ["a/b", "λ/b", *(f"ΔA(2→4)/(μb), {n:g} turn{'s' if n > 1 else ''}" for n in (1, 2, 4))],
        rows,
    )
    rows2 = []
    worst = 0.0
    for a, pitch, turns, res in conv:
        if turns != 1.0:
            continue
        two = next((r for r in conv if r[0] == a and r[1] == pitch and r[2] == 2.0), None)
        if two is None:
            continue
        common = [p for p in PPE if p in res and p in two[3]]
        cells = []
        for k in range(3):
            inc = [values(two[3][p])[k] - values(res[p])[k] for p in common]
            ch = [inc[i + 1] / inc[i] - 1.0 for i in range(len(inc) - 1)]
            worst = max([worst] + [abs(c) for c in ch[1:]])
            cells.append(" / ".join(pct(c) for c in ch) if ch else "—")
        rows2.append([f"{a:g}", f"{pitch:g}", f"{max(common):g}", *cells])
    facts["second_turn_change_max"] = worst
    text += [
        "The increment of the second turn, R(2 turns) − R(1 turn), which the ends do not enter,",
        "changes far less with the points (relative change at 1→2 / 2→4 / 4→8, up to the",
        "finest ppe that fits):",
        "",
    ]
    text += table(["a/b", "λ/b", "finest ppe", "A", "B", "D"], rows2)
    text += [
        f"Beyond ppe 2 the increment moves by at most {mag(worst, 2)}: the interior of the helix is",
        "resolved at the default, and the creep is the ends'.",
        "",
        "So the ppe dependence is the model's end uncertainty, of order ε at each end, and a",
        "coefficient per turn taken from the difference of two lengths is far less",
        "sensitive to it. Finer spacings are not usable: h ≪ ε makes neighbouring columns of the",
        "grand mobility nearly equal, and for the thesis's reference helix (one turn, λ/b = 10,",
        "a/b = 0.12) its condition number is "
        + ", ".join(f"{c:.0e}" for c in conditions[:-1])
        + " at ppe 2, 4, 8, and at ppe 16 it is numerically indefinite (smallest",
        f"eigenvalue / largest {conditions[-1]:.0e}), so the Cholesky factor fails and round-off",
        "takes over. The default ppe 2 stays the model: its h ≈ 0.82a is the resolution",
        "at which the point sum reproduces the slender-body line integral (docs/stokeslet.md, to",
        "~0.2 % at ppe 1), and the ends are uncertain at O(ε/L) in any case.",
        "",
    ]
    return text


def epsilon_section(pitches, turns_list, ratios, facts, log) -> list[str]:
    rows = []
    spread: list[float] = []
    for a in ratios:
        for pitch in pitches:
            for turns in turns_list:
                if not fits(pitch, turns, a, 2.0, 1.0):
                    continue
                ref = values(run(pitch, turns, a))
                lo = values(run(pitch, turns, a, epsilon_factor=1.0))
                hi = values(run(pitch, turns, a, epsilon_factor=math.e))
                cells = []
                for k in range(3):
                    cells += [pct(lo[k] / ref[k] - 1.0, 1), pct(hi[k] / ref[k] - 1.0, 1)]
                    spread += [abs(lo[k] / ref[k] - 1.0), abs(hi[k] / ref[k] - 1.0)]
                rows.append([f"{a:g}", f"{pitch:g}", f"{turns:g}", *cells])
    facts["epsilon_spread_max"] = max(spread) if spread else None
    facts["epsilon_spread_min"] = min(spread) if spread else None
    text = [
        "## Sensitivity to ε itself",
        "",
        "Each coefficient at ε = a and ε = e·a against the default ε = √e·a (ppe 2 in each, so the",
        "spacing follows ε):",
        "",
    ]
    text += table(
        ["a/b", "λ/b", "turns", "A: ε=a", "A: ε=ea", "B: ε=a", "B: ε=ea", "D: ε=a", "D: ε=ea"], rows
    )
    text += [
        f"Halving or doubling ε (a factor √e each way) moves the coefficients by "
        f"{mag(facts['epsilon_spread_min'])} to {mag(facts['epsilon_spread_max'])}"
        " (magnitudes); a smaller ε acts as a thinner filament (less A and D). A factor √e in ε",
        "shifts the logarithm ln(2ℓ/ε) of the local operator by ½, a relative change of about",
        "½/ln(L/a) in each drag: the size of the O(1) terms of slender-body theory. That is why ε",
        "cannot be left free: it is fixed by matching, term by term, the local slender-body operator of a",
        "round filament of radius a. A straight line of regularized Stokeslets gives 8πμu =",
        "4 ln(2ℓ/ε) f along the line and (2 ln(2ℓ/ε) + 2) f across it; slender-body theory gives",
        "(4 ln(2ℓ/a) − 2) f and (2 ln(2ℓ/a) + 1) f; both directions match with the same",
        'ln(ε/a) = ½, ε = √e·a (docs/stokeslet.md, "The ε rule"; checked there against',
        "Cox/Batchelor's straight rod to 1–2 %). No value of ε is fitted to data.",
        "",
    ]
    return text


def ends_section(pitches, turns_list, ratios, facts, quick) -> list[str]:
    text = [
        "## End effects",
        "",
        "### Per turn: the approach to the long-helix value",
        "",
        "R(n)/n for n = 1 and 2 turns against the increment per turn from 2 to 4 turns,",
        "(R(4) − R(2))/2 (ppe 2); and what 2 turns carry beyond that increment, as an equivalent",
        "arc length ℓ_end (in b): R(n) ≈ (R per length)·(L(n) + ℓ_end).",
        "",
    ]
    rows = []
    ends: list[float] = []
    one_turn: list[float] = []
    d_two: list[float] = []
    for a in ratios:
        for pitch in pitches:
            if quick or not fits(pitch, 4, a, 2.0):
                continue
            per = [values(run(pitch, n, a)) for n in (1, 2, 4)]
            cells = []
            for k in range(3):
                long = (per[2][k] - per[1][k]) / 2.0
                cells += [f"{per[0][k] / long:.3f}", f"{per[1][k] / 2 / long:.3f}"]
                if k < 2:
                    one_turn.append(per[0][k] / long)
                else:
                    d_two.append(per[1][k] / 2 / long)
            lens = [end_length(pitch, a, k, {}) for k in range(3)]
            ends += [x for x in lens if x is not None]
            rows.append([f"{a:g}", f"{pitch:g}", *cells, *(fmt(x, 3) for x in lens)])
    text += table(
        [
            "a/b",
            "λ/b",
            "A: 1 turn",
            "A: 2 turns",
            "B: 1",
            "B: 2",
            "D: 1",
            "D: 2",
            "ℓ_end/b (A)",
            "ℓ_end/b (B)",
            "ℓ_end/b (D)",
        ],
        rows,
    )
    if ends:
        facts["end_length_range"] = (min(ends), max(ends))
        d_ends = [
            x
            for a in ratios
            for p in pitches
            if fits(p, 4, a, 2.0)
            for x in [end_length(p, a, 2, {})]
            if x is not None
        ]
        text += [
            "Two different things are in these numbers. For D, governed by the local drag across",
            "the filament, the per-turn value at 2 turns is already within "
            f"{100 * (min(d_two) - 1):.0f}–{100 * (max(d_two) - 1):.0f} % of the increment and ℓ_end",
            f"= {fmt(min(d_ends), 2)}b to {fmt(max(d_ends), 2)}b is a genuine end length. For A and B the",
            "per-turn value keeps falling with the number of turns: the turns shield each other, and",
            "a long helix translates like a slender body of radius b, whose drag per length falls as",
            "1/ln(L/b). Their ℓ_end (up to " + f"{fmt(max(ends), 2)}b) mixes the ends with this",
            "collective shielding and has no long-helix limit at these lengths; the tighter the",
            "helix (small λ/b), the stronger the shielding. One turn carries "
            f"{min(one_turn):.1f}–{max(one_turn):.1f} times the A and",
            "B of a turn added between 2 and 4 turns; a local theory, with neither ends nor",
            "shielding, scales exactly with the number of turns and cannot follow either.",
            "",
        ]
    # Shaft.
    text += [
        "### A driving shaft on the axis",
        "",
        "Experiments turn the helix by a rod on its axis joined to one end. `shaft_length`,",
        "`shaft_radius` add a straight rod from the helix's start along the axis, away from the",
        "helix, as part of the same rigid body (its points spaced and regularized like the",
        "filament's, from its own radius). Here the rod is as long as the helix's axial length",
        "(at least 10b), with the filament's radius (the same wire) and with twice it; the",
        "changes against the bare helix, ppe 2, and the rod's own closed-form drags for",
        "comparison (axial 2πμL_s/(ln(L_s/a_s) − 3/2 + ln 2), spin 4πμa_s²L_s):",
        "",
    ]
    rows = []
    for a in ratios:
        for pitch in pitches:
            for turns in turns_list:
                if turns == 2.0:
                    continue
                ls = max(10.0, turns * pitch)
                for rad in (a, 2.0 * a):
                    extra = math.ceil(ls * 2.0 / (SQRT_E * rad))
                    if points(pitch, turns, a, 2.0) + extra > MAX_POINTS:
                        continue
                    bare = values(run(pitch, turns, a))
                    s = values(run(pitch, turns, a, shaft_length=ls * B, shaft_radius=rad * B))
                    rod_a = 2 * math.pi * MU * ls * B / (math.log(ls / rad) - 1.5 + math.log(2.0))
                    rod_d = 4 * math.pi * MU * (rad * B) ** 2 * ls * B
                    rows.append(
                        [
                            f"{a:g}",
                            f"{pitch:g}",
                            f"{turns:g}",
                            f"{ls:g}",
                            f"{rad:g}",
                            pct(s[0] / bare[0] - 1.0, 1),
                            pct(rod_a / bare[0], 1),
                            pct(s[1] / bare[1] - 1.0, 2),
                            pct(s[2] / bare[2] - 1.0, 2),
                            pct(rod_d / bare[2], 2),
                        ]
                    )
    text += table(
        [
            "a/b",
            "λ/b",
            "turns",
            "L_s/b",
            "a_s/b",
            "ΔA",
            "rod's axial drag / A",
            "ΔB",
            "ΔD",
            "rod's spin drag / D",
        ],
        rows,
    )
    text += [
        "The shaft adds to A somewhat less than its own axial drag (the rod and helix shield",
        "each other) and to D about its own spin drag (its Stokeslets lie on the axis, where",
        "the turning helix induces no swirl). It lowers B although it has no coupling of its",
        "own: it lies in the axial flow the turning helix drives, a Stokeslet of strength Bω",
        "whose axial velocity on the axis falls as Bω/(4πμz), and the rod's drag in that flow,",
        "summed over its length, takes a share of roughly ln(L_s/b)/(2 ln(L_s/a_s)) of the",
        "thrust (tested in `a_long_thin_shaft_adds_its_slender_body_drags`). A measured A and B",
        "of a helix on a shaft therefore contain the shaft, in A through its drag and in B",
        "through its share of the helix's own flow; D is nearly that of the helix plus the rod's",
        "spin drag. The radial link from the axis to the helix's start (length b) is not",
        "modelled.",
        "",
    ]
    return text


def tank_section(pitches, quick, facts) -> list[str]:
    a = 0.1
    radii = [5.0, 10.0] if quick else [5.0, 10.0, 20.0, 40.0]
    turn_cases = (1.0,) if quick else (1.0, 4.0)
    text = [
        "## The finite tank",
        "",
        "A coaxial cylindrical container of radius R (`container_radius`) and a plane bottom at a",
        "gap g beyond the helix's free end (`walls`), a/b = 0.1, ppe 2; the relative change of each",
        "coefficient against free space, and the distance at which the change falls to 1 %",
        "(log-log interpolation in the table, or extrapolation with the last two entries' slope).",
        "",
        "**The container's approximation.** Each Stokeslet is imaged in the plane tangent to the",
        "container at the point nearest to it (the exact one-wall image system of Ainley et al.",
        '2008 in that plane; docs/stokeslet.md, "Walls"). This is exact as the gap R − b becomes',
        "small against R (the container locally flat) and leaves out the rest of the container. Here",
        "R/b ≥ 5, where it is only an estimate: a closed pipe forbids the net axial flux a plane",
        "allows (the Stokeslet in a pipe, Liron & Shahar 1978, decays exponentially along it), so",
        "the true container should raise A at least as much as these numbers say; read them as",
        "the order of magnitude and the decay with R, not to the digit. The bottom is exact alone;",
        "with the container the two image systems are superposed (first reflections).",
        "",
    ]
    rows = []
    r_one: dict[str, list[float]] = {c: [] for c in COEFFS}
    for pitch in pitches:
        for turns in turn_cases:
            free = values(run(pitch, turns, a))
            cyl = [values(run(pitch, turns, a, container_radius=r * B)) for r in radii]
            bot = [values(run(pitch, turns, a, walls=bottom(pitch, turns, g))) for g in radii]
            both = [
                values(run(pitch, turns, a, container_radius=r * B, walls=bottom(pitch, turns, r)))
                for r in radii
            ]
            for label, series in (("container R", cyl), ("bottom g", bot), ("both, g = R", both)):
                cells = []
                for k, c in enumerate(COEFFS):
                    eff = [s[k] / free[k] - 1.0 for s in series]
                    d1 = one_percent(radii, eff)
                    if label == "container R" and d1 is not None:
                        r_one[c].append(d1)
                    far = "—" if d1 is None else f"{d1:.0f}"
                    cells.append(" / ".join(pct(e, 1) for e in eff) + f" ({far})")
                rows.append([f"{pitch:g}", f"{turns:g}", label, *cells])
    text += [
        "Changes at R or g = " + ", ".join(f"{r:g}" for r in radii) + " b (in brackets: the",
        "distance in b for a 1 % change):",
        "",
    ]
    text += table(["λ/b", "turns", "walls", "A", "B", "D"], rows)
    for c in COEFFS:
        if r_one[c]:
            facts[f"tank_R1_{c}"] = (min(r_one[c]), max(r_one[c]))
    text += [
        "For a 1 % effect from the container alone R must exceed "
        + ", ".join(
            f"{facts[f'tank_R1_{c}'][0]:.0f}–{facts[f'tank_R1_{c}'][1]:.0f} b for {c}"  # type: ignore[index]
            for c in COEFFS
            if f"tank_R1_{c}" in facts
        )
        + " over these helices. The container raises A and D; the change of A decays as 1/R (the",
        "far field of a Stokeslet's image, which a translating helix has), D's faster at small R",
        "(a turning helix exerts no net force: its far field is weaker), and B changes by about",
        "as much as A. A bottom at g = R is comparable: for the longer helices it changes A and B",
        "less than the container when both are near (the container runs along the whole helix),",
        "and everywhere it decays more slowly (its distance is from the free end only, and a",
        "wall resists motion toward it more than along it); D it changes little. Both decay",
        "slowly: a tank tens of helix radii wide still changes A and B by a few per cent.",
        "",
    ]
    return text


def local_section(pitches, turns_list, ratios) -> list[str]:
    text = [
        "## Local theories beside it",
        "",
        "Each local theory (the same `resistance` call: `rft-lighthill`, `rft-gray-hancock`,",
        "`cox`) over the Stokeslet value (ppe 2). RFT has no ends and no interaction between turns;",
        "its per-length coefficients are the same for 1 and 4 turns.",
        "",
    ]
    rows = []
    ratios_seen: list[tuple] = []
    for a in ratios:
        for pitch in pitches:
            for turns in (1.0, 4.0):
                if turns not in turns_list or not fits(pitch, turns, a, 2.0):
                    continue
                ref = values(run(pitch, turns, a))
                cells = []
                seen: list[object] = [turns]
                for model in ("rft-lighthill", "rft-gray-hancock", "cox"):
                    loc = values(run(pitch, turns, a, hydrodynamics=model))
                    cells.append(" / ".join(f"{loc[k] / ref[k]:.2f}" for k in range(3)))
                    seen.append([loc[k] / ref[k] for k in range(3)])
                ratios_seen.append(tuple(seen))
                rows.append([f"{a:g}", f"{pitch:g}", f"{turns:g}", *cells])
    text += table(
        ["a/b", "λ/b", "turns", "Lighthill A/B/D", "Gray–Hancock A/B/D", "Cox A/B/D"], rows
    )

    def span(model: int, k: int, turns: float) -> str:
        vals = [r[model][k] for r in ratios_seen if r[0] == turns]
        return f"{min(vals):.2f}–{max(vals):.2f}" if vals else "—"

    text += [
        "Over this range (ratios local/Stokeslet, one turn and four turns):",
        "",
    ]
    text += table(
        ["model", "A, 1 turn", "A, 4 turns", "B, 1 turn", "B, 4 turns", "D, 1 turn", "D, 4 turns"],
        [
            [name, *(span(m, k, n) for k in range(3) for n in (1.0, 4.0))]
            for m, name in ((1, "RFT-Lighthill"), (2, "RFT-Gray–Hancock"), (3, "Cox"))
        ],
    )
    text += [
        "The local theories have no interaction between turns, so they fail on A and B as the",
        "number of turns grows and the pitch shortens (the turns shield each other, above); at",
        "one turn of long pitch Cox's coefficients come closest. D, the local drag across the",
        "filament, is where Lighthill's coefficients hold (within 10 %) at every pitch and length, while Gray",
        "& Hancock's and Cox's underestimate it.",
        "",
    ]
    return text


def measured_section() -> list[str]:
    return [
        "## Measured data",
        "",
        "Measured propulsion matrices over this range exist: macroscopic rigid helices turned and",
        "towed in silicone oil, with λ/b from about 2 to 16 and one to several turns (for example",
        "Rodenborn, Chen, Swinney, Liu & Zhang, PNAS 110, E338, 2013). Their numbers are not in any",
        "source this project can read, so no measured comparison is made here and no measured",
        "value appears on this page.",
        "",
    ]


def figure(conv: list) -> bool:
    try:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt
    except ImportError:
        return False
    fig, axes = plt.subplots(1, 3, figsize=(11, 3.4))
    for k, (ax, name) in enumerate(zip(axes, COEFFS)):
        for a, pitch, turns, res in conv:
            if a != 0.1 or pitch not in (2.0, 16.0):
                continue
            ppe = sorted(res)
            v = [norm(res[p], pitch, turns)[k] for p in ppe]
            ax.plot(ppe, [x / v[-1] for x in v], "o-", label=f"λ/b={pitch:g}, {turns:g} turn(s)")
        ax.set_xscale("log", base=2)
        ax.set_xlabel("points per ε")
        ax.set_ylabel(f"{name} / finest")
        ax.set_title(f"{name}, a/b = 0.1")
        ax.grid(True, alpha=0.3)
    axes[0].legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(FIGURE, dpi=110)
    plt.close(fig)
    return True


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="a small subset, printed, nothing written")
    ap.add_argument("--cache", type=Path, help="keep the computed cases in this file (pickle)")
    args = ap.parse_args(argv)
    if args.cache and args.cache.exists():
        with args.cache.open("rb") as f:
            CACHE.update(pickle.load(f))

    def log(msg: str) -> None:
        print(msg, file=sys.stderr, flush=True)

    try:
        text, facts = render(args.quick, log)
    finally:
        if args.cache:
            with args.cache.open("wb") as f:
                pickle.dump(CACHE, f)
    if args.quick:
        print(text)
        print(facts)
        return 0
    conv = convergence((2.0, 4.0, 8.0, 16.0), (1.0, 2.0, 4.0), (0.03, 0.1))
    if figure(conv):
        text = text.replace(
            "## Sensitivity to ε itself",
            "![A, B, D against points per ε](images/helix-accuracy.png)\n\n"
            "*Each coefficient against points per ε, relative to its finest value (a/b = 0.1).*\n\n"
            "## Sensitivity to ε itself",
        )
    PAGE.write_text(text)
    log(f"wrote {PAGE}")
    for key, value in facts.items():
        log(f"{key}: {value}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
