"""What the analysis commands share on the command line."""

from __future__ import annotations

import argparse
from pathlib import Path

from analysis.cache import FOLDER, Cache


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """`--help` with each option's default, except where there is none to show (a required option,
    a positional argument, a flag, or a default of None or [])."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.required or action.default in (None, False, argparse.SUPPRESS, []) or not action.option_strings:
            return action.help or ""
        return super()._get_help_string(action)


def add_cache_arguments(p: argparse.ArgumentParser) -> None:
    """`--no-cache` and `--cache-dir DIR`: how the command uses the cache of derived tables (analysis.cache)."""
    g = p.add_mutually_exclusive_group()
    g.add_argument("--no-cache", action="store_true", help="read every log itself: neither read nor write the cache of derived tables")
    g.add_argument("--cache-dir", type=Path, default=None, metavar="DIR",
                   help=f"keep the cache of derived tables under DIR instead of beside each log ({FOLDER}/)")  # fmt: skip


def cache_of(args: argparse.Namespace) -> Cache | None:
    """The Cache that `add_cache_arguments`' options ask for; None with --no-cache."""
    return None if args.no_cache else Cache(args.cache_dir)
