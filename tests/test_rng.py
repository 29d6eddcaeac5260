import numpy as np

from pbrl import rng


def test_streams_are_reproducible_and_independent():
    a, b = rng.streams(7), rng.streams(7)
    assert all(np.array_equal(a[k].integers(0, 1 << 30, 5), b[k].integers(0, 1 << 30, 5)) for k in rng.STREAMS)
    c = rng.streams(7)
    firsts = {k: int(c[k].integers(0, 1 << 62)) for k in rng.STREAMS}
    assert len(set(firsts.values())) == len(rng.STREAMS)
    assert int(rng.stream(8, "mutation").integers(0, 1 << 62)) != firsts["mutation"]
