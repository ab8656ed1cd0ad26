"""Tests of jumpsystem: the loop over the packet channel as a jump linear system.

References: the batched engine (an independent step-by-step implementation
of the sampled loop and of the channel's schedule) on linear models, where
the jump system is exact; dense mode matrices for the structured products;
python-control's own linearisation of the blocks.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis.jumpsystem import linear_copy, loop_jump_system
from ncsftc_control.blocks.scenarios import scenario_exogenous
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.network import Exponential, NetworkSpec

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
from plants import two_pendulums  # noqa: E402


def random_linear_model(rng, n, m, p, l, lam):
    """A seeded random stable-ish plant with its fault on the inputs."""
    A = rng.standard_normal((n, n))
    A -= (max(np.linalg.eigvals(A).real) + 0.5) * np.eye(n)
    B = rng.standard_normal((n, m))
    C = rng.standard_normal((p, n))
    E = B @ rng.standard_normal((m, l))
    return nc.NCSModel(A, B, C, E, lam=lam, name='random')


def _exogenous_matrix(model, gains, jls, scenario, seed, T):
    """W (N, nw) of the run, from the scenario's own signal objects."""
    exo = scenario_exogenous(model, scenario, seed)
    from ncsftc_control.loop.closedloop import loop_blocks
    ref = loop_blocks(model, gains, dt=jls.dt)['reference']
    cols = []
    for t in T:
        f = [float(prof(t)) for prof in exo['fault']]
        d = exo['disturbance'](t) if exo['disturbance'] is not None else np.zeros(model.n)
        v = exo['noise'](t) if exo['noise'] is not None else np.zeros(model.p)
        r = np.asarray(ref.output(t, [], []), dtype=float)
        q = len(jls.inputs) - (model.l + model.n + 2 * model.p)
        cols.append(np.concatenate([f, d, v, r[:model.p], r[model.p:model.p + q]]))
    return np.array(cols)


def _compare_with_batch(model, gains, net, scenario, duration=8.0, seed=3, run=1):
    dt = net.h
    res = simulate_batch(model, runs=[run], seed=seed, scenario=scenario,
                         gains=gains, network=net, duration=duration, dt=dt,
                         store=('y', 'u', 'fhat'), metrics=False)
    T = res.t
    chan = net.channel(model, seed, run, dt)
    age_s = chan.age(T.size)
    ages = np.where(np.isnan(age_s), 0, np.rint(age_s / dt)).astype(int)
    K = max(int(ages.max()), 1)
    jls = loop_jump_system(model, gains, K, h=dt)
    W = _exogenous_matrix(model, gains, jls, scenario, seed + run, T)
    out = jls.simulate(ages, W)
    y = out['e'] + W[:, model.l + model.n + model.p:model.l + model.n + 2 * model.p]
    nk = T.size if not res.diverged[0] else int(np.sum(T < res.diverged_at[0]))
    assert nk > T.size // 2, "the loop diverged too early for a comparison"
    for name, sim in (('y', y), ('u', out['u']), ('fhat', out['fhat'])):
        ref = res.signals[name][0].T[:nk]
        sim = sim[:nk]
        err = np.abs(sim - ref).max() / max(np.abs(ref).max(), 1e-12)
        assert err <= 1e-10, f"{name}: relative difference {err:.2e}"
    return jls


def test_exact_on_linear_robot_against_batch_engine():
    robot = nc.single_link_robot(lam=8.0)   # observer's model: the effective rate
    lin = linear_copy(robot, 'small-signal')
    gains = nc.design_pole_placement(robot)
    jls = _compare_with_batch(lin, gains, NetworkSpec(Exponential(1.0)),
                              'case2-disturbed', duration=10.0)
    assert jls.nl == 10          # x (4), xhat (5), Z (1); Zn is read by nothing


@pytest.mark.parametrize('n,m,p,l,lam', [(2, 1, 1, 1, 5.0), (4, 2, 2, 1, 3.0),
                                         (5, 2, 2, 2, 10.0)])
def test_exact_on_random_linear_models(n, m, p, l, lam):
    rng = np.random.default_rng(n * 100 + m * 10 + p)
    model = random_linear_model(rng, n, m, p, l, lam)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_pole_placement(model)
    _compare_with_batch(model, gains, NetworkSpec(Exponential(lam / 2)),
                        'case2-disturbed', duration=4.0)


def test_exact_on_linear_pendulums_two_inputs_two_faults():
    model = linear_copy(two_pendulums(lam=8.0), 'small-signal')
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_pole_placement(model)
    _compare_with_batch(model, gains, NetworkSpec(Exponential(4.0), loss=0.1),
                        'case2', duration=6.0)


def test_structured_products_match_dense_mode_matrices():
    robot = nc.single_link_robot()
    jls = loop_jump_system(robot, nc.design_pole_placement(robot), K=7)
    rng = np.random.default_rng(0)
    age = np.array([1, 3, 7, 2])
    M = rng.standard_normal((4, jls.nx, jls.nx))
    A = np.stack([jls.mode_matrix(int(a)) for a in age])
    At = np.swapaxes(A, 1, 2)
    scale = np.abs(M).max() * max(np.abs(A).max(), 1)
    for got, ref in ((jls.apply(M, age), A @ M),
                     (jls.apply_transpose(M, age), At @ M),
                     (jls.apply_right(M, age), M @ At),
                     (jls.apply_right_transpose(M, age), M @ A)):
        assert np.abs(got - ref).max() <= 1e-13 * scale
    Q = M + np.swapaxes(M, 1, 2)
    np.testing.assert_allclose(jls.congruence(Q, age), A @ Q @ At, atol=1e-12 * scale ** 2)
    np.testing.assert_allclose(jls.congruence_transpose(Q, age), At @ Q @ A,
                               atol=1e-12 * scale ** 2)


def test_loop_matrices_are_the_blocks_linearisation():
    """Zero buffer taps: the loop part equals a hand-built closed loop of the design matrices."""
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    lin = linear_copy(robot, 'large-signal')
    jls = loop_jump_system(robot, g, K=3, variant='large-signal')
    h = g.tau1
    # plant: RK4 of x' = A x + B z held -> Phi, Gam (independent of the blocks)
    X = lin.A * h
    Phi = np.eye(4) + X + X @ X / 2 + X @ X @ X / 6 + X @ X @ X @ X / 24
    assert np.allclose(jls.Al[:4, :4], Phi, atol=1e-13)
    Gam = h * (np.eye(4) + X / 2 + X @ X / 6 + X @ X @ X / 24) @ lin.B
    np.testing.assert_allclose(jls.Bz[:4], Gam, atol=1e-14)
    # the controller output u = -L2 xhat - L3 Z (no D, w inputs elsewhere)
    np.testing.assert_allclose(jls.Cu[:, 4:9], -g.L2, atol=1e-13)
    np.testing.assert_allclose(jls.Cu[:, 9:10], -g.L3, atol=1e-13)


def test_bad_arguments_name_the_argument():
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    with pytest.raises(ValueError, match='K'):
        loop_jump_system(robot, g, K=0)
    with pytest.raises(ValueError, match='learning period'):
        loop_jump_system(robot, g, K=4, h=0.005)
    with pytest.raises(ValueError, match='variant'):
        loop_jump_system(robot, g, K=4, variant='exact')
    with pytest.raises(TypeError, match='gains'):
        loop_jump_system(robot, {'L2': 1}, K=4)
    jls = loop_jump_system(robot, g, K=4)
    with pytest.raises(ValueError, match='ages'):
        jls.simulate(np.array([5]), np.zeros((1, jls.nw)))
    with pytest.raises(ValueError, match='W must have shape'):
        jls.simulate(np.array([1, 1]), np.zeros((1, jls.nw)))
