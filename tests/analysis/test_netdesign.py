"""Tests of netdesign: gains certified for the packet channel.

The certificate is checked by an independent analysis of the returned gains
(analyze_network on the full chain), the fault estimate's unbiasedness by
the learning law's DC gain (design.fault_dc_gain, an independent formula),
and stability and fault estimation by Monte Carlo runs of the batched
engine on the nonlinear plant over the channel.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.analysis.netdesign import (
    design_for_network,
    design_from_dict,
    design_to_dict,
    effective_rate_model,
)
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.network import Exponential, NetworkSpec

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
from plants import two_pendulums  # noqa: E402


@pytest.fixture(scope='module')
def pendulum_design():
    plant = two_pendulums(lam=2.0)
    net = NetworkSpec(Exponential(2.0))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        # the LMI start alone (the optimiser is exercised on the robot in
        # the benchmark; here it would only cost time)
        des = design_for_network(plant, net, maxfev=0, knobs=({},))
    return plant, net, des


def test_pendulum_design_is_certified(pendulum_design):
    plant, net, des = pendulum_design
    assert des.analysis.rho <= 0.99
    assert des.analysis.certificate['ok']
    # an independent analysis of the returned gains gives the same verdict
    res = analyze_network(des.model, des.gains, net, cost=False,
                          lyapunov=False, certificate=False)
    assert res.rho == pytest.approx(des.analysis.rho, abs=1e-6)
    # the observer's network model is the effective rate 1 / E[age]
    assert des.model.lam == pytest.approx(1 / des.analysis.mean_age_s, rel=1e-3)


def test_pendulum_design_keeps_fault_estimate_unbiased(pendulum_design):
    _, _, des = pendulum_design
    g = des.gains
    np.testing.assert_allclose(g.K1, np.eye(2))
    dc = nc.fault_dc_gain(des.model, g.L, g.K1, g.K2, g.tau1)
    np.testing.assert_allclose(dc, np.eye(2), atol=1e-9)


def test_pendulum_design_monte_carlo_stable_and_estimates_faults(pendulum_design):
    plant, net, des = pendulum_design
    # the nonlinear pendulums, with the observer's network model at the
    # effective rate (the design's model)
    model = effective_rate_model(plant, des.model.lam)
    b = simulate_batch(model, runs=16, seed=1, scenario='case1', gains=des.gains,
                       network=net, duration=45.0, store=('fhat', 'y', 'yd'),
                       metrics=False)
    assert b.stable_fraction == 1.0
    T = b.t
    late = (T >= 30.0) & (T < 45.0)     # case1: 0.5 on channel 0 from 20 s, on 1 from 25 s
    fh = b.signals['fhat'][:, :, late]
    # E = B: the channel's jitter of the applied torque looks like an actuator
    # fault, so the estimate fluctuates; its time average is unbiased
    mean = fh.mean(axis=2)                                   # (runs, 2)
    target = np.array([0.5, 0.5])                            # both channels faulted
    bias = mean.mean(axis=0) - target
    se = mean.std(axis=0, ddof=1) / np.sqrt(mean.shape[0])
    assert np.all(np.abs(bias) < 4 * se + 1e-3), (bias, se)
    assert np.abs(mean - target).max() < 0.1                 # every run


def test_design_file_round_trip_and_errors(pendulum_design):
    plant, _, des = pendulum_design
    data = design_to_dict(des.gains, des.model.lam, des.analysis)
    assert data['analysis']['rho'] == des.analysis.rho
    gains, model = design_from_dict(data, plant)
    np.testing.assert_allclose(gains.L2, des.gains.L2)
    np.testing.assert_allclose(gains.feedforward, des.gains.feedforward)
    assert model.lam == des.model.lam
    bad = {'gains': dict(data['gains'], L2=[[1.0]])}
    with pytest.raises(ValueError, match=r"gains\['L2'\] must have shape"):
        design_from_dict(bad, plant)
    with pytest.raises(ValueError, match="key 'gains'"):
        design_from_dict({'L2': 1}, plant)


def test_bad_arguments():
    robot = nc.single_link_robot()
    with pytest.raises(TypeError, match='NetworkSpec'):
        design_for_network(robot, 'exp')
    with pytest.raises(ValueError, match="protocol 'newest'"):
        design_for_network(robot, NetworkSpec(Exponential(1.0), protocol='last'))
    with pytest.raises(ValueError, match='rho_max must be < 1'):
        design_for_network(robot, NetworkSpec(Exponential(1.0)), rho_max=1.5)
    with pytest.raises(ValueError, match='weights'):
        design_for_network(robot, NetworkSpec(Exponential(1.0)), weights=[1.0])
    with pytest.raises(TypeError, match='unrecognized keywords'):
        design_for_network(robot, NetworkSpec(Exponential(1.0)), bogus=1)
