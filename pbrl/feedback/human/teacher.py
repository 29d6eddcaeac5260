"""HumanTeacher: the run's queries go to the labelling page one at a time, the person's answers
come back (pbrl/feedback/teacher.py's interface: `answer(query) -> Answer`, `source`, a context manager).

Resume: `take_back(records)` gives it the /preference and /ranking records an interrupted run
already logged (of the generations the resumed run replays); a query with the same generation,
preference index and episodes is answered from them, so nobody is asked twice. While it waits it polls
`stop_requested()` (set by the supervisor), and raises AnswerInterrupted when a stop was asked for.
"""

from __future__ import annotations

import json
import math
import sys
from collections.abc import Callable, Iterable
from pathlib import Path

import numpy as np

from pbrl.config import ConfigError, RunConfig, to_dict
from pbrl.config.diff import config_diff
from pbrl.feedback import grades as grading
from pbrl.feedback.human.server import BindError, LabelServer
from pbrl.feedback.human.session import Session
from pbrl.feedback.ranking import RankAnswer
from pbrl.feedback.teacher import Answer, AnswerInterrupted


def episode_payload(episode: int, obs: np.ndarray, actions: np.ndarray) -> dict:
    """What the page draws of one episode (never its rewards or return)."""
    obs, actions = np.asarray(obs, dtype=np.float64), np.asarray(actions, dtype=np.float64)
    return {
        "episode": int(episode),
        "steps": int(obs.shape[0]),
        "obs_dim": int(obs.shape[1]),
        "act_dim": int(actions.shape[1]),
        "observations": np.round(obs, 5).ravel().tolist(),
        "actions": np.round(actions, 5).ravel().tolist(),
    }


class HumanTeacher:
    source = "human"

    def __init__(
        self,
        question: str,
        task: str,
        host: str = "127.0.0.1",
        port: int = 0,
        timeout_s: float | None = None,
        labeler: str = "",
        announce: Callable[[str], None] | None = None,
        grades: int = 0,
    ):
        self.session = Session(question, task, labeler)
        self.session.confirm_s = 30.0  # the page's 200 waits for recorded(): the answer is on disk
        self.grades = grading.names(grades) if grades else ()  # teacher.grades: the pair page offers these strengths
        try:
            self.server = LabelServer(self.session, host, port)
        except BindError as err:
            raise ConfigError(f"invalid config: {err}") from err
        self.url = self.server.url
        self.timeout_s = timeout_s
        self.config: dict | None = None  # the run's config (make() sets it): answers are taken back only from its logs
        self.stop_requested: Callable[[], bool] = lambda: False
        self._answers: dict[
            tuple, Answer | RankAnswer
        ] = {}  # (generation, preference, episodes) -> an answer taken back
        self._announce = announce or _announce
        self.announced = False

    def attach(
        self, stop_requested: Callable[[], bool], previous_logs: Iterable[Path] = (), start_generation: int = 0
    ) -> int:
        """Called by the supervisor (pbrl/supervisor.py) before the first query: what tells a
        wait to give up (the run's stop request), and the logs of an interrupted run of this config,
        whose answers of generations >= start_generation are taken back; returns how many."""
        self.stop_requested = stop_requested
        return self.take_back(answers_from_logs(previous_logs, start_generation, self.config))

    def take_back(self, records: Iterable[dict]) -> int:
        """/preference records (dicts with generation, preference, episode_a, episode_b, label,
        response_s, labeler, grade) or /ranking records (with episodes, order, groups instead of the
        pair's fields) of an interrupted run; returns how many were taken back."""
        n = 0
        for r in records:
            response_s, labeler = float(r.get("response_s", math.nan)), str(r.get("labeler", ""))
            if "episodes" in r:
                key = (int(r["generation"]), int(r["preference"]), tuple(int(e) for e in r["episodes"]))
                order, groups = (tuple(int(x) for x in r[f]) for f in ("order", "groups"))
                self._answers[key] = RankAnswer(str(r["label"]), order, groups, response_s, labeler)
            else:
                key = (int(r["generation"]), int(r["preference"]), (int(r["episode_a"]), int(r["episode_b"])))
                self._answers[key] = Answer(str(r["label"]), response_s, labeler, int(r.get("grade", 0)))
            if r.get("labeler", "") != "timeout":
                self.session.answered += 1
                self.session._response_total += float(r.get("response_s", 0.0) or 0.0)
            n += 1
        return n

    def answer(self, query) -> Answer:
        key = (int(query.generation), int(query.preference), (int(query.episode_a), int(query.episode_b)))
        if key in self._answers:
            return self._answers.pop(key)
        reply = self._ask(
            query,
            {
                "kind": "pair",
                "grades": list(self.grades),
                "a": episode_payload(query.episode_a, query.obs_a, query.actions_a),
                "b": episode_payload(query.episode_b, query.obs_b, query.actions_b),
            },
        )
        return Answer(reply.label, reply.response_s, reply.labeler, reply.grade)

    def rank(self, query) -> RankAnswer:
        """A ranking of query.k > 2 episodes (pbrl/feedback/ranking.py's RankQuery), played in sync on the page."""
        key = (int(query.generation), int(query.preference), tuple(int(e) for e in query.episodes))
        if key in self._answers:
            return self._answers.pop(key)
        items = [episode_payload(e, o, a) for e, o, a in zip(query.episodes, query.obs, query.actions)]
        reply = self._ask(query, {"kind": "ranking", "items": items, "top": query.top})
        return RankAnswer(reply.label, reply.order, reply.groups, reply.response_s, reply.labeler)

    def _ask(self, query, shown: dict):
        """Post a query to the page and wait for its Reply; AnswerInterrupted when a stop is asked for."""
        payload = {
            "task": query.task,
            "generation": int(query.generation),
            "preference": int(query.preference),
            **shown,
        }
        if not self.announced:  # once, before the first query a person is asked (not for a run with nothing to ask)
            self._announce(f"labelling page: {self.url}")
            self.announced = True
        qid = self.session.post(payload, progress={"generation": int(query.generation)})
        reply = self.session.wait(qid, self.timeout_s, self.stop_requested)
        if reply is None:
            raise AnswerInterrupted(f"stop requested while waiting for an answer to preference {query.preference}")
        return reply

    def recorded(self) -> None:
        """The loop has written and flushed the last answer: its page gets its 200 now."""
        self.session.recorded()

    def close(self, message: str = "The run has finished. Thank you!") -> None:
        self.session.finish(message)
        self.server.close()

    def __enter__(self) -> HumanTeacher:
        return self

    def __exit__(self, *exc) -> None:
        self.close("The run has stopped." if exc and exc[0] is not None else "The run has finished. Thank you!")


def answers_from_logs(paths: Iterable[Path], start_generation: int, config: dict | None = None) -> list[dict]:
    """The human answers (/preference records of generation >= start_generation) in `paths`,
    newest log first; where several logs hold the same query the newest wins. A log cut short is
    read up to its last complete chunk. With `config`, a log made with another config (as compared
    on resume) is left out: its episodes are not this run's."""
    from pbrl.log.reader import LogError, iter_log, read_metadata

    found: dict[tuple, dict] = {}
    for path in reversed([Path(p) for p in paths]):
        try:
            if config is not None and config_diff(config, json.loads(read_metadata(path)["config"])):
                continue
            for topic, m, _ in iter_log(path, topics={"/preference", "/ranking"}):
                if m.generation >= start_generation and m.source == "human":
                    fields = (
                        ("episodes", "order", "groups") if topic == "/ranking" else ("episode_a", "episode_b", "grade")
                    )
                    r = {
                        k: getattr(m, k, 0)
                        for k in ("generation", "preference", "label", "response_s", "labeler", *fields)
                    }
                    episodes = tuple(r["episodes"]) if topic == "/ranking" else (r["episode_a"], r["episode_b"])
                    found[(r["generation"], r["preference"], episodes)] = r
        except (LogError, OSError, KeyError, ValueError):
            continue
    return [found[k] for k in sorted(found)]


def _announce(line: str) -> None:
    print(line, file=sys.stderr, flush=True)


def make(cfg: RunConfig) -> HumanTeacher:
    t = cfg.teacher
    teacher = HumanTeacher(
        cfg.task.question, cfg.task.name, t.host, t.port, t.timeout_s, t.labeler, grades=len(t.grades)
    )
    teacher.config = to_dict(cfg)
    return teacher
