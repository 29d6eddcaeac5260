"""Issue 28, case 7: a bounded fuzz campaign. Hypothesis (derandomized, so CI is reproducible) sets one
field of one record of every type (/episode, /preference with grades, /ranking, /generation, /model,
the config metadata, a labels file's /label, a cached table) to another value, behind valid CRCs;
the analysis either reads the log and computes every metric without an exception, or names the log
(altered, damaged), never a traceback. A cached table edited is either the log's table or announced."""

from __future__ import annotations

import json
import shutil
import warnings

import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from alter import rewrite, set_fields
from helpers import compose_run
from hypothesis import HealthCheck, example, given, settings
from hypothesis import strategies as st

from analysis.report import human, shapes
from analysis.report.results import compute
from analysis.tables.cache import FOLDER, CacheWarning
from analysis.tables.dataset import load_dir
from analysis.tables.load import load_run
from pbrl.log import schema
from pbrl.log.reader import LogError
from pbrl.loop import run

CAMPAIGN = settings(
    max_examples=15,
    deadline=None,
    derandomize=True,
    suppress_health_check=[HealthCheck.function_scoped_fixture, HealthCheck.too_slow],
)
BASES = {"/preference": ["teacher=graded"], "/ranking": ["query.k=4"]}
ODD_INTS = st.sampled_from([0, 1, 3, 4, 7, 9, 99, 2**31, 10**12, 2**63 - 1])
ODD_FLOATS = st.sampled_from([0.0, -1.0, 1e300, -1e300, float("nan"), float("inf")])
ODD_TEXT = st.sampled_from(["", "bogus", "first", "tie", "skip", "ranked", "eval", "human", "\u00e9"])


def _value(kind: str):
    base = kind.removesuffix("[]")
    one = {"string": ODD_TEXT, "double": ODD_FLOATS, "bool": st.booleans()}.get(base, ODD_INTS)
    if base == "int64":
        one = st.one_of(ODD_INTS, st.just(-1))
    return st.lists(one, max_size=6) if kind.endswith("[]") else one


def _edits(topic: str):
    fields = [(n, k) for n, k in schema.TOPICS[topic][1] if topic != "/episode" or not k.endswith("[]")]
    return st.sampled_from(fields).flatmap(lambda f: st.tuples(st.just(f[0]), _value(f[1]), st.integers(0, 5)))


def _known(*changes):
    """The edits issue 28 found crashing or accepted silently, always tried first."""

    def add(f):
        for change in changes:
            f = example(change)(f)
        return f

    return add


KNOWN = {
    "/ranking": _known(("order", [9, 0, 1, 2], 1), ("predicted", [0.0], 0), ("episodes", [], 0), ("top", 7, 0)),
    "/preference": _known(("grade", 99, 0), ("episode_a", 10**12, 0), ("label", "bogus", 0)),
}


@pytest.fixture(scope="module")
def bases(tmp_path_factory):
    root = tmp_path_factory.mktemp("fuzz_bases")
    logs = {}
    for name, overrides in {"pair": [], "graded": ["teacher=graded"], "rank": ["query.k=4"]}.items():
        run(compose_run(["budget.episodes=64", "seed=0", *overrides]), root / name)
        logs[name] = root / name / "log.mcap"
    return logs


def _analysed_or_named(path) -> None:
    """The log either passes and every metric is computed, or it is named (one LogError line)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        try:
            load_run(path, cache=None)
        except LogError as err:
            assert str(err).startswith(str(path)) and "\n" not in str(err)
            return
        ds = load_dir(path.parent, progress=False, cache=None, jobs=1)
        assert ds.runs or ds.bad
        if ds.runs:
            res = compute(ds, 20, 50, 200, 1)
            shapes.compute(ds, res.generations, None)
            human.section(ds, path.parent)


@pytest.mark.parametrize("topic", sorted(schema.TOPICS))
def test_a_record_edited_is_analysed_or_named(bases, tmp_path_factory, topic):
    base = bases["rank" if topic == "/ranking" else "graded" if topic == "/preference" else "pair"]

    @CAMPAIGN
    @given(_edits(topic))
    @KNOWN.get(topic, lambda f: f)
    def case(change):
        name, value, nth = change
        dst = tmp_path_factory.mktemp("fuzz") / "log.mcap"
        try:
            rewrite(base, dst, message_edit=set_fields(topic, {name: value}, nth=nth))
        except (ValueError, TypeError, OverflowError):  # protobuf refuses the value: no such record can exist
            return
        _analysed_or_named(dst)

    case()


CONFIG_KEYS = ["query", "query.k", "query.top", "teacher", "teacher.grades", "schedule.patience", "seed", "task.name"]


@CAMPAIGN
@given(st.sampled_from(CONFIG_KEYS), st.one_of(ODD_INTS, ODD_TEXT, st.none(), st.just([]), st.just({})))
def test_config_metadata_edited_is_analysed_or_named(bases, tmp_path_factory, key, value):
    def edit(meta):
        cfg = json.loads(meta["config"])
        *head, last = key.split(".")
        node = cfg
        for part in head:
            node = node[part]
        node[last] = value
        return {**meta, "config": json.dumps(cfg)}

    dst = tmp_path_factory.mktemp("fuzz_cfg") / "log.mcap"
    rewrite(bases["pair"], dst, metadata_edit=edit)
    _analysed_or_named(dst)


@CAMPAIGN
@given(st.sampled_from(["episodes", "preferences", "generations", "models"]), st.integers(0, 3), ODD_FLOATS)
def test_a_cached_table_edited_is_the_logs_or_announced(bases, tmp_path_factory, table, column, value):
    folder = tmp_path_factory.mktemp("fuzz_cache")
    log = folder / "log.mcap"
    shutil.copy2(bases["pair"], log)
    truth = load_run(log, cache=None).tables
    load_run(log)
    file = folder / FOLDER / f"log.mcap.{table}.parquet"
    t = pq.read_table(file)
    numeric = [i for i, f in enumerate(t.schema) if pa.types.is_floating(f.type) or pa.types.is_integer(f.type)]
    i = numeric[column % len(numeric)]
    col = t.column(i).to_pylist()
    if not col:
        return
    col[0] = value if pa.types.is_floating(t.schema.field(i).type) else 12345
    t = t.set_column(i, t.schema.field(i), pa.array(col, type=t.schema.field(i).type))
    pq.write_table(t, file)
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            got = load_run(log).tables
        except LogError:
            return
    announced = any(issubclass(w.category, CacheWarning) for w in caught)
    assert announced or all(got[k].equals(truth[k]) for k in truth)
