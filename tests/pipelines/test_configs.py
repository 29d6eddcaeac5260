"""The Hydra configs carry Table 1 and the four conditions; bad groups are named."""

from __future__ import annotations

import pytest
from helpers import compose_run
from hydra.errors import ConfigCompositionException
from omegaconf.errors import ConfigKeyError, ValidationError


def test_table1_values():
    cm, pd = compose_run(["task=copy_memory"]), compose_run(["task=pendulum_xy"])
    assert (cm.task.history, cm.task.hidden, cm.task.sigma, cm.task.population, cm.task.children) == (
        4,
        [16, 16],
        0.03,
        16,
        16,
    )
    assert (pd.task.history, pd.task.hidden, pd.task.sigma, pd.task.population, pd.task.children) == (
        8,
        [32, 64],
        0.1,
        16,
        16,
    )
    assert (cm.task.return_model.channels, cm.task.return_model.levels, cm.task.return_model.kernel_size) == (4, 2, 7)
    assert (cm.task.reward_model.channels, cm.task.reward_model.levels, cm.task.reward_model.kernel_size) == (10, 2, 1)
    assert (pd.task.return_model.channels, pd.task.return_model.levels, pd.task.return_model.kernel_size) == (12, 3, 7)
    assert (pd.task.reward_model.channels, pd.task.reward_model.levels, pd.task.reward_model.kernel_size) == (32, 3, 1)


def test_conditions():
    rm, rw, tr, nm = (
        compose_run([f"condition={c}"]) for c in ("return_model", "reward_model", "true_return", "no_memory")
    )
    assert (rm.model_spec.kernel_size, rm.history) == (7, 4)
    assert (rw.model_spec.kernel_size, rw.history) == (1, 4)
    assert (tr.model_spec, tr.condition.selection, tr.history) == (None, "true_return", 4)
    assert (nm.model_spec, nm.condition.selection, nm.history) == (None, "true_return", 1)


@pytest.mark.parametrize("override,needle", [("task=cartpole", "task"), ("condition=foo", "condition")])
def test_unknown_group_option_is_named(override, needle):
    with pytest.raises(ConfigCompositionException, match=needle):
        compose_run([override])


def test_unknown_key_and_wrong_type_are_rejected():
    with pytest.raises(ConfigCompositionException):
        compose_run(["task.sigmaa=0.1"])
    with pytest.raises((ConfigCompositionException, ValidationError, ConfigKeyError)):
        compose_run(["task.history=four"])
