"""The interconnected loop against an independent single-function simulation."""
import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ncsftc_control as nc


def _case1(t):
    return 0.5 * (t >= 20) + 1.0 * (t >= 50)


def _rk4(f, x, h):
    k1 = f(x)
    k2 = f(x + h / 2 * k1)
    k3 = f(x + h / 2 * k2)
    k4 = f(x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def reference_sampled_loop(robot, g, dt, tau1, T):
    """Hand-written sampled loop: plant RK4 with z held, exact filter, observer RK4
    with zhat (in the plant rows) and the residual held."""
    A, B, C, E = robot.A, robot.B, robot.C, robot.E
    Bb = np.vstack([np.zeros((4, 1)), np.eye(1)])
    Eb = np.vstack([E, np.zeros((1, 1))])
    Cb = np.hstack([C, np.zeros((2, 1))])
    N = int(round(tau1 / dt))
    K2 = g.K2 * tau1 / g.tau1
    a = np.exp(-dt)
    x, z, xh = np.zeros(4), np.zeros(1), np.zeros(5)
    Z, Zn = np.zeros(1), np.zeros(1)
    ys, fh, us = [], [], []
    for k, t in enumerate(T):
        f = np.array([_case1(t)])
        w = np.array([np.sin(t), np.cos(t)])
        y = C @ x
        u = -g.L2 @ xh - g.L3 @ Z + g.D @ (y - w) + g.feedforward @ w
        ys.append(y), fh.append(Z.copy()), us.append(u)
        gx = (lambda xx: np.array([0, 0, 0, -0.333 * np.sin(xx[2])]))
        x_next = _rk4(lambda xx: A @ xx + gx(xx) + B @ z + E @ f, x, dt)
        z_next = a * z + (1 - a) * u
        if k % N == 0:
            Zn = g.K1 @ Z + K2 @ (y - Cb @ xh)

        eps = y - Cb @ xh       # residual sampled at t_k and held
        zh = xh[4:]             # zhat held in the plant rows, like the plant's z

        def obs_rhs(xx, Z=Z, u=u, eps=eps, zh=zh):
            xdot = np.concatenate([A @ xx[:4] + gx(xx[:4]) + B @ zh, -xx[4:]])
            return xdot + Bb @ u + Eb @ Z + g.L @ eps
        xh_next = _rk4(obs_rhs, xh, dt)
        Z = Zn if (k + 1) % N == 0 else Z
        x, z, xh = x_next, z_next, xh_next
    return np.array(ys).T, np.array(fh).T, np.array(us).T


@pytest.mark.parametrize('tau1', [0.01, 0.03])
def test_sampled_loop_equals_reference(robot, pp_gains, tau1):
    dt = 0.01
    T = np.arange(0, 2501) * dt    # 25 s: covers the fault step at 20 s
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains, dt=dt, tau1=tau1)
    resp = ct.input_output_response(clsys, T, 0, 0)
    y, fh, u = reference_sampled_loop(robot, pp_gains, dt, tau1, T)
    out = resp.outputs
    np.testing.assert_allclose(out[[clsys.find_output('y[0]'), clsys.find_output('y[1]')]],
                               y, rtol=0, atol=1e-8)
    np.testing.assert_allclose(out[clsys.find_output('fhat[0]')], fh[0], rtol=0, atol=1e-8)
    np.testing.assert_allclose(out[clsys.find_output('u[0]')], u[0], rtol=0, atol=1e-8)
    assert np.max(np.abs(fh[0][T >= 24])) > 0.3    # the fault was seen


def test_continuous_loop_equals_reference(robot, pp_gains):
    g = pp_gains
    A, B, C, E = robot.A, robot.B, robot.C, robot.E
    Ab = np.block([[A, B], [np.zeros((1, 4)), -np.eye(1)]])
    Bb = np.vstack([np.zeros((4, 1)), np.eye(1)])
    Eb = np.vstack([E, np.zeros((1, 1))])
    Cb = np.hstack([C, np.zeros((2, 1))])
    Gam = g.K2 / g.tau1

    def rhs(t, s):
        x, z, xh, Z = s[:4], s[4:5], s[5:10], s[10:11]
        w = np.array([np.sin(t), np.cos(t)])
        y = C @ x
        u = -g.L2 @ xh - g.L3 @ Z + g.feedforward @ w
        gx = np.array([0, 0, 0, -0.333 * np.sin(x[2])])
        gxh = np.array([0, 0, 0, -0.333 * np.sin(xh[2]), 0])
        eps = y - Cb @ xh
        return np.concatenate([A @ x + gx + B @ z + E @ [_case1(t)], -z + u,
                               Ab @ xh + gxh + Bb @ u + Eb @ Z + g.L @ eps, Gam @ eps])

    T = np.linspace(0, 25, 2501)
    opts = dict(method='RK45', rtol=1e-11, atol=1e-12, max_step=0.01)
    ref = solve_ivp(rhs, (0, 25), np.zeros(11), t_eval=T, **opts)
    clsys = nc.create_ncs_iosystem(robot, gains=g)
    resp = ct.input_output_response(clsys, T, 0, 0, solve_ivp_kwargs=opts)
    np.testing.assert_allclose(resp.states, ref.y, rtol=0, atol=1e-8)
    np.testing.assert_allclose(resp.outputs[clsys.find_output('fhat[0]')], ref.y[10],
                               rtol=0, atol=1e-8)


def test_default_loop_tracks_and_estimates(robot):
    """Issue check: default loop, ct.input_output_response(clsys, T, 0, 0)."""
    clsys = nc.create_ncs_iosystem(robot)
    assert clsys.ninputs == 0
    for lab in ('y[0]', 'y[1]', 'fhat[0]', 'f[0]', 'u[0]', 'xhat[0]', 'xhat[4]'):
        assert lab in clsys.output_labels
    T = np.linspace(0, 30, 3001)
    resp = ct.input_output_response(clsys, T, 0, 0)
    y0 = resp.outputs[clsys.find_output('y[0]')]
    fh = resp.outputs[clsys.find_output('fhat[0]')]
    sel = (T >= 5) & (T <= 20)
    assert np.sqrt(np.mean((y0[sel] - np.sin(T[sel])) ** 2)) < 0.05
    late = T >= 27
    assert np.all(np.abs(fh[late] - 0.5) <= 0.025)


def test_default_loop_linearizes_to_separated_eigs(robot, pp_gains):
    """Separation principle: loop eigenvalues = controller and joint observer eigenvalues."""
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains)
    lin = ct.linearize(clsys, 0, [])
    ev = list(np.linalg.eigvals(lin.A))
    want = np.concatenate([pp_gains.info['observer_poles'], pp_gains.info['controller_poles']])
    assert len(ev) == want.size
    for pole in want:                       # greedy matching (repeated poles)
        k = int(np.argmin(np.abs(np.array(ev) - pole)))
        assert abs(ev[k] - pole) < 1e-4, (pole, ev)
        ev.pop(k)


def test_swap_a_block(robot, pp_gains):
    """Any block can be replaced: a user-written (linear) delay filter gives the same loop."""
    lin_delay = ct.ss(-1.0, 1.0, 1.0, 0.0, inputs='u[0]', outputs='z[0]', states='z[0]',
                      name='delay')
    a = nc.create_ncs_iosystem(robot, gains=pp_gains, delay=lin_delay)
    b = nc.create_ncs_iosystem(robot, gains=pp_gains)
    T = np.linspace(0, 22, 221)
    ra = ct.input_output_response(a, T, 0, 0)
    rb = ct.input_output_response(b, T, 0, 0)
    np.testing.assert_allclose(ra.outputs, rb.outputs, atol=1e-6)


def test_noftc_loop_sets_L3_zero(robot, pp_gains):
    cl = nc.create_ncs_iosystem(robot, gains=pp_gains, compensation=False)
    ftc = [s for s in cl.syslist if s.name == 'ftc'][0]
    np.testing.assert_array_equal(ftc.params['ftc_L3'], 0)


def test_closed_loop_errors(robot, pp_gains):
    with pytest.raises(ValueError, match='blocks must share one timebase'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, dt=0.01,
                               delay=nc.create_delay_iosystem(robot))
    with pytest.raises(ValueError, match='tau1 must be a positive integer multiple of dt'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, dt=0.01, tau1=0.025)
    with pytest.raises(TypeError, match='gains must be a LoopGains; received dict'):
        nc.create_ncs_iosystem(robot, gains={})
    with pytest.raises(TypeError, match='observer must be a python-control system'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, observer=np.eye(2))
    with pytest.raises(TypeError, match='unrecognized keywords: horizon'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, horizon=3)
    with pytest.raises(TypeError, match='model must be an NCSModel'):
        nc.create_ncs_iosystem(None)


def test_divergence_is_reported(robot, pp_gains):
    import dataclasses
    bad = dataclasses.replace(pp_gains, L2=-pp_gains.L2)       # destabilising feedback
    clsys = nc.create_ncs_iosystem(robot, gains=bad, dt=0.01)
    with pytest.raises(nc.SimulationDivergedError, match=r'at t = \d'):
        ct.input_output_response(clsys, np.arange(0, 3001) * 0.01, 0, 0)


def test_choose_outputs(robot, pp_gains):
    cl = nc.create_ncs_iosystem(robot, gains=pp_gains, outputs=['y[0]', 'z[0]', 'w[1]'])
    assert cl.output_labels == ['y[0]', 'z[0]', 'w[1]']
    resp = ct.input_output_response(cl, np.linspace(0, 3, 31), 0, 0)
    np.testing.assert_allclose(resp.outputs[2], np.cos(np.linspace(0, 3, 31)), atol=1e-12)
    with pytest.raises(ValueError, match=r"outputs \['q\[0\]'\] are not signals of the loop"):
        nc.create_ncs_iosystem(robot, gains=pp_gains, outputs=['q[0]'])
    with pytest.raises(TypeError, match='outputs must be a list of signal names'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, outputs='y[0]')
