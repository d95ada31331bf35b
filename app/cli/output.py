"""How the commands print: JSON for ``--json``, aligned text otherwise."""

from __future__ import annotations

import json
from dataclasses import asdict, is_dataclass


def plain(v):
    """Records (frozen dataclasses) and lists of them as JSON-ready data."""
    if is_dataclass(v) and not isinstance(v, type):
        return asdict(v)
    if isinstance(v, (list, tuple)):
        return [plain(x) for x in v]
    if isinstance(v, dict):
        return {k: plain(x) for k, x in v.items()}
    return v


def emit(data: dict, as_json: bool, text: str) -> None:
    print(json.dumps(plain(data), indent=2) if as_json else text)


def fmt(v, digits: int = 3) -> str:
    if v is None:
        return "never"
    if isinstance(v, float):
        return f"{v:.{digits}f}"
    return str(v)
