"""The Body tab (SPEC §1, §2): the body file in an editor; validate (the first error's
LINE:COLUMN, nothing changes), preview (the body at rest, DART output), apply & restart
(a new run with it), upload a ``.body`` file."""

from __future__ import annotations

import re

from sim.errors import BodyFileError


class BodyTab:
    def __init__(self, gui, panel):
        self.panel = panel
        view = panel.view
        body = panel.lab.body()
        self._loaded = body.text  # what the editor held when it last followed the run
        self.name = panel.shared(gui.add_text("body name", body.name))
        self.text = panel.shared(gui.add_text("body file", body.text, multiline=True))
        self.text.on_update(self._edited)
        self.status = gui.add_markdown("the current run's body")
        self.validate = gui.add_button("validate", icon="check")
        self.validate.on_click(panel.gated(lambda e: self._validate()))
        self.preview = gui.add_button("preview", icon="eye")
        self.preview.on_click(panel.gated(lambda e: view.submit(panel.guard(self._preview))))
        self.keep = panel.shared(gui.add_checkbox("keep the population (remapped)", False))
        self.apply = gui.add_button("apply & restart", icon="refresh")
        self.apply.on_click(panel.control(self._apply, slow=True))
        self.upload = gui.add_upload_button("upload .body", icon="upload")
        self.upload.on_upload(panel.gated(self._upload))

    def _say(self, text: str) -> None:
        self.panel.say(text, self.status)

    def _input(self) -> tuple[str, str]:
        return self.name.value.strip() or "body", self.text.value

    def _validate(self):
        """Parse the editor's text; show the first error's LINE:COLUMN; change nothing."""
        name, text = self._input()
        try:
            body = self.panel.lab.validate_body(text, name)
        except BodyFileError as e:
            self._say(f"❌ `` {e.line}:{e.column}: {e.message} ``")
            return None
        except Exception as e:
            self._say(f"❌ {e}")
            return None
        self._say(f"✅ valid: {len(body.segments)} segments, {len(body.joints)} joints ({body.n_ball}"
                  f" ball-and-socket, {body.n_hinge} hinge), {body.dof} DOF")
        return body

    def _preview(self) -> None:
        body = self._validate()
        if body is not None:
            self.panel.say(self.panel.view.preview(body))

    def _apply(self, event) -> str | None:
        if self._validate() is None:
            return None
        name, text = self._input()
        lab = self.panel.lab
        old = lab.current_run_id
        run_id = lab.restart(body_text=text, body_name=name, keep_population=self.keep.value)
        self._loaded = text
        if self.keep.value:  # how many weights were carried (issue 12)
            self._say(f"applied: {lab.fork_message(run_id)}")
            return lab.fork_message(run_id)
        self._say(f"✅ applied: run {run_id} with body {name}")
        return f"restarted: run {run_id} with the edited body {name}" + (f" (run {old} stays in the store)"
                                                                          if old is not None else "")

    def _upload(self, event) -> None:
        f = self.upload.value
        try:
            text = f.content.decode("utf-8")
        except UnicodeDecodeError:
            self._say("❌ the uploaded file is not UTF-8 text")
            return
        stem = re.sub(r"[^A-Za-z0-9_.\-]", "_", f.name.rsplit("/", 1)[-1].removesuffix(".body"))[:64] or "body"
        self.name.value = stem
        self.text.value = text
        self._validate()

    def _edited(self, event) -> None:
        if self.text.value != self._loaded:
            n = self.text.value.count("\n") + 1
            self._say(f"edited ({n} lines): not validated yet")

    def follow(self, body) -> None:
        """Follow the current run's body (a BodyView) unless the user is editing."""
        if body.text != self._loaded and self.text.value == self._loaded:
            self._loaded = body.text
            self.name.value = body.name
            self.text.value = body.text
            self._say("the current run's body")
