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
sys.path.insert(0, str(Path(__file__).parent))
from plants import two_pendulums  # noqa: E402
from test_netdesign_any_plant import _random_plant  # noqa: E402

from ncsftc_control.analysis import netdesign  # noqa: E402
from ncsftc_control.errors import LMIInfeasibleError, NetworkDesignError  # noqa: E402

FAST = NetworkSpec(Exponential(10.0))      # K = 20: each analysis well under a second
QUICK = {'cost': False, 'lyapunov': False}  # certifying analyses: certificate only


def _small(**kw):
    """A design on a random 2-state plant over Exp(10), warnings off.

    Its starts have rho 0.9887-0.99: feasible for the search target 0.993
    of ``rho_max = 0.995``.
    """
    kw.setdefault('rho_max', 0.995)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        return design_for_network(_random_plant(0, 2, 1, 1, 1, 0.0), FAST,
                                  outputs=[0], analysis=QUICK, **kw)


@pytest.fixture(scope='module')
def pendulum_design():
    plant = two_pendulums(lam=2.0)
    net = NetworkSpec(Exponential(2.0))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        # the LMI start alone (the optimiser is exercised on the robot in
        # the benchmark; here it would only cost time)
        des = design_for_network(plant, net, maxfev=0, knobs=({},), analysis=QUICK)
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


def test_failing_candidates_do_not_lose_the_best(monkeypatch, capsys):
    # the second and the last evaluation raise as the analysis did on the
    # VTOL (ArithmeticError) and as a singular solve would (LinAlgError)
    real = netdesign._Evaluator.__call__
    calls = []

    def flaky(self, gains, **kw):
        calls.append(1)
        if len(calls) == 2:
            raise ArithmeticError("the stationary second moment diverges")
        if len(calls) == 6:
            raise np.linalg.LinAlgError("singular matrix")
        return real(self, gains, **kw)

    monkeypatch.setattr(netdesign._Evaluator, '__call__', flaky)
    records, messages = [], []
    des = _small(knobs=({},), maxfev=5, callback=records.append,
                 progress=messages.append)
    search = [r for r in des.history if r['kind'] != 'certify']
    assert len(calls) == len(search) == 6           # 1 start + 5 optimiser steps
    assert not search[1]['feasible'] and 'ArithmeticError' in search[1]['reason']
    assert not search[5]['feasible'] and 'LinAlgError' in search[5]['reason']
    # the cheapest feasible candidate is the one certified (first tried)
    feas = [r for r in search if r['feasible']]
    best = min(feas, key=lambda r: r['cost'])
    assert des.gains.info['step'] == best['step']
    np.testing.assert_allclose(des.gains.L2, best['gains'].L2)
    # an independent analysis of the returned gains on the full chain
    res = analyze_network(des.model, des.gains, FAST, cost=False, lyapunov=False)
    assert res.rho <= 0.995 and res.certificate['ok']
    # one callback record and one message per evaluation, in order
    assert [r['step'] for r in records] == list(range(len(des.history)))
    assert len(messages) == len(des.history)
    assert 'infeasible (analysis failed: ArithmeticError' in messages[1]
    # the frame lists every design tried, with its verdict
    df = des.to_dataframe()
    assert len(df) == len(des.history) and df['feasible'].tolist()[1] is False


def test_failing_certification_falls_back_to_the_next_candidate(monkeypatch):
    real = netdesign.analyze_network
    calls = []

    def flaky(*args, **kw):
        calls.append(1)
        if len(calls) == 1:
            raise np.linalg.LinAlgError("singular matrix")
        return real(*args, **kw)

    monkeypatch.setattr(netdesign, 'analyze_network', flaky)
    des = _small(knobs=({}, {'controller_alpha': 0.5}), maxfev=0)
    cert = [r for r in des.history if r['kind'] == 'certify']
    assert len(cert) == 2 and 'LinAlgError' in cert[0]['reason'] and cert[1]['certified']
    starts = sorted((r for r in des.history if r['kind'] == 'start' and r['feasible']),
                    key=lambda r: r['cost'])
    # the cheaper start failed to be analysed: the other one is returned
    assert cert[0]['of'] == starts[0]['step'] and des.gains.info['step'] == starts[1]['step']
    np.testing.assert_allclose(des.gains.L2, starts[1]['gains'].L2)


def test_no_certified_design_raises_with_every_design_tried():
    with pytest.raises(NetworkDesignError, match='no design certified') as err:
        _small(knobs=({}, {'controller_alpha': 0.5}), maxfev=3, rho_max=0.5)
    exc = err.value
    assert isinstance(exc, LMIInfeasibleError)      # caught by the older handlers
    assert len(exc.tried) == 5 and all(r['reason'] for r in exc.tried)
    assert all(not r['feasible'] for r in exc.tried)
    rhos = [r['rho'] for r in exc.tried]
    assert exc.best_rho == min(rhos) > 0.5 and exc.best['rho'] == exc.best_rho
    # the best rho is that of its gains, by an independent analysis on the
    # search chain (analyze_network's own eigenvalue solve, no warm start)
    plant = _random_plant(0, 2, 1, 1, 1, 0.0)
    rate = 1 / netdesign.age_chain(FAST, model=plant, tail=1e-4).mean_age_s
    ref = analyze_network(netdesign.effective_rate_model(plant, rate), exc.best['gains'],
                          FAST, tail=1e-4, cost=False, certificate=False, lyapunov=False)
    # (the search's solve: ARPACK tol 1e-6 from a 40-step warm start, a few digits)
    assert exc.best_rho == pytest.approx(ref.rho, rel=1e-4)


def test_reference_arguments_reach_the_design():
    # a constant set-point: S = 0 (q = 1), Yd = Q w; the loop starts w at 0
    S, Q = np.zeros((1, 1)), np.ones((1, 1))
    des = _small(knobs=({},), maxfev=0, S=S, Q=Q, w0=[0.0])
    np.testing.assert_array_equal(des.gains.S, S)
    np.testing.assert_array_equal(des.gains.Q, Q)
    np.testing.assert_array_equal(des.history[0]['gains'].S, S)   # the LMI start got it
    # the feedforward solves the regulator equations for S = 0 by hand:
    # [Abar Bbar; Cbar 0] [Pi; Gamma] = [0; Q], N = Gamma + L2 Pi
    aug = des.model.augmented()
    nb, m = aug.A.shape[0], aug.B.shape[1]
    M = np.block([[aug.A, aug.B], [aug.C[:1], np.zeros((1, m))]])
    sol = np.linalg.solve(M, np.concatenate([np.zeros(nb), Q[:, 0]]))
    N = sol[nb:] + des.gains.L2 @ sol[:nb]
    np.testing.assert_allclose(des.gains.feedforward[:, 0], N, rtol=1e-8, atol=1e-10)
    with pytest.raises(ValueError, match=r"w0 \(initial exosystem state\) must have length 1"):
        _small(knobs=({},), maxfev=0, S=S, Q=Q, w0=[1.0, 0.0])
    with pytest.raises(TypeError, match=r"\['w0'\] are arguments of design_for_network"):
        _small(knobs=({'w0': [1.0]},), maxfev=0, S=S, Q=Q)
    with pytest.raises(ValueError, match='a design has one reference'):
        _small(knobs=({'S': S, 'Q': Q},), maxfev=0, S=S, Q=Q)
    with pytest.raises(ValueError, match='S must be given together with Q'):
        _small(knobs=({},), maxfev=0, Q=Q)


def test_umax_reaches_the_starts_and_bounds_the_steps(monkeypatch):
    umax = 1e3
    peaks = []

    def huge_peak(model, gains, **kw):
        peaks.append(kw)
        return np.full(model.m, 2 * umax)       # every moved L2 breaks the bound

    monkeypatch.setattr(netdesign, 'peak_input_bound', huge_peak)
    des = _small(knobs=({},), maxfev=3, umax=umax)
    start = des.history[0]
    np.testing.assert_array_equal(start['gains'].info.choices['umax'], [umax])
    assert start['feasible'] and start['peak_u'] <= [umax]   # the LMI's own bound
    steps = [r for r in des.history if r['kind'] == 'step']
    assert len(steps) == 3 and len(peaks) == 3
    assert all(not r['feasible'] and 'exceeds umax' in r['reason'] for r in steps)
    assert des.gains.info['step'] == 0 and des.gains.info['umax'] == [umax]
