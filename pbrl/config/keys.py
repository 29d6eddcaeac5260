"""How a configuration key is declared: `key(default, doc=..., ...)` is a dataclass field whose metadata
holds the key's meaning and its allowed values. `validate` checks every value against it and
scripts/gen_docs.py writes the configuration reference from it; nothing else restates them.

    population: int = key(16, doc="parents kept each generation", min=1, max=4096)

Allowed values, all optional: `choices` (a tuple of strings); `min`/`max` (inclusive) or `gt`/`lt`
(exclusive) bounds on a number, or on each item of a list; `length=(lo, hi)` items of a list
(hi None: no limit), `distinct`/`increasing` items; `null` (what null means: the key may be null);
`inf` (what +inf means: the float key may be inf; every other float must be finite); `path` (the
value becomes part of a file path); `test` with `allowed`: a predicate on the value and what it
allows, for a format no bound describes. `note` is appended to the generated description.
"""

from __future__ import annotations

import dataclasses
import math
import typing
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from typing import Any

MISSING = dataclasses.MISSING


class ConfigError(ValueError):
    """A config value is invalid; the message names the key, the value and what is allowed."""


def check(ok: bool, key: str, value, allowed: str) -> None:
    """ConfigError `invalid config: KEY=VALUE; allowed: ALLOWED` unless ok."""
    if not ok:
        raise ConfigError(f"invalid config: {key}={value!r}; allowed: {allowed}")


@dataclass(frozen=True)
class Spec:
    """A key's meaning and allowed values (the metadata of its field; see the module's docstring)."""

    doc: str
    choices: tuple[str, ...] | None = None
    min: float | None = None
    max: float | None = None
    gt: float | None = None
    lt: float | None = None
    length: tuple[int, int | None] | None = None
    distinct: bool = False
    increasing: bool = False
    null: str | None = None
    inf: str | None = None
    path: bool = False
    test: Callable[[Any], bool] | None = None
    allowed: str | None = None
    note: str | None = None

    @property
    def bounded(self) -> bool:
        """The key has an upper bound (on its value, or on each item)."""
        return self.max is not None or self.lt is not None


def key(default: Any = MISSING, *, factory: Callable[[], Any] | None = None, **spec) -> Any:
    """A dataclass field with its Spec as metadata (`factory` for a mutable default)."""
    meta = {"spec": Spec(**spec)}
    if factory is not None:
        return field(default_factory=factory, metadata=meta)
    return field(default=default, metadata=meta)


def section(factory: Callable[[], Any], doc: str) -> Any:
    """A field holding a nested section (a dataclass), with what it is."""
    return field(default_factory=factory, metadata={"doc": doc})


@dataclass(frozen=True)
class Key:
    """One leaf key of a config class: its dotted name, type hint and Spec."""

    name: str
    hint: Any
    spec: Spec
    default: Any


def keys(cls: type, prefix: str = "") -> Iterator[Key]:
    """Every leaf key of a config dataclass, in schema order (nested sections expanded)."""
    hints = typing.get_type_hints(cls)
    instance = cls()
    for f in dataclasses.fields(cls):
        hint = hints[f.name]
        if dataclasses.is_dataclass(hint):
            yield from keys(hint, f"{prefix}{f.name}.")
            continue
        if "spec" not in f.metadata:
            raise TypeError(f"{cls.__name__}.{f.name}: declare it with pbrl.config.keys.key(...)")
        yield Key(prefix + f.name, hint, f.metadata["spec"], getattr(instance, f.name))


def spec(cls: type, name: str) -> Spec:
    """The Spec of field `name` of config class `cls`."""
    return next(f for f in dataclasses.fields(cls) if f.name == name).metadata["spec"]


def section_doc(cls: type, name: str) -> str:
    """What the nested section field `name` of `cls` is."""
    return next(f for f in dataclasses.fields(cls) if f.name == name).metadata.get("doc", "")


def _base(hint) -> tuple[type, bool]:
    """(the scalar type, whether it is a list) of a hint such as `list[int] | None`."""
    if typing.get_origin(hint) is not list:
        args = [a for a in typing.get_args(hint) if a is not type(None)]
        hint = args[0] if args else hint
    if typing.get_origin(hint) is list:
        return typing.get_args(hint)[0], True
    return hint, False


def _number(x) -> str:
    return f"{x:g}" if isinstance(x, float) else str(x)


def _range(spec: Spec, kind: str) -> str | None:
    lo = (spec.min, "[", ">=") if spec.min is not None else (spec.gt, "(", ">") if spec.gt is not None else None
    hi = (spec.max, "]", "<=") if spec.max is not None else (spec.lt, ")", "<") if spec.lt is not None else None
    if lo and hi:
        return f"{kind} in {lo[1]}{_number(lo[0])}, {_number(hi[0])}{hi[1]}"
    if lo or hi:
        bound = lo or hi
        return f"{kind} {bound[2]} {_number(bound[0])}"
    return None


def describe(spec: Spec, hint) -> str:
    """What the key allows, in words (the configuration reference's *allowed*, the error's `allowed:`)."""
    base, is_list = _base(hint)
    kinds = {int: ("an integer", "integers"), float: ("a number", "numbers"), str: ("a string", "strings")}
    one, many = kinds.get(base, ("a value", "values"))
    if base is bool:
        text = "true, false"
    elif spec.allowed is not None:
        text = spec.allowed
    elif spec.choices is not None:
        text = ", ".join(spec.choices)
    elif spec.path:
        text = "a non-empty name without a path separator (/ or \\) or '..'"
    elif is_list:
        order = " strictly increasing" if spec.increasing else " distinct" if spec.distinct else ""
        item = _range(spec, "")
        items = f"{many}{item}" if item else many
        lo, hi = spec.length or (0, None)
        count = f"{max(lo, 1)} to {hi}" if hi is not None else f"{max(lo, 1)} or more"
        text = ("[] or " if lo == 0 else "") + f"a list of {count}{order} {items}"
    else:
        text = _range(spec, one) or ("a finite number" if base is float else one)
    if spec.note:
        text += f" {spec.note}"
    if spec.inf is not None:
        text += f", or inf ({spec.inf})"
    if spec.null is not None:
        text = f"null ({spec.null}) or {text}"
    return text


def _finite(name: str, value, spec: Spec, is_list: bool) -> None:
    for i, v in enumerate(value if is_list else [value]):
        if isinstance(v, float) and not math.isfinite(v) and not (v == math.inf and spec.inf is not None):
            where = f"{name}[{i}]" if is_list else name
            check(False, where, v, "a finite number" + (", or inf" if spec.inf is not None else ""))


def _in_range(v, spec: Spec, base: type) -> bool:
    if base in (int, float) and (isinstance(v, bool) or not isinstance(v, (int, float) if base is float else int)):
        return False
    if v == math.inf and spec.inf is not None:  # inf means what spec.inf says, above any finite bound
        return True
    return not (
        (spec.min is not None and v < spec.min)
        or (spec.max is not None and v > spec.max)
        or (spec.gt is not None and v <= spec.gt)
        or (spec.lt is not None and v >= spec.lt)
    )


def check_path_part(name: str, value, hint: str = "") -> str:
    """`value` unchanged if it is safe as one component of a path, else ConfigError naming the key."""
    text = str(value)
    ok = text not in ("", ".") and not any(c in text for c in ("/", "\\", "\0")) and ".." not in text
    allowed = "a non-empty name without a path separator (/ or \\) or '..' (it becomes part of the run's folder)"
    check(ok, name, value, allowed + hint)
    return text


def check_key(k: Key, value) -> None:
    """ConfigError naming the key unless `value` is what its Spec allows."""
    spec = k.spec
    base, is_list = _base(k.hint)
    if value is None:
        check(spec.null is not None, k.name, value, describe(spec, k.hint))
        return
    _finite(k.name, value, spec, is_list)
    if spec.path:
        check_path_part(k.name, value)
    items = list(value) if is_list else [value]
    ok = all(_in_range(v, spec, base) for v in items) if base in (int, float) else True
    if spec.choices is not None:
        ok = ok and value in spec.choices
    if is_list:
        lo, hi = spec.length or (0, None)
        ok = ok and lo <= len(items) and (hi is None or len(items) <= hi)
        ok = ok and (not spec.distinct or len(set(items)) == len(items))
        ok = ok and (not spec.increasing or all(a < b for a, b in zip(items, items[1:])))
    if spec.test is not None:
        ok = ok and spec.test(value)
    check(ok, k.name, value, describe(spec, k.hint))
