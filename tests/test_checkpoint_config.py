"""What a resume compares: every key that can change the log, and nothing else."""

from pbrl.config import RunConfig, to_dict
from pbrl.job.checkpoint import config_diff


def test_keys_that_cannot_change_the_log_are_not_compared():
    a, b = to_dict(RunConfig()), to_dict(RunConfig())
    b["teacher"]["port"], b["teacher"]["host"] = 8731, "0.0.0.0"
    b["log"]["progress"], b["log"]["live"], b["log"]["live_addr"] = False, "rerun", "run.rrd"
    b["checkpoint"]["every"] = 7
    assert config_diff(a, b) == []


def test_keys_that_change_the_log_are_compared():
    a, b = to_dict(RunConfig()), to_dict(RunConfig())
    b["teacher"]["timeout_s"], b["teacher"]["labeler"], b["log"]["artifacts"], b["seed"] = 5.0, "ann", False, 1
    assert config_diff(a, b) == ["log.artifacts", "seed", "teacher.labeler", "teacher.timeout_s"]
