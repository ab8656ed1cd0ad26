"""A divergence is reported the same way by every engine and API.

Reference: the same loop run with a divergence bound that never triggers
(1e300).  The bound only tests the plant's state, it does not change the
dynamics, so the reference trajectory is the diverging run's own.  From it,
independently of the code that detects divergence: the expected divergence
sample of a sampled loop is the first k with |x_k| > bound (the plant tests
its state before each update), the expected norm is |x_k|, and the
truncated trajectory must be the reference's first k samples, all finite.
In continuous time the solver detects the divergence at one of its own
evaluation times; the truncated run must then be a prefix of the reference,
every sample of it before that time and within the bound.

Models: the robot and seeded random Lipschitz plants of several sizes, with
gains that make the loop unstable on purpose (positive state feedback
through B).
"""

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.design import LoopGains
from ncsftc_control.errors import SimulationDivergedError
from ncsftc_control.loop.batch import simulate_batch, simulate_interconnect
from ncsftc_control.loop.simulation import run_scenario, time_vector

BOUND = 1e6           # the plant's default divergence bound
NEVER = {'plant_divergence_bound': 1e300}
DT = 0.01


def random_model(n, m, p, l, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    B, C, E = (rng.standard_normal((n, m)), rng.standard_normal((p, n)),
               rng.standard_normal((n, l)))
    G = rng.standard_normal((n, n))
    H = rng.standard_normal((n, n))
    G, H, gamma = G / np.linalg.norm(G, 2), H / np.linalg.norm(H, 2), 0.3

    def g(t, x):
        return gamma * G @ np.sin(H @ x)
    return nc.NCSModel(A, B, C, E, g=g, gamma=gamma, lam=2.0,
                       name=f'random{n}{m}{p}{l}')


def diverging_gains(model, seed, c=6.0):
    """Gains of moderate norm with the state feedback u = +c B^T x (unstable)."""
    rng = np.random.default_rng(seed)
    n, m, p, l = model.n, model.m, model.p, model.l
    nb = n + m
    L2 = np.zeros((m, nb))
    L2[:, :n] = -c * model.B.T
    return LoopGains(L=0.3 * rng.standard_normal((nb, p)), K1=np.eye(l),
                     K2=0.05 * rng.standard_normal((l, p)), tau1=0.02, L2=L2,
                     L3=np.zeros((m, l)), D=np.zeros((m, p)),
                     feedforward=0.3 * rng.standard_normal((m, 2)),
                     S=np.array([[0.0, 1.0], [-1.0, 0.0]]),
                     Q=rng.standard_normal((p, 2)))


def robot_case():
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    return robot, LoopGains(L=g.L, K1=g.K1, K2=g.K2, tau1=g.tau1, L2=-20 * g.L2,
                            L3=g.L3, D=g.D, feedforward=g.feedforward, S=g.S,
                            Q=g.Q)


CASES = {'robot': robot_case}
# feedback strengths that make each loop cross the bound within 1-2 s
for _size, _c in [((2, 1, 1, 1), 200.0), ((4, 2, 2, 1), 6.0),
                  ((6, 3, 3, 3), 6.0)]:
    CASES['random' + ''.join(map(str, _size))] = (
        lambda s=_size, c=_c: (random_model(*s, seed=sum(s)),
                               diverging_gains(random_model(*s, seed=sum(s)),
                                               sum(s), c)))


def plant_rows(clsys, model):
    return [i for i, lab in enumerate(clsys.state_labels)
            if lab.startswith(f'{model.name}_x[')]


def rows(resp, prefix):
    return [i for i, lab in enumerate(resp.output_labels)
            if lab.split('[')[0] == prefix]


@pytest.mark.parametrize('case', list(CASES))
def test_sampled_divergence_identical_everywhere(case):
    model, gains = CASES[case]()
    duration = 1.0 if case == 'robot' else 3.0   # before the reference overflows
    T = time_vector(duration, DT)
    clsys = nc.create_ncs_iosystem(model, gains=gains, scenario='nofault',
                                   dt=DT)
    ref = nc.simulate(clsys, T, params=NEVER)
    X = np.asarray(ref.states)[plant_rows(clsys, model)]
    norms = np.linalg.norm(X, axis=0)
    assert np.all(np.isfinite(ref.states))
    over = np.flatnonzero(norms > BOUND)
    assert over.size, "the loop must diverge within the run"
    k = int(over[0])
    assert k >= 2
    y_ref = np.asarray(ref.outputs)[rows(ref, 'y')]

    # nc.simulate
    with pytest.raises(SimulationDivergedError) as info:
        nc.simulate(clsys, T)
    exc = info.value
    assert exc.time == T[k]
    assert exc.norm == pytest.approx(norms[k], rel=1e-12)
    np.testing.assert_array_equal(exc.response.time, T[:k])
    np.testing.assert_array_equal(exc.response.states, np.asarray(ref.states)[:, :k])

    # run_scenario
    res = run_scenario('nofault', model=model, gains=gains, duration=duration,
                       dt=DT)
    assert res.diverged and res.metrics['diverged']
    assert res.diverged_at == T[k]
    assert res.diverged_norm == pytest.approx(norms[k], rel=1e-12)
    np.testing.assert_array_equal(res.t, T[:k])
    assert res.y.shape == (model.p, k) and res.fhat.shape == (model.l, k)
    assert res.u.shape == (model.m, k)
    assert np.all(np.isfinite(res.y)) and np.all(np.isfinite(res.u))
    np.testing.assert_array_equal(res.y, y_ref[:, :k])

    # the one-run reference path of the batch engine, and the batch engine
    one = simulate_interconnect(model, gains=gains, scenario='nofault',
                                duration=duration, dt=DT)
    assert one['diverged'] and one['diverged_at'] == T[k]
    assert one['diverged_norm'] == pytest.approx(norms[k], rel=1e-12)
    np.testing.assert_array_equal(one['t'], T[:k])
    np.testing.assert_allclose(one['y'], y_ref[:, :k], rtol=1e-10, atol=0)
    bat = simulate_batch(model, runs=1, scenario='nofault', gains=gains,
                         duration=duration, dt=DT, store=('y', 'u'))
    assert bat.diverged[0] and bat.diverged_at[0] == T[k]
    assert bat.diverged_norm[0] == pytest.approx(norms[k], rel=1e-10)
    np.testing.assert_allclose(bat.y[0][:, :k], y_ref[:, :k], rtol=1e-10,
                               atol=1e-12 * np.max(np.abs(y_ref[:, :k])))
    assert np.all(np.isnan(bat.y[0][:, k:]))
    assert bat.metrics[0]['diverged'] is True


@pytest.mark.parametrize('case', ['robot', 'random4221'])
def test_continuous_divergence_is_a_prefix_of_the_run(case):
    model, gains = CASES[case]()
    duration = 2.0
    T = time_vector(duration, 0.01)
    clsys = nc.create_ncs_iosystem(model, gains=gains, scenario='nofault')
    with pytest.raises(SimulationDivergedError) as info:
        nc.simulate(clsys, T)
    exc = info.value
    part = exc.response
    k = part.time.size
    assert 0 < exc.time <= duration and k >= 1
    assert np.all(part.time < exc.time)
    np.testing.assert_array_equal(part.time, T[:k])
    assert np.all(np.isfinite(part.states)) and np.all(np.isfinite(part.outputs))
    X = np.asarray(part.states)[plant_rows(clsys, model)]
    assert np.all(np.linalg.norm(X, axis=0) <= BOUND)
    assert exc.norm > BOUND
    # the same solver steps up to the divergence: a prefix of the reference
    # (run a little past the failing step; much further it overflows)
    ref = nc.simulate(clsys, T[T <= exc.time + 0.02], params=NEVER)
    np.testing.assert_array_equal(part.states, np.asarray(ref.states)[:, :k])
    # run_scenario reports the same divergence and trajectory
    res = run_scenario('nofault', model=model, gains=gains, duration=duration)
    assert res.diverged and res.diverged_at == exc.time
    assert res.diverged_norm == exc.norm
    np.testing.assert_array_equal(res.t, part.time)
    np.testing.assert_array_equal(
        res.y, np.asarray(part.outputs)[rows(part, 'y')])
    assert res.y.shape[0] == model.p


def test_python_control_engine_gives_the_same_truncation():
    model, gains = CASES['robot']()
    T = time_vector(1.0, DT)
    clsys = nc.create_ncs_iosystem(model, gains=gains, scenario='nofault',
                                   dt=DT)
    with pytest.raises(SimulationDivergedError) as fast:
        nc.simulate(clsys, T)
    with pytest.raises(SimulationDivergedError) as slow:
        nc.simulate(clsys, T, engine='python-control')
    assert fast.value.time == slow.value.time
    assert fast.value.norm == slow.value.norm
    np.testing.assert_array_equal(fast.value.response.time,
                                  slow.value.response.time)
    np.testing.assert_allclose(fast.value.response.states,
                               slow.value.response.states, rtol=1e-13, atol=0)


def test_divergence_before_the_second_sample():
    # a run that diverges at once keeps every signal's row count
    model, gains = CASES['robot']()
    g = LoopGains(L=gains.L, K1=gains.K1, K2=gains.K2, tau1=gains.tau1,
                  L2=1e4 * gains.L2, L3=gains.L3, D=gains.D,
                  feedforward=gains.feedforward, S=gains.S, Q=gains.Q)
    res = run_scenario('case1', model=model, gains=g, duration=1.0)
    assert res.diverged and res.diverged_at < 0.01
    assert res.t.size <= 1
    assert res.y.shape == (model.p, res.t.size)
    assert res.fhat.shape == (model.l, res.t.size)
    assert res.metrics['diverged'] is True
    assert res.metrics['peak_u'] is None
