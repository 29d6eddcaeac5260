# The paper's queries: two distinct training episodes of this generation drawn uniformly.
name: uniform
candidates: null
