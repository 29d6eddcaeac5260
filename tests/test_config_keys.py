"""Each key is declared once, with its meaning and allowed values (pbrl/config/schema.py); the config
package sits below the rest of pbrl; task=gym without task.env_id is named directly."""

from __future__ import annotations

import re
import typing
from pathlib import Path

import pytest
from helpers import compose_run

from pbrl import config as C
from pbrl.config import ConfigError

ROOT = Path(__file__).resolve().parents[1]


def test_every_key_says_what_it_means_and_a_nullable_key_what_null_means():
    keys = C.run_keys()
    assert len(keys) > 60
    for k in keys:
        assert k.spec.doc.strip(), f"{k.name} has no doc"
        nullable = type(None) in typing.get_args(k.hint)
        assert nullable == (k.spec.null is not None), f"{k.name}: the type's null and the declaration's disagree"


def test_the_defaults_pass_their_own_declarations():
    for k in C.run_keys():
        C.check_key(k, k.default)


def test_the_config_package_imports_nothing_above_it():
    allowed = re.compile(r"pbrl\.(config|rng|net)\b")
    for path in sorted((ROOT / "pbrl" / "config").glob("*.py")):
        for line in path.read_text().splitlines():
            m = re.match(r"\s*(?:from|import)\s+(pbrl\.[\w.]+)", line)
            assert m is None or allowed.match(m.group(1)), f"{path.name}: {line.strip()}"


def test_the_models_take_their_choices_from_the_config():
    from pbrl.models import model_input, tcn

    assert tcn.INITS is C.INITS and model_input.INPUTS is C.MODEL_INPUTS
    assert C.INITS == ("normal_0.01", "cited_code") and C.MODEL_INPUTS == ("paper", "obs_action")


def test_task_gym_without_env_id_names_the_key():
    with pytest.raises(ConfigError) as err:
        compose_run(["task=gym"])
    assert str(err.value) == (
        "invalid config: task.env_id is required for task=gym (task.env_id=ID, any registered gymnasium id)"
    )
    assert compose_run(["task=gym", "task.env_id=CartPole-v1"]).task.name == "CartPole-v1"
