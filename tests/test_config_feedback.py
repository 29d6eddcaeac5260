"""Bad teacher, loss, ensemble, query and schedule settings fail before compute, naming the keys."""

from __future__ import annotations

import pytest
from helpers import compose_run

from pbrl.config import ConfigError, validate
from pbrl.loop import run

BAD = [
    (["teacher.eps_mistake=1.5"], "teacher.eps_mistake"),
    (["teacher.eps_mistake=-0.1"], "teacher.eps_mistake"),
    (["teacher.beta=0"], "teacher.beta"),
    (["teacher.beta=-1"], "teacher.beta"),
    (["teacher.gamma=0"], "teacher.gamma"),
    (["teacher.gamma=1.1"], "teacher.gamma"),
    (["teacher.return_scale=0"], "teacher.return_scale"),
    (["task.return_scale=-1"], "task.return_scale"),
    (["teacher.eps_equal=-0.5"], "teacher.eps_equal"),
    (["train.label_noise=1"], "train.label_noise"),
    (["model.ensemble=0"], "model.ensemble"),
    (["query=disagreement"], "query.name, model.ensemble"),
    (["query=entropy", "model.ensemble=1"], "query.name, model.ensemble"),
    (["query=entropy", "model.ensemble=2", "query.candidates=497"], "query.candidates"),
    (["condition=true_return", "teacher=mistake"], "teacher.name, teacher.eps_mistake"),
    (["condition=no_memory", "teacher=stochastic"], "teacher.name, teacher.beta"),
    (["condition=true_return", "teacher=human"], "teacher.name"),
    (["schedule=fixed_rate", "schedule.episodes_per_preference=0"], "schedule.episodes_per_preference"),
    (["schedule=anneal", "schedule.pretrain=2000"], "schedule.pretrain"),
]


@pytest.mark.parametrize("overrides, key", BAD, ids=[k for _, k in BAD])
def test_bad_feedback_settings_name_their_keys(overrides, key, tmp_path):
    with pytest.raises(ConfigError, match=f"invalid config: {key}[=,]"):
        run(compose_run(overrides), tmp_path)
    assert not any(tmp_path.iterdir())  # nothing written


def test_good_settings_pass():
    for overrides in (
        ["teacher=mistake25"],
        ["teacher=skip"],
        ["query=entropy", "model.ensemble=2", "query.candidates=496"],
        ["schedule=anneal"],
        ["condition=true_return", "teacher=oracle"],
        ["teacher.beta=inf"],
    ):
        validate(compose_run(overrides))
