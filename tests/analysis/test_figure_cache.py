"""Figures are redrawn only when what they show changed (analysis.figures.cache), and the report
writes PNG only unless PDF is asked for."""

from __future__ import annotations

import dataclasses
import hashlib
import os

import matplotlib

matplotlib.use("Agg")
import matplotlib.pyplot as plt
import pandas as pd
import pytest

from analysis.figures import cache
from analysis.outputs import _STAGE, OutputFolder
from analysis.report import results
from analysis.report import write as report_write
from analysis.tables.dataset import load_dir


class Drawer:
    """A draw callable that counts its calls."""

    def __init__(self, frame: pd.DataFrame):
        self.frame, self.calls = frame, 0

    def __call__(self):
        self.calls += 1
        fig, ax = plt.subplots(figsize=(2, 2))
        ax.plot(self.frame["x"], self.frame["y"])
        return fig


def _frame(y3: float = 3.0) -> pd.DataFrame:
    return pd.DataFrame({"x": [0.0, 1.0, 2.0], "y": [1.0, 2.0, y3]})


def _save(result, frame, formats=("png",), stage=True):
    """One save of figure `f` into a new staging folder of `result` (or into `result` itself)."""
    out = result / f"{_STAGE}test-{os.urandom(4).hex()}" if stage else result
    drawer = Drawer(frame)
    cache.Figures(out, formats, dpi=40).save("f", drawer, frame)
    return out, drawer


def _stat(path):
    return path.read_bytes(), path.stat().st_mtime_ns


def test_unchanged_data_is_not_redrawn_and_changed_data_is(tmp_path):
    first, d1 = _save(tmp_path, _frame(), stage=False)
    assert d1.calls == 1
    before = _stat(first / "f.png")
    again, d2 = _save(tmp_path, _frame())
    assert d2.calls == 0
    assert _stat(again / "f.png") == before  # the very file: same bytes, same mtime
    changed, d3 = _save(tmp_path, _frame(y3=4.0))
    assert d3.calls == 1
    assert (changed / "f.png").read_bytes() != before[0]


def test_a_damaged_or_missing_file_is_redrawn(tmp_path):
    _save(tmp_path, _frame(), stage=False)
    good = (tmp_path / "f.png").read_bytes()
    (tmp_path / "f.png").write_bytes(good[: len(good) // 2])
    out, drawer = _save(tmp_path, _frame())
    assert drawer.calls == 1
    assert (out / "f.png").read_bytes() == good  # Agg output is deterministic: the same figure again
    (tmp_path / "f.png").unlink()
    _, drawer = _save(tmp_path, _frame())
    assert drawer.calls == 1


def test_a_new_format_draws_only_what_is_missing(tmp_path):
    _save(tmp_path, _frame(), stage=False)
    png = _stat(tmp_path / "f.png")
    out, drawer = _save(tmp_path, _frame(), formats=("png", "pdf"))
    assert drawer.calls == 1
    assert (out / "f.pdf").read_bytes().startswith(b"%PDF")
    assert _stat(out / "f.png") == png


def test_the_key_covers_the_plotting_code(tmp_path):
    code = tmp_path / "plot.py"
    code.write_text("A = 1\n")
    result = tmp_path / "result"

    def save(drawer):
        cache.Figures(result / f"{_STAGE}x-{os.urandom(4).hex()}", dpi=40, code=[code]).save("f", drawer, _frame())

    cache.Figures(result, dpi=40, code=[code]).save("f", Drawer(_frame()), _frame())
    same = Drawer(_frame())
    save(same)
    assert same.calls == 0
    code.write_text("A = 2\n")
    cache.code_digest.cache_clear()
    edited = Drawer(_frame())
    save(edited)
    assert edited.calls == 1


def test_digest_is_by_content():
    a, b = _frame(), _frame()
    assert cache.digest(a, {"k": (1, "x")}) == cache.digest(b, {"k": (1, "x")})
    assert cache.digest(a) != cache.digest(_frame(y3=3.5))
    assert cache.digest(a) != cache.digest(a.rename(columns={"y": "z"}))
    assert cache.digest(a) != cache.digest(a.astype({"y": "float32"}))


def test_the_stage_prefix_is_the_output_folders():
    assert cache._STAGE == _STAGE


@pytest.fixture(scope="module")
def computed(runs_dir):
    ds = load_dir(runs_dir, progress=False, jobs=1, cache=None)
    return ds, results.compute(ds)


def _report(folder, computed, **kw):
    ds, res = computed
    output = OutputFolder(folder, "analysis.report", main="report.md")
    with output as stage:
        report_write.write(ds, res, stage, **kw)
        output.commit()


# The figures of write.py and report/heldout.py (the settings and shapes sections still draw theirs each time).
CACHED = (
    "figure2",
    "figure3",
    "figure4",
    "preference_rate",
    "eval_predictions",
    "rank_correlation",
    "accuracy_curves",
    "loss_curves",
)


def _figures(folder):
    return {p.name: _stat(p) for p in sorted(folder.iterdir()) if p.stem in CACHED and p.suffix in (".png", ".pdf")}


@pytest.mark.slow
def test_a_second_report_of_the_same_runs_redraws_no_figure(computed, tmp_path):
    ds, res = computed
    _report(tmp_path, computed)
    first = _figures(tmp_path)
    assert sorted(first) == sorted(f"{name}.png" for name in CACHED)  # PNG only by default
    assert not list(tmp_path.glob("*.pdf"))
    _report(tmp_path, computed)
    assert _figures(tmp_path) == first
    keys = cache._read_keys(tmp_path)
    for name in first:  # the recorded hashes are the files' own
        assert keys[name]["sha256"] == hashlib.sha256((tmp_path / name).read_bytes()).hexdigest()


@pytest.mark.slow
def test_the_report_writes_pdf_on_request(computed, tmp_path):
    _report(tmp_path, computed, pdf=True)
    names = set(_figures(tmp_path))
    assert names == {f"{name}.{fmt}" for name in CACHED for fmt in ("png", "pdf")}


@pytest.mark.slow
def test_a_report_with_other_data_redraws_what_changed(computed, tmp_path):
    ds, res = computed
    _report(tmp_path, computed)
    first = _figures(tmp_path)
    other = res.figure3.assign(accuracy=res.figure3["accuracy"] * 0.5)
    _report(tmp_path, (ds, dataclasses.replace(res, figure3=other)))
    now = _figures(tmp_path)
    assert now["figure3.png"][0] != first["figure3.png"][0]
    assert {k: v for k, v in now.items() if k != "figure3.png"} == {
        k: v for k, v in first.items() if k != "figure3.png"
    }
