# allocation.py - QP control allocation for over-actuated plants (OSQP)
r"""Control allocation: distribute a virtual control over redundant actuators.

The fault-tolerant law computes a command :math:`u_{nom}`; its effect on the
plant is the *virtual control* :math:`v = B u_{nom}`.  With an estimated
loss of effectiveness :math:`\hat k \in [0, 1]^m` (applied input
:math:`(1 - \hat k_j) u_j`) and the actuator limits, the allocation solves
at every sample

.. math::

    \min_u \; \|W (B\,\mathrm{diag}(1 - \hat k)\, u - v)\|^2
             + \epsilon \|u - u_{prev}\|^2
    \quad \text{s.t.} \quad
    \max(\underline u, u_{prev} - \bar r\,dt) \le u
    \le \min(\bar u, u_{prev} + \bar r\,dt),

a strictly convex quadratic programme with box constraints (the magnitude
limits :math:`\underline u, \bar u` and the rate limits :math:`\bar r`
intersected).  Written as :math:`\tfrac12 u^T H u + c^T u` with

.. math::

    H = 2 (B_e^T W^T W B_e + \epsilon I), \qquad
    c = -2 (B_e^T W^T W v + \epsilon u_{prev}), \qquad
    B_e = B\,\mathrm{diag}(1 - \hat k).

:func:`create_allocation_iosystem` is the python-control block.  One run
(states of shape ``(nx,)``) is solved by OSQP, set up once and then updated
(``q``, the bounds, and the values of ``P`` when :math:`\hat k` changes) and
warm-started each sample; if OSQP does not reach its tolerance the block
warns once, counts it and uses the saturated pseudo-inverse
:func:`pinv_allocation` for that sample.  Many runs at once (states of shape
``(nx, R)``, the batch engine's convention) are solved by
:func:`solve_box_qp`, an exact vectorised method: a primal-dual active-set
iteration, every answer checked against the KKT conditions, and, for the runs
whose check fails, enumeration of all :math:`3^m` active sets (small m) or
BVLS (an active-set method with finite termination), so it always terminates
with the exact minimiser.  For one actuator and
:math:`\epsilon = 0` the problem is :math:`\min (b u - b u_{nom})^2` over an
interval: the allocation is the saturation of :math:`u_{nom}`.
"""

import itertools
import warnings

import numpy as np
from control import nlsys
from scipy import sparse

from .._batching import mark_batched
from .._compat import set_mark
from .._validation import (
    as_matrix,
    as_scalar,
    as_vector,
    block_params,
    check_dt,
    declare_params,
    param_scalar,
    reject_kwargs,
    signal_labels,
)
from ..blocks.actuator import ActuatorLimits
from ..model import NCSModel

__all__ = ['create_allocation_iosystem', 'solve_box_qp', 'pinv_allocation',
           'allocation_qp_terms', 'AllocationStats']

#: Largest loss of effectiveness the allocation assumes (keeps B_e of full
#: column rank when eps = 0 and the plant has no redundancy).
KHAT_MAX = 0.99


class AllocationStats:
    """Counters of an allocation block (``sys.allocation_stats``).

    Attributes
    ----------
    solves : int
        QP solves by OSQP.
    fallbacks : int
        Samples for which OSQP did not reach its tolerance and the saturated
        pseudo-inverse was used.
    batched : int
        Calls of the exact batched method (each solves R problems).
    statuses : dict
        OSQP status strings of the failed solves and their counts.

    """

    def __init__(self):
        self.solves = 0
        self.fallbacks = 0
        self.batched = 0
        self.statuses = {}
        self.warned = False

    def as_dict(self):
        """The counters as a dict.

        Returns
        -------
        dict
            Keys ``solves``, ``fallbacks``, ``batched``, ``statuses``.

        """
        return {'solves': self.solves, 'fallbacks': self.fallbacks,
                'batched': self.batched, 'statuses': dict(self.statuses)}

    def __repr__(self):
        return f"AllocationStats({self.as_dict()})"


def allocation_qp_terms(B, W2, v, khat, uprev, eps, *, G=None, BtW2=None):
    r"""Hessian and linear term of the allocation QP, one run or many.

    Parameters
    ----------
    B : ndarray, shape (nv, m)
        Effectiveness matrix (virtual control per unit input).
    W2 : ndarray, shape (nv, nv)
        :math:`W^T W`.
    v : ndarray, shape (nv,) or (nv, R)
        Virtual control.
    khat : ndarray, shape (m,) or (m, R)
        Estimated loss of effectiveness.
    uprev : ndarray, shape (m,) or (m, R)
        Previous input (the target of the :math:`\epsilon` term).
    eps : float
        Weight of :math:`\|u - u_{prev}\|^2`.
    G, BtW2 : ndarray, optional
        :math:`B^T W^T W B` and :math:`B^T W^T W`, if already computed.

    Returns
    -------
    H : ndarray, shape (m, m) or (R, m, m)
        :math:`2 (B_e^T W^T W B_e + \epsilon I)`.
    c : ndarray, shape (m,) or (R, m)
        :math:`-2 (B_e^T W^T W v + \epsilon u_{prev})`.

    """
    m = B.shape[1]
    # B_e^T W^T W B_e = diag(s) G diag(s) with G = B^T W^T W B, s = 1 - khat
    BtW2 = B.T @ W2 if BtW2 is None else BtW2
    G = BtW2 @ B if G is None else G
    s_ = 1.0 - khat
    Bv = BtW2 @ v
    if np.ndim(v) == 1:
        H = G * np.outer(s_, s_)
        H.flat[::m + 1] += eps
        return 2.0 * H, -2.0 * (s_ * Bv + eps * uprev)
    sT = s_.T                                                  # (R, m)
    H = 2.0 * (G[None] * sT[:, :, None] * sT[:, None, :] + eps * np.eye(m))
    c = -2.0 * (sT * Bv.T + eps * uprev.T)
    return H, c


def _spd_solve(M, r):
    # Cholesky solve of R symmetric positive definite systems at once: the
    # loops run over the (small) matrix size, every operation is on a
    # contiguous vector of the R runs
    m = M.shape[-1]
    A = np.ascontiguousarray(np.moveaxis(M, 0, -1))          # (m, m, R)
    L = [[None] * m for _ in range(m)]
    for j in range(m):
        d = A[j, j].copy()
        for k in range(j):
            d -= L[j][k] * L[j][k]
        L[j][j] = np.sqrt(d)
        inv = 1.0 / L[j][j]
        for i in range(j + 1, m):
            acc = A[i, j].copy()
            for k in range(j):
                acc -= L[i][k] * L[j][k]
            L[i][j] = acc * inv
    rr = np.ascontiguousarray(r.T)                            # (m, R)
    y = [None] * m
    for i in range(m):
        acc = rr[i].copy()
        for k in range(i):
            acc -= L[i][k] * y[k]
        y[i] = acc / L[i][i]
    x = [None] * m
    for i in range(m - 1, -1, -1):
        acc = y[i].copy()
        for k in range(i + 1, m):
            acc -= L[k][i] * x[k]
        x[i] = acc / L[i][i]
    return np.stack(x, axis=1)


def _masked_solve(H, c, lo, hi, at_lo, at_hi):
    # Bound variables take their bound; the free ones solve
    # H_FF u_F = -c_F - H_FA u_A (an SPD system, block-diagonal with I here)
    m = H.shape[-1]
    fixed = at_lo | at_hi
    b = np.where(at_lo, lo, np.where(at_hi, hi, 0.0))
    free = ~fixed
    both = free[:, :, None] & free[:, None, :]
    M = np.where(both, H, np.eye(m)[None])
    rhs = -c - np.einsum('rij,rj->ri', H, b)
    r = np.where(free, rhs, b)
    return _spd_solve(M, r)


def _kkt_ok(H, c, lo, hi, u, at_lo, at_hi, tol):
    g = np.einsum('rij,rj->ri', H, u) + c
    scale = tol * (1.0 + np.abs(c) + np.einsum('rii->ri', H) * (
        1.0 + np.abs(lo) + np.abs(hi)))
    free = ~(at_lo | at_hi)
    span = tol * (1.0 + np.abs(lo) + np.abs(hi))
    ok_free = (~free) | ((u >= lo - span) & (u <= hi + span))
    ok_lo = (~at_lo) | (g >= -scale) | (hi - lo <= span)
    ok_hi = (~at_hi) | (g <= scale) | (hi - lo <= span)
    return np.all(ok_free & ok_lo & ok_hi, axis=1)


def solve_box_qp(H, c, lo, hi, *, max_iter=None, tol=1e-9, enumerate_max=4):
    r"""Exact minimisers of R box-constrained strictly convex QPs at once.

    Solves :math:`\min_u \tfrac12 u^T H_r u + c_r^T u` subject to
    :math:`lo_r \le u \le hi_r` for every run r.  A primal-dual active-set
    iteration (the active set from the sign of the projected Newton step,
    then the reduced KKT system solved exactly) is run for at most
    `max_iter` steps; every run's answer is then checked against the KKT
    conditions (free variables inside the box with zero gradient, variables at
    a lower bound with a non-negative gradient, at an upper bound with a
    non-positive one).  The runs that fail the check (the iteration can
    cycle when H is not an M-matrix) are solved exactly: for
    ``m <= enumerate_max`` by enumerating all :math:`3^m` active sets (each
    variable free, at its lower or at its upper bound) and taking the one
    whose solution satisfies the KKT conditions (a strictly convex QP has
    exactly one minimiser); otherwise, one run at a time, as the bounded
    least-squares problem :math:`\min \tfrac12\|L^T u + L^{-1} c\|^2`
    (:math:`H = L L^T`) by BVLS, an active-set method with finite
    termination.  So the method always terminates with the minimiser.  The
    linear systems are solved by a Cholesky factorisation vectorised over
    the runs.

    Parameters
    ----------
    H : array_like, shape (R, m, m)
        Symmetric positive definite Hessians.
    c : array_like, shape (R, m)
        Linear terms.
    lo, hi : array_like, shape (R, m)
        Bounds, ``lo <= hi``.
    max_iter : int, optional
        Active-set steps before the check (default ``2 m + 2``).
    tol : float, optional
        Relative tolerance of the KKT check.
    enumerate_max : int, optional
        Largest m solved by enumeration after a failed check (default 4).

    Returns
    -------
    u : ndarray, shape (R, m)
        The minimisers.
    info : dict
        ``iterations`` (active-set steps taken) and ``enumerated`` (number of
        runs that failed the check and were solved by enumeration or BVLS).

    Raises
    ------
    ValueError
        If the shapes disagree or ``lo > hi`` somewhere.

    Examples
    --------
    >>> import numpy as np
    >>> from ncsftc_control.actuators.allocation import solve_box_qp
    >>> H = np.array([[[2.0, 0.0], [0.0, 2.0]]])   # min (u0-3)^2 + (u1+3)^2
    >>> c = np.array([[-6.0, 6.0]])
    >>> u, info = solve_box_qp(H, c, -np.ones((1, 2)), np.ones((1, 2)))
    >>> u.tolist()
    [[1.0, -1.0]]

    """
    H = np.asarray(H, dtype=float)
    c = np.asarray(c, dtype=float)
    if H.ndim != 3 or H.shape[1] != H.shape[2]:
        raise ValueError(f"H must have shape (R, m, m); received {H.shape}")
    R, m = H.shape[0], H.shape[1]
    lo = np.broadcast_to(np.asarray(lo, dtype=float), (R, m))
    hi = np.broadcast_to(np.asarray(hi, dtype=float), (R, m))
    if c.shape != (R, m):
        raise ValueError(f"c must have shape ({R}, {m}); received {c.shape}")
    if np.any(lo > hi):
        raise ValueError("lo must be <= hi elementwise; received lo > hi at "
                         f"{np.argwhere(lo > hi)[:3].tolist()} (run, input)")
    max_iter = 2 * m + 2 if max_iter is None else int(max_iter)
    none = np.zeros((R, m), dtype=bool)
    u = _masked_solve(H, c, lo, hi, none, none)     # unconstrained minimiser
    at_lo, at_hi = none, none
    diag = np.einsum('rii->ri', H)
    it = 0
    for it in range(1, max_iter + 1):             # noqa: B007 - reported
        g = np.einsum('rij,rj->ri', H, u) + c
        # the multiplier estimate is g on bound variables, 0 on free ones
        step = u - np.where(at_lo | at_hi, g, 0.0) / diag
        new_lo = step <= lo
        new_hi = (step >= hi) & ~new_lo
        if np.array_equal(new_lo, at_lo) and np.array_equal(new_hi, at_hi):
            break
        at_lo, at_hi = new_lo, new_hi
        u = _masked_solve(H, c, lo, hi, at_lo, at_hi)
    ok = _kkt_ok(H, c, lo, hi, u, at_lo, at_hi, tol)
    bad = np.flatnonzero(~ok)
    if bad.size:
        u = u.copy()
        if m <= enumerate_max:
            u[bad] = _enumerate(H[bad], c[bad], lo[bad], hi[bad], tol)
        else:
            u[bad] = [_bvls(H[r], c[r], lo[r], hi[r]) for r in bad]
    return u, {'iterations': it, 'enumerated': int(bad.size)}


def _bvls(H, c, lo, hi):
    # min 1/2 u'Hu + c'u = 1/2 |L'u + L^-1 c|^2 + const (H = L L'): the
    # bounded least-squares problem, solved by BVLS (Stark and Parker 1995,
    # an active-set method with finite termination)
    from scipy.optimize import lsq_linear
    L = np.linalg.cholesky(H)
    b = -np.linalg.solve(L, c)
    return lsq_linear(L.T, b, bounds=(lo, hi), method='bvls', tol=1e-14).x


def _enumerate(H, c, lo, hi, tol):
    R, m = c.shape
    out = np.full((R, m), np.nan)
    todo = np.ones(R, dtype=bool)
    for pattern in itertools.product((0, 1, 2), repeat=m):
        idx = np.flatnonzero(todo)
        if idx.size == 0:
            break
        pat = np.array(pattern)
        at_lo = np.broadcast_to(pat == 1, (idx.size, m))
        at_hi = np.broadcast_to(pat == 2, (idx.size, m))
        u = _masked_solve(H[idx], c[idx], lo[idx], hi[idx], at_lo, at_hi)
        ok = _kkt_ok(H[idx], c[idx], lo[idx], hi[idx], u, at_lo, at_hi, tol)
        out[idx[ok]] = u[ok]
        todo[idx[ok]] = False
    if np.any(todo):      # pragma: no cover - impossible for H > 0
        raise RuntimeError("box QP enumeration found no KKT point; is H "
                           "positive definite?")
    return out


def pinv_allocation(B, v, khat, lo, hi):
    r"""Saturated pseudo-inverse allocation :math:`\mathrm{sat}(B_e^+ v)`.

    Parameters
    ----------
    B : ndarray, shape (nv, m)
        Effectiveness matrix.
    v : ndarray, shape (nv,) or (nv, R)
        Virtual control.
    khat : ndarray, shape (m,) or (m, R)
        Estimated loss of effectiveness; :math:`B_e = B\,\mathrm{diag}(1 -
        \hat k)`.
    lo, hi : ndarray, shape (m,) or (m, R)
        Bounds.

    Returns
    -------
    ndarray, shape (m,) or (m, R)
        :math:`\min(hi, \max(lo, B_e^+ v))`.

    """
    if np.ndim(v) == 1:
        return np.clip(np.linalg.pinv(B * (1.0 - khat)) @ v, lo, hi)
    Be = B[None, :, :] * (1.0 - khat.T)[:, None, :]
    u = np.einsum('rmj,jr->mr', np.linalg.pinv(Be), v)
    return np.minimum(hi, np.maximum(lo, u))


class _OSQPAllocator:
    """One OSQP problem, set up once, updated and warm-started per sample."""

    def __init__(self, m, settings, stats):
        import osqp
        self.m = m
        major = int(str(osqp.__version__).split('.')[0])
        # OSQP 1.x renamed 'polish' and asks solve() whether to raise
        settings = dict(settings)
        if major >= 1 and 'polish' in settings:
            settings['polishing'] = settings.pop('polish')
        self.solve_kwargs = {'raise_error': False} if major >= 1 else {}
        self.settings = settings
        try:        # settings OSQP refuses: now, naming the argument, not mid-run
            one = sparse.identity(1, format='csc')
            osqp.OSQP().setup(one, np.zeros(1), one, -np.ones(1), np.ones(1), **settings)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"solver_options: OSQP refused them ({exc}); received "
                             f"{settings!r}") from None
        self.stats = stats
        self.osqp = osqp
        self.prob = None
        self.H = None
        # full upper triangle of P (explicit zeros kept: the pattern is fixed)
        rows, cols = np.triu_indices(m)
        order = np.lexsort((rows, cols))          # CSC: column-major
        self.rows, self.cols = rows[order], cols[order]
        self.indptr = np.concatenate([[0], np.cumsum(np.bincount(self.cols,
                                                                 minlength=m))])

    def _P(self, H):
        return sparse.csc_matrix((H[self.rows, self.cols], self.rows, self.indptr),
                                 shape=(self.m, self.m))

    def solve(self, H, c, lo, hi):
        if self.prob is None:
            self.prob = self.osqp.OSQP()
            self.prob.setup(self._P(H), c, sparse.identity(self.m, format='csc'),
                            lo, hi, **self.settings)
            self.H = H.copy()
        else:
            if not np.array_equal(H, self.H):
                self.prob.update(Px=H[self.rows, self.cols])
                self.H = H.copy()
            self.prob.update(q=c, l=lo, u=hi)
        res = self.prob.solve(**self.solve_kwargs)
        self.last_info = res.info
        self.stats.solves += 1
        status = str(res.info.status)
        if status == 'solved':
            return np.clip(res.x, lo, hi), True
        self.stats.statuses[status] = self.stats.statuses.get(status, 0) + 1
        return None, False


def _effectiveness_matrix(B):
    if isinstance(B, NCSModel):
        return B.B.copy()
    return as_matrix(B, 'B')


def create_allocation_iosystem(B, *, limits=None, W=None, eps=1e-3,
                               method='qp', effectiveness=None,
                               virtual_input=False, subtract_loe=False, solver_options=None,
                               inputs=None, outputs=None, states=None,
                               name='allocation', dt=None, params=None,
                               **kwargs):
    r"""Create the control-allocation block (QP by OSQP, or pseudo-inverse).

    The block maps the nominal command :math:`u_{nom}` (and the estimated
    loss of effectiveness :math:`\hat k`) to the allocated input
    :math:`u`, the minimiser of the module's QP with
    :math:`v = B u_{nom}`.

    Parameters
    ----------
    B : NCSModel or array_like, shape (nv, m)
        The plant (its ``B``) or an effectiveness matrix: column j is the
        effect of a unit input j on the virtual control.
    limits : ActuatorLimits, optional
        Magnitude and rate limits (default: none).  Rate limits need a
        sampled block (``dt > 0``).
    W : array_like, shape (nv, nv), optional
        Weight of the virtual-control error (default identity).
    eps : float, optional
        Weight :math:`\epsilon \ge 0` of :math:`\|u - u_{prev}\|^2` (default
        1e-3).  It must be > 0 unless ``W B`` has full column rank.  In
        continuous time (no state) :math:`u_{prev} = 0`: the term picks
        the minimum-effort solution among equivalent ones.
    method : {'qp', 'pinv'}, optional
        ``'qp'`` (default): the QP.  ``'pinv'``: the saturated
        pseudo-inverse :func:`pinv_allocation` (for comparison).
    effectiveness : None or 'input', optional
        None (default): :math:`\hat k` is the run-time parameter
        ``alloc_khat`` (default zeros).  ``'input'``: the block has the
        inputs ``khat[k]`` (for instance from
        :func:`ncsftc_control.actuators.estimation.create_effectiveness_estimator_iosystem`).
    virtual_input : bool, optional
        If True the block's first inputs are the virtual control itself,
        ``v[i]`` (nv of them), instead of :math:`u_{nom}`: the controller
        computes a generalised force and the allocation distributes it (the
        usual architecture of an over-actuated vehicle).
    subtract_loe : bool, optional
        Sampled time only.  If True the virtual control is
        :math:`v = B (u_{nom} - \mathrm{diag}(\hat k) u_{prev})` (with
        `virtual_input`, :math:`v - B\,\mathrm{diag}(\hat k) u_{prev}`): use it when
        :math:`u_{nom}` already compensates the additive equivalent
        :math:`-B\,\mathrm{diag}(k) u` of the loss of effectiveness (the FTC
        law's :math:`-L_3 \hat f` with :math:`B L_3 = E`), so that the
        allocation, which compensates it through :math:`B_e`, does not
        count it twice.
    solver_options : dict, optional
        OSQP settings passed straight through (defaults ``eps_abs=1e-8``,
        ``eps_rel=1e-8``, ``polish=False``, ``warm_starting=True``,
        ``verbose=False``, ``max_iter=20000``; OSQP 1.x prints a line per
        solve when polishing finds no active set, so polishing is off).
    inputs, outputs, states : str or list of str, optional
        Labels (a list or a format string).  Defaults: inputs ``unom[k]``
        (``v[i]`` with `virtual_input`; then ``khat[k]``); outputs
        ``u[k]``; states ``uprev[k]`` (sampled time only).
    name : str, optional
        System name (default ``'allocation'``).
    dt : None, 0 or float, optional
        None (default) or 0: a static block (magnitude limits only);
        ``dt > 0``: a sampled block whose state is the last allocated input.
    params : dict, optional
        Run-time keys ``alloc_khat`` (shape (m,)) and ``alloc_eps``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With ``allocation_stats`` (:class:`AllocationStats`) and
        ``_ncs_feedthrough`` (every input has a direct feedthrough).

    Raises
    ------
    ValueError
        For bad shapes or values, rate limits in continuous time, or a
        singular QP (``eps = 0`` with ``W B`` rank deficient).

    Examples
    --------
    >>> import numpy as np
    >>> import control as ct
    >>> from ncsftc_control.actuators import ActuatorLimits
    >>> from ncsftc_control.actuators.allocation import create_allocation_iosystem
    >>> alloc = create_allocation_iosystem(
    ...     [[1.0, 1.0]], limits=ActuatorLimits(2, umax=1.0), eps=1e-6)
    >>> u = alloc.output(0, [], [1.5, 0.0])   # v = 1.5, split evenly
    >>> np.round(u, 4).tolist()
    [0.75, 0.75]

    """
    reject_kwargs(kwargs)
    Bm = _effectiveness_matrix(B)
    m = Bm.shape[1]
    dt, sampled, limits, W2, eps0 = _check_allocation_args(
        Bm, limits, W, eps, method, effectiveness, subtract_loe, dt)
    settings = {'eps_abs': 1e-8, 'eps_rel': 1e-8, 'polish': False,
                'warm_starting': True, 'verbose': False, 'max_iter': 20000}
    settings.update(solver_options or {})
    stats = AllocationStats()
    solver = _OSQPAllocator(m, settings, stats)
    allocate = _allocation_law(
        Bm, W2, limits, dt, sampled, eps0, method, effectiveness == 'input',
        virtual_input, subtract_loe, solver, stats, name)
    return _package_allocation(
        Bm, _solve_once_per_point(allocate, sampled), limits, dt, sampled, eps0,
        effectiveness == 'input', virtual_input, stats, solver, inputs, outputs,
        states, name, params)


def _check_allocation_args(Bm, limits, W, eps, method, effectiveness,
                           subtract_loe, dt):
    """Check the arguments of :func:`create_allocation_iosystem`.

    Returns ``(dt, sampled, limits, W2, eps0)``: the checked sample time,
    whether the block is sampled, the limits (default none), ``W^T W`` and
    the checked `eps`.
    """
    nv, m = Bm.shape
    dt = check_dt(dt)
    if dt is True:
        raise ValueError("dt must be None, 0 or a positive sample time; "
                         "received dt=True")
    sampled = dt is not None and dt > 0
    if limits is None:
        limits = ActuatorLimits(m)
    if not isinstance(limits, ActuatorLimits):
        raise TypeError(f"limits must be an ActuatorLimits; received "
                        f"{type(limits).__name__}")
    if limits.m != m:
        raise ValueError(f"limits must be for {m} inputs (B has {m} columns); "
                         f"received limits for {limits.m}")
    if limits.has_rate and not sampled:
        raise ValueError("limits with rate limits need a sampled allocation "
                         f"(dt > 0): the rate bound is per sample; received "
                         f"dt={dt!r}")
    W0 = np.eye(nv) if W is None else as_matrix(W, 'W', (nv, nv))
    W2 = W0.T @ W0
    eps0 = as_scalar(eps, 'eps', nonnegative=True)
    if method not in ('qp', 'pinv'):
        raise ValueError(f"method must be 'qp' or 'pinv'; received {method!r}")
    if effectiveness not in (None, 'input'):
        raise ValueError("effectiveness must be None or 'input'; received "
                         f"{effectiveness!r}")
    if subtract_loe and not sampled:
        raise ValueError("subtract_loe needs the previous input, a sampled "
                         f"block (dt > 0); received dt={dt!r}")
    if eps0 == 0 and np.linalg.matrix_rank(W0 @ Bm * (1 - KHAT_MAX)) < m:
        raise ValueError(
            f"eps must be > 0 when W B is rank deficient (rank "
            f"{np.linalg.matrix_rank(W0 @ Bm)} < m = {m}): the QP has no "
            "unique minimiser; received eps=0")
    return dt, sampled, limits, W2, eps0


def _allocation_law(Bm, W2, limits, dt, sampled, eps0, method, k_in,
                    virtual_input, subtract_loe, solver, stats, name):
    """Return ``allocate(x, u, params)``: the allocated input, (m,) or (m, R)."""
    nv, m = Bm.shape
    BtW20 = Bm.T @ W2
    G0 = BtW20 @ Bm
    nin = nv if virtual_input else m
    zeros_m = np.zeros(m)

    def allocate(x, u, params):
        """The allocated input for state x (uprev) and input u: (m,) or (m, R)."""
        vin = u[:nin]
        unom = vin if not virtual_input else np.zeros((m,) + vin.shape[1:])
        if k_in:
            khat = u[nin:nin + m]
        else:
            khat = np.asarray(params.get('alloc_khat', zeros_m), dtype=float)
            if unom.ndim == 2:
                khat = np.broadcast_to(khat.reshape(m, -1), unom.shape)
        khat = np.clip(khat, 0.0, KHAT_MAX)
        eps_g = params.get('alloc_eps', eps0)
        uprev = x if sampled else np.zeros_like(unom)
        lo, hi = limits.bounds(uprev if sampled else None, dt if sampled else None,
                               like=unom)
        v = vin if virtual_input else Bm @ unom
        if subtract_loe:
            v = v - Bm @ (khat * uprev)
        if method == 'pinv':
            return pinv_allocation(Bm, v, khat, lo, hi)
        if unom.ndim == 2:
            stats.batched += 1
            H, c = allocation_qp_terms(Bm, W2, v, khat, uprev, eps_g, G=G0, BtW2=BtW20)
            sol, _ = solve_box_qp(H, c, lo.T, hi.T)
            return sol.T
        H, c = allocation_qp_terms(Bm, W2, v, khat, uprev, eps_g, G=G0, BtW2=BtW20)
        sol, ok = solver.solve(H, c, lo, hi)
        if ok:
            return sol
        stats.fallbacks += 1
        if not stats.warned:
            stats.warned = True
            warnings.warn(
                f"{name}: OSQP did not reach its tolerance (status "
                f"{list(stats.statuses)}); the saturated pseudo-inverse is "
                "used for such samples (counted in allocation_stats)",
                RuntimeWarning, stacklevel=2)
        return pinv_allocation(Bm, v, khat, lo, hi)

    return allocate


def _solve_once_per_point(allocate, sampled):
    """Return ``cached(t, x, u, params)``: `allocate`, solved once per point."""
    last = {}

    def cached(t, x, u, params):
        # python-control evaluates the output and the update at the same
        # point: solve once per (t, x, u)
        if np.ndim(u) == 2:
            return allocate(x, u, params)
        key = (t, x.tobytes() if sampled else b'', u.tobytes(), id(params))
        if last.get('key') != key:
            last['key'] = key
            last['val'] = allocate(x, u, params)
        return last['val'].copy()

    return cached


def _package_allocation(Bm, cached, limits, dt, sampled, eps0, k_in,
                        virtual_input, stats, solver, inputs, outputs, states,
                        name, params):
    """Label the signals and build the allocation block around `cached`."""
    nv, m = Bm.shape
    in_labels = ([f'v[{i}]' for i in range(nv)] if virtual_input
                 else [f'unom[{k}]' for k in range(m)])
    if k_in:
        in_labels += [f'khat[{k}]' for k in range(m)]
    inputs = signal_labels(inputs, 'inputs', in_labels)
    outputs = signal_labels(outputs, 'outputs', [f'u[{k}]' for k in range(m)])
    schema = {'alloc_khat': lambda value, key: as_vector(value, key, m),
              'alloc_eps': param_scalar(nonnegative=True)}
    defaults = block_params(schema, {'alloc_khat': np.zeros(m), 'alloc_eps': eps0},
                            params, 'allocation')
    if sampled:
        states = signal_labels(states, 'states', [f'uprev[{k}]' for k in range(m)])
        sys = nlsys(cached, cached, inputs=inputs, outputs=outputs,
                    states=states, name=name, dt=dt, params=defaults)
    else:
        if states not in (None, 0, []):
            raise ValueError("states must be None: a continuous-time "
                             f"allocation is static; received {states!r}")
        sys = nlsys(None, cached, inputs=inputs, outputs=outputs, name=name,
                    dt=dt, params=defaults)
    declare_params(sys, schema)
    sys.allocation_stats = stats
    set_mark(sys, 'osqp', solver)
    mark_batched(sys, feedthrough=range(len(inputs)))
    sys.effectiveness_matrix = Bm
    sys.limits = limits
    return sys
