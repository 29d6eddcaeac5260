"""The rankings section pools seeds only (issue 28): runs of one shape with different teachers are
two rows, while the keys a shape's name already says do not add to it."""

import pandas as pd

from analysis.metrics.shapes import MEANS, setting_label, summary


def test_a_teacher_difference_is_kept_and_shape_keys_are_not_repeated():
    shape = "rankings of 4 (Plackett-Luce) 1/42"
    assert setting_label(shape, "return_model") == shape
    assert setting_label(shape, "return_model · query.k=4, train.ranking_loss=plackett_luce") == shape
    assert (
        setting_label("graded", "return_model · teacher.grades=[0.1, 0.5], teacher.beta=2.0")
        == "graded (teacher.beta=2.0)"
    )
    assert (
        setting_label(shape, "return_model · query.k=4, teacher.eps_mistake=0.1, teacher.name=mistake")
        == f"{shape} (teacher.eps_mistake=0.1, teacher.name=mistake)"
    )


def test_runs_with_different_teachers_are_two_rows():
    shape = "rankings of 4 (Plackett-Luce) 1/42"
    groups = ["return_model · teacher.name=oracle", "return_model · teacher.name=mistake"] * 2
    runs = pd.DataFrame(
        {
            "task": "copy_memory",
            "shape": [setting_label(shape, g) for g in groups],
            "seed": [0, 0, 1, 1],
            "final": [-0.1, -0.9, -0.2, -1.1],
            "eval_kendall": 0.5,
            **dict.fromkeys(MEANS, 1.0),
        }
    )
    rows = summary(runs).set_index("shape")
    assert len(rows) == 2 and set(rows["runs"]) == {2}
    assert rows.loc[f"{shape} (teacher.name=mistake)", "final_mean"] == -1.0
