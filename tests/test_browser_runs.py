"""End-to-end, the run browser and the readable graphs: a real
``evolab serve`` (smoke preset, small body) whose store holds three runs, driven through
Debian's headless Chromium. The Runs tab lists the store's runs newest first; ticking runs
adds their curves to the comparison graph; opening a run shows its graphs while the
current run goes on, and *back* returns; *resume* makes a stored run the current one
(``/api/run`` says so); a graph opens large. The tests run in file order on one server
and one page; the last writes the run browser's picture (``EVOLAB_SCREENSHOTS=docs``
puts it in the README's folder, by default it stays in a temporary one)."""

from __future__ import annotations

import os
import re

import pytest

from browser_support import (REPO, VIEWPORT, chart, chromium, click_button, dismiss_notifications, open_lab, open_tab,
                             region_stats, scaled, serve_small, wait_until)

browser = pytest.mark.browser


@pytest.fixture(scope="module")
def lab(tmp_path_factory):
    with serve_small(tmp_path_factory.mktemp("runs")) as srv:
        srv.post("/api/run/restart", {"seed": 1, "variant": "quant-joint"})
        srv.paused_with_generation_0()
        srv.post("/api/run/restart", {"seed": 2})
        srv.paused_with_generation_0()
        yield srv


@pytest.fixture(scope="module")
def page(lab):
    with chromium() as browser:
        pg = open_lab(browser, lab.viser_url)
        open_tab(pg, "Runs")
        yield pg


def row(page, label: str):
    """The GUI row labelled ``label`` (a button group ``run N``, a checkbox ``compare run N``)."""
    return page.locator("div.mantine-Flex-root").filter(has=page.locator(f"label:text-is('{label}')")).last


def table_ids(page) -> list[int]:
    cells = page.locator("table tbody tr td:first-child").all_inner_texts()
    return [int(re.match(r"\d+", c.strip()).group()) for c in cells if re.match(r"\d+", c.strip())]


@browser
def test_the_run_browser_lists_the_store_runs(lab, page):
    runs = lab.get("/api/runs")
    assert len(runs) == 3
    ids = [r["id"] for r in runs]
    assert ids == sorted(ids, reverse=True)
    wait_until(lambda: table_ids(page) == ids, 20, 0.3, "the table to list every run newest first")
    live = lab.run()
    want = []
    for r in runs:
        status = live["status"] if r["id"] == live["id"] else r["status"]  # the current run's live status
        best = max(g["best"] for g in lab.generations(r["id"]))
        want.append([f"{r['body']} · {r['preset']} · {r['variant']} · family · seed {r['seed']}", status,
                     f"{r['generations_done']}/{r['generations_target']}", f"{best:.3f}",
                     "–" if r["parent_run"] is None else str(r["parent_run"])])
    seen = []

    def rows_match():  # (the table redraws on status events: wait for the last one)
        seen[:] = page.locator("table tbody tr").all_inner_texts()
        return [[c.strip() for c in text.split("\t")][1:6] for text in seen] == want

    try:
        wait_until(rows_match, 20, 0.3, "the table's rows to say each run's setup, status, generations, best")
    except AssertionError as e:
        raise AssertionError(f"{e}: {seen} != {want}") from None
    assert "current" in seen[0]
    for rid in ids:
        assert row(page, f"run {rid}").get_by_role("button", name="open", exact=True).count() == 1
        assert row(page, f"compare run {rid}").count() == 1
    assert not page.errors, page.errors


@browser
def test_a_tick_adds_a_curve_to_the_comparison_graph(lab, page):
    runs = lab.get("/api/runs")
    first, second = runs[-1], runs[-2]
    name = lambda r: f"run {r['id']} ({r['body']}, {r['variant']})"  # noqa: E731
    row(page, f"compare run {first['id']}").locator("input[type=checkbox]").check()
    page.get_by_text(f"comparing runs {first['id']}").first.wait_for(timeout=scaled(20) * 1000)
    open_tab(page, "Graphs")  # the comparison graph is drawn there
    c = wait_until(lambda: chart(page, name(first)), 20, 0.3, "the comparison graph with one run")
    assert c["series"] == ["generation", name(first)]
    assert c["data"][1][:1] == pytest.approx([lab.generations(first["id"])[0]["best"]])
    open_tab(page, "Runs")
    row(page, f"compare run {second['id']}").locator("input[type=checkbox]").check()
    open_tab(page, "Graphs")
    c = wait_until(lambda: (lambda c: c if c and len(c["series"]) == 3 else None)(chart(page, name(first))), 20,
                   0.3, "a second curve")
    assert c["series"] == ["generation", name(first), name(second)]
    # the legend says each run's value, never "--"
    legend = page.locator(".u-legend").filter(has_text=name(second)).first.inner_text()
    assert re.search(re.escape(name(second)) + r": -?\d+\.\d{3}", legend), legend
    assert "--" not in legend


@browser
def test_opening_a_run_shows_its_graphs_while_the_current_run_goes_on(lab, page):
    current = lab.run()
    first = lab.get("/api/runs")[-1]
    assert first["id"] != current["id"]
    open_tab(page, "Runs")
    row(page, f"run {first['id']}").get_by_role("button", name="open", exact=True).click()
    page.get_by_text(f"run {first['id']} opened").first.wait_for(timeout=scaled(20) * 1000)
    bests = [g["best"] for g in lab.generations(first["id"])]

    def shows_first():
        c = chart(page, "best of the generation")
        return c if c and c["data"][1] == pytest.approx(bests) else None

    wait_until(shows_first, 20, 0.3, f"the graphs of run {first['id']}")
    done = current["generation"]
    lab.post("/api/run/step")  # the current run goes on
    wait_until(lambda: len(lab.generations(current["id"])) > done, 60, what="a generation of the current run")
    lab.wait_idle()
    page.get_by_text(re.compile(rf"run {current['id']}\*\*|run {current['id']} ·")).first.wait_for(timeout=scaled(10) * 1000)
    assert lab.run()["id"] == current["id"]
    assert shows_first(), "the opened run's graphs gave way to the current run's"
    click_button(page, "back to the current run")
    now = [g["best"] for g in lab.generations(current["id"])]
    wait_until(lambda: (lambda c: c and c["data"][1] == pytest.approx(now))(chart(page, "best of the generation")),
               20, 0.3, "the current run's graphs again")


@browser
def test_resume_switches_the_current_run(lab, page):
    current = lab.run()
    first = lab.get("/api/runs")[-1]
    open_tab(page, "Runs")
    row(page, f"run {first['id']}").get_by_role("button", name="resume", exact=True).click()
    wait_until(lambda: lab.run()["id"] == first["id"], 60, 0.3, f"run {first['id']} to be the current run")
    lab.post("/api/run/pause")
    assert lab.get("/api/runs")[0]["id"] == current["id"]  # no new run: the stored one goes on
    statuses = {r["id"]: r["status"] for r in lab.get("/api/runs")}
    assert statuses[current["id"]] == "stopped"
    wait_until(lambda: re.search(rf"{first['id']}\s*\(current", " ".join(page.locator("table tbody tr")
                                                                          .all_inner_texts())), 20, 0.3,
               "the table to mark the resumed run current")
    lab.wait_idle(120)


@browser
def test_a_graph_opens_large(lab, page):
    open_tab(page, "Graphs")
    plot = page.locator(".uplot-container").first
    plot.hover()
    plot.locator("button").first.click()
    modal = page.locator(".mantine-Modal-content .uplot")
    modal.first.wait_for(timeout=scaled(10) * 1000)
    small = plot.locator(".uplot").first.bounding_box()
    wait_until(lambda: modal.first.bounding_box()["width"] > 1.5 * small["width"], 10, 0.2,
               f"the large graph to be wider than 1.5 x {small['width']:.0f} px")
    page.keyboard.press("Escape")
    assert not page.errors, page.errors


@browser
def test_screenshot_of_the_run_browser(lab, page, tmp_path):
    open_tab(page, "Runs")
    other = next(r["id"] for r in lab.get("/api/runs") if r["id"] != lab.run()["id"])
    row(page, f"run {other}").get_by_role("button", name="open", exact=True).click()
    page.get_by_text(f"run {other} opened").first.wait_for(timeout=scaled(20) * 1000)
    dismiss_notifications(page)
    page.wait_for_timeout(scaled(1.5) * 1000)  # software WebGL draws a few frames
    folder = os.environ.get("EVOLAB_SCREENSHOTS")
    out = (REPO / folder if folder else tmp_path) / "run-browser.png"
    out.parent.mkdir(parents=True, exist_ok=True)
    page.screenshot(path=str(out))
    panel = region_stats(out.read_bytes(), (880, 60, VIEWPORT["width"], VIEWPORT["height"]))
    assert panel["size"] == (VIEWPORT["width"], VIEWPORT["height"]) and panel["distinct"] > 20, panel
