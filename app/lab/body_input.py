"""Body files typed or uploaded into the lab: the limits, then the parser (docs/design.md §2).

This is where a body enters from either UI, so it is checked here, once: the name, the
size, then the grammar and semantics (``BodyFileError`` with ``FILE:LINE:COLUMN``).
"""

from __future__ import annotations

import re

from sim.body import Body
from sim.parser import MAX_BODY_BYTES, MAX_SEGMENTS, parse_body

from .errors import InvalidRequest

BODY_NAME = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")


def parse_body_input(text: str, name: str = "body") -> Body:
    if not BODY_NAME.match(name):
        raise InvalidRequest(f"the body name may use letters, digits, '_', '.', '-' (1 to 64), found {name!r}")
    size = len(text.encode("utf-8"))
    if size > MAX_BODY_BYTES:
        raise InvalidRequest(f"body file too large: {size} bytes (at most {MAX_BODY_BYTES})")
    return parse_body(text, f"{name}.body", name=name, max_segments=MAX_SEGMENTS)
