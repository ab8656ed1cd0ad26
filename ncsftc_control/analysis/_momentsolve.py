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


def _krylov_solve(apply, B, X0, rtol, budget):
    r"""Solve :math:`X - \mathcal A(X) = B` on stacked symmetric matrices.

    GMRES (restarted every 30 steps at most), then BiCGSTAB if
    GMRES stalls; `apply` is :math:`\mathcal T` or its adjoint.  Returns the
    solution and its relative residual.
    """
    shape = B.shape

    def matvec(v):
        M = v.reshape(shape)
        M = (M + np.swapaxes(M, 1, 2)) / 2
        return (M - apply(M)).ravel()

    lin = LinearOperator((B.size,) * 2, matvec=matvec, dtype=float)
    bn = max(np.linalg.norm(B), 1e-300)
    restart = int(max(5, min(30, 5e7 // B.size, B.size)))
    x = X0.ravel()
    best, best_res = x, np.linalg.norm(matvec(x) - B.ravel()) / bn
    for solver in ('gmres', 'bicgstab'):
        if solver == 'gmres':
            x, _ = gmres(lin, B.ravel(), x0=best, rtol=rtol, atol=0,
                         restart=restart, maxiter=max(1, budget // restart))
        else:
            x, _ = bicgstab(lin, B.ravel(), x0=best, rtol=rtol, atol=0,
                            maxiter=max(1, budget // 2))
        res = np.linalg.norm(matvec(x) - B.ravel()) / bn
        if np.isfinite(res) and res < best_res:
            best, best_res = x, res
        if best_res <= rtol:
            break
    X = best.reshape(shape)
    return (X + np.swapaxes(X, 1, 2)) / 2, float(best_res)


def _fixed_point(op, R, Q, tol, maxiter, rho, Cx):
    """Iterate Q <- T(Q) + R; stop at `tol`, on a stall or when too slow.

    The contraction per step is measured over the last 100 iterations (the
    first few hundred of a non-normal operator may grow); the iteration
    stops early when the measured contraction predicts more than `maxiter`
    iterations in all, or none (a stall).
    """
    tail, spare = 0.0, np.empty_like(Q)
    hist, it = [], 0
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
        r = (delta / hist[-11]) ** 0.01            # contraction per step
        if r < 1 and delta * r / (1 - r) <= tol * scale:
            return Q, it, 0.0, None
        if it >= 500 and r >= 1:
            return Q, it, 0.0, f'the iteration stalled (contraction {r:.6g} per step)'
        if it >= 500 and np.log(tol * scale * (1 - r) / delta) / np.log(r) > maxiter - it:
            return Q, it, 0.0, f'the iteration is slow (contraction {r:.6g} per step)'
    return Q, it, 0.0, f'maxiter={maxiter} reached'


def _stationary_residual(op, R, Q):
    """Relative residual of Q = T(Q) + R."""
    if not np.all(np.isfinite(Q)):
        return np.inf
    scale = max(np.abs(Q).max(), np.abs(R).max(), 1e-300)
    return float(np.abs(Q - op(Q) - R).max() / scale)
