"""Metrics computed as the runs go equal those of the stored trajectories.

The reference is written here from the metric definitions (docs/metrics.md)
with plain numpy on the stored, truncated trajectory of each run: the RMS
``sqrt(mean((y - yd)[:, sel] ** 2, axis=1))``, the final error
``mean(|fhat - f|[:, sel], axis=1)``, the settling time from the last sample
outside the band, the peaks.  The streamed metrics must equal it bit for bit
(a model with one output, whose RMS is numpy's pairwise sum, is allowed 1e-12
relative on the windows its divergence cuts).
"""

import math
import warnings

import numpy as np
import pytest
from plants import two_pendulums

import ncsftc_control as nc
from ncsftc_control.blocks.faults import ExponentialApproach, Step
from ncsftc_control.loop._sums import _PairwiseSum
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.metrics import default_rms_windows, rms_window_key
from ncsftc_control.loop.montecarlo import grid, run_monte_carlo

ALL = ('y', 'yd', 'f', 'fhat', 'u')


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        yield


def _ref_settle(t, f, fhat, changes, tol=0.05):
    """Settling after each change of one channel, by hand (a Python loop)."""
    out = []
    bounds = list(changes) + [math.inf]
    for k, tc in enumerate(changes):
        idx = [i for i in range(t.size) if tc <= t[i] < bounds[k + 1]]
        if not idx:
            out.append(None)
            continue
        before = [i for i in range(t.size) if t[i] < tc]
        base = f[before[-1]] if before else 0.0
        size = max(abs(f[i] - base) for i in idx)
        if size == 0 or size != size:
            out.append(None)
            continue
        outside = [i for i in idx if not abs(fhat[i] - f[i]) <= tol * size]
        if not outside:
            out.append(0.0)
        elif outside[-1] == idx[-1]:
            out.append(None)
        else:
            out.append(float(t[outside[-1] + 1] - tc))
    return out


def _reference(t, y, yd, f, fhat, u, changes_per_channel, windows, duration):
    """The metric dict of one stored run, from the definitions."""
    end = t[0] + duration
    per = []
    for j, ch in enumerate(changes_per_channel):
        ch = sorted(c for c in ch if c <= end)
        inside = [c for c in ch if c <= t[-1]]
        per.append(_ref_settle(t, f[j], fhat[j], inside)
                   + [None] * (len(ch) - len(inside)))
    out = {}
    for j, s in enumerate(per):
        out[f'fault_est_settle_s_ch{j}'] = s
    sel = t >= t[-1] - 0.05 * duration
    final = np.mean(np.abs(fhat - f)[:, sel], axis=1).tolist()
    out['fault_est_final_abs_err_per_channel'] = final
    for w in windows:
        sel = (t >= w[0]) & (t <= w[1])
        out[rms_window_key(w)] = (
            np.sqrt(np.mean((y - yd)[:, sel] ** 2, axis=1)).tolist()
            if sel.any() else [None] * y.shape[0])
    out['peak_u_per_input'] = np.max(np.abs(u), axis=1).tolist()
    out['peak_u'] = float(np.max(np.abs(u)))
    return out


def _same(a, b, rtol=0.0):
    if a is None or b is None:
        return a is None and b is None
    if math.isnan(a) or math.isnan(b):
        return math.isnan(a) and math.isnan(b)
    return a == b if rtol == 0 else abs(a - b) <= rtol * max(abs(a), abs(b))


def _check_batch(res, changes_per_channel, windows, duration, p):
    T = res.t
    assert res.metrics
    for j in range(res.runs.size):
        kdiv = int(np.sum(T < res.diverged_at[j])) if res.diverged[j] else T.size
        nk = max(2, kdiv)
        sig = {k: res.signals[k][j][:, :nk] for k in ALL}
        ref = _reference(T[:nk], sig['y'], sig['yd'], sig['f'], sig['fhat'],
                         sig['u'], changes_per_channel, windows, duration)
        got = res.metrics[j]
        for key, want in ref.items():
            want = want if isinstance(want, list) else [want]
            have = got[key] if isinstance(got[key], list) else [got[key]]
            cut = (res.diverged[j] and key.startswith('track_rms_') and p == 1)
            assert len(have) == len(want), key
            for a, b in zip(have, want, strict=True):
                assert _same(a, b, 1e-12 if cut else 0.0), (j, key, a, b)


CASES = [
    # (model, fault, windows, duration, divergence bound)
    ('robot', None, None, 30.0, 1e6),
    ('robot', 'case1', [(0.0, 1.0), (29.5, 30.0), (30.0, 40.0)], 30.0, 1e6),
    ('robot', None, None, 30.0, 1.5),          # diverge just after 20 s
    ('robot', None, [(0.0, 0.1), (0.05, 0.3)], 1.0, 1.0),   # at 0.15 s
    ('pendulums', 'several', [(0.0, 2.0), (5.0, 12.0), (11.99, 12.0)], 12.0, 1e6),
    ('pendulums', 'several', [(0.0, 2.0), (1.0, 12.0)], 12.0, 1.5),  # at 1.4 s
]


@pytest.mark.parametrize('name,fault,windows,duration,bound', CASES)
def test_streamed_metrics_equal_stored(name, fault, windows, duration, bound):
    model = {'robot': nc.single_link_robot, 'pendulums': two_pendulums}[name]()
    if fault == 'several':
        fault = [Step(1.0, 0.3) + ExponentialApproach(4.0, 0.5, 0.4),
                 Step(2.5, -0.2) + Step(8.0, 0.2)][:model.l]
    res = simulate_batch(model, runs=5, seed=3, fault=fault, windows=windows,
                         duration=duration, divergence_bound=bound, store=ALL,
                         chunk_size=3, gains=nc.default_gains(model))
    if bound < 1e6:
        assert res.diverged.any()
    profiles = (nc.blocks.scenarios.scenario_exogenous(model, 'case2-disturbed', 0)
                ['fault'] if fault is None
                else nc.blocks.faults._as_profiles(fault, model.l))
    per_channel = [p.change_times for p in profiles]
    changes = nc.blocks.faults.fault_change_times(profiles)
    duration_t = float(res.t[-1])
    wins = windows or default_rms_windows(duration_t, changes)
    _check_batch(res, per_channel, wins, duration_t, model.p)


def test_monte_carlo_rows_equal_stored_trajectories():
    # the study's rows are the streamed metrics; its stored trajectories
    # (store=) give the same numbers through the reference
    robot = nc.single_link_robot()
    cases = grid(model=robot, scenarios=('case2-disturbed', 'case1'))
    mc = run_monte_carlo(cases, runs=4, duration=20.0, chunk_size=2,
                         progress=False, workers=1, store=ALL)
    for case in cases:
        sig = mc.signals[case.name]
        assert sig['y'].shape == (4, robot.p, 2001)
        profiles = nc.blocks.scenarios.scenario_exogenous(
            robot, case.scenario, 0)['fault']
        changes = nc.blocks.faults.fault_change_times(profiles)
        wins = default_rms_windows(20.0, changes)
        for r, row in enumerate(mc.rows(case.name)):
            t = np.arange(2001) * 0.01
            ref = _reference(t, *(sig[k][r] for k in ALL),
                             [p.change_times for p in profiles], wins, 20.0)
            for key in ('peak_u', 'fault_est_final_abs_err_per_channel[0]',
                        'track_rms_10_20[0]', 'track_rms_10_20[1]'):
                base, _, i = key.partition('[')
                want = ref[base] if not i else ref[base][int(i[:-1])]
                assert row[key] == want, key
        # bands: every 10th sample of y0 - yd0 and fhat0 of the trajectories
        b = mc.bands[case.name]
        np.testing.assert_array_equal(
            b['track_err'], sig['y'][:, 0, ::10] - sig['yd'][:, 0, ::10])
        np.testing.assert_array_equal(b['fhat'], sig['fhat'][:, 0, ::10])


def test_monte_carlo_default_keeps_no_trajectory():
    robot = nc.single_link_robot()
    mc = run_monte_carlo(grid(model=robot), runs=2, duration=2.0,
                         progress=False, workers=1)
    assert mc.signals == {}
    with pytest.raises(ValueError, match="store must list names"):
        run_monte_carlo(grid(model=robot), runs=2, duration=2.0,
                        progress=False, store=('x',))


@pytest.mark.parametrize('n', [1, 7, 8, 127, 128, 129, 300, 1000, 5001])
def test_pairwise_sum_in_blocks_is_numpys(n):
    # one signal: numpy's pairwise sum of a contiguous row (np.add.reduce,
    # the reference), reproduced leaf by leaf from blocks of any size
    rng = np.random.default_rng(n)
    x = rng.standard_normal((n, 1, 3)) ** 2 * np.exp(5 * rng.standard_normal((n, 1, 3)))
    want = np.add.reduce(np.ascontiguousarray(np.moveaxis(x, 0, -1)), axis=-1)
    for block in (1, 5, 64, 512, n):
        acc = _PairwiseSum(n, (1, 3))
        for s in range(0, n, block):
            acc.add(x[s:s + block])
        np.testing.assert_array_equal(acc.total(), want)
    # several signals: the running sum in sample order (a Python loop)
    y = rng.standard_normal((n, 2, 3))
    want = y[0].copy()
    for i in range(1, n):
        want = want + y[i]
    acc = _PairwiseSum(n, (2, 3))
    for s in range(0, n, 7):
        acc.add(y[s:s + 7])
    np.testing.assert_array_equal(acc.total(), want)
