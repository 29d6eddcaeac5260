"""A person as the teacher: a local labelling page (issue 10; docs/labelling.md).

`make(cfg)` is what `pbrl.feedback.teachers.make` calls for `teacher=human`: it binds the page's server
(a ConfigError naming teacher.host / teacher.port if it cannot), prints the page's URL with the
run's token, and returns a HumanTeacher with the interface of pbrl/feedback/teacher.py. Needs the `human`
extra (Starlette, uvicorn); nothing here is imported by a run with a synthetic teacher.

    net.py      binding the socket (also checked by config.validate, before any compute)
    session.py  the pending query and its answer, shared by the asking thread and the server
    server.py   Starlette app + uvicorn in a thread: the page, its long poll, the answer endpoint
    teacher.py  HumanTeacher: one query at a time; answers taken back from an interrupted run
    labels.py   the labels file of `analysis.label` (offline labelling of saved logs)
    static/     the page: plain HTML, JS and canvas, no external assets
"""


def make(cfg):
    """pbrl.feedback.teachers.make's `human` branch: the run's HumanTeacher (imports the server lazily)."""
    try:
        from pbrl.feedback.human.teacher import make as make_teacher
    except ImportError as err:
        from pbrl.config import ConfigError

        raise ConfigError(
            f"invalid config: teacher.name='human' needs the labelling page's server ({err}): pip install -e '.[human]'"
        ) from err
    return make_teacher(cfg)
