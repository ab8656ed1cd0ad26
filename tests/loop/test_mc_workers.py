"""run_monte_carlo in local processes gives the in-process numbers bit for bit."""

import math
import warnings

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.loop.montecarlo import grid, run_monte_carlo
from ncsftc_control.loop.tasks import local_jobs


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        yield


def _equal_rows(a, b):
    assert len(a) == len(b)
    for x, y in zip(a, b, strict=True):
        assert list(x) == list(y)
        for k in x:
            u, v = x[k], y[k]
            assert u == v or (isinstance(u, float) and math.isnan(u)
                              and math.isnan(v)), k


def test_two_workers_bitwise_equal_in_process():
    robot = nc.single_link_robot()
    cases = grid(model=robot, scenarios=('case2-disturbed', 'case1'))
    kw = dict(runs=5, duration=3.0, chunk_size=2, progress=False)
    here = run_monte_carlo(cases, workers=1, **kw)
    pool = run_monte_carlo(cases, workers=2, **kw)   # 6 chunks over 2 processes
    _equal_rows(here.per_run, pool.per_run)
    for name, b in here.bands.items():
        for key in ('t', 'track_err', 'fhat'):
            np.testing.assert_array_equal(b[key], pool.bands[name][key])
    assert here.summary() == pool.summary() or _same_summary(here, pool)


def _same_summary(a, b):
    sa, sb = a.summary(), b.summary()
    assert sa.keys() == sb.keys()
    for k in sa['metrics']:
        for s in ('mean', 'p05', 'p50', 'p95'):
            u, v = sa['metrics'][k][s], sb['metrics'][k][s]
            assert u == v or (math.isnan(u) and math.isnan(v))
    return True


def test_jobs_small_studies_stay_in_process():
    # one chunk: no pool whatever the workers; never more processes than chunks
    assert local_jobs(None, None, 1) == 1
    assert local_jobs(8, None, 1) == 1
    assert local_jobs(8, None, 3) == 3
    assert local_jobs(2, None, 10) == 2
    assert local_jobs(None, 'tcp://x:1', 4) is None


@pytest.mark.parametrize('bad', [0, -1, 1.5, 'two', True])
def test_workers_must_be_positive_int(bad):
    robot = nc.single_link_robot()
    with pytest.raises(ValueError, match='workers must be a positive integer'):
        run_monte_carlo(grid(model=robot), runs=1, duration=1.0,
                        progress=False, workers=bad)


def test_workers_exclude_scheduler():
    robot = nc.single_link_robot()
    with pytest.raises(ValueError, match='either scheduler'):
        run_monte_carlo(grid(model=robot), runs=1, duration=1.0,
                        progress=False, workers=2, scheduler='tcp://127.0.0.1:1')


@pytest.mark.parametrize('runs', [1, 7, 100, 255, 256, 257, 999, 1000, 1001, 4096, 10**5 + 3])
def test_default_chunk_size_splits_by_run_count(runs):
    # the documented rule, checked on its properties: one chunk below 256
    # runs, else at least two chunks of at most 512 runs, widths multiples of 4
    from ncsftc_control.loop.tasks import default_chunk_size
    c = default_chunk_size(runs)
    n = -(-runs // c)
    if runs < 256:
        assert (c, n) == (runs, 1)
    else:
        assert n >= 2 and c <= 512 and c % 4 == 0
        assert (n - 1) * c < runs <= n * c            # no empty chunk


@pytest.mark.parametrize('bad', [0, -3, 2.5, True, 'ten'])
def test_default_chunk_size_rejects_bad_runs(bad):
    from ncsftc_control.loop.tasks import default_chunk_size
    with pytest.raises(ValueError, match='runs must be a positive integer'):
        default_chunk_size(bad)
