"""The network analysis on loops nobody tuned it for: random plants, the
cart-pole, the two pendulums, a constant set-point, an imported plant.

References (each independent of the moment analysis):

* the spectral radius: the dense Kronecker form of the second-moment
  operator, ``sum_i P_ij A_i (x) A_i`` built here from the dense mode
  matrices, and numpy's eigenvalues of it;
* the certificate: the coupled Lyapunov inequalities re-checked here on
  dense mode matrices;
* the predicted tracking RMS: a time-domain Monte Carlo of the LINEAR loop
  (``NCSModel(A, B, C, E)`` without g) over the same channel by the batched
  engine (an independent step-by-step implementation of the sampled loop and
  the channel's schedule), within 5 %.
"""

import sys
import warnings
from pathlib import Path

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis import msanalysis
from ncsftc_control.analysis.agechain import age_chain
from ncsftc_control.analysis.jumpsystem import linear_copy, loop_jump_system
from ncsftc_control.analysis.msanalysis import (
    MomentOperator,
    lyapunov_certificate,
    stationary_moments,
)
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.analysis.netdesign import effective_rate_model
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.network import Exponential, NetworkSpec

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
from plants import cart_pole, two_pendulums  # noqa: E402

FAST = NetworkSpec(Exponential(25.0))
#: A faster channel (K = 6) whose operator is small enough for a dense reference.
TINY = NetworkSpec(Exponential(100.0))


def random_plant(seed, n, m, p, l):
    """A seeded random plant (one slightly unstable mode), faults in span B."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) / np.sqrt(n)
    A -= (np.linalg.eigvals(A).real.max() - 0.3) * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    E = B @ rng.standard_normal((m, l))
    return nc.NCSModel(A, B, C, E, lam=5.0, name=f'random{seed}')


def effective_design(model, network, **kw):
    """LMI gains on the effective rate 1 / E[age], as design_for_network starts."""
    chain = age_chain(network, model=model, tail=1e-6)
    dmodel = effective_rate_model(model, 1.0 / chain.mean_age_s)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return dmodel, nc.design_lmi(dmodel, **kw)


def dense_rho(jls, chain):
    """Spectral radius of the dense Kronecker operator (reference)."""
    S, nx = chain.P.shape[0], jls.nx
    T = np.zeros((S * nx * nx,) * 2)
    for i in range(S):
        Ai = jls.mode_matrix(int(chain.age[i]))
        blk = np.kron(Ai, Ai)
        for j in range(S):
            T[j * nx * nx:(j + 1) * nx * nx, i * nx * nx:(i + 1) * nx * nx] = \
                chain.P[i, j] * blk
    return max(abs(np.linalg.eigvals(T)))


def monte_carlo_rms(model, gains, network, *, runs=40, duration=45.0, seed=0,
                    scenario='case2-disturbed'):
    """RMS of y - yd of the linear loop in stationary windows, and its rel. stderr.

    Windows: after the start-up (8 s) until the first fault step (20 s), and
    from 8 s after the last channel's fault step (20 + 5 (l - 1) s).
    """
    b = simulate_batch(linear_copy(model), runs=runs, seed=seed,
                       scenario=scenario, gains=gains, network=network,
                       duration=duration, store=('y', 'yd'), metrics=False)
    assert b.stable_fraction == 1.0
    T = b.t
    e = b.signals['y'] - b.signals['yd']
    last = 20.0 + 5.0 * (model.l - 1) + 8.0
    win = ((T >= 8) & (T < 20)) | (T >= last)
    ms = np.mean(e[:, :, win] ** 2, axis=2)
    mean = ms.mean(axis=0)
    return np.sqrt(mean), ms.std(axis=0, ddof=1) / np.sqrt(runs) / mean


def check_against_monte_carlo(res, model, gains, network, **kw):
    """Every output's predicted RMS within 5 % of the linear Monte Carlo."""
    assert res.cost_ok and res.cost_reason is None
    mc, rel_se = monte_carlo_rms(model, gains, network, **kw)
    pred = np.asarray(res.predicted_tracking_rms)
    assert np.all(rel_se < 0.04), rel_se      # the Monte Carlo resolves 5 %
    np.testing.assert_allclose(pred, mc, rtol=0.05)
    return pred, mc


# n up to 6, m up to 2, l up to 2; small ones also against the dense operator
@pytest.mark.parametrize('seed,n,m,p,l,dense', [
    (0, 2, 1, 1, 1, True), (1, 3, 2, 2, 2, False), (1, 6, 2, 3, 2, False)])
def test_random_plants_rho_certificate_and_rms(seed, n, m, p, l, dense):
    model = random_plant(seed, n, m, p, l)
    net = TINY if dense else FAST
    dmodel, gains = effective_design(model, net, outputs=[0])
    res = analyze_network(dmodel, gains, net, tail=1e-6, lyapunov=False)
    if dense:
        jls = res.info['jump_system']
        assert res.rho == pytest.approx(dense_rho(jls, res.info['chain']), rel=1e-7)
    assert res.rho <= 1 - 1e-3
    assert res.certificate['ok'] and res.certificate['reason']
    check_against_monte_carlo(res, dmodel, gains, net, runs=30)


@pytest.fixture(scope='module')
def cart_pole_loop():
    """The cart-pole over Exp(10), LMI gains on the effective rate."""
    net = NetworkSpec(Exponential(10.0))
    model = cart_pole()
    chain = age_chain(net, model=model, tail=1e-6)
    dmodel = effective_rate_model(model, 1.0 / chain.mean_age_s)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_lmi(dmodel, outputs=[0])
    return dmodel, gains, net


def test_cart_pole_is_analysed_and_certified(cart_pole_loop):
    # this loop raised "the stationary second moment diverges" when the
    # operator's rounding was not symmetric; rho is checked against the
    # decay of the mean-square state of a simulated ensemble of the jump
    # system (100 paths, steps 500 .. 1500, an estimate of rho itself)
    model, gains, net = cart_pole_loop
    res = analyze_network(model, gains, net, tail=1e-6, lyapunov=False)
    assert res.mean_square_stable and res.rho <= 1 - 1e-3
    assert res.certificate['ok'] and res.certificate['min_margin'] > 0
    chain, jls = res.info['chain'], res.info['jump_system']
    rng = np.random.default_rng(4)
    cum = np.cumsum(chain.P, axis=1)
    s = rng.choice(chain.P.shape[0], size=400, p=chain.pi / chain.pi.sum())
    X = rng.standard_normal((400, jls.nx, 1))
    ms = []
    for k in range(1500):
        X = jls.apply(X, chain.age[s])
        s = np.minimum((cum[s] < rng.random(400)[:, None]).sum(axis=1), cum.shape[0] - 1)
        if k in (499, 1499):
            ms.append(np.mean(np.sum(X ** 2, axis=(1, 2))))
    assert (ms[1] / ms[0]) ** (1 / 1000) == pytest.approx(res.rho, abs=2e-3)
    check_against_monte_carlo(res, model, gains, net, runs=30)


def test_constant_set_point_rms(cart_pole_loop):
    # a constant set-point (S = 0, yd[0] = 0.5 m): the large mean must not
    # swamp the small stationary variance (predicted exactly 0.0 before)
    model, _, net = cart_pole_loop
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_lmi(model, S=np.zeros((2, 2)), Q=[[0.0, 0.5], [0.0, 0.0]],
                              outputs=[0])
    res = analyze_network(model, gains, net, tail=1e-6, lyapunov=False)
    assert min(res.predicted_tracking_rms) > 1e-4
    dc = [ph for om, ph in res.info['error_mean_phasors'] if om == 0.0]
    assert len(dc) == 1 and np.abs(dc[0]).max() < 1e-9   # set-point and fault summed
    check_against_monte_carlo(res, model, gains, net, runs=30)


def test_two_pendulums_two_inputs_two_faults():
    model = two_pendulums(lam=10.0)
    dmodel, gains = effective_design(model, FAST)
    res = analyze_network(dmodel, gains, FAST, tail=1e-6, lyapunov=False)
    assert res.rho <= 1 - 1e-3 and res.certificate['ok']
    check_against_monte_carlo(res, dmodel, gains, FAST, runs=30)


def _pendulum_on_cos(t, x, u, params):
    # a pendulum driven through cos(theta): B(x) = [0, cos(theta)]
    return [x[1], -9.81 * np.sin(x[0]) - 0.5 * x[1] + np.cos(x[0]) * u[0]]


def test_imported_plant_with_operating_point_input_matrix():
    sys_ = ct.nlsys(_pendulum_on_cos, lambda t, x, u, p: x[:1], states=2, inputs=1,
                    outputs=1, name='pendulum_cos')
    model = nc.NCSModel.from_iosystem(sys_, np.array([[0.0], [1.0]]), lam=10.0,
                                      region=0.3, input_matrix='operating-point')
    np.testing.assert_allclose(model.B, [[0.0], [1.0]], atol=1e-6)   # cos(0) = 1
    dmodel, gains = effective_design(model, FAST)
    res = analyze_network(dmodel, gains, FAST, tail=1e-6, lyapunov=False)
    assert res.rho <= 1 - 1e-3 and res.certificate['ok']
    check_against_monte_carlo(res, dmodel, gains, FAST, runs=30)


# ---------------------------------------------------------------------------
# the fallbacks and the flags, on a small random loop against dense solves

@pytest.fixture(scope='module')
def small_loop():
    model = random_plant(0, 2, 1, 1, 1)
    dmodel, gains = effective_design(model, TINY, outputs=[0])
    chain = age_chain(TINY, model=dmodel, tail=1e-6)
    jls = loop_jump_system(dmodel, gains, chain.K, h=TINY.h)
    return dmodel, gains, chain, jls, MomentOperator(jls, chain.P, chain.age)


def _dense_noise_moment(op, chain, Sig):
    """E[e e^T] of white noise by a dense solve of (I - T) Q = R (reference)."""
    jls, S, nx = op.jls, op.S, op.nx
    T = np.zeros((S * nx * nx,) * 2)
    for i in range(S):
        Ai = jls.mode_matrix(int(chain.age[i]))
        for j in range(S):
            T[j * nx * nx:(j + 1) * nx * nx, i * nx * nx:(i + 1) * nx * nx] = \
                chain.P[i, j] * np.kron(Ai, Ai)
    R = np.concatenate([chain.pi[j] * (jls.Bw @ Sig @ jls.Bw.T).ravel() for j in range(S)])
    Q = np.linalg.solve(np.eye(T.shape[0]) - T, R).reshape(S, nx, nx).sum(axis=0)
    return jls.Cx @ Q @ jls.Cx.T + jls.De @ Sig @ jls.De.T


@pytest.mark.parametrize('dense_max,method', [(10 ** 9, 'dense'), (0, 'krylov')])
def test_moment_fallbacks_match_dense_solve(small_loop, monkeypatch, dense_max, method):
    _, _, chain, jls, op = small_loop
    monkeypatch.setattr(msanalysis, 'DENSE_MAX', dense_max)
    Sig = np.eye(jls.nw) * 0.01
    # 20 fixed-point steps cannot reach 1e-9: the fallback must take over
    res = stationary_moments(op, jls, chain.pi, noise_cov=Sig, maxiter=20)
    assert res['method'] == method and res['iterations'] == 20
    np.testing.assert_allclose(res['error_cov'], _dense_noise_moment(op, chain, Sig),
                               rtol=1e-6)


@pytest.mark.parametrize('dense_max', [10 ** 9, 0])
def test_certificate_fallback_is_rechecked(small_loop, monkeypatch, dense_max):
    _, _, chain, jls, op = small_loop
    monkeypatch.setattr(msanalysis, 'DENSE_MAX', dense_max)
    cert = lyapunov_certificate(op, maxiter=5, check_every=5)
    assert cert['ok'] and cert['method'] == ('dense' if dense_max else 'krylov')
    assert 'maxiter=5' in cert['reason'] or 'series' in cert['reason']
    V = cert['V']
    for i, a in enumerate(chain.age):          # the inequalities, on dense matrices
        Ai = jls.mode_matrix(int(a))
        Vb = sum(chain.P[i, j] * V[j] for j in range(len(chain.age)))
        assert np.linalg.eigvalsh(V[i] - Ai.T @ Vb @ Ai).min() > 0
        assert np.linalg.eigvalsh(V[i]).min() > 0
    none = lyapunov_certificate(op, maxiter=5, check_every=5, solve=False)
    assert not none['ok'] and 'maxiter=5' in none['reason']


def test_cost_failure_is_flagged_not_raised(small_loop, monkeypatch):
    model, gains, _, _, _ = small_loop
    from ncsftc_control.analysis import netanalysis

    def fail(*args, **kwargs):
        raise ArithmeticError('the stationary second moment did not converge: test')

    monkeypatch.setattr(netanalysis, 'stationary_moments', fail)
    res = analyze_network(model, gains, TINY, tail=1e-6, lyapunov=False)
    assert res.mean_square_stable and res.certificate['ok']
    assert not res.cost_ok and res.predicted_tracking_rms is None
    assert 'did not converge: test' in res.cost_reason
    d = res.as_dict()
    assert d['cost_ok'] is False and d['cost_reason'] == res.cost_reason
    assert {'ok', 'reason', 'min_margin'} <= set(d['certificate'])


def test_unstable_loop_has_reasons():
    robot = nc.single_link_robot()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.default_gains(robot)
    res = analyze_network(robot, gains, NetworkSpec(Exponential(1.0)), lyapunov=False,
                          tail=1e-6)
    assert not res.mean_square_stable and not res.cost_ok
    assert 'rho' in res.cost_reason and '>= 1' in res.certificate['reason']
    with pytest.raises(ValueError, match='scenario'):
        analyze_network(robot, gains, FAST, scenario='case9')
