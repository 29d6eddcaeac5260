"""`python -m analysis.report`: see `analysis.report`."""

import sys

from analysis.report.command import main

sys.exit(main())
