"""analysis.figures.panels: a legend of long labels (an experiment's settings) is wrapped to about a
panel's width, word by word, so the layout fits it."""

import warnings

from analysis.figures import panels

LONG = (
    "return_model · query.k=2, schedule.episodes_per_preference=14.0, teacher.grades=[0.1, 0.5, 1.5], "
    "teacher.name=graded, train.ranking_loss=plackett_luce: 7142 predictions, 20 bins of 357, 4 runs"
)


def test_long_legend_labels_are_wrapped_at_spaces_and_the_layout_applies():
    fig, axes = panels.panels(1, 2)
    for ax in axes[0]:
        for i in range(3):
            ax.plot([0, 1], [i, i + 1], label=f"{i}: {LONG}")
        panels.legend_below(ax)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # matplotlib's "Tight layout not applied" is a UserWarning
        fig.tight_layout()
    texts = [t.get_text() for t in axes[0][0].get_legend().get_texts()]
    for i, text in enumerate(texts):
        lines = text.split("\n")
        assert len(lines) > 1 and all(len(line) <= panels.LEGEND_WRAP for line in lines)
        assert " ".join(lines) == f"{i}: {LONG}"  # every word kept, in order, none cut
