"""The Tree tab: *fork from here* (a new current run from generation G of the run
this browser shows, optionally with a new seed), *download replay* (generation G's replay
loop or its elite's showcase as a zip that plays from any static file server), and the
*ancestors* of the selected individual replaying next to it."""

from __future__ import annotations

from ..ancestors import ancestors_tableau
from ..replay_export import replay_zip


class TreeTab:
    def __init__(self, gui, panel):
        self.panel = panel
        view = panel.view
        self.generation = panel.shared(gui.add_number("tree generation", 0, min=0, step=1))
        self.seed = panel.shared(gui.add_text("fork seed", "", hint="empty: the parent's generator (reproduces it)"))
        self.fork = gui.add_button("fork from here", icon="git-fork")
        self.fork.on_click(panel.control(self._fork, slow=True))
        self.download = gui.add_button("download replay", icon="download")
        self.download.on_click(lambda e: view.submit(panel.guard(lambda: self._download(e, False))))
        self.download_elite = gui.add_button("download elite replay", icon="trophy")
        self.download_elite.on_click(lambda e: view.submit(panel.guard(lambda: self._download(e, True))))
        self.ancestors = gui.add_button("show ancestors", icon="hierarchy")
        self.ancestors.on_click(lambda e: view.submit(panel.guard(self._ancestors)))
        self.info = gui.add_markdown("fork the run shown here at a generation (nothing changed and no seed: it"
                                     " reproduces the run), download a replay, or see the selected individual"
                                     " next to its parents and grandparents")

    # ---- what this browser shows --------------------------------------------------------------
    def _run_id(self) -> int | None:
        """The run this browser has opened, else the current run."""
        opened = self.panel.view.opened
        return opened if opened is not None else self.panel.lab.current_run_id

    def _say(self, text: str) -> None:
        self.panel.say(text, self.info)

    # ---- actions ---------------------------------------------------------------------------------
    def _fork(self, event) -> str:
        run_id = self._run_id()
        if run_id is None:
            return "no run yet"
        seed_text = self.seed.value.strip()
        if seed_text and not seed_text.isdigit():
            return f"the fork seed must be a whole number >= 0 or empty, found {seed_text!r}"
        f = self.panel.lab.fork(run_id, int(self.generation.value), seed=int(seed_text) if seed_text else None)
        self._say(f.message)
        return f.message

    def _download(self, event, elite: bool) -> None:
        run_id = self._run_id()
        if run_id is None or event.client is None:
            return
        try:
            src = self.panel.lab.replay_source(run_id, int(self.generation.value), elite)
        except Exception as e:  # LabError: one line
            self._say(f"cannot export: {e}")
            return
        name, data = replay_zip(src)
        event.client.send_file_download(name, data, save_immediately=True)  # one click: saved, no link to click
        self._say(f"sent {name} ({len(data) / 1e6:.1f} MB): unzip it and serve the directory with"
                  " `python -m http.server`, then open /")

    def _ancestors(self) -> None:
        view = self.panel.view
        live, index, generation = view.live, view.selected, view.selected_generation
        if index is None or generation is None or live is None:
            self._say("select an individual first (click it in the scene or pick it in Selection)")
            return
        try:
            anc = self.panel.lab.ancestors(live.run_id, generation, index)
            tab, line = ancestors_tableau(anc)
        except Exception as e:
            self._say(f"no ancestors view: {e}")
            return
        view.show_tableau(tab)
        self._say(line)
