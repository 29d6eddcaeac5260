"""The `--generations` syntax of `analysis.replay`: which generations' episodes to draw.

A spec is a comma-separated list of items, each one of
    N         generation N (negative: counted from the end, -1 = the last)
    a:b:c     a Python slice over the run's generations (`::50` every 50th, `-10:` the last ten)
    first, last, all
    auto      about `default_count` generations evenly spaced, first and last included (the default)
Items are unioned and sorted; a generation the run does not have is an error naming the range.
"""

from __future__ import annotations

import numpy as np

DEFAULT_COUNT = 20


def evenly_spaced(generations: list[int], count: int = DEFAULT_COUNT) -> list[int]:
    """About `count` of `generations` (sorted) evenly spaced by position, first and last included."""
    if len(generations) <= count:
        return list(generations)
    picks = np.unique(np.round(np.linspace(0, len(generations) - 1, count)).astype(int))
    return [generations[i] for i in picks]


def select(spec: str | None, generations: list[int], default_count: int = DEFAULT_COUNT) -> list[int]:
    """The generations of `generations` (the run's, sorted ascending) that `spec` names, sorted."""
    gens = sorted(generations)
    if not gens:
        return []
    if spec is None or not spec.strip():
        spec = "auto"
    chosen: set[int] = set()
    for item in (s.strip() for s in spec.split(",")):
        if not item:
            continue
        if item == "auto":
            chosen.update(evenly_spaced(gens, default_count))
        elif item == "all":
            chosen.update(gens)
        elif item == "first":
            chosen.add(gens[0])
        elif item == "last":
            chosen.add(gens[-1])
        elif ":" in item:
            parts = item.split(":")
            if len(parts) > 3:
                raise ValueError(f"--generations: bad slice {item!r}; use start:stop:step")
            try:
                bounds = [int(p) if p.strip() else None for p in parts]
            except ValueError:
                raise ValueError(f"--generations: bad slice {item!r}; use integers, e.g. ::50 or 10:100:10") from None
            if len(bounds) == 3 and bounds[2] == 0:
                raise ValueError(f"--generations: slice step cannot be 0 in {item!r}")
            chosen.update(gens[slice(*bounds)])
        else:
            try:
                n = int(item)
            except ValueError:
                raise ValueError(
                    f"--generations: {item!r} is not a generation, a slice, first, last, all or auto"
                ) from None
            g = gens[n] if n < 0 and -n <= len(gens) else n
            if g not in set(gens):
                raise ValueError(f"--generations: generation {n} not in this run (it has {gens[0]}..{gens[-1]})")
            chosen.add(g)
    return sorted(chosen)
