"""The Run tab: pause, resume, one generation; restart with a preset, variant, seed and terrain
(:mod:`sim.terrain`); the current run's settings in words (its ground, its episode); the
scene's diagnostics (update rate, instances) in a closed folder."""

from __future__ import annotations

from sim.terrain import Terrain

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
        self.terrain = panel.shared(gui.add_text("terrain", o.terrain or "flat",
                                                 hint="flat, slope:DEG, steps:HEIGHT_M[:SEED], rough:AMPLITUDE_M[:SEED]"))
        self.restart = gui.add_button("restart", icon="refresh")
        self.restart.on_click(panel.control(self._restart, slow=True))
        self.settings = gui.add_markdown("settings: –")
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
        terrain = self.terrain.value.strip() or "flat"
        run_id = self.panel.lab.restart(preset=preset, variant=variant, seed=seed, terrain=terrain)
        return f"restarted: run {run_id} ({preset}, {variant}, seed {seed}, terrain {terrain})"

    def follow(self, run) -> None:
        """Show the current run's preset, variant, seed and terrain, and its settings in words."""
        if run.id is not None:
            self.preset.value, self.variant.value, self.seed.value = run.preset, run.variant, int(run.seed)
            if run.settings:
                self.terrain.value = run.settings["physics"].get("terrain", "flat")
            self.settings.content = settings_text(run.settings)

    def show_rate(self, hz: float, instances: int, loop: float) -> None:
        self.rate.content = f"scene: {hz:.1f} updates/s (server-side) · {instances} instances · loop {loop:.2f} s"


def settings_text(settings: dict | None) -> str:
    """A run's physics in words: its terrain (spec and meaning) and its episode
    (``RunConfig.settings()``; a run stored before terrains: flat)."""
    if not settings:
        return "settings: –"
    ph = settings.get("physics") or {}
    spec = ph.get("terrain", "flat")
    seconds = ph.get("episode_steps", 500) * ph.get("control_dt", 0.01)
    return f"terrain **{spec}** ({Terrain.parse(spec).describe()}) · episodes of {seconds:g} s"
