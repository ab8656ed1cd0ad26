"""Tests of netanalysis: exact mean-square analysis of the loop over a channel.

References: reference numbers of an independent prototype of the same
analysis (shared notes, section 4: rho = 1.2931 for the design on the
mean-value filter, 0.98132 for pole placement on the effective rate 8.13),
Monte Carlo runs of the batched engine (an independent implementation of the
sampled loop and the channel) on the linearised robot, and the channel's DC
gain of 1 (a constant fault must leave no mean tracking offset).
"""

import warnings

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis.jumpsystem import linear_copy
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.network import Exponential, NetworkSpec

EXP1 = NetworkSpec(Exponential(1.0))


@pytest.fixture(scope='module')
def effective():
    """Pole placement on the effective rate, and its full analysis."""
    robot = nc.single_link_robot(lam=8.0)
    gains = nc.design_pole_placement(robot)
    res = analyze_network(robot, gains, EXP1, lyapunov_steps=5000)
    return robot, gains, res


def test_default_design_is_mean_square_unstable_on_exp1():
    robot = nc.single_link_robot()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.default_gains(robot)
    res = analyze_network(robot, gains, EXP1, certificate=False, cost=False,
                          lyapunov=False)
    assert res.rho == pytest.approx(1.2931, abs=2e-4)     # prototype: 1.2931
    assert not res.mean_square_stable
    assert res.ms_rate_per_s == pytest.approx(np.log(res.rho) / 0.02)
    assert res.K == 64 and res.tail_mass < 1e-9
    assert res.mean_age_s == pytest.approx(0.1255, abs=1e-4)


def test_effective_rate_pole_placement_matches_prototype():
    robot = nc.single_link_robot(lam=8.13)
    res = analyze_network(robot, nc.design_pole_placement(robot), EXP1,
                          certificate=False, cost=False, lyapunov=False)
    assert res.rho == pytest.approx(0.98132, abs=2e-5)    # prototype: 0.98132


def test_stable_design_is_certified_and_almost_surely_stable(effective):
    _, _, res = effective
    assert res.mean_square_stable and res.rho < 0.99
    assert res.certificate['ok'] and res.certificate['min_margin'] > 0
    # almost-sure stability is implied by mean-square stability:
    # the top Lyapunov exponent is negative, below ln(rho)/(2h) (Jensen)
    assert res.lyapunov_exponent_per_s + 4 * res.lyapunov_stderr_per_s \
        < res.ms_rate_per_s + 0.05


def test_predicted_tracking_rms_matches_monte_carlo_on_linear_robot(effective):
    robot, gains, res = effective
    lin = linear_copy(robot)
    runs = 200
    b = simulate_batch(lin, runs=runs, seed=0, scenario='case2-disturbed',
                       gains=gains, network=EXP1, duration=50.0,
                       store=('y', 'yd', 'f', 'fhat'), metrics=False)
    assert b.stable_fraction == 1.0
    T = b.t
    e = b.signals['y'] - b.signals['yd']
    # stationary windows: after the start-up transient and the fault step at
    # 20 s, before the fault's slow change from 50 s
    win = ((T >= 8) & (T < 20)) | ((T >= 28) & (T < 50))
    ms = np.mean(e[:, :, win] ** 2, axis=2)
    mean, se = ms.mean(axis=0), ms.std(axis=0, ddof=1) / np.sqrt(runs)
    pred = np.square(res.predicted_tracking_rms)
    assert np.all(np.abs(mean - pred) < 4 * se + 1e-3 * pred), (mean, pred, se)
    # the fault estimate's stationary error (the channel's jitter of the
    # applied input enters like the fault, E being in span B)
    ef = b.signals['fhat'] - b.signals['f']
    msf = np.mean(ef[:, :, win] ** 2, axis=2)
    mf, sf = msf.mean(axis=0), msf.std(axis=0, ddof=1) / np.sqrt(runs)
    predf = np.square(res.info['predicted_fault_rms'])
    assert np.all(np.abs(mf - predf) < 4 * sf + 1e-3 * predf), (mf, predf, sf)


def test_constant_fault_leaves_no_tracking_offset(effective):
    _, _, res = effective
    dc = [ph for om, ph in res.info['error_mean_phasors'] if om == 0.0]
    assert len(dc) == 1                           # case2's final fault value
    assert np.abs(dc[0]).max() < 1e-9             # DC gain of the channel is 1


def test_large_signal_variant_and_as_dict(effective):
    robot, gains, res = effective
    big = analyze_network(robot, gains, EXP1, variant='large-signal',
                          certificate=False, cost=False, lyapunov=False)
    assert abs(big.rho - res.rho) < 0.01 and big.mean_square_stable
    d = res.as_dict()
    for key in ('rho', 'ms_rate_per_s', 'mean_square_stable', 'certificate',
                'K', 'tail_mass', 'mean_age_s', 'predicted_tracking_rms',
                'lyapunov_exponent_per_s', 'wall_s'):
        assert key in d
    assert set(d['certificate']) >= {'ok', 'min_margin'}


def test_bad_arguments():
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    with pytest.raises(TypeError, match='network must be a NetworkSpec'):
        analyze_network(robot, g, 'exp')
    with pytest.raises(ValueError, match='variant'):
        analyze_network(robot, g, EXP1, variant='both')
    with pytest.raises(ValueError, match='learning period'):
        analyze_network(robot, g, NetworkSpec(Exponential(1.0), h=0.02))
    with pytest.raises(TypeError, match='gains must be a LoopGains'):
        analyze_network(robot, None, EXP1)
