# perron.py - the spectral radius (Perron root) of a second-moment operator
r"""The Perron root :math:`\rho(\mathcal T)` of a second-moment operator.

:math:`\mathcal T` is positive, so :math:`\rho` is a real eigenvalue with a
positive semidefinite eigenvector; the loop is mean-square stable iff
:math:`\rho < 1`.  :func:`spectral_radius` finds it by a harmonic Davidson
iteration on the right and the left Perron vectors (a two-sided quotient),
dense eigenvalues for small operators, or ARPACK.
"""

import numpy as np
from scipy.sparse.linalg import ArpackError, ArpackNoConvergence, LinearOperator, eigs

from ._momentsolve import _davidson_perron, _dense_operator, _mean_field_start, _weights
from .momentop import DENSE_MAX, _single_blas_thread

__all__ = ['spectral_radius', 'DENSE_EIG_MAX', 'RHO_METHODS']

#: Largest operator (``S * nx**2``) whose Perron root ``method='auto'``
#: takes from dense eigenvalues.
DENSE_EIG_MAX = 400

#: Spectral-radius methods (:func:`spectral_radius`'s ``method``).
RHO_METHODS = ('auto', 'davidson', 'arnoldi', 'dense')


@_single_blas_thread
def spectral_radius(op, *, pi=None, lift=25, warm=150, tol=1e-10, maxiter=400,
                    ncv=16, k=1, v0=None, method='auto', w0=None):
    r"""Perron root :math:`\rho(\mathcal T)` of a second-moment operator.

    :math:`\mathcal T` is positive, so its spectral radius is a real
    eigenvalue with a positive semidefinite eigenvector.  With a small step
    all eigenvalues crowd the unit circle (robot over Exp(1): 0.98791,
    0.98439 e^{+-0.07i}, 0.98030, ...), which makes a plain Arnoldi or power
    iteration slow.

    * ``'davidson'`` (the default beyond :data:`DENSE_EIG_MAX` unknowns): a
      harmonic Davidson iteration whose search space grows by the residual
      preconditioned with the two-level (mean-field Stein plus fixed-point)
      approximation of :math:`(\sigma I - \mathcal T)^{-1}`,
      :math:`\sigma = 1` (raised above :math:`\rho` near 1), for the right
      Perron vector :math:`u` (to an eigen-residual `tol`) and the left one
      :math:`v` (to ``max(tol, 1e-6)``), then the two-sided Rayleigh
      quotient :math:`(v, \mathcal T u) / (v, u)`.  A one-sided quotient errs
      by the residual times the eigenvalue's condition number, which the
      non-normal :math:`\mathcal T` can make large (a random 2-state plant
      over Exp(10): error 7e-6 at a residual of 2e-9, 4.7e-8 at 1e-10; the
      two-sided quotient 5e-11).  The
      pair is checked to be a Perron pair (real, positive, with a positive
      semidefinite eigenvector); if it is not, or an iteration does not
      converge, ``'arnoldi'`` takes over.
    * ``'arnoldi'``: ARPACK on the lifted operator :math:`\mathcal T^{L}`
      (`lift`), started from `warm` steps of the normalised power iteration.
    * ``'dense'``: numpy's eigenvalues of the Kronecker matrix (small
      operators; ``'auto'`` up to :data:`DENSE_EIG_MAX` unknowns).

    Parameters
    ----------
    op : MomentOperator
        The second-moment operator.
    pi : ndarray, shape (S,), optional
        Stationary distribution (computed from ``op.P`` if omitted): the
        weights of the mean field.  ``'davidson'`` starts from
        :math:`\pi_s X` with :math:`X` the mean field's Perron vector,
        ``'arnoldi'`` from :math:`Q_s = \pi_s I` (uniform if omitted).
    lift : int, optional
        Lifting power :math:`L` (``'arnoldi'``).
    warm : int, optional
        Power-iteration steps of the warm start (``'arnoldi'``).
    tol : float, optional
        Relative tolerance: of the eigen-residual (``'davidson'``), of
        ARPACK's Ritz residual (``'arnoldi'``: with the clustered top of the
        spectrum, 1e-6 left rho off by 3e-6 relative on a random loop; 1e-10
        gives about 1e-9).
    maxiter : int, optional
        ARPACK restarts (``'arnoldi'``); ``'davidson'`` spends at most
        ``10 * maxiter`` operator applications.
    ncv : int, optional
        Arnoldi basis size (``'arnoldi'``).
    k : int, optional
        Ritz values sought by ``'arnoldi'``: a few, so that a cluster of
        nearly equal leading eigenvalues (weakly coupled modes) converges
        as a subspace.
    v0 : ndarray, shape (S, nx, nx), optional
        Start (e.g. the eigenvector of a nearby operator).
    method : {'auto', 'davidson', 'arnoldi', 'dense'}, optional
        See above.
    w0 : ndarray, shape (S, nx, nx), optional
        Start of the left vector (``'davidson'``; e.g. the ``left_eigvec``
        of a nearby operator); default the adjoint mean field's.

    Returns
    -------
    rho : float
        The spectral radius (per step).
    info : dict
        ``eigvec`` (the Perron eigenvector, stacked (S, nx, nx)), ``method``,
        ``applications``, ``power_estimate`` (the warm start's growth rate;
        for ``'davidson'`` the one-sided estimate, for ``'dense'`` None);
        ``'davidson'`` adds ``residual`` (the right vector's relative
        eigen-residual) and ``left_eigvec``.

    """
    if method not in RHO_METHODS:
        raise ValueError(f"method must be one of {list(RHO_METHODS)}; received {method!r}")
    S, nx = op.S, op.nx
    start = op.applications
    if method == 'dense' or (method == 'auto' and S * nx * nx <= DENSE_EIG_MAX):
        return _dense_spectral_radius(op, start)
    w = np.full(S, 1.0 / S) if pi is None else np.asarray(pi, dtype=float)
    Q = np.eye(nx)[None] * w[:, None, None] if v0 is None else \
        np.array(v0, dtype=float).reshape(S, nx, nx)
    note = ''
    if method != 'arnoldi':
        wd = _weights(op, pi)
        start_vec = _mean_field_start(op, wd) if v0 is None else None
        theta, vec, res, why = _davidson_perron(
            op, Q if start_vec is None else start_vec, tol, 10 * maxiter, pi=wd)
        if why is None:
            vec = vec / np.sign(np.trace(vec.sum(axis=0)) or 1.0)
            why = _not_perron(theta, vec, max(1e-6, 1e3 * tol))
        if why is None:
            rho2, left = _two_sided(op, theta, vec, wd, tol, maxiter, w0)
            if rho2 is not None:
                return rho2, {'eigvec': vec, 'left_eigvec': left,
                              'method': 'davidson (two-sided)',
                              'applications': op.applications - start,
                              'power_estimate': float(theta), 'residual': float(res)}
            why = 'no left Perron vector'
        note = f' (davidson: {why})'
        if vec is not None and np.all(np.isfinite(vec)):
            Q = vec / np.abs(vec).max()
    rho, info = _arnoldi_spectral_radius(op, Q, start, lift=lift, warm=warm,
                                         tol=tol, maxiter=maxiter, ncv=ncv, k=k)
    info['method'] += note
    return rho, info


def _two_sided(op, theta, u, w, tol, maxiter, w0=None):
    r"""Two-sided Rayleigh quotient :math:`(v, \mathcal T u) / (v, u)` with the left vector `v`.

    A one-sided estimate errs by the eigen-residual times the eigenvalue's
    condition number, which a non-normal :math:`\mathcal T` makes large (a
    random 2-state plant over Exp(10): residual 5e-11, error 4.7e-8); with
    a left vector :math:`v` accurate to :math:`\epsilon` the error is that
    product times :math:`\epsilon`.  `v` is a loose (``1e-6``) harmonic
    Davidson solve on the adjoint.  Returns ``(rho, v)``, or ``(None,
    None)`` when the left solve fails.
    """
    start = _mean_field_start(op, w, adjoint=True) if w0 is None else \
        np.array(w0, dtype=float).reshape(u.shape)
    if start is None:
        start = np.broadcast_to(np.eye(op.nx), u.shape).copy()
    lt, v, _, why = _davidson_perron(op, start, max(tol, 1e-6), 10 * maxiter, pi=w,
                                     adjoint=True)
    if why is not None or v is None:
        return None, None
    v = v / np.sign(np.trace(v.sum(axis=0)) or 1.0)
    den = float(np.vdot(v, u))
    rho = float(np.vdot(v, op(u))) / den if den else np.nan
    if not np.isfinite(rho) or abs(rho - theta) > 1e-3 * abs(theta) \
            or abs(lt - theta) > 1e-3 * abs(theta):
        return None, None
    return rho, v


def _not_perron(theta, vec, slack):
    """Why (`theta`, `vec`) is not a Perron pair of a positive operator, or None."""
    if theta is None or not np.isfinite(theta) or theta <= 0:
        return f'the eigenvalue {theta!r} is not positive'
    top = np.linalg.eigvalsh(vec)
    scale = np.abs(top).max()
    if not np.isfinite(scale) or top.min() < -slack * scale:
        return 'the eigenvector is not positive semidefinite'
    return None


def _arnoldi_spectral_radius(op, Q, start, *, lift, warm, tol, maxiter, ncv, k):
    """ARPACK on the lifted operator T^lift after `warm` power steps from `Q`."""
    S, nx = op.S, op.nx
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
