"""Hydra's composition errors as one line naming the nearest valid key or option (issue 28): a key the
schema does not have (`budget.episode=100`), a group option with no file (`task=copy_memroy`), a value
of the wrong type (`train.lr=abc`). Hydra's own messages are 7 to 17 lines, exit 1, and advise `+KEY`,
which the schema refuses too. `line(err)` is None for any other error."""

from __future__ import annotations

import difflib
import re
import sys

from hydra.errors import MissingConfigException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigAttributeError, ConfigKeyError, OmegaConfBaseException, ValidationError

from pbrl.config import describe, run_keys

SCHEMA = "not in the schema (pbrl.config.RunConfig)"


def nearest(word: str, options) -> str | None:
    """The option most like `word` (difflib's ratio at least 0.6), or None."""
    found = difflib.get_close_matches(word, list(options), n=1, cutoff=0.6)
    return found[0] if found else None


def unknown_key(name: str, options) -> str:
    """`unknown key NAME; did you mean KEY?`, or what NAME is not in when nothing is near."""
    near = nearest(name, options)
    where = "not in Hydra's config" if name.startswith("hydra.") else SCHEMA
    return f"invalid config: unknown key {name}; " + (f"did you mean {near}?" if near else where)


def schema_keys() -> list[str]:
    """Every dotted key of the run configuration, its sections included (`budget`, `task.return_model`)."""
    names = {k.name for k in run_keys()}
    return sorted(names | {n.rsplit(".", i)[0] for n in names for i in range(1, n.count(".") + 1)})


def line(err: BaseException) -> str | None:
    """One line (without `error: `) for a composition error Hydra would print at length, else None."""
    if isinstance(err, MissingConfigException) and err.options and err.missing_cfg_file:
        return _missing_option(err.missing_cfg_file, err.options)
    cause = _omegaconf_cause(err)
    if isinstance(cause, (ConfigKeyError, ConfigAttributeError)):
        return _bad_key(err, cause)
    if isinstance(cause, ValidationError) and cause.full_key:
        return _bad_value(cause)
    return None


def _missing_option(missing: str, options: list[str]) -> str:
    group, _, name = missing.rpartition("/")
    prefix = _prefix(group)
    near = nearest(name, options)
    hint = f"did you mean {prefix}{group}={near}?" if near else f"options: {', '.join(options)}"
    return f"invalid config: {prefix}{group}={name}: no such option in conf/{group}/; {hint}"


def _prefix(group: str) -> str:
    """The `+` (or `++`, `~`) the command line wrote before `group=` (`+experiment=...`), else ""."""
    for arg in sys.argv[1:]:
        bare = arg.lstrip("+~")
        if bare.startswith(f"{group}="):
            return arg[: len(arg) - len(bare)]
    return ""


def _omegaconf_cause(err: BaseException | None, depth: int = 6) -> OmegaConfBaseException | None:
    while err is not None and depth > 0:
        if isinstance(err, OmegaConfBaseException):
            return err
        err, depth = err.__cause__ or err.__context__, depth - 1
    return None


def _bad_key(err: BaseException, cause: OmegaConfBaseException) -> str:
    found = re.search(r"Could not override '([^']+)'", str(err))
    name = found.group(1) if found else (cause.full_key or "?")
    if not name.startswith("hydra."):
        return unknown_key(name, schema_keys())
    parent, prefix = cause.parent_node, name.rpartition(".")[0]
    siblings = [f"{prefix}.{k}" for k in parent.keys()] if OmegaConf.is_dict(parent) else []
    return unknown_key(name, siblings)


def _bad_value(cause: ValidationError) -> str:
    key = next((k for k in run_keys() if k.name == cause.full_key), None)
    allowed = describe(key.spec, key.hint) if key is not None else str(cause.msg).splitlines()[0]
    return f"invalid config: {cause.full_key}={cause.value!r}; allowed: {allowed}"
