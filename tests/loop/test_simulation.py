"""nc.simulate and LoopEvaluator: identical to python-control, accurate against a tight reference."""
import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from test_closedloop import RANDOM_SIZES, random_model

import ncsftc_control as nc
from ncsftc_control import _compat
from ncsftc_control.loop.evaluator import LoopEvaluator
from ncsftc_control.loop.simulation import exogenous_breaks


def _loops(robot, pp_gains):
    """Loops of several shapes: default, disturbed with noise, inputs exposed,
    an ss block, the adaptive/PI baseline (feedthrough in the observer)."""
    from ncsftc_control.studies.reproduce import baseline_blocks
    loops = {
        'default': nc.create_ncs_iosystem(robot, gains=pp_gains),
        'disturbed': nc.create_ncs_iosystem(robot, gains=pp_gains,
                                            scenario='case2-disturbed'),
        'inputs': nc.create_ncs_iosystem(robot, gains=pp_gains,
                                         inputs=['reference', 'fault', 'noise']),
        'ss-delay': nc.create_ncs_iosystem(
            robot, gains=pp_gains, delay=ct.ss(-1.0, 1.0, 1.0, 0.0, inputs='u[0]',
                                               outputs='z[0]', states='z[0]', name='delay')),
    }
    obs, ctl = baseline_blocks(robot)
    loops['adaptive-pi'] = nc.create_ncs_iosystem(robot, gains=pp_gains, observer=obs,
                                                  controller=ctl)
    return loops


def test_evaluator_is_bitwise_python_control(robot, pp_gains, rng):
    """Right-hand side and outputs equal python-control's own (``_rhs``/``_out``) bit for bit."""
    for name, cl in _loops(robot, pp_gains).items():
        _compat.update_params(cl, {})
        ev = LoopEvaluator(cl)
        for _ in range(5):
            x = rng.standard_normal(cl.nstates)
            u = rng.standard_normal(cl.ninputs)
            t = float(rng.uniform(0, 100))
            assert np.array_equal(ev.rhs(t, x, u), _compat.rhs(cl)(t, x, u)), name
            assert np.array_equal(ev.output(t, x, u), _compat.out(cl)(t, x, u)), name


@pytest.mark.parametrize('n, m, p, l, seed', RANDOM_SIZES)
def test_evaluator_on_random_plants(n, m, p, l, seed):
    model = random_model(n, m, p, l, seed, nonlinear=True)
    S, _, _ = nc.sine_exosystem()
    Q = np.random.default_rng(seed).standard_normal((p, 2))
    g = nc.design_pole_placement(model, S=S, Q=Q, outputs=[0])
    cl = nc.create_ncs_iosystem(model, gains=g, inputs=['disturbance', 'noise'])
    _compat.update_params(cl, {})
    ev = LoopEvaluator(cl)
    rng = np.random.default_rng(seed)
    for _ in range(5):
        x, u = rng.standard_normal(cl.nstates), rng.standard_normal(cl.ninputs)
        assert np.array_equal(ev.rhs(1.5, x, u), _compat.rhs(cl)(1.5, x, u))
        assert np.array_equal(ev.output(1.5, x, u), _compat.out(cl)(1.5, x, u))
    # the controller has direct feedthrough from xhat and fhat; the plant from v
    assert ev.order.index('observer') < ev.order.index('ftc')
    assert ev.feedthrough[model.name] == list(range(m + l + n, m + l + n + p))


def test_one_piece_is_python_control(robot, pp_gains):
    """simulate(breaks=False) is ct.input_output_response with the same settings."""
    T = np.linspace(0, 5, 501)
    opts = dict(nc.loop.simulation.SOLVER_DEFAULTS)
    for cl, U in ((nc.create_ncs_iosystem(robot, gains=pp_gains), 0),
                  (nc.create_ncs_iosystem(robot, gains=pp_gains, inputs='fault'),
                   0.3 * (T > 1.234))):
        a = nc.simulate(cl, T, U=U, breaks=False)
        b = ct.input_output_response(cl, T, U, 0, solve_ivp_kwargs=opts)
        assert np.array_equal(a.states, b.states)
        assert np.array_equal(a.outputs, b.outputs)


def test_pieces_are_python_control_pieces(robot, pp_gains):
    """Integrated in pieces, the fast path equals python-control run piece by piece."""
    T = np.linspace(0, 25, 2501)
    cl = nc.create_ncs_iosystem(robot, gains=pp_gains)
    a = nc.simulate(cl, T)
    b = nc.simulate(cl, T, engine='python-control')
    assert np.array_equal(a.states, b.states)
    assert np.array_equal(a.outputs, b.outputs)


def test_sampled_is_python_control(robot, pp_gains):
    Ts = np.arange(0, 501) * 0.01
    cl = nc.create_ncs_iosystem(robot, gains=pp_gains, dt=0.01)
    a = nc.simulate(cl, Ts)
    b = ct.input_output_response(cl, Ts, 0, 0)
    assert np.array_equal(a.outputs, b.outputs)
    assert np.array_equal(a.states, b.states)


def test_accuracy_against_a_tight_reference(robot, pp_gains):
    """The Case 1 run with simulate's defaults is within 1e-6 of the hand-written loop
    integrated in pieces by DOP853 at rtol 1e-12 (the reference of the benchmark)."""
    g = pp_gains
    A, B, C, E = robot.A, robot.B, robot.C, robot.E
    aug = robot.augmented()
    Ab, Bb, Eb, Cb = aug.A, aug.B, aug.E, aug.C
    Gam = g.K2 / g.tau1

    def rhs(t, s):
        x, z, xh, Z = s[:4], s[4:5], s[5:10], s[10:11]
        w = np.array([np.sin(t), np.cos(t)])
        f = 0.5 * (t >= 20) + 1.0 * (t >= 50)
        y = C @ x
        u = -g.L2 @ xh - g.L3 @ Z + g.feedforward @ w
        eps = y - Cb @ xh
        gx = np.array([0, 0, 0, -0.333 * np.sin(x[2])])
        gxh = np.array([0, 0, 0, -0.333 * np.sin(xh[2]), 0])
        return np.concatenate([A @ x + gx + B @ z + E[:, 0] * f, -z + u,
                               Ab @ xh + gxh + Bb @ u + Eb @ Z + g.L @ eps, Gam @ eps])

    T = np.linspace(0, 25, 2501)
    ref = np.empty((11, T.size))
    x = np.zeros(11)
    for a, b in ((0, 20), (20, 25)):
        sel = np.flatnonzero((T >= a) & ((T < b) if b < 25 else (T <= b)))
        te = T[sel] if T[sel[-1]] == b else np.append(T[sel], b)
        sol = solve_ivp(rhs, (a, b), x, t_eval=te, method='DOP853', rtol=1e-12, atol=1e-14)
        ref[:, sel] = sol.y[:, :sel.size]
        x = sol.y[:, -1]
    cl = nc.create_ncs_iosystem(robot, gains=g)
    got = nc.simulate(cl, T)
    assert np.max(np.abs(got.states - ref)) < 1e-6
    # python-control's solver defaults, across the step, are far off
    loose = ct.input_output_response(cl, T, 0, 0)
    assert np.max(np.abs(loose.states - ref)) > 1e-4


def test_breaks_and_errors(robot, pp_gains):
    cl = nc.create_ncs_iosystem(robot, gains=pp_gains)
    np.testing.assert_array_equal(exogenous_breaks(cl, 0, 100), [20.0, 50.0])
    np.testing.assert_array_equal(exogenous_breaks(cl, 0, 30), [20.0])
    noisy = nc.create_ncs_iosystem(robot, gains=pp_gains, scenario='case2-disturbed')
    br = exogenous_breaks(noisy, 0, 1)
    np.testing.assert_allclose(br, np.arange(1, 100) * 0.01, atol=1e-12)
    with pytest.raises(ValueError, match="engine must be 'fast' or 'python-control'"):
        nc.simulate(cl, [0, 1], engine='numba')
    with pytest.raises(ValueError, match='T must be strictly increasing'):
        nc.simulate(cl, [1, 0])
    with pytest.raises(TypeError, match='sys must be a control.InterconnectedSystem'):
        LoopEvaluator(cl.syslist[2])
    with pytest.raises(ValueError, match=r"U must have shape \(1, 3\)"):
        nc.simulate(nc.create_ncs_iosystem(robot, gains=pp_gains, inputs='fault'),
                    [0, 1, 2], U=np.zeros((2, 3)))


def test_algebraic_loop_is_named():
    a = ct.nlsys(None, lambda t, x, u, p: u, inputs='a', outputs='b', name='A')
    b = ct.nlsys(None, lambda t, x, u, p: u, inputs='b', outputs='a', name='B')
    c = ct.ss(-1, 1, 1, 0, inputs='a', outputs='c', name='C')
    loop = ct.interconnect([a, b, c], inplist=[], outlist=['c'], check_unused=False)
    with pytest.raises(ValueError, match='the blocks form an algebraic loop .*A -> B -> A'
                                         '|the blocks form an algebraic loop .*B -> A -> B'):
        LoopEvaluator(loop)


def test_run_scenario_needs_a_model():
    # no default plant in general code: a missing model is a clear TypeError
    with pytest.raises(TypeError, match='model must be an NCSModel: run_scenario has no '
                                        'default model; received None'):
        nc.run_scenario('case1')
    with pytest.raises(TypeError, match='model must be an NCSModel; received str'):
        nc.run_scenario('case1', model='robot')
    with pytest.raises(ValueError, match=r'windows\[1\] must satisfy t0 < t1'):
        nc.run_scenario('case1', model=nc.single_link_robot(), duration=1.0,
                        windows=[(0.0, 1.0), (1.0, 1.0)])


def test_diverged_run_keeps_the_full_run_windows(robot, pp_gains):
    """A destabilised loop (L2 sign-flipped) diverges early; its metrics keep the keys.

    The default windows come from the run's duration, not from where it
    stopped, so a diverged run and a stable run of the same study have the
    same metric keys; the truncated signals keep one row per signal.
    """
    import dataclasses
    bad = dataclasses.replace(pp_gains, L2=-3 * pp_gains.L2)
    res = nc.run_scenario('case1', model=robot, gains=bad, duration=20.0)
    assert res.diverged and 0 < res.diverged_at < 20.0
    assert res.y.shape == (2, res.t.size) and res.f.shape == (1, res.t.size)
    assert res.t[-1] < res.diverged_at
    ok = nc.run_scenario('case1', model=robot, gains=pp_gains, duration=20.0)
    assert not ok.diverged
    assert res.metrics.keys() == ok.metrics.keys()
    assert res.windows == ok.windows == [(10.0, 20.0)]
    assert res.metrics['track_rms_10_20'] == [None, None]


@pytest.mark.parametrize('n, m, p, l, seed', RANDOM_SIZES)
def test_random_models_run_every_named_scenario(n, m, p, l, seed):
    """Named scenarios on seeded random plants: every channel faulted, metrics per channel.

    Reference for the signals: the scenario's own profiles evaluated by hand
    (channel j is the scenario's case delayed by 5 j s) and the noise rule
    5e-4 times sum_k |C[i, k]|.
    """
    import warnings

    from ncsftc_control.blocks.scenarios import scenario_exogenous
    model = random_model(n, m, p, l, seed)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_pole_placement(model, outputs=[0])
    exo = scenario_exogenous(model, 'case2-disturbed', seed)
    np.testing.assert_allclose(exo['noise'].std, 5e-4 * np.abs(model.C).sum(axis=1))
    np.testing.assert_allclose(model.E.T @ exo['disturbance'].Ed, 0, atol=1e-12)
    res = nc.run_scenario('case1', model=model, gains=gains, duration=30.0, dt=0.01)
    m_ = res.metrics
    t = res.t
    for j in range(l):
        ref = 0.5 * (t >= 20 + 5 * j) + 1.0 * (t >= 50 + 5 * j)
        np.testing.assert_array_equal(res.f[j], ref)
        assert len(m_[f'fault_est_settle_s_ch{j}']) == 1     # its change inside 30 s
    assert len(m_['fault_est_final_abs_err_per_channel']) == l
    for key in (k for k in m_ if k.startswith('track_rms_')):
        assert len(m_[key]) == p
    assert len(m_['peak_u_per_input']) == m
