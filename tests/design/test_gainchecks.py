# test_gainchecks.py - extreme-gain warnings, sampled-loop radii, LoopGains validation
"""Tests of ncsftc_control.design.checks and of the gain containers' checks."""

import dataclasses
import warnings

import numpy as np
import pytest
from plants import two_pendulums
from scipy.signal import cont2discrete

import ncsftc_control as nc
from ncsftc_control.design.checks import (
    GAIN_NORM_BOUND,
    extreme_gain_report,
    pbh_detectable,
    sampled_loop_radii,
)
from ncsftc_control.errors import ExtremeGainWarning


@pytest.fixture(scope='module')
def pp_gains():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return nc.design_pole_placement(nc.single_link_robot())


# ---------------------------------------------------------------------------
# extreme gains


def test_pole_placement_fast_network_warns_with_the_number():
    # two pendulums over a lambda = 33 network: the default poles need
    # |L| = 2.03e4 (spectral norm), and the loop diverges at t ~ 35 s
    model = two_pendulums(33.0)
    with pytest.warns(ExtremeGainWarning, match=r"\|L\| = 2\.03e\+04 exceeds "
                      r"the gain bound 1e\+04"):
        gains = nc.design_pole_placement(model)
    assert np.linalg.norm(gains.L, 2) > GAIN_NORM_BOUND
    clsys = nc.create_ncs_iosystem(model, gains=gains)
    with pytest.raises(nc.SimulationDivergedError, match='diverged'):
        nc.simulate(clsys, np.linspace(0, 40, 4001))


def test_robot_designs_do_not_warn(pp_gains):
    robot = nc.single_link_robot()
    assert extreme_gain_report(robot, pp_gains) == []
    with warnings.catch_warnings():
        warnings.simplefilter('error', ExtremeGainWarning)
        warnings.simplefilter('ignore', UserWarning)
        nc.design_pole_placement(robot)


def test_sampled_loop_radii_match_scipy_zoh(pp_gains):
    # independent reference: scipy's ZOH discretisation of the observer
    # error with the residual and Z held, over one step dt = tau1, then the
    # learning law; and of the plant with the input held
    robot = nc.single_link_robot()
    aug = robot.augmented()
    g = pp_gains
    nb = aug.nbar
    Ad, Bd, *_ = cont2discrete((aug.A_lin, np.hstack([g.L, aug.E]),
                                np.eye(nb), 0), g.tau1, 'zoh')
    Phi, PsiL, PsiE = Ad, Bd[:, :2], Bd[:, 2:]
    obs = np.block([[Phi - PsiL @ aug.C, -PsiE], [g.K2 @ aug.C, g.K1]])
    Ad, Bd, *_ = cont2discrete((aug.A_lin, aug.B, np.eye(nb), 0), g.tau1,
                               'zoh')
    ctrl = Ad - Bd @ g.L2
    radii = sampled_loop_radii(robot, g)
    assert radii['observer'] == pytest.approx(
        np.abs(np.linalg.eigvals(obs)).max(), rel=1e-9)
    assert radii['controller'] == pytest.approx(
        np.abs(np.linalg.eigvals(ctrl)).max(), rel=1e-9)


def test_coarse_step_is_reported_unstable(pp_gains):
    # the RK4 stability function R(z) = 1 + z + z^2/2 + z^3/6 + z^4/24 has
    # |R| > 1 on the negative real axis beyond z = -2.785: the closed-loop
    # poles at -3 ... -6 (placed) are integrated unstably at dt = 0.5 s
    # (R(-3) = 1.375) and stably at dt = 0.05 s (|z| <= 0.34)
    robot = nc.single_link_robot()
    g = dataclasses.replace(pp_gains, tau1=0.5, K2=pp_gains.Gamma * 0.5)
    found = extreme_gain_report(robot, g, dt=0.5)
    assert any('RK4' in f and 'dt = 0.5 s' in f for f in found)
    assert not any('RK4' in f for f in extreme_gain_report(robot, g,
                                                           dt=0.05))
    with pytest.raises(ValueError, match='dt must divide the learning '
                       r'period tau1 = 0.5 s; received dt=0.3'):
        sampled_loop_radii(robot, g, dt=0.3)


def test_pbh_detectable_ignores_fast_unobservable_modes():
    A = np.diag([-3.0, 0.5])
    C = np.array([[0.0, 1.0]])          # the mode -3 is unobservable
    assert pbh_detectable(A, C, 2.0)    # -3 decays faster than 2
    assert not pbh_detectable(A, C, 3.5)
    assert not nc.model.pbh_observable(A, C)


# ---------------------------------------------------------------------------
# LoopGains: immutable, validated


def test_loop_gains_are_read_only(pp_gains):
    with pytest.raises(ValueError, match='read-only'):
        pp_gains.L[0, 0] = 1.0
    with pytest.raises(dataclasses.FrozenInstanceError):
        pp_gains.L2 = np.zeros((1, 5))


def test_cached_default_cannot_be_mutated():
    robot = nc.single_link_robot()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        first = nc.default_gains(robot)
    before = first.L2.copy()
    with pytest.raises(ValueError, match='read-only'):
        first.L2 *= 0
    with pytest.raises(dataclasses.FrozenInstanceError):
        first.L3 = np.zeros((1, 1))
    again = nc.default_gains(robot)
    assert again is first
    np.testing.assert_array_equal(again.L2, before)


def test_loop_gains_copy_their_inputs(pp_gains):
    L = np.array(pp_gains.L)
    g = dataclasses.replace(pp_gains, L=L)
    L[0, 0] = 1e3                       # the caller's array, not the gains'
    assert g.L[0, 0] == pp_gains.L[0, 0]


@pytest.mark.parametrize('field,value,match', [
    ('L2', np.zeros((1, 4)), r"LoopGains.L2 must have shape \(m, nb\) = "
     r"\(1, 5\).*received shape \(1, 4\)"),
    ('K2', np.zeros((1, 3)), r"LoopGains.K2 must have shape \(l, p\) = "
     r"\(1, 2\).*received shape \(1, 3\)"),
    ('Q', np.zeros((3, 2)), r"LoopGains.Q must have shape \(p, q\) = "
     r"\(2, 2\).*received shape \(3, 2\)"),
    ('L3', np.zeros(1), r"LoopGains.L3 must be a 2-D array; received shape "
     r"\(1,\)"),
    ('L', np.full((5, 2), np.nan), 'LoopGains.L must be finite'),
    ('tau1', -0.01, 'LoopGains.tau1 must be > 0'),
])
def test_loop_gains_validated(pp_gains, field, value, match):
    with pytest.raises(ValueError, match=match):
        dataclasses.replace(pp_gains, **{field: value})


def test_loop_gains_wrong_kind(pp_gains):
    with pytest.raises(TypeError, match='LoopGains.D must be a real 2-D '
                       'array; received dict'):
        dataclasses.replace(pp_gains, D={'a': 1})
    with pytest.raises(TypeError, match='LoopGains.method must be a str'):
        dataclasses.replace(pp_gains, method=3)


# ---------------------------------------------------------------------------
# other bad inputs of the design functions


def test_fault_dc_gain_singular_learning_loop(pp_gains):
    robot = nc.single_link_robot()
    # K2 = 0 with K1 = I: I - K1 + K2 G = 0, no unique steady state
    with pytest.raises(ValueError, match='learning loop I - K1 \\+ K2 G is '
                       'singular'):
        nc.fault_dc_gain(robot, pp_gains.L, np.eye(1), np.zeros((1, 2)), 0.01)
    # an integrator plant with L = 0: Abar_lin - L Cbar = [[0, 1], [0, -1]]
    integ = nc.NCSModel([[0.0]], [[1.0]], [[1.0]], [[1.0]])
    with pytest.raises(ValueError, match='Abar_lin - L Cbar is singular'):
        nc.fault_dc_gain(integ, np.zeros((2, 1)), np.eye(1), [[1.0]], 0.01)


def test_regulator_outputs_checked(pp_gains):
    robot = nc.single_link_robot()
    S, Q, _ = nc.sine_exosystem()
    with pytest.raises(ValueError, match=r'outputs must list output indices '
                       r'in \[0, 2\).*received \[7\]'):
        nc.design.regulator_feedforward(robot, pp_gains.L2, S, Q, outputs=[7])
    with pytest.raises(TypeError, match='outputs must be a sequence of '
                       'output indices'):
        nc.design.regulator_feedforward(robot, pp_gains.L2, S, Q, outputs=[0.5])


def test_certify_decay_rate_rejects_unknown_solver():
    from ncsftc_control.design.lmi import certify_decay_rate
    with pytest.raises(ValueError, match="solver must be one of .* received "
                       "'BOGUS'"):
        certify_decay_rate(-np.eye(2), 0.5, solver='BOGUS')
    with pytest.raises(TypeError, match='solver_options must be a dict'):
        certify_decay_rate(-np.eye(2), 0.5, solver_options=3)


def test_gamma_without_g_rejected():
    with pytest.raises(ValueError, match='gamma must be 0 when g is omitted'):
        nc.NCSModel([[0.0]], [[1.0]], [[1.0]], [[1.0]], gamma=0.5)
