"""teacher=human end to end: real runs whose queries a real headless Chromium answers.

- the browser clicks the oracle's answer to every query: the log equals the oracle run's of the
  same seed in every field but /preference's source, response_s and labeler;
- "Can't tell" is a logged skip that never trains the model; teacher.timeout_s turns a wait into skip;
- a run killed (SIGKILL) while it waits, then resumed, asks the next unanswered query, not one
  already answered; SIGTERM while waiting exits 143 with a checkpoint and a closed log; the final
  log equals the uninterrupted one;
- a port in use and a host that cannot be bound are errors naming the key, before any compute.
"""

from __future__ import annotations

import os
import re
import signal
import socket
import subprocess
import sys
import threading
import time
from pathlib import Path

import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from helpers import compose_run, messages

import pbrl.feedback.human.teacher as human_teacher
from analysis.metrics import human
from analysis.tables.dataset import load_dir
from pbrl.config import ConfigError
from pbrl.loop import run

ROOT = Path(__file__).resolve().parents[2]
RUN = ["task=copy_memory", "budget.episodes=128", "checkpoint.every=1", "seed=3"]  # 4 generations
BUTTONS = {"first": "Left is better", "second": "Right is better", "tie": "Equal", "skip": "Can't tell"}
HUMAN_ONLY = ("source", "response_s", "labeler")


@pytest.fixture(scope="module")
def oracle(tmp_path_factory):
    out = tmp_path_factory.mktemp("oracle")
    run(compose_run(RUN), out)
    return messages(out / "log.mcap")[1]


def _same_as_oracle(path: Path, oracle: dict) -> None:
    got = messages(path)[1]
    assert got.keys() == oracle.keys()
    for topic in oracle:
        mine, theirs = got[topic], oracle[topic]
        if topic == "/preference":
            assert all(p["source"] == "human" and p["labeler"] == "tester" and p["response_s"] >= 0 for p in mine)
            mine = [{k: v for k, v in p.items() if k not in HUMAN_ONLY} for p in mine]
            theirs = [{k: v for k, v in p.items() if k not in HUMAN_ONLY} for p in theirs]
        assert mine == theirs, topic


def _answer(page, expected: list[dict], alive, stop_at: int | None = None, keys: bool = False) -> list[int]:
    """Answer every query the page shows with the oracle's label (expected: the oracle's /preference
    records) until the run ends, or until query `stop_at` is on screen; returns the indices shown."""
    from playwright.sync_api import TimeoutError as PageTimeout

    shown, last, deadline = [], "", time.monotonic() + 180
    while alive():
        assert time.monotonic() < deadline, f"the page stopped showing queries (shown so far: {shown})"
        try:
            page.wait_for_function(
                "prev => { const q = document.querySelector('#pair').dataset.queryId; return q !== '' && q !== prev; }",
                arg=last,
                timeout=500,
            )
        except PageTimeout:
            continue
        pair = page.locator("#pair")
        last = pair.get_attribute("data-query-id")
        k = int(pair.get_attribute("data-preference"))
        shown.append(k)
        if k == stop_at:
            return shown
        want = expected[k]
        assert (int(pair.get_attribute("data-episode-a")), int(pair.get_attribute("data-episode-b"))) == (
            want["episode_a"],
            want["episode_b"],
        )
        page.get_by_role("button", name=BUTTONS[want["oracle_label"]], exact=True).click()
    return shown


def _in_thread(cfg, out: Path, urls: list, monkeypatch):
    monkeypatch.setattr(human_teacher, "_announce", urls.append)
    result: dict = {}

    def target():
        try:
            result["summary"] = run(cfg, out)
        except BaseException as err:
            result["error"] = err

    thread = threading.Thread(target=target, daemon=True)
    thread.start()
    return thread, result


def _url(urls: list, thread, result: dict) -> str:
    for _ in range(1200):
        if urls:
            return urls[0].split(": ", 1)[1]
        if not thread.is_alive():
            break
        thread.join(0.05)
    raise AssertionError(f"the run printed no labelling page URL: {result}")


@pytest.mark.slow
def test_browser_gives_the_oracle_answers(oracle, page, tmp_path, monkeypatch):
    urls: list[str] = []
    thread, result = _in_thread(
        compose_run([*RUN, "teacher=human", "teacher.labeler=tester"]), tmp_path, urls, monkeypatch
    )
    page.goto(_url(urls, thread, result))
    shown = _answer(page, oracle["/preference"], thread.is_alive)
    thread.join(60)
    assert "error" not in result, result.get("error")
    assert shown == list(range(len(oracle["/preference"])))
    _same_as_oracle(tmp_path / "log.mcap", oracle)
    assert page.locator("#notice").inner_text() != ""  # the page says the run has finished
    table = human.agreement(human.answers(load_dir(tmp_path, progress=False)))  # the report's live rows
    row = table[(table["origin"] == "live") & (table["labeler"] == "all")].iloc[0]
    assert (row["answers"], row["human_oracle"]) == (len(oracle["/preference"]), 1.0)


@pytest.mark.slow
def test_cant_tell_is_a_skip_never_trained_on(browser, tmp_path, monkeypatch):
    urls: list[str] = []
    cfg = compose_run(["task=copy_memory", "budget.episodes=64", "schedule.max_per_generation=3", "teacher=human"])
    thread, result = _in_thread(cfg, tmp_path, urls, monkeypatch)
    page = browser.new_page()
    page.goto(_url(urls, thread, result))
    deadline = time.monotonic() + 120
    while thread.is_alive():
        assert time.monotonic() < deadline, "the run is still waiting"
        if page.get_by_role("button", name="Can't tell", exact=True).is_enabled():
            page.keyboard.press("c")
        thread.join(0.05)
    assert "error" not in result, result.get("error")
    log = messages(tmp_path / "log.mcap")[1]
    assert [p["label"] for p in log["/preference"]] == ["skip"] * 6  # 3 per generation: a skip never ends the streak
    assert all(p["labeler"] == "anonymous" for p in log["/preference"])
    assert [m["steps"] for m in log["/model"]] == [0, 0]  # nothing joined the buffer


def test_timeout_is_a_skip(tmp_path, monkeypatch):
    monkeypatch.setattr(human_teacher, "_announce", lambda line: None)
    cfg = compose_run(
        [
            "task=copy_memory",
            "budget.episodes=32",
            "schedule.max_per_generation=2",
            "teacher=human",
            "teacher.timeout_s=0.05",
        ]
    )
    run(cfg, tmp_path)
    prefs = messages(tmp_path / "log.mcap")[1]["/preference"]
    assert [(p["label"], p["labeler"]) for p in prefs] == [("skip", "timeout")] * 2
    assert all(p["response_s"] >= 0.05 for p in prefs)


def test_bad_input_fails_before_compute(tmp_path):
    busy = socket.socket()
    busy.bind(("127.0.0.1", 0))
    busy.listen(1)
    try:
        port = busy.getsockname()[1]
        with pytest.raises(ConfigError, match="teacher.port"):
            run(compose_run(["teacher=human", f"teacher.port={port}"]), tmp_path / "port")
    finally:
        busy.close()
    with pytest.raises(ConfigError, match="teacher.host"):
        run(compose_run(["teacher=human", "teacher.host=host.invalid"]), tmp_path / "host")
    assert not any(p.exists() and any(p.iterdir()) for p in (tmp_path / "port", tmp_path / "host"))
    with pytest.raises(ConfigError, match="teacher.name"):  # no preferences are asked there
        run(compose_run(["teacher=human", "condition=true_return"]), tmp_path / "true_return")


def _start(out: Path) -> tuple[subprocess.Popen, list[str]]:
    """`python -m pipelines.train teacher=human ...` in its own process; its stderr lines, as they come."""
    cmd = [
        sys.executable,
        "-m",
        "pipelines.train",
        *RUN,
        "teacher=human",
        "teacher.labeler=tester",
        "log.progress=false",
        f"hydra.run.dir={out}",
    ]
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(cmd, cwd=ROOT, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, text=True)
    lines: list[str] = []
    threading.Thread(target=lambda: lines.extend(proc.stderr), daemon=True).start()
    return proc, lines


def _proc_url(proc, lines) -> str:
    for _ in range(1200):
        for line in lines:
            if m := re.search(r"labelling page: (\S+)", line):
                return m.group(1)
        if proc.poll() is not None:
            raise AssertionError(f"the run ended ({proc.returncode}) without a labelling page: {''.join(lines)}")
        threading.Event().wait(0.05)
    raise AssertionError("no labelling page URL")


@pytest.mark.slow
def test_kill_and_terminate_while_waiting_then_resume(oracle, browser, tmp_path, monkeypatch):
    prefs = oracle["/preference"]
    second_of = {}  # generation -> index of its second query (mid-generation: its first is answered)
    for p in prefs:
        second_of.setdefault(p["generation"], []).append(p["preference"])
    kill_at, term_at = second_of[1][1], second_of[2][1]

    proc, lines = _start(tmp_path)  # 1. killed while query kill_at waits
    page = browser.new_page()
    page.goto(_proc_url(proc, lines))
    assert _answer(page, prefs, lambda: proc.poll() is None, stop_at=kill_at)[-1] == kill_at
    proc.kill()
    proc.wait(10)
    page.close()

    proc, lines = _start(tmp_path)  # 2. resumed: asks kill_at first; SIGTERM while term_at waits
    page = browser.new_page()
    page.goto(_proc_url(proc, lines))
    shown = _answer(page, prefs, lambda: proc.poll() is None, stop_at=term_at)
    assert shown[0] == kill_at and shown[-1] == term_at
    proc.send_signal(signal.SIGTERM)
    assert proc.wait(60) == 143, "".join(lines)
    page.close()
    scan, _ = messages(tmp_path / "log.mcap")
    assert scan.complete and scan.metadata["pbrl_end"]["status"] == "interrupted"

    urls: list[str] = []  # 3. resumed again, in this process: asks term_at first, then the rest
    thread, result = _in_thread(
        compose_run([*RUN, "teacher=human", "teacher.labeler=tester"]), tmp_path, urls, monkeypatch
    )
    page = browser.new_page()
    page.goto(_url(urls, thread, result))
    shown = _answer(page, prefs, thread.is_alive)
    thread.join(60)
    assert "error" not in result, result.get("error")
    assert shown[0] == term_at and shown == list(range(term_at, len(prefs)))
    _same_as_oracle(tmp_path / "log.mcap", oracle)
