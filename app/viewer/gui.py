"""The lab's GUI panels (SPEC §7, §8): Run, Selection, Graphs, Body, Showcase.

Built declaratively on ``server.gui`` (shared by every connected browser), wired to a
:class:`~app.viewer.scene.LabView`. Graphs follow the thesis: best and mean fitness with the
null-AI's as a dashed line (Fig. 14a, Fig. 25); dropped and rejected fractions
(Fig. 14b); the fraction of families that learned by mimicking (Fig. 14c); seconds per
generation (Fig. 14d); several runs' best fitness on one graph (Fig. 25).

Every control that changes the lab (run controls, restart, marks, mode, apply & restart)
goes through :meth:`LabGui._control`: it checks the token (when the server has one; each
browser types it into its own, unshared *token* field) and runs quick lab calls at once,
slow ones (restart) on the view's background worker, so the animation never waits.
Controls that only change what is shown or read (validate, preview, showcase, compare,
upload into the editor) need no token; the slow ones run on the worker too. Errors are
shown, never raised.
"""

from __future__ import annotations

import re
import traceback

import numpy as np

from evolution.settings import PRESETS, VARIANTS
from sim.errors import BodyFileError

from ..lab.service import LabError
from .style import LEGEND, MARK_WORDS

MAX_COMPARE = 8
NAME_RE = re.compile(r"^[A-Za-z0-9_.\-]{1,64}$")
COLORS = ("#1f77b4", "#ff7f0e", "#2ca02c", "#d62728", "#9467bd", "#8c564b", "#e377c2", "#17becf")


def _series(label: str, stroke: str, dash: tuple | None = None, width: float = 2.0) -> dict:
    s = {"label": label, "stroke": stroke, "width": width}
    if dash:
        s["dash"] = dash
    return s


def _empty(n: int) -> tuple[np.ndarray, ...]:
    """No data yet: one x = 0 with NaN values. (viser 1.1.1's uPlot wrapper never recovers
    its x-scale from an empty data tuple, so a chart is never given one.)"""
    return (np.zeros(1),) + tuple(np.full(1, np.nan) for _ in range(n - 1))


def _fmt(v, digits: int = 3) -> str:
    return "–" if v is None else f"{v:.{digits}f}"


class LabGui:
    """The panels and their handles (stable labels: tests find them by these)."""

    def __init__(self, server, view):
        self.server = server
        self.view = view
        lab = view.lab
        gui = server.gui
        name, text = lab.body_text()
        self._body_loaded = text
        self.status = gui.add_markdown("**evolab** — starting…")
        self.progress = gui.add_progress_bar(0.0)
        self.progress_text = gui.add_markdown("waiting for the first evaluations")
        self.message = gui.add_markdown("")
        self.back = gui.add_button("back to the population", visible=False, icon="arrow-back-up")
        if view.token is not None:
            gui.add_markdown("🔒 This lab is reachable from the network: type its token into the *token* field"
                             " to make changes.")
        tabs = gui.add_tab_group()
        x_scale = {"x": {"time": False, "auto": True}}
        with tabs.add_tab("Run", icon="player-play"):
            self.pause = gui.add_button("pause", icon="player-pause")
            self.resume = gui.add_button("resume", icon="player-play")
            self.step = gui.add_button("run one generation", icon="player-skip-forward")
            gui.add_divider()
            self.preset = gui.add_dropdown("preset", tuple(PRESETS), initial_value=lab.options.preset)
            self.variant = gui.add_dropdown("variant", VARIANTS, initial_value=lab.options.variant)
            self.seed = gui.add_number("seed", int(lab.options.seed), min=0, step=1)
            self.restart = gui.add_button("restart", icon="refresh")
            gui.add_divider()
            self.rate = gui.add_markdown("scene: –")
        with tabs.add_tab("Selection", icon="hand-click"):
            self.selected = gui.add_markdown("nothing selected: click a body in the scene")
            self.favour = gui.add_button("favour", icon="heart", color="green")
            self.make_elite = gui.add_button("make elite", icon="crown", color="violet")
            self.veto = gui.add_button("veto", icon="ban", color="gray")
            self.clear = gui.add_button("clear mark", icon="eraser")
            gui.add_divider()
            self.mode = gui.add_dropdown("selection mode", ("fitness", "aesthetic"), initial_value="fitness",
                                         hint="aesthetic: fitness is shown but does not select; favour = pick a"
                                              " parent, then breed from the picks")
            self.breed = gui.add_button("breed from picks", icon="dna")
            gui.add_markdown(LEGEND)
            self.history = gui.add_markdown("no human actions yet")
        with tabs.add_tab("Graphs", icon="chart-line"):
            self.fitness = gui.add_uplot(
                _empty(4), ({"label": "generation"}, _series("best", "#1f77b4"), _series("mean", "#ff7f0e"),
                            _series("null-AI", "#7f7f7f", (6, 4))),
                title="fitness (Fig. 14a)", scales=x_scale, aspect=1.6)
            self.fractions = gui.add_uplot(
                _empty(3), ({"label": "generation"}, _series("dropped", "#d62728"), _series("rejected", "#9467bd")),
                title="dropped / rejected (Fig. 14b)", scales={**x_scale, "y": {"auto": False, "range": (0, 1)}},
                aspect=1.6)
            self.mimic = gui.add_uplot(
                _empty(2), ({"label": "generation"}, _series("learned by mimicking", "#2ca02c")),
                title="learned by mimicking (Fig. 14c)", scales={**x_scale, "y": {"auto": False, "range": (0, 1)}},
                aspect=1.6)
            self.seconds = gui.add_uplot(
                _empty(2), ({"label": "generation"}, _series("seconds", "#8c564b")),
                title="seconds per generation (Fig. 14d)", scales=x_scale, aspect=1.6)
            gui.add_divider()
            self.compare_runs = gui.add_text("compare runs", "", hint="run ids, e.g. '1, 3, 4'; empty: the newest"
                                                                      f" {MAX_COMPARE} runs of the store")
            self.compare = gui.add_button("compare", icon="chart-dots")
            self.comparison = None
            self._compared: set[int] = set()
            self.comparison_folder = gui.add_folder("comparison (Fig. 25)")
        with tabs.add_tab("Body", icon="pencil"):
            self.body_name = gui.add_text("body name", name)
            self.body_text = gui.add_text("body file", text, multiline=True)
            self.body_status = gui.add_markdown("the current run's body")
            self.validate = gui.add_button("validate", icon="check")
            self.preview = gui.add_button("preview", icon="eye")
            self.apply = gui.add_button("apply & restart", icon="refresh")
            self.upload = gui.add_upload_button("upload .body", icon="upload")
        with tabs.add_tab("Showcase", icon="movie"):
            self.showcase_generation = gui.add_number("generation", 0, min=0, step=1)
            self.show_elite = gui.add_button("show elite", icon="trophy")
            self.showcase_info = gui.add_markdown("the elite of a past generation, alone, next to the null-AI's fall,"
                                                  " with filmstrips every 0.8 s (Fig. 12/13)")
        self._wire()

    # ---- wiring ----------------------------------------------------------------------
    def _wire(self) -> None:
        v, lab = self.view, self.view.lab
        self.back.on_click(lambda e: v.back_to_population())
        self.pause.on_click(self._control(lambda e: (lab.pause(), "paused after the generation in flight")[1]))
        self.resume.on_click(self._control(lambda e: (lab.resume(), "resumed")[1]))
        self.step.on_click(self._control(lambda e: (lab.step(), "running one generation")[1]))
        self.breed.on_click(self._control(lambda e: (lab.step(), "breeding the next generation from the picks")[1]))
        self.restart.on_click(self._control(self._restart, slow=True))
        for button, action in ((self.favour, "favour"), (self.make_elite, "elite"), (self.veto, "veto"),
                               (self.clear, "clear")):
            button.on_click(self._control(lambda e, a=action: v.mark_selected(a)))
        self.mode.on_update(self._mode)
        self.compare.on_click(lambda e: v.submit(self._guard(self.show_comparison)))
        self.validate.on_click(lambda e: self._validate())
        self.preview.on_click(lambda e: v.submit(self._guard(lambda: self._preview(e))))
        self.apply.on_click(self._control(self._apply, slow=True))
        self.upload.on_upload(self._upload)
        self.body_text.on_update(self._edited)
        self.show_elite.on_click(
            lambda e: v.submit(self._guard(lambda: self._say(v.showcase(int(self.showcase_generation.value)),
                                                             self.showcase_info))))

    def _say(self, text: str, where=None) -> None:
        (where or self.message).content = text

    def _guard(self, fn):
        def run():
            try:
                fn()
            except Exception as e:  # shown, never raised into viser's thread pool
                traceback.print_exc()
                self._say(f"⚠️ {type(e).__name__}: {e}")
        return run

    def _control(self, fn, slow: bool = False):
        """A state-changing control: token check, then ``fn(event)`` → message shown."""

        def run(event):
            try:
                msg = fn(event)
            except LabError as e:
                msg = f"⚠️ {e}"
            except BodyFileError as e:
                msg = f"❌ `` {e.line}:{e.column}: {e.message} ``"
            except Exception as e:
                traceback.print_exc()
                msg = f"⚠️ {type(e).__name__}: {e}"
            if msg:
                self._say(msg)

        def callback(event):
            if not self.view.allowed(event.client_id):
                self._refuse(event)
                return
            if slow:
                self.view.submit(run, event)
            else:
                run(event)

        return callback

    def _refuse(self, event) -> None:
        if event.client is not None:
            event.client.add_notification("token required", "type this lab's token into the 'token' field first",
                                          color="red", auto_close_seconds=5.0)

    # ---- controls ------------------------------------------------------------------------
    def _restart(self, event) -> str:
        lab = self.view.lab
        run_id = lab.restart(preset=self.preset.value, variant=self.variant.value, seed=int(self.seed.value))
        return f"restarted: run {run_id} ({self.preset.value}, {self.variant.value}, seed {int(self.seed.value)})"

    def _mode(self, event) -> None:
        if event.client is None:  # set by the server itself
            return
        lab = self.view.lab
        if not self.view.allowed(event.client_id):
            self._refuse(event)
            self.mode.value = lab.runner.mode if lab.runner else "fitness"
            return
        try:
            lab.set_mode(self.mode.value)
            self._say("aesthetic selection: favour = pick a parent; then *breed from picks*"
                      if self.mode.value == "aesthetic" else "fitness selection (human marks still apply)")
        except Exception as e:
            self._say(f"⚠️ {e}")

    def _body_input(self):
        name = self.body_name.value.strip() or "body"
        if not NAME_RE.match(name):
            raise ValueError("the body name may use letters, digits, '_', '.', '-' (at most 64)")
        return name, self.body_text.value

    def _validate(self):
        """Parse the editor's text; show the first error's LINE:COLUMN; change nothing."""
        try:
            name, text = self._body_input()
            body = self.view.lab.validate_body(text, name)
        except BodyFileError as e:
            self._say(f"❌ `` {e.line}:{e.column}: {e.message} ``", self.body_status)
            return None
        except Exception as e:
            self._say(f"❌ {e}", self.body_status)
            return None
        self._say(f"✅ valid: {len(body.segments)} segments, {len(body.joints)} joints ({body.n_ball}"
                  f" ball-and-socket, {body.n_hinge} hinge), {body.dof} DOF", self.body_status)
        return body

    def _preview(self, event) -> None:
        body = self._validate()
        if body is not None:
            self._say(self.view.preview(body))

    def _apply(self, event) -> str | None:
        if self._validate() is None:
            return None
        name, text = self._body_input()
        old = self.view.lab.runner.run_id if self.view.lab.runner else None
        run_id = self.view.lab.restart(body_text=text, body_name=name)
        self._body_loaded = text
        self._say(f"✅ applied: run {run_id} with body {name}", self.body_status)
        return f"restarted: run {run_id} with the edited body {name}" + (f" (run {old} stays in the store)"
                                                                          if old is not None else "")

    def _upload(self, event) -> None:
        f = self.upload.value
        try:
            text = f.content.decode("utf-8")
        except UnicodeDecodeError:
            self._say("❌ the uploaded file is not UTF-8 text", self.body_status)
            return
        stem = re.sub(r"[^A-Za-z0-9_.\-]", "_", f.name.rsplit("/", 1)[-1].removesuffix(".body"))[:64] or "body"
        self.body_name.value = stem
        self.body_text.value = text
        self._validate()

    def _edited(self, event) -> None:
        if self.body_text.value != self._body_loaded:
            n = self.body_text.value.count("\n") + 1
            self._say(f"edited ({n} lines): not validated yet", self.body_status)

    # ---- displays (called by the view, from any thread) ---------------------------------------
    def show_status(self, info: dict) -> None:
        if info.get("id") is None:
            self.status.content = "**evolab** — starting…"
            return
        parts = [f"**run {info['id']}** · {info['status']}",
                 f"generation {info['generation']}/{info['generations_target']} done",
                 f"best {_fmt(info.get('best'))}", f"null-AI {_fmt(info.get('null_fitness'))}",
                 f"mode {info['mode']}"]
        if info.get("paused") and info["status"] == "running":
            parts.append("pausing")
        tail = f"{info['body']} · {info['preset']} · {info['variant']} · seed {info['seed']}"
        if info.get("parent_run") is not None:
            tail += f" · from run {info['parent_run']}"
        err = f"\n\n⚠️ {info['error']}" if info.get("error") else ""
        self.status.content = " · ".join(parts) + "  \n" + tail + err

    def show_progress(self, generation: int, done: int, total: int, elapsed: float) -> None:
        frac = done / total if total else 0.0
        self.progress.value = float(max(0.0, min(100.0, 100.0 * frac)))
        eta = elapsed / done * (total - done) if done else None
        self.progress_text.content = (f"generation {generation}: {done}/{total} evaluations · {elapsed:.1f} s"
                                      + (f" · ETA {eta:.1f} s" if eta is not None else ""))

    def show_rate(self, hz: float, instances: int, loop: float) -> None:
        self.rate.content = (f"scene: {hz:.1f} updates/s (server-side) · {instances} instances ·"
                             f" loop {loop:.2f} s")

    def show_view(self, view: str) -> None:
        self.back.visible = view not in ("population", "waiting")

    def show_selected(self) -> None:
        v = self.view
        live, i = v.live, v.selected
        if live is None or i is None or v.selected_generation != live.generation:
            self.selected.content = "nothing selected: click a body in the scene"
            return
        h = live.heads[i]
        ev = h.evaluation
        mark = live.marks[i] if i < len(live.marks) else None
        elite = live.stats.get("elite_index") == i if live.stats else False
        self.selected.content = (
            f"selected: **#{i}** of generation {live.generation}" + (" ★ elite" if elite else "") + "  \n"
            f"fitness {h.fitness:.4f} · {ev.outcome.value if ev else '?'} · {ev.steps if ev else '?'} steps ·"
            f" origin {h.origin} · mark: {MARK_WORDS.get(mark, 'none') if mark else 'none'}")

    def show_history(self) -> None:
        runner = self.view.lab.runner
        if runner is None:
            return
        acts = self.view.lab.store.actions(runner.run_id)
        if not acts:
            self.history.content = "no human actions yet"
            return
        lines = ["**history** (generation, individual, action, applied at)"]
        for a in acts[-30:]:
            applied = (f"applied at generation {a['applied_generation']}" if a["applied_generation"] is not None
                       else "pending")
            lines.append(f"- generation {a['generation']}, #{a['index']}: {a['action']} — {applied}")
        self.history.content = "\n".join(lines)

    def show_graphs(self, run_id: int) -> None:
        lab = self.view.lab
        gens = lab.store.generations(run_id)
        x = np.array([g["generation"] for g in gens], float)
        col = lambda k: np.array([float(g.get(k) or 0.0) for g in gens], float)  # noqa: E731
        null = lab.runner.null_fitness if lab.runner is not None else None
        nulls = np.array([g.get("null_fitness") if g.get("null_fitness") is not None else (null or 0.0)
                          for g in gens], float)
        self.showcase_generation.max = max(0, len(gens) - 1)
        if not gens:
            for chart, n in ((self.fitness, 4), (self.fractions, 3), (self.mimic, 2), (self.seconds, 2)):
                chart.data = _empty(n)
            return
        self.fitness.data = (x, col("best"), col("mean"), nulls)
        self.fractions.data = (x, col("dropped"), col("rejected"))
        self.mimic.data = (x, col("learned_by_mimicking"))
        self.seconds.data = (x, col("seconds"))

    def show_comparison(self, quiet: bool = False) -> None:
        """Best fitness of several runs on one graph (Fig. 25)."""
        store = self.view.lab.store
        say = (lambda text: None) if quiet else self._say
        text = self.compare_runs.value.strip()
        if text:
            try:
                ids = [int(t) for t in re.split(r"[,\s]+", text) if t][:MAX_COMPARE]
            except ValueError:
                say("⚠️ compare runs: give run ids separated by commas, e.g. '1, 3'")
                return
        else:
            ids = sorted(r.id for r in store.list_runs()[:MAX_COMPARE])
        runs = []
        for rid in ids:
            rec = store.get_run(rid)
            if rec is None:
                say(f"⚠️ compare runs: no run {rid}")
                return
            runs.append((rec, [g["best"] for g in store.generations(rid)]))
        runs = [(rec, b) for rec, b in runs if b]
        if not runs:
            say("⚠️ compare runs: none of them has a complete generation yet")
            return
        n = max(len(b) for _, b in runs)
        data = [np.arange(n, dtype=float)]
        series = [{"label": "generation"}]
        for k, (rec, b) in enumerate(runs):
            y = np.full(n, np.nan)
            y[:len(b)] = b
            data.append(y)
            series.append(_series(f"run {rec.id} ({rec.body_name}, {rec.variant})", COLORS[k % len(COLORS)]))
        if self.comparison is not None and [x["label"] for x in self.comparison.series] == [
                x["label"] for x in series]:
            self.comparison.data = tuple(data)  # same runs: new points only (keeps the user's zoom)
        else:
            if self.comparison is not None:
                self.comparison.remove()
            with self.comparison_folder:
                self.comparison = self.server.gui.add_uplot(
                    tuple(data), tuple(series), title="best fitness by run (Fig. 25)",
                    scales={"x": {"time": False, "auto": True}}, aspect=1.4)
        self._compared = {rec.id for rec, _ in runs}
        if not quiet:
            self._say(f"comparing runs {', '.join(str(r.id) for r, _ in runs)}")

    # ---- lab events -------------------------------------------------------------------------------
    def on_run(self, run_id: int) -> None:
        lab = self.view.lab
        self.show_status(lab.run_info())
        self.show_graphs(run_id)
        self.show_history()
        self.show_selected()
        self.progress.value = 0.0
        self.progress_text.content = f"run {run_id}: starting generation 0"
        rec = lab.store.get_run(run_id)
        if rec is not None:
            self.preset.value, self.variant.value, self.seed.value = rec.preset, rec.variant, int(rec.seed)
            if rec.body_text != self._body_loaded and self.body_text.value == self._body_loaded:
                self._body_loaded = rec.body_text  # follow the run's body unless the user is editing
                self.body_name.value = rec.body_name
                self.body_text.value = rec.body_text
                self._say("the current run's body", self.body_status)
        if lab.runner is not None:
            self.mode.value = lab.runner.mode

    def on_generation(self, live) -> None:
        self.show_status(self.view.lab.run_info())
        self.show_graphs(live.run_id)
        self.show_history()
        self.show_selected()
        self.progress.value = 100.0
        if self.comparison is None or live.run_id in self._compared or not self.compare_runs.value.strip():
            # keep the comparison current (by default: the newest runs, this one included)
            self.show_comparison(quiet=True)
        s = live.stats or {}
        self.progress_text.content = (f"generation {live.generation} complete: best {_fmt(s.get('best'))},"
                                      f" mean {_fmt(s.get('mean'))}, {s.get('evaluations', '?')} evaluations in"
                                      f" {_fmt(s.get('seconds'), 1)} s")
