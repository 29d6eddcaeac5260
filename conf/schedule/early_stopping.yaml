# The paper's schedule (our formula, docs/method.md "Query schedule"): ask until `patience` fresh
# preferences in a row were predicted right, at most max_per_generation per generation.
name: early_stopping
patience: 2
max_per_generation: 16
