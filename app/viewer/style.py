"""How the lab draws and names individuals: outcome, elite and mark colours, the legend."""

from __future__ import annotations

OUTCOME_COLORS = {  # dark enough to stay distinct under the environment lighting
    "completed": (30, 90, 210),
    "dropped": (105, 115, 130),  # the commonest outcome early on: a quiet slate
    "rejected": (190, 25, 25),
    "stopped-late": (225, 115, 0),
    "failed": (25, 25, 25),
}
ELITE_COLOR = (245, 195, 0)
MARK_COLORS = {"favour": (20, 150, 50), "elite": (125, 25, 170), "veto": (240, 240, 240)}
NEUTRAL_COLOR = (120, 144, 156)
NULL_COLOR = (150, 150, 150)
LEGEND_ITEMS = (("completed", OUTCOME_COLORS["completed"]), ("dropped", OUTCOME_COLORS["dropped"]),
                ("rejected", OUTCOME_COLORS["rejected"]), ("stopped-late", OUTCOME_COLORS["stopped-late"]),
                ("failed", OUTCOME_COLORS["failed"]), ("elite (best fitness)", ELITE_COLOR),
                ("favoured", MARK_COLORS["favour"]), ("made elite", MARK_COLORS["elite"]),
                ("vetoed", MARK_COLORS["veto"]))
LEGEND = (" · ".join(f'<span style="color:rgb{c}">■</span> {name}' for name, c in LEGEND_ITEMS)
          + " · lighter = selected")
MARK_WORDS = {"favour": "favoured", "elite": "made elite", "veto": "vetoed"}
