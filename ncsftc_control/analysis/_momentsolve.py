# _momentsolve.py - linear solves on the second-moment operator
r"""Linear solves on a second-moment operator (:mod:`~ncsftc_control.analysis.msanalysis`).

The fixed-point iteration :math:`Q \leftarrow \mathcal T(Q) + R` with a
convergence and stall monitor, a Krylov solve of
:math:`X - \mathcal A(X) = B` on stacked symmetric matrices (GMRES, then
BiCGSTAB) and the dense Kronecker matrix of :math:`\mathcal T` for small
operators: the fallbacks of the stationary moment and the certificate.
"""

import numpy as np
from scipy.sparse.linalg import LinearOperator, bicgstab, gmres

#: Steps per window of the fixed point's envelope (longer than the beats of
#: the complex eigenvalues beside the Perron root).
_WINDOW = 500


def _dense_operator(op):
    r"""Dense :math:`\sum_i P_{ij} A_i \otimes A_i` on the stacked row-major vec(Q_i)."""
    S, nx = op.S, op.nx
    n2 = nx * nx
    T = np.zeros((S * n2, S * n2))
    for i in range(S):
        Ai = op.jls.mode_matrix(int(op.age[i]))
        blk = np.kron(Ai, Ai)
        for j in np.nonzero(op.P[i])[0]:
            T[j * n2:(j + 1) * n2, i * n2:(i + 1) * n2] += op.P[i, j] * blk
    return T


def _krylov_solve(apply, B, X0, rtol, budget, lift=1):
    r"""Solve :math:`X - \mathcal A(X) = B` on stacked symmetric matrices.

    GMRES (restarted every 30 steps at most), then BiCGSTAB if
    GMRES stalls; `apply` is :math:`\mathcal T` or its adjoint.  With
    `lift` :math:`L > 1` the same solution is sought from the lifted
    equation :math:`X - \mathcal A^L(X) = \sum_{k<L} \mathcal A^k(B)`
    (a polynomial preconditioner: at a small step the eigenvalues of
    :math:`I - \mathcal A` crowd 0, those of :math:`I - \mathcal A^L` much
    less, so restarted GMRES stagnates far less).  `budget` counts
    applications of `apply`.  Returns the solution and the relative
    residual of the original equation.
    """
    shape = B.shape

    def sym(v):
        M = v.reshape(shape)
        return (M + np.swapaxes(M, 1, 2)) / 2

    def power(M):
        for _ in range(lift):
            M = apply(M)
        return M

    def residual(v):
        M = sym(v)
        return np.linalg.norm((M - apply(M)).ravel() - B.ravel()) / bn

    rhs, term = B.copy(), B
    for _ in range(lift - 1):
        term = apply(term)
        rhs = rhs + term
    lin = LinearOperator((B.size,) * 2, matvec=lambda v: (sym(v) - power(sym(v))).ravel(),
                         dtype=float)
    bn = max(np.linalg.norm(B), 1e-300)
    restart = int(max(5, min(30, 5e7 // B.size, B.size)))
    steps = max(1, budget // lift)
    x = X0.ravel()
    best, best_res = x, residual(x)
    for solver in ('gmres', 'bicgstab'):
        if solver == 'gmres':
            x, _ = gmres(lin, rhs.ravel(), x0=best, rtol=rtol, atol=0,
                         restart=restart, maxiter=max(1, steps // restart))
        else:
            x, _ = bicgstab(lin, rhs.ravel(), x0=best, rtol=rtol, atol=0,
                            maxiter=max(1, steps // 2))
        res = residual(x)
        if np.isfinite(res) and res < best_res:
            best, best_res = x, res
        if best_res <= rtol:
            break
    return sym(best), float(best_res)


def _fixed_point(op, R, Q, tol, maxiter, rho, Cx):
    r"""Iterate Q <- T(Q) + R; stop at `tol`, on a stall or when too slow.

    The increment is recorded every 10 steps.  The contraction per step is
    measured on its envelope: the largest increment of the last
    `_WINDOW` steps against the largest of the window before.  A
    ratio of two single increments is not enough: complex eigenvalues next
    to the Perron root (a cluster, at a small step) make the increment
    beat with periods of a few hundred steps, and over a beat it can stay
    flat or grow although it decays at :math:`\rho` on average (a random
    2-state loop over ``Exp(10)``: 0.999836 per step measured over 100 steps
    at a beat, 0.9945 = :math:`\rho` on average).  The iteration stops
    when the geometric tail predicted by the larger of the two
    measurements is below `tol`, and gives up (the caller then solves
    directly) when the envelope stalls or predicts more than `maxiter`
    iterations in all, once two windows are measured.
    """
    tail, spare = 0.0, np.empty_like(Q)
    hist, it = [], 0
    blk = _WINDOW // 10
    for it in range(1, maxiter + 1):
        Qn = op(Q, out=spare)
        Qn += R
        if it % 10:
            Q, spare = Qn, Q
            continue
        if rho is not None:     # the extrapolated tail of the error covariance
            dE = Cx @ (Qn - Q).sum(axis=0) @ Cx.T
            tail = dE * (rho / (1.0 - rho))
            Q, spare = Qn, Q
            if not np.all(np.isfinite(dE)):
                return Q, it, 0.0, 'the iteration diverged'
            Ek = Cx @ Q.sum(axis=0) @ Cx.T
            if np.abs(np.diag(tail)).max() <= tol * max(np.abs(np.diag(Ek)).max(), 1e-300):
                return Q, it, tail, None
            continue
        delta = np.abs(Qn - Q).max()
        Q, spare = Qn, Q
        if not np.isfinite(delta):
            return Q, it, 0.0, 'the iteration diverged'
        scale = max(np.abs(Q).max(), 1e-300)
        hist.append(delta)
        if delta <= tol * 1e-3 * scale:
            return Q, it, 0.0, None
        if len(hist) <= 10 or hist[-11] <= 0:
            continue
        r = (delta / hist[-11]) ** 0.01            # contraction per step, last 100
        env = None
        if len(hist) >= 2 * blk:                   # contraction of the envelope
            env = (max(hist[-blk:]) / max(max(hist[-2 * blk:-blk]), 1e-300)) ** (1 / _WINDOW)
            r = max(r, env)
        if r < 1 and delta * r / (1 - r) <= tol * scale:
            return Q, it, 0.0, None
        if env is None:
            continue
        if env >= 1:
            return Q, it, 0.0, f'the iteration stalled (contraction {env:.6g} per step)'
        if np.log(tol * scale * (1 - env) / delta) / np.log(env) > maxiter - it:
            return Q, it, 0.0, f'the iteration is slow (contraction {env:.6g} per step)'
    return Q, it, 0.0, f'maxiter={maxiter} reached'


def _stationary_residual(op, R, Q):
    """Relative residual of Q = T(Q) + R."""
    if not np.all(np.isfinite(Q)):
        return np.inf
    scale = max(np.abs(Q).max(), np.abs(R).max(), 1e-300)
    return float(np.abs(Q - op(Q) - R).max() / scale)
