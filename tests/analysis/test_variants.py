"""analysis.variants: each run's final return at a budget point, by hand from its /generation records."""

import numpy as np
import pandas as pd
from helpers import messages

from analysis.commands import variants as variants_command
from analysis.metrics import variants


def test_final_at_an_episode_budget_is_the_mean_of_the_last_generations_up_to_it(runs_dir):
    d = runs_dir / "copy_memory" / "return_model"
    per_run = variants.finals([d], ["model.init", "task.sigma"], episodes=320, last=3)
    assert sorted(per_run["seed"]) == [1, 2] and set(per_run["model.init"]) == {"normal_0.01"}
    for row in per_run.itertuples():
        _, msgs = messages(row.run)
        gens = [m for m in msgs["/generation"] if m["episodes"] <= 320]  # 10 generations of 32 episodes
        expected = np.mean([m["mean_best8"] for m in gens[-3:]])
        assert row.episodes == 320 and np.isclose(row.final, expected)
    table = variants.summarise(per_run, ["model.init"])
    assert table["n"].tolist() == [2] and np.isclose(table["mean"].iloc[0], per_run["final"].mean())


def test_runs_that_never_reach_the_budget_are_left_out(runs_dir):
    assert (
        variants.finals([runs_dir / "copy_memory" / "return_model"], ["seed"], episodes=600).shape[0] == 1
    )  # seed 2 ran 480


def test_command_writes_both_csvs(runs_dir, tmp_path):
    out = tmp_path / "v.csv"
    assert variants_command.main([str(runs_dir / "copy_memory"), "--keys", "model.dropout", "-o", str(out)]) == 0
    table, per_run = pd.read_csv(out), pd.read_csv(out.with_suffix(".runs.csv"))
    assert len(per_run) == 6 and set(table["condition"]) == {"return_model", "reward_model", "true_return", "no_memory"}
