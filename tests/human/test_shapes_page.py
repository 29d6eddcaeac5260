"""The labelling page for richer feedback, in a real headless Chromium: rankings of K episodes
played in sync (click in order, Shift-click ties, drag to reorder, keys), graded pair buttons and
their shortcuts; malformed answers are refused; a run with teacher=human ranks through the page."""

from __future__ import annotations

import json
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from helpers import compose_run, messages

import pbrl.feedback.human.teacher as human_teacher
from pbrl.feedback.human.server import LabelServer
from pbrl.feedback.human.session import Session
from pbrl.feedback.human.teacher import episode_payload
from pbrl.loop import run


def _episode(i: int, rng, task: str) -> dict:
    if task == "pendulum_xy":
        theta = rng.uniform(-np.pi, np.pi) + np.linspace(0, 3, 200)
        return episode_payload(i, np.stack([np.cos(theta), np.sin(theta)], 1), rng.uniform(-2, 2, (200, 1)))
    return episode_payload(i, np.concatenate([rng.random(4), np.zeros(3)])[:, None], rng.uniform(-2, 2, (7, 1)))


def _ranking(k: int, n: int, top=None, task="copy_memory") -> dict:
    rng = np.random.default_rng(n)
    return {
        "task": task,
        "generation": 0,
        "preference": n,
        "kind": "ranking",
        "items": [_episode(10 * n + i, rng, task) for i in range(k)],
        "top": top,
    }


def _graded(n: int, names=("slightly better", "better", "much better")) -> dict:
    rng = np.random.default_rng(n)
    return {
        "task": "copy_memory",
        "generation": 0,
        "preference": n,
        "kind": "pair",
        "grades": list(names),
        "a": _episode(2 * n, rng, "copy_memory"),
        "b": _episode(2 * n + 1, rng, "copy_memory"),
    }


@pytest.fixture
def served():
    session = Session("Which is better?", "copy_memory", "tester")
    with LabelServer(session, "127.0.0.1", 0) as server:
        yield session, server


def _ask(session: Session, queries: list[dict]):
    replies: list = []

    def go():
        for q in queries:
            replies.append(session.wait(session.post(q, {"generation": 0}), timeout_s=30))

    thread = threading.Thread(target=go, daemon=True)
    thread.start()
    return thread, replies


@pytest.mark.slow
def test_ranking_by_clicks_ties_drag_and_keys(served, page):
    session, server = served
    thread, replies = _ask(
        session, [_ranking(4, 0), _ranking(4, 1), _ranking(3, 2, top=1), _ranking(4, 3), _ranking(4, 4)]
    )
    page.goto(server.url)
    box = page.locator("#ranking")
    page.wait_for_selector('#ranking[data-preference="0"]')
    assert page.locator("#pair").is_hidden() and page.locator(".item canvas").count() == 4
    submit = page.get_by_role("button", name="Submit ranking", exact=True)
    for pos in (2, 0):
        page.locator(f'.item[data-position="{pos}"]').click()
    assert submit.is_disabled()  # 2 of 4 placed
    page.locator('.item[data-position="3"]').click(modifiers=["Shift"])  # 3 tied with 0
    assert box.get_attribute("data-order") == "2,0,3" and submit.is_enabled()  # the last one follows by itself
    submit.click()

    page.wait_for_selector('#ranking[data-preference="1"]')  # keys: 4, 1, Backspace, 2, 1, Enter; then drag
    for key in ("4", "1", "Backspace", "2", "1"):
        page.keyboard.press(key)
    assert box.get_attribute("data-order") == "3,1,0"
    page.locator("#order li").nth(2).drag_to(page.locator("#order li").nth(0))  # 0 dragged to the front
    assert box.get_attribute("data-order") == "0,3,1"
    page.get_by_role(
        "button", name="tie 1 with the one before".replace("1", "B"), exact=True
    ).click()  # B (pos 1) tied with 3
    page.keyboard.press("Enter")

    page.wait_for_selector('#ranking[data-preference="2"]')  # top 1 of 3: one click is enough
    page.keyboard.press("Shift+2")  # Shift on the first does not tie it with anything
    page.get_by_role("button", name="Submit ranking", exact=True).click()

    page.wait_for_selector('#ranking[data-preference="3"]')
    page.keyboard.press("c")  # can't tell
    page.wait_for_selector('#ranking[data-preference="4"]')
    page.get_by_role("button", name="episode C", exact=True).first.click()
    page.get_by_role("button", name="Clear", exact=True).click()
    assert box.get_attribute("data-order") == ""
    for key in ("3", "Shift+4", "Shift+1", "2"):
        page.keyboard.press(key)
    page.keyboard.press("Enter")
    thread.join(30)
    got = [(r.label, r.order, r.groups) for r in replies]
    assert got == [
        ("ranked", (2, 0, 3, 1), (0, 1, 1, 2)),
        ("ranked", (0, 3, 1, 2), (0, 1, 1, 2)),
        ("ranked", (1,), (0,)),
        ("skip", (), ()),
        ("ranked", (2, 3, 0, 1), (0, 0, 0, 1)),
    ]
    assert all(r.labeler == "tester" and r.response_s >= 0 for r in replies)


@pytest.mark.slow
@pytest.mark.parametrize("task", ["copy_memory", "pendulum_xy"])
def test_ranking_episodes_are_drawn_in_sync(served, page, task, tmp_path):
    session, server = served
    session.task = task
    session.post(_ranking(4, 0, task=task))
    page.goto(server.url)
    page.wait_for_selector('#ranking[data-preference="0"]')
    page.locator("#scrub").fill("5")  # every canvas shows step 5
    io = pytest.importorskip("PIL.Image")
    assert page.locator("#step").inner_text().startswith("step 5 /")
    for pos in range(4):
        shot = tmp_path / f"{pos}.png"
        page.locator(f'.item[data-position="{pos}"] canvas').screenshot(path=str(shot))
        pixels = np.asarray(io.open(shot).convert("RGB"), dtype=np.int16)
        assert (np.abs(pixels - 255).sum(axis=2) > 60).mean() > 0.003, f"canvas {pos} is blank"


@pytest.mark.slow
def test_graded_buttons_and_shortcuts(served, page):
    session, server = served
    order = [("first", 3), ("first", 1), ("tie", 0), ("second", 2), ("skip", 0)]  # by button
    keyed = [
        ("7", ("second", 3)),
        ("1", ("first", 3)),
        ("e", ("tie", 0)),
        ("ArrowLeft", ("first", 2)),
        ("ArrowRight", ("second", 2)),
        ("c", ("skip", 0)),
    ]
    two = [("ArrowLeft", ("first", 1)), ("5", ("second", 2))]  # two grades: better, much better
    queries = [_graded(k) for k in range(len(order) + len(keyed))] + [
        _graded(20 + k, ("better", "much better")) for k in range(len(two))
    ]
    thread, replies = _ask(session, queries)
    page.goto(server.url)
    names = {
        ("first", 3): "Left much better",
        ("first", 1): "Left slightly better",
        ("tie", 0): "Equal",
        ("second", 2): "Right better",
        ("skip", 0): "Can't tell",
    }
    for k, want in enumerate(order):
        page.wait_for_selector(f'#pair[data-preference="{k}"]')
        assert page.locator("#answers").is_hidden() and page.locator("button.graded").count() == 8
        page.locator("#graded").get_by_role("button", name=names[want], exact=True).click()
    for k, (key, _) in enumerate(keyed, start=len(order)):
        page.wait_for_selector(f'#pair[data-preference="{k}"]')
        page.keyboard.press(key)
    for k, (key, _) in enumerate(two, start=20):
        page.wait_for_selector(f'#pair[data-preference="{k}"]')
        labels = [b.get_attribute("aria-label") for b in page.locator("button.graded").all()]
        assert labels == ["Left much better", "Left better", "Equal", "Right better", "Right much better", "Can't tell"]
        assert all(
            b.locator("kbd").inner_text().strip() for b in page.locator("button.graded").all()
        )  # each shows its key
        page.keyboard.press(key)
    thread.join(30)
    assert [(r.label, r.grade) for r in replies] == order + [w for _, w in keyed] + [w for _, w in two]


def _post(url: str, body) -> int:
    request = urllib.request.Request(
        url, data=json.dumps(body).encode(), headers={"Content-Type": "application/json"}, method="POST"
    )
    try:
        with urllib.request.urlopen(request, timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as err:
        return err.code


def test_malformed_ranking_and_grade_answers_are_refused(served):
    session, server = served
    url = f"{server.url.split('?')[0]}api/answer?token={server.token}"
    q = session.post(_ranking(4, 0, top=2))
    for bad in (
        {"label": "first"},
        {"label": "ranked"},
        {"label": "ranked", "order": [0], "groups": [0]},
        {"label": "ranked", "order": [0, 0], "groups": [0, 1]},
        {"label": "ranked", "order": [0, 4], "groups": [0, 1]},
        {"label": "ranked", "order": [0, 1], "groups": [1, 2]},
        {"label": "ranked", "order": [0, 1, 2], "groups": [0, 2, 3]},
        {"label": "ranked", "order": [0, 1], "groups": [0]},
        {"label": "ranked", "order": "0,1", "groups": [0, 1]},
    ):
        assert _post(url, {"query_id": q, **bad}) == 422, bad
    assert _post(url, {"query_id": q, "label": "ranked", "order": [3, 1], "groups": [0, 0]}) == 200
    assert session.wait(q, timeout_s=1).order == (3, 1)
    q = session.post(_graded(1))
    for bad in (
        {"label": "first"},
        {"label": "first", "grade": 4},
        {"label": "tie", "grade": 1},
        {"label": "ranked"},
        {"label": "second", "grade": "2"},
    ):
        assert _post(url, {"query_id": q, **bad}) == 422, bad
    assert _post(url, {"query_id": q, "label": "second", "grade": 3}) == 200
    assert session.wait(q, timeout_s=1).grade == 3


RUN = [
    "task=copy_memory",
    "budget.episodes=96",
    "seed=5",
    "query.k=3",
    "schedule.max_per_generation=3",
]  # 3 generations


@pytest.mark.slow
def test_a_run_ranks_through_the_page(page, tmp_path, monkeypatch):
    run(compose_run(RUN), tmp_path / "oracle")
    expected = messages(tmp_path / "oracle" / "log.mcap")[1]["/ranking"]
    urls: list[str] = []
    monkeypatch.setattr(human_teacher, "_announce", urls.append)
    result: dict = {}
    cfg = compose_run([*RUN, "teacher=human", "teacher.labeler=tester"])
    thread = threading.Thread(target=lambda: result.update(summary=run(cfg, tmp_path / "human")), daemon=True)
    thread.start()
    deadline = time.monotonic() + 60
    while not urls:
        assert time.monotonic() < deadline and thread.is_alive(), "no labelling page"
        time.sleep(0.05)
    page.goto(urls[0].split(": ", 1)[1])
    last = ""
    while thread.is_alive():
        assert time.monotonic() < deadline + 120, "the run is still waiting"
        try:
            page.wait_for_function(
                "prev => { const q = document.querySelector('#ranking').dataset.queryId; return q !== '' && q !== prev; }",
                arg=last,
                timeout=500,
            )
        except Exception:
            continue
        box = page.locator("#ranking")
        last = box.get_attribute("data-query-id")
        want = expected[int(box.get_attribute("data-preference"))]
        assert box.get_attribute("data-episodes") == ",".join(str(e) for e in want["episodes"])
        for pos in want["oracle_order"][:2]:
            page.keyboard.press(str(pos + 1))
        page.keyboard.press("Enter")
    thread.join(30)
    assert "summary" in result
    got = messages(tmp_path / "human" / "log.mcap")[1]
    human_only = ("source", "response_s", "labeler")
    assert all(r["source"] == "human" and r["labeler"] == "tester" for r in got["/ranking"])
    strip = lambda rs: [{k: v for k, v in r.items() if k not in human_only} for r in rs]
    assert strip(got["/ranking"]) == strip(expected)  # the oracle's orders, given by hand: the same log
    assert got["/model"] == messages(tmp_path / "oracle" / "log.mcap")[1]["/model"]
