"""How the lab draws and names individuals: outcome, elite and mark colours, the legend.

The colours are told apart: every two of the outcomes, the elite, the marks, the selection's
outline and the ground plane differ by at least 40 in CIELAB (ΔE*ab; ``tests/test_colors.py``).
A selected body keeps its own colour (a lighter shade made a blue body look grey): it is
drawn inside an outline of :data:`HALO_COLOR` (:meth:`app.viewer.stage.Stage.set_halo`)."""

from __future__ import annotations

from evolution.evaluation.fitness import Outcome

OUTCOME_COLORS = {  # dark enough to stay distinct under the environment lighting
    Outcome.COMPLETED.value: (30, 90, 210),
    Outcome.DROPPED.value: (105, 115, 130),  # the commonest outcome early on: a quiet slate
    Outcome.REJECTED.value: (190, 25, 25),
    Outcome.STOPPED_LATE.value: (120, 70, 30),  # brown: an orange was taken for the elite's gold
    Outcome.FAILED.value: (25, 25, 25),
}
ELITE_COLOR = (245, 195, 0)
# made elite a dark plum (a purple sat too near the completed blue), veto pink (white vanished on the ground)
MARK_COLORS = {"favour": (20, 150, 50), "elite": (90, 20, 100), "veto": (235, 110, 190)}
NEUTRAL_COLOR = (120, 144, 156)
GROUND_COLOR = (236, 239, 241)  # the stage's ground plane
TERRAIN_COLOR = (196, 178, 138)  # the boxes of a terrain (sim.terrain): sand, under every body colour
NULL_COLOR = (150, 150, 150)
MARK_WORDS = {"favour": "favoured", "elite": "made elite", "veto": "vetoed"}  # the marks of evolution.strategies.breeding.MARKS
STANDING_WORDS = {"more": "more like", "less": "less like"}  # the standing preferences (docs/design.md §7, §10)
HALO_COLOR = (0, 230, 230)  # the outline around the selected body: a cyan no outcome or mark uses
PUSH_COLOR = (255, 40, 0)  # the showcase's push arrow: a vivid red-orange against the gold body and the pale ground
PAIR_COLORS = ((40, 110, 220), (200, 60, 150))  # "A" (blue) and "B" (magenta) of a pairwise question
LEGEND_ITEMS = (tuple(OUTCOME_COLORS.items()) + (("elite (best fitness)", ELITE_COLOR),)
                + tuple((MARK_WORDS[m], c) for m, c in MARK_COLORS.items()))
LEGEND = (" · ".join(f'<span style="color:rgb{c}">■</span> {name}' for name, c in LEGEND_ITEMS)
          + f' · <span style="color:rgb{HALO_COLOR}">□</span> selected (outlined)')


def lighten(c, amount: float = 0.5) -> tuple[int, int, int]:
    return tuple(int(round(v + (255 - v) * amount)) for v in c)


def individual_color(outcome: str, elite: bool, mark: str | None) -> tuple[int, int, int]:
    """Outcome as base colour, the elite gold, a human mark overriding both."""
    c = OUTCOME_COLORS.get(outcome, NEUTRAL_COLOR)
    if elite:
        c = ELITE_COLOR
    if mark in MARK_COLORS:
        c = MARK_COLORS[mark]
    return c
