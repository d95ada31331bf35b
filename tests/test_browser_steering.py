"""The steering tools end to end (docs/design.md §7, §10): a real ``evolab serve`` (smoke
preset, small body, started paused and stepped to its generation 0) and Debian's headless
Chromium through Playwright. *More like this* on a selected body marks it (favoured, drawn
so) and the standing line names it, as ``GET /api/run``'s ``standing`` does; *compare two
(A or B)* shows the two bodies alone with their "A" and "B" labels, and *A is better* is
stored, as ``GET /api/runs/{id}/preferences`` says. Every wait is a condition with a
generous deadline (software WebGL on a loaded machine), none a fixed sleep."""

from __future__ import annotations

import re

import pytest

from app.viewer.style import MARK_COLORS
from browser_support import (COLOR_JS, INSTANCES_JS, LABELS_JS, SMALL_SEGMENTS, lab_page, open_tab, serve_small,
                             wait_until)

pytestmark = pytest.mark.browser

SLOW = 60  # s: a deadline for anything the page has to draw
SLOW_MS = SLOW * 1000


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with serve_small(tmp_path_factory.mktemp("steering"), "--paused") as srv:
        yield srv


@pytest.fixture(scope="module")
def page(lab):
    with lab_page(lab.viser_url) as pg:
        yield pg


def _button(page, name: str):
    return page.get_by_role("button", name=name, exact=True)


def _population(page, n: int) -> None:
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == n * SMALL_SEGMENTS, SLOW, what="the population")


def test_more_like_this_marks_the_body_and_the_standing_line_names_it(lab, page):
    run = lab.wait_idle()
    g, n = run["generation"] - 1, run["settings"]["evolution"]["families"]
    heads = lab.get(f"/api/runs/{run['id']}/generations/{g}/individuals")
    i = next(h["index"] for h in heads if h["style"] and h["outcome"] != "failed")  # one with a style to stand on
    _population(page, n)
    open_tab(page, "Selection")
    page.get_by_role("button", name=re.compile(rf"^#{i} · family {i} · ")).first.click(timeout=SLOW_MS)
    page.get_by_text(re.compile(rf"selected: #{i} of generation {g}\b")).first.wait_for(timeout=SLOW_MS)
    page.get_by_role("row", name=re.compile(r"^trunk lean\s+-?\d+\.\d°")).first.wait_for(timeout=SLOW_MS)  # its style
    _button(page, "more like this").click(timeout=SLOW_MS)
    page.get_by_text(f"standing: more like {g}-{i} · clear it to stop").first.wait_for(timeout=SLOW_MS)
    page.get_by_text(re.compile(rf"more like #{i} of generation {g} .*applies when generation \d+ is bred")).first \
        .wait_for(timeout=SLOW_MS)
    page.get_by_role("button", name=re.compile(rf"^#{i} · family {i} · .* · favoured · more like this$")).first \
        .wait_for(timeout=SLOW_MS)
    want = list(MARK_COLORS["favour"])  # favoured, in its own colour (the selection is an outline)
    wait_until(lambda: page.evaluate(COLOR_JS, ["/lab/box", i * SMALL_SEGMENTS]) == want, SLOW,
               what=f"body {i} drawn favoured")
    assert lab.run()["standing"] == [f"{g}-{i}"]
    _button(page, f"stop more like {g}-{i}").wait_for(timeout=SLOW_MS)
    assert not page.errors, page.errors


def test_a_or_b_shows_two_bodies_and_stores_the_answer(lab, page):
    run = lab.wait_idle()
    g, n = run["generation"] - 1, run["settings"]["evolution"]["families"]
    open_tab(page, "Selection")
    _button(page, "compare two (A or B)").click(timeout=SLOW_MS)
    wait_until(lambda: page.evaluate(INSTANCES_JS, "/lab/box") == 2 * SMALL_SEGMENTS, SLOW, what="the pair alone")
    wait_until(lambda: sorted(page.evaluate(LABELS_JS)) == ["A", "B"], SLOW, what='the labels "A" and "B"')
    question = page.get_by_text(re.compile(rf"generation {g}: A = #\d+ .*B = #\d+")).first
    question.wait_for(timeout=SLOW_MS)
    a, b = (int(v) for v in re.search(r"A = #(\d+) .*B = #(\d+)", question.inner_text()).groups())
    assert a != b
    _button(page, "A is better").click(timeout=SLOW_MS)
    page.get_by_text(re.compile(rf"A \(#{a}\) better than B \(#{b}\): applies when generation \d+ is bred")).first \
        .wait_for(timeout=SLOW_MS)
    stored = wait_until(lambda: [p for p in lab.get(f"/api/runs/{run['id']}/preferences")
                                 if (p["generation"], p["better"], p["worse"]) == (g, a, b)], SLOW,
                        what="the answer in the store")
    assert len(stored) == 1 and not stored[0]["same"]
    assert page.evaluate(INSTANCES_JS, "/lab/box") == 2 * SMALL_SEGMENTS  # the next question, still a pair
    _button(page, "back to the population").click(timeout=SLOW_MS)
    _population(page, n)
    _button(page, "A is better").wait_for(state="hidden", timeout=SLOW_MS)
    assert not page.errors, page.errors
