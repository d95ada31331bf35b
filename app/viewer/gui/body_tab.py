"""The Body tab (docs/design.md §1, §2): the body file in a tall editor; validate (the first error's
LINE:COLUMN and a numbered excerpt around it with the line marked, nothing changes),
preview (the edited body at rest next to the current one, DART output), apply & restart
(a new run with it), upload a ``.body`` file, download the current run's body file; and
the direct way: choose a segment (in the list, or by clicking it in the preview) and set its
width, length and depth with sliders — the file's numbers that must change with it change
in the text (:mod:`sim.body_edit`), and the preview follows — and its mass in kg (its
``segmentMass`` statement; without one the mass follows the volume, §7.1.1)."""

from __future__ import annotations

import re

from sim.body_edit import (AXES, explicit_mass, resize_segment, segment_dims, segment_mass, segment_names,
                           set_segment_mass)
from sim.errors import BodyFileError

EDITOR_HEIGHT = "30em"  # viser's multiline text is 2..6 rows; a body file is hundreds of lines
CONTEXT = 3  # lines shown before and after the error line
RULE_NOTE = "mass follows the volume (§7.1.1) until the mass slider sets it"
EXPLICIT_NOTE = "mass set in the file (`segmentMass`): a resize keeps it"


def error_excerpt(text: str, line: int, column: int, message: str, context: int = CONTEXT) -> str:
    """A numbered excerpt of ``text`` around ``line`` (1-based) as a markdown code block:
    the error line marked ``>``, a caret under ``column`` with the message beside it."""
    lines = text.split("\n")
    lo, hi = max(1, line - context), min(len(lines), line + context)
    width = len(str(hi))
    out = []
    for k in range(lo, hi + 1):
        src = lines[k - 1] if k - 1 < len(lines) else ""
        out.append(f"{'>' if k == line else ' '} {k:>{width}} | {src}".rstrip())
        if k == line:
            out.append(f"  {'':>{width}} | {' ' * max(0, column - 1)}^ {message}")
    if line > len(lines):  # the error is past the end (something missing at the end of the file)
        out.append(f"> {line:>{width}} | ^ {message}")
    return "```\n" + "\n".join(out) + "\n```"


def editor_css(handle) -> str:
    """A style that makes the body editor (viser's textarea of ``handle``) tall and monospace.

    viser 1.1.1 sizes multiline text to 2..6 rows (an inline ``height: …!important``: a
    ``min-height`` overrides it) and has no option for it; its label is
    ``<label for=UUID>``, so the rule picks the textarea of the row with that label (the
    handle's uuid is viser's private ``_impl.uuid``; without it every GUI textarea)."""
    uuid = getattr(getattr(handle, "_impl", None), "uuid", None)
    scope = f'.mantine-Flex-root:has(label[for="{uuid}"]) ' if uuid else ""
    return (f"<style>{scope}textarea {{ min-height: {EDITOR_HEIGHT} !important; max-height: none !important;"
            " font-family: ui-monospace, 'DejaVu Sans Mono', monospace; font-size: 0.8em; white-space: pre;"
            " overflow: auto !important; }</style>")


class BodyTab:
    def __init__(self, gui, panel):
        self.panel = panel
        view = panel.view
        body = panel.lab.body()
        self._loaded = body.text  # what the editor held when it last followed the run
        self.name = panel.shared(gui.add_text("body name", body.name))
        self.text = panel.shared(gui.add_text("body file", body.text, multiline=True))
        gui.add_html(editor_css(self.text))
        self.text.on_update(self._edited)
        self.status = gui.add_markdown("the current run's body")
        self.excerpt = gui.add_markdown("", visible=False)  # the numbered lines around the first error
        self.validate = gui.add_button("validate", icon="check")
        self.validate.on_click(lambda e: self._validate())
        self.preview = gui.add_button("preview", icon="eye", hint="the edited body at rest next to the current one")
        self.preview.on_click(lambda e: view.submit(panel.guard(self._preview)))
        self.keep = panel.shared(gui.add_checkbox("keep the population (remapped)", False))
        self.apply = gui.add_button("apply & restart", icon="refresh")
        self.apply.on_click(panel.control(self._apply, slow=True))
        self.upload = gui.add_upload_button("upload .body", icon="upload")
        self.upload.on_upload(self._upload)
        self.download = gui.add_button("download .body", icon="download", hint="the current run's body file")
        self.download.on_click(self._download)
        self._setting = False  # the sliders are being set to the text's sizes (not a person's move)
        with gui.add_folder("segment sizes"):
            self.segment = gui.add_dropdown("segment", self._segment_options(body.text) or ("none",),
                                            hint="or click a segment in the preview")
            self.segment.on_update(lambda e: self._show_sizes())
            self.sizes = []
            for axis, what in zip(AXES, ("width", "length", "depth")):
                h = gui.add_slider(f"{what} ({axis}, m)", min=0.02, max=2.0, step=0.005, initial_value=0.1)
                h.on_update(lambda e: self._resized(e))
                self.sizes.append(h)
            self.mass = gui.add_slider("mass (kg)", min=0.1, max=20.0, step=0.01, initial_value=1.0)
            self.mass.on_update(lambda e: self._mass_set(e))
            self.size_note = gui.add_markdown(RULE_NOTE)
        self._show_sizes()

    def _say(self, text: str) -> None:
        self.panel.say(text, self.status)

    def _input(self) -> tuple[str, str]:
        return self.name.value.strip() or "body", self.text.value

    def _validate(self):
        """Parse the editor's text; show the first error's LINE:COLUMN and the lines around
        it; change nothing."""
        name, text = self._input()
        try:
            body = self.panel.lab.validate_body(text, name)
        except BodyFileError as e:
            self._say(f"error at `` {e.line}:{e.column}: {e.message} ``")
            self.excerpt.content = error_excerpt(text, e.line, e.column, e.message)
            self.excerpt.visible = True
            return None
        except Exception as e:
            self._say(f"error: {e}")
            self.excerpt.visible = False
            return None
        self.excerpt.visible = False
        self._say(f"valid: {len(body.segments)} segments, {len(body.joints)} joints ({body.n_ball}"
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
        name = lab.body().name  # an edit under the old name is named anew ("humanoid-edited-1")
        self.name.value = name
        if self.keep.value:  # how many weights were carried
            self._say(f"applied: {lab.fork_message(run_id)}")
            return lab.fork_message(run_id)
        self._say(f"applied: run {run_id} with body {name}")
        return f"restarted: run {run_id} with the edited body {name}" + (f" (run {old} stays in the store)"
                                                                          if old is not None else "")

    def _upload(self, event) -> None:
        f = self.upload.value
        try:
            text = f.content.decode("utf-8")
        except UnicodeDecodeError:
            self._say("error: the uploaded file is not UTF-8 text")
            return
        stem = re.sub(r"[^A-Za-z0-9_.\-]", "_", f.name.rsplit("/", 1)[-1].removesuffix(".body"))[:64] or "body"
        self.name.value = stem
        self.text.value = text
        self._validate()

    def _download(self, event) -> None:
        """Send the current run's body file to the browser that asked (changes nothing)."""
        body = self.panel.lab.body()
        name = re.sub(r"[^A-Za-z0-9_.\-]", "_", body.name)[:64] or "body"
        if event.client is not None:
            event.client.send_file_download(f"{name}.body", body.text.encode("utf-8"), save_immediately=True)
        self._say(f"sent {name}.body ({body.text.count(chr(10)) + 1} lines): the current run's body")

    def _edited(self, event) -> None:
        if self.text.value != self._loaded:
            n = self.text.value.count("\n") + 1
            self._say(f"edited ({n} lines): not validated yet")

    # ---- segment sizes: the direct way ------------------------------------------------------
    @staticmethod
    def _segment_options(text: str) -> tuple[str, ...]:
        try:
            names = segment_names(text)
        except (BodyFileError, ValueError):
            return ()
        return tuple(f"{sid} · {name}" if name else str(sid) for sid, name in names.items())

    def _segment_id(self) -> int | None:
        head = self.segment.value.split(" ", 1)[0]
        return int(head) if head.isdigit() else None

    def _unit(self) -> float:
        return self.panel.lab.physics().unit_length

    def _show_sizes(self) -> None:
        """The sliders at the chosen segment's size in the editor's text (full extents, m)."""
        sid = self._segment_id()
        try:
            dims = segment_dims(self.text.value).get(sid) if sid is not None else None
        except (BodyFileError, ValueError):
            dims = None
        if dims is None:
            self.size_note.content = "the editor's text does not parse: validate it to see where"
            return
        self._setting = True
        try:
            for h, d in zip(self.sizes, dims):
                size = round(2.0 * d * self._unit(), 3)
                h.max = max(2.0, round(3.0 * size, 1))  # room to grow a large segment threefold
                h.value = size
        finally:
            self._setting = False
        self._show_mass(self.text.value, sid)

    def _show_mass(self, text: str, sid: int) -> None:
        """The mass slider at the segment's mass in ``text`` (kg: its ``segmentMass``, else
        §7.1.1's rule), and the note saying which."""
        try:
            mass = segment_mass(text, sid, self.panel.lab.physics())
            explicit = explicit_mass(text, sid) is not None
        except (BodyFileError, ValueError, KeyError):
            return
        value = round(mass, 2)
        self._setting = True
        try:
            self.mass.min = min(0.1, value)
            self.mass.max = max(20.0, float(round(3.0 * value)))  # room to make it threefold
            self.mass.value = value
        finally:
            self._setting = False
        self.size_note.content = EXPLICIT_NOTE if explicit else RULE_NOTE

    def _resized(self, event) -> None:
        """A size slider moved: the segment's size, its position and its children's joint
        positions change in the text (sim/body_edit.py); only the moved slider's axis changes
        (the others keep the text's numbers, unrounded)."""
        def rewrite(text: str, sid: int) -> str:
            dims = list(segment_dims(text)[sid])
            for k, h in enumerate(self.sizes):
                if h is getattr(event, "target", h):
                    dims[k] = h.value / (2.0 * self._unit())
            return resize_segment(text, sid, dims)

        self._edit(event, rewrite)

    def _mass_set(self, event) -> None:
        """The mass slider moved: the segment's ``segmentMass`` is set to it in the text (added
        after its ``segmentPosition`` if absent; sim/body_edit.py)."""
        self._edit(event, lambda text, sid: set_segment_mass(text, sid, self.mass.value))

    def _edit(self, event, rewrite) -> None:
        """A segment slider moved (not by :meth:`_show_sizes`): the text becomes
        ``rewrite(text, segment id)`` and the preview follows; a tab without the token is
        refused and its sliders put back."""
        if self._setting:
            return
        if event.client is not None and not self.panel.view.allowed():
            self.panel.refuse(event)
            self._show_sizes()
            return
        sid = self._segment_id()
        if sid is None:
            return
        try:
            text = rewrite(self.text.value, sid)
        except (BodyFileError, ValueError, KeyError) as e:
            self._say(f"error: {e}")
            return
        self._changed(text, sid)

    def _changed(self, text: str, sid: int) -> None:
        """A slider's edit: the new text in the editor, the mass slider at its (maybe new)
        mass, the preview of it."""
        if text != self.text.value:
            self.text.value = text
            self._edited(None)
            self._show_mass(text, sid)
            self.panel.view.submit(self.panel.guard(self._preview))

    def pick_segment(self, segment_id: int) -> None:
        """A segment clicked in the preview: choose it in the list."""
        for option in self.segment.options:
            if option.split(" ", 1)[0] == str(segment_id):
                self.segment.value = option
                self._show_sizes()
                return

    def follow(self, body) -> None:
        """Follow the current run's body (a BodyView) unless the user is editing."""
        if body.text != self._loaded and self.text.value == self._loaded:
            self._loaded = body.text
            self.name.value = body.name
            self.text.value = body.text
            self._say("the current run's body")
            self.excerpt.visible = False
            options = self._segment_options(body.text)
            if options and tuple(self.segment.options) != options:
                self.segment.options = options
            self._show_sizes()
