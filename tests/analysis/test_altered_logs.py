"""Altered logs are named and left out of every number: retyped fields, re-summed returns (with the
mcap library and with byte edits behind recomputed CRCs), zero CRCs and seeds outside int64. The
report, analysis.runs and analysis.export name them; the good runs' numbers are those of a folder
without them."""

from __future__ import annotations

import json
import shutil
import struct

import numpy as np
import pandas as pd
import pytest
from alter import patch_chunks, retype, rewrite, set_fields, zero_crc
from google.protobuf import descriptor_pb2
from helpers import compose_run, messages

from analysis.commands import export, runs
from analysis.report import command as report
from analysis.tables.check import RETURN_TOLERANCE
from analysis.tables.load import load_run
from pbrl.log.reader import LogError
from pbrl.loop import run

F = descriptor_pb2.FieldDescriptorProto
ALTERED = ("retyped", "resummed_mcap", "resummed_bytes", "zero_chunk_crc", "zero_summary_crc", "huge_seed")


def _eval_return(path) -> float:
    _, msgs = messages(path)
    return next(m["true_return"] for m in msgs["/episode"] if m["role"] == "eval")


def _huge_seed(meta: dict) -> dict:
    """The metadata a run with seed=2**64 wrote before pbrl.config.validate bounded seeds."""
    config = json.loads(meta["config"])
    config["seed"] = 2**64
    return {**meta, "seed": str(2**64), "config": json.dumps(config)}


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    """good/seed{0,1}: two plain runs; altered/<kind>: a copy of good/seed0 altered each way."""
    root = tmp_path_factory.mktemp("altered_folder")
    for seed in (0, 1):
        run(compose_run(["budget.episodes=96", f"seed={seed}", "log.compression=none"]), root / "good" / f"seed{seed}")
    src = root / "good" / "seed0" / "log.mcap"
    alt = {name: root / "altered" / name / "log.mcap" for name in ALTERED}
    for p in alt.values():
        p.parent.mkdir(parents=True)
    rewrite(src, alt["retyped"], schema_edit=retype("Episode", "true_return", F.TYPE_FLOAT))
    rewrite(
        src,
        alt["resummed_mcap"],
        message_edit=set_fields("/episode", {"true_return": 100.0}, where=lambda m: m.role == "eval"),
    )
    shutil.copy(src, alt["resummed_bytes"])
    value = _eval_return(src)
    assert (
        patch_chunks(alt["resummed_bytes"], b"\x69" + struct.pack("<d", value), b"\x69" + struct.pack("<d", 100.0)) == 1
    )
    for name, what in (("zero_chunk_crc", "chunk"), ("zero_summary_crc", "summary")):
        shutil.copy(src, alt[name])
        zero_crc(alt[name], what, index=1)
    rewrite(src, alt["huge_seed"], metadata_edit=_huge_seed)
    return root


def test_each_altered_log_is_refused_with_its_reason(folder):
    alt = folder / "altered"
    reasons = {}
    for name in ALTERED:
        with pytest.raises(LogError) as err:
            load_run(alt / name / "log.mcap")
        reasons[name] = str(err.value)
        assert str(alt / name / "log.mcap") in reasons[name]
    assert "/episode.true_return is float in the file, double in pbrl's schema" in reasons["retyped"]
    for name in ("resummed_mcap", "resummed_bytes"):
        assert (
            "stores true_return 100.0 but its rewards sum to" in reasons[name]
            and "1 episode(s) disagree" in reasons[name]
        )
    assert "altered log" in reasons["zero_chunk_crc"] and "CRC field is 0" in reasons["zero_chunk_crc"]
    assert "summary's CRC field is 0" in reasons["zero_summary_crc"]
    assert f"seed {2**64} is outside int64" in reasons["huge_seed"]


def test_a_return_within_rounding_is_not_an_alteration(folder, tmp_path):
    src = folder / "good" / "seed0" / "log.mcap"
    value = _eval_return(src)
    nudged = float(np.nextafter(value, 0.0))  # the last bit: what another summation order could give
    shutil.copy(src, tmp_path / "log.mcap")
    assert (
        patch_chunks(tmp_path / "log.mcap", b"\x69" + struct.pack("<d", value), b"\x69" + struct.pack("<d", nudged))
        == 1
    )
    assert load_run(tmp_path / "log.mcap").status == "complete"
    assert abs(nudged - value) < RETURN_TOLERANCE * abs(value)


@pytest.mark.slow
def test_report_lists_them_and_its_numbers_are_the_good_runs_alone(folder, tmp_path):
    assert report.main([str(folder), "-o", str(tmp_path / "all"), "--no-progress", "--formats", "png"]) == 0
    assert report.main([str(folder / "good"), "-o", str(tmp_path / "good"), "--no-progress", "--formats", "png"]) == 0
    text = (tmp_path / "all" / "report.md").read_text()
    for name in ALTERED:
        assert f"bad (left out): `altered/{name}/log.mcap`" in text
    bad = pd.read_csv(tmp_path / "all" / "bad_logs.csv")
    assert sorted(bad["path"]) == sorted(f"altered/{n}/log.mcap" for n in ALTERED)
    for name in ("achieved.csv", "figure2.csv", "figure3.csv", "figure4.csv", "generations.csv"):
        a, g = pd.read_csv(tmp_path / "all" / name), pd.read_csv(tmp_path / "good" / name)
        if "run" in a:
            g["run"] = "good/" + g["run"]
        pd.testing.assert_frame_equal(a, g)


def test_analysis_runs_shows_them_damaged_with_the_reason(folder):
    table = runs.list_runs(folder).set_index("path")
    assert (table.loc[[f"good/seed{s}/log.mcap" for s in (0, 1)], "status"] == "complete").all()
    for name in ("retyped", "zero_chunk_crc", "zero_summary_crc", "huge_seed"):  # from the summary alone
        row = table.loc[f"altered/{name}/log.mcap"]
        assert row["status"] == "damaged" and row["reason"], name
    assert "/episode.true_return is float" in table.loc["altered/retyped/log.mcap", "reason"]
    assert "outside int64" in table.loc["altered/huge_seed/log.mcap", "reason"]
    verified = runs.list_runs(folder, verify=True).set_index("path")  # the totals need every episode read
    for name in ALTERED:
        assert verified.loc[f"altered/{name}/log.mcap", "status"] == "damaged", name
    assert "stores true_return 100.0" in verified.loc["altered/resummed_bytes/log.mcap", "reason"]
    assert (verified.loc[[f"good/seed{s}/log.mcap" for s in (0, 1)], "status"] == "complete").all()


def test_export_skips_them(folder, tmp_path, capsys):
    files = export.export(folder, tmp_path / "out", "parquet", progress=False)
    err = capsys.readouterr().err
    assert sum(line.startswith("skipped: ") for line in err.splitlines()) == len(ALTERED)
    assert set(pd.read_parquet(files["generations"])["run"]) == {"good/seed0", "good/seed1"}
