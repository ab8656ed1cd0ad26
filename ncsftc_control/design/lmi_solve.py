# lmi_solve.py - solving and certifying the design LMIs: solvers, regions, Lipschitz term
r"""The machinery every LMI design of the loop shares.

Every design (:mod:`~ncsftc_control.design.lmi_observer`,
:mod:`~ncsftc_control.design.lmi_controller`)

* writes each LMI as one block matrix with every transposed block written
  out explicitly,
* solves with Clarabel by default (SCS as fallback, or any SDP solver given
  by ``solver=``; ``solver_options`` are passed straight through),
* re-checks the certificate in numpy at the returned gains (each LMI matrix
  evaluated, its largest eigenvalue compared with ``-margin``, the Lyapunov
  matrix checked positive definite) whatever the solver status says, and
* raises :class:`~ncsftc_control.errors.LMIInfeasibleError`, naming the LMI
  that failed and the knob to relax, instead of returning an uncertified
  gain.

The Lipschitz nonlinearity :math:`\bar g` enters every LMI through the
S-procedure: with :math:`\bar g(x) - \bar g(y) = B_g \phi` and
:math:`|\phi| \le \gamma |H (x - y)|` (:func:`lipschitz_structure`: the
rows of :math:`\bar g` that can be nonzero select the columns of
:math:`B_g`, the states it depends on the rows of :math:`H`, independently)

.. math::

    \dot V \le \dot V + \nu (\gamma^2 e^T H^T H e - \phi^T \phi),
    \qquad \nu \ge 0,

which adds :math:`\nu \gamma^2 H^T H` to the (1,1) block and a
:math:`[P B_g; -\nu I]` column, in place of the paper's invalid
:math:`2 \gamma P` term.

Problems are solved in a time-scaled form (the plant matrices divided by a
norm ``s``, rates and regions by the same ``s``), which leaves gains and
H-infinity levels unchanged and keeps the numbers of order one; the joint
observer and the controller moreover in balanced state coordinates
:math:`x = D x'` (:func:`balancing`), every LMI replaced by its congruence
with :math:`D`, so the problem and its optimum are unchanged.

cvxpy is imported only by the ``lmi_*`` modules.
"""

import time
import warnings
from contextlib import contextmanager
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.linalg import matrix_balance

from .._frames import SummaryDisplay, frame, summary_items
from .._validation import as_matrix, as_scalar
from ..errors import LMIInfeasibleError
from .checks import lipschitz_structure

__all__ = ['LMIInfo', 'certify_decay_rate', 'lipschitz_structure']

_SDP_SOLVERS = ('CLARABEL', 'SCS', 'MOSEK', 'CVXOPT', 'COPT', 'SDPA')

#: Default accuracy requested from each solver (used only when the caller
#: gives no ``solver_options``) and the feasibility tolerance it implies.
_SOLVER_DEFAULTS = {
    'CLARABEL': ({}, 1e-8),
    'SCS': ({'eps_abs': 1e-7, 'eps_rel': 1e-7, 'max_iters': 10000}, 1e-7),
}
_TOL_KEYS = ('tol_feas', 'eps_abs', 'eps', 'feastol')
#: Strictness margin of every LMI, as a multiple of the solver tolerance:
#: each LMI is imposed as  F << -margin I  and re-checked at margin / 2.
_MARGIN_FACTOR = 1e4
#: When a solve's status is optimal but its numpy re-check fails, the solve
#: is repeated once with the margin multiplied by this factor (see
#: :func:`_solve_once`).
_RETRY_FACTOR = 100.0


@dataclass(repr=False)
class LMIInfo(SummaryDisplay):
    r"""Result of one LMI design and its re-checked certificate.

    Attributes
    ----------
    design : str
        Which design produced it (``'joint observer'``,
        ``'lipschitz observer'``, ``'ftc controller'``).
    status : str
        Solver status string of the accepted solve.
    solver : str
        Solver that produced the accepted solution.
    solve_time : float
        Wall time of the accepted solve, problem construction included (s).
    P : ndarray
        Lyapunov matrix of the certificate (:math:`P_a` for the joint
        observer, :math:`P = X^{-1}` for the controller).
    X : ndarray or None
        :math:`X = P^{-1}` (controller only).
    alpha : float
        Decay rate certified by the LMI (1/s).
    decay_rate : float
        Decay rate of the linearised loop, :math:`-\max \mathrm{Re}\,
        \lambda` (1/s).
    hinf_level : float or None
        Certified H-infinity level (None when the design has none).
    eigenvalues : ndarray
        Eigenvalues of the designed error dynamics or closed loop (with
        :math:`\bar A`).
    eigenvalues_linearized : ndarray
        The same with :math:`\bar A_{lin}` (Jacobian of :math:`\bar g` at 0).
    margins : dict
        ``{lmi_name: max eigenvalue}`` of each LMI evaluated in numpy at the
        returned gains (negative definite LMIs) and ``min eig`` of each
        positive definite variable (names ending ``'>0'``).
    margin : float
        Threshold the certificate was checked against (scaled units).
    scale : float
        Time scale ``s`` used for the numerics.
    Gamma : ndarray or None
        Continuous learning rate (joint observer only).
    extra : dict
        Design-specific numbers (multipliers, bounds, attempts).

    """

    design: str
    status: str
    solver: str
    solve_time: float
    P: np.ndarray
    alpha: float
    decay_rate: float
    hinf_level: object
    eigenvalues: np.ndarray
    eigenvalues_linearized: np.ndarray
    margins: dict
    margin: float
    scale: float
    X: object = None
    Gamma: object = None
    extra: dict = field(default_factory=dict)

    #: Attributes shown by ``repr`` and the HTML table, in order.
    _SUMMARY = ('design', 'status', 'solver', 'alpha', 'decay_rate', 'hinf_level',
                'margin', 'scale', 'solve_time')

    def rows(self):
        """One record per LMI of the certificate: its numpy re-check.

        Returns
        -------
        list of dict
            ``lmi`` (name, as in :attr:`margins`) and ``value`` (largest
            eigenvalue of a negative definite LMI, or smallest eigenvalue of
            a positive definite variable, names ending ``'>0'``).
        """
        return [{'lmi': name, 'value': float(value)} for name, value in self.margins.items()]

    def to_dataframe(self):
        """The certificate's re-checked LMIs as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`, columns ``lmi`` and ``value``.
        """
        return frame(self.rows(), columns=['lmi', 'value'])

    def _summary(self):
        return summary_items(self, self._SUMMARY)

    def _summary_title(self):
        return f'LMIInfo: {self.design}'


# ---------------------------------------------------------------------------
# argument checking


def _check_region(region, alpha, name):
    """Return ``{'disk': (c, r) or None, 'sector': theta or None}``."""
    out = {'disk': None, 'sector': None}
    if region is None:
        return out
    if isinstance(region, tuple) and region and isinstance(region[0], str):
        region = {region[0]: region[1:] if region[0] == 'disk'
                  else (region[1] if len(region) == 2 else region[1:])}
    if not isinstance(region, dict):
        raise TypeError(
            f"{name} must be None, ('disk', center, radius), "
            f"('sector', angle) or a dict with keys 'disk' and/or 'sector'; "
            f"received {region!r}")
    unknown = set(region) - {'disk', 'sector'}
    if unknown:
        raise ValueError(
            f"{name} keys must be 'disk' and/or 'sector'; received "
            f"{sorted(unknown)}")
    if region.get('disk') is not None:
        disk = region['disk']
        if not isinstance(disk, (tuple, list)) or len(disk) != 2:
            raise ValueError(
                f"{name}['disk'] must be (center, radius); received {disk!r}")
        c = as_scalar(disk[0], f"{name} disk center")
        r = as_scalar(disk[1], f"{name} disk radius", positive=True)
        if not c - r < -alpha:
            raise ValueError(
                f"{name}: the disk (center {c:g}, radius {r:g}) has no point "
                f"left of -alpha = {-alpha:g}; move the center left or "
                f"enlarge the radius")
        out['disk'] = (c, r)
    if region.get('sector') is not None:
        theta = as_scalar(region['sector'], f"{name} sector angle",
                          positive=True)
        if not theta < np.pi / 2:
            raise ValueError(
                f"{name} sector angle must lie in (0, pi/2) rad; received "
                f"{theta!r}")
        out['sector'] = theta
    return out


def _check_solver(solver):
    if solver is None:
        return ['CLARABEL', 'SCS']
    if not isinstance(solver, str):
        raise TypeError(f"solver must be a str or None; received "
                        f"{type(solver).__name__}")
    name = solver.upper()
    available = [s for s in _SDP_SOLVERS if s in cp.installed_solvers()]
    if name not in available:
        raise ValueError(
            f"solver must be one of {available} (installed SDP solvers); "
            f"received {solver!r}")
    return [name]


def _check_options(solver_options):
    if solver_options is None:
        return None
    if not isinstance(solver_options, dict):
        raise TypeError(f"solver_options must be a dict or None; received "
                        f"{type(solver_options).__name__}")
    return dict(solver_options)


# ---------------------------------------------------------------------------
# solving and certifying


def _max_eig(mat):
    mat = np.asarray(mat, dtype=float)
    return float(np.max(np.linalg.eigvalsh((mat + mat.T) / 2)))


def _min_eig(mat):
    mat = np.asarray(mat, dtype=float)
    return float(np.min(np.linalg.eigvalsh((mat + mat.T) / 2)))


def _solver_settings(name, options, user_chose, first):
    """Options, and the strictness margin they imply, for one solver."""
    if options is not None and (user_chose or first):
        opts = options
    else:
        opts = dict(_SOLVER_DEFAULTS.get(name, ({}, 1e-8))[0])
    tol = next((float(opts[key]) for key in _TOL_KEYS if key in opts),
               _SOLVER_DEFAULTS.get(name, ({}, 1e-8))[1])
    return opts, max(1e-6, _MARGIN_FACTOR * tol)


def _solve(prob, name, opts):
    """``prob.solve`` with `name`; a setting it refuses is an error naming solver_options."""
    try:
        prob.solve(solver=name, **opts)
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"solver_options: the {name} solver refused them "
                        f"({exc}); received {opts!r}") from None


def _attempt(build, certify, name, opts, margin):
    """One build, solve and re-check at ``margin``: ``(result, failed, text)``
    with ``failed`` None when the solver returned no usable solution.
    """
    t0 = time.perf_counter()
    prob, var = build(margin, ())
    try:
        _solve(prob, name, opts)
    except cp.error.SolverError as exc:
        return None, None, f"solver error ({exc})"
    elapsed = time.perf_counter() - t0
    status = prob.status
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
        return None, None, f"status {status}"
    values = {key: (v.value if hasattr(v, 'value') else v)
              for key, v in var.items()}
    if any(v is None or not np.all(np.isfinite(v)) for v in values.values()):
        return None, None, f"status {status} without finite values"
    margins, failed, payload = certify(values, margin / 2)
    if failed:
        return None, failed, (f"status {status} but the certificate does not "
                              f"re-check for {', '.join(failed)}")
    return (payload, margins, margin / 2, name, status, elapsed), [], None


def _solve_once(build, certify, name, opts, margin):
    """Solve and re-check with one solver; return ``(result, failed, note)``.

    An objective pushes the solution onto its active constraints, where the
    solver's own tolerance (relative to the size of the solution) may exceed
    the absolute margin of the re-check.  When the status is optimal but
    the re-check fails, the problem is solved once more with the margin
    multiplied by ``_RETRY_FACTOR``, which moves the solution inside by
    more than that noise; that result is re-checked at its own margin / 2,
    a stronger certificate than the first one.  A problem the solver finds
    infeasible is not retried.
    """
    result, failed, text = _attempt(build, certify, name, opts, margin)
    if result is not None or failed is None:
        return result, failed or [], None if result is not None else f"{name}: {text}"
    note = f"{name}: {text}"
    result, failed2, text2 = _attempt(build, certify, name, opts,
                                      margin * _RETRY_FACTOR)
    if result is not None:
        return result, [], None
    return None, failed2 or failed, f"{note}; at {_RETRY_FACTOR:g}x margin: {text2}"


def _culprit(build, knobs, solver):
    """The optional constraint whose removal makes the problem feasible."""
    for opt_name in knobs:
        if opt_name not in ('input_magnitude', 'disk', 'sector', 'gain_bound',
                            'hinf_bound'):
            continue
        try:
            prob, _ = build(1e-6, (opt_name,))
            if prob is None:
                continue
            prob.solve(solver=solver)
        except (cp.error.SolverError, KeyError):
            continue
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            return opt_name
    return None


#: Set by :func:`_trial_solves`: one solver, no infeasibility diagnosis.
_TRIAL = {'on': False}


@contextmanager
def _trial_solves():
    """Within it, designs are trials (bisection steps): the first solver
    only and no search for the constraint to relax, so that an infeasible
    trial costs one solve.
    """
    before = _TRIAL['on']
    _TRIAL['on'] = True
    try:
        yield
    finally:
        _TRIAL['on'] = before


def _solve_certified(design, build, certify, knobs, solver, solver_options):
    """Solve with each solver in turn until a certificate re-checks.

    ``build(margin, drop)`` returns ``(problem, variables)``;
    ``certify(values, margin)`` returns ``(margins, failed, payload)``
    where ``failed`` lists the LMIs whose numpy check failed.  Returns
    ``(payload, margins, margin, solver, status, solve_time, attempts)``
    or raises :class:`LMIInfeasibleError` naming the LMI to relax.
    """
    solvers = _check_solver(solver)
    options = _check_options(solver_options)
    trial = _TRIAL['on']
    attempts = []
    failed_lmis = []
    for k, name in enumerate(solvers[:1] if trial else solvers):
        opts, margin = _solver_settings(name, options, solver is not None,
                                        k == 0)
        result, failed, note = _solve_once(build, certify, name, opts, margin)
        if result is not None:
            return (*result, attempts)
        attempts.append(note)
        failed_lmis = failed or failed_lmis
    if failed_lmis:
        # the input-magnitude LMIs, when present and failing, are the ones
        # to relax: the same design without them is the plain one
        which = next((f.split('[')[0] for f in failed_lmis
                      if f.startswith('input_magnitude')), failed_lmis[0])
    else:
        which = ((None if trial else _culprit(build, knobs, solvers[0]))
                 or knobs.get('_main', 'lmi'))
    hint = knobs.get(which, knobs.get('lmi'))
    raise LMIInfeasibleError(
        f"{design}: LMI '{which}' is infeasible or could not be certified "
        f"({'; '.join(attempts)}); {hint}", lmi=which,
        status=attempts[-1] if attempts else None)


def _region_blocks(P, M, region, bmat, dual=False):
    r"""Region LMIs for the eigenvalues of a matrix ``A_cl``.

    In the primal form ``M = P A_cl`` (and ``P`` the Lyapunov matrix); in
    the dual form ``M = A_cl X`` with ``X`` the Lyapunov matrix.
    Returns ``{name: block matrix}`` (each must be negative definite).
    """
    out = {}
    if region['disk'] is not None:
        c, r = region['disk']
        if dual:
            # [[-r X, (A-cI) X], [X (A-cI)^T, -r X]]
            out['disk'] = bmat([[-r * P, M - c * P],
                                [M.T - c * P, -r * P]])
        else:
            # [[-r P, (A-cI)^T P], [P (A-cI), -r P]]
            out['disk'] = bmat([[-r * P, M.T - c * P],
                                [M - c * P, -r * P]])
    if region['sector'] is not None:
        th = region['sector']
        s, co = np.sin(th), np.cos(th)
        out['sector'] = bmat([[s * (M + M.T), co * (M - M.T)],
                              [co * (M.T - M), s * (M + M.T)]])
    return out


def _time_scale(aug):
    return float(max(1.0, np.linalg.norm(aug.A, 2)))


def _balancing(A):
    r"""Diagonal scaling ``d`` (powers of 2) that balances `A`.

    :math:`D^{-1} A D`, :math:`D = \mathrm{diag}(d)`, has rows and columns
    of comparable norms (:func:`scipy.linalg.matrix_balance` without
    permutation); ``d`` is clipped to :math:`[2^{-12}, 2^{12}]`.  The LMIs
    are solved in the coordinates :math:`x = D x'` (each LMI congruent to
    the original one, so the optimum is unchanged): badly scaled plant
    coordinates otherwise cost the interior-point solver many iterations.
    """
    d = matrix_balance(A, permute=False, separate=True)[1][0]
    return np.clip(np.asarray(d, dtype=float), 2.0 ** -12, 2.0 ** 12)


def _check_blocks(blocks, margin):
    margins, failed = {}, []
    for key, blk in blocks['neg'].items():
        val = _max_eig(blk)
        margins[key] = val
        if not val <= -margin:
            failed.append(key)
    for key, blk in blocks['pos'].items():
        val = _min_eig(blk)
        margins[key + (' (min eig)' if not key.endswith('>0') else '')] = val
        need = margin if key.endswith('>0') else -margin
        if not val >= need:
            failed.append(key)
    for key, blk in blocks.get('strict', {}).items():
        # positive definite by the margin, as the Lyapunov matrices
        val = _min_eig(blk)
        margins[key + ' (min eig)'] = val
        if not val >= margin:
            failed.append(key)
    return margins, failed


def _scale_region(reg, s):
    out = dict(reg)
    if reg['disk'] is not None:
        out['disk'] = (reg['disk'][0] / s, reg['disk'][1] / s)
    return out


def certify_decay_rate(J, alpha, *, Bphi=None, H=None, gamma=0.0, solver=None,
                       solver_options=None):
    r"""Certify the decay rate of :math:`\dot e = J e + B_\phi \phi` by an LMI.

    With :math:`|\phi| \le \gamma |H e|` (a Lipschitz nonlinearity), find
    :math:`P \succeq I`, :math:`\nu \ge 0` with

    .. math::

        \begin{bmatrix} P J + J^T P + 2\alpha P + \nu\gamma^2 H^T H &
        P B_\phi \\ B_\phi^T P & -\nu I \end{bmatrix} \prec 0

    (the plain Lyapunov LMI :math:`P J + J^T P + 2\alpha P \prec 0` when
    `Bphi` is None).  Used by the baseline observer design
    (:mod:`~ncsftc_control.design.baseline`).

    Parameters
    ----------
    J : array_like, shape (N, N)
        Error dynamics matrix.
    alpha : float
        Decay rate to certify (>= 0).
    Bphi : array_like, shape (N, q), optional
        Input matrix of the nonlinearity.
    H : array_like, shape (r, N), optional
        Output matrix of the nonlinearity's argument (required with `Bphi`).
    gamma : float, optional
        Lipschitz constant.
    solver : str, optional
        An installed SDP solver (default Clarabel); anything else raises
        ``ValueError`` as in the designs.
    solver_options : dict, optional
        Passed to ``Problem.solve``.

    Returns
    -------
    dict or None
        ``{'P', 'nu', 'max_eig', 'status'}`` when the certificate re-checks
        in numpy (largest eigenvalue of the LMI below ``-1e-7``, ``P``
        positive definite), otherwise None: an uncertified answer is never
        returned.
    """
    solvers = _check_solver(solver)
    options = _check_options(solver_options)
    J = as_matrix(J, 'J')
    nj = J.shape[0]
    if J.shape != (nj, nj):
        raise ValueError(f"J must be square; received shape {J.shape}")
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    gamma = as_scalar(gamma, 'gamma', nonnegative=True)
    if Bphi is not None:
        Bphi = as_matrix(Bphi, 'Bphi', (nj, None))
        if H is None:
            raise ValueError("H must be given together with Bphi")
        H = as_matrix(H, 'H', (None, nj))
        ng = Bphi.shape[1]

    def lmi(P, nu, bmat):
        top = P @ J + J.T @ P + 2 * alpha * P
        if Bphi is None:
            return top
        return bmat([[top + nu * gamma ** 2 * H.T @ H, P @ Bphi],
                     [Bphi.T @ P, -nu * np.eye(ng)]])

    P = cp.Variable((nj, nj), symmetric=True, name='P')
    nu = cp.Variable(nonneg=True, name='nu')
    M = lmi(P, nu, cp.bmat)
    size = M.shape[0]
    cons = [(M + M.T) / 2 << -1e-6 * np.eye(size), P >> np.eye(nj)]
    prob = cp.Problem(cp.Minimize(cp.trace(P) / nj), cons)
    try:
        with warnings.catch_warnings():
            # an inaccurate solution is re-checked in numpy below
            warnings.simplefilter('ignore', UserWarning)
            _solve(prob, solvers[0], options or {})
    except cp.error.SolverError:
        return None
    if P.value is None:
        return None
    Pv = P.value
    nuv = float(nu.value) if nu.value is not None else 0.0
    Mv = lmi(Pv, nuv, np.block)
    max_eig = float(np.linalg.eigvalsh((Mv + Mv.T) / 2).max())
    if not (max_eig < -1e-7 and np.linalg.eigvalsh((Pv + Pv.T) / 2).min() > 0):
        return None
    return {'P': Pv, 'nu': nuv, 'max_eig': max_eig, 'status': prob.status}
