"""`python -m analysis.label LOG_OR_DIR -o labels.mcap [--pairs queries|random] [--n N]`: label
pairs of saved logs by hand, on the labelling page of `teacher=human` (docs/labelling.md).

The command is `analysis.commands.label`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.label import main

if __name__ == "__main__":
    sys.exit(main())
