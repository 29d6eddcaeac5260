"""What the analysis commands (and `pipelines.evaluate`, `pipelines.reproduce`) share on the command
line: help with defaults, argument types that check their range, and one line per error.

Every command's `main` is wrapped in `one_line_errors`: bad arguments, a missing path, a file that
is not a pbrl log (`LogError`), `UsageError` and any file-system error (a full disk, a read-only
folder) print one line, `error: ...`, on stderr and give exit code 2, without a traceback.
"""

from __future__ import annotations

import argparse
import errno
import functools
import os
import sys
from collections.abc import Callable
from pathlib import Path

from analysis.tables.cache import FOLDER, Cache


class UsageError(ValueError):
    """Input a command cannot work with (an empty folder, an option that does not fit the data); the
    message names the path or option."""


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """`--help` with each option's default, except where there is none to show (a required option,
    a positional argument, a flag, or a default of None or [])."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.required or action.default in (None, False, argparse.SUPPRESS, []) or not action.option_strings:
            return action.help or ""
        return super()._get_help_string(action)


class Parser(argparse.ArgumentParser):
    """argparse, but a bad argument is one line (`error: ...`), not the usage text and then the error."""

    def error(self, message: str):
        print(f"error: {message} (python -m {self.prog.removeprefix('python -m ')} --help)", file=sys.stderr)
        sys.exit(2)


def positive(text: str) -> int:
    """An integer >= 1 (argparse type)."""
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"{value} must be an integer >= 1")
    return value


def ranged(lo: int, hi: int | None = None) -> Callable[[str], int]:
    """An integer in [lo, hi] (argparse type; hi None: no upper bound)."""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"{text!r} is not an integer") from None
        if value < lo or (hi is not None and value > hi):
            raise argparse.ArgumentTypeError(f"{value} must be an integer in [{lo}, {hi if hi is not None else '...'}]")
        return value

    return parse


def os_error_line(err: OSError) -> str:
    """One line naming the path and the cause of a file-system error."""
    code = errno.errorcode.get(err.errno, "") if err.errno else ""
    where = err.filename if err.filename is not None else None
    if err.filename2 is not None:
        where = f"{where} -> {err.filename2}"
    cause = err.strerror or str(err)
    return f"error: {where + ': ' if where else ''}{cause}" + (f" [{code}]" if code else "")


def one_line_errors(main: Callable[[list[str] | None], int]) -> Callable[[list[str] | None], int]:
    """`main(argv) -> exit code`, with the errors of the module docstring as one line and exit code 2."""
    from pbrl.log.reader import LogError

    @functools.wraps(main)
    def guarded(argv: list[str] | None = None) -> int:
        try:
            return main(argv)
        except KeyboardInterrupt:
            print("error: interrupted (Ctrl-C); no output was replaced", file=sys.stderr)
            return 130
        except BrokenPipeError:
            _quiet_stdout()  # the reader went away (`| head`): nothing to say, and nothing to flush at exit
            return 141
        except (UsageError, LogError) as err:
            print(f"error: {err}", file=sys.stderr)
        except OSError as err:
            print(os_error_line(err), file=sys.stderr)
        return 2

    return guarded


def _quiet_stdout() -> None:
    try:
        devnull = os.open(os.devnull, os.O_WRONLY)
        os.dup2(devnull, sys.stdout.fileno())
    except (OSError, ValueError, AttributeError):  # stdout is not a file (a test's capture)
        pass


def add_cache_arguments(p: argparse.ArgumentParser) -> None:
    """`--no-cache` and `--cache-dir DIR`: how the command uses the cache of derived tables (analysis.tables.cache)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument(
        "--no-cache",
        action="store_true",
        help="read every log itself: neither read nor write the cache of derived tables",
    )
    g.add_argument(
        "--cache-dir",
        type=Path,
        default=None,
        metavar="DIR",
        help=f"keep the cache of derived tables under DIR instead of beside each log ({FOLDER}/)",
    )


def cache_of(args: argparse.Namespace) -> Cache | None:
    """The Cache that `add_cache_arguments`' options ask for; None with --no-cache."""
    return None if args.no_cache else Cache(args.cache_dir, verify=getattr(args, "verify", False))
