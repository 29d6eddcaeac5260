"""`python -m analysis.report RUNS_DIR -o OUT_DIR`: Figures 2-4, Table 1 and the metric tables of
every pbrl log under RUNS_DIR, recomputed from the raw records, with a report.md that embeds them.

Runs are pooled only over seeds: every setting that differs between runs makes its own group
(`analysis.tables.groups`), with its own line and row. Every "final" is `analysis.metrics.final`'s
(`--final-generations`). The report opens with what the runs achieved; the paper's claims follow
when the folder holds the runs they need (`analysis.metrics.claims.missing`), else one line says
which are missing.

Written into OUT_DIR (complete or absent: staged, then moved into place, `complete.json` last;
`analysis.outputs`):
    figure2.{png,pdf}          mean-of-best-8 return against training episodes
    figure3.{png,pdf}          calibration curves (equal-count bins)
    figure4.{png,pdf}          error rate and training loss per model group
    preference_rate.{png,pdf}  training episodes per preference over training
    figure2.csv, figure3.csv, figure4.csv, preference_rate.csv   the data drawn
    eval_predictions.{png,pdf}, rank_correlation.{png,pdf}, accuracy_curves.{png,pdf}, loss_curves.{png,pdf}
                               the return model on held-out eval episodes; fresh accuracy and loss over
                               training (analysis.metrics.heldout; CSVs of the same names)
    generations.csv            every run's recomputed per-generation metrics
    table1.csv                 hyperparameters and parameter counts per task and model
    achieved.csv, runs.csv, seeds.csv, bad_logs.csv, claims.csv (when the claims are shown)
    report.md
"""
