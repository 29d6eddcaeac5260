"""`python -m analysis.runs DIR`: one line per run found under DIR, without decoding any episode.

The command is `analysis.commands.runs`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.runs import main

if __name__ == "__main__":
    sys.exit(main())
