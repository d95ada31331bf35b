"""The lab's lifecycle without races: one generation loop at a time whatever the controls
fired at it from the API and the GUI at once; replaced runs stopped, their evaluators
closed; status pushed only when it changes; listeners off the evolution thread; "no picks
yet" its own exception."""

from __future__ import annotations

import random
import threading
from types import SimpleNamespace

import pytest
from fastapi.testclient import TestClient

from app.lab import Lab, LabOptions, StatusChanged
from app.runs.config import RunConfig
from app.runs.errors import AlreadyRunning
from app.runs.runner import Runner
from app.runs.store import Store
from app.web.app import create_app
from evolution.evaluation.factory import make_evaluator
from evolution.evaluation.serial import SerialEvaluator
from sim.parser import load_body
from support import REPO, FakeClient, free_port, wait_until

SMALL = load_body(REPO / "bodies" / "small.body")


def options(**kw) -> LabOptions:
    return LabOptions(body_name=SMALL.name, body_text=SMALL.source, preset="smoke", backend="serial", **kw)


class Evaluators:
    """An evaluator factory that remembers what it made and whether each was closed."""

    def __init__(self):
        self.made = []

    def __call__(self, *args, **kw):
        ev = make_evaluator(*args, **kw)
        closed = threading.Event()
        close = ev.close

        def tracked_close():
            closed.set()
            close()

        ev.close = tracked_close
        self.made.append((ev, closed))
        return ev

    def open(self) -> int:
        return sum(not closed.is_set() for _, closed in self.made)


class Concurrency:
    """How many generation loops (``Runner.run``) and generations run at once, at most."""

    def __init__(self, monkeypatch):
        self.lock = threading.Lock()
        self.now = {"run": 0, "run_generation": 0}
        self.max = {"run": 0, "run_generation": 0}
        for name in ("run", "run_generation"):
            monkeypatch.setattr(Runner, name, self._counted(name, getattr(Runner, name)))

    def _counted(self, name, fn):
        def counted(runner, *a, **kw):
            with self.lock:
                self.now[name] += 1
                self.max[name] = max(self.max[name], self.now[name])
            try:
                return fn(runner, *a, **kw)
            finally:
                with self.lock:
                    self.now[name] -= 1

        return counted


def test_a_runner_refuses_a_second_start(tmp_path):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke")
    rid = store.create_run(cfg)
    ev = SerialEvaluator(cfg.eval_context())
    runner = Runner(store, rid, ev)
    runner.pause()  # the loop starts and waits
    t = threading.Thread(target=runner.run)
    t.start()
    try:
        wait_until(lambda: runner.running and runner.status == "paused", 30, what="the loop to wait")
        with pytest.raises(AlreadyRunning):
            runner.run()
        assert runner.running and t.is_alive()  # the first loop is untouched
    finally:
        runner.stop()
        t.join(30)
        ev.close()
        store.close()
    assert not runner.running


def test_restart_resume_and_step_at_once_from_api_and_gui_run_one_loop(tmp_path, monkeypatch):
    import viser

    from app.viewer.view import LabView

    loops = Concurrency(monkeypatch)
    evaluators = Evaluators()
    store = Store(tmp_path)
    lab = Lab(store, options(start_paused=True), evaluator_factory=evaluators)
    server = viser.ViserServer(host="127.0.0.1", port=free_port(), verbose=False)
    hub = LabView(server, lab)
    view = hub.connect(FakeClient(server))
    lab.start()
    errors: list[BaseException] = []
    try:
        with TestClient(create_app(lab), base_url="http://127.0.0.1") as client:
            def api(path, body=None):
                def call():
                    r = client.post(path, json=body)
                    assert r.status_code == 200, (path, r.status_code, r.text)
                return call

            def gui(handle):  # what a click on the button runs (token check, then the lab call)
                def call():
                    for cb in handle._impl.update_cb:
                        cb(SimpleNamespace(client_id=None, client=None, target=handle))
                return call

            g = view.gui
            actions = [api("/api/run/restart", {"seed": 3}), api("/api/run/resume"), api("/api/run/step"),
                       api("/api/run/pause"), api("/api/run/restart"), gui(g.run.restart), gui(g.run.resume),
                       gui(g.run.step), gui(g.run.pause), gui(g.selection.breed)]
            start = threading.Barrier(8)

            def fire(seed):
                rng = random.Random(seed)
                try:
                    start.wait()
                    for _ in range(24):
                        rng.choice(actions)()
                except BaseException as e:  # reported below
                    errors.append(e)

            threads = [threading.Thread(target=fire, args=(k,)) for k in range(8)]
            for t in threads:
                t.start()
            for t in threads:
                t.join(300)
            view.submit(lambda: None).result(300)  # the GUI's restarts, queued on the view's worker
            assert not errors, errors
            client.post("/api/run/pause")
            wait_until(lambda: lab.snapshot().status in ("paused", "finished", "stopped"), 60, what="an idle run")
    finally:
        lab.shutdown()  # first: it delivers the last events to the view
        hub.close()
        server.stop()
    try:
        assert loops.max == {"run": 1, "run_generation": 1}, loops.max
        assert lab.snapshot().error is None
        runs = store.list_runs()
        assert len(runs) > 1  # restarts happened
        for r in runs:
            gens = [g.generation for g in store.generations(r.id)]
            assert gens == list(range(len(gens))) and r.generations_done == len(gens), (r, gens)
            assert r.status in ("stopped", "finished"), r  # nothing left "running"
        assert evaluators.open() == 0 and len(evaluators.made) == len(runs)
    finally:
        store.close()


def test_a_replaced_run_is_stopped_and_the_next_lab_resumes_the_last_one(tmp_path):
    evaluators = Evaluators()
    store = Store(tmp_path)
    lab = Lab(store, options(start_paused=True), evaluator_factory=evaluators)
    first = lab.start()
    lab.step()
    wait_until(lambda: lab.snapshot().generation == 1 and lab.snapshot().status == "paused", 60, what="a generation")
    second = lab.restart(variant="quant-joint")
    assert store.run_summary(first).status == "stopped"
    assert [closed.is_set() for _, closed in evaluators.made] == [True, False]  # the replaced one only
    lab.pause()
    lab.shutdown()
    assert evaluators.open() == 0
    again = Lab(store, options())
    try:
        assert again.start() == second
    finally:
        again.shutdown()
        store.close()


def test_status_is_pushed_when_it_changes_and_listeners_run_off_the_evolution_thread(tmp_path):
    store = Store(tmp_path)
    lab = Lab(store, options(start_paused=True))
    seen = []
    lab.subscribe(lambda e: seen.append((e, threading.current_thread().name)))
    lab.start()
    try:
        wait_until(lambda: lab.snapshot().status == "paused", 30, what="the paused run")
        lab.step()
        wait_until(lambda: lab.snapshot().generation == 1 and lab.snapshot().status == "paused", 60,
                   what="one generation")
        lab.flush_events()
        n = len(seen)
        threading.Event().wait(1.6)  # a paused runner polls every 0.5 s: nothing to tell
        lab.flush_events()
        assert len(seen) == n
    finally:
        lab.shutdown()
        store.close()
    statuses = [e.run.status_line() for e, _ in seen if isinstance(e, StatusChanged)]
    assert all(a != b for a, b in zip(statuses, statuses[1:]))
    assert [s.status for s in statuses].count("running") >= 1 and statuses[-1].status in ("paused", "stopped")
    assert {name for _, name in seen} == {"evolab-events"}


def test_no_picks_is_waiting_and_other_errors_are_not_hidden(tmp_path, monkeypatch):
    store = Store(tmp_path)
    cfg = RunConfig.from_preset(SMALL.name, SMALL.source, "smoke")
    rid = store.create_run(cfg)
    try:
        with SerialEvaluator(cfg.eval_context()) as ev:
            runner = Runner(store, rid, ev)
            runner.run(1)
            runner.set_mode("aesthetic")
            assert runner.run_generation() is None  # no picks: the runner waits for them, not paused in silence
            assert not runner.paused and runner.status == "waiting for picks" and runner.in_flight is None
            assert len(store.generations(rid)) == 1

            import evolution.strategies.family as strategy_module

            def broken(*a, **kw):
                raise ValueError("a real bug in breeding")

            monkeypatch.setattr(strategy_module, "breed", broken)
            runner.set_mode("fitness")
            with pytest.raises(ValueError, match="a real bug"):
                runner.run_generation()
    finally:
        store.close()
