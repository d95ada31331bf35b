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
EDITED = re.compile(r"^(?P<base>.+?)-edited-(?P<n>\d+)$")  # "humanoid-edited-2": the second edit of humanoid


def edited_name(name: str, text: str, current_name: str, current_text: str, taken) -> str:
    """The name a body gets when it enters the lab: an edited text under the current body's
    name (the person did not rename it) becomes ``BASE-edited-N``, N one more than any taken
    name's (``taken``: the stored runs' body names), so two different bodies never share a
    name in the run browser and the legend; a new name, or the unchanged text, stays as it is."""
    if name != current_name or text == current_text:
        return name
    m = EDITED.match(name)
    base = m["base"] if m else name
    used = [int(t["n"]) for t in map(EDITED.match, taken) if t is not None and t["base"] == base]
    return f"{base}-edited-{max(used, default=0) + 1}"[-64:]


def parse_body_input(text: str, name: str = "body") -> Body:
    if not BODY_NAME.match(name):
        raise InvalidRequest(f"the body name may use letters, digits, '_', '.', '-' (1 to 64), found {name!r}")
    size = len(text.encode("utf-8"))
    if size > MAX_BODY_BYTES:
        raise InvalidRequest(f"body file too large: {size} bytes (at most {MAX_BODY_BYTES})")
    return parse_body(text, f"{name}.body", name=name, max_segments=MAX_SEGMENTS)
