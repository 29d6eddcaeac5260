"""What the analysis commands share on the command line."""

from __future__ import annotations

import argparse


class HelpFormatter(argparse.ArgumentDefaultsHelpFormatter):
    """`--help` with each option's default, except where there is none to show (a required option,
    a positional argument, a flag, or a default of None or [])."""

    def _get_help_string(self, action: argparse.Action) -> str:
        if action.required or action.default in (None, False, argparse.SUPPRESS, []) or not action.option_strings:
            return action.help or ""
        return super()._get_help_string(action)
