"""The fused second-moment operator and its Krylov/Davidson solvers against dense references.

References, all independent of the code under test:

* the explicit mode sum ``sum_i P_ij A_i Q_i A_i^T`` with the dense mode
  matrices (``JumpLinearSystem.mode_matrix``) and the dense Kronecker matrix
  ``sum_i P_ij A_i (x) A_i``;
* numpy's ``eigvals`` (the spectral radius) and ``solve`` (the certificate's
  ``V - T*(V) = I`` and the stationary ``Q - T(Q) = R``) on that matrix;
* a hand-written step-by-step simulation (dense mode matrices, renormalised
  every step) for the Lyapunov exponent, drawing the same random numbers.

Models: seeded random jump systems of several sizes (loop states, inputs,
taps, chain states), renewal chains ('newest'), dense chains, chains with
more states than taps and repeated ages, and the exact 'last' age chain.
"""

import numpy as np
import pytest
from plants import random_chain
from plants import random_jump_system as random_jls
from threadpoolctl import threadpool_limits

import ncsftc_control as nc
from ncsftc_control.analysis import momentop, msanalysis
from ncsftc_control.analysis._momentsolve import _MeanField, _solve_equation
from ncsftc_control.analysis.agechain import age_chain
from ncsftc_control.analysis.jumpsystem import JumpLinearSystem
from ncsftc_control.analysis.msanalysis import (
    MomentOperator,
    lyapunov_certificate,
    spectral_radius,
    stationary_moments,
    top_lyapunov_exponent,
)
from ncsftc_control.network import Exponential, NetworkSpec


@pytest.fixture(autouse=True)
def one_blas_thread():
    """The dense references on one BLAS thread (a second one only contends on a shared machine)."""
    with threadpool_limits(limits=1, user_api='blas'):
        yield


def scaled(jls, factor):
    """The same jump system with its loop matrix multiplied by `factor`."""
    kw = {f: getattr(jls, f) for f in jls.__dataclass_fields__}
    kw['Al'] = jls.Al * factor
    return JumpLinearSystem(**kw)


def last_chain():
    """The exact 'last' age chain of a fast channel: 192 states, K = 8, ages repeated."""
    chain = age_chain(NetworkSpec(Exponential(300.0), protocol='last'),
                      model=nc.single_link_robot(), tail=1e-6)
    return np.asarray(chain.P), np.asarray(chain.pi), np.asarray(chain.age), chain.K


def modes(jls, age):
    return np.stack([jls.mode_matrix(int(a)) for a in age])


def mode_sum(jls, P, age, Q):
    """sum_i P_ij A_i Q_i A_i^T with the dense mode matrices (reference)."""
    A = modes(jls, age)
    return np.einsum('ij,iab->jab', P, A @ Q @ np.swapaxes(A, 1, 2))


def mode_sum_adjoint(jls, P, age, V):
    """A_i^T (sum_j P_ij V_j) A_i with the dense mode matrices (reference)."""
    A = modes(jls, age)
    return np.swapaxes(A, 1, 2) @ np.einsum('ij,jab->iab', P, V) @ A


def kron_operator(jls, P, age):
    """Dense sum_i P_ij (A_i kron A_i) on the stacked row-major vec(Q_i) (reference)."""
    S, nx = P.shape[0], jls.nx
    n2 = nx * nx
    T = np.zeros((S * n2, S * n2))
    for i, Ai in enumerate(modes(jls, age)):
        blk = np.kron(Ai, Ai)
        for j in range(S):
            T[j * n2:(j + 1) * n2, i * n2:(i + 1) * n2] = P[i, j] * blk
    return T


def sym_random(rng, S, nx):
    Q = rng.standard_normal((S, nx, nx))
    return Q + np.swapaxes(Q, 1, 2)


def build(seed, nl, m, K, kind, scale=0.9, S=None):
    rng = np.random.default_rng(seed)
    if kind == 'last':
        P, pi, age, K = last_chain()
        jls = random_jls(rng, nl, m, K, scale=scale)
    else:
        jls = random_jls(rng, nl, m, K, scale=scale)
        P, pi, age = random_chain(rng, K, kind, S)
    return rng, jls, P, pi, age


OPERATOR_CASES = [(2, 1, 3, 'renewal', None), (3, 2, 4, 'dense', None),
                  (4, 1, 6, 'renewal', None), (5, 3, 2, 'dense', None),
                  (2, 2, 1, 'renewal', None), (3, 1, 5, 'ages', 9),
                  (6, 2, 7, 'renewal', None), (3, 1, 8, 'last', None)]


@pytest.mark.parametrize('small_mix', [0, 10 ** 12])
@pytest.mark.parametrize('nl,m,K,kind,S', OPERATOR_CASES)
def test_operator_matches_the_mode_sum(monkeypatch, nl, m, K, kind, S, small_mix):
    # small_mix 0: every mixing by the renewal chain's running sum (or the
    # one-thread product for the others); 10**12: every mixing one matrix product
    monkeypatch.setattr(momentop, '_SMALL_MIX', small_mix)
    rng, jls, P, pi, age = build(100 + nl * 10 + K, nl, m, K, kind, S=S)
    op = MomentOperator(jls, P, age)
    assert (op._renewal is not None) == (kind == 'renewal')
    Q = sym_random(rng, len(age), jls.nx)
    A = modes(jls, age)
    At = np.swapaxes(A, 1, 2)
    for got, ref in ((op(Q), mode_sum(jls, P, age, Q)),
                     (op.adjoint(Q), mode_sum_adjoint(jls, P, age, Q)),
                     (jls.congruence(Q, age), A @ Q @ At),
                     (jls.congruence_transpose(Q, age), At @ Q @ A),
                     (op.mix(Q), np.einsum('ij,iab->jab', P, Q)),
                     (op.mix_transpose(Q), np.einsum('ij,jab->iab', P, Q))):
        assert np.abs(got - ref).max() <= 1e-12 * np.abs(ref).max()
    # into a given (dirty) buffer: every entry is written
    out = np.full_like(Q, np.nan)
    np.testing.assert_allclose(op(Q, out=out), mode_sum(jls, P, age, Q), rtol=0,
                               atol=1e-12 * np.abs(Q).max())
    with pytest.raises(ValueError, match='out'):
        jls.congruence(Q, age, out=Q)


@pytest.mark.parametrize('small_mix', [0, 10 ** 12])
@pytest.mark.parametrize('kind', ['renewal', 'dense'])
def test_mixing_of_complex_stacks(monkeypatch, kind, small_mix):
    # the mean phasors are mixed as complex (S, nx) stacks (reference: einsum)
    monkeypatch.setattr(momentop, '_SMALL_MIX', small_mix)
    rng, jls, P, pi, age = build(17, 3, 1, 6, kind)
    op = MomentOperator(jls, P, age)
    Y = rng.standard_normal((6, jls.nx)) + 1j * rng.standard_normal((6, jls.nx))
    np.testing.assert_allclose(op.mix(Y), np.einsum('ij,ia->ja', P, Y), rtol=1e-13, atol=0)
    np.testing.assert_allclose(op.mix_transpose(Y), np.einsum('ij,ja->ia', P, Y),
                               rtol=1e-13, atol=0)


@pytest.mark.parametrize('nl,m,K,kind', [(2, 1, 3, 'renewal'), (3, 2, 3, 'dense')])
def test_operator_matches_the_kronecker_matrix(nl, m, K, kind):
    rng, jls, P, pi, age = build(7 + nl, nl, m, K, kind)
    op = MomentOperator(jls, P, age)
    T = kron_operator(jls, P, age)
    Q = sym_random(rng, K, jls.nx)
    np.testing.assert_allclose(op(Q).ravel(), T @ Q.ravel(), rtol=0,
                               atol=1e-12 * np.abs(T @ Q.ravel()).max())
    np.testing.assert_allclose(op.adjoint(Q).ravel(), T.T @ Q.ravel(), rtol=0,
                               atol=1e-12 * np.abs(T.T @ Q.ravel()).max())


@pytest.mark.parametrize('adjoint', [False, True])
@pytest.mark.parametrize('c', [1.0, 0.8])
def test_mean_field_solves_its_equation(adjoint, c):
    # X - c sum_i w_i A_i X A_i^T = B (adjoint: A_i^T X A_i), checked with the
    # dense mode matrices
    rng, jls, P, pi, age = build(3, 4, 2, 5, 'ages', S=8)
    mf = _MeanField(jls, age, pi, adjoint=adjoint, c=c)
    B = sym_random(rng, 1, jls.nx)[0]
    X = mf(B)
    A = modes(jls, age)
    At = np.swapaxes(A, 1, 2)
    spread = At @ X @ A if adjoint else A @ X @ At
    resid = X - c * np.tensordot(pi, spread, axes=1) - B
    assert np.abs(resid).max() <= 1e-9 * np.abs(X).max()


def dense_rho(jls, P, age):
    return max(abs(np.linalg.eigvals(kron_operator(jls, P, age))))


def near_one(seed, nl, m, K, kind, target, S=None):
    """A random system whose loop matrix is scaled until rho = target (bisection on dense rho)."""
    rng, jls, P, pi, age = build(seed, nl, m, K, kind, scale=1.0, S=S)
    lo, hi = 0.1, 3.0
    for _ in range(32):
        mid = (lo + hi) / 2
        lo, hi = (mid, hi) if dense_rho(scaled(jls, mid), P, age) < target else (lo, mid)
    return scaled(jls, (lo + hi) / 2), P, pi, age


RHO_CASES = [(2, 1, 3, 'renewal', None), (3, 1, 4, 'dense', None),
             (4, 2, 3, 'renewal', None), (3, 1, 3, 'ages', 6), (2, 2, 2, 'dense', None)]


@pytest.mark.parametrize('nl,m,K,kind,S', RHO_CASES)
@pytest.mark.parametrize('scale', [0.9, 0.999, 1.3])
def test_spectral_radius_matches_dense_eigenvalues(nl, m, K, kind, S, scale):
    # scale 0.9: the random loop as drawn; 0.999 and 1.3: rescaled to that rho
    if scale == 0.9:
        _, jls, P, pi, age = build(200 + nl * 10 + K, nl, m, K, kind, S=S)
    else:
        jls, P, pi, age = near_one(200 + nl * 10 + K, nl, m, K, kind, scale, S=S)
    op = MomentOperator(jls, P, age)
    ref = dense_rho(jls, P, age)
    rho, info = spectral_radius(op, pi=pi, method='davidson')
    assert info['method'] == 'davidson (two-sided)'
    assert rho == pytest.approx(ref, rel=1e-8)
    assert np.linalg.eigvalsh(info['eigvec']).min() >= -1e-6 * np.abs(info['eigvec']).max()
    # the default picks dense eigenvalues for these small operators
    assert spectral_radius(op, pi=pi)[0] == pytest.approx(ref, rel=1e-10)


def test_spectral_radius_on_the_last_chain_matches_arnoldi():
    # 192 chain states: no dense reference; ARPACK on the lifted operator
    # (the other method, to its own tight tolerance) is the reference
    _, jls, P, pi, age = build(5, 3, 1, 8, 'last', scale=0.95)
    op = MomentOperator(jls, P, age)
    rho, info = spectral_radius(op, pi=pi)
    ref, _ = spectral_radius(op, pi=pi, method='arnoldi', tol=1e-13, lift=5)
    assert info['method'] == 'davidson (two-sided)'
    assert rho == pytest.approx(ref, rel=1e-8)


def test_loose_warm_start_of_a_search():
    # the design search's call: a nearby operator, its eigenvector as start,
    # tol 1e-6: accurate to that, and cheaper than a cold start
    _, jls, P, pi, age = build(11, 4, 1, 6, 'renewal', scale=0.95)
    op = MomentOperator(jls, P, age)
    _, info = spectral_radius(op, pi=pi, method='davidson')
    near = MomentOperator(scaled(jls, 1.002), P, age)
    ref = dense_rho(near.jls, P, age)
    rho, warm = spectral_radius(near, pi=pi, v0=info['eigvec'], warm=40, tol=1e-6,
                                ncv=8, method='davidson')
    assert rho == pytest.approx(ref, rel=1e-5)
    _, cold = spectral_radius(near, pi=pi, method='davidson')
    assert warm['applications'] < cold['applications']


def check_inequalities(jls, P, age, V):
    """The coupled Lyapunov inequalities on dense matrices."""
    gap = V - mode_sum_adjoint(jls, P, age, V)
    assert np.linalg.eigvalsh((gap + np.swapaxes(gap, 1, 2)) / 2).min() > 0
    assert np.linalg.eigvalsh(V).min() > 0


@pytest.mark.parametrize('scale', [0.99, 0.999, 1.3])
def test_certificate_by_gmres(monkeypatch, scale):
    # DENSE_MAX = 0: the solve is GMRES whatever the size; the series is
    # skipped (rho given, the series would need more than 50 steps, or no
    # certificate exists); V solves V - T*(V) = I (numpy's solve, reference)
    monkeypatch.setattr(msanalysis, 'DENSE_MAX', 0)
    jls, P, pi, age = near_one(31, 3, 1, 4, 'renewal', scale)
    op = MomentOperator(jls, P, age)
    rho = dense_rho(jls, P, age)
    cert = lyapunov_certificate(op, rho=rho)
    assert cert['ok'] == (rho < 1)
    assert cert['method'] == 'krylov' and cert['iterations'] == 0
    if cert['ok']:
        check_inequalities(jls, P, age, cert['V'])
        T = kron_operator(jls, P, age)
        ref = np.linalg.solve(np.eye(T.shape[0]) - T.T, np.tile(np.eye(jls.nx).ravel(), 4))
        np.testing.assert_allclose(cert['V'].ravel(), ref, rtol=0,
                                   atol=1e-8 * np.abs(ref).max())
    else:
        assert 're-check failed' in cert['reason']


def test_certificate_verdict_is_the_recheck(monkeypatch):
    # a solve that returns a wrong V (minus the solution: negative definite,
    # though the solve converged) must not certify
    monkeypatch.setattr(msanalysis, 'DENSE_MAX', 0)
    jls, P, pi, age = near_one(31, 3, 1, 4, 'renewal', 0.999)
    op = MomentOperator(jls, P, age)

    def wrong(op_, B, X0, rtol, budget, *, adjoint=False, pi=None):
        X, res, method = _solve_equation(op_, B, X0, rtol, budget, adjoint=adjoint)
        return -X, res, method

    monkeypatch.setattr(msanalysis, '_solve_equation', wrong)
    cert = lyapunov_certificate(op, rho=0.999)
    assert not cert['ok'] and cert['V'] is None
    assert 're-check failed' in cert['reason']


def test_certificate_series_when_short():
    # rho well below 1: the short series is kept, and checked the same way
    _, jls, P, pi, age = build(41, 3, 1, 4, 'dense', scale=0.3)
    op = MomentOperator(jls, P, age)
    rho = dense_rho(jls, P, age)
    cert = lyapunov_certificate(op, rho=rho)
    assert cert['ok'] and cert['method'] == 'series' and cert['iterations'] <= 50
    check_inequalities(jls, P, age, cert['V'])


def dense_noise_moments(jls, P, age, pi, Sig):
    """Stacked Q solving (I - T) Q = R for white noise (numpy's solve, reference)."""
    T = kron_operator(jls, P, age)
    R = np.concatenate([pi[j] * (jls.Bw @ Sig @ jls.Bw.T).ravel() for j in range(len(age))])
    return np.linalg.solve(np.eye(T.shape[0]) - T, R).reshape(len(age), jls.nx, jls.nx)


@pytest.mark.parametrize('nl,m,K,kind,scale', [(4, 1, 12, 'renewal', 0.95),
                                               (3, 2, 7, 'dense', 0.9)])
def test_stationary_moment_by_gmres_beyond_dense_max(nl, m, K, kind, scale):
    # S nx^2 = 3072 and 2107 (> 2500 for the first): with rho given, the
    # fixed point is skipped and the Krylov solve runs on the operator itself
    _, jls, P, pi, age = build(50 + K, nl, m, K, kind, scale=scale)
    op = MomentOperator(jls, P, age)
    rho = dense_rho(jls, P, age) if K * jls.nx ** 2 <= 2200 else \
        spectral_radius(op, pi=pi)[0]
    Sig = np.diag([0.3, 0.7])
    res = stationary_moments(op, jls, pi, noise_cov=Sig, rho=rho)
    assert res['method'] == ('krylov' if K * jls.nx ** 2 > msanalysis.DENSE_MAX else 'dense')
    Qref = dense_noise_moments(jls, P, age, pi, Sig)
    np.testing.assert_allclose(res['moments'], Qref, rtol=0, atol=1e-9 * np.abs(Qref).max())
    Eref = jls.Cx @ Qref.sum(axis=0) @ jls.Cx.T + jls.De @ Sig @ jls.De.T
    np.testing.assert_allclose(res['error_cov'], Eref, rtol=1e-9)


def test_stationary_moment_on_the_last_chain():
    # 192 states, no dense reference: the hand-written fixed point
    # Q <- sum_i P_ij A_i Q_i A_i^T + R with the dense mode matrices
    _, jls, P, pi, age = build(9, 3, 1, 8, 'last', scale=0.9)
    op = MomentOperator(jls, P, age)
    rho, _ = spectral_radius(op, pi=pi)
    Sig = np.eye(2)
    res = stationary_moments(op, jls, pi, noise_cov=Sig, rho=rho)
    R = pi[:, None, None] * (jls.Bw @ Sig @ jls.Bw.T)[None]
    Q = R.copy()
    for _ in range(int(np.log(1e-14) / np.log(rho)) + 50):
        Q = mode_sum(jls, P, age, Q) + R
    np.testing.assert_allclose(res['moments'], Q, rtol=0, atol=1e-9 * np.abs(Q).max())


def stepwise_lyapunov(jls, P, age, pi, steps, paths, seed, burn):
    """The exponent step by step: dense modes, renormalised every step, same draws."""
    rng = np.random.default_rng(seed)
    S = P.shape[0]
    cum = np.cumsum(P, axis=1)
    cum[:, -1] = 1.0
    s = rng.choice(S, size=paths, p=pi / pi.sum())
    X = rng.standard_normal((paths, jls.nx, 1))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    u = rng.random((steps + burn, paths))
    A = modes(jls, age)
    total = np.zeros(paths)
    for k in range(steps + burn):
        X = A[s] @ X
        nrm = np.linalg.norm(X, axis=1)[:, 0]
        if k >= burn:
            total += np.log(nrm)
        X /= nrm[:, None, None]
        s = np.minimum((cum[s] < u[k][:, None]).sum(axis=1), S - 1)
    per = total / steps
    return per.mean(), per.std(ddof=1) / np.sqrt(paths)


@pytest.mark.parametrize('nl,m,K,kind,scale', [(3, 2, 4, 'renewal', 0.9),
                                               (4, 1, 6, 'ages', 1.2),
                                               (2, 1, 8, 'last', 0.99)])
def test_lyapunov_exponent_matches_stepwise_simulation(nl, m, K, kind, scale):
    _, jls, P, pi, age = build(60 + K, nl, m, K, kind, scale=scale, S=9)
    got = top_lyapunov_exponent(jls, P, age, pi, steps=1500, paths=5, seed=3, burn=100)
    ref = stepwise_lyapunov(jls, P, age, pi, 1500, 5, 3, 100)
    assert got[0] == pytest.approx(ref[0], rel=1e-10)
    assert got[1] == pytest.approx(ref[1], rel=1e-8)


def test_bad_method_names_the_argument():
    _, jls, P, pi, age = build(1, 2, 1, 3, 'renewal')
    with pytest.raises(ValueError, match="method must be one of .* received 'power'"):
        spectral_radius(MomentOperator(jls, P, age), method='power')


@pytest.mark.parametrize('kind,K,S', [('renewal', 1, None), ('renewal', 6, None),
                                      ('renewal', 40, None), ('dense', 5, None),
                                      ('ages', 4, 9), ('age chain', None, None)])
def test_mode_paths_follow_the_definition(kind, K, S):
    # reference: the chain stepped by its definition, s <- #{j: cum[s, j] < u}
    from ncsftc_control.analysis.msanalysis import _mode_paths
    rng = np.random.default_rng(17)
    if kind == 'age chain':             # the robot's 'newest' chain over Exp(1)
        chain = age_chain(NetworkSpec(Exponential(1.0)), model=nc.single_link_robot(),
                          tail=1e-9)
        P = np.asarray(chain.P)
    else:
        P, _, _ = random_chain(rng, K, kind, S)
    cum = np.cumsum(P, axis=1)
    cum[:, -1] = 1.0
    n = P.shape[0]
    u = rng.random((3000, 7))
    u[5, 2] = cum[-1, 0]                # a draw exactly on an entry (a tie: not below)
    s0 = rng.integers(0, n, 7)
    ref = np.empty(u.shape, dtype=np.int64)
    s = s0.copy()
    for k in range(u.shape[0]):
        ref[k] = s
        s = np.minimum((cum[s] < u[k][:, None]).sum(axis=1), n - 1)
    np.testing.assert_array_equal(_mode_paths(cum, s0, u), ref)
    if kind in ('renewal', 'age chain') and n > 1:
        # the renewal chains take the running minimum (no loop), checked step by step
        from ncsftc_control.analysis.msanalysis import _renewal_paths
        np.testing.assert_array_equal(_renewal_paths(cum, s0, u), ref)
