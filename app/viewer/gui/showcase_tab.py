"""The Showcase tab: the elite of a past generation alone, next to the null-AI's fall, with
filmstrips every 0.8 s (Fig. 12/13); or, on demand, the bundled walker. It shows in this browser tab only."""

from __future__ import annotations


class ShowcaseTab:
    def __init__(self, gui, panel):
        view = panel.view
        self.generation = gui.add_number("generation", 0, min=0, step=1)  # this tab's own choice
        self.show_elite = gui.add_button("show elite", icon="trophy")
        self.info = gui.add_markdown("the elite of a past generation, alone, next to the null-AI's fall,"
                                     " with filmstrips every 0.8 s (Fig. 12/13)")
        self.show_elite.on_click(lambda e: view.submit(panel.guard(
            lambda: panel.say(view.showcase(int(self.generation.value)), self.info))))
        self.show_walker = gui.add_button("show the bundled walker", icon="walk")
        self.show_walker.on_click(lambda e: view.submit(panel.guard(
            lambda: panel.say(view.showcase_walker(), self.info))))

    def set_generations(self, n: int) -> None:
        self.generation.max = max(0, n - 1)
