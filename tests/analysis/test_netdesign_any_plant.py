"""design_for_network on plants other than the robot: it returns a certified design.

Each design's claim ``rho <= rho_max`` is re-checked by a scaled
coupled-Lyapunov certificate written here with the explicit mode matrices
(``jls.mode_matrix``) and the chain's transition matrix, not with the
structured moment operator the design used: if ``V_i > 0`` and
``rho0 V_i - A_i^T (sum_j P_ij V_j) A_i > 0`` for every mode, the
second-moment operator's spectral radius is below ``rho0`` (Costa, Fragoso
and Marques, Discrete-Time Markov Jump Linear Systems, Thm 3.9, scaled).
A short Monte Carlo of the linear loop over the channel (the batched
engine, which shares no code with the moment analysis) must stay stable.
"""

import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from ncsftc_control import NCSModel
from ncsftc_control.analysis.jumpsystem import linear_copy
from ncsftc_control.analysis.netdesign import design_for_network
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.network import Exponential, NetworkSpec

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
from plants import cart_pole  # noqa: E402

#: Certifying analyses without the stationary cost and the Lyapunov exponent
QUICK = {'cost': False, 'lyapunov': False}


def scaled_certificate(jls, chain, rho0, maxiter=20000):
    """Explicit check that rho(T) < rho0: ``(ok, iterations)``.

    V = sum_k (T*/rho0)^k (I) until (T*/rho0)^N (I) <= I/2; then
    rho0 V - T*(V) = rho0 (I - (T*/rho0)^N (I)) > 0.  T*(V)_i =
    A_i^T (sum_j P_ij V_j) A_i with the dense mode matrices.
    """
    P = np.asarray(chain.P)
    A = np.array([jls.mode_matrix(int(a)) for a in chain.age])     # (S, nx, nx)
    S, nx = P.shape[0], A.shape[1]

    def adjoint(V):
        mixed = np.tensordot(P, V, axes=(1, 0))                     # sum_j P_ij V_j
        return np.swapaxes(A, 1, 2) @ mixed @ A

    term = np.broadcast_to(np.eye(nx), (S, nx, nx)).copy()
    V = np.zeros_like(term)
    for it in range(1, maxiter + 1):
        V += term
        term = adjoint(term) / rho0
        term = (term + np.swapaxes(term, 1, 2)) / 2
        if it % 25 == 0 and np.linalg.eigvalsh(np.eye(nx) / 2 - term).min() > 0:
            break
    else:
        return False, maxiter
    V = (V + np.swapaxes(V, 1, 2)) / 2
    slack = rho0 * V - adjoint(V)
    slack = (slack + np.swapaxes(slack, 1, 2)) / 2
    ok = np.linalg.eigvalsh(V).min() > 0 and np.linalg.eigvalsh(slack).min() > 0
    return bool(ok), it


def _random_plant(seed, n, m, p, l, gamma):
    """A random plant, g = gamma sin(x[col]) in one row (as tests/design/test_lmi.py)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    E = rng.normal(size=(n, l))
    row, col = int(rng.integers(n)), int(rng.integers(n))

    def g(t, x):
        out = np.zeros_like(np.asarray(x, dtype=float))
        out[row] = gamma * np.sin(x[col])
        return out

    return NCSModel(A, B, C, E, g=g if gamma else None, gamma=gamma, lam=2.0)


def _check_certified(des, net, rho_max=0.99):
    res = des.analysis
    assert res.certificate['ok'] and res.rho <= rho_max
    ok, _ = scaled_certificate(res.info['jump_system'], res.info['chain'], rho_max)
    assert ok
    # the linear loop over the channel itself (batched engine) stays stable
    b = simulate_batch(linear_copy(des.model), runs=6, seed=3, scenario='case1',
                       gains=des.gains, network=net, duration=15.0,
                       store=('y', 'yd'), metrics=False)
    assert b.stable_fraction == 1.0
    assert np.all(np.isfinite(b.signals['y']))


def test_cart_pole_design_is_certified():
    # m = 1 input for p = 2 outputs: the feedforward tracks the cart position;
    # Exp(5) (mean delay 0.2 s): the observer decay rate must be at least
    # ~0.5 /s, for its mode alone keeps rho >= exp(-2 alpha_o h)
    plant = cart_pole(lam=2.0)
    net = NetworkSpec(Exponential(5.0))
    records = []
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        des = design_for_network(
            plant, net, outputs=[0], maxfev=0, callback=records.append, analysis=QUICK,
            knobs=({'controller_alpha': 0.5, 'observer_alpha': 1.0,
                    'observer_region': None},))
    _check_certified(des, net)
    # the callback saw one record per evaluation, the same as the history
    assert [r['step'] for r in records] == list(range(len(des.history)))
    assert [r['kind'] for r in records] == ['start', 'certify']
    assert records[-1]['certified'] and records[-1]['of'] == 0


# the plants of this set that certify with these two starts and 4 steps;
# (1, 3, 1, 2, 1, 0.05) and (2, 4, 2, 2, 1, 0.2) do not (best rho 0.99859
# and 1.08355: NetworkDesignError), see docs/network.md
RANDOM_PLANTS = [(0, 2, 1, 1, 1, 0.0), (3, 3, 2, 2, 2, 0.1)]


@pytest.mark.parametrize('seed,n,m,p,l,gamma', RANDOM_PLANTS)
def test_random_plant_design_is_certified(seed, n, m, p, l, gamma):
    model = _random_plant(seed, n, m, p, l, gamma)
    net = NetworkSpec(Exponential(10.0))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        des = design_for_network(model, net, outputs=[0], maxfev=4, analysis=QUICK,
                                 knobs=({}, {'controller_alpha': 0.5}))
    _check_certified(des, net)
    # every candidate of the search is in the history, with a verdict
    assert all(isinstance(r['feasible'], bool) for r in des.history)
    assert des.gains.info['step'] in [r['step'] for r in des.history]


def test_scaled_certificate_rejects_a_bound_below_rho():
    # the reference must fail when asked for less than the true rho: a bug
    # that made it always pass would make the tests above vacuous
    model = _random_plant(0, 2, 1, 1, 1, 0.0)
    net = NetworkSpec(Exponential(10.0))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        des = design_for_network(model, net, outputs=[0], maxfev=0, knobs=({},),
                                 analysis=QUICK)
    res = des.analysis
    jls, chain = res.info['jump_system'], res.info['chain']
    assert scaled_certificate(jls, chain, res.rho * 1.002)[0]
    assert not scaled_certificate(jls, chain, res.rho * 0.998, maxiter=3000)[0]
