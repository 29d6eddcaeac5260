import numpy as np

from pbrl.evolution import ga


def test_select_keeps_best_16_of_32():
    rng = np.random.default_rng(0)
    signals = rng.permutation(32).astype(float)
    keep = ga.select(signals, 16)
    assert sorted(signals[keep].tolist()) == list(range(16, 32))
    assert signals[keep].tolist() == sorted(signals[keep].tolist(), reverse=True)  # best first


def test_select_can_keep_parents_and_children_alike():
    # Elitism of appendix A.1: candidates are children then parents; the best of all are kept.
    signals = np.array([5.0, 1.0, 7.0, 3.0])  # children 0, 1; parents 2, 3
    assert ga.select(signals, 2).tolist() == [2, 0]


def test_select_ties_break_by_index():
    assert ga.select(np.array([1.0, 2.0, 2.0, 0.0]), 2).tolist() == [1, 2]


def test_reproduce_copies_a_parent_and_adds_sigma_noise():
    parents = np.arange(4 * 3, dtype=np.float32).reshape(4, 3) * 100
    children, idx = ga.reproduce(parents, 5000, 0.5, np.random.default_rng(0))
    assert children.shape == (5000, 3) and children.dtype == np.float32
    noise = children - parents[idx]
    assert abs(noise.std() - 0.5) < 0.02 and abs(noise.mean()) < 0.02
    assert set(np.unique(idx)) == {0, 1, 2, 3}
    assert abs(np.bincount(idx).min() - 1250) < 150  # uniform parent choice


def test_reproduce_is_a_pure_function_of_its_generator():
    parents = np.ones((16, 7), dtype=np.float32)
    a = ga.reproduce(parents, 16, 0.1, np.random.default_rng(3))
    b = ga.reproduce(parents, 16, 0.1, np.random.default_rng(3))
    assert np.array_equal(a[0], b[0]) and np.array_equal(a[1], b[1])
