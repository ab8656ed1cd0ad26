# _momentsolve.py - linear solves on the second-moment operator
r"""Linear solves on a second-moment operator (:mod:`~ncsftc_control.analysis.msanalysis`).

* :class:`_MeanField` and :func:`_two_level`: a two-level preconditioner of
  :math:`\sigma I - \mathcal T` (or of its adjoint).  The slow moments of a
  loop whose chain mixes faster than the loop moves are nearly
  mode-independent, :math:`Q_j \approx \pi_j X`; on that coarse space the
  equation is the mean-field Stein equation
  :math:`\sigma X - \sum_i \pi_i A_i X A_i^T = B`, solved exactly (the modes
  differ only in the applied tap, so the sum is a Stein equation in
  :math:`\bar A = \sum_i \pi_i A_i` plus a rank-:math:`m^2` term, handled by
  the Sherman-Morrison-Woodbury formula), followed by a few steps of the
  fixed point that damp the fast rest;
* :func:`_gmres`: right-preconditioned restarted GMRES on stacked symmetric
  matrices, which every equation uses (:func:`_solve_equation`), the
  certificate's :math:`V - \mathcal T^*(V) = I` and the stationary moment's
  :math:`Q - \mathcal T(Q) = R`;
* :func:`_davidson_perron`: the Perron root by a harmonic Davidson iteration
  with the same preconditioner;
* the fixed-point iteration :math:`Q \leftarrow \mathcal T(Q) + R` with a
  convergence and stall monitor, a lifted Krylov solve of
  :math:`X - \mathcal A(X) = B` (GMRES, then BiCGSTAB; the fallback when
  the preconditioner cannot be built) and the dense Kronecker matrix of
  :math:`\mathcal T` for small operators.
"""

import numpy as np
from scipy import linalg as sla
from scipy.linalg.lapack import dtrsyl
from scipy.sparse.linalg import LinearOperator, bicgstab, gmres

#: Fixed-point steps of the two-level preconditioner after its coarse solve
#: (robot over Exp(1), 64 modes, applications of Q - T(Q) = R and of
#: V - T*(V) = I to a 1e-11 residual: 5 -> 128 and 152, 8 -> 128 and 164,
#: 12 -> 145 and 197; more steps per GMRES iteration read its basis less).
_SMOOTHING = 8

#: Rounding floor of a residual ``b - (x - T(x))`` relative to ``|x|``: when
#: ``|b|`` is much smaller than ``|x|`` (a small forcing through a slow
#: loop: ``|x| / |b| = 1.6e4`` on a random 2-state plant over Exp(10)),
#: ``rtol |b|`` can lie below what evaluating ``x - T(x)`` resolves.
_FLOOR = 1e-12

#: Restart length of :func:`_gmres` (its basis is read at every step).
_RESTART = 20

#: Largest basis of :func:`_davidson_perron` before a thick restart (two
#: pendulums over Exp(2), the certified design, rho to 1e-10: a basis of 10
#: kept 1 vector and spent its budget of 4000 applications; 30 keeping 5
#: took 540), and the memory its two bases may take at most (bytes): a
#: larger operator gets a smaller basis, never below 10.
_DAVIDSON_BASIS = 30
_DAVIDSON_MEMORY = 256e6

#: Harmonic Ritz vectors kept at a thick restart of :func:`_davidson_perron`
#: (real and imaginary parts of the pairs nearest the shift): with a cluster
#: of leading eigenvalues, a restart to the one selected vector throws away
#: the directions that separate it from its neighbours.
_DAVIDSON_KEEP = 5

#: Fixed-point steps of the preconditioner of :func:`_davidson_perron`
#: (robot over Exp(1), rho to 1e-10: 4 -> 141 applications, 6 -> 162,
#: 8 -> 190; fewer steps mean more iterations, each reading the basis).
_DAVIDSON_SMOOTHING = 6


def _mean_field_start(op, w, iterations=15, adjoint=False):
    r"""Start of the Perron iteration: :math:`\pi_j X` with :math:`X` the mean-field Perron vector.

    With `adjoint`, the start of the left vector: the adjoint mean field's
    Perron vector in every mode.

    A few steps of inverse iteration with the coarse solver of
    :func:`_two_level` (no application of :math:`\mathcal T`); None if the
    mean-field equation cannot be set up.
    """
    w = np.asarray(w, dtype=float)
    try:
        with np.errstate(all='ignore'):
            mf = _MeanField(op.jls, op.age, w, adjoint=adjoint)
            X = np.eye(op.nx)
            for _ in range(iterations):
                X = mf(X)
                X /= np.abs(X).max()
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not np.all(np.isfinite(X)):
        return None
    X = X / np.sign(np.trace(X) or 1.0)
    if adjoint:                       # the left vector: X in every mode
        return np.broadcast_to(X, (op.S, op.nx, op.nx)).copy()
    return (w / w.sum())[:, None, None] * X[None]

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


def _stationary_distribution(P):
    """Stationary distribution of the row-stochastic `P` (left Perron vector)."""
    S = P.shape[0]
    if S == 1:
        return np.ones(1)
    # pi (P - I) = 0 with sum(pi) = 1: replace one equation by the sum
    rhs = np.zeros(S)
    rhs[-1] = 1.0
    try:
        if S <= 500:
            M = (P - np.eye(S)).T.copy()
            M[-1] = 1.0
            pi = np.linalg.solve(M, rhs)
        else:                                 # the large chains are sparse
            from scipy import sparse
            from scipy.sparse.linalg import spsolve
            M = sparse.lil_matrix((sparse.csr_matrix(P) - sparse.identity(S)).T)
            M[S - 1, :] = np.ones(S)
            pi = spsolve(M.tocsc(), rhs)
    except (np.linalg.LinAlgError, RuntimeError, ValueError):
        pi = np.full(S, 1.0 / S)
    pi = np.where(np.isfinite(pi) & (pi > 0), pi, 0.0)
    return pi / pi.sum() if pi.sum() > 0 else np.full(S, 1.0 / S)


def _weights(op, w):
    """The mean-field weights: `w`, else the chain's stationary distribution (cached on `op`)."""
    if w is not None:
        return np.asarray(w, dtype=float)
    pi = getattr(op, '_stationary', None)
    if pi is None:
        pi = _stationary_distribution(np.asarray(op.P))
        op._stationary = pi
    return pi


class _Stein:
    r"""Repeated solves of :math:`X - A X A^T = B` (``nx x nx``).

    The bilinear transform :math:`A_c = (A - I)(A + I)^{-1}` turns it into
    the Lyapunov equation :math:`A_c X + X A_c^T = -2 (A + I)^{-1} B
    (A + I)^{-T}`, solved by the Bartels-Stewart algorithm on the real
    Schur form of :math:`A_c`, computed once.
    """

    def __init__(self, A):
        n = A.shape[0]
        eye = np.eye(n)
        L = np.linalg.solve(A + eye, eye)                 # (A + I)^{-1}
        Ac = (A - eye) @ L
        self.r, self.u = sla.schur(Ac, output='real')
        self.Lu = self.u.T @ L
        if not (np.all(np.isfinite(self.r)) and np.all(np.isfinite(self.Lu))):
            raise np.linalg.LinAlgError('the Stein equation cannot be transformed')

    def __call__(self, B):
        C = self.Lu @ B @ self.Lu.T
        C *= -2.0
        Y, scale, info = dtrsyl(self.r, self.r, C, trana='N', tranb='T')
        if info < 0 or scale == 0:
            raise np.linalg.LinAlgError(f'dtrsyl failed (info {info})')
        return (self.u @ Y @ self.u.T) / scale


class _MeanField:
    r"""Exact solve of the coarse (mean-field) equation of the two-level preconditioner.

    Primal: :math:`X - c \sum_i w_i A_i X A_i^T = B`; adjoint:
    :math:`X - c \sum_i w_i A_i^T X A_i = B`.  With
    :math:`A_i = \bar A + \tilde B D_i` (:math:`\tilde B = [B_z; 0]`,
    :math:`D_i` the applied tap's selector less its mean, so
    :math:`\sum_i w_i D_i = 0`), the sum is
    :math:`\bar A X \bar A^T + \tilde B s(X) \tilde B^T` with the
    :math:`m \times m` spread :math:`s(X) = \sum_i w_i D_i X D_i^T`:
    a Stein equation plus a term of rank :math:`m^2`, solved by the
    Sherman-Morrison-Woodbury formula.
    """

    def __init__(self, jls, age, w, *, adjoint=False, c=1.0):
        nl, m, nx = jls.nl, jls.m, jls.nx
        S = len(age)
        w = np.asarray(w, dtype=float)
        w = w / w.sum()
        self.w, self.c, self.adjoint, self.m = w, float(c), adjoint, m
        self.taps = nl + (np.asarray(age) - 1)[:, None] * m + np.arange(m)[None, :]
        Sbar = np.zeros((m, nx))
        np.add.at(Sbar, (np.broadcast_to(np.arange(m), (S, m)), self.taps),
                  np.broadcast_to(w[:, None], (S, m)))
        self.Sbar = Sbar
        self.Bt = np.zeros((nx, m))
        self.Bt[:nl] = jls.Bz
        Abar = jls.mode_matrix(0) + self.Bt @ Sbar
        self.stein = _Stein(np.sqrt(self.c) * (Abar.T if adjoint else Abar))
        basis = np.eye(m * m).reshape(m * m, m, m)
        self.Z = np.array([self.stein(self.c * self._spread_in(E)) for E in basis])
        Ms = np.array([self._spread_out(Z).ravel() for Z in self.Z]).T
        self.Minv = np.linalg.inv(np.eye(m * m) - Ms)

    def _spread_in(self, E):
        """The rank-m^2 term's matrix for an m x m `E`."""
        if not self.adjoint:
            return self.Bt @ E @ self.Bt.T
        # sum_i w_i D_i^T E D_i = sum_i w_i S_i^T E S_i - Sbar^T E Sbar
        nx = self.Bt.shape[0]
        out = np.zeros((nx, nx))
        t = self.taps
        np.add.at(out, (t[:, :, None], t[:, None, :]), self.w[:, None, None] * E[None])
        return out - self.Sbar.T @ E @ self.Sbar

    def _spread_out(self, X):
        """The m x m functional the rank-m^2 term reads from `X`."""
        if self.adjoint:
            return self.Bt.T @ X @ self.Bt
        t = self.taps
        G = X[t[:, :, None], t[:, None, :]]
        return np.tensordot(self.w, G, axes=1) - self.Sbar @ X @ self.Sbar.T

    def __call__(self, B):
        X0 = self.stein(B)
        sv = self.Minv @ self._spread_out(X0).ravel()
        X = X0 + np.tensordot(sv, self.Z, axes=1)
        return (X + X.T) / 2


def _two_level(op, *, adjoint=False, sigma=1.0, w=None, smoothing=None):
    r"""Preconditioner ``M(r)`` approximating :math:`(\sigma I - \mathcal T)^{-1} r`.

    One coarse solve (:class:`_MeanField`, prolonged as :math:`\pi_j X`
    for :math:`\mathcal T`, as :math:`X` for every mode for the adjoint),
    then `smoothing` fixed-point steps :math:`x \leftarrow (\mathcal T x +
    r) / \sigma`.  Returns None when the coarse equation cannot be set up
    (a mean-field Stein equation without a unique solution).
    """
    nu = _SMOOTHING if smoothing is None else smoothing
    w = _weights(op, w)
    c = 1.0 / sigma
    try:
        with np.errstate(all='ignore'):
            mf = _MeanField(op.jls, op.age, w, adjoint=adjoint, c=c)
    except (np.linalg.LinAlgError, ValueError):
        return None
    if not (np.all(np.isfinite(mf.Z)) and np.all(np.isfinite(mf.Minv))):
        return None
    apply = op.adjoint if adjoint else op
    wn = mf.w
    buf = {}

    def M(r, out=None):
        # buffers reused between calls: a fresh large array costs its page faults
        if buf.get('shape') != r.shape:
            buf.update(shape=r.shape, rc=np.empty(r.shape), a=np.empty(r.shape),
                       b=np.empty(r.shape))
        rc = np.multiply(r, c, out=buf['rc'])
        x, spare = buf['a'], buf['b']
        if adjoint:
            x[...] = mf(np.tensordot(wn, rc, axes=1))[None]
        else:
            np.multiply(wn[:, None, None], mf(rc.sum(axis=0))[None], out=x)
        for _ in range(nu):
            x, spare = apply(x, out=spare), x
            if c != 1.0:
                x *= c
            x += rc
        if out is None:
            return x.copy()
        out[...] = x
        return out

    M.applications = nu
    return M


def _gmres(apply, b, x0, rtol, budget, precond, *, restart=None):
    r"""Right-preconditioned restarted GMRES for :math:`x - \mathcal A(x) = b`.

    `b` and `x0` are stacked symmetric matrices; `apply` is
    :math:`\mathcal T` or its adjoint and `precond` a preconditioner from
    :func:`_two_level` (symmetric matrices stay exactly symmetric through
    both, so the iterates need no symmetrisation).  Classical Gram-Schmidt,
    with a second pass only when the first one cancels (the basis is read
    once per pass).  Stops at a relative residual (2-norm) `rtol` (or the
    rounding floor ``_FLOOR |x| / |b|`` when that is higher), recomputed from
    the iterate at every restart, when a restart makes no progress, or when
    `budget` applications of `apply` are spent.  Returns
    ``(x, residual, applications)``.
    """
    shape = b.shape
    N = b.size
    m = int(max(2, min(_RESTART if restart is None else restart, N)))
    per = 1 + getattr(precond, 'applications', 0)
    bn = float(np.linalg.norm(b))
    if bn == 0:
        return np.zeros(shape), 0.0, 0
    x = np.array(x0, dtype=float).reshape(shape)
    spare = np.empty(shape)
    z = np.empty(shape)
    tmp = np.empty(N)
    used = 0

    def residual(out):
        """Write the residual b - (x - A x) into `out`; return its relative norm."""
        nonlocal used
        used += 1
        apply(x, out=out.reshape(shape))
        out += b.ravel()
        out -= x.ravel()
        return float(np.linalg.norm(out)) / bn

    V = np.empty((m + 1, N))
    H = np.zeros((m + 1, m))
    res = residual(V[0])
    target = _target(rtol, x, bn)
    while res > target and used + per <= budget and np.isfinite(res):
        beta = res * bn
        V[0] /= beta
        H.fill(0.0)
        y = np.zeros(0)
        k = 0
        for k in range(1, m + 1):
            precond(V[k - 1].reshape(shape), out=z)
            w = V[k]
            apply(z, out=spare)
            np.subtract(z.ravel(), spare.ravel(), out=w)
            used += per
            wn0 = np.linalg.norm(w)
            h = V[:k] @ w
            w -= np.dot(h, V[:k], out=tmp)
            wn = np.linalg.norm(w)
            if wn < 0.7 * wn0:                   # cancellation: a second pass
                h2 = V[:k] @ w
                w -= np.dot(h2, V[:k], out=tmp)
                h += h2
                wn = np.linalg.norm(w)
            H[:k, k - 1] = h
            H[k, k - 1] = wn
            e1 = np.zeros(k + 1)
            e1[0] = beta
            y, *_ = np.linalg.lstsq(H[:k + 1, :k], e1, rcond=None)
            est = np.linalg.norm(e1 - H[:k + 1, :k] @ y) / bn
            if wn == 0 or not np.isfinite(wn) or est <= 0.3 * target \
                    or used + per > budget:
                break
            w /= wn
        precond(np.dot(y, V[:k], out=tmp).reshape(shape), out=z)
        used += per - 1
        x += z
        new = residual(V[0])
        if not np.isfinite(new) or new >= res * (1 - 1e-3):
            res = new if np.isfinite(new) else res
            break                                # no progress over a cycle
        res = new
        target = _target(rtol, x, bn)
    return x, res, used


def _target(rtol, x, bn):
    """GMRES's relative target: `rtol`, or the rounding floor of x - T(x) when that is higher."""
    return max(rtol, _FLOOR * float(np.linalg.norm(x)) / bn)


def _solve_equation(op, B, X0, rtol, budget, *, adjoint=False, pi=None):
    r"""Solve :math:`X - \mathcal T(X) = B` (or with :math:`\mathcal T^*`) by preconditioned GMRES.

    Converged at the relative residual `rtol`, or at the rounding floor
    ``_FLOOR |X| / |B|`` when that is higher.  Falls back on the lifted,
    unpreconditioned :func:`_krylov_solve` when the preconditioner cannot be
    built or GMRES stops short.  Returns
    ``(X, residual, method)`` with the 2-norm relative residual.
    """
    apply = op.adjoint if adjoint else op
    start = op.applications
    pre = _two_level(op, adjoint=adjoint, w=pi)
    X, res = X0, np.inf
    bn = max(float(np.linalg.norm(B)), 1e-300)
    if pre is not None:
        X, res, _ = _gmres(apply, B, X0, rtol, budget, pre)
        X = (X + np.swapaxes(X, 1, 2)) / 2
        if np.isfinite(res) and res <= _target(rtol, X, bn):
            return X, res, 'krylov'
        if not np.all(np.isfinite(X)):
            X = X0
    left = max(budget - (op.applications - start), 200)
    Xl, resl = _krylov_solve(apply, B, X, rtol, left)
    if np.isfinite(resl) and (resl < res or not np.isfinite(res)):
        X, res = Xl, resl
    return X, res, 'krylov'


def _davidson_perron(op, v0, tol, budget, *, pi=None, adjoint=False):
    r"""Perron root of :math:`\mathcal T` by a harmonic Davidson iteration.

    The search space grows by the preconditioned residual
    (:func:`_two_level` at the shift :math:`\sigma`); the harmonic Ritz
    pair nearest :math:`\sigma` is extracted (for a positive operator and
    :math:`\sigma \ge \rho` the Perron root is the eigenvalue nearest
    :math:`\sigma`, and the harmonic extraction avoids the spurious Ritz
    values of a non-normal operator, which plain Rayleigh-Ritz gives here).
    :math:`\sigma = 1`, raised above the estimate when it nears 1.  Stops
    when the residual :math:`\|\mathcal T u - \theta u\| / (\theta
    \|u\|) \le` `tol` (the eigenvalue's error is of that order).

    With `adjoint`, the same for :math:`\mathcal T^*` (the left Perron
    vector).  Returns ``(theta, u, residual, reason)``; `reason` is None on
    success.
    """
    apply = op.adjoint if adjoint else op
    shape = v0.shape
    N = v0.size
    kmax = int(min(N, max(10, min(_DAVIDSON_BASIS, _DAVIDSON_MEMORY // (16 * N)))))
    keep = min(_DAVIDSON_KEEP, kmax - 2)
    w = _weights(op, pi)
    start = op.applications
    V = np.empty((kmax, N))
    W = np.empty((kmax, N))
    VW = np.zeros((kmax, kmax))          # V_a . W_b
    WW = np.zeros((kmax, kmax))
    u, Tu, tmp = np.empty(N), np.empty(N), np.empty(N)
    sigma, pre = None, None
    theta, res = None, np.inf
    v = np.array(v0, dtype=float).ravel()
    k = 0
    while True:
        # orthonormalise v against V[:k] (classical Gram-Schmidt, twice if needed)
        n0 = n1 = np.linalg.norm(v)
        for _ in range(2):
            if not k:
                break
            v -= np.dot(V[:k] @ v, V[:k], out=tmp)
            n0, n1 = n1, np.linalg.norm(v)
            if n1 > 0.7 * n0:
                break
        if not np.isfinite(n1) or n1 <= 1e-14 * max(n0, 1e-300):
            return theta, u.reshape(shape), res, 'the search space stopped growing'
        np.divide(v, n1, out=V[k])
        apply(V[k].reshape(shape), out=W[k].reshape(shape))
        VW[:k + 1, k] = V[:k + 1] @ W[k]
        VW[k, :k] = W[:k] @ V[k]
        WW[:k + 1, k] = W[:k + 1] @ W[k]
        WW[k, :k] = WW[:k, k]
        k += 1
        # harmonic Ritz pairs nearest sigma: (sigma V - W) ⊥ (T - theta) u
        s = 1.0 if sigma is None else sigma
        Hh = s * np.eye(k) - VW[:k, :k].T                  # (sV - W)_a . V_b
        G = s * s * np.eye(k) - s * (VW[:k, :k] + VW[:k, :k].T) + WW[:k, :k]
        try:
            dl, Y = sla.eig(G, Hh)
        except (ValueError, np.linalg.LinAlgError):
            return theta, u.reshape(shape), res, 'the projected eigenproblem failed'
        good = np.isfinite(dl)
        if not good.any():
            return theta, u.reshape(shape), res, 'the projected eigenproblem failed'
        order = np.argsort(np.where(good, np.abs(dl), np.inf), kind='stable')
        j = _perron_harmonic(dl, good, order, Y, VW[:k, :k], WW[:k, :k])
        y = Y[:, j].real
        y /= np.linalg.norm(y)
        # Rayleigh quotient of u = V y, and the residual itself (its norm
        # from the small matrices would cancel below sqrt(eps))
        theta = float(y @ (VW[:k, :k] @ y))
        np.dot(y, V[:k], out=u)
        np.dot(y, W[:k], out=Tu)
        r = np.multiply(u, -theta, out=tmp)
        r += Tu
        res = float(np.linalg.norm(r)) / max(abs(theta), 1e-300)
        used = op.applications - start
        if res <= tol or used >= budget or not np.isfinite(res):
            why = None if res <= tol else (
                f'the budget of {budget} applications was spent'
                if np.isfinite(res) else 'the iteration diverged')
            return theta, u.reshape(shape), res, why
        want = 1.0 if theta < 0.99 else theta + 0.01
        if pre is None or abs(want - sigma) > 0.005 * abs(want):
            sigma = want
            pre = _two_level(op, adjoint=adjoint, sigma=sigma, w=w,
                             smoothing=_DAVIDSON_SMOOTHING)
            if pre is None:
                return theta, u.reshape(shape), res, 'no preconditioner'
        v = pre(r.reshape(shape)).ravel()
        if k == kmax:                # thick restart on u and its nearest neighbours
            C = _restart_basis(Y, y, j, order, good, keep)
            kk = C.shape[1]
            V[:kk] = C.T @ V[:k]
            W[:kk] = C.T @ W[:k]
            VW[:kk, :kk] = V[:kk] @ W[:kk].T
            WW[:kk, :kk] = W[:kk] @ W[:kk].T
            k = kk


def _perron_harmonic(dl, good, order, Y, VW, WW):
    r"""Index of the harmonic Ritz pair that approximates the Perron root.

    `dl` holds the harmonic values :math:`\sigma - \lambda`, `order` their
    indices by increasing modulus, `Y` the vectors' coefficients and `VW`,
    `WW` the projected matrices.  The Perron root is real with a real
    eigenvector: of the real pairs, those whose residual
    :math:`\|\mathcal T u - \theta u\|` lies within ten times the
    smallest (or below :math:`10^{-7} |\theta|`, where the projected
    estimate cancels) are kept, and the one nearest the shift is taken; the
    nearest of any kind only when no pair is real.  The nearest of any kind
    alone picks complex pairs (whose real part is no eigenvector) and the
    spurious values of a clustered spectrum (two pendulums: a residual of
    6e-3 chosen over one of 3e-5).
    """
    real = [int(i) for i in order
            if good[i] and abs(dl[i].imag) <= 1e-10 * abs(dl[i])]
    if not real:
        return int(order[0])
    res = np.empty(len(real))
    for n, i in enumerate(real):
        y = Y[:, i].real
        y = y / np.linalg.norm(y)
        theta = y @ VW @ y
        res[n] = np.sqrt(max(y @ WW @ y - theta * theta, 0.0)) / max(abs(theta), 1e-300)
    limit = max(10 * res.min(), 1e-7)
    return next(i for i, r in zip(real, res, strict=True) if r <= limit)


def _restart_basis(Y, y, j, order, good, keep):
    """Orthonormal coefficients of the `keep` kept vectors: `y` first, then its neighbours'.

    `order` lists the harmonic Ritz pairs by distance to the shift; a
    complex pair contributes its real and its imaginary part.  Returns a
    (k, kept) matrix with orthonormal columns, the first one `y` (already
    normalised); at most `keep` columns, fewer when some are dependent.
    """
    cols = [y]
    for i in order:
        if len(cols) >= keep:
            break
        if i == j or not good[i]:
            continue
        cols.append(Y[:, i].real)
        if np.abs(Y[:, i].imag).max() > 1e-12 * np.abs(Y[:, i]).max():
            cols.append(Y[:, i].imag)
    Q, R = np.linalg.qr(np.array(cols[:keep]).T)
    d = np.abs(np.diag(R))
    Q = Q[:, d > 1e-10 * d[0]]               # drop dependent columns
    return Q * np.sign(Q[:, 0] @ y)
