"""Small helpers the panels share: number formatting and uPlot series."""

from __future__ import annotations

import numpy as np


def fmt(v, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


def series(label: str, stroke: str, dash: tuple | None = None, width: float = 2.0) -> dict:
    s = {"label": label, "stroke": stroke, "width": width}
    if dash:
        s["dash"] = dash
    return s


def empty(n: int) -> tuple[np.ndarray, ...]:
    """No data yet: one x = 0 with NaN values. (viser 1.1.1's uPlot wrapper never recovers
    its x-scale from an empty data tuple, so a chart is never given one.)"""
    return (np.zeros(1),) + tuple(np.full(1, np.nan) for _ in range(n - 1))
