"""The coupled-Lyapunov certificate refuses a system just outside mean-square stability.

The verdict of :func:`lyapunov_certificate` must rest on both re-checked
inequalities, :math:`V_i \\succ 0` and :math:`V_i - \\mathcal T^*(V)_i \\succ 0`.
A partial sum of the series :math:`\\sum_k \\mathcal T^{*k}(I)` is always
positive definite, so for a system with :math:`\\rho` slightly above 1 only
the margin re-check can refuse it; the exact solve of
:math:`V - \\mathcal T^*(V) = I` always has the margin :math:`I`, so there
only the :math:`V \\succ 0` check can.

References, independent of the code under test: the dense Kronecker matrix
:math:`\\sum_i P_{ij} A_i \\otimes A_i` built from the dense mode matrices
(``JumpLinearSystem.mode_matrix``), its spectral radius by numpy's
``eigvals``, and the coupled inequalities evaluated on dense matrices with
numpy's ``eigvalsh``.  Models: seeded random jump systems of several sizes
(loop states, inputs, taps), renewal and dense chains, scaled by bisection
on the dense spectral radius to rho = 1.0024, 0.995 and 0.9 (for the last,
the series is also iterated by hand on the dense matrices).  And the network
analysis of a loop far outside (rho > 1) attempts no certificate at all.
"""

import functools
import warnings

import numpy as np
import pytest
from plants import random_chain
from plants import random_jump_system as random_jls

import ncsftc_control as nc
from ncsftc_control.analysis import analyze_network
from ncsftc_control.analysis.msanalysis import MomentOperator, lyapunov_certificate
from ncsftc_control.network import Exponential, NetworkSpec


def modes(jls, age):
    return np.stack([jls.mode_matrix(int(a)) for a in age])


def dense_rho(jls, P, age):
    """Spectral radius of sum_i P_ij A_i (x) A_i (numpy's eigvals: the reference)."""
    A = modes(jls, age)
    S, n2 = P.shape[0], jls.nx ** 2
    T = np.zeros((S * n2, S * n2))
    for i in range(S):
        blk = np.kron(A[i], A[i])
        for j in range(S):
            T[j * n2:(j + 1) * n2, i * n2:(i + 1) * n2] = P[i, j] * blk
    return float(max(abs(np.linalg.eigvals(T))))


@functools.cache
def at_rho(seed, nl, m, K, renewal, target):
    """A random system whose loop matrix is scaled until its dense rho equals `target`."""
    P, _, age = random_chain(np.random.default_rng(seed + 1), K,
                             'renewal' if renewal else 'dense')
    lo, hi = 0.05, 3.0
    for _ in range(36):
        mid = (lo + hi) / 2
        jls = random_jls(np.random.default_rng(seed), nl, m, K, scale=mid)
        lo, hi = (mid, hi) if dense_rho(jls, P, age) < target else (lo, mid)
    jls = random_jls(np.random.default_rng(seed), nl, m, K, scale=(lo + hi) / 2)
    return jls, P, age


def dense_margins(jls, P, age, V):
    """(min eig of V_i - A_i^T (sum_j P_ij V_j) A_i, min eig of V_i), both over max|eig V|."""
    A = modes(jls, age)
    adj = np.swapaxes(A, 1, 2) @ np.einsum('ij,jab->iab', P, V) @ A
    gap = V - adj
    ev = np.linalg.eigvalsh((V + np.swapaxes(V, 1, 2)) / 2)
    scale = np.abs(ev).max()
    gap_min = np.linalg.eigvalsh((gap + np.swapaxes(gap, 1, 2)) / 2)[:, 0].min()
    return gap_min / scale, ev[:, 0].min() / scale


CASES = [(2, 1, 3, True, 11), (3, 2, 2, False, 12), (4, 1, 2, True, 13), (2, 1, 4, False, 14)]


@pytest.mark.parametrize('nl,m,K,renewal,seed', CASES)
def test_just_unstable_system_is_not_certified(nl, m, K, renewal, seed):
    jls, P, age = at_rho(seed, nl, m, K, renewal, 1.0024)
    rho = dense_rho(jls, P, age)
    assert rho == pytest.approx(1.0024, abs=1e-7)
    op = MomentOperator(jls, P, age)
    # rho unknown: the series is tried first (its partial sums are positive
    # definite, only the margin can refuse them), then the exact solve
    for kwargs in ({}, {'solve': False, 'maxiter': 200}, {'series': 50}):
        cert = lyapunov_certificate(op, **kwargs)
        assert cert['ok'] is False, kwargs
        assert cert['V'] is None
        assert 're-check failed' in cert['reason']
    # rho given: the dense solve, whose gap is exactly I; only V > 0 refuses it
    cert = lyapunov_certificate(op, rho=rho)
    assert cert['ok'] is False and cert['method'] == 'dense'
    assert cert['min_margin'] > 0 and cert['min_eig_V'] < 0


@pytest.mark.parametrize('nl,m,K,renewal,seed', CASES)
def test_just_stable_system_is_certified_with_the_dense_margins(nl, m, K, renewal, seed):
    jls, P, age = at_rho(seed, nl, m, K, renewal, 0.995)
    op = MomentOperator(jls, P, age)
    for kwargs in ({}, {'rho': dense_rho(jls, P, age)}):
        cert = lyapunov_certificate(op, **kwargs)
        assert cert['ok'] is True, cert['reason']
        margin, veig = dense_margins(jls, P, age, cert['V'])
        assert margin > 1e-9 and veig > 1e-9
        # the reported margins are the dense ones (relative to the largest eigenvalue of V)
        np.testing.assert_allclose(cert['min_margin'], margin, rtol=1e-6)
        np.testing.assert_allclose(cert['min_eig_V'], veig, rtol=1e-6)


@pytest.mark.parametrize('nl,m,K,renewal,seed', CASES)
def test_series_stops_at_the_first_step_below_target(nl, m, K, renewal, seed):
    # the series by hand on dense matrices: T*^N(I) = A^T (P T*^{N-1}(I)) A;
    # it must stop at the first N with max_i trace(T*^N(I)_i) <= 1 - target
    # and return the partial sum of the first N + 1 terms
    jls, P, age = at_rho(seed, nl, m, K, renewal, 0.9)
    A = modes(jls, age)
    target = 0.5
    Tk = np.broadcast_to(np.eye(jls.nx), (len(age), jls.nx, jls.nx)).copy()
    V = Tk.copy()
    N = 0
    while N == 0 or np.trace(Tk, axis1=1, axis2=2).max() > 1 - target:
        Tk = np.swapaxes(A, 1, 2) @ np.einsum('ij,jab->iab', P, Tk) @ A
        V += Tk
        N += 1
    op = MomentOperator(jls, P, age)
    cert = lyapunov_certificate(op, check_every=1, target=target, solve=False,
                                maxiter=2000)
    assert cert['ok'] and cert['method'] == 'series'
    assert cert['iterations'] == N
    np.testing.assert_allclose(cert['V'], V, rtol=1e-10, atol=1e-12)


def test_analysis_of_an_unstable_loop_attempts_no_certificate():
    # rho >= 1: no certificate can exist, so none is attempted (no method,
    # no iterations), and the reason says so; rho by the dense reference is
    # not needed here, the loop is far outside (rho 1.29, see README)
    robot = nc.single_link_robot()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.default_gains(robot)
    res = analyze_network(robot, gains, NetworkSpec(Exponential(1.0)), lyapunov=False,
                          cost=False, tail=1e-6)
    assert res.rho > 1 and not res.mean_square_stable
    cert = res.certificate
    assert cert['ok'] is False and cert['method'] is None and cert['iterations'] == 0
    assert cert['reason'] == f'rho = {res.rho:.6g} >= 1: no certificate exists'
