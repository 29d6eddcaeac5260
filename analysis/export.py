"""`python -m analysis.export DIR -o OUT [--format parquet|csv]`: every run's records as tables.

The command is `analysis.commands.export`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.export import main

if __name__ == "__main__":
    sys.exit(main())
