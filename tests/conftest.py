import os

# The rerun CLI prints an analytics notice on first use; keep test output clean.
os.environ.setdefault("RERUN_ANALYTICS", "false")

from browser import browser, page  # noqa: F401  (headless Chromium for the labelling-page tests; tests/browser.py)


def pytest_collection_modifyitems(config, items):
    """Slow tests first (stable: files keep their order otherwise). The two workers take whole files
    in this order, so the long files start early instead of leaving one worker alone at the end."""
    items.sort(key=lambda item: item.get_closest_marker("slow") is None)
