"""The labelling page in a real browser against the server alone (no run): buttons and keyboard
shortcuts give the labels, 403 without the token, 409 stale or repeated, 422 malformed, several
tabs see one pending query and the first answer wins, and both canvases are drawn. And against
hostile requests: a Host that is not the bound address (DNS rebinding) is 403, bodies over 64 kB
are 413, malformed or too-deep JSON is 422, and nothing prints a traceback."""

from __future__ import annotations

import json
import threading
import urllib.error
import urllib.request

import numpy as np
import pytest

pytest.importorskip("starlette")
pytest.importorskip("uvicorn")

from pbrl.feedback.human.server import MAX_BODY, LabelServer
from pbrl.feedback.human.session import Session
from pbrl.feedback.human.teacher import episode_payload

BUTTONS = {"first": "Left is better", "second": "Right is better", "tie": "Equal", "skip": "Can't tell"}
KEYS = {"first": "ArrowLeft", "second": "ArrowRight", "tie": "e", "skip": "c"}


def _query(task: str, k: int, rng: np.random.Generator) -> dict:
    if task == "pendulum_xy":
        steps = 200
        theta = rng.uniform(-np.pi, np.pi) + np.linspace(0, 3, steps)
        obs = [np.stack([np.cos(theta), np.sin(theta)], 1) for _ in range(2)]
    else:
        steps = 7
        obs = [np.concatenate([rng.random(4), np.zeros(3)])[:, None] for _ in range(2)]
    actions = [rng.uniform(-2, 2, (steps, 1)) for _ in range(2)]
    return {
        "task": task,
        "generation": 0,
        "preference": k,
        "a": episode_payload(2 * k, obs[0], actions[0]),
        "b": episode_payload(2 * k + 1, obs[1], actions[1]),
    }


@pytest.fixture
def served():
    session = Session("Which is better?", "copy_memory", "tester")
    with LabelServer(session, "127.0.0.1", 0) as server:
        yield session, server


def _ask(session: Session, queries: list[dict]) -> tuple[threading.Thread, list]:
    replies: list = []

    def run():
        for q in queries:
            replies.append(session.wait(session.post(q, {"generation": q["generation"]}), timeout_s=20))

    thread = threading.Thread(target=run, daemon=True)
    thread.start()
    return thread, replies


def _post(url: str, body) -> tuple[int, dict]:
    data = body if isinstance(body, bytes) else json.dumps(body).encode()
    request = urllib.request.Request(url, data=data, headers={"Content-Type": "application/json"}, method="POST")
    try:
        with urllib.request.urlopen(request, timeout=10) as r:
            return r.status, json.loads(r.read())
    except urllib.error.HTTPError as err:
        return err.code, {}


def _get_status(url: str) -> int:
    try:
        with urllib.request.urlopen(url, timeout=10) as r:
            return r.status
    except urllib.error.HTTPError as err:
        return err.code


@pytest.mark.slow
def test_buttons_and_shortcuts_give_their_labels(served, page):
    session, server = served
    rng = np.random.default_rng(0)
    order = ["first", "second", "tie", "skip"] * 2
    thread, replies = _ask(session, [_query("copy_memory", k, rng) for k in range(len(order))])
    page.goto(server.url)
    for k, label in enumerate(order):
        page.wait_for_selector(f'#pair[data-preference="{k}"]')
        if k < 4:
            page.get_by_role("button", name=BUTTONS[label], exact=True).click()
        else:
            page.keyboard.press(KEYS[label])
    thread.join(20)
    assert [r.label for r in replies] == order
    assert all(
        r.labeler == "tester" and r.response_s >= 0 for r in replies
    )  # teacher.labeler when the page gives no name
    for label, name in BUTTONS.items():  # each button shows its shortcut
        assert page.get_by_role("button", name=name, exact=True).locator("kbd").inner_text().strip()


def test_token_stale_repeated_malformed(served):
    session, server = served
    base, token = server.url.split("?")[0], server.token
    assert _get_status(base) == 403
    assert _get_status(base + "?token=wrong") == 403
    assert _get_status(base + "api/state?since=-1") == 403
    assert _post(base + "api/answer", {"query_id": 1, "label": "first"})[0] == 403
    assert _get_status(server.url) == 200
    answer = f"{base}api/answer?token={token}"
    q1 = session.post(_query("copy_memory", 0, np.random.default_rng(1)))
    for bad in (
        {"query_id": q1, "label": "left"},
        {"label": "first"},
        {"query_id": "1", "label": "first"},
        b"not json",
        [1, 2],
    ):
        assert _post(answer, bad)[0] == 422
    assert _post(answer, {"query_id": q1 + 7, "label": "first"})[0] == 409  # not the pending query
    assert _post(answer, {"query_id": q1, "label": "second", "labeler": "ann"})[0] == 200
    assert _post(answer, {"query_id": q1, "label": "first"})[0] == 409  # repeated
    reply = session.wait(q1, timeout_s=1)
    assert (reply.label, reply.labeler) == ("second", "ann")
    q2 = session.post(_query("copy_memory", 1, np.random.default_rng(2)))
    assert _post(answer, {"query_id": q1, "label": "first"})[0] == 409  # stale
    assert _post(answer, {"query_id": q2, "label": "tie"})[0] == 200


@pytest.mark.slow
def test_two_tabs_first_answer_wins(served, browser):
    session, server = served
    thread, replies = _ask(session, [_query("copy_memory", k, np.random.default_rng(k)) for k in range(2)])
    tabs = [browser.new_page() for _ in range(2)]
    try:
        for tab in tabs:
            tab.goto(server.url)
            tab.wait_for_selector('#pair[data-preference="0"]')
        tabs[0].get_by_role("button", name="Right is better", exact=True).click()
        for tab in tabs:  # both tabs move on to the next query by themselves
            tab.wait_for_selector('#pair[data-preference="1"]')
        assert "another tab" in tabs[1].locator("#notice").inner_text()
        tabs[1].get_by_role("button", name="Equal", exact=True).click()
        thread.join(20)
    finally:
        for tab in tabs:
            tab.close()
    assert [r.label for r in replies] == ["second", "tie"]
    assert session.answered == 2


@pytest.mark.slow
@pytest.mark.parametrize("task", ["copy_memory", "pendulum_xy"])
def test_screenshot_shows_both_episodes(served, page, task, tmp_path):
    session, server = served
    session.task = task
    session.post(_query(task, 0, np.random.default_rng(3)))
    page.goto(server.url)
    page.wait_for_selector('#pair[data-preference="0"]')
    page.keyboard.press(" ")  # pause ...
    page.keyboard.press("r")  # ... and replay from step 0, which plays again
    page.wait_for_timeout(300)
    io = pytest.importorskip("PIL.Image")
    for side in ("left", "right"):
        shot = tmp_path / f"{side}.png"
        page.locator(f"#{side}").screenshot(path=str(shot))
        pixels = np.asarray(io.open(shot).convert("RGB"), dtype=np.int16)
        drawn = (np.abs(pixels - 255).sum(axis=2) > 60).mean()  # not white
        assert drawn > 0.003, f"{task}: the {side} canvas is blank ({drawn:.4%} drawn)"
        if task == "pendulum_xy":  # the rod in gymnasium's (204, 77, 77)
            rod = (np.abs(pixels - np.array([204, 77, 77])).sum(axis=2) < 40).mean()
            assert rod > 0.003, f"the {side} pendulum's rod is not drawn ({rod:.4%})"


def _raw(
    server: LabelServer,
    method: str,
    path: str,
    body: bytes | None = None,
    headers: dict | None = None,
    chunked: bool = False,
) -> tuple[int, bytes]:
    """One request as a browser tab or a script could send it (any Host header, any body; chunked:
    without a Content-Length)."""
    import http.client

    conn = http.client.HTTPConnection("127.0.0.1", server.port, timeout=10)
    try:
        sep = "&" if "?" in path else "?"
        data = iter([body[i : i + 8192] for i in range(0, len(body), 8192)]) if chunked else body
        conn.request(
            method, f"{path}{sep}token={server.token}", body=data, headers=headers or {}, encode_chunked=chunked
        )
        response = conn.getresponse()
        return response.status, response.read()
    finally:
        conn.close()


def test_host_header_must_name_the_bound_address(served):
    """DNS rebinding: a page of evil.example whose name now resolves to 127.0.0.1 sends Host: evil.example."""
    _, server = served
    for host in (f"127.0.0.1:{server.port}", f"localhost:{server.port}", "127.0.0.1", f"[::1]:{server.port}"):
        assert _raw(server, "GET", "/", headers={"Host": host})[0] == 200, host
    for host in (f"evil.example:{server.port}", "evil.example", f"127.0.0.1.evil.example:{server.port}", ""):
        assert _raw(server, "GET", "/", headers={"Host": host})[0] == 403, host
    assert _raw(server, "POST", "/api/answer", b"{}", {"Host": "evil.example"})[0] == 403


def test_wildcard_bind_answers_to_ip_literals_and_this_host_only():
    from pbrl.feedback.human.server import allowed_hosts

    names, any_ip = allowed_hosts("0.0.0.0")
    assert any_ip and {"localhost", "127.0.0.1"} <= names and "evil.example" not in names
    names, any_ip = allowed_hosts("192.0.2.7")
    assert names == {"192.0.2.7"} and not any_ip


def test_bodies_are_capped_and_bad_json_is_422_without_a_traceback(served, capfd):
    session, server = served
    q = session.post(_query("copy_memory", 0, np.random.default_rng(3)))
    big = b'{"query_id": 1, "label": "first", "pad": "' + b"x" * MAX_BODY + b'"}'
    assert _raw(server, "POST", "/api/answer", big)[0] == 413
    assert _raw(server, "POST", "/api/answer", big, chunked=True)[0] == 413  # no length given: cut off while read
    deep = b"[" * 30_000 + b"]" * 30_000  # under the cap, far deeper than Python's parser recurses
    for body in (
        deep,
        b'{"query_id": ' + b"[" * 20_000,
        b"\xff\xfe\x00",
        json.dumps({"query_id": q, "label": ["first"]}).encode(),
        json.dumps({"query_id": q, "label": {"a": 1}}).encode(),
        b"1e999999",
        b'"' + b"\\ud800" + b'"',
    ):
        assert _raw(server, "POST", "/api/answer", body)[0] == 422, body[:40]
    assert _raw(server, "GET", "/api/state?since=" + "9" * 5000)[0] == 422
    assert (
        _raw(server, "POST", "/api/answer", json.dumps({"query_id": q, "label": "first"}).encode())[0] == 200
    )  # still serving
    err = capfd.readouterr().err
    assert "Traceback" not in err and "RecursionError" not in err, err
