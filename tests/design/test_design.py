import dataclasses

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.design import default_poles
from ncsftc_control.robot import PAPER_GAINS


def test_matching_gain_paper_value(robot):
    """Audit: exact cancellation needs L3 = (B+ E)(1 + L2_5) = 0.661 with the printed L2."""
    L2 = PAPER_GAINS['L2']['value']
    L3 = nc.design.fault_matching_gain(robot, L2)
    Bp_E = (np.linalg.pinv(robot.B) @ robot.E)[0, 0]
    assert L3[0, 0] == pytest.approx(Bp_E * (1 + L2[0, 4]), rel=1e-12)
    # the same number from the paper's printed data alone: B = 21.6 e2 and
    # E = 12.5 e2 (Section 5), so B+ E = 12.5 / 21.6, and L2_5 = 0.1420
    # (printed L2): (12.5 / 21.6) * 1.1420 = 0.66088
    assert L3[0, 0] == pytest.approx(12.5 / 21.6 * (1 + 0.1420), rel=1e-9)


def test_paper_gains_bias(robot):
    """The printed learning law leaves the fault estimate near zero (~ -1e-4 f)."""
    dc = nc.fault_dc_gain(robot, PAPER_GAINS['L1']['value'], PAPER_GAINS['K1']['value'],
                          PAPER_GAINS['K2']['value'], 0.01)
    assert -2e-4 < dc[0, 0] < 0


def test_pole_placement_design(robot):
    g = nc.design_pole_placement(robot)
    aug = robot.augmented()
    Aa, Ca = aug.joint_matrices(linearized=True)
    ev = np.linalg.eigvals(Aa - np.vstack([g.L, g.Gamma]) @ Ca)
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(g.info['observer_poles']),
                               atol=1e-6)
    ev = np.linalg.eigvals(aug.A_lin - aug.B @ g.L2)
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(g.info['controller_poles']),
                               atol=1e-6)
    np.testing.assert_allclose(g.K1, np.eye(1))
    np.testing.assert_allclose(nc.fault_dc_gain(robot, g.L, g.K1, g.K2, g.tau1), 1, atol=1e-12)


def test_matching_gain_cancels_constant_fault(robot):
    g = nc.design_pole_placement(robot)
    aug = robot.augmented()
    Acl = aug.A_lin - aug.B @ g.L2
    x_ss = np.linalg.solve(Acl, -(aug.E - aug.B @ g.L3) * 1.0)   # fhat = f = 1
    np.testing.assert_allclose(aug.C @ x_ss, 0, atol=1e-12)


def test_regulator_feedforward_solves_equations(robot):
    g = nc.design_pole_placement(robot)
    aug = robot.augmented()
    S, Q, _ = nc.sine_exosystem()
    N, Pi = nc.design.regulator_feedforward(robot, g.L2, S, Q)
    Gff = N - g.L2 @ Pi
    np.testing.assert_allclose(Pi @ S, aug.A_lin @ Pi + aug.B @ Gff, atol=1e-9)
    np.testing.assert_allclose(aug.C @ Pi, Q, atol=1e-9)
    # independent check: the linear loop with u = -L2 x + N w has steady output Q w
    # (frequency response of the closed loop at 1 rad/s)
    Acl = aug.A_lin - aug.B @ g.L2
    G = aug.C @ np.linalg.solve(1j * np.eye(5) - Acl, aug.B)
    # w = [sin, cos] = Im/Re of e^{jt}[ -j, 1 ] ; u_ff phasor = N @ [-j, 1]
    y = G @ (N @ np.array([-1j, 1.0]))
    np.testing.assert_allclose(y, Q @ np.array([-1j, 1.0]), atol=1e-9)


def test_regulator_inconsistent_reference_raises(robot):
    g = nc.design_pole_placement(robot)
    S, _, _ = nc.sine_exosystem()
    with pytest.raises(ValueError, match='the regulator equations have no solution'):
        nc.design.regulator_feedforward(robot, g.L2, S, [[1.0, 0], [1.0, 0]])


def test_default_poles():
    p = default_poles(6, 3, 6, nreal=2)
    assert p.size == 6 and np.all(p.real < 0)
    assert np.sum(p.imag == 0) == 2
    assert default_poles(5, 1, 2, nreal=2).size == 5


def test_design_errors(robot):
    with pytest.raises(ValueError, match='poles must list 6 poles; received 2'):
        nc.design.place_joint_observer(robot, [-1, -2])
    with pytest.raises(ValueError, match='open left half plane'):
        nc.design.place_state_feedback(robot, [1, -2, -3, -4, -5])
    with pytest.raises(ValueError, match='Abar - Bbar L2 must be Hurwitz'):
        nc.design.fault_matching_gain(robot, [[0, 0, 0, 0, -5.0]])
    with pytest.raises(TypeError, match='unrecognized keywords: speed'):
        nc.design_pole_placement(robot, speed=3)
    with pytest.raises(ValueError, match='tau1 must be > 0'):
        nc.design_pole_placement(robot, tau1=-1)


def test_loop_margins_against_frequency_response(robot, pp_gains):
    """Delay margin from python-control's margin; check the loop gain at crossover is 1."""
    m = nc.design.loop_margins(robot, pp_gains)
    assert m['delay_margin_s'] > 0.1
    aug = robot.augmented()
    Aa, Ca = aug.joint_matrices(linearized=True)
    Lj = np.vstack([pp_gains.L, pp_gains.Gamma])
    Ba = np.vstack([aug.B, [[0.0]]])
    F = np.hstack([pp_gains.L2, pp_gains.L3])
    w = m['crossover_rad_s']
    s = 1j * w
    P = aug.C @ np.linalg.solve(s * np.eye(5) - aug.A_lin, aug.B)
    K = -F @ np.linalg.solve(s * np.eye(6) - (Aa - Ba @ F - Lj @ Ca), Lj)
    loop = -(K @ P)[0, 0]
    assert abs(loop) == pytest.approx(1.0, abs=1e-6)
    pm = (180 + np.degrees(np.angle(loop))) % 360
    assert pm == pytest.approx(m['phase_margin_deg'], abs=1e-4)
    with pytest.raises(ValueError, match='gains.K1 must be the identity'):
        nc.design.loop_margins(robot, dataclasses.replace(pp_gains, K1=np.array([[0.5]])))


def _pendulums():
    """Two spring-coupled pendulums with a torque on each (m = 2), from a ct.nlsys."""
    import control as ct

    def f(t, x, u, params):
        return np.array([x[1], -9.81 * np.sin(x[0]) - 0.5 * x[1] + 2 * (x[2] - x[0]) + u[0],
                         x[3], -9.81 * np.sin(x[2]) - 0.5 * x[3] + 2 * (x[0] - x[2]) + u[1]])
    sys = ct.nlsys(f, lambda t, x, u, p: x[[0, 2]], inputs=2, states=4, outputs=2,
                   name='pendulums')
    return nc.NCSModel.from_iosystem(sys, E=[[0], [1], [0], [1]], lam=2.0, region=0.5)


def _loop_frd(model, g, w):
    """L(jw) = -K(jw) P(jw), written from the design matrices (independent of design.py)."""
    aug = model.augmented()
    Aa, Ca = aug.joint_matrices(linearized=True)
    Lj = np.vstack([g.L, g.Gamma])
    Ba = np.vstack([aug.B, np.zeros((model.l, model.m))])
    F = np.hstack([g.L2, g.L3])
    nb, na = aug.nbar, Aa.shape[0]
    out = []
    for s in 1j * np.asarray(w):
        P = aug.C @ np.linalg.solve(s * np.eye(nb) - aug.A_lin, aug.B)
        K = -F @ np.linalg.solve(s * np.eye(na) - (Aa - Ba @ F - Lj @ Ca), Lj)
        out.append(-K @ P)
    return np.array(out)


def test_disk_margin_siso_against_sensitivity(robot, pp_gains):
    """SISO balanced disk margin = min over w of 1/|S - 1/2| (S = 1/(1 + L))."""
    w = np.logspace(-3, 3, 2000)
    res = nc.design.loop_margins(robot, pp_gains, omega=w)
    L = _loop_frd(robot, pp_gains, w)[:, 0, 0]
    want = np.min(1 / np.abs(1 / (1 + L) - 0.5))
    assert res['loop_at_a_time'][0]['disk_margin'] == pytest.approx(want, rel=1e-9)
    assert res['all_loops']['disk_margin'] == pytest.approx(want, rel=1e-9)
    assert res['gain_margin'] == res['loop_at_a_time'][0]['gain_margin']
    assert 'loop broken at the plant input' in res['reported']


def test_mimo_margins_on_a_two_input_plant():
    """Issue check: loop_margins works for m = 2.  Loop at a time: channel k's loop is
    1/S_kk - 1 (S = (I + L)^-1); all loops at once lies between the unstructured bound
    1/max sigma((S - T)/2) and the smallest loop-at-a-time disk margin."""
    model = _pendulums()
    g = nc.design_pole_placement(model, outputs=[0])
    w = np.logspace(-2, 2, 600)
    res = nc.design.loop_margins(model, g, omega=w)
    assert len(res['loop_at_a_time']) == 2
    L = _loop_frd(model, g, w)
    I2 = np.eye(2)
    S = np.linalg.inv(I2 + L)
    T = I2 - S
    for k in range(2):
        Lk = 1 / S[:, k, k] - 1
        want = np.min(1 / np.abs(1 / (1 + Lk) - 0.5))
        assert res['loop_at_a_time'][k]['disk_margin'] == pytest.approx(want, rel=1e-6)
    unstructured = 1 / np.max(np.linalg.norm((S - T) / 2, ord=2, axis=(1, 2)))
    dm = res['all_loops']['disk_margin']
    assert unstructured * (1 - 1e-6) <= dm
    assert dm <= min(r['disk_margin'] for r in res['loop_at_a_time']) * (1 + 1e-6)
    assert 'worst channel' in res['reported']
