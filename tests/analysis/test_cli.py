"""Command-line manners: --help shows defaults, but never `(default: None)` for a required option."""

from __future__ import annotations

import pytest

from analysis.commands import export, replay, runs
from analysis.report import command as report
from pipelines import evaluate


@pytest.mark.parametrize("module", [report, replay, runs, export, evaluate])
def test_help_has_no_empty_defaults(module):
    text = module.parser().format_help()
    assert "(default: None)" not in text and "(default: False)" not in text
    for action in module.parser()._actions:
        if action.required and action.option_strings:
            assert any(opt in text for opt in action.option_strings)


def test_help_still_shows_real_defaults():
    assert "(default: 20)" in report.parser().format_help()  # --bins
