"""The `pbrl` command: `pbrl SUBCOMMAND [ARGS...]` runs `python -m MODULE [ARGS...]`.

Each subcommand is a thin alias of a module: the arguments after it are passed on unchanged
(Hydra overrides, options, `--help`), in the same process (exec), so exit codes and signals
(SIGTERM from a scheduler, Ctrl-C) reach the module as they would with `python -m`.
`pbrl --help` lists the subcommands with the first line of each module's docstring.
"""

from __future__ import annotations

import ast
import importlib.util
import os
import sys

# subcommand -> (module, arguments put before the user's)
COMMANDS: dict[str, tuple[str, tuple[str, ...]]] = {
    "train": ("pipelines.train", ()),
    "sweep": ("pipelines.train", ("-m",)),
    "reproduce": ("pipelines.reproduce", ()),
    "report": ("analysis.report", ()),
    "replay": ("analysis.replay", ()),
    "evaluate": ("pipelines.evaluate", ()),
    "runs": ("analysis.runs", ()),
    "export": ("analysis.export", ()),
    "label": ("analysis.label", ()),
    "stuck": ("analysis.stuck", ()),
    "variants": ("analysis.variants", ()),
    "calibration": ("analysis.calibration_trained", ()),
    "readme": ("analysis.report.readme", ()),
}
SUMMARIES = {  # what the modules' docstrings do not say in their first line
    "train": "one run: `pbrl train task=pendulum_xy condition=return_model seed=3`",
    "sweep": "a Hydra multirun (`python -m pipelines.train -m`): `pbrl sweep +experiment=paper hydra/launcher=pbrl_joblib`",
}


def command_line(name: str, args: list[str]) -> list[str]:
    """The `python -m ...` command that `pbrl NAME ARGS...` runs."""
    module, prefix = COMMANDS[name]
    return [sys.executable, "-m", module, *prefix, *args]


def summary(name: str) -> str:
    """The first line of the module's docstring, read from its source (no import: torch stays unloaded)."""
    if name in SUMMARIES:
        return SUMMARIES[name]
    spec = importlib.util.find_spec(COMMANDS[name][0])
    doc = ast.get_docstring(ast.parse(open(spec.origin, encoding="utf-8").read())) or ""
    return doc.strip().split("\n\n")[0].replace("\n", " ")


def usage() -> str:
    width = max(map(len, COMMANDS))
    lines = [
        "usage: pbrl SUBCOMMAND [ARGS...]   (pbrl SUBCOMMAND --help: the module's own help)",
        "",
        "Evolutionary preference-based RL for POMDPs. Each subcommand runs `python -m MODULE ARGS...`:",
        "",
    ]
    for name, (module, prefix) in COMMANDS.items():
        lines.append(f"  {name:<{width}}  {' '.join(['python -m', module, *prefix])}")
        lines.append(f"  {'':<{width}}    {summary(name)}")
    return "\n".join(lines)


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] in ("-h", "--help", "help"):
        print(usage())
        return 0
    name, args = argv[0], argv[1:]
    if name not in COMMANDS:
        print(f"error: pbrl: unknown subcommand {name!r}; one of: {', '.join(COMMANDS)} (pbrl --help)", file=sys.stderr)
        return 2
    cmd = command_line(name, args)
    sys.stdout.flush()
    os.execv(cmd[0], cmd)
    return 0  # not reached


if __name__ == "__main__":
    sys.exit(main())
