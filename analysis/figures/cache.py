"""Figures drawn only when what they show changed.

A report is written into a staging folder and then moved over the previous one
(`analysis.outputs.OutputFolder`). Most reports redraw the same figures from the same data, and
drawing is most of a warm report's time, so each figure's file is keyed by a digest of the data it
plots, the code that plots it (the sources of `analysis.figures` and the caller's module, and the
matplotlib version), its format and dpi. The keys and each file's SHA-256 are kept beside the files
in `KEYS`. When the previous result has a file under the same key and its bytes still hash to what
was recorded, the file is linked into the new result instead of being drawn again.
"""

from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import shutil
from collections.abc import Callable, Iterable
from functools import cache
from pathlib import Path

import numpy as np
import pandas as pd

KEYS = ".figures.json"  # {file name: {"key": ..., "sha256": ...}}
_STAGE = ".partial-"  # analysis.outputs' staging folders: `<result>/.partial-<tool>-<pid>`
_FIGURES = Path(__file__).resolve().parent


def result_folder(out: Path) -> Path:
    """The folder whose previous files `out` may reuse: the result a staging folder will replace, else `out`."""
    out = Path(out)
    return out.parent if out.name.startswith(_STAGE) else out


def _feed(h, value) -> None:
    """Hash `value` into `h`, by content: frames by their values, index, columns and dtypes."""
    if isinstance(value, pd.DataFrame):
        h.update(repr((list(value.columns), [str(t) for t in value.dtypes], value.shape)).encode())
        h.update(pd.util.hash_pandas_object(value, index=True).to_numpy().tobytes())
    elif isinstance(value, pd.Series):
        _feed(h, value.to_frame())
    elif isinstance(value, np.ndarray):
        h.update(repr((value.dtype.str, value.shape)).encode())
        h.update(np.ascontiguousarray(value).tobytes())
    elif isinstance(value, dict):
        h.update(b"{")
        for k in sorted(value, key=repr):
            _feed(h, k)
            _feed(h, value[k])
        h.update(b"}")
    elif isinstance(value, list | tuple):
        h.update(f"{type(value).__name__}[{len(value)}]".encode())
        for v in value:
            _feed(h, v)
    elif dataclasses.is_dataclass(value) and not isinstance(value, type):
        _feed(h, (type(value).__qualname__, dataclasses.astuple(value)))
    else:
        h.update(repr(value).encode())
    h.update(b";")


def digest(*values) -> str:
    """SHA-256 of the values' content (frames, arrays, dicts, sequences, dataclasses, scalars)."""
    h = hashlib.sha256()
    for v in values:
        _feed(h, v)
    return h.hexdigest()


@cache
def code_digest(extra: tuple[str, ...] = ()) -> str:
    """SHA-256 of the plotting code: every module of analysis.figures, analysis.metrics.order (the legend
    order), the `extra` source files and matplotlib's version."""
    import matplotlib

    h = hashlib.sha256(matplotlib.__version__.encode())
    sources = sorted(_FIGURES.glob("*.py")) + [_FIGURES.parent / "metrics" / "order.py"]
    for path in [*sources, *map(Path, extra)]:
        h.update(path.name.encode())
        h.update(path.read_bytes())
    return h.hexdigest()


def _sha256(path: Path) -> str | None:
    try:
        return hashlib.sha256(path.read_bytes()).hexdigest()
    except OSError:
        return None


def _read_keys(folder: Path) -> dict:
    try:
        keys = json.loads((folder / KEYS).read_text())
    except (OSError, ValueError):
        return {}
    return keys if isinstance(keys, dict) else {}


def _place(src: Path, dst: Path) -> None:
    """`src` at `dst` too: a hard link (no bytes copied; the file keeps its mtime), a copy where links fail."""
    dst.unlink(missing_ok=True)
    try:
        os.link(src, dst)
    except OSError:
        shutil.copy2(src, dst)


class Figures:
    """Saves a report's figures into `out`, reusing the intact ones of `previous` (default:
    `result_folder(out)`) whose key is unchanged. `code`: source files of the caller's plotting code,
    added to the key."""

    def __init__(
        self,
        out: Path,
        formats: Iterable[str] = ("png",),
        dpi: int = 150,
        previous: Path | None = None,
        code: Iterable[str | Path] = (),
    ):
        self.out, self.formats, self.dpi = Path(out), tuple(formats), dpi
        self.previous = Path(previous) if previous is not None else result_folder(self.out)
        self._old = _read_keys(self.previous)
        self._new = _read_keys(self.out) if self.out != self.previous else {}
        self._code = code_digest(tuple(sorted(str(Path(c).resolve()) for c in code)))
        self.drawn: list[str] = []  # names drawn by this object (the others were reused)

    def key(self, name: str, fmt: str, data_digest: str) -> str:
        return digest(self._code, data_digest, name, fmt, self.dpi)

    def _reusable(self, file: str, key: str) -> Path | None:
        entry = self._old.get(file)
        path = self.previous / file
        if not isinstance(entry, dict) or entry.get("key") != key:
            return None
        return path if _sha256(path) == entry.get("sha256") else None  # intact: the bytes that were written

    def save(self, name: str, draw: Callable[[], object], *data, extra_formats: Iterable[str] = ()) -> list[Path]:
        """`name.<format>` for each format: reused where its key (`data`, the code, format, dpi) matches an
        intact previous file, else drawn (once, by `draw()` -> a matplotlib Figure) and saved. Returns the paths."""
        self.out.mkdir(parents=True, exist_ok=True)
        data_digest = digest(*data)
        formats = tuple(dict.fromkeys((*self.formats, *extra_formats)))
        keys = {fmt: self.key(name, fmt, data_digest) for fmt in formats}
        missing = []
        for fmt, key in keys.items():
            file = f"{name}.{fmt}"
            old = self._reusable(file, key)
            if old is None:
                missing.append(fmt)
            else:
                if old != self.out / file:
                    _place(old, self.out / file)
                self._new[file] = self._old[file]
        if missing:
            self._draw(name, draw, missing, keys)
        self._write_keys()
        return [self.out / f"{name}.{fmt}" for fmt in formats]

    def _draw(self, name: str, draw: Callable[[], object], formats: list[str], keys: dict[str, str]) -> None:
        import matplotlib.pyplot as plt

        fig = draw()
        try:
            for fmt in formats:
                path = self.out / f"{name}.{fmt}"
                path.unlink(missing_ok=True)  # a linked file is shared with the previous result: never write into it
                fig.savefig(path, dpi=self.dpi, bbox_inches="tight")  # legends sit below the axes
                self._new[path.name] = {"key": keys[fmt], "sha256": _sha256(path)}
        finally:
            plt.close(fig)
        self.drawn.append(name)

    def _write_keys(self) -> None:
        tmp = self.out / f"{KEYS}.tmp"
        tmp.write_text(json.dumps(self._new, indent=1, sort_keys=True) + "\n")
        os.replace(tmp, self.out / KEYS)
