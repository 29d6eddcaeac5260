"""The analysis commands other than the report (`python -m analysis.<name>`), and what every
command shares: its command-line helpers (`cli`) and outputs that are complete or absent (`outputs`)."""
