"""Tests of the reference's initial exosystem state ``LoopGains.w0`` in the loop.

References: the exosystem's solution written by hand (``w(t) = expm(S t) w0``,
scipy's ``expm``; for ``S = 0`` the constant ``w0``, for the sine exosystem
``[cos t, -sin t]`` from ``w0 = [1, 0]``), the regulator's steady state (a
set-point reached by the loop), and a Monte Carlo of the batched engine over
the packet channel for the exact analysis's stationary RMS.
"""

import dataclasses
import sys
import warnings
from pathlib import Path

import control as ct
import numpy as np
import pytest
import scipy.linalg

import ncsftc_control as nc
from ncsftc_control.analysis.agechain import age_chain
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.analysis.netdesign import design_for_network, design_from_dict, design_to_dict
from ncsftc_control.design.checks import peak_input_bound
from ncsftc_control.design.lmi_loop import design_lmi
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.closedloop import loop_blocks
from ncsftc_control.network import Exponential, NetworkSpec

sys.path.insert(0, str(Path(__file__).parents[1]))          # tests/plants.py
sys.path.insert(0, str(Path(__file__).parents[1] / 'design'))
from plants import cart_pole  # noqa: E402
from test_lmi import _random_lipschitz  # noqa: E402

SET_POINT = 0.5
FAST = NetworkSpec(Exponential(10.0))      # h = 0.01 s, a short age chain


def _setpoint_reference(p):
    """A constant set-point on y[0]: S = 0 (q = 1), Yd = Q w with Q = e_0."""
    Q = np.zeros((p, 1))
    Q[0, 0] = 1.0
    return np.zeros((1, 1)), Q


def _quiet(fun, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        return fun(*args, **kw)


@pytest.mark.parametrize('plant', ['cart_pole', 'random'])
def test_setpoint_loop_settles_at_w0(plant):
    model = cart_pole() if plant == 'cart_pole' else _random_lipschitz(1, 3, 1, 2, 1, 0.05)
    S, Q = _setpoint_reference(model.p)
    gains = _quiet(design_lmi, model, S=S, Q=Q, outputs=[0], w0=[SET_POINT])
    np.testing.assert_array_equal(gains.w0, [SET_POINT])
    clsys = nc.create_ncs_iosystem(model, gains=gains, scenario='nofault',
                                   outputs=['y[0]', 'yd[0]'])
    T = np.linspace(0.0, 12.0, 121)
    resp = ct.input_output_response(clsys, T, 0, 0)
    y, yd = resp.outputs
    # by hand: S = 0 keeps w(t) = w0, so yd = Q w0 = 0.5 at every time
    np.testing.assert_array_equal(yd, np.full(T.size, SET_POINT))
    # the loop (observer, feedforward on w = 0.5) settles y[0] at the set-point
    assert abs(y[0]) < 1e-12 and abs(y[-1] - SET_POINT) < 2e-3, y[-1]
    # without w0 the same gains track the old set-point 0 (the default state)
    old = dataclasses.replace(gains, w0=None)
    y_old = ct.input_output_response(nc.create_ncs_iosystem(
        model, gains=old, scenario='nofault', outputs=['y[0]']), T, 0, 0).outputs
    assert np.max(np.abs(y_old)) < 1e-9


def test_sine_reference_starts_at_w0():
    robot = nc.single_link_robot()
    gains = nc.design_pole_placement(robot)                 # S, Q of sin/cos, Q = I
    t = np.array([0.0, 0.4, 1.3, 2.9, 5.0])
    for w0 in ([1.0, 0.0], [0.3, -0.7]):
        ref = loop_blocks(robot, dataclasses.replace(gains, w0=w0))['reference']
        got = np.array([ref.output(tk, [], []) for tk in t])
        # by hand: w(t) = expm(S t) w0, yd = Q w (scipy's expm)
        want = np.array([scipy.linalg.expm(gains.S * tk) @ w0 for tk in t])
        np.testing.assert_allclose(got[:, :2], want @ gains.Q.T, atol=1e-12)
        np.testing.assert_allclose(got[:, 2:], want, atol=1e-12)
    # w0 = [1, 0]: yd = [cos t, -sin t] = [sin(t + pi/2), cos(t + pi/2)]
    ref = loop_blocks(robot, dataclasses.replace(gains, w0=[1.0, 0.0]))['reference']
    got = np.array([ref.output(tk, [], [])[:2] for tk in t])
    np.testing.assert_allclose(got, np.column_stack([np.sin(t + np.pi / 2),
                                                     np.cos(t + np.pi / 2)]), atol=1e-12)
    # in the loop: the yd signal of a simulation (the default gains: sin t)
    T = np.linspace(0.0, 2.0, 21)
    for w0, want in ((None, np.sin(T)), ([1.0, 0.0], np.sin(T + np.pi / 2))):
        clsys = nc.create_ncs_iosystem(robot, gains=dataclasses.replace(gains, w0=w0),
                                       scenario='nofault', outputs=['yd[0]', 'yd[1]'])
        yd = ct.input_output_response(clsys, T, 0, 0).outputs
        np.testing.assert_allclose(yd[0], want, atol=1e-12)


def test_w0_round_trip_and_old_files():
    robot = nc.single_link_robot()
    S, Q = _setpoint_reference(robot.p)
    gains = dataclasses.replace(nc.design_pole_placement(robot, S=S, Q=Q, outputs=[0]),
                                w0=[SET_POINT])
    data = gains.as_dict()
    assert data['w0'] == [SET_POINT]
    back = nc.LoopGains.from_dict(data, model=robot)
    np.testing.assert_array_equal(back.w0, [SET_POINT])
    np.testing.assert_array_equal(back.loop_w0, [SET_POINT])
    back2, _ = design_from_dict(design_to_dict(gains), robot)     # the CLI's files
    np.testing.assert_array_equal(back2.w0, [SET_POINT])
    # a file written before w0 existed (no key) and w0 = None: the default state
    old = {k: v for k, v in data.items() if k != 'w0'}
    for d in (old, {**data, 'w0': None}):
        g = nc.LoopGains.from_dict(d, model=robot)
        assert g.w0 is None
        np.testing.assert_array_equal(g.loop_w0, [0.0])            # zeros for q != 2
    assert nc.design_pole_placement(robot).loop_w0.tolist() == [0.0, 1.0]
    # read-only, as the other arrays
    with pytest.raises(ValueError, match='read-only'):
        back.w0[0] = 1.0


def test_bad_w0_raises_naming_w0():
    robot = nc.single_link_robot()
    gains = nc.design_pole_placement(robot)                # q = 2
    with pytest.raises(ValueError, match=r'LoopGains\.w0.*length 2; received length 3'):
        dataclasses.replace(gains, w0=[1.0, 0.0, 0.0])
    with pytest.raises(ValueError, match=r'LoopGains\.w0.*finite'):
        dataclasses.replace(gains, w0=[np.nan, 0.0])
    with pytest.raises(ValueError, match=r'LoopGains\.w0.*1-D'):
        dataclasses.replace(gains, w0=[[1.0, 0.0]])
    data = {**gains.as_dict(), 'w0': [1.0]}
    with pytest.raises(ValueError, match=r'LoopGains\.w0'):
        nc.LoopGains.from_dict(data, model=robot)
    with pytest.raises(ValueError, match=r'w0 \(initial exosystem state\) must have length 2'):
        design_lmi(robot, w0=[1.0])


def test_peak_input_bound_defaults_to_gains_w0():
    plant = _random_lipschitz(0, 2, 1, 1, 1, 0.0)              # linear: a finite bound
    S, Q = np.zeros((1, 1)), np.ones((1, 1))
    gains = _quiet(nc.design_pole_placement, plant, S=S, Q=Q)
    with_w0 = dataclasses.replace(gains, w0=[SET_POINT])
    peak = peak_input_bound(plant, with_w0)
    # the bound with gains.w0 is the bound with that w0 given explicitly ...
    np.testing.assert_array_equal(peak, peak_input_bound(plant, gains, w0=[SET_POINT]))
    # ... is positive (from x0 = 0, w0 = 0 the linear loop stays at rest: bound 0)
    # and, the loop being linear, homogeneous in w0
    assert np.all(np.isfinite(peak)) and np.all(peak > 0)
    np.testing.assert_array_equal(peak_input_bound(plant, gains), 0.0)
    np.testing.assert_allclose(peak_input_bound(plant, dataclasses.replace(gains, w0=[1.0])),
                               2 * peak, rtol=1e-9)


def test_setpoint_rms_analysis_matches_monte_carlo():
    # a random plant with p = 2 > m = 1: y[0] tracks yd[0] = 0.5, y[1] cannot
    # track yd[1] = 0.5 and keeps a steady offset that depends on w0 (with the
    # default w0 = 0 every offset is 0)
    plant = _random_lipschitz(0, 2, 1, 2, 1, 0.0)
    plant = plant.with_lam(1 / age_chain(FAST, model=plant, tail=1e-9).mean_age_s)
    S, Q = np.zeros((1, 1)), np.ones((2, 1))
    gains = dataclasses.replace(nc.design_pole_placement(plant, S=S, Q=Q, outputs=[0],
                                                         tau1=FAST.h), w0=[SET_POINT])
    res = analyze_network(plant, gains, FAST, scenario='nofault', certificate=False,
                          lyapunov=False)
    assert res.mean_square_stable
    runs = 20
    b = simulate_batch(plant, runs=runs, seed=0, scenario='nofault', gains=gains,
                       network=FAST, duration=40.0, store=('y', 'yd'), metrics=False)
    win = b.t >= 30.0
    e = b.signals['y'][:, :, win] - b.signals['yd'][:, :, win]
    mc = np.sqrt(np.mean(e ** 2, axis=(0, 2)))
    # Monte Carlo over the channel (runs x steady window) against the prediction
    np.testing.assert_allclose(res.predicted_tracking_rms, mc, rtol=1e-4, atol=1e-4)
    assert res.predicted_tracking_rms[1] > 0.1       # w0 reached the analysis


def test_design_for_network_sets_w0_on_every_candidate():
    plant = _random_lipschitz(0, 2, 1, 1, 1, 0.0)
    S, Q = np.zeros((1, 1)), np.ones((1, 1))
    des = _quiet(design_for_network, plant, FAST, knobs=({},), maxfev=2, S=S, Q=Q,
                 w0=[SET_POINT], outputs=[0], rho_max=0.995,
                 analysis={'cost': False, 'lyapunov': False})
    np.testing.assert_array_equal(des.gains.w0, [SET_POINT])
    cands = [r['gains'] for r in des.history if r['gains'] is not None]
    assert {r['kind'] for r in des.history} >= {'start', 'step', 'certify'}
    for g in cands:                                  # starts, optimiser steps, certified
        np.testing.assert_array_equal(g.w0, [SET_POINT])
    assert des.gains.info['w0'] == [SET_POINT]
    with pytest.raises(ValueError, match='w0 .*must have length 1'):
        design_for_network(plant, FAST, knobs=({},), maxfev=0, S=S, Q=Q, w0=[1.0, 0.0])
