"""The metrics at the edges of their windows: samples exactly on a boundary, exact ties.

References: the definitions in the docstrings, evaluated here by hand on
small signals with integer-valued samples (exact in floating point):

* ``tracking_rms``: RMS over ``t0 <= t <= t1`` (both ends included);
* ``final_abs_error``: mean over ``t >= t[-1] - window`` (the first sample
  of the window included);
* ``change_sizes``: the largest ``|f - f(before tc)|`` over ``tc <= t <
  next change`` (the next change's own sample excluded), the base being the
  last sample strictly before ``tc``;
* ``tracks``: a run exactly at its tolerance tracks.

Several outputs and channels, random integer signals.
"""

import numpy as np
import pytest

from ncsftc_control.loop.metrics import change_sizes, final_abs_error, tracking_rms, tracks


@pytest.mark.parametrize('p', [1, 3])
def test_tracking_rms_includes_both_ends(p):
    rng = np.random.default_rng(p)
    t = np.arange(11, dtype=float)                 # 0, 1, ..., 10 s
    y = rng.integers(-5, 6, (p, t.size)).astype(float)
    yd = rng.integers(-5, 6, (p, t.size)).astype(float)
    y[:, 3] = yd[:, 3] + 7.0                        # a large error exactly at t0
    y[:, 7] = yd[:, 7] - 9.0                        # and exactly at t1
    e = y - yd
    ref = [np.sqrt(np.mean(e[i, 3:8] ** 2)) for i in range(p)]
    np.testing.assert_allclose(tracking_rms(t, y, yd, 3.0, 7.0), ref, rtol=1e-15)


@pytest.mark.parametrize('l', [1, 2])
def test_final_abs_error_window_includes_its_first_sample(l):
    rng = np.random.default_rng(10 + l)
    t = np.arange(21, dtype=float)
    f = rng.integers(-3, 4, (l, t.size)).astype(float)
    fhat = f + rng.integers(-2, 3, (l, t.size))
    fhat[:, 15] = f[:, 15] + 11.0                   # the window's first sample (20 - 5)
    ref = [np.mean(np.abs(fhat[i, 15:] - f[i, 15:])) for i in range(l)]
    np.testing.assert_allclose(final_abs_error(t, f, fhat, window=5.0), ref, rtol=1e-15)


def test_change_sizes_segment_ends_before_the_next_change():
    t = np.arange(12, dtype=float)
    # base 1 before t = 3; 4 on [3, 6); a spike of 100 exactly at the next change t = 6
    f = np.array([1, 1, 1, 4, 4, 4, 100, 2, 2, 2, 2, 2], dtype=float)
    # the first change: max |f - f(2)| over t = 3..5 is 3 (the spike belongs to
    # the second change, whose base is f(5) = 4: max |f - 4| over 6..11 = 96)
    np.testing.assert_array_equal(change_sizes(t, f, [3.0, 6.0]), [3.0, 96.0])


def test_tracks_exactly_at_the_tolerance():
    assert tracks([0.1, 0.25], [0.1, 0.25]) is True
    assert tracks([0.1, np.nextafter(0.25, 1.0)], [0.1, 0.25]) is False
    assert tracks([0.1, None], [0.1, 0.25]) is False
    assert tracks([0.1, 0.25], [0.1, 0.25], diverged=True) is False
