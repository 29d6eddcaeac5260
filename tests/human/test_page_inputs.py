"""What the labelling page's answer endpoint promises (issue 28, "no answer lost"):

- a 200 means the answer is on disk: an asking thread that confirms its records (`confirm_s`,
  `recorded()`) holds the 200 until then, so a SIGKILL right after it loses nothing;
- a string that is not UTF-8 (a JSON \\uD800 escape) is 422, before anything is handed over;
- an answer after a stop is 503 "the run is stopping", never 409 or a 200 nobody records;
- a top-m ranking ranks m episodes (more only tied with the m-th, as the synthetic teacher's cut_top).
"""

from __future__ import annotations

import json
import signal
import subprocess
import sys
import threading
import time
import urllib.error
import urllib.request

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from mcap.reader import NonSeekingReader

from pbrl.feedback.human.server import LabelServer
from pbrl.feedback.human.session import Session
from pbrl.feedback.human.teacher import episode_payload

SLOW_DISK_S = 0.5  # the consumer's write takes this long: a 200 sent before it would be a lie

# An asking process like analysis.label's loop: post, wait, write the answer (slowly), flush, confirm.
CONSUMER = f"""
import sys, time
import numpy as np
from pbrl.feedback.human.labels import LabelsFile
from pbrl.feedback.human.server import LabelServer
from pbrl.feedback.human.session import Session
from pbrl.feedback.human.teacher import episode_payload

session = Session("Which is better?", "copy_memory", "tester")
session.confirm_s = 30.0
server = LabelServer(session)
labels = LabelsFile(sys.argv[1], {{"sources": []}})
print(server.url, flush=True)
e = episode_payload(0, np.zeros((7, 1)), np.zeros((7, 1)))
while True:
    qid = session.post({{"task": "copy_memory", "generation": 0, "preference": 0, "a": e, "b": e}})
    reply = session.wait(qid)
    time.sleep({SLOW_DISK_S})
    labels.add(label=reply.label, labeler=reply.labeler)
    session.recorded(qid)
"""


def _pair(n: int) -> dict:
    e = episode_payload(n, np.zeros((7, 1)), np.zeros((7, 1)))
    return {"task": "copy_memory", "generation": 0, "preference": n, "a": e, "b": e}


def _ranking(k: int, top: int | None) -> dict:
    items = [episode_payload(i, np.zeros((7, 1)), np.zeros((7, 1))) for i in range(k)]
    return {"task": "copy_memory", "generation": 0, "preference": 0, "kind": "ranking", "items": items, "top": top}


@pytest.fixture
def served():
    session = Session("Which is better?", "copy_memory", "tester")
    with LabelServer(session, "127.0.0.1", 0) as server:
        yield session, server


def _answer_url(server: LabelServer) -> str:
    return server.url.replace("/?token=", "/api/answer?token=")


def _post(url: str, body) -> tuple[int, str]:
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"}, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=40) as r:
            return r.status, json.loads(r.read()).get("error", "")
    except urllib.error.HTTPError as err:
        return err.code, json.loads(err.read()).get("error", "")


def _waiting(session: Session, query: dict, **wait) -> tuple[int, threading.Thread, list]:
    """Post `query` and wait for it in a thread: (its id, the thread, [the reply once it comes])."""
    qid, out = session.post(query), []
    thread = threading.Thread(target=lambda: out.append(session.wait(qid, **wait)), daemon=True)
    thread.start()
    return qid, thread, out


def _labels(path) -> list[str]:
    """The labels of the /label messages in a labels file cut short by a SIGKILL."""
    from pbrl.feedback.human.labels import Label

    found = []
    with open(path, "rb") as f:
        try:
            for _, channel, message in NonSeekingReader(f).iter_messages(log_time_order=False):
                if channel.topic == "/label":
                    found.append(Label.FromString(message.data).label)
        except Exception:  # the chunk in progress at the kill, and no footer
            pass
    return found


# --- 1. a 200 only once the answer is on disk -----------------------------------------------------


@pytest.mark.slow
def test_an_acknowledged_answer_survives_a_sigkill_right_after_the_200(tmp_path):
    path = tmp_path / "labels.mcap"
    proc = subprocess.Popen([sys.executable, "-c", CONSUMER, str(path)], stdout=subprocess.PIPE, text=True)
    try:
        url = proc.stdout.readline().strip()
        state = url.replace("/?token=", "/api/state?since=-1&token=")
        with urllib.request.urlopen(state, timeout=10) as r:
            qid = json.loads(r.read())["query"]["id"]
        started = time.monotonic()
        status, _ = _post(url.replace("/?token=", "/api/answer?token="), {"query_id": qid, "label": "second"})
        proc.send_signal(signal.SIGKILL)
        took = time.monotonic() - started
    finally:
        proc.kill()
        proc.wait()
    assert status == 200
    assert took >= SLOW_DISK_S  # the 200 waited for the write
    assert _labels(path) == ["second"]


def test_a_run_that_stops_before_it_records_the_answer_says_503(served):
    session, server = served
    session.confirm_s = 30.0
    qid, thread, replies = _waiting(session, _pair(0))
    threading.Timer(0.3, session.finish, ("The run has stopped.",)).start()  # it got the answer, never confirmed it
    status, error = _post(_answer_url(server), {"query_id": qid, "label": "first"})
    thread.join(5)
    assert replies[0].label == "first"
    assert (status, error.split(" (")[0]) == (503, "the run stopped before it recorded this answer")


def test_an_answer_never_confirmed_is_503_after_confirm_s(served):
    session, server = served
    session.confirm_s = 0.3
    qid, _, _ = _waiting(session, _pair(0))
    assert _post(_answer_url(server), {"query_id": qid, "label": "first"}) == (
        503,
        "the run did not confirm this answer recorded within 0.3 s",
    )


def test_without_confirm_s_the_200_is_immediate(served):  # the callers that set no hook keep the old behaviour
    session, server = served
    qid, thread, replies = _waiting(session, _pair(0))
    assert _post(_answer_url(server), {"query_id": qid, "label": "tie"}) == (200, "")
    thread.join(5)
    assert replies[0].label == "tie"


# --- 2. strings must be UTF-8 ---------------------------------------------------------------------


@pytest.mark.parametrize(
    "body, field",
    [
        (b'{"query_id": %d, "label": "first", "labeler": "\\ud800"}', "labeler"),
        (b'{"query_id": %d, "label": "first", "labeler": "ann\\udfff"}', "labeler"),
        (b'{"query_id": %d, "label": "first", "note": {"x": ["ok", "\\udc80"]}}', "note"),
        (b'{"query_id": %d, "label": "first", "\\ud83d": 1}', "a field name"),
    ],
)
def test_a_lone_surrogate_is_422_and_the_query_stays_pending(served, body, field):
    session, server = served
    qid, thread, replies = _waiting(session, _pair(0), timeout_s=20)
    status, error = _post(_answer_url(server), body % qid)
    assert (status, error) == (422, f"{field} must be valid UTF-8 text (it holds a lone surrogate)")
    assert _post(_answer_url(server), {"query_id": qid, "label": "first", "labeler": "Zoë 🙂"}) == (200, "")
    thread.join(5)
    assert (replies[0].label, replies[0].labeler) == ("first", "Zoë 🙂")


# --- 3. after a stop: 503 -------------------------------------------------------------------------


def test_an_answer_after_a_stop_is_503_before_and_after_the_session_ends(served):
    session, server = served
    stop = threading.Event()
    qid, thread, replies = _waiting(session, _pair(0), stop=stop.is_set, poll_s=0.02)
    stop.set()  # SIGTERM: the wait gives up, the query is still on screen
    thread.join(5)
    assert replies == [None]
    stopping = (503, "the run is stopping: this answer was not recorded (it is asked again when the run resumes)")
    assert _post(_answer_url(server), {"query_id": qid, "label": "first"}) == stopping
    session.finish("The run has stopped.")
    assert _post(_answer_url(server), {"query_id": qid, "label": "first"}) == stopping


def test_a_repeated_answer_after_the_end_is_still_409(served):
    session, server = served
    qid, thread, _ = _waiting(session, _pair(0))
    assert _post(_answer_url(server), {"query_id": qid, "label": "first"})[0] == 200
    thread.join(5)
    session.finish("The run has finished. Thank you!")
    assert _post(_answer_url(server), {"query_id": qid, "label": "second"}) == (409, f"query {qid} is already answered")


# --- 4. a top-m ranking ranks m -------------------------------------------------------------------


@pytest.mark.parametrize(
    "order, groups, status",
    [
        ([2, 0, 1], [0, 1, 2], 422),  # three ranked in a top-2
        ([2, 0, 1, 3], [0, 1, 2, 3], 422),  # all four
        ([2, 0, 1], [0, 1, 1], 200),  # the 2nd and 3rd tied at the cut: cut_top keeps a tie whole
        ([2, 0, 1], [0, 0, 1], 422),  # a tie above the cut does not let a third in
        ([2, 0], [0, 1], 200),
        ([2], [0], 422),  # too few, as before
    ],
)
def test_a_top_m_ranking_ranks_m(served, order, groups, status):
    session, server = served
    qid, thread, replies = _waiting(session, _ranking(4, top=2), timeout_s=20)
    got, error = _post(_answer_url(server), {"query_id": qid, "label": "ranked", "order": order, "groups": groups})
    assert got == status, error
    if status == 422 and len(order) > 2:
        assert (
            error == f"a top-2 ranking ranks 2 episodes, more only where tied with the last of them: got {len(order)}"
        )
    if status == 200:
        thread.join(5)
        assert (replies[0].order, replies[0].groups) == (tuple(order), tuple(groups))


def test_the_page_stops_a_top_m_ranking_at_m(served, page):
    session, server = served
    qid, thread, replies = _waiting(session, _ranking(4, top=2), timeout_s=30)
    page.goto(server.url)
    page.wait_for_selector('#ranking[data-preference="0"]')
    for key in ("3", "1", "4"):  # a third click is refused
        page.keyboard.press(key)
    box = page.locator("#ranking")
    assert box.get_attribute("data-order") == "2,0"
    page.keyboard.press("Shift+4")  # tied with the 2nd: allowed
    assert box.get_attribute("data-order") == "2,0,3"
    page.get_by_role("button", name="Submit ranking", exact=True).click()
    thread.join(10)
    assert (replies[0].order, replies[0].groups) == ((2, 0, 3), (0, 1, 1))


def test_a_labels_file_with_an_answer_it_could_not_write_is_never_complete(tmp_path):
    from mcap.reader import make_reader

    from pbrl.feedback.human.labels import LabelsFile

    labels = LabelsFile(tmp_path / "labels.mcap", {"sources": []})
    labels.add(label="first", labeler="ann")
    with pytest.raises(UnicodeEncodeError):
        labels.add(label="second", labeler="\ud800")
    labels.add(label="tie", labeler="ann")
    labels.close("complete")  # as analysis.label's `finally` does on any error
    with open(tmp_path / "labels.mcap", "rb") as f:
        end = next(m.metadata for m in make_reader(f).iter_metadata() if m.name == "pbrl_end")
    assert (end["status"], end["labels"]) == ("failed", "2")
    assert end["reason"].startswith("label 1 could not be written: UnicodeEncodeError")
    assert _labels(tmp_path / "labels.mcap") == ["first", "tie"]
