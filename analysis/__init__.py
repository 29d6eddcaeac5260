"""Analysis of pbrl run logs along one path, each stage a sub-package:

    log -> tables      analysis.tables    find the logs, read each into DataFrames (episodes,
                                          preferences, models, generations, rankings; the labels
                                          files' answers), cache them beside the log (Parquet),
                                          name the group each run is pooled with
    tables -> metrics  analysis.metrics   every number shown, recomputed from the tables alone
                                          (numpy and pandas: no torch)
    metrics -> figures analysis.figures   matplotlib (Agg) drawings of the metric tables
    -> report          analysis.report    `python -m analysis.report`: figures, CSVs, report.md
    commands           analysis.commands  export, replay, runs, label, stuck, variants,
                                          calibration_trained; what every command shares (cli, outputs)

The MCAP log is the single source of truth: nothing here reads anything else (the cache is derived
from it and keyed by it). `python -m analysis.<command>` runs a command (the top-level modules
export, replay, runs, label, stuck, variants and calibration_trained are its entry points), and so
does `pbrl <command>` (pipelines/cli.py).
"""
