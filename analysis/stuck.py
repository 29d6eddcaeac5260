"""`python -m analysis.stuck DIR [--below X] [--window N]`: why model runs get stuck, from their logs.

The command is `analysis.commands.stuck`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.stuck import main

if __name__ == "__main__":
    sys.exit(main())
