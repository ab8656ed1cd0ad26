"""Each block linearized with control.linearize equals its design matrices."""
import control as ct
import numpy as np
import pytest
from control.exception import ControlArgument

import ncsftc_control as nc


def test_plant_linearization(robot):
    plant = nc.create_plant_iosystem(robot, disturbance=True, noise=True)
    lin = ct.linearize(plant, np.zeros(4), np.zeros(1 + 1 + 4 + 2))
    Jg = np.zeros((4, 4))
    Jg[3, 2] = -0.333
    np.testing.assert_allclose(lin.A, robot.A + Jg, atol=1e-7)
    np.testing.assert_allclose(lin.B, np.hstack([robot.B, robot.E, np.eye(4),
                                                 np.zeros((4, 2))]), atol=1e-7)
    np.testing.assert_allclose(lin.C, np.vstack([robot.C, robot.C]), atol=1e-9)
    np.testing.assert_allclose(lin.D[2:, 6:], np.eye(2), atol=1e-9)
    assert plant.input_labels[:2] == ['z[0]', 'f[0]']
    assert plant.output_labels == ['y[0]', 'y[1]', 'ym[0]', 'ym[1]']


def test_plant_sampled_is_rk4(robot):
    dt = 0.01
    plant = nc.create_plant_iosystem(robot, dt=dt)
    lin = ct.linearize(plant, np.zeros(4), np.zeros(2))
    A = robot.augmented().A_lin[:4, :4]
    M = sum(np.linalg.matrix_power(A * dt, k) / np.prod(range(1, k + 1))
            for k in range(5))
    np.testing.assert_allclose(lin.A, M, atol=1e-7)
    assert plant.dt == dt


def test_plant_reports_divergence(robot):
    plant = nc.create_plant_iosystem(robot, divergence_bound=10.0)
    with pytest.raises(nc.SimulationDivergedError, match=r'exceeds the divergence bound 10 .* at t = '):
        ct.input_output_response(plant, np.linspace(0, 10, 101),
                                 np.vstack([np.full(101, 50.0), np.zeros(101)]))


@pytest.mark.parametrize('dt', [0, 0.05])
def test_delay_linearization(robot, dt):
    model = nc.NCSModel(np.eye(2), np.ones((2, 2)), np.eye(2), np.ones((2, 1)),
                        lam=2.0)
    delay = nc.create_delay_iosystem(model, dt=dt)
    lin = ct.linearize(delay, np.zeros(2), np.zeros(2))
    if dt == 0:
        np.testing.assert_allclose(lin.A, -2 * np.eye(2))
        np.testing.assert_allclose(lin.B, 2 * np.eye(2))
    else:
        a = np.exp(-2 * dt)
        np.testing.assert_allclose(lin.A, a * np.eye(2), atol=1e-9)
        np.testing.assert_allclose(lin.B, (1 - a) * np.eye(2), atol=1e-9)
    np.testing.assert_allclose(lin.C, np.eye(2))
    np.testing.assert_allclose(lin.D, 0)
    # python-control's own transfer function of the filter
    tf = ct.ss2tf(ct.linearize(nc.create_delay_iosystem(robot), 0, 0))
    np.testing.assert_allclose(tf.num[0][0], [1.0])
    np.testing.assert_allclose(tf.den[0][0], [1.0, 1.0])


def test_learning_observer_continuous_linearization(robot, pp_gains):
    g = pp_gains
    aug = robot.augmented()
    obs = nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, g.tau1)
    lin = ct.linearize(obs, np.zeros(6), np.zeros(3))
    Gam = g.K2 / g.tau1
    A_ref = np.block([[aug.A_lin - g.L @ aug.C, aug.E],
                      [-Gam @ aug.C, np.zeros((1, 1))]])
    B_ref = np.block([[g.L, aug.B], [Gam, np.zeros((1, 1))]])
    np.testing.assert_allclose(lin.A, A_ref, atol=1e-6)
    np.testing.assert_allclose(lin.B, B_ref, atol=1e-9)
    np.testing.assert_allclose(lin.C, np.eye(6))
    assert obs.output_labels[-1] == 'fhat[0]'
    assert obs.input_labels == ['ym[0]', 'ym[1]', 'u[0]']


def _rk4_matrices(M, h):
    fact = [1, 1, 2, 6, 24]
    Phi = sum(np.linalg.matrix_power(h * M, k) / fact[k] for k in range(5))
    Psi = h * sum(np.linalg.matrix_power(h * M, k) / fact[k + 1] for k in range(4))
    return Phi, Psi


@pytest.mark.parametrize('N', [1, 3])
def test_learning_observer_sampled_recursion(robot, N):
    # x_hat(k+1) = Phi x_hat(k) + Psi (A_z x_hat(k) + E Z + L eps_k + B u), i.e. RK4 of the
    # observer with zhat (plant rows) and the residual held
    """Sampled observer equals the exact recursion Z_j = K1 Z_{j-1} + K2 eps_{j-1}."""
    h = 0.01
    aug = robot.augmented()
    rng = np.random.default_rng(1)
    L = rng.standard_normal((5, 2))
    K1 = np.array([[-0.48]])
    K2 = np.array([[0.032, 0.035]])
    obs = nc.create_learning_observer_iosystem(robot, L, K1, K2, N * h, dt=h)
    # independent linear reference (gbar linearized: small states keep sin exact to 1e-9):
    # zhat enters the plant rows held, the residual eps_k is held over the step
    Az = np.zeros((5, 5))
    Az[:4, 4:] = aug.A[:4, 4:]
    Phi, Psi = _rk4_matrices(aug.A_lin - Az, h)
    xh, Z, Zn = np.zeros(5), np.zeros(1), np.zeros(1)
    x = np.zeros(7)
    for k in range(12):
        ym = 1e-4 * rng.standard_normal(2)
        u = 1e-4 * rng.standard_normal(1)
        if k % N == 0:
            Zn = K1 @ Z + K2 @ (ym - aug.C @ xh)
        eps = ym - aug.C @ xh
        xh_next = Phi @ xh + Psi @ (Az @ xh + aug.E @ Z + L @ eps + aug.B @ u)
        Z = Zn if (k + 1) % N == 0 else Z
        xh = xh_next
        x = obs._rhs(k * h, x, np.concatenate([ym, u]))
        np.testing.assert_allclose(x[:5], xh, rtol=0, atol=1e-12)
        np.testing.assert_allclose(x[5:6], Z, rtol=0, atol=1e-15)


def test_learning_observer_errors(robot, pp_gains):
    g = pp_gains
    with pytest.raises(ValueError, match='K1 must be the identity in continuous time'):
        nc.create_learning_observer_iosystem(robot, g.L, [[-0.48]], g.K2, 0.01)
    with pytest.raises(ValueError, match=r'tau1 must be a positive integer multiple of dt=0.01; received tau1=0.015'):
        nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, 0.015, dt=0.01)
    with pytest.raises(ValueError, match=r'L must have shape \(5, 2\); received shape \(4, 2\)'):
        nc.create_learning_observer_iosystem(robot, g.L[:4], g.K1, g.K2, 0.01)
    with pytest.raises(ValueError, match=r'K2 must have shape \(1, 2\)'):
        nc.create_learning_observer_iosystem(robot, g.L, g.K1, [[1, 2, 3]], 0.01)
    with pytest.raises(ValueError, match='tau1 must be > 0'):
        nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, 0.0)
    with pytest.raises(ValueError, match='K1 must have finite entries'):
        nc.create_learning_observer_iosystem(robot, g.L, [[np.inf]], g.K2, 0.01)
    with pytest.raises(ValueError, match="innovation must be 'held' or 'continuous'; received 'mid'"):
        nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, 0.01, dt=0.01,
                                             innovation='mid')
    with pytest.raises(TypeError, match='unrecognized keywords: W'):
        nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, 0.01, W=1)
    with pytest.raises(TypeError, match='model must be an NCSModel'):
        nc.create_learning_observer_iosystem('robot', g.L, g.K1, g.K2, 0.01)


def test_ftc_linearization(robot, pp_gains):
    g = pp_gains
    D = np.array([[0.1, -0.2]])
    ftc = nc.create_ftc_iosystem(robot, g.L2, g.L3, D=D, feedforward=g.feedforward)
    lin = ct.linearize(ftc, [], np.zeros(5 + 1 + 2 + 2 + 2))
    D_ref = np.hstack([-g.L2, -g.L3, D, -D, g.feedforward])
    np.testing.assert_allclose(lin.D, D_ref, atol=1e-9)
    assert ftc.dt is None and ftc.nstates == 0
    assert ftc.output_labels == ['u[0]']


@pytest.mark.parametrize('n,m', [(2, 1), (4, 2), (6, 3)])
def test_bbar_pinv_vanishes_where_gbar_lives(n, m):
    """Why the FTC law has no -Bbar* gbar term (eq. (28), controllers.py).

    Bbar = [0; lam I] (eq. (9)) gives Bbar* = [0, I/lam] analytically, so
    Bbar* gbar = Bbar*[:, :n] g = 0 for any g.
    """
    rng = np.random.default_rng(n)
    lam = float(rng.uniform(0.5, 5))
    model = nc.NCSModel(rng.standard_normal((n, n)), rng.standard_normal((n, m)),
                        rng.standard_normal((2, n)), rng.standard_normal((n, 1)),
                        lam=lam)
    expected = np.hstack([np.zeros((m, n)), np.eye(m) / lam])
    np.testing.assert_allclose(np.linalg.pinv(model.augmented().B), expected,
                               atol=1e-12)


def test_ftc_errors(robot, pp_gains):
    g = pp_gains
    with pytest.raises(ValueError, match=r'L2 must have shape \(1, 5\); received shape \(1, 4\)'):
        nc.create_ftc_iosystem(robot, g.L2[:, :4], g.L3)
    with pytest.raises(ValueError, match=r'D must have shape \(1, 2\)'):
        nc.create_ftc_iosystem(robot, g.L2, g.L3, D=[[1, 2, 3]])
    with pytest.raises(ValueError, match=r'feedforward must have shape \(1, any\)'):
        nc.create_ftc_iosystem(robot, g.L2, g.L3, feedforward=np.ones((2, 2)))
    with pytest.raises(TypeError, match='unrecognized keywords: gain'):
        nc.create_ftc_iosystem(robot, g.L2, g.L3, gain=2)


def test_reference_default_and_general():
    ref = nc.create_reference_iosystem()
    for t in (0.0, 0.7, 12.3):
        np.testing.assert_allclose(ref.output(t, [], []),
                                   [np.sin(t), np.cos(t), np.sin(t), np.cos(t)],
                                   atol=1e-14)
    S = np.array([[0, 2.0], [-2.0, 0]])
    ref2 = nc.create_reference_iosystem(S, [[3.0, 0]], [0.0, 1.0])
    np.testing.assert_allclose(ref2.output(0.4, [], [])[0], 3 * np.sin(0.8), atol=1e-12)
    with pytest.raises(ValueError, match=r'Q must have shape \(any, 2\)'):
        nc.create_reference_iosystem(S, [[1.0, 0, 0]])
    with pytest.raises(ValueError, match='w0 must have length 2'):
        nc.create_reference_iosystem(S, [[1.0, 0]], [1.0])


def test_blocks_reject_bad_dt(robot):
    with pytest.raises(ValueError, match='dt must be >= 0; received -0.1'):
        nc.create_delay_iosystem(robot, dt=-0.1)
    with pytest.raises(ControlArgument, match='dt must be a real number'):
        nc.create_plant_iosystem(robot, dt='fast')
    with pytest.raises(ValueError, match='divergence_bound must be > 0'):
        nc.create_plant_iosystem(robot, divergence_bound=0)


def test_learning_observer_continuous_innovation(robot):
    """innovation='continuous': ym held, zhat and L C xhat inside the RK4 step."""
    h = 0.002
    aug = robot.augmented()
    rng = np.random.default_rng(2)
    L = rng.standard_normal((5, 2))
    obs = nc.create_learning_observer_iosystem(robot, L, np.eye(1), [[0.01, 0.02]], h, dt=h,
                                               innovation='continuous')
    Phi, Psi = _rk4_matrices(aug.A_lin - L @ aug.C, h)
    x = 1e-4 * rng.standard_normal(7)
    ym, u = 1e-4 * rng.standard_normal(2), 1e-4 * rng.standard_normal(1)
    xh = x[:5]
    want = Phi @ xh + Psi @ (aug.E @ x[5:6] + L @ ym + aug.B @ u)
    got = obs._rhs(0.0, x, np.concatenate([ym, u]))
    np.testing.assert_allclose(got[:5], want, rtol=0, atol=1e-12)


def test_sampled_observer_is_exact_for_the_sampled_plant(robot, pp_gains):
    """With the residual held, a correct estimate stays correct: zero bias for a constant fault."""
    dt = 0.01
    g = pp_gains
    plant = nc.create_plant_iosystem(robot, dt=dt)
    delay = nc.create_delay_iosystem(robot, dt=dt)
    obs = nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, g.tau1, dt=dt)
    sys = ct.interconnect([plant, delay, obs], inplist=['u[0]', 'f[0]'],
                          outlist=['y[0]', 'fhat[0]', 'xhat[0]'], check_unused=False)
    T = np.arange(0, 301) * dt
    U = np.vstack([np.sin(3 * T), np.full(T.size, 0.7)])
    # start the observer at the true state and the true fault
    resp = ct.input_output_response(sys, T, U, np.concatenate([np.zeros(10), [0.7, 0.7]]))
    # the only difference left: the delay block discretises z exactly, the observer's
    # zhat row by RK4, a relative error (lam dt)^5 / 120 ~ 1e-12 per step
    np.testing.assert_allclose(resp.outputs[1], 0.7, rtol=0, atol=1e-9)
    np.testing.assert_allclose(resp.outputs[2], resp.outputs[0], rtol=0, atol=1e-9)
    # the measurement-hold variant is biased by O(dt): the check above can fail
    obs_c = nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, g.tau1, dt=dt,
                                                 innovation='continuous')
    sys_c = ct.interconnect([plant, delay, obs_c], inplist=['u[0]', 'f[0]'],
                            outlist=['y[0]', 'fhat[0]', 'xhat[0]'], check_unused=False)
    resp_c = ct.input_output_response(sys_c, T, U, np.concatenate([np.zeros(10), [0.7, 0.7]]))
    assert np.max(np.abs(resp_c.outputs[1] - 0.7)) > 1e-4
