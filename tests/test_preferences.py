import numpy as np

from pbrl.preferences import PreferenceBuffer, ask, teacher_labels


def test_teacher_prefers_higher_true_return():
    assert teacher_labels(np.array([1.0, -2.0, 0.5]), np.array([0.0, 3.0, 0.5])) == ["first", "second", "tie"]


def test_perfect_model_costs_exactly_patience_queries():
    true = np.random.default_rng(0).standard_normal(32)
    q = ask(np.random.default_rng(1), predicted=true * 3, true_returns=true, patience=2, max_queries=16)
    assert len(q.a) == 2 and q.decision == "patience" and q.streak == 2
    assert np.all(q.correct == 1) and np.all(q.a != q.b)


def test_wrong_model_asks_until_the_cap():
    true = np.random.default_rng(0).standard_normal(32)
    q = ask(np.random.default_rng(1), predicted=-true, true_returns=true, patience=2, max_queries=9)
    assert len(q.a) == 9 and q.decision == "max_per_generation" and np.all(q.correct == 0)


def test_probabilities_are_bradley_terry_of_predictions():
    pred = np.array([0.0, 1.0, 2.0, 3.0])
    q = ask(np.random.default_rng(4), pred, pred, patience=3, max_queries=10)
    np.testing.assert_allclose(q.prob_first, 1 / (1 + np.exp(pred[q.b] - pred[q.a])))
    assert q.targets.tolist() == [1.0 if pred[a] > pred[b] else 0.0 for a, b in zip(q.a, q.b)]


def test_pairs_are_uniform_over_distinct_episodes():
    pred = np.zeros(4)
    true = np.arange(4.0)
    q = ask(np.random.default_rng(0), pred + 0.5 * np.arange(4), true, patience=10_000, max_queries=12_000)
    counts = np.zeros((4, 4))
    np.add.at(counts, (q.a, q.b), 1)
    assert np.all(np.diag(counts) == 0)
    off = counts[~np.eye(4, dtype=bool)]
    assert off.min() > 0.8 * off.mean()


def test_buffer_grows_and_samples_what_was_added():
    buf = PreferenceBuffer(steps=3, channels=2, capacity=2)
    for k in range(5):
        xa = np.full((1, 3, 2), k, dtype=np.float32)
        buf.add(xa, -xa, np.array([1.0], dtype=np.float32))
    assert buf.size == 5
    pairs, targets = buf.sample(np.random.default_rng(0), 64)
    assert pairs.shape == (64, 2, 3, 2) and set(pairs[:, 0, 0, 0].tolist()) <= {0.0, 1.0, 2.0, 3.0, 4.0}
    assert (pairs[:, 1] == -pairs[:, 0]).all() and (targets == 1).all()
