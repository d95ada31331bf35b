"""The Showcase tab: the elite of a past generation alone, next to the null-AI's fall, with
filmstrips every 0.8 s (Fig. 12/13); or, on demand, the bundled walker. It shows in this browser tab only.
Both are re-simulated in a child process: the tab says so while they run, then how long it took."""

from __future__ import annotations

import time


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

    def _timed(self, what: str, show) -> None:
        """Say what is being simulated, show it, then say what was shown and how long it took."""
        self.panel.say(f"simulating {what} and the null-AI over the whole episode in DART…", self.info)
        t0 = time.perf_counter()
        message = show()
        self.panel.say(f"{message} ({time.perf_counter() - t0:.1f} s)", self.info)

    def set_generations(self, n: int) -> None:
        self.generation.max = max(0, n - 1)
