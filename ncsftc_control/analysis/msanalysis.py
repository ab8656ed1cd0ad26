# msanalysis.py - mean-square analysis of a Markov jump linear system
r"""Mean-square stability, certificate and stationary cost of a jump system.

For :math:`X_{k+1} = A_{s_k} X_k + B_w w_k` with :math:`s_k` a Markov chain
(transition matrix :math:`P`, stationary distribution :math:`\pi`) the
mode-conditioned second moments :math:`Q_j(k) = E[X_k X_k^T 1\{s_k = j\}]`
evolve by the positive operator (Costa, Fragoso and Marques,
*Discrete-Time Markov Jump Linear Systems*, 2005)

.. math::

    \mathcal T(Q)_j = \sum_i P_{ij} A_i Q_i A_i^T ,

and the system is mean-square stable iff :math:`\rho(\mathcal T) < 1`.  A
certificate is a set of :math:`V_i \succ 0` with

.. math::

    V_i - A_i^T \Big(\sum_j P_{ij} V_j\Big) A_i \succ 0 \quad \forall i,

the coupled Lyapunov inequalities, built here as
:math:`V = \sum_{k<N} \mathcal T^{*k}(I)` and re-checked by eigenvalues.

Stationary cost (the idea of Jitterbug, Lincoln and Cervin, for this loop):
a sinusoid :math:`w_k = \mathrm{Re}(\hat W e^{j \omega k h})` gives
mode-conditioned mean phasors :math:`q_j` with
:math:`e^{j\omega h} q_j = \sum_i P_{ij}(A_i q_i + \pi_i B_w \hat W)`;
white noise of covariance :math:`\Sigma` and the sinusoids drive the
time-averaged second moment :math:`\bar Q = \mathcal T(\bar Q) + R`, with

.. math::

    R_j = \sum_i P_{ij}\,\kappa\big(A_i \mathrm{Re}(q_i \hat W^H) B_w^T
          + B_w \mathrm{Re}(\hat W q_i^H) A_i^T
          + \pi_i B_w \mathrm{Re}(\hat W \hat W^H) B_w^T\big)
          + \pi_j B_w \Sigma B_w^T,

:math:`\kappa = 1/2` for :math:`\omega > 0` and 1 for a constant.  Then
:math:`E[e e^T] = C \bar Q C^T + \dots` follows from :math:`\bar Q`, the
phasors and :math:`e = C X + D w`.

Every operator works on the structure of
:class:`~ncsftc_control.analysis.jumpsystem.JumpLinearSystem` (a loop plus a shift
register of past inputs), never on the dense :math:`A_s`.
"""

import numpy as np
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs

from ._momentsolve import _dense_operator, _fixed_point, _krylov_solve, _stationary_residual

__all__ = ['MomentOperator', 'spectral_radius', 'lyapunov_certificate',
           'stationary_moments', 'top_lyapunov_exponent', 'DENSE_MAX']

#: Largest operator (``S * nx**2`` unknowns) solved or diagonalised densely
#: when the iterative methods fail.
DENSE_MAX = 2500


def _renewal_form(P, rtol=1e-13):
    """``(a, sup)`` if ``P[i, j] = a[j]`` for ``i >= j`` and only a superdiagonal above."""
    S = P.shape[0]
    a = np.diag(P).copy()
    sup = np.diag(P, 1).copy()
    low = np.tril(np.broadcast_to(a, (S, S)))
    rebuilt = low + np.diag(sup, 1)
    if np.allclose(rebuilt, P, rtol=0, atol=rtol):
        return a, sup
    return None


class MomentOperator:
    r"""The second-moment operator :math:`\mathcal T` of a jump system and its adjoint.

    Parameters
    ----------
    jls : JumpLinearSystem
        The modes' structure.
    P : ndarray, shape (S, S)
        Row-stochastic transition matrix of the mode chain.
    age : ndarray of int, shape (S,)
        Age (buffer tap, 1 .. K) each chain state applies.

    """

    def __init__(self, jls, P, age):
        P = np.asarray(P, dtype=float)
        age = np.asarray(age)
        S = P.shape[0]
        if P.shape != (S, S) or not np.allclose(P.sum(axis=1), 1, atol=1e-9):
            raise ValueError(f"P must be a square row-stochastic matrix; "
                             f"received shape {P.shape}")
        if age.shape != (S,) or np.any(age < 1) or np.any(age > jls.K):
            raise ValueError(f"age must hold {S} ages in 1 .. K={jls.K}; "
                             f"received {age!r}")
        self.jls, self.P, self.age = jls, P, age.astype(np.int64)
        self.S, self.nx = S, jls.nx
        self.applications = 0
        self._renewal = _renewal_form(P)
        self._scratch = None

    def products(self, Q):
        r"""Compute :math:`A_s Q_s A_s^T` for every mode.

        Parameters
        ----------
        Q : ndarray, shape (S, nx, nx)
            Stacked matrices, one per state of the chain.

        Returns
        -------
        ndarray, shape (S, nx, nx)
            The products, stacked.
        """
        return self.jls.congruence(Q, self.age)

    def _buffer(self, like):
        if self._scratch is None or self._scratch.shape != like.shape \
                or self._scratch.dtype != like.dtype:
            self._scratch = np.empty_like(like)
        return self._scratch

    def mix(self, Y, out=None):
        r"""Compute :math:`\sum_i P_{ij} Y_i` for every j.

        Parameters
        ----------
        Y : ndarray, shape (S, ...)
            Stacked arrays, one per state of the chain (first axis).
        out : ndarray, shape (S, ...), optional
            Where to write the result.

        Returns
        -------
        ndarray, shape (S, ...)
            The mixtures, stacked on the first axis (`out` if given).
        """
        S = self.S
        Yf = Y.reshape(S, -1)
        res = np.empty_like(Y) if out is None else out
        if self._renewal is None:
            np.matmul(self.P.T, Yf, out=res.reshape(S, -1))
            return res
        a, sup = self._renewal
        # P_ij = a_j for i >= j, P_{j-1, j} = sup_{j-1}: a reverse running sum
        out = res.reshape(S, -1)
        acc = np.zeros(Yf.shape[1], dtype=Yf.dtype)
        for j in range(S - 1, -1, -1):
            acc += Yf[j]
            np.multiply(acc, a[j], out=out[j])
            if j:
                out[j] += sup[j - 1] * Yf[j - 1]
        return res

    def mix_transpose(self, V, out=None):
        r"""Compute :math:`\sum_j P_{ij} V_j` for every i.

        Parameters
        ----------
        V : ndarray, shape (S, ...)
            Stacked arrays, one per state of the chain (first axis).
        out : ndarray, shape (S, ...), optional
            Where to write the result.

        Returns
        -------
        ndarray, shape (S, ...)
            The mixtures, stacked on the first axis (`out` if given).
        """
        S = self.S
        Vf = V.reshape(S, -1)
        res = np.empty_like(V) if out is None else out
        if self._renewal is None:
            np.matmul(self.P, Vf, out=res.reshape(S, -1))
            return res
        a, sup = self._renewal
        out = res.reshape(S, -1)
        acc = np.zeros(Vf.shape[1], dtype=Vf.dtype)
        for i in range(S):
            acc += a[i] * Vf[i]
            out[i] = acc
            if i < S - 1:
                out[i] += sup[i] * Vf[i + 1]
        return res

    def __call__(self, Q, out=None):
        r"""Apply :math:`\mathcal T` to stacked matrices of shape (S, nx, nx).

        Parameters
        ----------
        Q : ndarray, shape (S, nx, nx)
        out : ndarray, shape (S, nx, nx), optional
            Where to write the result (not `Q`); reusing buffers avoids
            allocating (and faulting in) large arrays at every application.

        Returns
        -------
        ndarray, shape (S, nx, nx)

        """
        self.applications += 1
        Y = self.jls.congruence(Q, self.age, out=self._buffer(Q))
        return self.mix(Y, out=out)

    def adjoint(self, V, out=None):
        r"""Apply :math:`\mathcal T^*(V)_i = A_i^T (\sum_j P_{ij} V_j) A_i`.

        Parameters
        ----------
        V : ndarray, shape (S, nx, nx)
            Stacked symmetric matrices, one per state of the chain.
        out : ndarray, shape (S, nx, nx), optional
            Where to write the result (not `V`).

        Returns
        -------
        ndarray, shape (S, nx, nx)
            :math:`\mathcal T^*(V)`, stacked (`out` if given).

        """
        self.applications += 1
        Vb = self.mix_transpose(V, out=self._buffer(V))
        return self.jls.congruence_transpose(Vb, self.age, out=out)


def spectral_radius(op, *, pi=None, lift=25, warm=150, tol=1e-10, maxiter=400,
                    ncv=16, k=1, v0=None):
    r"""Perron root :math:`\rho(\mathcal T)` of a second-moment operator.

    :math:`\mathcal T` is positive, so its spectral radius is a real
    eigenvalue with a positive semidefinite eigenvector.  With a small step
    all eigenvalues crowd the unit circle, so the Arnoldi iteration runs on
    the lifted operator :math:`\mathcal T^{L}` (`lift`), started from `warm`
    steps of the normalised power iteration from :math:`I`.

    Parameters
    ----------
    op : MomentOperator
        The second-moment operator.
    pi : ndarray, shape (S,), optional
        Stationary distribution; the power iteration starts from
        :math:`Q_s = \pi_s I` (uniform if omitted).
    lift : int, optional
        Lifting power :math:`L`.
    warm : int, optional
        Power-iteration steps of the warm start.
    tol : float, optional
        Relative tolerance of ARPACK (on the Ritz residual: with the
        clustered top of the spectrum, 1e-6 left rho off by 3e-6 relative
        on a random loop; 1e-10 gives about 1e-9).
    maxiter : int, optional
        ARPACK restarts.
    ncv : int, optional
        Arnoldi basis size.
    k : int, optional
        Ritz values sought: a few, so that a cluster of nearly equal
        leading eigenvalues (weakly coupled modes) converges as a subspace.
    v0 : ndarray, shape (S, nx, nx), optional
        Start of the power iteration (e.g. the eigenvector of a nearby
        operator); default :math:`Q_s = \pi_s I`.

    Returns
    -------
    rho : float
        The spectral radius (per step).
    info : dict
        ``eigvec`` (the Perron eigenvector, stacked (S, nx, nx)), ``method``,
        ``applications``.

    """
    S, nx = op.S, op.nx
    w = np.full(S, 1.0 / S) if pi is None else np.asarray(pi, dtype=float)
    Q = np.eye(nx)[None] * w[:, None, None] if v0 is None else \
        np.array(v0, dtype=float).reshape(S, nx, nx)
    start = op.applications
    log_growth = 0.0
    spare = np.empty_like(Q)
    for _ in range(warm):
        Q, spare = op(Q, out=spare), Q
        nrm = np.abs(Q).max()
        log_growth += np.log(nrm)
        Q /= nrm
    shape = (S, nx, nx)

    def matvec(v):
        M = v.reshape(shape).real
        M = (M + np.swapaxes(M, 1, 2)) / 2   # T on the symmetric matrices
        buf = np.empty_like(M)
        for _ in range(lift):
            M, buf = op(M, out=buf), M
        return M.ravel()

    lin = LinearOperator((S * nx * nx,) * 2, matvec=matvec, dtype=float)
    try:
        vals, vecs = eigs(lin, k=k, which='LR', v0=Q.ravel(), tol=tol,
                          maxiter=maxiter, ncv=min(ncv, S * nx * nx - 1))
        method = f'arnoldi on T^{lift}'
    except (ArpackNoConvergence, ArpackError, ValueError) as exc:
        vals = getattr(exc, 'eigenvalues', np.empty(0))
        if vals.size:
            vecs = exc.eigenvectors
            method = f'arnoldi on T^{lift} (not converged)'
        elif S * nx * nx <= DENSE_MAX:
            return _dense_spectral_radius(op, start)
        else:
            return _power_spectral_radius(op, Q, start, maxiter * ncv)
    top = int(np.argmax(vals.real))
    lam, vecs = vals[top], vecs[:, top:top + 1]
    rho = float(abs(lam)) ** (1.0 / lift)
    vec = vecs[:, 0].real.reshape(shape)
    vec = vec / np.sign(np.trace(vec.sum(axis=0)) or 1.0)
    return rho, {'eigvec': vec, 'method': method,
                 'applications': op.applications - start,
                 'power_estimate': float(np.exp(log_growth / max(warm, 1)))}


def _dense_spectral_radius(op, start):
    """The Perron root by dense eigenvalues (small operators)."""
    S, nx = op.S, op.nx
    vals, vecs = np.linalg.eig(_dense_operator(op))
    top = int(np.argmax(np.abs(vals)))
    vec = vecs[:, top].real.reshape(S, nx, nx)
    vec = vec / np.sign(np.trace(vec.sum(axis=0)) or 1.0)
    return float(abs(vals[top])), {'eigvec': vec, 'method': 'dense eigenvalues',
                                   'applications': op.applications - start,
                                   'power_estimate': None}


def _power_spectral_radius(op, Q, start, steps):
    """The Perron root by the normalised power iteration (ARPACK failed)."""
    logs = np.empty(steps)
    spare = np.empty_like(Q)
    for k in range(steps):
        Q, spare = op(Q, out=spare), Q
        nrm = np.abs(Q).max()
        logs[k] = np.log(nrm)
        Q /= nrm
    rho = float(np.exp(logs[steps // 2:].mean()))
    return rho, {'eigvec': Q, 'method': f'power iteration ({steps} steps)',
                 'applications': op.applications - start, 'power_estimate': rho}


def lyapunov_certificate(op, *, check_every=25, maxiter=20000, target=0.5,
                         solve=True, tol=1e-10):
    r"""Coupled Lyapunov certificate :math:`V_i \succ 0`, :math:`V_i - \mathcal T^*(V)_i \succ 0`.

    Builds :math:`V = \sum_{k<N} \mathcal T^{*k}(I)`, for which
    :math:`V - \mathcal T^*(V) = I - \mathcal T^{*N}(I)`, and stops at the
    first checked `N` with :math:`\mathcal T^{*N}(I) \preceq (1 - target) I`.
    When that series is slow (:math:`\rho` near 1) or its check fails, the
    limit itself, the solution of :math:`V - \mathcal T^*(V) = I`, is
    computed by a Krylov solve (GMRES, BiCGSTAB; a dense solve for small
    operators).  Either way the inequalities are re-checked on the computed
    :math:`V` by eigenvalues, so the verdict does not rest on the iteration.

    Parameters
    ----------
    op : MomentOperator
        The second-moment operator :math:`\mathcal T` (its adjoint is
        iterated).
    check_every : int, optional
        Iterations between checks.
    maxiter : int, optional
        Largest number of series iterations (then the direct solve).
    target : float, optional
        Required :math:`\lambda_{min}(I - \mathcal T^{*N}(I))`.
    solve : bool, optional
        Fall back on the direct solve when the series gives no certificate.
    tol : float, optional
        Relative residual of the direct solve.

    Returns
    -------
    dict
        ``ok`` (bool), ``reason`` (why not, or how it was obtained),
        ``method`` (``'series'``, ``'krylov'`` or ``'dense'``),
        ``min_margin`` (the smallest eigenvalue of
        :math:`V_i - \mathcal T^*(V)_i` over the modes, divided by
        :math:`\max_i \lambda_{max}(V_i)`), ``min_eig_V`` (likewise for
        :math:`V_i`), ``iterations``, ``V`` (stacked, or None).

    """
    V, it, why = _certificate_series(op, check_every, maxiter, target)
    out = _check_certificate(op, V, it, 'series')
    if out['ok'] or not solve:
        out['reason'] = why if out['ok'] else f"{why}; {out['reason']}"
        return out
    S, nx = op.S, op.nx
    eye = np.broadcast_to(np.eye(nx), (S, nx, nx)).copy()
    if S * nx * nx <= DENSE_MAX:
        Tt = _dense_operator(op).T
        Vs = np.linalg.solve(np.eye(Tt.shape[0]) - Tt, eye.ravel()).reshape(S, nx, nx)
        Vs, method = (Vs + np.swapaxes(Vs, 1, 2)) / 2, 'dense'
    else:
        start = V if V is not None and np.all(np.isfinite(V)) else eye
        Vs, _ = _krylov_solve(op.adjoint, eye, start, tol, max(maxiter, 2000))
        method = 'krylov'
    alt = _check_certificate(op, Vs, it, method)
    if alt['ok']:
        alt['reason'] = f"{why}; solved V - T*(V) = I ({method})"
        return alt
    alt['reason'] = f"{why}; the {method} solve of V - T*(V) = I: {alt['reason']}"
    return alt


def _certificate_series(op, check_every, maxiter, target):
    """The partial sum of the series, the iterations, and why it stopped."""
    S, nx = op.S, op.nx
    eye = np.broadcast_to(np.eye(nx), (S, nx, nx))
    V = eye.copy()
    Tk = eye.copy()
    it = 0
    spare = np.empty_like(Tk)
    why = f'the series reached maxiter={maxiter}'
    while it < maxiter:
        Tk, spare = op.adjoint(Tk, out=spare), Tk
        V += Tk
        it += 1
        if it % check_every == 0:
            # Tk is positive semidefinite: its trace bounds its top eigenvalue
            top = np.trace(Tk, axis1=1, axis2=2).max()
            if not np.isfinite(top) or top > 1e12:
                why = f'the series grew to {top:.3g} after {it} iterations'
                break
            if top <= 1.0 - target:
                why = f'the series converged in {it} iterations'
                break
    return V, it, why


def _check_certificate(op, V, it, method):
    """Re-check the coupled inequalities on `V` by eigenvalues."""
    if V is None or not np.all(np.isfinite(V)):
        return {'ok': False, 'reason': 'V is not finite', 'method': method,
                'min_margin': None, 'min_eig_V': None, 'iterations': it, 'V': None}
    scale = np.linalg.eigvalsh(V)[:, -1].max()
    gap = V - op.adjoint(V)
    gap = (gap + np.swapaxes(gap, 1, 2)) / 2
    margin = float(np.linalg.eigvalsh(gap)[:, 0].min() / scale)
    veig = float(np.linalg.eigvalsh(V)[:, 0].min() / scale)
    ok = bool(margin > 1e-9 and veig > 1e-9)
    reason = ('certified' if ok else
              f'the re-check failed: min_margin {margin:.3g}, min_eig_V '
              f'{veig:.3g} (both must exceed 1e-9)')
    return {'ok': ok, 'reason': reason, 'method': method, 'min_margin': margin,
            'min_eig_V': veig, 'iterations': it, 'V': V if ok else None}


def _first_moment_matrix(op):
    r"""Sparse :math:`\mathcal M` with :math:`\mathcal M(q)_j = \sum_i P_{ij} A_i q_i`."""
    from scipy import sparse
    jls, S, nx = op.jls, op.S, op.nx
    rows, cols, vals = [], [], []
    P = op.P
    for i in range(S):
        Ai = sparse.coo_matrix(jls.mode_matrix(int(op.age[i])))
        js = np.nonzero(P[i])[0]
        for j in js:
            rows.append(j * nx + Ai.row)
            cols.append(i * nx + Ai.col)
            vals.append(P[i, j] * Ai.data)
    return sparse.csc_matrix((np.concatenate(vals), (np.concatenate(rows),
                              np.concatenate(cols))), shape=(S * nx, S * nx))


def _renewal_phasors(op, jls, pi, c, beta):
    r"""Mean phasors for a renewal chain by one exact sweep over the ages.

    With :math:`P_{ij} = a_j` (:math:`i \ge j`) and the superdiagonal
    :math:`s_i`, :math:`c\,q_j = a_j C_j + s_{j-1} y_{j-1} + \pi_j \beta`
    where :math:`y_i = A_i q_i` and :math:`C_j = \sum_{i \ge j} y_i`.
    Every quantity is affine in the unknown total :math:`C_1`; the sweep
    carries the affine maps and :math:`C_{S+1} = 0` closes it.
    """
    a, sup = op._renewal
    S, nx = op.S, op.nx
    # affine maps stored as (nx, nx + 1): [linear part | constant]
    C = np.zeros((nx, nx + 1), dtype=complex)
    C[:, :nx] = np.eye(nx)
    y_prev = None
    for j in range(S):
        q = a[j] * C
        q[:, nx] += pi[j] * beta
        if j:
            q += sup[j - 1] * y_prev
        q /= c
        y = (jls.apply(q.real[None], op.age[j:j + 1])[0]
             + 1j * jls.apply(q.imag[None], op.age[j:j + 1])[0])
        if j == 0:
            qs = np.empty((S, nx, nx + 1), dtype=complex)
        qs[j] = q
        C = C - y
        y_prev = y
    C1 = np.linalg.solve(C[:, :nx], -C[:, nx])
    return qs[:, :, :nx] @ C1 + qs[:, :, nx]


def _mean_phasors(op, jls, pi, omega, What, M=None):
    r"""Mode-conditioned mean phasors :math:`q_j` of a sinusoid.

    An exact sweep for the renewal chains of 'newest' without burst loss,
    else a sparse direct solve; the residual of the full system is checked
    either way.
    """
    from scipy import sparse
    from scipy.sparse.linalg import spsolve
    S, nx = op.S, op.nx
    M = _first_moment_matrix(op) if M is None else M
    c = np.exp(1j * omega * jls.dt)
    beta = jls.Bw @ What
    rhs = (pi[:, None] * beta[None, :]).ravel()
    q = None
    if op._renewal is not None:
        q = _renewal_phasors(op, jls, pi, c, beta)
        resid = np.abs(c * q.ravel() - M @ q.ravel() - rhs).max()
        if not np.isfinite(resid) or resid > 1e-10 * max(1.0, np.abs(rhs).max()):
            q = None
    if q is None:
        lhs = (c * sparse.identity(S * nx, format='csc') - M).astype(complex)
        q = spsolve(lhs.tocsc(), rhs.astype(complex)).reshape(S, nx)
    resid = np.abs(c * q.ravel() - M @ q.ravel() - rhs).max()
    if not np.isfinite(resid) or resid > 1e-8 * max(np.abs(rhs).max(), np.abs(q).max()):
        raise ArithmeticError(f"the mean phasors at omega={omega:g} are "
                              f"singular (residual {resid:.3g}): the loop's "
                              "first moment is not stable")
    return q, 1


def stationary_moments(op, jls, pi, *, sinusoids=(), noise_cov=None,
                       tol=1e-9, maxiter=20000, Q0=None, rho=None,
                       outputs=None):
    r"""Stationary (time-averaged) second moment of the tracking error.

    The deterministic inputs set the mode-conditioned mean phasors
    :math:`q_j` (:math:`\mu_j = q_j / \pi_j` is the mean state given the
    mode); the second moment is split into those means and the centred
    moment :math:`\tilde Q_j = E[(X - \mu_j)(X - \mu_j)^T 1\{s = j\}]`,
    which solves :math:`\tilde Q = \mathcal T(\tilde Q) + \tilde R` with

    .. math::

        \tilde R_j = \kappa\,\mathrm{Re}\Big(\sum_i P_{ij}
            \frac{Y_i Y_i^H}{\pi_i} - \frac{\bar Y_j \bar Y_j^H}{\pi_j}\Big)
            + \pi_j B_w \Sigma B_w^T, \quad
        Y_i = A_i q_i + \pi_i B_w \hat W,\ \bar Y_j = \sum_i P_{ij} Y_i

    (the spread of the means over the modes feeding mode j).  Then
    :math:`E[e e^T] = C \sum_j \tilde Q_j C^T + \sum \kappa \sum_j \pi_j
    \mathrm{Re}(\epsilon_j \epsilon_j^H) + D \Sigma D^T` with the conditional
    mean errors :math:`\epsilon_j = C \mu_j + D \hat W`: every term is
    positive semidefinite and a large mean (a set-point, a constant fault)
    costs no accuracy in a small variance.  Constant terms (``omega = 0``)
    are summed before (constants add coherently).

    :math:`\tilde Q` is found by the fixed-point iteration; when it
    converges slowly (:math:`\rho` near 1) or stalls, by a Krylov solve of
    :math:`(I - \mathcal T^{100})\tilde Q = \sum_{k<100} \mathcal T^k \tilde R`
    (GMRES, BiCGSTAB; the same solution, polynomially preconditioned), and
    by a dense solve for small operators.

    Parameters
    ----------
    op : MomentOperator
        Must be mean-square stable.
    jls : JumpLinearSystem
        The jump system of `op` (its input and output matrices).
    pi : ndarray, shape (S,)
        Stationary distribution of the chain.
    sinusoids : sequence of (omega, What)
        Deterministic inputs :math:`w_k = \mathrm{Re}(\hat W e^{j\omega t_k})`
        (``omega = 0``: a constant ``What``); terms of distinct nonzero
        frequencies, or with independent random phases, are incoherent.
    noise_cov : ndarray, shape (nw, nw), optional
        Covariance of a white input sampled every step.
    tol : float, optional
        Relative accuracy of :math:`\tilde Q`.
    maxiter : int, optional
        Fixed-point iterations before the dense solve (small operators) or
        the Krylov solve (which gets as many operator applications again).
    Q0 : ndarray, shape (S, nx, nx), optional
        Start (e.g. the ``moments`` of a nearby design).
    rho : float, optional
        The operator's spectral radius.  If given, the iteration stops when
        the geometric tail of the error covariance, estimated from the last
        increment as :math:`\delta \rho / (1 - \rho)`, is below `tol`
        relative, and the result includes that tail (an extrapolation that
        removes the slowest error direction; for searches, where a few
        digits suffice).
    outputs : dict, optional
        Further outputs ``name -> (C, D)`` (``C X + D w``) whose
        time-averaged second moments are returned in ``output_covs``.

    Returns
    -------
    dict
        ``error_cov`` (ne, ne) the time-averaged :math:`E[e e^T]`,
        ``error_mean_phasors`` (list of (omega, ne-vector), the mean error),
        ``output_covs`` (those of `outputs`), ``state_moment``
        :math:`\sum_j E[X X^T 1\{s=j\}]`, ``moments`` (the stacked
        centred :math:`\tilde Q_j`), ``iterations``, ``method``
        (``'fixed point'``, ``'krylov'``, ``'dense'``), ``residual`` (relative
        residual of the stationary equation).

    Raises
    ------
    ArithmeticError
        If the moment diverges or no method reaches the tolerance.

    """
    S, nx = op.S, op.nx
    Bw, Cx, De = jls.Bw, jls.Cx, jls.De
    sinusoids = _coherent_terms(sinusoids)
    R = np.zeros((S, nx, nx))
    means = []                  # (omega, kappa, What, q) per term
    M = _first_moment_matrix(op) if len(sinusoids) else None
    for omega, What in sinusoids:
        kappa = 1.0 if omega == 0 else 0.5
        q, _ = _mean_phasors(op, jls, pi, omega, What, M)
        R += kappa * _mean_spread(op, jls, pi, q, Bw @ What)
        means.append((omega, kappa, What, q))
    Sig = None if noise_cov is None else np.asarray(noise_cov, dtype=float)
    if Sig is not None:
        R += pi[:, None, None] * (Bw @ Sig @ Bw.T)[None]
    Qb, sol = _solve_stationary(op, R, Q0=Q0, tol=tol, maxiter=maxiter,
                                rho=rho, Cx=Cx)
    Qtot = Qb.sum(axis=0)

    def second_moment(Co, Do):
        cov = Co @ Qtot @ Co.T
        for _omega, kappa, What, q in means:
            eps = q @ Co.T + pi[:, None] * (Do @ What)[None]      # pi_j eps_j
            cov += kappa * np.real(eps.T @ (np.conj(eps) / pi[:, None]))
        return cov if Sig is None else cov + Do @ Sig @ Do.T

    Ee = second_moment(Cx, De) + sol['tail']
    extra = {name: second_moment(np.asarray(Co, dtype=float), np.asarray(Do, dtype=float))
             for name, (Co, Do) in (outputs or {}).items()}
    phasors = [(float(om), Cx @ q.sum(axis=0) + De @ W) for om, _k, W, q in means]
    state = Qtot + sum(k * np.real(q.T @ (np.conj(q) / pi[:, None]))
                       for _om, k, _W, q in means)
    return {'error_cov': Ee, 'error_mean_phasors': phasors, 'output_covs': extra,
            'state_moment': state, 'iterations': sol['iterations'], 'moments': Qb,
            'method': sol['method'], 'residual': sol['residual']}


def _coherent_terms(sinusoids):
    """The terms with their constants summed (a constant is real: Re What)."""
    out, const = [], None
    for omega, What in sinusoids:
        What = np.asarray(What, dtype=complex)
        if not np.isfinite(omega) or omega < 0:
            raise ValueError(f"sinusoids: omega must be finite and >= 0; received {omega!r}")
        if omega == 0:
            const = What.real if const is None else const + What.real
        else:
            out.append((float(omega), What))
    return ([(0.0, const.astype(complex))] if const is not None else []) + out


def _mean_spread(op, jls, pi, q, BW):
    r"""Forcing of the centred moment by the means: :math:`\tilde R` without :math:`\kappa`."""
    Y = (jls.apply(q.real[:, :, None], op.age)
         + 1j * jls.apply(q.imag[:, :, None], op.age))[:, :, 0]
    Y += pi[:, None] * BW[None, :]
    safe = np.where(pi > 0, pi, 1.0)[:, None, None]
    outer = np.real(Y[:, :, None] * np.conj(Y)[:, None, :]) / safe
    Yb = op.mix(Y)
    return op.mix(outer) - np.real(Yb[:, :, None] * np.conj(Yb)[:, None, :]) / safe


def _solve_stationary(op, R, *, Q0, tol, maxiter, rho, Cx):
    """Centred moment: fixed point, then Krylov, then dense (small operators)."""
    Q = R.copy() if Q0 is None else np.array(Q0, dtype=float)
    Q, it, tail, why = _fixed_point(op, R, Q, tol, maxiter, rho, Cx)
    resid = _stationary_residual(op, R, Q)
    if why is None:
        return Q, {'iterations': it, 'method': 'fixed point', 'tail': tail,
                   'residual': resid}
    if not np.all(np.isfinite(Q)):
        Q = R.copy()
    if R.size <= DENSE_MAX:
        Tm = _dense_operator(op)
        Qk = np.linalg.solve(np.eye(Tm.shape[0]) - Tm, R.ravel()).reshape(R.shape)
        Qk, method = (Qk + np.swapaxes(Qk, 1, 2)) / 2, 'dense'
    else:
        Qk, _ = _krylov_solve(op, R, Q, tol * 1e-2, max(maxiter, 2000), lift=100)
        method = 'krylov'
    res = _stationary_residual(op, R, Qk)
    if not np.isfinite(res) or res > max(tol, 1e-8):
        raise ArithmeticError(
            f"the stationary second moment did not converge: {why}, then the "
            f"{method} solve left a relative residual {res:.3g}")
    return Qk, {'iterations': it, 'method': method, 'tail': 0.0, 'residual': res}


def top_lyapunov_exponent(jls, chain_P, age, pi, *, steps=20000, paths=16,
                          seed=0, burn=2000):
    r"""Top Lyapunov exponent of :math:`X_{k+1} = A_{s_k} X_k` (per step).

    Simulates `paths` independent mode paths (from :math:`\pi`) with a
    renormalised random initial state; the exponent is the mean of
    :math:`\log |X_{k+1}| / |X_k|` after `burn` steps.  Negative: almost
    surely stable.

    Parameters
    ----------
    jls : JumpLinearSystem
        The jump system (its modes :math:`A_s`).
    chain_P : ndarray, shape (S, S)
        Transition matrix of the age chain.
    age : ndarray of int, shape (S,)
        Age of the applied input in each state of the chain.
    pi : ndarray, shape (S,)
        Stationary distribution of the chain (the paths start from it).
    steps, paths, seed, burn : int, optional
        Steps per path, number of paths, seed of the random generator, and
        the steps discarded at the start of each path.

    Returns
    -------
    mean : float
        Exponent per step, averaged over paths.
    stderr : float
        Standard error over paths.

    """
    rng = np.random.default_rng(seed)
    S = chain_P.shape[0]
    cum = np.cumsum(chain_P, axis=1)
    cum[:, -1] = 1.0
    s = rng.choice(S, size=paths, p=pi / pi.sum())
    X = rng.standard_normal((paths, jls.nx, 1))
    X /= np.linalg.norm(X, axis=1, keepdims=True)
    total = np.zeros(paths)
    u = rng.random((steps + burn, paths))
    for k in range(steps + burn):
        X = jls.apply(X, age[s])
        nrm = np.linalg.norm(X, axis=1)[:, 0]
        if k >= burn:
            total += np.log(nrm)
        X /= nrm[:, None, None]
        s = np.minimum((cum[s] < u[k][:, None]).sum(axis=1), S - 1)
    per = total / steps
    return float(per.mean()), float(per.std(ddof=1) / np.sqrt(paths))
