import os

# The rerun CLI prints an analytics notice on first use; keep test output clean.
os.environ.setdefault("RERUN_ANALYTICS", "false")

from browser import browser, page  # noqa: E402, F401  (headless Chromium for the labelling-page tests; tests/browser.py)
