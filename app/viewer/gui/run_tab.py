"""The Run tab: pause, resume, one generation; restart with a preset, variant and seed."""

from __future__ import annotations

from ...lab import PRESETS, VARIANTS


class RunTab:
    def __init__(self, gui, panel):
        lab = panel.lab
        o = lab.options
        self.pause = gui.add_button("pause", icon="player-pause")
        self.pause.on_click(panel.control(lambda e: (lab.pause(), "paused after the generation in flight")[1]))
        self.resume = gui.add_button("resume", icon="player-play")
        self.resume.on_click(panel.control(lambda e: (lab.resume(), "resumed")[1]))
        self.step = gui.add_button("run one generation", icon="player-skip-forward")
        self.step.on_click(panel.control(lambda e: (lab.step(), "running one generation")[1]))
        gui.add_divider()
        self.preset = panel.shared(gui.add_dropdown("preset", tuple(PRESETS), initial_value=o.preset))
        self.variant = panel.shared(gui.add_dropdown("variant", VARIANTS, initial_value=o.variant))
        self.seed = panel.shared(gui.add_number("seed", int(o.seed), min=0, step=1))
        self.restart = gui.add_button("restart", icon="refresh")
        self.restart.on_click(panel.control(self._restart, slow=True))
        gui.add_divider()
        self.rate = gui.add_markdown("scene: –")
        self.panel = panel

    def _restart(self, event) -> str:
        preset, variant, seed = self.preset.value, self.variant.value, int(self.seed.value)
        run_id = self.panel.lab.restart(preset=preset, variant=variant, seed=seed)
        return f"restarted: run {run_id} ({preset}, {variant}, seed {seed})"

    def follow(self, run) -> None:
        """Show the current run's preset, variant and seed."""
        if run.id is not None:
            self.preset.value, self.variant.value, self.seed.value = run.preset, run.variant, int(run.seed)

    def show_rate(self, hz: float, instances: int, loop: float) -> None:
        self.rate.content = f"scene: {hz:.1f} updates/s (server-side) · {instances} instances · loop {loop:.2f} s"
