"""`python -m analysis.replay LOG_OR_RUNS_DIR -o OUT`: a Rerun recording (.rrd) per run.

The command is `analysis.commands.replay`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.replay import main

if __name__ == "__main__":
    sys.exit(main())
