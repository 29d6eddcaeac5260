"""`python -m analysis.calibration_trained DIR -o OUT`: Figure 3 on fresh pairs and on trained pairs.

The command is `analysis.commands.calibration_trained`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.calibration_trained import main

if __name__ == "__main__":
    sys.exit(main())
