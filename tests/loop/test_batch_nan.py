"""The batch engine reports a run whose state turns NaN (not only one that grows).

A plant whose nonlinearity returns NaN from the time ``TN`` on: its RK4 step
from ``t_k`` evaluates ``g`` at ``t_k``, ``t_k + dt/2`` and ``t_k + dt``, so
the first state that is NaN is ``x_{k*+1}`` for the first ``k*`` with
``t_k + dt/2 >= TN`` (with ``TN = 0.503``, ``dt = 0.01``: ``k* = 50``), and
the plant, which tests its state before each update, must report the
divergence at ``T[k* + 1]`` (the expected step is computed here from that
rule, independently of the engine).  Samples before it are finite, samples
from it on are NaN.  The same for a user's plant that declares no state test
(then every state of the loop must be finite; the norm is reported as inf),
and for the compiled engine.

Models: seeded random plants of several sizes (n, m, p, l), several runs.
"""

import warnings

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control._integrate import rk4_step
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.compiled import CompiledFallbackWarning

DT = 0.01
TN = 0.503
DURATION = 1.0


def nan_step():
    """Index of the first sample whose state is NaN (the rule in the module docstring)."""
    T = np.arange(int(round(DURATION / DT)) + 1) * DT
    kstar = int(np.flatnonzero(T + DT / 2 >= TN)[0])
    return T, kstar + 1


def nan_model(n, m, p, l, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 1.5 * np.eye(n)
    B, C, E = (rng.standard_normal((n, m)), rng.standard_normal((p, n)),
               rng.standard_normal((n, l)))

    def g(t, x):
        return 0.3 * np.sin(x) + (np.nan if t >= TN else 0.0)
    return nc.NCSModel(A, B, C, E, g=g, gamma=0.3, lam=2.0, name=f'nan{n}{m}{p}{l}')


SIZES = [(2, 1, 1, 1), (3, 2, 2, 2), (4, 3, 3, 2)]


@pytest.mark.parametrize('size', SIZES)
def test_nan_state_is_a_divergence(size):
    model = nan_model(*size, seed=sum(size))
    gains = nc.design_pole_placement(model)
    T, k = nan_step()
    res = simulate_batch(model, runs=3, scenario='case2-disturbed', gains=gains,
                         duration=DURATION, dt=DT, store=('y', 'u'))
    assert res.diverged.tolist() == [True] * 3
    np.testing.assert_array_equal(res.diverged_at, np.full(3, T[k]))
    np.testing.assert_array_equal(res.simulated_s, np.full(3, T[k]))
    assert res.stable_fraction == 0.0
    # documented: the norm of a state that is not finite is reported as inf
    np.testing.assert_array_equal(res.diverged_norm, np.full(3, np.inf))
    for j in range(3):
        assert np.all(np.isfinite(res.y[j][:, :k])) and np.all(np.isfinite(res.u[j][:, :k]))
        assert np.all(np.isnan(res.y[j][:, k:]))
        assert res.metrics[j]['diverged'] is True


def test_nan_state_of_a_plant_without_a_state_test():
    # a user's ct.nlsys plant declares no state_norm: the engine's own test
    # (every state of the loop finite) must catch the NaN, with norm inf
    model = nan_model(3, 2, 2, 2, seed=7)
    gains = nc.design_pole_placement(model)
    A, B, E, C = model.A, model.B, model.E, model.C

    def upd(t, x, u, params):
        def f(s, xs):
            return A @ xs + model.g(s, xs) + B @ u[:2] + E @ u[2:4]
        return rk4_step(f, t, x, DT)
    plant = ct.nlsys(upd, lambda t, x, u, params: np.concatenate([C @ x] * 2),
                     inputs=['z[0]', 'z[1]', 'f[0]', 'f[1]'],
                     outputs=['y[0]', 'y[1]', 'ym[0]', 'ym[1]'],
                     states=3, name='userplant', dt=DT)
    T, k = nan_step()
    res = simulate_batch(model, runs=2, scenario='nofault', gains=gains,
                         duration=DURATION, dt=DT, store=('y',), plant=plant)
    assert res.diverged.tolist() == [True, True]
    np.testing.assert_array_equal(res.diverged_at, [T[k], T[k]])
    np.testing.assert_array_equal(res.diverged_norm, [np.inf, np.inf])
    assert np.all(np.isfinite(res.y[0][:, :k])) and np.all(np.isnan(res.y[0][:, k:]))


def test_nan_state_is_a_divergence_in_the_compiled_engine():
    # the compiled kernel (numba) applies the same test: same step, same truncation
    pytest.importorskip('numba')
    model = nan_model(3, 2, 2, 2, seed=7)
    gains = nc.design_pole_placement(model)
    T, k = nan_step()
    with warnings.catch_warnings():
        warnings.simplefilter('error', CompiledFallbackWarning)   # really compiled
        res = simulate_batch(model, runs=2, scenario='case2-disturbed', gains=gains,
                             duration=DURATION, dt=DT, store=('y',), engine='compiled')
    assert res.diverged.tolist() == [True, True]
    np.testing.assert_array_equal(res.diverged_at, [T[k], T[k]])
    assert np.all(np.isfinite(res.y[:, :, :k])) and np.all(np.isnan(res.y[:, :, k:]))


@pytest.mark.parametrize('engine', ['fast', 'compiled'])
def test_nan_state_in_continuous_time_has_norm_inf(engine):
    # continuous simulate: the plant's state turns NaN once t >= TN; the
    # divergence is reported at the first evaluation on a NaN state (after
    # the solver's step across TN, whose length it chooses), with the
    # documented norm inf (never NaN, the value of "no divergence")
    model = nan_model(2, 1, 1, 1, seed=5)
    clsys = nc.create_ncs_iosystem(model, gains=nc.design_pole_placement(model),
                                   scenario='case1')
    with warnings.catch_warnings():
        warnings.simplefilter('error', CompiledFallbackWarning)
        with pytest.raises(nc.SimulationDivergedError) as info:
            nc.simulate(clsys, np.arange(0, DURATION + 1e-9, DT), engine=engine)
    assert info.value.norm == np.inf
    assert TN < info.value.time < DURATION
