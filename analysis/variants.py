"""`python -m analysis.variants DIR [DIR ...] --keys model.init,model.dropout [--episodes N] -o OUT.csv`:
final mean-of-best-8 per task, condition and the values of any config keys, over seeds.

The command is `analysis.commands.variants`; this module is its `python -m` entry point.
"""

import sys

from analysis.commands.variants import main

if __name__ == "__main__":
    sys.exit(main())
