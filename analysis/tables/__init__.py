"""Log -> tables: find the logs under a folder, read each into DataFrames (one row per record),
cache them beside the log, and name the group each run is pooled with."""
