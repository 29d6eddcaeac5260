"""Metrics -> figures: matplotlib (Agg) drawings of the tables of `analysis.metrics.paper`."""
