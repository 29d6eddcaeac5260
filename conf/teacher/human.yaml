# A person is the teacher, on a local labelling page (pbrl/human; docs/labelling.md).
# The run prints the page's URL (with a per-run token) before the first query.
name: human
host: 127.0.0.1
port: 0          # 0: any free port
timeout_s: null  # seconds a query may wait unanswered before it counts as skip; null: forever
labeler: ""      # recorded when the page gives no name
