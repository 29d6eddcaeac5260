# A person is the teacher, on a local labelling page (pbrl/feedback/human; docs/labelling.md).
# The run prints the page's URL (with a per-run token) before the first query.
#
# The page's keys keep the schema's defaults unless set: teacher.host 127.0.0.1, teacher.port 0 (any
# free port), teacher.timeout_s null (a query waits forever), teacher.labeler "" (recorded when the page gives no name).
name: human
