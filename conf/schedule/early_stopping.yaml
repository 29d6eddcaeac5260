# The paper's schedule (our formula, docs/method.md "Query schedule"): ask until `patience` fresh
# preferences in a row were predicted right, at most max_per_generation per generation.
#
# Every key is the schema's default (pbrl.config.ScheduleConfig): patience 2, max_per_generation 16.
