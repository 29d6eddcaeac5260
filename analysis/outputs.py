"""Outputs that are complete or absent: what a killed report, export or replay leaves never passes
for a finished result.

    OutputFolder   a folder of files (the report, the export, the replays of several runs): the
                   files are written into a hidden staging folder inside it (`.partial-<tool>-<pid>`);
                   at the end the previous result's marker and files go, the new files are renamed
                   into place (the main file, e.g. report.md, last), and the marker `complete.json`,
                   which lists them, is written last of all. Files in the folder that the tool did
                   not write (a README beside a committed report) are left alone. The renames are
                   journalled first (`.committing.json`: the tool, its pid and the names), so that a
                   kill between the first rename and the marker leaves a state that says what it is.
                   The next run of the tool in that folder removes the half-moved files.
    partial_file   one file (`replay -o x.rrd`): written as `.x.rrd.partial-<pid>` and renamed.

A kill at any moment thus leaves the previous result, or the new result, or no marker and no main
file, with only hidden files (a staging folder) or, for the milliseconds of a commit, some of the
new result's files beside a journal; the next run of the tool removes both. Only a folder with a
marker holds a result.
"""

from __future__ import annotations

import errno
import json
import os
import shutil
from collections.abc import Iterator
from contextlib import contextmanager
from pathlib import Path

MARKER = "complete.json"
JOURNAL = ".committing.json"
_STAGE = ".partial-"


def marked_files(folder: Path) -> list[str] | None:
    """The files a complete result in `folder` consists of (its marker's list); None without a marker."""
    try:
        return list(json.loads((Path(folder) / MARKER).read_text())["files"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _tool(folder: Path) -> str | None:
    """The tool whose complete result `folder` holds (its marker's `tool`); None without a marker."""
    try:
        return str(json.loads((Path(folder) / MARKER).read_text())["tool"])
    except (OSError, ValueError, KeyError, TypeError):
        return None


def _stale(path: Path) -> bool:
    """A staging name (`...-<pid>`) whose process is gone (or is this one, from an earlier call)."""
    return _gone(path.name.rsplit("-", 1)[-1])


def _gone(pid: object) -> bool:
    """No live process other than this one has this pid (a non-number counts as gone)."""
    if not str(pid).isdigit() or int(pid) == os.getpid():
        return True
    try:
        os.kill(int(pid), 0)
    except ProcessLookupError:
        return True
    except PermissionError:
        return False
    return False


class OutputFolder:
    """`with OutputFolder(out, "analysis.report", main="report.md") as stage:` write into `stage`, then
    `commit()` (nothing is moved without it: an exception leaves the previous result as it was)."""

    def __init__(self, out: Path, tool: str, main: str | None = None):
        self.out, self.tool, self.main = Path(out), tool, main
        self.stage: Path | None = None

    def __enter__(self) -> Path:
        self.out.mkdir(parents=True, exist_ok=True)
        other = _tool(self.out)
        if other not in (None, self.tool):  # its files are not this tool's to replace
            raise FileExistsError(
                errno.EEXIST, f"holds the output of {other} (its {MARKER}); choose another folder", str(self.out)
            )
        self._roll_back()
        for old in self.out.glob(f"{_STAGE}*"):  # a killed run's staging folder
            if old.is_dir() and _stale(old):
                shutil.rmtree(old, ignore_errors=True)
        self.stage = self.out / f"{_STAGE}{self.tool.rsplit('.', 1)[-1]}-{os.getpid()}"
        self.stage.mkdir()
        return self.stage

    def commit(self) -> list[Path]:
        """Move the staged files into place (see the module docstring); returns their paths."""
        names = sorted(p.name for p in self.stage.iterdir())
        if self.main is not None and self.main in names:
            names.remove(self.main)
            names.append(self.main)  # renamed last: a main file in place means all of its files are
        journal = self.stage / JOURNAL
        journal.write_text(json.dumps({"tool": self.tool, "pid": os.getpid(), "files": names}) + "\n")
        os.replace(journal, self.out / JOURNAL)
        old = marked_files(self.out) or []
        (self.out / MARKER).unlink(missing_ok=True)
        for name in dict.fromkeys([*([self.main] if self.main else []), *old]):
            if "/" not in name and name != MARKER:
                (self.out / name).unlink(missing_ok=True)
        for name in names:
            os.replace(self.stage / name, self.out / name)
        tmp = self.stage / MARKER
        tmp.write_text(json.dumps({"tool": self.tool, "files": names}, indent=1) + "\n")
        os.replace(tmp, self.out / MARKER)
        (self.out / JOURNAL).unlink()
        self.stage.rmdir()
        self.stage = None
        return [self.out / n for n in names]

    def _roll_back(self) -> None:
        """Remove the files of a commit that a kill interrupted (its journal's, where no marker lists them)."""
        try:
            journal = json.loads((self.out / JOURNAL).read_text())
            names, tool, pid = list(journal["files"]), journal["tool"], journal["pid"]
        except FileNotFoundError:
            return
        except (OSError, ValueError, KeyError, TypeError):  # a journal cut short: written before any rename
            (self.out / JOURNAL).unlink(missing_ok=True)
            return
        if tool != self.tool or not _gone(pid):  # another tool's, or a commit under way now
            return
        if marked_files(self.out) is None:
            for name in names:
                if isinstance(name, str) and "/" not in name and name not in (MARKER, JOURNAL):
                    (self.out / name).unlink(missing_ok=True)
        (self.out / JOURNAL).unlink(missing_ok=True)

    def __exit__(self, kind, err, tb) -> None:
        if self.stage is not None:
            shutil.rmtree(self.stage, ignore_errors=True)
        if isinstance(err, OSError) and err.filename is None:  # a write on an open file names no path: the output's
            err.filename = str(self.out)


@contextmanager
def partial_file(path: Path) -> Iterator[Path]:
    """Yield a temporary name beside `path`; rename it to `path` when the block ends without an error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    for old in path.parent.glob(f".{path.name}{_STAGE}*"):  # a killed run's
        if _stale(old):
            old.unlink(missing_ok=True)
    tmp = path.with_name(f".{path.name}{_STAGE}{os.getpid()}")
    try:
        yield tmp
        os.replace(tmp, path)
    except OSError as err:
        if err.filename is None:  # a write on an open file names no path: the output's
            err.filename = str(path)
        raise
    finally:
        tmp.unlink(missing_ok=True)
