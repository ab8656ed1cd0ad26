"""The [24]-style baseline: adaptive fault-estimation observer and PI law."""
import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ncsftc_control as nc
from ncsftc_control.blocks.controllers import create_pi_ftc_iosystem
from ncsftc_control.blocks.observers import create_adaptive_observer_iosystem
from ncsftc_control.design.baseline import (
    adaptive_joint_matrix,
    certify_adaptive_observer,
    design_adaptive_observer,
    design_pi_tracking,
)
from ncsftc_control.loop.simulation import simulate, time_vector


@pytest.fixture(scope='module')
def aobs(robot):
    return design_adaptive_observer(robot)


@pytest.fixture(scope='module')
def pig(robot):
    return design_pi_tracking(robot)


# -- adaptive observer block ------------------------------------------------

def test_adaptive_observer_linearization(robot, aobs):
    aug = robot.augmented()
    obs = create_adaptive_observer_iosystem(robot, aobs.L, aobs.Gamma, aobs.F,
                                            aobs.sigma)
    lin = ct.linearize(obs, np.zeros(6), np.zeros(3))
    GF = aobs.Gamma @ aobs.F
    A, B, C, E, L = aug.A_lin, aug.B, aug.C, aug.E, aobs.L
    # xhat' = A xh + B u + E (eta + GF (y - C xh)) + L (y - C xh)
    # eta'  = sigma GF (y - C xh);   fhat = eta + GF (y - C xh)
    A_ref = np.block([[A - (L + E @ GF) @ C, E],
                      [-aobs.sigma * GF @ C, np.zeros((1, 1))]])
    B_ref = np.block([[L + E @ GF, B], [aobs.sigma * GF, np.zeros((1, 1))]])
    C_ref = np.block([[np.eye(5), np.zeros((5, 1))], [-GF @ C, np.eye(1)]])
    D_ref = np.block([[np.zeros((5, 3))], [GF, np.zeros((1, 1))]])
    np.testing.assert_allclose(lin.A, A_ref, atol=1e-6)
    np.testing.assert_allclose(lin.B, B_ref, atol=1e-6)
    np.testing.assert_allclose(lin.C, C_ref, atol=1e-9)
    np.testing.assert_allclose(lin.D, D_ref, atol=1e-9)
    assert obs.input_labels == ['ym[0]', 'ym[1]', 'u[0]']
    assert obs.output_labels[-1] == 'fhat[0]'
    assert obs.state_labels[-1] == 'eta[0]'


def test_adaptive_observer_sampled_is_rk4(robot, aobs):
    dt = 0.005
    cont = ct.linearize(create_adaptive_observer_iosystem(
        robot, aobs.L, aobs.Gamma, aobs.F, aobs.sigma), np.zeros(6), np.zeros(3))
    samp = ct.linearize(create_adaptive_observer_iosystem(
        robot, aobs.L, aobs.Gamma, aobs.F, aobs.sigma, dt=dt),
        np.zeros(6), np.zeros(3))
    Ad = cont.A * dt
    M = sum(np.linalg.matrix_power(Ad, k) / np.prod(range(1, k + 1))
            for k in range(5))
    np.testing.assert_allclose(samp.A, M, atol=1e-6)
    assert samp.dt == dt


@pytest.mark.parametrize('kw, exc, match', [
    ({'Gamma': [[-1.0]]}, ValueError, 'Gamma must be symmetric positive definite'),
    ({'sigma': 0.0}, ValueError, r'sigma must be > 0; received 0.0'),
    ({'L': np.zeros((4, 2))}, ValueError, r'L must have shape \(5, 2\); received shape \(4, 2\)'),
    ({'F': [[1.0, 2.0, 3.0]]}, ValueError, r'F must have shape \(1, 2\)'),
    ({'dt': True}, TypeError, r'dt must be 0 \(continuous time\) or a sample time > 0; received the boolean True'),
    ({'outputs': ['a', 'b']}, ValueError, 'outputs must list 6 labels'),
    ({'bogus': 1}, TypeError, 'unrecognized keywords: bogus'),
])
def test_adaptive_observer_errors(robot, kw, exc, match):
    args = {'L': np.zeros((5, 2)), 'Gamma': [[1.0]], 'F': [[0.0, 1.0]],
            'sigma': 1.0}
    args.update(kw)
    with pytest.raises(exc, match=match):
        create_adaptive_observer_iosystem(robot, **args)


def test_adaptive_observer_rejects_non_model():
    with pytest.raises(TypeError, match='model must be an NCSModel; received dict'):
        create_adaptive_observer_iosystem({}, np.zeros((5, 2)), [[1.0]],
                                          [[0.0, 1.0]], 1.0)


# -- adaptive observer design -------------------------------------------------

def test_adaptive_design_joint_matrix_and_certificate(robot, aobs):
    aug = robot.augmented()
    Kp = aobs.Gamma @ aobs.F
    np.testing.assert_allclose(aobs.Kp, Kp)
    # independent joint error matrix, written from the error equations
    AL = aug.A_lin - aobs.L @ aug.C
    J = np.zeros((6, 6))
    J[:5, :5] = AL
    J[:5, 5:] = aug.E
    J[5:, :5] = -Kp @ aug.C @ AL - aobs.sigma * Kp @ aug.C
    J[5:, 5:] = -Kp @ aug.C @ aug.E
    np.testing.assert_allclose(adaptive_joint_matrix(robot, aobs.L, Kp,
                                                     aobs.sigma), J)
    eig = np.linalg.eigvals(J)
    # independent of that formula: the linearised observer block closed on
    # the linearised plant with a constant fault, states (x, f, xhat, eta);
    # in the coordinates (x, f, e, f - fhat) the loop is block triangular,
    # so its eigenvalues are those of Abar_lin, 0 (the fault) and J
    lin = ct.linearize(create_adaptive_observer_iosystem(
        robot, aobs.L, aobs.Gamma, aobs.F, aobs.sigma),
        np.zeros(6), np.zeros(3))
    Bo_y = lin.B[:, :2]             # observer inputs [ym; u], u = 0
    loop = np.block([
        [aug.A_lin, aug.E, np.zeros((5, 6))],
        [np.zeros((1, 6)), np.zeros((1, 6))],
        [Bo_y @ aug.C, np.zeros((6, 1)), lin.A]])
    want = np.concatenate([np.linalg.eigvals(aug.A_lin), [0.0], eig])
    np.testing.assert_allclose(
        np.sort_complex(np.round(np.linalg.eigvals(loop), 5)),
        np.sort_complex(np.round(want, 5)), atol=1e-4)
    assert eig.real.max() == pytest.approx(aobs.info['spectral_abscissa'],
                                           abs=1e-9)
    assert eig.real.max() < -0.5
    # the returned Lyapunov matrix certifies the returned decay rate
    P, alpha = aobs.info['P'], aobs.info['alpha']
    assert 0.5 * -eig.real.max() < alpha <= -eig.real.max() + 1e-9
    assert np.linalg.eigvalsh(P).min() > 0
    lyap = P @ J + J.T @ P + 2 * alpha * P
    assert np.linalg.eigvalsh((lyap + lyap.T) / 2).max() < 0
    # the Lipschitz (S-procedure) certificate, with g's one row and one
    # state selected: it holds, at a smaller rate than the linearized one,
    # and its P proves it on the nonlinear error (J on Abar, the S-procedure
    # block with |phi| <= gamma |x3 - xhat3|, phi entering row 4 of e and,
    # through -Kp Cbar, the fault error)
    assert aobs.info['lipschitz_certified'] is True
    a_g, Pg = aobs.info['alpha_lipschitz'], aobs.info['P_lipschitz']
    assert 0 < a_g < aobs.info['alpha']
    J0 = adaptive_joint_matrix(robot, aobs.L, Kp, aobs.sigma,
                               linearized=False)
    Bg = np.zeros((5, 1))
    Bg[3, 0] = 1.0
    Bphi = np.vstack([Bg, -Kp @ aug.C @ Bg])
    Hj = np.zeros((1, 6))
    Hj[0, 2] = 1.0
    nu = aobs.info['nu_lipschitz']
    lmi = np.block([
        [Pg @ J0 + J0.T @ Pg + 2 * a_g * Pg + nu * 0.333 ** 2 * Hj.T @ Hj,
         Pg @ Bphi], [Bphi.T @ Pg, -nu * np.eye(1)]])
    assert np.linalg.eigvalsh((lmi + lmi.T) / 2).max() < 0
    np.testing.assert_allclose(np.linalg.eigvalsh(aobs.Gamma), [np.linalg.norm(Kp)])


def test_adaptive_certificate_rejects_too_fast_rate(robot, aobs):
    rate = -aobs.info['spectral_abscissa']
    assert certify_adaptive_observer(robot, aobs.L, aobs.Kp, aobs.sigma,
                                     1.05 * rate, lipschitz=False) is None


def test_adaptive_design_errors(robot):
    with pytest.raises(ValueError, match=r'observer_poles must have 5 entries; received shape \(3,\)'):
        design_adaptive_observer(robot, observer_poles=[-1, -2, -3])
    with pytest.raises(ValueError, match='observer_poles must lie in the open left half-plane'):
        design_adaptive_observer(robot, observer_poles=[1, -2, -3, -4, -5])
    with pytest.raises(ValueError, match=r'sigma must be > 0; received -1'):
        design_adaptive_observer(robot, sigma=-1)
    with pytest.raises(TypeError, match='unrecognized keywords: foo'):
        design_adaptive_observer(robot, foo=1)
    with pytest.raises(TypeError, match='model must be an NCSModel'):
        design_adaptive_observer('robot')


# -- PI law -------------------------------------------------------------------

def test_pi_law_linearization(robot, pig):
    pi = create_pi_ftc_iosystem(robot, pig.Kp, pig.Ki, pig.L3,
                                feedforward=pig.feedforward)
    lin = ct.linearize(pi, np.zeros(1), np.zeros(12))
    # inputs: xhat(5) fhat(1) ym(2) yd(2) w(2)
    B_ref = np.zeros((1, 12))
    B_ref[0, 6], B_ref[0, 8] = 1.0, -1.0
    D_ref = np.hstack([-pig.Kp, -pig.L3, np.zeros((1, 4)), pig.feedforward])
    np.testing.assert_allclose(lin.A, [[0.0]], atol=1e-9)
    np.testing.assert_allclose(lin.B, B_ref, atol=1e-9)
    np.testing.assert_allclose(lin.C, -pig.Ki, atol=1e-9)
    np.testing.assert_allclose(lin.D, D_ref, atol=1e-9)
    assert pi.input_labels == nc.create_ftc_iosystem(
        robot, pig.Kp, pig.L3, feedforward=pig.feedforward).input_labels
    assert pi.output_labels == ['u[0]'] and pi.state_labels == ['q[0]']


def test_pi_design_places_poles(robot, pig):
    aug = robot.augmented()
    Acl = np.block([[aug.A_lin - aug.B @ pig.Kp, -aug.B @ pig.Ki],
                    [aug.C[:1], np.zeros((1, 1))]])
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(Acl)),
                               np.sort_complex(pig.poles), atol=1e-6)
    # input-matched fault compensation: B L3 = E for the robot
    np.testing.assert_allclose(robot.B @ pig.L3, robot.E, atol=1e-12)


def test_pi_errors(robot, pig):
    with pytest.raises(ValueError, match=r'tracked must list output indices in \[0, 2\); received \[2\]'):
        create_pi_ftc_iosystem(robot, pig.Kp, pig.Ki, pig.L3, tracked=[2])
    with pytest.raises(ValueError, match=r'Ki must have shape \(1, 2\); received shape \(1, 1\)'):
        create_pi_ftc_iosystem(robot, pig.Kp, pig.Ki, pig.L3, tracked=[0, 1])
    with pytest.raises(ValueError, match=r'dt must be 0 \(continuous time\) or a sample time > 0 for the PI law block'):
        create_pi_ftc_iosystem(robot, pig.Kp, pig.Ki, pig.L3, dt=None)
    with pytest.raises(TypeError, match='unrecognized keywords: gain'):
        create_pi_ftc_iosystem(robot, pig.Kp, pig.Ki, pig.L3, gain=1)
    with pytest.raises(ValueError, match=r'tracked must list output indices in \[0, 2\); received \(5,\)'):
        design_pi_tracking(robot, tracked=(5,))


# -- closed loop against an independent simulation ---------------------------

def _reference_rhs(robot, aobs, pig):
    """The whole baseline loop written as one function (no python-control)."""
    A, B, E, lam = robot.A, robot.B[:, 0], robot.E[:, 0], robot.lam
    aug = robot.augmented()
    Ab, Bb, Eb, Cb = aug.A, aug.B[:, 0], aug.E[:, 0], aug.C
    GF = (aobs.Gamma @ aobs.F)[0]
    Kp, Ki, L3, N = pig.Kp[0], pig.Ki[0, 0], pig.L3[0, 0], pig.feedforward[0]

    def rhs(t, s, f):
        x, z, xh, eta, q = s[:4], s[4], s[5:10], s[10], s[11]
        w = np.array([np.sin(t), np.cos(t)])
        y = x[:2]
        ey = y - Cb @ xh
        fh = eta + GF @ ey
        u = -Kp @ xh - Ki * q - L3 * fh + N @ w
        gx = np.array([0, 0, 0, -0.333 * np.sin(x[2])])
        gxh = np.array([0, 0, 0, -0.333 * np.sin(xh[2]), 0])
        dx = A @ x + gx + B * z + E * f
        dz = -lam * z + lam * u
        dxh = Ab @ xh + gxh + Bb * u + Eb * fh + aobs.L @ ey
        return np.concatenate([dx, [dz], dxh, [aobs.sigma * GF @ ey],
                               [y[0] - w[0]]])
    return rhs


def test_baseline_loop_matches_independent_simulation(robot, aobs, pig):
    obs = create_adaptive_observer_iosystem(robot, aobs.L, aobs.Gamma, aobs.F,
                                            aobs.sigma)
    ctl = create_pi_ftc_iosystem(robot, pig.Kp, pig.Ki, pig.L3,
                                 feedforward=pig.feedforward)
    clsys = nc.create_ncs_iosystem(robot, gains=nc.design_pole_placement(robot),
                                   scenario='case1', observer=obs,
                                   controller=ctl)
    T = time_vector(26.0, 0.01)
    resp = simulate(clsys, T, solve_ivp_kwargs={'rtol': 1e-9, 'atol': 1e-10,
                                                'max_step': 0.01})
    labels = resp.output_labels
    y0 = resp.outputs[labels.index('y[0]')]
    fhat = resp.outputs[labels.index('fhat[0]')]

    rhs = _reference_rhs(robot, aobs, pig)
    s0 = np.zeros(12)
    t1, t2 = T[T < 20.0], T[T >= 20.0]
    opts = {'rtol': 1e-10, 'atol': 1e-12, 'method': 'DOP853'}
    seg1 = solve_ivp(rhs, (0.0, 20.0), s0, args=(0.0,), dense_output=True,
                     **opts)
    seg2 = solve_ivp(rhs, (20.0, 26.0), seg1.sol(20.0), t_eval=t2,
                     args=(0.5,), **opts)
    ref = np.hstack([seg1.sol(t1), seg2.y])
    GF = (aobs.Gamma @ aobs.F)[0]
    fhat_ref = ref[10] + GF @ (ref[:2] - ref[5:7])
    np.testing.assert_allclose(y0, ref[0], atol=2e-4)
    # the estimate jumps at the step (direct feedthrough); compare away from it
    away = np.abs(T - 20.0) > 0.05
    np.testing.assert_allclose(fhat[away], fhat_ref[away], atol=2e-3)
    assert abs(fhat[-1] - 0.5) < 0.05
