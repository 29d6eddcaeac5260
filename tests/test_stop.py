"""A stop request (SIGTERM, Ctrl-C, submitit's SIGUSR2) is honoured inside a generation: in the
feedback loop and inside the training round, the run goes back to the generation's start, writes
a checkpoint there and closes its log as interrupted; the same command then resumes to the log of
a run that was never stopped. A second signal during the stop changes nothing. Faults are planted
at exact points by the fork server (tests/fault_server.py)."""

from __future__ import annotations

from pathlib import Path

import pytest
from fault_server import reference_run, serving
from helpers import messages

from pbrl.log.reader import scan_log

# 10 Copy Memory generations whose training rounds take 20 steps plus one per preference, and no
# periodic checkpoint: the only checkpoint is the stop's.
ARGS = [
    "task=copy_memory",
    "condition=return_model",
    "budget.episodes=320",
    "seed=5",
    "checkpoint.every=1000",
    "train.steps_per_generation=20",
    "log.progress=false",
]
IN_GENERATION_1 = 40  # generation 0 takes 22..36 training steps (2..16 preferences), generation 1 at least 22
WAIT_S = 600  # a bound on every wait, for a machine shared with other work


@pytest.fixture(scope="module")
def server():
    with serving(ARGS) as s:
        yield s


@pytest.fixture(scope="module")
def reference(server, tmp_path_factory) -> dict:
    return messages(reference_run(server, tmp_path_factory.mktemp("reference"), WAIT_S))[1]


def _stopped(server, job: Path, plan: dict, code: int) -> tuple[dict, dict, str]:
    out = job.parent / f"{job.name}.out"
    got = server.wait(server.start(job, out, plan), WAIT_S)
    text = out.read_text()
    assert got == code and "Traceback" not in text, text
    scan, log = messages(job / "log.mcap")
    return scan.metadata["pbrl_end"], log, text


def _generations(log: dict, topic: str) -> set[int]:
    return {int(m["generation"]) for m in log.get(topic, [])}


def _resumes_to(server, job: Path, reference: dict) -> None:
    out = job.parent / f"{job.name}.resume.out"
    assert server.wait(server.start(job, out), WAIT_S) == 0, out.read_text()
    scan, log = messages(job / "log.mcap")
    assert scan.complete and log == reference
    assert not (job / "checkpoint.pt").exists()


@pytest.mark.slow
def test_sigterm_inside_the_training_round_stops_before_the_round_ends(server, reference, tmp_path):
    end, log, _ = _stopped(
        server, tmp_path / "job", {"at": "train_step", "nth": IN_GENERATION_1, "signal": "TERM"}, 143
    )
    assert (end["status"], end["reason"], end["generations"]) == ("interrupted", "SIGTERM", "1")
    # generation 1 asked its preferences (logged before its training round) but never logged the
    # round: the stop came from inside it, not at the generation's end
    assert _generations(log, "/preference") == {0, 1}
    assert _generations(log, "/model") == _generations(log, "/generation") == {0}
    _resumes_to(server, tmp_path / "job", reference)


@pytest.mark.slow
def test_sigterm_inside_the_feedback_loop_stops_before_the_next_query(server, reference, tmp_path):
    end, log, _ = _stopped(
        server, tmp_path / "job", {"at": "answer", "nth": 20, "signal": "TERM"}, 143
    )  # generation 1 or later
    assert (end["status"], end["reason"]) == ("interrupted", "SIGTERM")
    last = max(_generations(log, "/preference"))
    assert last not in _generations(log, "/model") and last not in _generations(log, "/generation")
    asked = [m for m in log["/preference"] if int(m["generation"]) == last]
    assert int(asked[-1]["preference"]) == 19  # the answer being given was logged, the next query never asked
    _resumes_to(server, tmp_path / "job", reference)


@pytest.mark.slow
def test_a_second_ctrl_c_during_the_stop_changes_nothing(server, reference, tmp_path):
    """The first Ctrl-C lands in a training round, the second in the middle of the stop's checkpoint
    write: no traceback, status interrupted, and the run resumes to the uninterrupted log."""
    second = {"at": "checkpoint", "nth": 1, "when": "mid", "signal": "INT"}
    end, _, text = _stopped(
        server, tmp_path / "job", {"at": "train_step", "nth": IN_GENERATION_1, "signal": "INT", "also": [second]}, 130
    )
    assert (end["status"], end["reason"]) == ("interrupted", "SIGINT")
    assert "SIGINT again: already stopping" in text
    _resumes_to(server, tmp_path / "job", reference)


@pytest.mark.slow
def test_sigusr2_with_a_handler_stops_then_hands_over(server, reference, tmp_path):
    """submitit installs a SIGUSR2 handler that requeues the task and exits: the run stops first,
    with its log closed, and then the handler runs (here it records the log's status and exits 7)."""
    marker = tmp_path / "handler.txt"
    end, _, _ = _stopped(
        server,
        tmp_path / "job",
        {"at": "train_step", "nth": IN_GENERATION_1, "signal": "USR2", "usr2_marker": str(marker)},
        7,
    )
    assert (end["status"], end["reason"]) == ("interrupted", "SIGUSR2")
    assert marker.read_text() == "interrupted"  # the handler ran after the log was closed
    _resumes_to(server, tmp_path / "job", reference)


@pytest.mark.slow
def test_without_a_handler_sigusr2_is_not_caught(server, tmp_path):
    """pbrl leaves SIGUSR2 to its default (the process ends) unless something installed a handler."""
    out = tmp_path / "out.txt"
    assert (
        server.wait(
            server.start(tmp_path / "job", out, {"at": "train_step", "nth": IN_GENERATION_1, "signal": "USR2"}), WAIT_S
        )
        == -12
    )
    assert "pbrl_end" not in scan_log(tmp_path / "job" / "log.mcap").metadata
