"""The noise and loss draws: the documented streams, drawn only as far as needed.

Reference: the streams as the docstrings define them, written here by hand:
sample k of a GaussianNoise is row ``k % 4096`` of
``default_rng([seed, 1, k // 4096]).standard_normal((4096, p)) * std``; packet
k of a BernoulliLoss is lost when entry ``k % 4096`` of
``default_rng([seed, run, 1, k // 4096]).random(4096)`` is below p.
"""

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.network import BernoulliLoss, GilbertElliottLoss

CH = 4096


def reference_noise(std, seed, k):
    """The documented noise samples of indices `k`, drawn whole chunk by whole chunk."""
    std = np.asarray(std, dtype=float)
    k = np.asarray(k)
    out = np.empty(k.shape + (std.size,))
    for c in np.unique(k // CH):
        block = np.random.default_rng([seed, 1, int(c)]).standard_normal((CH, std.size)) * std
        sel = k // CH == c
        out[sel] = block[k[sel] % CH]
    return out


@pytest.mark.parametrize('p, seed', [(1, 0), (3, 11)])
def test_noise_equals_documented_stream_across_chunks(p, seed):
    std = np.linspace(1e-3, 2e-2, p)
    noise = nc.GaussianNoise(std, 0.01, seed=seed)
    # forward in time as a simulation goes, over three chunk boundaries
    k = np.arange(0, 3 * CH + 50, 7)
    got = np.array([noise(kk * 0.01 + 1e-4) for kk in k])
    np.testing.assert_array_equal(got, reference_noise(std, seed, k))
    # then backwards to an evicted chunk, and an array call spanning chunks
    back = np.array([5, CH - 1, CH, 2 * CH + 3, 1])
    np.testing.assert_array_equal(noise.samples(back), reference_noise(std, seed, back))


def test_noise_keeps_two_chunks_and_draws_only_what_is_reached():
    noise = nc.GaussianNoise([1e-3], 0.01, seed=3)
    for kk in range(150):                          # a 1.5 s run: 150 samples
        noise(kk * 0.01)
    rows = {c: b.shape[0] for c, b in noise._chunks.items()}
    assert list(rows) == [0]
    assert 150 <= rows[0] <= 2 * 150               # doubling: at most twice what is needed
    for kk in range(0, 5 * CH, 97):                # a long run moves through five chunks
        noise(kk * 0.01)
    assert len(noise._chunks) <= 2                  # memory does not grow with the horizon


def test_stacked_noise_columns_are_the_runs_streams():
    seeds = [4, 9, 2]
    stacked = nc.GaussianNoise.stack([nc.GaussianNoise([1e-3, 5e-3], 0.01, seed=s)
                                      for s in seeds])
    k = np.array([0, 17, CH - 1, CH, CH + 900])
    got = stacked.samples(k)                       # (len(k), p, R)
    for r, s in enumerate(seeds):
        np.testing.assert_array_equal(got[..., r], reference_noise([1e-3, 5e-3], s, k))


@pytest.mark.parametrize('count', [1, 100, CH, CH + 1, 2 * CH + 77])
def test_bernoulli_loss_equals_documented_stream(count):
    seed, run, p = 5, 3, 0.3
    ref = np.concatenate([np.random.default_rng([seed, run, 1, c]).random(CH)
                          for c in range(-(-count // CH))])[:count] < p
    np.testing.assert_array_equal(BernoulliLoss(p).lost(seed, run, count), ref)


def test_gilbert_elliott_prefix_of_a_longer_run():
    # the loss of the first packets does not depend on how many are drawn
    loss = GilbertElliottLoss(0.1, 0.3)
    long = loss.lost(2, 1, 3 * CH)
    for count in (10, CH, CH + 5):
        np.testing.assert_array_equal(loss.lost(2, 1, count), long[:count])
