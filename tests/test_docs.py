"""The documentation: the generated reference pages are up to date, and they and the hand-written
pages cover what the code defines (every config key, log field, metadata key and open choice)."""

from __future__ import annotations

import dataclasses
import importlib.util
import typing
from pathlib import Path

import pytest
from helpers import compose_run

from pbrl.config import RunConfig
from pbrl.evolution.policy import PolicySpec
from pbrl.log.schema import END_METADATA, METADATA, TOPICS
from pbrl.loop import CHOICES, metadata
from pbrl.models.return_model import TrueReturn
from pbrl.tasks.registry import task_env

ROOT = Path(__file__).resolve().parents[1]


@pytest.fixture(scope="module")
def gen_docs():
    spec = importlib.util.spec_from_file_location("gen_docs", ROOT / "scripts" / "gen_docs.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


@pytest.fixture(scope="module")
def pages(gen_docs) -> dict[str, str]:
    return gen_docs.render()


def test_generated_pages_are_up_to_date(gen_docs, pages):
    for name, text in pages.items():
        path = gen_docs.PAGES[name]
        assert path.read_text() == text, f"{path.relative_to(ROOT)} is out of date: run python scripts/gen_docs.py"


def _keys(cls, prefix: str = "") -> list[str]:
    hints = typing.get_type_hints(cls)
    out = []
    for f in dataclasses.fields(cls):
        if dataclasses.is_dataclass(hints[f.name]):
            out += _keys(hints[f.name], f"{prefix}{f.name}.")
        else:
            out.append(f"{prefix}{f.name}")
    return out


def _as_typed(value) -> str:
    """A value as a Hydra override writes it (by hand: null, true, [16,16], inf, '' and quotes around spaces)."""
    if value is None or isinstance(value, bool):
        return {None: "null", True: "true", False: "false"}[value]
    if isinstance(value, list):
        return "[" + ",".join(map(str, value)) + "]"
    if value == float("inf"):
        return "inf"
    if value == "":
        return "''"
    return f"'{value}'" if isinstance(value, str) and " " in value else str(value)


def test_config_reference_has_every_key_with_its_default(pages):
    text = pages["config"]
    cfg = dataclasses.asdict(compose_run(["log.progress=true"]))  # what `python -m pipelines.train` runs
    keys = _keys(RunConfig)
    assert len(keys) > 60
    for key in keys:
        value = cfg
        for part in key.split("."):
            value = value[part]
        shown = _as_typed(value)
        row = next((line for line in text.splitlines() if line.startswith(f"| `{key}` |")), None)
        assert row is not None, f"{key} is not in the configuration reference"
        assert row.split(" | ")[1] == f"`{shown}`", (key, shown, row)
        assert row.split(" | ")[3].strip(" |"), f"{key} has no meaning"


def test_config_reference_allowed_values_are_what_validate_says(pages):
    # a few of the keys' allowed values and rules across keys, copied here by hand from pbrl/config/schema.py and rules.py
    rows = {line.split(" | ")[0][3:-1]: line for line in pages["config"].splitlines() if line.startswith("| `")}
    assert "a number in [0, 1)" in rows["model.dropout"]
    assert "normal_0.01, cited_code" in rows["model.init"]
    assert "zstd, lz4, none" in rows["log.compression"]
    assert "a number in (0, 3.40282e+38], or inf" in rows["teacher.beta"]  # float keys bounded to float32 (issue 28)
    # every bound validate enforces is on the page (the issue: population's 4096 was missing)
    assert "an integer in [1, 4096]" in rows["task.population"]
    assert "an integer in [1, 64]" in rows["model.ensemble"]
    assert "a list of 1 to 16 integers in [1, 4096]" in rows["task.hidden"]
    assert "an integer in [1024, 1073741824]" in rows["log.chunk_size"]
    assert "null (all) or an integer in [1, 1000000]" in rows["query.candidates"]
    # the rules across keys, numbered, linked from each key they constrain
    rules = {line.split(" | ")[1]: line for line in pages["config"].splitlines() if line.startswith('| <a id="rule-')}
    assert "at most task.population" in rules["`eval.n_best`"]
    n_best = rows["eval.n_best"].split(" | ")[4]
    assert rules["`eval.n_best`"].startswith(f'| <a id="rule-{n_best[1:].split("]")[0]}">')
    assert "model.ensemble >= 2 for query=disagreement or entropy" in rules["`query.name`, `model.ensemble`"]
    steps = next(line for key, line in rules.items() if key.startswith("`task.population`"))
    assert "at most 16777216 episode steps per generation" in steps  # 1 << 24, a derived limit


def test_config_groups_list_every_option_with_what_it_changes(pages):
    text = pages["config"]
    for group in ("task", "condition", "teacher", "query", "schedule", "experiment", "hydra/launcher"):
        for path in (ROOT / "conf" / group).glob("*.yaml"):
            assert f"| `{path.stem}`" in text, f"{group}={path.stem} is not in the configuration reference"
    row = next(line for line in text.splitlines() if line.startswith("| `pendulum_xy` |"))
    assert (
        "`task.history=8`" in row and "`task.hidden=[32,64]`" in row and "`task.sigma=0.1`" in row
    )  # conf/task/pendulum_xy.yaml


def test_log_reference_has_every_field_and_metadata_key(pages):
    text = pages["log"]
    for topic, (_, fields) in TOPICS.items():
        assert f"## `{topic}`" in text
        for number, (field, kind) in enumerate(fields, start=1):
            assert f"| {number} | `{field}` | `{kind}` |" in text, f"{topic}.{field}"
    for key in (*METADATA, *END_METADATA):
        assert f"| `{key}` |" in text


def test_every_metadata_key_a_run_writes_is_documented():
    cfg = compose_run(["condition=true_return"])
    meta = metadata(cfg, PolicySpec(1, 1, 4, (16, 16)), TrueReturn(), task_env(cfg.task))
    assert set(meta) == set(METADATA)
    cfg = compose_run([])
    from pbrl import rng as rngs
    from pbrl.models.factory import make

    te = task_env(cfg.task)
    model = make(cfg, te.obs_dim, te.act_dim, te.steps, rngs.streams(0))
    assert set(metadata(cfg, PolicySpec(1, 1, 4, (16, 16)), model, te)) == set(METADATA)


def test_every_open_choice_is_on_the_method_page():
    text = (ROOT / "docs" / "method.md").read_text()
    for key in CHOICES:
        assert f"| `{key}` |" in text, f"choice {key} is not in docs/method.md"


def test_every_page_of_the_site_is_in_the_nav_and_exists():
    import yaml

    class Loader(yaml.SafeLoader):  # mkdocs.yml names a Python function (!!python/name:) for mermaid fences
        pass

    Loader.add_multi_constructor("tag:yaml.org,2002:python/", lambda loader, suffix, node: suffix)
    nav = yaml.load((ROOT / "mkdocs.yml").read_text(), Loader=Loader)["nav"]

    def files(items):
        for item in items:  # "Title: page.md", a section {title: [...]}, or a bare "page.md"
            for value in item.values() if isinstance(item, dict) else [item]:
                yield from files(value) if isinstance(value, list) else [value]

    listed = set(files(nav))
    present = {str(p.relative_to(ROOT / "docs")) for p in (ROOT / "docs").rglob("*.md")}
    assert listed == present
