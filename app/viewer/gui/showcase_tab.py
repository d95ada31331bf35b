"""The Showcase tab: the elite of a past generation alone, next to the null-AI's fall, with
filmstrips every 0.8 s (Fig. 12/13); or, on demand, the bundled walker; or *push it*: the
selected individual (else the generation's elite) re-simulated with a push of a chosen
direction, size and time, the push marked by an arrow. It shows in this browser tab only.
Each is re-simulated in a child process: the tab says so while it runs, then how long it took."""

from __future__ import annotations

import time

from ...lab import PUSH_DIRECTIONS, LabError

PUSH_DV = (0.0, 5.0, 0.1, 1.0)  # the push slider, m/s: min, max, step, default
PUSH_TIME = 2.0  # s, the default push time


class ShowcaseTab:
    def __init__(self, gui, panel):
        self.panel = panel
        view = panel.view
        self.generation = gui.add_number("generation", 0, min=0, step=1)  # this tab's own choice
        self.show_elite = gui.add_button("show elite", icon="trophy")
        self.info = gui.add_markdown("the elite of a past generation, alone, next to the null-AI's fall,"
                                     " with filmstrips every 0.8 s (Fig. 12/13)")
        self.show_elite.on_click(lambda e: view.submit(panel.guard(lambda: self._timed(
            f"generation {int(self.generation.value)}'s elite", lambda: view.showcase(int(self.generation.value))))))
        self.show_walker = gui.add_button("show the bundled walker", icon="walk")
        self.show_walker.on_click(lambda e: view.submit(panel.guard(lambda: self._timed(
            "the bundled walker", view.showcase_walker))))
        with gui.add_folder("push it"):
            gui.add_markdown("the selected individual (else the elite of the generation above), its whole"
                             " episode simulated again with a push of its base")
            self.push_direction = gui.add_dropdown("push direction", tuple(PUSH_DIRECTIONS), initial_value="back",
                                                   hint="of the way the body faces at the push")
            lo, hi, step, default = PUSH_DV
            self.push_dv = gui.add_slider("push size Δv (m/s)", lo, hi, step, default,
                                          hint="the change of the base's velocity")
            self.push_time = gui.add_number("push time (s)", PUSH_TIME, min=0.0, step=0.1)
            self.push_it = gui.add_button("push it", icon="hand-stop")
        self.push_it.on_click(lambda e: view.submit(panel.guard(self._push)))

    def _push(self) -> None:
        view = self.panel.view
        try:
            _, g, i = view.push_target()
            what = f"#{i} of generation {g} with a push"
        except LabError:  # no target: view.push says why
            what = "a push"
        direction, dv, t = str(self.push_direction.value), float(self.push_dv.value), float(self.push_time.value)
        self._timed(what, lambda: view.push(direction, dv, t), also_null=False)

    def _timed(self, what: str, show, also_null: bool = True) -> None:
        """Say what is being simulated, show it, then say what was shown and how long it took."""
        self.panel.say(f"simulating {what}{' and the null-AI' if also_null else ''} over the whole episode in DART…",
                       self.info)
        t0 = time.perf_counter()
        message = show()
        self.panel.say(f"{message} ({time.perf_counter() - t0:.1f} s)", self.info)

    def set_generations(self, n: int) -> None:
        self.generation.max = max(0, n - 1)
