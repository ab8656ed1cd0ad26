"""The batch engine on any loop of the package's blocks, against the interconnect path.

Reference: :func:`simulate_interconnect`, i.e. python-control stepping the same
interconnection one run at a time (:func:`nc.simulate` on the sampled loop, which
is bitwise python-control's discrete-time ``input_output_response``).  The batch
engine evaluates the same block functions on states with a trailing runs axis,
so the two may differ only by the rounding of the vectorised products: the
tolerance is 1e-10 relative to the signal's peak.

Models are seeded random Lipschitz plants of several sizes (n, m, p, l up to
6, 3, 3, 3), ``g(t, x) = gamma * G sin(H x)`` with |G| = |H| = 1, so the Lipschitz
constant is gamma; gains are random of moderate norm (the loops need not be
good, only the same in both engines; a diverging run must diverge at the same
step in both).
"""

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.blocks.controllers import create_pi_ftc_iosystem
from ncsftc_control.blocks.faults import Ramp, Sinusoid, Step
from ncsftc_control.blocks.observers import (
    create_adaptive_observer_iosystem,
    create_learning_observer_iosystem,
)
from ncsftc_control.design import LoopGains
from ncsftc_control.loop.batch import simulate_batch, simulate_interconnect
from ncsftc_control.network import BernoulliLoss, Erlang, NetworkSpec
from ncsftc_control.network.delaymodels import create_delay_model_iosystem

DT = 0.01
SIG = ('y', 'yd', 'f', 'fhat', 'u', 'z')
SIZES = [(2, 1, 1, 1), (4, 2, 2, 1), (5, 2, 3, 2), (6, 3, 3, 3)]


def unit(M):
    return M / np.linalg.norm(M, 2)


def random_model(n, m, p, l, seed, vectorised=True, lam=2.0):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    B, C, E = (rng.standard_normal((n, m)), rng.standard_normal((p, n)),
               rng.standard_normal((n, l)))
    G, H, gamma = unit(rng.standard_normal((n, n))), unit(rng.standard_normal((n, n))), 0.3
    if vectorised:
        def g(t, x):
            return gamma * G @ np.sin(H @ x)
    else:
        def g(t, x):                       # one state at a time only
            return np.array([gamma * float(G[i] @ np.sin(H @ x)) for i in range(n)])
    return nc.NCSModel(A, B, C, E, g=g, gamma=gamma, lam=lam,
                       name=f'random{n}{m}{p}{l}')


def random_gains(model, seed, tau1=0.02):
    rng = np.random.default_rng(seed + 100)
    nb, m, p, l = model.n + model.m, model.m, model.p, model.l

    def r(*shape, scale=0.3):
        return scale * rng.standard_normal(shape)
    return LoopGains(L=r(nb, p), K1=np.eye(l), K2=r(l, p, scale=0.05), tau1=tau1,
                     L2=r(m, nb), L3=r(m, l), D=r(m, p, scale=0.1),
                     feedforward=r(m, 2), S=np.array([[0.0, 1.0], [-1.0, 0.0]]),
                     Q=r(p, 2, scale=1.0))


def faults(l):
    shapes = [Step(0.5, 0.8), Ramp(0.3, 0.5, stop=1.5), Sinusoid(0.4, 3.0, start=0.2)]
    return [shapes[j % 3] for j in range(l)]


def rel(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


def check_equal(model, gains, runs, duration=2.0, seed=4, **kw):
    b = simulate_batch(model, runs=runs, seed=seed, gains=gains, duration=duration,
                       store=SIG, metrics=False, **kw)
    for j, r in enumerate(runs):
        ref = simulate_interconnect(model, gains=gains, seed=seed, run=r,
                                    duration=duration, **kw)
        assert bool(b.diverged[j]) == ref['diverged']
        if ref['diverged']:
            assert b.diverged_at[j] == ref['diverged_at']
            # the same state norm (SimulationDivergedError.norm of the one run)
            assert abs(b.diverged_norm[j] - ref['diverged_norm']) <= \
                1e-10 * ref['diverged_norm']
        else:
            assert np.isnan(b.diverged_norm[j])
        nk = ref['t'].size
        for s in SIG:
            assert b.signals[s][j].shape[1] == b.t.size
            assert rel(b.signals[s][j][:, :nk], ref[s]) <= 1e-10, (s, r)
            assert np.all(np.isnan(b.signals[s][j][:, nk + 1:]))
    return b


@pytest.mark.parametrize('size', SIZES)
def test_standard_loop_on_random_models(size):
    model = random_model(*size, seed=sum(size))
    gains = random_gains(model, sum(size))
    b = check_equal(model, gains, [0, 3], scenario='case2-disturbed',
                    fault=faults(model.l))
    assert not b.diverged.any()
    assert np.ptp(b.signals['fhat']) > 0       # the learning law is active


@pytest.mark.parametrize('size', SIZES[1::2])
def test_packet_channel_with_loss_on_random_models(size):
    model = random_model(*size, seed=7 * sum(size))
    gains = random_gains(model, 3)
    spec = NetworkSpec(Erlang(2, mean=0.05), loss=BernoulliLoss(0.2), h=0.02)
    check_equal(model, gains, [0, 1, 5], network=spec, fault=faults(model.l))
    spec = NetworkSpec(Erlang(2, mean=0.05), protocol='last', h=0.01)
    check_equal(model, gains, [2, 3], network=spec, fault=faults(model.l))


@pytest.mark.parametrize('size', SIZES[2:])
def test_block_swaps_on_random_models(size):
    model = random_model(*size, seed=11 + sum(size))
    gains = random_gains(model, 5)
    m, p, l = model.m, model.p, model.l
    rng = np.random.default_rng(1)
    flt = faults(l)
    # learning observer with the continuous innovation
    obs = create_learning_observer_iosystem(model, gains.L, gains.K1, gains.K2,
                                            gains.tau1, innovation='continuous',
                                            dt=DT)
    check_equal(model, gains, [0, 1], observer=obs, fault=flt)
    # adaptive observer and PI law (the baseline's blocks)
    aobs = create_adaptive_observer_iosystem(model, gains.L, np.eye(l),
                                             0.1 * rng.standard_normal((l, p)),
                                             2.0, dt=DT)
    pi = create_pi_ftc_iosystem(model, gains.L2, 0.1 * rng.standard_normal((m, 1)),
                                gains.L3, feedforward=gains.feedforward,
                                tracked=(0,), dt=DT)
    check_equal(model, gains, [0, 2], observer=aobs, controller=pi,
                scenario='case2-disturbed', fault=flt)
    # a general (Erlang-3) mean-value delay model, a linear StateSpace block
    delay = create_delay_model_iosystem(model, Erlang(3, mean=0.5), dt=DT)
    check_equal(model, gains, [1, 4], delay=delay, fault=flt)


def test_user_plant_and_non_vectorised_g():
    # A user's own ct.nlsys plant (not following the batch convention) and a
    # model whose g takes one state at a time: both batched one run at a time.
    model = random_model(4, 2, 2, 2, seed=3, vectorised=False)
    gains = random_gains(model, 9)
    A, B, E = model.A, model.B, model.E

    def upd(t, x, u, params):
        def f(s, xs):
            return A @ xs + model.g(s, xs) + B @ u[:2] + E @ u[2:4]
        return nc._integrate.rk4_step(f, t, x, DT)
    plant = ct.nlsys(upd, lambda t, x, u, params: np.concatenate([model.C @ x] * 2),
                     inputs=['z[0]', 'z[1]', 'f[0]', 'f[1]'],
                     outputs=['y[0]', 'y[1]', 'ym[0]', 'ym[1]'],
                     states=4, name='myplant', dt=DT)
    check_equal(model, gains, [0, 1], plant=plant, scenario='case2', fault=faults(2))
    check_equal(model, gains, [0, 1], scenario='case2', fault=faults(2))


def test_diverging_runs_stop_at_the_same_step():
    # Strongly destabilising state feedback: every run diverges; the batch and
    # the one-run path agree on the step and on the truncated trajectories.
    model = random_model(4, 2, 2, 1, seed=21)
    gains = random_gains(model, 2)
    bad = LoopGains(**{**{k: getattr(gains, k) for k in (
        'L', 'K1', 'K2', 'tau1', 'L3', 'D', 'feedforward', 'S', 'Q')},
        'L2': -40.0 * np.abs(gains.L2)})
    b = check_equal(model, bad, [0, 1], duration=10.0, scenario='case2-disturbed',
                    divergence_bound=1e3)
    assert b.diverged.all()
