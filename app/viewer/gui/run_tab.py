"""The Run tab: pause, resume, one generation; restart with a preset, variant and seed; the
scene's diagnostics (update rate, instances) in a closed folder."""

from __future__ import annotations

from ...lab import PRESETS, VARIANTS


class RunTab:
    def __init__(self, gui, panel):
        lab = panel.lab
        o = lab.options
        self.pause = gui.add_button("pause", icon="player-pause")
        self.pause.on_click(panel.control(self._pause))
        self.resume = gui.add_button("resume", icon="player-play")
        self.resume.on_click(panel.control(lambda e: (lab.resume(), "resumed")[1]))
        self.step = gui.add_button("run one generation", icon="player-skip-forward")
        self.step.on_click(panel.control(self._step))
        gui.add_divider()
        self.preset = panel.shared(gui.add_dropdown("preset", tuple(PRESETS), initial_value=o.preset))
        self.variant = panel.shared(gui.add_dropdown("variant", VARIANTS, initial_value=o.variant))
        self.seed = panel.shared(gui.add_number("seed", int(o.seed), min=0, step=1))
        self.restart = gui.add_button("restart", icon="refresh")
        self.restart.on_click(panel.control(self._restart, slow=True))
        with gui.add_folder("diagnostics", expand_by_default=False):
            self.rate = gui.add_markdown("scene: –")
        self.panel = panel

    def _pause(self, event) -> str:
        self.panel.lab.pause()
        snap = self.panel.lab.snapshot()
        if snap.pausing_after is not None:
            return f"pausing after generation {snap.pausing_after} (in flight)"
        return f"paused: {snap.generation} generations complete"

    def _step(self, event) -> str:
        lab = self.panel.lab
        before = lab.snapshot()
        lab.step()
        n = before.in_flight + 1 if before.in_flight is not None else before.generation
        return f"running one generation: generation {n}"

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
