"""Tests of msanalysis: the second-moment operator, rho, certificate, cost.

The references are independent: the dense Kronecker form of the operator
(sum_i P_ij A_i (x) A_i, built from dense mode matrices), numpy's
eigenvalues and linear solves on it, and the analytic Lyapunov exponent of a
scalar jump system.  Models are seeded random jump systems of several sizes.
"""

import numpy as np
import pytest

from ncsftc_control.analysis import _momentsolve
from ncsftc_control.analysis.jumpsystem import JumpLinearSystem
from ncsftc_control.analysis.msanalysis import (
    MomentOperator,
    lyapunov_certificate,
    spectral_radius,
    stationary_moments,
    top_lyapunov_exponent,
)


def random_jls(rng, nl, m, K, nw=2, scale=0.9):
    """A random loop with a K-tap input buffer (stable-ish loop matrix)."""
    Al = rng.standard_normal((nl, nl))
    Al *= scale / max(abs(np.linalg.eigvals(Al)))
    Bz = 0.3 * rng.standard_normal((nl, m))
    Cu = 0.3 * rng.standard_normal((m, nl))
    Bl = rng.standard_normal((nl, nw))
    Du = rng.standard_normal((m, nw))
    Ce = rng.standard_normal((1, nl))
    De = rng.standard_normal((1, nw))
    return JumpLinearSystem(Al=Al, Bz=Bz, Bl=Bl, Cu=Cu, Du=Du, Ce=Ce, De=De,
                            Cf=np.zeros((0, nl)), K=K, m=m, dt=0.1,
                            loop_states=tuple(f'x{i}' for i in range(nl)),
                            inputs=tuple(f'w{i}' for i in range(nw)),
                            errors=('e[0]',), variant='test')


def random_chain(rng, K, renewal):
    """A random age chain: the 'newest' renewal form or a dense one."""
    if renewal:
        a = rng.uniform(0.05, 0.5, K)
        P = np.zeros((K, K))
        for i in range(K):
            P[i, :i + 1] = a[:i + 1] / max(1.0, a[:i + 1].sum() * 1.25)
            rest = 1 - P[i].sum()
            P[i, min(i + 1, K - 1)] += rest
    else:
        P = rng.uniform(0, 1, (K, K))
        P /= P.sum(axis=1, keepdims=True)
    w, v = np.linalg.eig(P.T)
    pi = np.real(v[:, np.argmin(abs(w - 1))])
    return P, pi / pi.sum(), np.arange(1, K + 1)


def dense_operator(jls, P, age):
    """sum_i P_ij (A_i kron A_i), acting on vec(Q_i) stacked (row-major)."""
    S, nx = P.shape[0], jls.nx
    A = [jls.mode_matrix(int(a)) for a in age]
    T = np.zeros((S * nx * nx, S * nx * nx))
    for i in range(S):
        blk = np.kron(A[i], A[i])
        for j in range(S):
            T[j * nx * nx:(j + 1) * nx * nx, i * nx * nx:(i + 1) * nx * nx] = \
                P[i, j] * blk
    return T, A


CASES = [(2, 1, 3, True), (3, 1, 4, False), (4, 2, 3, True), (5, 2, 2, False)]


@pytest.mark.parametrize('nl,m,K,renewal', CASES)
def test_operator_and_adjoint_match_dense(nl, m, K, renewal):
    rng = np.random.default_rng(nl * 10 + K)
    jls = random_jls(rng, nl, m, K)
    P, pi, age = random_chain(rng, K, renewal)
    op = MomentOperator(jls, P, age)
    assert (op._renewal is not None) == renewal
    Tden, A = dense_operator(jls, P, age)
    Q = rng.standard_normal((K, jls.nx, jls.nx))
    Q = Q + np.swapaxes(Q, 1, 2)
    np.testing.assert_allclose(op(Q).ravel(), Tden @ Q.ravel(), rtol=1e-12,
                               atol=1e-12)
    # adjoint: <T(Q), V> = <Q, T*(V)>
    V = rng.standard_normal(Q.shape)
    V = V + np.swapaxes(V, 1, 2)
    np.testing.assert_allclose(np.sum(op(Q) * V), np.sum(Q * op.adjoint(V)),
                               rtol=1e-11)


@pytest.mark.parametrize('nl,m,K,renewal', CASES)
def test_spectral_radius_matches_dense_eigenvalues(nl, m, K, renewal):
    rng = np.random.default_rng(100 + nl * 10 + K)
    jls = random_jls(rng, nl, m, K, scale=0.97)
    P, pi, age = random_chain(rng, K, renewal)
    op = MomentOperator(jls, P, age)
    Tden, _ = dense_operator(jls, P, age)
    ref = max(abs(np.linalg.eigvals(Tden)))
    rho, info = spectral_radius(op, pi=pi, lift=5, warm=20, ncv=8)
    assert rho == pytest.approx(ref, rel=1e-7)


@pytest.mark.parametrize('scale', [0.8, 1.3])
def test_certificate_exists_iff_rho_below_one(scale):
    rng = np.random.default_rng(7)
    jls = random_jls(rng, 3, 1, 3, scale=scale)
    P, pi, age = random_chain(rng, 3, True)
    op = MomentOperator(jls, P, age)
    rho, _ = spectral_radius(op, pi=pi, lift=5, warm=20, ncv=8)
    cert = lyapunov_certificate(op, maxiter=5000)
    assert cert['ok'] == (rho < 1)
    if cert['ok']:
        # re-check the coupled inequalities independently, on dense matrices
        V = cert['V']
        for i, a in enumerate(age):
            Ai = jls.mode_matrix(int(a))
            Vb = sum(P[i, j] * V[j] for j in range(len(age)))
            assert np.linalg.eigvalsh(V[i] - Ai.T @ Vb @ Ai).min() > 0
            assert np.linalg.eigvalsh(V[i]).min() > 0


def test_stationary_cost_matches_dense_solve():
    """Noise and one sinusoid: Q solves (I - T) q = r; phasors by a dense solve."""
    rng = np.random.default_rng(11)
    jls = random_jls(rng, 3, 1, 3, nw=2, scale=0.85)
    P, pi, age = random_chain(rng, 3, True)
    op = MomentOperator(jls, P, age)
    S, nx = 3, jls.nx
    A = [jls.mode_matrix(int(a)) for a in age]
    Bw = jls.Bw
    Sig = np.diag([0.3, 0.0])
    omega, What = 0.7, np.array([0.0, 1.0 - 0.5j])
    res = stationary_moments(op, jls, pi, sinusoids=[(omega, What)],
                             noise_cov=Sig, tol=1e-13)
    # dense mean phasors: c q_j - sum_i P_ij A_i q_i = pi_j Bw W
    c = np.exp(1j * omega * jls.dt)
    M = np.zeros((S * nx, S * nx), dtype=complex)
    for i in range(S):
        for j in range(S):
            M[j * nx:(j + 1) * nx, i * nx:(i + 1) * nx] -= P[i, j] * A[i]
    M += c * np.eye(S * nx)
    q = np.linalg.solve(M, np.concatenate([pi[j] * Bw @ What for j in range(S)]))
    q = q.reshape(S, nx)
    # forcing of the time-averaged second moment, then a dense solve
    R = np.zeros((S, nx, nx))
    for j in range(S):
        for i in range(S):
            qW = np.real(np.outer(q[i], np.conj(Bw @ What)))
            R[j] += P[i, j] * 0.5 * (A[i] @ qW + (A[i] @ qW).T
                                     + pi[i] * np.real(np.outer(Bw @ What,
                                                                np.conj(Bw @ What))))
        R[j] += pi[j] * Bw @ Sig @ Bw.T
    Tden, _ = dense_operator(jls, P, age)
    Qb = np.linalg.solve(np.eye(Tden.shape[0]) - Tden, R.ravel()).reshape(S, nx, nx)
    Cx, De = jls.Cx, jls.De
    Ee = Cx @ Qb.sum(0) @ Cx.T + De @ Sig @ De.T
    cross = 0.5 * np.real(np.outer(Cx @ q.sum(0), np.conj(De @ What)))
    Ee += cross + cross.T + 0.5 * np.real(np.outer(De @ What, np.conj(De @ What)))
    np.testing.assert_allclose(res['error_cov'], Ee, rtol=1e-9)


def test_stationary_cost_against_simulation_of_the_jump_system():
    """Time average of e^2 over a long simulated path (independent of T)."""
    rng = np.random.default_rng(5)
    jls = random_jls(rng, 3, 1, 3, nw=1, scale=0.8)
    P, pi, age = random_chain(rng, 3, True)
    op = MomentOperator(jls, P, age)
    res = stationary_moments(op, jls, pi, noise_cov=np.eye(1), tol=1e-12)
    N = 120000
    cum = np.cumsum(P, axis=1)
    s = np.zeros(N, dtype=int)
    u = rng.random(N)
    for k in range(1, N):
        s[k] = min(np.searchsorted(cum[s[k - 1]], u[k]), 2)
    W = rng.standard_normal((N, 1))
    out = jls.simulate(age[s], W)
    ms = np.mean(out['e'][1000:, 0] ** 2)
    # batch-means standard error of the time average
    blocks = out['e'][1000:, 0].reshape(-1, 1190) ** 2
    se = blocks.mean(axis=1).std(ddof=1) / np.sqrt(blocks.shape[0])
    assert abs(ms - res['error_cov'][0, 0]) < 4 * se


def test_lyapunov_exponent_analytic_delay_line():
    """x+ = a u_{k-1}, u = x: the mode matrix [[0, a], [1, 0]] grows by sqrt(a) per step."""
    a = 4.0
    jls = JumpLinearSystem(Al=np.zeros((1, 1)), Bz=np.full((1, 1), a),
                           Bl=np.zeros((1, 1)), Cu=np.ones((1, 1)),
                           Du=np.zeros((1, 1)), Ce=np.ones((1, 1)),
                           De=np.zeros((1, 1)), Cf=np.zeros((0, 1)), K=1, m=1,
                           dt=1.0, loop_states=('x',), inputs=('w',),
                           errors=('e',), variant='test')
    le, se = top_lyapunov_exponent(jls, np.ones((1, 1)), np.array([1]),
                                   np.ones(1), steps=400, paths=3, burn=50)
    assert le == pytest.approx(0.5 * np.log(a), rel=1e-3)


def test_lyapunov_exponent_against_independent_product_simulation():
    """Random two-age system with iid ages: dense products with another RNG."""
    rng = np.random.default_rng(21)
    jls = random_jls(rng, 3, 1, 2, scale=0.95)
    P = np.array([[0.6, 0.4], [0.6, 0.4]])
    pi = np.array([0.6, 0.4])
    age = np.array([1, 2])
    le, se = top_lyapunov_exponent(jls, P, age, pi, steps=20000, paths=16,
                                   seed=3)
    A = [jls.mode_matrix(1), jls.mode_matrix(2)]
    r2 = np.random.default_rng(99)
    per = []
    for _ in range(16):
        x = r2.standard_normal(jls.nx)
        x /= np.linalg.norm(x)
        tot = 0.0
        modes = r2.random(22000) < 0.4
        for k, md in enumerate(modes):
            x = A[int(md)] @ x
            nrm = np.linalg.norm(x)
            if k >= 2000:
                tot += np.log(nrm)
            x /= nrm
        per.append(tot / 20000)
    ref, ref_se = np.mean(per), np.std(per, ddof=1) / 4
    assert abs(le - ref) < 5 * np.hypot(se, ref_se)


def test_fixed_point_sees_through_transient_growth():
    # Q <- M Q + R with M a Jordan block (rho = 0.995, off-diagonal 1): the
    # increment M^k R grows like k 0.995^k for 200 steps before it decays,
    # as the increments of a non-normal moment operator can.  Reference:
    # the exact solution of (I - M) Q = R by numpy.  A 100-step contraction
    # window sees growth and gives up (checked below with that window); the
    # module's envelope over two 500-step windows must converge instead.
    M = np.array([[0.995, 1.0], [0.0, 0.995]])
    R = np.array([0.0, 1.0])
    ref = np.linalg.solve(np.eye(2) - M, R)

    def op(Q, out=None):
        out = np.empty_like(Q) if out is None else out
        out[...] = M @ Q
        return out

    Q, it, _, why = _momentsolve._fixed_point(op, R, np.zeros(2), 1e-10, 50000, None, None)
    assert why is None and it < 50000
    np.testing.assert_allclose(Q, ref, rtol=1e-8)
    short = pytest.MonkeyPatch()
    short.setattr(_momentsolve, '_WINDOW', 100)
    try:
        _, _, _, why = _momentsolve._fixed_point(op, R, np.zeros(2), 1e-10, 50000, None, None)
    finally:
        short.undo()
    assert why is not None and 'stalled' in why
