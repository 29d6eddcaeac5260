"""Tables -> metrics: every number the report, the diagnostics and the commands show, recomputed
from the tables of `analysis.tables` (numpy and pandas only: no torch)."""
