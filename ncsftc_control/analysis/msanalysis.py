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

the coupled Lyapunov inequalities, built here as the short series
:math:`V = \sum_{k<N} \mathcal T^{*k}(I)` when :math:`\rho` is small, else
as the solution of :math:`V - \mathcal T^*(V) = I` (preconditioned GMRES),
and re-checked by eigenvalues either way.  The solves
(:mod:`~ncsftc_control.analysis._momentsolve`) use a two-level
preconditioner: the mean-field Stein equation on the mode-independent
moments, then a few fixed-point steps.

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
register of past inputs), never on the dense :math:`A_s`.  The operator lives
in :mod:`~ncsftc_control.analysis.momentop`, its spectral radius in
:mod:`~ncsftc_control.analysis.perron` (both also importable from here).
"""

import bisect

import numpy as np

from ._momentsolve import (
    _dense_operator,
    _fixed_point,
    _solve_equation,
    _stationary_residual,
)
from .momentop import DENSE_MAX, MomentOperator, _single_blas_thread
from .perron import DENSE_EIG_MAX, RHO_METHODS, spectral_radius

__all__ = ['MomentOperator', 'spectral_radius', 'lyapunov_certificate',
           'stationary_moments', 'top_lyapunov_exponent', 'DENSE_MAX',
           'DENSE_EIG_MAX', 'RHO_METHODS']

#: Series steps :func:`lyapunov_certificate` tries before its solve.
_SERIES_TRIAL = 50

#: Fixed-point steps :func:`stationary_moments` tries before its solve.
_FIXED_POINT_TRIAL = 60


@_single_blas_thread
def lyapunov_certificate(op, *, check_every=25, maxiter=20000, target=0.5,
                         solve=True, tol=1e-10, rho=None, series=None):
    r"""Coupled Lyapunov certificate :math:`V_i \succ 0`, :math:`V_i - \mathcal T^*(V)_i \succ 0`.

    Builds :math:`V = \sum_{k<N} \mathcal T^{*k}(I)`, for which
    :math:`V - \mathcal T^*(V) = I - \mathcal T^{*N}(I)`, and stops at the
    first checked `N` with :math:`\mathcal T^{*N}(I) \preceq (1 - target) I`.
    That series costs about :math:`\log(1/2) / \log\rho` applications, so
    with `solve` it is tried for at most `series` steps (default 50, none
    when `rho` says it would need more, or that it diverges); then the
    limit itself, the
    solution of :math:`V - \mathcal T^*(V) = I`, is computed by GMRES
    preconditioned with the two-level (mean-field Stein) approximation of
    :math:`(I - \mathcal T^*)^{-1}` (robot over Exp(1), 64 modes: about 170
    applications instead of the series' 800), or densely for small
    operators.  Either way the inequalities are re-checked on the computed
    :math:`V` by eigenvalues, so the verdict does not rest on the iteration.
    The margin of the solved :math:`V` (the exact limit, whose gap is
    :math:`I`) is larger than a partial sum's (gap
    :math:`I - \mathcal T^{*N}(I)`).

    Parameters
    ----------
    op : MomentOperator
        The second-moment operator :math:`\mathcal T` (its adjoint is
        iterated).
    check_every : int, optional
        Iterations between checks.
    maxiter : int, optional
        Largest number of series iterations (then the direct solve); the
        solve gets ``max(maxiter, 2000)`` operator applications.
    target : float, optional
        Required :math:`\lambda_{min}(I - \mathcal T^{*N}(I))`.
    solve : bool, optional
        Fall back on the direct solve when the series gives no certificate
        (without it the series runs up to `maxiter`).
    tol : float, optional
        Relative residual of the direct solve.
    rho : float, optional
        The spectral radius, if known: skips a series that would be long.
    series : int, optional
        Series steps tried before the solve (default 50; `maxiter` without
        `solve`).

    Returns
    -------
    dict
        ``ok`` (bool), ``reason`` (why not, or how it was obtained),
        ``method`` (``'series'``, ``'krylov'`` or ``'dense'``),
        ``min_margin`` (the smallest eigenvalue of
        :math:`V_i - \mathcal T^*(V)_i` over the modes, divided by
        :math:`\max_i \lambda_{max}(V_i)`), ``min_eig_V`` (likewise for
        :math:`V_i`), ``iterations`` (of the series), ``applications``
        (operator applications in all), ``V`` (stacked, or None).

    """
    start = op.applications
    trial = steps = maxiter if not solve else \
        min(maxiter, _SERIES_TRIAL if series is None else int(series))
    if solve and series is None and rho is not None and (
            rho >= 1 or (0 < rho and np.log(1.0 - target) / np.log(rho) > steps)):
        steps = 0
    if steps > 0:
        V, it, why = _certificate_series(op, check_every, steps, target)
        out = _check_certificate(op, V, it, 'series')
        if out['ok'] or not solve:
            out['reason'] = why if out['ok'] else f"{why}; {out['reason']}"
            out['applications'] = op.applications - start
            return out
    else:
        V, it = None, 0
        why = (f'rho = {rho:.6g} >= 1: the series diverges' if rho >= 1 else
               f'the series would need more than {trial} steps (rho = {rho:.6g})')
    S, nx = op.S, op.nx
    eye = np.broadcast_to(np.eye(nx), (S, nx, nx)).copy()
    if S * nx * nx <= DENSE_MAX:
        Tt = _dense_operator(op).T
        Vs = np.linalg.solve(np.eye(Tt.shape[0]) - Tt, eye.ravel()).reshape(S, nx, nx)
        Vs, method = (Vs + np.swapaxes(Vs, 1, 2)) / 2, 'dense'
    else:
        x0 = V if V is not None and np.all(np.isfinite(V)) else eye
        Vs, _, method = _solve_equation(op, eye, x0, tol, max(maxiter, 2000),
                                        adjoint=True)
    alt = _check_certificate(op, Vs, it, method)
    alt['applications'] = op.applications - start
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
    ev = np.linalg.eigvalsh(V)
    # the largest |eigenvalue|: a negative definite V must not flip the signs
    scale = np.abs(ev).max()
    if not scale > 0:
        return {'ok': False, 'reason': 'V is zero', 'method': method,
                'min_margin': None, 'min_eig_V': None, 'iterations': it, 'V': None}
    gap = V - op.adjoint(V)
    gap = (gap + np.swapaxes(gap, 1, 2)) / 2
    margin = float(np.linalg.eigvalsh(gap)[:, 0].min() / scale)
    veig = float(ev[:, 0].min() / scale)
    ok = bool(margin > 1e-9 and veig > 1e-9)
    reason = ('certified' if ok else
              f'the re-check failed: min_margin {margin:.3g}, min_eig_V '
              f'{veig:.3g} (both must exceed 1e-9)')
    return {'ok': ok, 'reason': reason, 'method': method, 'min_margin': margin,
            'min_eig_V': veig, 'iterations': it, 'V': V if ok else None}


def _first_moment(op, jls, q):
    r""":math:`\mathcal M(q)_j = \sum_i P_{ij} A_i q_i` on the structure (no matrix built)."""
    return op.mix(jls.apply(q[:, :, None], op.age))[:, :, 0]


def _first_moment_matrix(op):
    r"""Sparse :math:`\mathcal M(q)_j = \sum_i P_{ij} A_i q_i` (cached on `op`)."""
    cached = getattr(op, '_first_moment_sparse', None)
    if cached is not None:
        return cached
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
    op._first_moment_sparse = sparse.csc_matrix(
        (np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
        shape=(S * nx, S * nx))
    return op._first_moment_sparse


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
        yri = jls.apply(np.stack([q.real, q.imag]), op.age[[j, j]])
        y = yri[0] + 1j * yri[1]
        if j == 0:
            qs = np.empty((S, nx, nx + 1), dtype=complex)
        qs[j] = q
        C = C - y
        y_prev = y
    C1 = np.linalg.solve(C[:, :nx], -C[:, nx])
    return qs[:, :, :nx] @ C1 + qs[:, :, nx]


def _mean_phasors(op, jls, pi, omega, What):
    r"""Mode-conditioned mean phasors :math:`q_j` of a sinusoid.

    An exact sweep for the renewal chains of 'newest' without burst loss,
    else a sparse direct solve; the residual of the full system is checked
    either way (on the structure, :func:`_first_moment`).
    """
    from scipy import sparse
    from scipy.sparse.linalg import spsolve
    S, nx = op.S, op.nx
    c = np.exp(1j * omega * jls.dt)
    beta = jls.Bw @ What
    rhs = (pi[:, None] * beta[None, :]).ravel()

    def residual(q):
        return np.abs(c * q.ravel() - _first_moment(op, jls, q).ravel() - rhs).max()

    q = None
    if op._renewal is not None:
        q = _renewal_phasors(op, jls, pi, c, beta)
        resid = residual(q)
        if not np.isfinite(resid) or resid > 1e-10 * max(1.0, np.abs(rhs).max()):
            q = None
    if q is None:
        M = _first_moment_matrix(op)
        lhs = (c * sparse.identity(S * nx, format='csc') - M).astype(complex)
        q = spsolve(lhs.tocsc(), rhs.astype(complex)).reshape(S, nx)
    resid = residual(q)
    if not np.isfinite(resid) or resid > 1e-8 * max(np.abs(rhs).max(), np.abs(q).max()):
        raise ArithmeticError(f"the mean phasors at omega={omega:g} are "
                              f"singular (residual {resid:.3g}): the loop's "
                              "first moment is not stable")
    return q, 1


@_single_blas_thread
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

    :math:`\tilde Q` is found by the fixed-point iteration when that is
    short (about :math:`\log(10^{-3} tol) / \log\rho` steps: when `rho` says
    so, or for at most 60 steps when it is not given); otherwise, or when
    it converges slowly or stalls, by GMRES preconditioned with the
    two-level (mean-field Stein plus fixed-point) approximation of
    :math:`(I - \mathcal T)^{-1}` (robot over Exp(1), 64 modes: about 130
    applications instead of the fixed point's 1720), falling back on the
    lifted Krylov solve of :math:`(I - \mathcal T^{100})\tilde Q =
    \sum_{k<100} \mathcal T^k \tilde R`; by a dense solve for small
    operators.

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
        Largest number of fixed-point iterations before the dense solve
        (small operators) or the Krylov solve (which gets
        ``max(maxiter, 2000)`` operator applications).
    Q0 : ndarray, shape (S, nx, nx), optional
        Start of either iteration (e.g. the ``moments`` of a nearby design).
    rho : float, optional
        The operator's spectral radius: decides whether the fixed point is
        tried.  If given and it is, the iteration stops when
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
        residual of the stationary equation), ``applications`` (operator
        applications of the solve).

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
    for omega, What in sinusoids:
        kappa = 1.0 if omega == 0 else 0.5
        q, _ = _mean_phasors(op, jls, pi, omega, What)
        R += kappa * _mean_spread(op, jls, pi, q, Bw @ What)
        means.append((omega, kappa, What, q))
    Sig = None if noise_cov is None else np.asarray(noise_cov, dtype=float)
    if Sig is not None:
        R += pi[:, None, None] * (Bw @ Sig @ Bw.T)[None]
    Qb, sol = _solve_stationary(op, R, Q0=Q0, tol=tol, maxiter=maxiter,
                                rho=rho, Cx=Cx)
    sol_apps = sol['applications']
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
            'method': sol['method'], 'residual': sol['residual'],
            'applications': sol_apps}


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
    """Centred moment: fixed point when cheap, else Krylov (dense for small operators)."""
    Q = R.copy() if Q0 is None else np.array(Q0, dtype=float)
    start = op.applications
    # the fixed point needs about log(tol)/log(rho) steps: tried only when
    # that is short, or for at most _FIXED_POINT_TRIAL steps if rho is unknown
    steps = min(maxiter, _FIXED_POINT_TRIAL)
    if rho is not None and 0 < rho < 1:
        need = np.log(tol * 1e-3) / np.log(rho)
        steps = min(maxiter, int(np.ceil(need)) + 20) if need <= _FIXED_POINT_TRIAL else 0
    it, why = 0, f'the fixed point would need more than {_FIXED_POINT_TRIAL} steps'
    if steps > 0:
        Q, it, tail, why = _fixed_point(op, R, Q, tol, steps, rho, Cx)
        if why is None:
            return Q, {'iterations': it, 'method': 'fixed point', 'tail': tail,
                       'residual': _stationary_residual(op, R, Q),
                       'applications': op.applications - start}
    if not np.all(np.isfinite(Q)):
        Q = R.copy()
    if R.size <= DENSE_MAX:
        Tm = _dense_operator(op)
        Qk = np.linalg.solve(np.eye(Tm.shape[0]) - Tm, R.ravel()).reshape(R.shape)
        Qk, method = (Qk + np.swapaxes(Qk, 1, 2)) / 2, 'dense'
    else:
        Qk, _, method = _solve_equation(op, R, Q, tol * 1e-1, max(maxiter, 2000))
    res = _stationary_residual(op, R, Qk)
    if not np.isfinite(res) or res > max(tol, 1e-8):
        raise ArithmeticError(
            f"the stationary second moment did not converge: {why}, then the "
            f"{method} solve left a relative residual {res:.3g}")
    return Qk, {'iterations': it, 'method': method, 'tail': 0.0, 'residual': res,
                'applications': op.applications - start}


@_single_blas_thread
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
    N = steps + burn
    u = rng.random((N, paths))
    age = np.asarray(age)
    total = _lyapunov_sums(jls, X[:, :, 0], age[_mode_paths(cum, s, u)], burn)
    per = total / steps
    return float(per.mean()), float(per.std(ddof=1) / np.sqrt(paths))


def _mode_paths(cum, s0, u):
    """Mode of every path at every step: ``s <- #{j: cum[s, j] < u_k}`` (capped at S - 1).

    The paths do not depend on the state, so they are drawn first.  A
    renewal chain (the 'newest' channel: ``cum[s, j]`` the same for every
    row ``s >= j``) steps by ``s <- min(c_k, s + 1)`` with ``c_k`` the
    count of that common prefix below ``u_k``, i.e. ``s_k - k`` is a running
    minimum: every path at once, with no loop over the steps.  Each step so
    found is checked against the definition (``cum[s, n - 1] < u_k <=
    cum[s, n]`` for the step to ``n``); otherwise, or for another chain,
    a binary search per step finds the count.
    """
    out = _renewal_paths(cum, s0, u)
    if out is not None:
        return out
    N, paths = u.shape
    last = cum.shape[0] - 1
    rows = cum.tolist()
    out = np.empty((paths, N), dtype=np.int64)
    find = bisect.bisect_left
    for p, draws in enumerate(u.T.tolist()):
        s = int(s0[p])
        seq = [0] * N
        for k, x in enumerate(draws):
            seq[k] = s
            s = find(rows[s], x)     # <= S - 1: the last entry is 1 > x
        out[p] = seq
    return np.minimum(out.T, last)


def _renewal_paths(cum, s0, u):
    """The mode paths of a renewal chain by a running minimum, or None (see :func:`_mode_paths`)."""
    S = cum.shape[0]
    N, paths = u.shape
    if S < 2 or N == 0:
        return None
    prefix = cum[-1]                       # row S - 1 holds the common prefix whole
    if not np.all(np.diff(prefix) >= 0):
        return None
    c = np.searchsorted(prefix, u, side='left')        # (N, paths)
    k = np.arange(N)[:, None]
    t = np.minimum.accumulate(np.concatenate(
        [np.asarray(s0, dtype=np.int64)[None, :], c[:-1] - k[:-1] - 1]), axis=0)
    s = np.minimum(t + k, S - 1)
    nxt = np.minimum(np.minimum(c, s + 1), S - 1)
    # the definition, step by step: cum[s, n - 1] < u <= cum[s, n]
    below = np.where(nxt > 0, cum[s, np.maximum(nxt - 1, 0)], -np.inf)
    above = np.where(nxt < S, cum[s, np.minimum(nxt, S - 1)], np.inf)
    if not (np.all(below < u) and np.all(u <= above)) \
            or not np.array_equal(s[1:], nxt[:-1]):
        return None
    return s


def _lyapunov_sums(jls, X0, ages, burn, block=32):
    r"""Per path, :math:`\sum_{burn \le k < N} \log |X_{k+1}| / |X_k|` for :math:`A_{d_k}`.

    The shift register is a history of the inputs (row ``j + K`` holds
    :math:`u_j`, the initial taps below; paths along the last axis), so a
    step is one product :math:`[x_{k+1}; u_k] = M [x_k; u_{k - d_k}]` and
    the applied input a gather; the state is renormalised every `block`
    steps (and at `burn`) instead of every step: the sum of the logarithms
    of the per-step growths telescopes to the logarithms of the growths
    between renormalisations.
    """
    nl, m, K = jls.nl, jls.m, jls.K
    N, paths = ages.shape
    # history rows: K initial taps, the N inputs, one row of zeros (age 0)
    H = np.zeros((K + N + 1, m, paths))
    H[:K] = X0[:, nl:].reshape(paths, K, m)[:, ::-1].transpose(1, 2, 0)
    rows = np.where(ages > 0, np.arange(N)[:, None] + K - ages, K + N)
    idx = (rows[:, None, :] * m + np.arange(m)[None, :, None]) * paths \
        + np.arange(paths)[None, None, :]                 # (N, m, paths)
    Hf = H.reshape(-1)
    M = np.zeros((nl + m, nl + m))
    M[:nl, :nl] = jls.Al
    M[:nl, nl:] = jls.Bz
    M[nl:, :nl] = jls.Cu
    Z, Zn = np.empty((nl + m, paths)), np.empty((nl + m, paths))
    Z[:nl] = X0[:, :nl].T
    total = np.zeros(paths)

    def norm_at(k):
        # |X_k|: the loop state and the K inputs u_{k-1} .. u_{k-K}
        win = H[k:k + K]
        return np.sqrt(np.einsum('ip,ip->p', Z[:nl], Z[:nl])
                       + np.einsum('kmp,kmp->p', win, win))

    take, dot = Hf.take, np.dot
    for k in range(N):
        if k and (k == burn or k % block == 0):
            nrm = norm_at(k)
            if k > burn:
                total += np.log(nrm)
            Z[:nl] /= nrm
            H[k:k + K] /= nrm
        take(idx[k], out=Z[nl:], mode='clip')
        dot(M, Z, out=Zn)
        H[k + K] = Zn[nl:]
        Z, Zn = Zn, Z
    total += np.log(norm_at(N))
    return total
