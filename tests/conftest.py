import os

# The rerun CLI prints an analytics notice on first use; keep test output clean.
os.environ.setdefault("RERUN_ANALYTICS", "false")
