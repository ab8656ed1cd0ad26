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


# --------------------------------------------------------------------------
# The loop with inputs, against an independent linear closed loop.

def linear_loop(model, g, compensation=True):
    """The loop linearised at the origin, written by hand from the design matrices.

    States (x, z, xhat, Z); inputs (yd, f, d, v); outputs (y, fhat, u).
    The plant is x' = (A + dg/dx(0)) x + B z + E f + d, ym = C x + v; the
    filter z' = lam (u - z); the observer xhat' = (Abar + dgbar) xhat + Bbar u
    + Ebar Z + L (ym - Cbar xhat), Z' = (K2/tau1)(ym - Cbar xhat) (K1 = I);
    the law u = -L2 xhat - L3 Z - Bbar^+ dgbar xhat + D (ym - yd) + N Q^+ yd.
    """
    n, m, p, l = model.n, model.m, model.p, model.l
    nb = n + m
    Al = model.A + model.g_jacobian()
    Ab = np.block([[model.A, model.B], [np.zeros((m, n)), -model.lam * np.eye(m)]])
    Gb = np.zeros((nb, nb))
    Gb[:n, :n] = model.g_jacobian()
    Bb = np.vstack([np.zeros((n, m)), model.lam * np.eye(m)])
    Eb = np.vstack([model.E, np.zeros((m, l))])
    Cb = np.hstack([model.C, np.zeros((p, m))])
    L3 = g.L3 if compensation else 0 * g.L3
    Wy = np.linalg.pinv(g.Q)                       # w = Q^+ yd
    Gam = g.K2 / g.tau1
    # u = Kx x + Kxh xhat + KZ Z + Kyd yd + Kv v
    Kx, Kv = g.D @ model.C, g.D
    Kxh = -g.L2 - np.linalg.pinv(Bb) @ Gb
    KZ = -L3
    Kyd = -g.D + g.feedforward @ Wy
    N = n + m + nb + l
    A = np.zeros((N, N))
    B = np.zeros((N, p + l + n + p))
    ix, iz, ixh, iZ = slice(0, n), slice(n, n + m), slice(n + m, n + m + nb), slice(n + m + nb, N)
    iyd, i_f, i_d, iv = slice(0, p), slice(p, p + l), slice(p + l, p + l + n), slice(p + l + n, None)
    A[ix, ix], A[ix, iz], B[ix, i_f], B[ix, i_d] = Al, model.B, model.E, np.eye(n)
    # z' = lam (u - z)
    A[iz, iz] = -model.lam * np.eye(m)
    A[iz, ix], A[iz, ixh], A[iz, iZ] = model.lam * Kx, model.lam * Kxh, model.lam * KZ
    B[iz, iyd], B[iz, iv] = model.lam * Kyd, model.lam * Kv
    # observer
    A[ixh, ixh] = Ab + Gb - g.L @ Cb + Bb @ Kxh
    A[ixh, ix] = g.L @ model.C + Bb @ Kx
    A[ixh, iZ] = Eb + Bb @ KZ
    B[ixh, iyd], B[ixh, iv] = Bb @ Kyd, g.L + Bb @ Kv
    A[iZ, ix], A[iZ, ixh], B[iZ, iv] = Gam @ model.C, -Gam @ Cb, Gam
    C = np.zeros((p + l + m, N))
    D = np.zeros((p + l + m, B.shape[1]))
    C[:p, ix] = model.C
    C[p:p + l, iZ] = np.eye(l)
    C[p + l:, ix], C[p + l:, ixh], C[p + l:, iZ] = Kx, Kxh, KZ
    D[p + l:, iyd], D[p + l:, iv] = Kyd, Kv
    labels = ([f'yd[{i}]' for i in range(p)] + [f'f[{j}]' for j in range(l)]
              + [f'd[{i}]' for i in range(n)] + [f'v[{i}]' for i in range(p)])
    outs = ([f'y[{i}]' for i in range(p)] + [f'fhat[{j}]' for j in range(l)]
            + [f'u[{k}]' for k in range(m)])
    return ct.ss(A, B, C, D, inputs=labels, outputs=outs)


def random_model(n, m, p, l, seed, nonlinear=False):
    """A seeded random plant: stable-ish A, random B, C, E (and a small sin term)."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    B, C, E = (rng.standard_normal((n, m)), rng.standard_normal((p, n)),
               rng.standard_normal((n, l)))
    if not nonlinear:
        return nc.NCSModel(A, B, C, E, lam=2.0, name=f'rand{n}')
    k = 0.2

    def g(t, x):
        out = np.zeros(n)
        out[-1] = -k * np.sin(x[0])
        return out
    return nc.NCSModel(A, B, C, E, g=g, gamma=k, lam=2.0, name=f'rand{n}')


RANDOM_SIZES = [(3, 1, 2, 1, 1), (4, 2, 2, 1, 2), (6, 2, 3, 2, 3)]


def _sub(sys, inputs, outputs):
    """Rows/columns of a linear system by label."""
    return sys[[sys.output_labels.index(o) for o in outputs],
               [sys.input_labels.index(i) for i in inputs]]


def linearised(model):
    """The model with g replaced by its Jacobian at the origin (a linear plant)."""
    return nc.NCSModel(model.A + model.g_jacobian(), model.B, model.C, model.E,
                       lam=model.lam, name=model.name)


@pytest.mark.parametrize('group, labels', [('fault', ['f[0]']),
                                           ('reference', ['yd[0]', 'yd[1]'])])
def test_step_response_of_the_robot_loop(robot, pp_gains, group, labels):
    """Issue check: ct.step_response of the loop with inputs is what the linear loop predicts.

    Unit steps drive theta_1 to about 1 rad, where sin differs from its
    linearisation by 16 %, so this runs the robot's linearisation (g replaced
    by its Jacobian; the nonlinear robot is checked with small steps below).
    The signals the loop still generates are fed to the hand-written loop too:
    with inputs='fault' the reference [sin t, cos t]; with inputs='reference'
    the Case 1 fault, which is zero before 20 s.  ct.step_response integrates
    with solve_ivp's defaults (RK45, rtol 1e-3): tolerance 0.3 % of the peak.
    """
    outs = ['y[0]', 'y[1]', 'fhat[0]', 'u[0]']
    clsys = nc.create_ncs_iosystem(linearised(robot), gains=pp_gains, inputs=group,
                                   outputs=outs)
    assert clsys.input_labels == labels
    T = np.linspace(0, 8, 801)
    resp = ct.step_response(clsys, T)
    ref = _sub(linear_loop(robot, pp_gains), ['yd[0]', 'yd[1]', 'f[0]'], outs)
    for k, lab in enumerate(labels):
        U = np.zeros((3, T.size))
        if group == 'fault':
            U[0], U[1], U[2] = np.sin(T), np.cos(T), 1.0
        else:
            U[k] = 1.0
        want = ct.forced_response(ref, T, U).outputs
        peak = np.max(np.abs(want), axis=-1, keepdims=True)
        assert np.all(np.abs(resp.outputs[:, k, :] - want) <= 3e-3 * peak + 1e-7), lab
        assert np.max(peak) > 0.5                    # the step does something


@pytest.mark.parametrize('group', ['fault', 'reference'])
def test_small_steps_of_the_nonlinear_robot(robot, pp_gains, group):
    """The nonlinear robot's loop, steps of 1e-3 from rest: the linear loop's step
    response times 1e-3, up to the sin term's cubic remainder (tight solver)."""
    outs = ['y[0]', 'y[1]', 'fhat[0]', 'u[0]']
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains, inputs=['reference', 'fault'],
                                   outputs=outs)
    T = np.linspace(0, 8, 801)
    U = np.zeros((3, T.size))
    U[2 if group == 'fault' else 0] = 1e-3
    opts = dict(rtol=1e-10, atol=1e-14)
    got = ct.input_output_response(clsys, T, U, 0, solve_ivp_kwargs=opts).outputs
    want = ct.input_output_response(linear_loop(robot, pp_gains)[
        [0, 1, 2, 3], [0, 1, 2]], T, U, 0, solve_ivp_kwargs=opts).outputs
    scale = np.max(np.abs(want))
    assert scale > 5e-4
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-6 * scale)


@pytest.mark.parametrize('n, m, p, l, seed', RANDOM_SIZES)
def test_random_linear_loops_match_the_hand_written_loop(n, m, p, l, seed):
    """Linear random plants: the loop with every exogenous input exposed is the
    hand-written linear loop (tight solver, all inputs driven at once)."""
    model = random_model(n, m, p, l, seed)
    # reference Yd = Q w with a random full-rank Q (so w = Q^+ Yd), tracking y[0]
    S, _, _ = nc.sine_exosystem()
    Q = np.random.default_rng(seed).standard_normal((p, 2))
    g = nc.design_pole_placement(model, S=S, Q=Q, outputs=[0])
    clsys = nc.create_ncs_iosystem(model, gains=g, inputs=['reference', 'fault',
                                                           'disturbance', 'noise'],
                                   outputs=[f'y[{i}]' for i in range(p)]
                                   + [f'fhat[{j}]' for j in range(l)]
                                   + [f'u[{k}]' for k in range(m)])
    ref = linear_loop(model, g)
    assert clsys.input_labels == ref.input_labels
    # every input stepped at once, random heights (a constant U: python-control's
    # linear interpolation of U is then exact and adds no kinks for the solver)
    T = np.linspace(0, 4, 401)
    U = np.random.default_rng(seed).uniform(-1, 1, (clsys.ninputs, 1)) * np.ones(T.size)
    opts = dict(method='DOP853', rtol=1e-10, atol=1e-12)
    got = ct.input_output_response(clsys, T, U, 0, solve_ivp_kwargs=opts)
    want = ct.input_output_response(ref, T, U, 0, solve_ivp_kwargs=opts)
    # u multiplies the state error by the gains (|L2| up to ~1e2 on these plants)
    scale = np.max(np.abs(want.outputs))
    np.testing.assert_allclose(got.outputs, want.outputs, rtol=0, atol=1e-8 * scale)
    # and the linearisation is the same system (compare frequency responses)
    lin = ct.linearize(clsys, 0, 0)
    w = np.array([0.1, 1.0, 10.0])
    np.testing.assert_allclose(lin(1j * w), ref(1j * w), rtol=1e-5, atol=1e-7)


@pytest.mark.parametrize('compensation', [True, False])
def test_bode_from_fault_to_tracking_error(robot, pp_gains, compensation):
    """ct.linearize of the loop with the fault exposed: frequency response from f to
    theta_m - sin t equals the hand-written linear loop's, with and without L3."""
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains, inputs='fault', outputs=['y[0]'],
                                   compensation=compensation)
    lin = ct.linearize(clsys, 0, 0)
    ref = _sub(linear_loop(robot, pp_gains, compensation), ['f[0]'], ['y[0]'])
    w = np.logspace(-2, 2, 9)
    got = ct.frequency_response(lin, w)
    want = ct.frequency_response(ref, w)
    np.testing.assert_allclose(got.complex, want.complex, rtol=1e-6, atol=1e-9)
    dc = abs(ct.dcgain(lin))
    # with L3 from the DC matching condition a constant fault is cancelled at y[0]
    assert (dc < 1e-3) if compensation else (dc > 0.1)


def test_exposed_reference_reproduces_the_internal_generator(robot, pp_gains):
    """Feeding yd = [sin t, cos t] from outside gives the default loop's run
    (w = Q^+ yd = yd); the difference is python-control's linear interpolation of U."""
    T = np.linspace(0, 10, 1001)
    inner = nc.create_ncs_iosystem(robot, gains=pp_gains, scenario='nofault',
                                   outputs=['y[0]', 'u[0]'])
    outer = nc.create_ncs_iosystem(robot, gains=pp_gains, scenario='nofault',
                                   inputs='yd[{i}]', outputs=['y[0]', 'u[0]'])
    opts = dict(rtol=1e-9, atol=1e-11, max_step=0.01)
    a = ct.input_output_response(inner, T, 0, 0, solve_ivp_kwargs=opts)
    b = ct.input_output_response(outer, T, [np.sin(T), np.cos(T)], 0, solve_ivp_kwargs=opts)
    # interpolation error of sin over a 0.01 s step: <= 0.01^2 / 8
    np.testing.assert_allclose(b.outputs, a.outputs, rtol=0, atol=1e-4)


def test_loop_has_no_unused_signals(robot, pp_gains):
    """interconnect runs with check_unused=True and stays silent on the standard loop."""
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        for inputs in (None, 'fault', ['reference', 'disturbance', 'noise']):
            nc.create_ncs_iosystem(robot, gains=pp_gains, inputs=inputs)


def test_misnamed_blocks_raise(robot, pp_gains):
    """Issue check: a replacement block whose names match nothing raises."""
    g = pp_gains
    obs = nc.create_learning_observer_iosystem(robot, g.L, g.K1, g.K2, g.tau1,
                                               inputs=['meas[0]', 'meas[1]', 'u[0]'])
    with pytest.raises(ValueError, match=r"observer input 'meas\[0\]' matches no signal of "
                                         r"the loop \(did you mean 'ym\[0\]'"):
        nc.create_ncs_iosystem(robot, gains=g, observer=obs)
    ctrl = nc.create_ftc_iosystem(robot, g.L2, g.L3, feedforward=g.feedforward,
                                  outputs='torque[{i}]')
    with pytest.raises(ValueError, match=r"ftc output 'torque\[0\]' connects to no block "
                                         r"of the loop \(did you mean 'u\[0\]'"):
        nc.create_ncs_iosystem(robot, gains=g, controller=ctrl)
    twin = nc.create_delay_iosystem(robot, outputs=['u[0]'], states=['q[0]'], inputs='z[0]')
    with pytest.raises(ValueError, match=r"signal 'u\[0\]' is an output of both 'delay' and "
                                         r"'ftc'|signal 'u\[0\]' is an output of both"):
        nc.create_ncs_iosystem(robot, gains=g, delay=twin)


def test_exogenous_sizes_are_checked(robot, pp_gains):
    with pytest.raises(ValueError, match=r'disturbance must give 4 values per time .*received 2'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, disturbance=lambda t: np.zeros(2))
    with pytest.raises(ValueError, match=r'noise must give 2 values per time .*received 3'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, noise=lambda t: np.zeros(3))
    with pytest.raises(ValueError, match='fault must give 1 profiles'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, fault=[nc.Step(1, 1), nc.Step(2, 1)])
    short = nc.create_fault_iosystem(1, 'case1', disturbance=lambda t: np.zeros(2))
    with pytest.raises(ValueError, match=r"robot input 'd\[2\]' matches no signal"):
        nc.create_ncs_iosystem(robot, gains=pp_gains, exogenous=short)


def test_inputs_argument_errors(robot, pp_gains):
    with pytest.raises(ValueError, match=r"inputs: 'q\[0\]' \(from 'q\[0\]'\) is not an "
                                         r"exogenous signal"):
        nc.create_ncs_iosystem(robot, gains=pp_gains, inputs='q[0]')
    with pytest.raises(ValueError, match=r"inputs: 'f\[1\]' .* is not an exogenous signal"):
        nc.create_ncs_iosystem(robot, gains=pp_gains, inputs=['f[1]'])
    with pytest.raises(ValueError, match=r'inputs must expose the whole reference'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, inputs='yd[0]')
    with pytest.raises(TypeError, match='inputs must be a str or a list of str'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, inputs=3)
    with pytest.raises(ValueError, match='reference= and inputs exposing the reference'):
        nc.create_ncs_iosystem(robot, gains=pp_gains, inputs='reference',
                               reference=nc.create_reference_iosystem())
    cl = nc.create_ncs_iosystem(robot, gains=pp_gains, inputs=['v[{i}]', 'f[0]', 'v[1]'])
    assert cl.input_labels == ['v[0]', 'v[1]', 'f[0]']
