"""The style measures in words (README *Style*; docs/design.md §10): each key's plain name and
unit, a value as it is shown ("knee flexion 12.3°", "—" where not measured), and a
generation's range over its upright heads, the ones the taste model's features and the
run's ``upright_style`` are taken on (those that did not drop or fail, §7.1.4)."""

from __future__ import annotations

import math

from ...lab import STYLE_KEYS

NONE = "—"  # a measure this body or episode does not have
WORDS = {  # key -> (plain name, unit as written after the number, decimals)
    "knee_flexion_deg": ("knee flexion", "°", 1),
    "arm_swing_deg": ("arm swing", "°", 1),
    "arm_hang_deg": ("arm hang", "°", 1),
    "stride_m": ("stride", " m", 3),
    "cadence_hz": ("cadence", " /s", 2),
    "step_width_m": ("step width", " m", 3),
    "trunk_lean_deg": ("trunk lean", "°", 1),
    "foot_clearance_m": ("foot clearance", " m", 3),
    "lateral_m": ("lateral", " m", 2),
    "heading_deg": ("heading", "°", 1),
    "speed_mps": ("speed", " m/s", 2),
}
FALLEN = ("dropped", "failed")  # outcomes whose style describes a fall, not a gait


def name(key: str) -> str:
    return WORDS[key][0]


def unit(key: str) -> str:
    """The unit alone ("°", "m", "/s", "m/s")."""
    return WORDS[key][1].strip()


def sort_label(key: str) -> str:
    """How a style key is offered in a dropdown: "knee flexion (°)"."""
    return f"{name(key)} ({unit(key)})"


SORT_LABELS = {sort_label(k): k for k in STYLE_KEYS}  # dropdown label -> key


def number(key: str, v: float | None) -> str:
    """The value with its unit ("12.3°", "0.302 m"), or :data:`NONE`."""
    if v is None or not math.isfinite(v):
        return NONE
    _, u, digits = WORDS[key]
    return f"{v:.{digits}f}{u}"


def value(key: str, style: dict | None) -> float | None:
    v = (style or {}).get(key)
    return None if v is None or not math.isfinite(float(v)) else float(v)


def text(key: str, style: dict | None) -> str:
    """"knee flexion 12.3°" (or "knee flexion —")."""
    return f"{name(key)} {number(key, value(key, style))}"


def as_dict(style) -> dict | None:
    """A style as a dict: a :class:`sim.measure.Style` (an evaluation's) or a dict (a view's)."""
    if style is None or isinstance(style, dict):
        return style
    return style.to_dict()


def upright_range(rows) -> dict[str, tuple[float, float] | None]:
    """Per key, (min, max) over ``rows`` = (style dict or None, outcome) of the heads that did
    not fall; None where no upright head has the measure."""
    lo: dict[str, float] = {}
    hi: dict[str, float] = {}
    for style, outcome in rows:
        if outcome in FALLEN or not style:
            continue
        for k in STYLE_KEYS:
            v = value(k, style)
            if v is not None:
                lo[k] = min(lo.get(k, v), v)
                hi[k] = max(hi.get(k, v), v)
    return {k: (lo[k], hi[k]) if k in lo else None for k in STYLE_KEYS}


def range_text(key: str, span: tuple[float, float] | None) -> str:
    """"4.0–21.5°", or :data:`NONE`."""
    if span is None:
        return NONE
    a, b = number(key, span[0]), number(key, span[1])
    return f"{a.removesuffix(WORDS[key][1])}–{b}"


def head_rows(heads) -> list[tuple[dict | None, str]]:
    """(style dict, outcome) of a LiveGeneration's heads (:class:`evolution.individual.Individual`)."""
    out = []
    for h in heads:
        ev = h.evaluation
        out.append((as_dict(ev.style) if ev is not None else None, ev.outcome.value if ev is not None else "failed"))
    return out


def panel_table(style: dict | None, ranges: dict, generation: int, index: int) -> list[str]:
    """The selected individual's eleven style values next to its generation's range over its
    upright heads: the lines of a markdown table (measure, value, range)."""
    upright = any(r is not None for r in ranges.values())
    head = f"generation {generation}, upright heads" if upright else f"generation {generation}: none upright"
    lines = [f"| style | #{index} | {head} |", "|---|---|---|"]
    for k in STYLE_KEYS:
        lines.append(f"| {name(k)} | {number(k, value(k, style))} | {range_text(k, ranges.get(k))} |")
    return lines
