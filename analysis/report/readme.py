"""Numbers generated, never copied: the generated sections of a results folder's README.

A generated section is marked in the markdown and names the CSV it shows:

    <!-- generated: claims -->                         claims.csv, its CLAIMS_COLUMNS
    <!-- generated: runs.csv columns=run,seed digits=3 -->   any CSV of the folder, chosen columns
    ...                                                (the table; rewritten by `regenerate`)
    <!-- end generated -->

`regenerate(readme, folder)` rewrites every section from its CSV (a markdown table: floats to `digits`
significant digits, default DIGITS); `check(readme, folder)` lists every number inside a section that its
CSV does not hold at the rounding shown (a number printed with d decimals matches a CSV value within half
a unit of its last digit; numbers inside CSV text cells count as written), and `stale(readme, folder)`
the sections whose text differs from what `regenerate` would write. Outside the markers the prose is the
author's own; numbers there are not checked.

    python -m analysis.report.readme FOLDER [README] [--check]   (README: FOLDER/README.md)
"""

from __future__ import annotations

import argparse
import re
import sys
from dataclasses import dataclass
from pathlib import Path

import pandas as pd

from analysis.report import markdown

START = re.compile(r"<!--\s*generated:\s*(?P<source>[\w.-]+)(?P<options>[^>]*?)\s*-->")
END = "<!-- end generated -->"
NUMBER = re.compile(r"(?<![\w.])[-−]?(?:\d+(?:\.\d*)?|\.\d+)(?:[eE][-+]?\d+)?")
DIGITS = 3
CLAIMS_COLUMNS = ["section", "claim", "paper", "pbrl", "n", "effect", "ci_low", "ci_high", "p", "verdict"]
DEFAULT_COLUMNS = {"claims.csv": CLAIMS_COLUMNS}


@dataclass(frozen=True)
class Section:
    source: str  # the CSV's file name in the folder
    columns: list[str] | None  # None: the source's default columns (all of them)
    digits: int
    body_start: int  # offsets of the text between the markers
    body_end: int


def _options(text: str) -> dict[str, str]:
    return dict(part.split("=", 1) for part in text.split() if "=" in part)


def sections(text: str) -> list[Section]:
    """The generated sections of a markdown text, in order; an unclosed one raises ValueError."""
    out = []
    for m in START.finditer(text):
        end = text.find(END, m.end())
        if end < 0:
            raise ValueError(f"<!-- generated: {m['source']} --> has no {END}")
        source = m["source"] if m["source"].endswith(".csv") else m["source"] + ".csv"
        opts = _options(m["options"])
        columns = opts["columns"].split(",") if "columns" in opts else DEFAULT_COLUMNS.get(source)
        out.append(Section(source, columns, int(opts.get("digits", DIGITS)), m.end(), end))
    return out


def _read(folder: Path, source: str) -> pd.DataFrame:
    return pd.read_csv(Path(folder) / source)


def render(section: Section, folder: Path) -> str:
    """The section's table from its CSV, between blank lines."""
    frame = _read(folder, section.source)
    if section.columns is not None:
        frame = frame[[c for c in section.columns if c in frame.columns]]
    return "\n\n" + markdown.table(frame, digits=section.digits) + "\n\n"


def regenerate(readme: Path, folder: Path) -> list[str]:
    """Rewrite every generated section of `readme` from the CSVs in `folder`; returns the sources rewritten."""
    text = Path(readme).read_text()
    parts, at, done = [], 0, []
    for s in sections(text):
        parts += [text[at : s.body_start], render(s, folder)]
        at = s.body_end
        done.append(s.source)
    Path(readme).write_text("".join(parts) + text[at:])
    return done


def _parse(token: str) -> tuple[float, float]:
    """A number as printed -> (value, half a unit of its last digit)."""
    token = token.replace("−", "-")
    mantissa, _, exponent = token.lower().partition("e")
    decimals = len(mantissa.split(".", 1)[1]) if "." in mantissa else 0
    return float(token), 0.5 * 10.0 ** ((int(exponent) if exponent else 0) - decimals)


def csv_numbers(frame: pd.DataFrame) -> list[float]:
    """Every number a CSV holds: numeric cells at full precision, numbers inside text cells as written."""
    out: list[float] = []
    for col in frame.columns:
        values = frame[col]
        if pd.api.types.is_numeric_dtype(values):
            out += [float(v) for v in values.dropna()]
        else:
            out += [_parse(t)[0] for v in values.dropna() for t in NUMBER.findall(str(v))]
    return out


def check(readme: Path, folder: Path) -> list[str]:
    """One line per number in a generated section that its CSV does not hold at the rounding shown."""
    text = Path(readme).read_text()
    problems = []
    for s in sections(text):
        path = Path(folder) / s.source
        if not path.exists():
            problems.append(f"{s.source}: no such CSV in {folder}")
            continue
        held = csv_numbers(_read(folder, s.source))
        for token in NUMBER.findall(text[s.body_start : s.body_end]):
            value, half = _parse(token)
            if not any(abs(v - value) <= half * (1 + 1e-9) + 1e-12 for v in held):
                problems.append(f"{s.source}: {token} is not in the CSV (at the rounding shown)")
    return problems


def stale(readme: Path, folder: Path) -> list[str]:
    """The sources of the sections whose text is not what `regenerate` would write now."""
    text = Path(readme).read_text()
    return [s.source for s in sections(text) if text[s.body_start : s.body_end] != render(s, folder)]


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(prog="python -m analysis.report.readme", description=__doc__.split("\n\n")[0])
    p.add_argument("folder", type=Path, help="the results folder (its CSVs)")
    p.add_argument("readme", type=Path, nargs="?", help="the markdown file (default: FOLDER/README.md)")
    p.add_argument("--check", action="store_true", help="only check: exit 1 when a number or a section is off")
    args = p.parse_args(argv)
    readme = args.readme or args.folder / "README.md"
    if not args.check:
        print(f"{readme}: regenerated {', '.join(regenerate(readme, args.folder)) or 'no sections'}")
        return 0
    problems = check(readme, args.folder) + [
        f"{s}: section is stale (regenerate it)" for s in stale(readme, args.folder)
    ]
    for line in problems:
        print(line, file=sys.stderr)
    return 1 if problems else 0


if __name__ == "__main__":
    sys.exit(main())
