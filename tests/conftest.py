import copy
import functools
import os

import helpers

# The rerun CLI prints an analytics notice on first use; keep test output clean.
os.environ.setdefault("RERUN_ANALYTICS", "false")

from browser import browser, page  # noqa: F401  (headless Chromium for the labelling-page tests; tests/browser.py)

_compose_run = helpers.compose_run


@functools.cache
def _composed(overrides: tuple[str, ...], cwd: str):
    return _compose_run(list(overrides))


def compose_run_once(overrides: list[str] | None = None):
    """helpers.compose_run, composed once per set of overrides (Hydra's compose costs about 0.3 s, and
    hundreds of tests compose the same few configs); each caller gets its own deep copy to change."""
    return copy.deepcopy(_composed(tuple(overrides or ()), os.getcwd()))


helpers.compose_run = compose_run_once  # before the test modules' `from helpers import compose_run`


def pytest_collection_modifyitems(config, items):
    """Slow tests first (stable: files keep their order otherwise). The two workers take whole files
    in this order, so the long files start early instead of leaving one worker alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
