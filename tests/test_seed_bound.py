"""Seeds are bounded to int64, what the analysis holds them as (a seed of 2**64 used to train, and then
made every analysis of its folder fail with an OverflowError)."""

import pytest
from helpers import compose_run

from pbrl.config import SEED_MAX, ConfigError, validate


@pytest.mark.parametrize("seed", [2**63, 2**64, -1])
def test_a_seed_outside_int64_is_refused_naming_the_key(seed):
    with pytest.raises(
        ConfigError,
        match=r"invalid config: seed=.*allowed: an integer in \[0, 9223372036854775807\] \(2\*\*63 - 1: int64",
    ):
        validate(compose_run([f"seed={seed}"]))


def test_the_largest_int64_seed_is_accepted():
    assert validate(compose_run([f"seed={SEED_MAX}"])).seed == 2**63 - 1
