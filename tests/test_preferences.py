"""The preference buffer."""

import numpy as np

from pbrl.models.buffer import PreferenceBuffer


def test_buffer_grows_and_samples_what_was_added():
    buf = PreferenceBuffer(steps=3, channels=2, capacity=2)
    for k in range(5):
        xa = np.full((1, 3, 2), k, dtype=np.float32)
        buf.add(xa, -xa, np.array([1.0], dtype=np.float32))
    assert buf.size == 5
    pairs, targets = buf.sample(np.random.default_rng(0), 64)
    assert pairs.shape == (64, 2, 3, 2) and set(pairs[:, 0, 0, 0].tolist()) <= {0.0, 1.0, 2.0, 3.0, 4.0}
    assert (pairs[:, 1] == -pairs[:, 0]).all() and (targets == 1).all()


def test_member_minibatches_are_row_major_draws():
    buf = PreferenceBuffer(steps=1, channels=1)
    buf.add(
        np.arange(10, dtype=np.float32).reshape(10, 1, 1), np.zeros((10, 1, 1), np.float32), np.ones(10, np.float32)
    )
    one, _ = buf.sample(np.random.default_rng(3), 5)
    members, _ = buf.sample(np.random.default_rng(3), (2, 5))
    assert members.shape == (2, 5, 2, 1, 1)
    assert np.array_equal(members[0, :, 0, 0, 0].numpy(), one[:, 0, 0, 0].numpy())  # K = 1 draws what batch draws
    expected = np.random.default_rng(3).integers(0, 10, size=(2, 5))
    assert np.array_equal(members[:, :, 0, 0, 0].numpy(), expected.astype(np.float32))


def test_lengths_are_kept_sampled_with_the_pairs_and_checkpointed():
    buf = PreferenceBuffer(steps=4, channels=1, capacity=1)
    buf.add(np.zeros((1, 4, 1), np.float32), np.zeros((1, 4, 1), np.float32), np.ones(1, np.float32))  # full length
    assert not buf.variable
    x = np.arange(3, dtype=np.float32).reshape(3, 1, 1) * np.ones((1, 4, 1), np.float32)
    buf.add(x, x, np.ones(3, np.float32), np.array([1, 2, 3]), np.array([4, 4, 2]))
    assert buf.variable and buf.size == 4
    pairs, targets, lengths = buf.sample_with_lengths(np.random.default_rng(5), 32)
    same, _ = buf.sample(np.random.default_rng(5), 32)
    assert np.array_equal(pairs.numpy(), same.numpy())  # the same draws as sample
    for p, (la, lb) in zip(pairs[:, 0, 0, 0].tolist(), lengths.tolist()):
        # rows 0 and 1 both hold zeros
        assert (la, lb) in ({(4, 4), (1, 4)} if p == 0.0 else {(2, 4)} if p == 1.0 else {(3, 2)})
    copy = PreferenceBuffer(steps=4, channels=1)
    copy.load_state_dict(buf.state_dict())
    assert copy.variable and np.array_equal(
        copy.sample_with_lengths(np.random.default_rng(1), 8)[2].numpy(),
        buf.sample_with_lengths(np.random.default_rng(1), 8)[2].numpy(),
    )
