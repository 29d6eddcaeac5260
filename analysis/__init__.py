"""Analysis of pbrl run logs: load every `log.mcap` under a folder into pandas, recompute the
paper's metrics from the raw records, draw Figures 2-4 and Table 1 (`python -m analysis.report`),
and replay runs in Rerun (`python -m analysis.replay`).

Modules, one job each:
    load        find logs, read them into DataFrames (one row per record), list the bad and altered ones
    groups      which runs are pooled: only seeds (every other differing config key makes a group)
    final       the one "final" of a run (mean of mean-of-best-8 over its last 100 generations)
    metrics     mean-of-best-8, preference accuracy, loss, calibration, preference rate
    conditions  how a condition is drawn (colour by kernel size, dashes without memory)
    figures     Figures 2, 3, 4 with matplotlib (Agg)
    tables      Table 1 and the run tables
    report      the `analysis.report` command
    selection   the `--generations` syntax of the replay
    replay      the `analysis.replay` command (Rerun recordings; entities and blueprint in pbrl.viz.viewer)
    diagnostics the return model on held-out eval episodes; accuracy and loss curves (in the report)
    runs        the `analysis.runs` command: one line per run, from summaries and metadata
    export      the `analysis.export` command: every record as Parquet / CSV tables
    outputs     outputs that are complete or absent (staging, rename, completion marker)
    cache       the tables of `load` cached as Parquet beside each log, never stale (key: see the module)
    cli         what the commands share (help formatting, argument types, one-line errors, --no-cache / --cache-dir)
"""
