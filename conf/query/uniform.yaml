# The paper's queries: two distinct training episodes of this generation drawn uniformly.
#
# Every key is the schema's default (pbrl.config.QueryConfig).
