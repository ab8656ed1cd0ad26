import numpy as np
import pytest

from ncsftc_control.loop.metrics import (
    fault_settling_times,
    final_abs_error,
    peak_abs,
    tracking_rms,
)


def test_settling_analytic():
    t = np.linspace(0, 40, 40001)
    f = 0.5 * (t >= 10) + 1.0 * (t >= 25)
    # first-order estimate with time constant 0.5 s: settles to 5 % in 0.5 ln 20 s
    fhat = np.where(t < 10, 0, 0.5 * (1 - np.exp(-(t - 10) / 0.5)))
    fhat = np.where(t >= 25, 0.5 + 1.0 * (1 - np.exp(-(t - 25) / 0.5)), fhat)
    s = fault_settling_times(t, f, fhat, [10, 25])
    np.testing.assert_allclose(s, [0.5 * np.log(20)] * 2, atol=2e-3)


def test_settling_never():
    t = np.linspace(0, 10, 101)
    f = 1.0 * (t >= 5)
    assert fault_settling_times(t, f, np.zeros_like(t), [5.0]) == [None]


def test_rms_and_final_error():
    t = np.linspace(0, 100, 100001)
    y = np.vstack([np.sin(t) + 0.1, np.cos(t)])
    yd = np.vstack([np.sin(t), np.cos(t)])
    np.testing.assert_allclose(tracking_rms(t, y, yd, 60, 100), [0.1, 0.0], atol=1e-12)
    assert final_abs_error(t, np.ones_like(t), np.ones_like(t) * 1.01)[0] == pytest.approx(0.01)
    assert peak_abs([-3, 2]) == 3


def test_metric_errors():
    with pytest.raises(ValueError, match='t must be a strictly increasing'):
        tracking_rms([0, 0], [1, 1], [1, 1], 0, 1)
    with pytest.raises(ValueError, match=r'yd must have shape \(signals, 3\)'):
        tracking_rms([0, 1, 2], [1, 1, 1], [1, 1], 0, 1)


# --- per-channel metrics and default windows ---------------------------------

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from ncsftc_control.loop.metrics import (  # noqa: E402
    channel_change_times,
    channel_settling_times,
    default_final_window,
    default_rms_windows,
    rms_window_key,
)
from ncsftc_control.loop.simulation import compute_metrics  # noqa: E402

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
from plants import two_pendulums  # noqa: E402


def _first_order(t, t0, size, tau, base=0.0):
    """Estimate of a step of `size` at `t0`: first order with time constant `tau`."""
    return np.where(t < t0, base, base + size * (1 - np.exp(-(t - t0) / tau)))


@pytest.fixture
def two_channel():
    """Channel 0 steps by 1 at 10 s (estimate tau 0.5 s), channel 1 by 2 at 30 s (tau 1 s).

    A first-order estimate of a step of size D enters the band tol * D for
    good at tau * ln(1 / tol): 0.5 ln 20 and ln 20 s for tol = 5 %.
    """
    t = np.round(np.arange(0, 60001) * 1e-3, 10)
    f = np.vstack([1.0 * (t >= 10), 2.0 * (t >= 30)])
    fhat = np.vstack([_first_order(t, 10, 1.0, 0.5), _first_order(t, 30, 2.0, 1.0)])
    return t, f, fhat


def test_channel_settling_two_channels_analytic(two_channel):
    t, f, fhat = two_channel
    assert channel_change_times(t, f, [10.0, 30.0]) == [[10.0], [30.0]]
    settle = channel_settling_times(t, f, fhat, [[10.0], [30.0]])
    # the band is entered between two samples: within one sample (1 ms)
    np.testing.assert_allclose(settle[0], [0.5 * np.log(20)], atol=1e-3)
    np.testing.assert_allclose(settle[1], [np.log(20)], atol=1e-3)


def test_compute_metrics_per_channel_against_hand_values(two_channel):
    t, f, fhat = two_channel
    # outputs: a constant error 0.1 on y0, 0.3 sin(2 pi t) on y1
    yd = np.vstack([np.sin(t), np.cos(t)])
    y = yd + np.vstack([0.1 * np.ones_like(t), 0.3 * np.sin(2 * np.pi * t)])
    u = np.vstack([np.where(t < 1, -3.0, 1.0), 0.5 * np.ones_like(t)])
    m = compute_metrics(t, y, yd, f, fhat, u, [10.0, 30.0], False)
    # one channel changes at each time: the union key is that channel's
    np.testing.assert_allclose(m['fault_est_settle_s'], [0.5 * np.log(20), np.log(20)],
                               atol=1e-3)
    np.testing.assert_allclose(m['fault_est_settle_s_ch0'], [0.5 * np.log(20)], atol=1e-3)
    np.testing.assert_allclose(m['fault_est_settle_s_ch1'], [np.log(20)], atol=1e-3)
    # default windows: second half of [0, 10], [10, 30], [30, 60]
    assert [k for k in m if k.startswith('track_rms_')] == [
        'track_rms_5_10', 'track_rms_20_30', 'track_rms_45_60']
    for key in ('track_rms_5_10', 'track_rms_20_30', 'track_rms_45_60'):
        # RMS of a constant 0.1 and of 0.3 sin over whole periods: 0.3 / sqrt 2
        np.testing.assert_allclose(m[key], [0.1, 0.3 / np.sqrt(2)], rtol=1e-3)
    # final window: last 5 % of 60 s = 3 s, where both estimates have settled
    # to within exp(-27) and exp(-27) * 2 of the faults
    assert default_final_window(60.0) == pytest.approx(3.0)
    np.testing.assert_allclose(m['fault_est_final_abs_err'], [0, 0], atol=1e-10)
    assert m['fault_est_final_abs_err_per_channel'] == m['fault_est_final_abs_err']
    assert m['peak_u'] == 3.0 and m['peak_u_per_input'] == [3.0, 0.5]
    assert m['diverged'] is False


def test_compute_metrics_simultaneous_changes_take_the_slowest():
    t = np.round(np.arange(0, 20001) * 1e-3, 10)
    f = np.vstack([1.0 * (t >= 5), -1.0 * (t >= 5)])
    fhat = np.vstack([_first_order(t, 5, 1.0, 0.5), _first_order(t, 5, -1.0, 2.0)])
    m = compute_metrics(t, f, f, f, fhat, f, [5.0], False)
    # channel 1's time constant 2 s: 2 ln 20, the slower of the two
    np.testing.assert_allclose(m['fault_est_settle_s'], [2 * np.log(20)], atol=1e-3)
    np.testing.assert_allclose(m['fault_est_settle_s_ch0'], [0.5 * np.log(20)], atol=1e-3)


def test_compute_metrics_user_windows_and_truncated_run(two_channel):
    t, f, fhat = two_channel
    y = np.zeros((2, t.size))
    yd = np.vstack([np.ones_like(t), 2 * np.ones_like(t)])
    m = compute_metrics(t, y, yd, f, fhat, y[:1], [10.0, 30.0], False,
                        windows=[(60.0, 100.0), (5.0, 20.0)])
    assert m['track_rms_60_100'] == [1.0, 2.0]    # the sample at t = 60
    assert m['track_rms_5_20'] == [1.0, 2.0]
    assert 'track_rms_45_60' not in m
    # a run that stopped at 40 s of a 100-s study keeps the study's windows:
    # the window after the last change is empty (None), not moved
    k = t <= 40
    m = compute_metrics(t[k], y[:, k], yd[:, k], f[:, k], fhat[:, k], y[:1, k],
                        [10.0, 30.0, 70.0], True, duration=100.0)
    assert [key for key in m if key.startswith('track_rms_')] == [
        'track_rms_5_10', 'track_rms_20_30', 'track_rms_50_70', 'track_rms_85_100']
    assert m['track_rms_85_100'] == [None, None]
    assert m['fault_est_settle_s'][2] is None and m['diverged'] is True


def test_compute_metrics_keeps_the_positional_call():
    # the eight positional arguments of the batched engine's call
    t = np.linspace(0, 10, 1001)
    z = np.zeros((1, t.size))
    m = compute_metrics(t, z, z, z, z, z, [], False)
    assert m['fault_est_settle_s'] == [] and m['fault_est_settle_s_ch0'] == []
    assert m['track_rms_5_10'] == [0.0]


def test_default_windows_rule():
    assert default_rms_windows(100.0, [20.0, 50.0]) == [(10.0, 20.0), (35.0, 50.0),
                                                        (75.0, 100.0)]
    # change times outside the run are ignored; duplicates merged
    assert default_rms_windows(40.0, [20.0, 20.0, 50.0]) == [(10.0, 20.0), (30.0, 40.0)]
    assert default_rms_windows(10.0) == [(5.0, 10.0)]
    assert rms_window_key((5.0, 20.0)) == 'track_rms_5_20'
    assert rms_window_key((22.5, 25)) == 'track_rms_22.5_25'


def test_per_channel_metric_errors(two_channel):
    t, f, fhat = two_channel
    with pytest.raises(ValueError, match='changes_per_channel must give 2 lists'):
        channel_settling_times(t, f, fhat, [[10.0]])
    with pytest.raises(ValueError, match=r'fhat must have shape \(2, 60001\)'):
        channel_settling_times(t, f, fhat[:1], [[10.0], [30.0]])
    with pytest.raises(ValueError, match=r'window must satisfy t0 < t1; received \(5, 1\)'):
        rms_window_key((5.0, 1.0))
    with pytest.raises(ValueError, match=r'window must be a pair \(t0, t1\)'):
        rms_window_key(5.0)
    with pytest.raises(ValueError, match='duration must be > 0'):
        default_rms_windows(0.0)


def test_two_pendulums_run_settles_each_channel():
    """A two-fault plant through run_scenario: each channel's change is measured.

    Reference: the settling time recomputed from the returned trajectories by
    hand (last sample outside the 5 % band after the channel's own change).
    """
    import warnings

    import ncsftc_control as nc
    model = two_pendulums(lam=2.0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_pole_placement(model)
    res = nc.run_scenario('case1', model=model, gains=gains, duration=35.0)
    assert not res.diverged
    m = res.metrics
    # channel 0 changes at 20 s and 50 s, channel 1 at 25 s and 55 s
    assert len(m['fault_est_settle_s']) == 4
    assert m['fault_est_settle_s'][2:] == [None, None]
    for j, tc in ((0, 20.0), (1, 25.0)):
        sel = res.t >= tc
        ts, err = res.t[sel], np.abs(res.fhat[j, sel] - res.f[j, sel])
        out = np.flatnonzero(err > 0.05 * 0.5)
        expected = ts[out[-1] + 1] - tc
        assert m[f'fault_est_settle_s_ch{j}'] == [pytest.approx(expected, abs=1e-12)]
        assert m['fault_est_settle_s'][j] == pytest.approx(expected, abs=1e-12)
    assert res.windows == [(10.0, 20.0), (22.5, 25.0), (30.0, 35.0)]


def test_profile_change_times_for_a_varying_fault():
    """A fault still varying at the other channel's change: pass its own change times.

    Channel 0: f = 1 - exp(-(t - 10) / 2) from 10 s, estimate error
    0.5 exp(-(t - 10) / 0.5); channel 1 steps at 12 s.  Over channel 0's own
    segment [10, 60] the change size is 1 - exp(-25) and the error enters the
    5 % band at 0.5 ln(0.5 / 0.05) = 0.5 ln 10 s.  Attributed from the signal,
    12 s counts as a change of channel 0 too (documented), cutting its window.
    """
    t = np.round(np.arange(0, 60001) * 1e-3, 10)
    f0 = np.where(t >= 10, 1 - np.exp(-(t - 10) / 2), 0.0)
    e0 = np.where(t >= 10, 0.5 * np.exp(-(t - 10) / 0.5), 0.0)
    f = np.vstack([f0, 1.0 * (t >= 12)])
    fhat = np.vstack([f0 + e0, f[1]])
    z = np.zeros((1, t.size))
    exact = compute_metrics(t, z, z, f, fhat, z, [10.0, 12.0], False,
                            changes_per_channel=[[10.0], [12.0]])
    np.testing.assert_allclose(exact['fault_est_settle_s_ch0'], [0.5 * np.log(10)],
                               atol=1e-3)
    assert exact['fault_est_settle_s_ch1'] == [0.0]
    assert channel_change_times(t, f, [10.0, 12.0]) == [[10.0, 12.0], [12.0]]
    with pytest.raises(ValueError, match='changes_per_channel must give 2 lists'):
        compute_metrics(t, z, z, f, fhat, z, [10.0], False, changes_per_channel=[[10.0]])
