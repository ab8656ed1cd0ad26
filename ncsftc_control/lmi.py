# lmi.py - certified LMI synthesis of the observer, learning-law and FTC gains
r"""LMI design of the learning observer and the fault-tolerant controller.

This module holds the corrected versions of the paper's LMIs (Theorem 3.1,
eqs. (17)-(19), and Lemma 4.1, eqs. (31)-(34)).  Every design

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
S-procedure: for :math:`\phi = g(x) - g(\hat x)` with
:math:`|\phi| \le \gamma |H e|`, :math:`H = [I_n, 0]`,

.. math::

    \dot V \le \dot V + \nu (\gamma^2 e^T H^T H e - \phi^T \phi),
    \qquad \nu \ge 0,

which adds :math:`\nu \gamma^2 H^T H` to the (1,1) block and a
:math:`[P B_g; -\nu I]` column (:math:`B_g = [I_n; 0]`), in place of the
paper's invalid :math:`2 \gamma P` term.

Problems are solved in a time-scaled form (the plant matrices divided by a
norm ``s``, rates and regions by the same ``s``), which leaves gains and
H-infinity levels unchanged and keeps the numbers of order one.  The joint
observer and the controller are moreover solved in balanced state
coordinates :math:`x = D x'` (:math:`D` diagonal, from
:func:`scipy.linalg.matrix_balance`): every LMI is replaced by its
congruence with :math:`D`, the strictness margin included, so the problem
and its optimum are unchanged, and the certificate is transformed back and
re-checked on the original matrices.

Public functions
----------------
design_lipschitz_observer
    Theorem 3.1, corrected (biased, kept for reference).
design_joint_observer
    Joint state/fault observer; the recommended, unbiased learning law.
design_ftc_controller
    State feedback through the bounded real lemma in :math:`X = P^{-1}`.
design_lmi
    Both designs at once, returned as :class:`~ncsftc_control.design.LoopGains`.
fault_estimate_dc_gain, learning_loop_decay_rate,
observer_error_eigenvalues, controller_eigenvalues, paper_gains_diagnostics
    Diagnostics for any set of gains, including the paper's printed ones.
design_report
    The JSON-ready summary written by ``ncsftc design --json``.
"""

import time
import warnings
from dataclasses import dataclass, field

import cvxpy as cp
import numpy as np
from scipy.linalg import expm, matrix_balance

from ._validation import as_matrix, as_scalar, reject_kwargs
from ._validation import check_augmented as _check_model
from .design import (
    LoopGains,
    default_exosystem,
    fault_dc_gain,
    fault_matching_gain,
    regulator_feedforward,
)
from .errors import LMIInfeasibleError
from .model import pbh_observable
from .robot import PAPER_GAINS, single_link_robot

__all__ = ['LMIInfo', 'LMIDesignInfo', 'design_lipschitz_observer',
           'design_joint_observer', 'design_ftc_controller', 'design_lmi',
           'fault_estimate_dc_gain', 'learning_loop_decay_rate',
           'observer_error_eigenvalues', 'controller_eigenvalues',
           'paper_gains_diagnostics', 'design_report', 'certify_decay_rate',
           'pbh_observable']

#: Solvers able to handle the semidefinite constraints used here.
_SDP_SOLVERS = ('CLARABEL', 'SCS', 'MOSEK', 'CVXOPT', 'COPT', 'SDPA')

#: Default accuracy requested from each solver (used only when the caller
#: gives no ``solver_options``) and the feasibility tolerance it implies.
_SOLVER_DEFAULTS = {
    'CLARABEL': ({}, 1e-8),
    'SCS': ({'eps_abs': 1e-7, 'eps_rel': 1e-7, 'max_iters': 10000}, 1e-7),
}
_TOL_KEYS = ('tol_feas', 'eps_abs', 'eps', 'feastol')
#: Weight 1/_PA_REG of trace(Pa) added to the joint observer's objective:
#: the H-infinity infimum is approached only as Pa becomes singular, so a
#: small trace penalty keeps the optimum interior and well conditioned.
_PA_REG = 1e3
#: Strictness margin of every LMI, as a multiple of the solver tolerance:
#: each LMI is imposed as  F << -margin I  and re-checked at margin / 2.
_MARGIN_FACTOR = 1e4
#: Weight of the H-infinity level in the controller objective (the gain
#: proxy ||M|| is minimised first; h breaks ties and stays finite).
_H_WEIGHT = 1e-3


@dataclass
class LMIInfo:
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


@dataclass
class LMIDesignInfo:
    """Information of a complete :func:`design_lmi` run.

    Attributes
    ----------
    observer : LMIInfo
        Observer design information.
    controller : LMIInfo
        Controller design information.
    learning_decay_rate : float
        Decay rate of the sampled learning loop (1/s), see
        :func:`learning_loop_decay_rate`.
    fault_dc_gain : ndarray
        Steady-state fault-estimate gain :math:`Z_{ss}/f`.
    assumption_41 : bool
        Whether Assumption 4.1 holds for the augmented system.

    """

    observer: LMIInfo
    controller: LMIInfo
    learning_decay_rate: float
    fault_dc_gain: np.ndarray
    assumption_41: bool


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


def _solve_certified(design, build, certify, knobs, solver, solver_options):
    """Solve with each solver in turn until a certificate re-checks.

    ``build(margin, drop)`` returns ``(problem, variables)``;
    ``certify(values, margin)`` returns ``(margins, failed, payload)``
    where ``failed`` lists the LMIs whose numpy check failed.
    """
    solvers = _check_solver(solver)
    options = _check_options(solver_options)
    attempts = []
    failed_lmis = []
    for k, name in enumerate(solvers):
        if options is not None and (solver is not None or k == 0):
            opts = options
        else:
            opts = dict(_SOLVER_DEFAULTS.get(name, ({}, 1e-8))[0])
        tol = next((float(opts[key]) for key in _TOL_KEYS if key in opts),
                   _SOLVER_DEFAULTS.get(name, ({}, 1e-8))[1])
        margin = max(1e-6, _MARGIN_FACTOR * tol)
        t0 = time.perf_counter()
        prob, var = build(margin, ())
        try:
            prob.solve(solver=name, **opts)
        except cp.error.SolverError as exc:
            attempts.append(f"{name}: solver error ({exc})")
            continue
        elapsed = time.perf_counter() - t0
        status = prob.status
        if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            attempts.append(f"{name}: status {status}")
            continue
        values = {key: (v.value if hasattr(v, 'value') else v)
                  for key, v in var.items()}
        if any(v is None or not np.all(np.isfinite(v))
               for v in values.values()):
            attempts.append(f"{name}: status {status} without finite values")
            continue
        margins, failed, payload = certify(values, margin / 2)
        if failed:
            failed_lmis = failed
            attempts.append(
                f"{name}: status {status} but the certificate does not "
                f"re-check for {', '.join(failed)}")
            continue
        return payload, margins, margin / 2, name, status, elapsed, attempts
    # Diagnose: which optional constraint makes the problem infeasible?
    culprit = None
    for opt_name in knobs:
        if opt_name not in ('disk', 'sector', 'gain_bound', 'hinf_bound'):
            continue
        try:
            prob, _ = build(1e-6, (opt_name,))
            if prob is None:
                continue
            prob.solve(solver=solvers[0])
        except (cp.error.SolverError, KeyError):
            continue
        if prob.status in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE):
            culprit = opt_name
            break
    if failed_lmis:
        which = failed_lmis[0]
    elif culprit is not None:
        which = culprit
    else:
        which = knobs.get('_main', 'lmi')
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


def _lipschitz_structure(aug, n_samples=8, seed=0):
    r"""Input and output selectors ``(B_g, H)`` of the nonlinearity.

    Rows of :math:`\bar g` that can be nonzero and states it depends on
    are read from its Jacobian at the origin and at a few random points;
    then :math:`\bar g(x) - \bar g(y) = B_g \phi` with
    :math:`|\phi| \le \gamma |H (x - y)|`.  Without a nonlinearity
    (:math:`\gamma = 0`) a single zero column is returned.
    """
    nb = aug.nbar
    model = aug.model
    if model.gamma == 0 or model._g is None:
        return np.zeros((nb, 1)), np.zeros((1, nb))
    rng = np.random.default_rng(seed)
    jac = np.abs(aug.g_jacobian())
    for _ in range(n_samples):
        jac = jac + np.abs(aug.g_jacobian(0.0, rng.normal(size=nb)))
    rows = np.flatnonzero(jac.max(axis=1) > 0)
    cols = np.flatnonzero(jac.max(axis=0) > 0)
    if rows.size == 0:
        rows = np.arange(model.n)
        cols = np.arange(model.n)
    eye = np.eye(nb)
    return eye[:, rows], eye[cols, :]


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


def _eigs(mat):
    eig = np.linalg.eigvals(mat)
    return eig[np.lexsort((eig.imag, eig.real))]


# ---------------------------------------------------------------------------
# Theorem 3.1, corrected


def design_lipschitz_observer(model, *, alpha=0.5, region=None, K1=None,
                              K2=None, sigma=0.1, gain_bound=1e3,
                              solver=None, solver_options=None, **kwargs):
    r"""Observer and learning law of Theorem 3.1, corrected.

    Finds :math:`P \succ 0`, :math:`Y = P \bar L`, :math:`R \succeq 0` and
    :math:`\nu \ge 0` with

    .. math::

        \begin{bmatrix}
        P\bar A - Y\bar C + \bar A^T P - \bar C^T Y^T + R + 2\alpha P
          + \nu\gamma^2 H^T H & P B_g & P\bar E \\
        B_g^T P & -\nu I & 0 \\
        \bar E^T P & 0 & -I
        \end{bmatrix} \prec 0,

    the corrected (17)/(25): the S-procedure term replaces
    :math:`2\gamma P`, and :math:`\alpha` is a decay rate.  Condition (18)
    is checked on `K1` and (19),
    :math:`R \succeq (4 + 2\sigma)(K_2 \bar C)^T (K_2 \bar C)`, is imposed
    on `R`.  When `K2` is omitted the LMI maximises :math:`t` in
    :math:`R \succeq t \bar C^T \bar C` and `K2` is chosen as
    :math:`k\,G^+` with :math:`G = \bar C(\bar L \bar C - \bar A_{lin})^{-1}
    \bar E` and the largest :math:`k` that keeps (19), which makes the
    bias as small as (18)-(19) allow.

    The estimate is biased: with :math:`K_2 G = k I` the steady-state gain
    is :math:`Z_{ss}/f = k/(1 - K_1 + k) < 1` because (18) forces
    :math:`|K_1| < 1/\sqrt{4 + 2\sigma} < 1/2`.  Use
    :func:`design_joint_observer` for an unbiased estimate.

    Parameters
    ----------
    model : NCSModel
        The plant.
    alpha : float, optional
        Decay rate of :math:`V = e^T P e` (1/s), ``>= 0``.
    region : tuple or dict, optional
        Pole region for :math:`\bar A - \bar L \bar C`: ``('disk', center,
        radius)``, ``('sector', angle)`` or ``{'disk': (c, r), 'sector':
        angle}``.
    K1 : array_like, shape (l, l), optional
        Learning memory gain; must satisfy (18).  Default
        :math:`0.99 I / \sqrt{4 + 2\sigma}`.
    K2 : array_like, shape (l, p), optional
        Learning residual gain; designed when omitted (see above).
    sigma : float, optional
        The positive constant of (18)-(19).
    gain_bound : float, optional
        Bound on :math:`\|Y\|` (with :math:`P \succeq I`, a bound on
        :math:`\|\bar L\|`); keeps the gain finite.
    solver : str, optional
        ``'CLARABEL'`` (default, SCS fallback), ``'SCS'`` or another
        installed SDP solver.
    solver_options : dict, optional
        Passed straight to ``Problem.solve``.

    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    L : ndarray, shape (n+m, p)
    K1 : ndarray, shape (l, l)
    K2 : ndarray, shape (l, p)
    info : LMIInfo

    Raises
    ------
    LMIInfeasibleError
        If the LMIs are infeasible or the certificate does not re-check.

    """
    reject_kwargs(kwargs)
    aug = _check_model(model)
    nb, p, l = aug.nbar, model.p, model.l
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    sigma = as_scalar(sigma, 'sigma', positive=True)
    gain_bound = as_scalar(gain_bound, 'gain_bound', positive=True)
    reg = _check_region(region, alpha, 'region')
    c418 = 4.0 + 2.0 * sigma
    if K1 is None:
        K1 = 0.99 / np.sqrt(c418) * np.eye(l)
    K1 = as_matrix(K1, 'K1', (l, l))
    k1_eigs = np.linalg.eigvalsh(c418 * K1.T @ K1)
    if not (k1_eigs.min() > 0 and k1_eigs.max() <= 1 + 1e-12):
        raise ValueError(
            f"K1 must satisfy (18), 0 < (4 + 2 sigma) K1^T K1 <= I; "
            f"received K1 with (4 + 2 sigma) K1^T K1 eigenvalues {k1_eigs}")
    K2_given = K2 is not None
    if K2_given:
        K2 = as_matrix(K2, 'K2', (l, p))
    A, C, E = aug.A, aug.C, aug.E
    gamma = model.gamma
    Bg, H = _lipschitz_structure(aug)

    def build(margin, drop):
        P = cp.Variable((nb, nb), symmetric=True, name='P')
        R = cp.Variable((nb, nb), symmetric=True, name='R')
        Y = cp.Variable((nb, p), name='Y')
        nu = cp.Variable(nonneg=True, name='nu')
        t = cp.Variable(name='t')
        blocks = _lipschitz_blocks(P, Y, R, nu, A, C, E, Bg, H, gamma,
                                   alpha, K2 if K2_given else None, c418,
                                   t, gain_bound, reg, cp.bmat,
                                   drop=drop)
        cons = [b << -margin * np.eye(b.shape[0])
                for key, b in blocks['neg'].items()]
        cons += [b >> margin * np.eye(b.shape[0]) * (key == 'P>I')
                 for key, b in blocks['pos'].items()]
        obj = cp.Maximize(t) if not K2_given else cp.Minimize(
            cp.trace(P) / nb)
        if K2_given:
            cons.append(t == 0)
        else:
            cons.append(t <= 1e6)
        return cp.Problem(obj, cons), {'P': P, 'Y': Y, 'R': R, 'nu': nu,
                                       't': t}

    def certify(v, margin):
        P, R = v['P'], v['R']
        L = np.linalg.solve(P, v['Y'])
        blocks = _lipschitz_blocks(P, P @ L, R, float(v['nu']), A, C, E, Bg,
                                   H, gamma, alpha,
                                   K2 if K2_given else None, c418,
                                   float(v['t']), gain_bound, reg, np.block)
        margins, failed = _check_blocks(blocks, margin)
        return margins, failed, (L, v)

    knobs = {'_main': 'observer_lmi',
             'lmi': "lower alpha, raise gain_bound or check that (Abar, "
                    "Cbar) is observable and gamma small enough",
             'observer_lmi': "lower alpha or raise gain_bound",
             'disk': "enlarge the disk or move its center left",
             'sector': "widen the sector angle",
             'gain_bound': "raise gain_bound",
             'R_bound_19': "reduce K2 or sigma"}
    (L, v), margins, margin, slv, status, elapsed, attempts = \
        _solve_certified('design_lipschitz_observer', build, certify, knobs,
                         solver, solver_options)
    R = v['R']
    if not K2_given:
        G = C @ np.linalg.solve(L @ C - aug.A_lin, E)
        Gp = np.linalg.pinv(G)
        W = Gp @ C
        # largest k with c418 k^2 W^T W <= R  (generalised eigenvalue)
        Rr = (R + R.T) / 2 + 1e-12 * np.eye(nb)
        lam = np.max(np.real(np.linalg.eigvals(np.linalg.solve(Rr,
                                                                W.T @ W))))
        k = 0.99 / np.sqrt(c418 * max(lam, 1e-300))
        K2 = k * Gp
        if _min_eig(R - c418 * (K2 @ C).T @ (K2 @ C)) < -1e-9 * max(
                1.0, np.linalg.norm(R)):
            raise LMIInfeasibleError(
                "design_lipschitz_observer: the designed K2 violates (19); "
                "lower alpha to leave room for R", lmi='R_bound_19')
    margins['R_bound_19'] = -_min_eig(R - c418 * (K2 @ C).T @ (K2 @ C))
    eig = _eigs(A - L @ C)
    eig_lin = _eigs(aug.A_lin - L @ C)
    info = LMIInfo(design='lipschitz observer', status=status, solver=slv,
                   solve_time=elapsed, P=v['P'], alpha=alpha,
                   decay_rate=float(-eig_lin.real.max()), hinf_level=None,
                   eigenvalues=eig, eigenvalues_linearized=eig_lin,
                   margins=margins, margin=margin, scale=1.0,
                   extra={'R': R, 'nu': float(v['nu']), 't': float(v['t']),
                          'sigma': sigma, 'attempts': attempts,
                          'fault_dc_gain': fault_dc_gain(model, L, K1, K2,
                                                         1.0)})
    return L, K1, K2, info


def _lipschitz_blocks(P, Y, R, nu, A, C, E, Bg, H, gamma, alpha, K2, c418,
                      t, gain_bound, reg, bmat, drop=()):
    nb, p = Y.shape
    n = Bg.shape[1]
    l = E.shape[1]

    PA = P @ A - Y @ C
    PAt = A.T @ P - C.T @ Y.T
    neg = {}
    pos = {}
    neg['observer_lmi'] = bmat([
        [PA + PAt + R + 2 * alpha * P + nu * gamma ** 2 * (H.T @ H),
         P @ Bg, P @ E],
        [Bg.T @ P, -nu * np.eye(n), np.zeros((n, l))],
        [E.T @ P, np.zeros((l, n)), -np.eye(l)]])
    for key, blk in _region_blocks(P, PA, reg, bmat).items():
        if key not in drop:
            neg[key] = blk
    if 'gain_bound' not in drop:
        pos['gain_bound'] = bmat([[gain_bound * np.eye(Y.shape[0]), Y],
                                  [Y.T, gain_bound * np.eye(p)]])
    pos['P>I'] = P - np.eye(nb)
    if K2 is not None:
        pos['R_bound_19'] = R - c418 * (K2 @ C).T @ (K2 @ C)
    else:
        pos['R_bound_19'] = R - t * (C.T @ C)
    return {'neg': neg, 'pos': pos}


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
    return margins, failed


# ---------------------------------------------------------------------------
# joint state/fault observer


def design_joint_observer(model, *, tau1=0.01, alpha=2.0,
                          region=('disk', -20.0, 18.0), hinf_bound=None,
                          gain_bound=300.0, solver=None, solver_options=None, **kwargs):
    r"""Joint state/fault observer: the unbiased learning law.

    The fault is appended to the state, :math:`\xi = [\bar x; f]`, with
    :math:`A_a = [[\bar A, \bar E], [0, 0]]`, :math:`C_a = [\bar C, 0]`.
    The gain :math:`[\bar L; \Gamma] = P_a^{-1} Y_a` solves

    .. math::

        \begin{bmatrix}
        P_a A_a - Y_a C_a + A_a^T P_a - C_a^T Y_a^T + 2\alpha P_a
          + \nu\gamma^2 H^T H + C_f^T C_f & P_a B_g & P_a B_f \\
        B_g^T P_a & -\nu I & 0 \\
        B_f^T P_a & 0 & -h^2 I
        \end{bmatrix} \prec 0,
        \qquad P_a \succ 0,

    with :math:`B_f = [0; I_l]` (the fault derivative enters the error
    dynamics), :math:`C_f = [0, I_l]` (the fault-estimation error) and the
    S-procedure term for the Lipschitz nonlinearity.  It certifies a decay
    rate :math:`\alpha` and an H-infinity bound :math:`h` from
    :math:`\dot f` to :math:`f - \hat f`.  A pole region is imposed on
    :math:`A_a - [\bar L; \Gamma] C_a` with the same :math:`P_a`:

    .. math::

        \begin{bmatrix} -r P_a & (M - cI)^T P_a \\ P_a (M - cI) & -r P_a
        \end{bmatrix} \prec 0

    for the disk of center :math:`c` and radius :math:`r`.

    The continuous law :math:`\dot{\hat f} = \Gamma \varepsilon` is the
    learning law of eq. (10) with :math:`K_1 = I`,
    :math:`K_2 = \tau_1 \Gamma` (a sampled integrator).  **This departs
    from condition (18)**, which demands :math:`(4 + 2\sigma)K_1^T K_1 \le
    I`, i.e. :math:`|K_1| < 1/2`: the steady-state estimate of a constant
    fault is :math:`Z_{ss} = (I - K_1 + K_2 G)^{-1} K_2 G f`, so any
    :math:`K_1 \ne I` leaves a bias and :math:`K_1 = I` is the only
    unbiased value.  Stability of the sampled loop is checked separately
    (:func:`learning_loop_decay_rate`).

    Parameters
    ----------
    model : NCSModel
        The plant; the joint pair must be observable.
    tau1 : float, optional
        Learning period (s), used for :math:`K_2 = \tau_1 \Gamma`.
    alpha : float, optional
        Decay rate (1/s), ``>= 0``.
    region : tuple or dict or None, optional
        Pole region, as for :func:`design_lipschitz_observer`; default the
        disk of center -20 and radius 18 (eigenvalues between -38 and -2).
        Without a region the H-infinity minimisation drives the gain up.
    hinf_bound : float, optional
        If given, require :math:`h \le` `hinf_bound` and minimise the gain
        norm :math:`\|Y_a\|_F`; otherwise minimise :math:`h` (plus a small
        trace penalty on :math:`P_a` that keeps the optimum well
        conditioned).
    gain_bound : float, optional
        Bound on :math:`\|[\bar L; \Gamma]\|`, imposed as
        :math:`\begin{bmatrix} P_a & Y_a \\ Y_a^T & \kappa^2 I
        \end{bmatrix} \succeq 0` with :math:`P_a \succeq I`.  It keeps the
        sampled learning loop stable (large gains defeat the sampling).
    solver, solver_options
        As for :func:`design_lipschitz_observer`.

    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    L : ndarray, shape (n+m, p)
    K1 : ndarray, shape (l, l)
        The identity.
    K2 : ndarray, shape (l, p)
        :math:`\tau_1 \Gamma`.
    info : LMIInfo
        ``info.Gamma`` holds :math:`\Gamma`.

    """
    reject_kwargs(kwargs)
    aug = _check_model(model)
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    hinf_bound = as_scalar(hinf_bound, 'hinf_bound', positive=True,
                           allow_none=True)
    gain_bound = as_scalar(gain_bound, 'gain_bound', positive=True)
    reg = _check_region(region, alpha, 'region')
    if not pbh_observable(*aug.joint_matrices()):
        raise ValueError(
            "model: the joint pair ([[Abar, Ebar], [0, 0]], [Cbar, 0]) is "
            "not observable, so the fault cannot be estimated")
    nb, n, p, l = aug.nbar, model.n, model.p, model.l
    na = nb + l
    Aa, Ca = aug.joint_matrices()
    s = _time_scale(aug)
    As, gs, als = Aa / s, model.gamma / s, alpha / s
    regs = _scale_region(reg, s)
    Bg0, H0 = _lipschitz_structure(aug)
    n = Bg0.shape[1]
    Bg = np.vstack([Bg0, np.zeros((l, n))])
    H = np.hstack([H0, np.zeros((n, l))])
    Bf = np.vstack([np.zeros((nb, l)), np.eye(l)]) / s
    Cf = np.hstack([np.zeros((l, nb)), np.eye(l)])
    gbs = gain_bound / s

    def blocks_of(Pa, Ya, nu, h, bmat, drop=(), data=None):
        As_, Ca_, Bg_, H_, Bf_, Cf_, I_ = data or (As, Ca, Bg, H, Bf, Cf,
                                                   np.eye(na))
        PM = Pa @ As_ - Ya @ Ca_
        PMt = As_.T @ Pa - Ca_.T @ Ya.T
        neg = {'observer_brl': bmat([
            [PM + PMt + 2 * als * Pa + nu * gs ** 2 * (H_.T @ H_),
             Pa @ Bg_, Pa @ Bf_, Cf_.T],
            [Bg_.T @ Pa, -nu * np.eye(n), np.zeros((n, l)), np.zeros((n, l))],
            [Bf_.T @ Pa, np.zeros((l, n)), -h * np.eye(l), np.zeros((l, l))],
            [Cf_, np.zeros((l, n)), np.zeros((l, l)), -h * np.eye(l)]])}
        for key, blk in _region_blocks(Pa, PM, regs, bmat).items():
            if key not in drop:
                neg[key] = blk
        pos = {'Pa>I': Pa - I_}
        if 'gain_bound' not in drop:
            pos['gain_bound'] = bmat([[Pa, Ya],
                                      [Ya.T, gbs ** 2 * np.eye(p)]])
        return {'neg': neg, 'pos': pos}

    # Exact diagonal change of coordinates xi = D xi' (D balances As):
    # P' = D Pa D, Y' = D Ya, every LMI congruent to the original, so the
    # optimum is unchanged; the data are better scaled for the solver.
    d = _balancing(As)
    Di = 1.0 / d
    bal = (Di[:, None] * As * d, Ca * d, Di[:, None] * Bg, H * d,
           Di[:, None] * Bf, Cf * d, np.diag(d ** 2))
    dd = {'observer_brl': np.concatenate([d ** 2, np.ones(n + 2 * l)]),
          'disk': np.concatenate([d ** 2, d ** 2]),
          'sector': np.concatenate([d ** 2, d ** 2])}

    def build(margin, drop):
        Pb = cp.Variable((na, na), symmetric=True, name='Pa')
        Yb = cp.Variable((na, p), name='Ya')
        nu = cp.Variable(nonneg=True, name='nu')
        h = cp.Variable(nonneg=True, name='h')
        blk = blocks_of(Pb, Yb, nu, h, cp.bmat, drop, data=bal)
        cons = [b << -margin * np.diag(dd[key])
                for key, b in blk['neg'].items()]
        cons += [b >> 0 for b in blk['pos'].values()]
        if hinf_bound is not None and 'hinf_bound' not in drop:
            cons.append(h <= hinf_bound)
            obj = cp.Minimize(cp.norm(cp.multiply(Di[:, None], Yb), 'fro'))
        else:
            obj = cp.Minimize(h + (Di ** 2) @ cp.diag(Pb) / (na * _PA_REG))
        Pa = cp.multiply(np.outer(Di, Di), Pb)
        Ya = cp.multiply(Di[:, None], Yb)
        return cp.Problem(obj, cons), {'Pa': Pa, 'Ya': Ya, 'nu': nu,
                                       'h': h}

    def certify(v, margin):
        Pa = (v['Pa'] + v['Pa'].T) / 2
        La_s = np.linalg.solve(Pa, v['Ya'])
        blk = blocks_of(Pa, Pa @ La_s, float(v['nu']), float(v['h']),
                        np.block)
        margins, failed = _check_blocks(blk, margin)
        return margins, failed, (La_s, dict(v, Pa=Pa))

    knobs = {'_main': 'observer_brl',
             'lmi': "lower alpha, raise hinf_bound or enlarge the disk",
             'observer_brl': "lower alpha, raise hinf_bound or raise "
                             "gain_bound",
             'disk': "enlarge the disk or move its center left",
             'sector': "widen the sector angle",
             'hinf_bound': "raise hinf_bound",
             'Pa>I': "lower alpha"}
    (La_s, v), margins, margin, slv, status, elapsed, attempts = \
        _solve_certified('design_joint_observer', build, certify, knobs,
                         solver, solver_options)
    La = s * La_s
    L, Gamma = La[:nb], La[nb:]
    eig = _eigs(Aa - La @ Ca)
    Aa_lin = Aa.copy()
    Aa_lin[:nb, :nb] = aug.A_lin
    eig_lin = _eigs(Aa_lin - La @ Ca)
    h = float(v['h'])
    info = LMIInfo(design='joint observer', status=status, solver=slv,
                   solve_time=elapsed, P=v['Pa'], alpha=alpha,
                   decay_rate=float(-eig_lin.real.max()), hinf_level=h,
                   eigenvalues=eig, eigenvalues_linearized=eig_lin,
                   margins=margins, margin=margin, scale=s, Gamma=Gamma,
                   extra={'nu': float(v['nu']), 'tau1': tau1,
                          'region': reg, 'attempts': attempts})
    return L, np.eye(l), tau1 * Gamma, info


def _scale_region(reg, s):
    out = dict(reg)
    if reg['disk'] is not None:
        out['disk'] = (reg['disk'][0] / s, reg['disk'][1] / s)
    return out


# ---------------------------------------------------------------------------
# FTC controller


def design_ftc_controller(model, *, alpha=1.5, region=('disk', -6.0, 5.0),
                          gain_bound=1e6, hinf_bound=None, S=None, Q=None,
                          outputs=None, solver=None, solver_options=None,
                          **kwargs):
    r"""FTC state feedback :math:`L_2` by the bounded real lemma, corrected.

    The closed loop :math:`\dot{\bar x} = (\bar A - \bar B L_2)\bar x +
    B_g \phi + B_w w` with :math:`|\phi| \le \gamma |H \bar x|` and the
    estimation errors as disturbance, :math:`w = [L_2 e; f - \hat f]`,
    :math:`B_w = [\bar B, \bar E]`, is certified with
    :math:`X = P^{-1} \succeq I` and :math:`M = L_2 X`:

    .. math::

        \begin{bmatrix}
        \Pi + 2\alpha X + \mu B_g B_g^T & B_w & \gamma X H^T
          & X \bar C^T \\
        B_w^T & -h I & 0 & 0 \\
        \gamma H X & 0 & -\mu I & 0 \\
        \bar C X & 0 & 0 & -h I
        \end{bmatrix} \prec 0,
        \qquad \Pi = \bar A X - \bar B M + X \bar A^T - M^T \bar B^T,

    the corrected (33)/(34): the S-procedure in the dual form with
    :math:`\mu = 1/\nu`, the sign of the last block fixed, and the
    performance output the measured output :math:`Y = \bar C \bar x`
    (certified L2 gain :math:`h` from the estimation errors to the
    outputs).  Added: a decay rate :math:`\alpha`, a pole region for
    :math:`\bar A - \bar B L_2` (dual Chilali-Gahinet form) and
    :math:`\|M\| \le \kappa` with :math:`X \succeq I`, so that
    :math:`\|L_2\| \le \kappa`.  Minimising :math:`h` alone is ill-posed
    (gains of order 1e5); the objective is :math:`\kappa + 10^{-3} h`.
    :math:`B_g, H` select the rows of :math:`\bar g` and the states it
    depends on (read from its Jacobian).

    Then :math:`L_3` follows from the DC matching condition
    (:func:`~ncsftc_control.design.fault_matching_gain`) and the reference
    feedforward from the regulator equations
    (:func:`~ncsftc_control.design.regulator_feedforward`).  A
    ``UserWarning`` is issued when Assumption 4.1 fails (it does for the
    robot); the matching gain does not need it.

    Parameters
    ----------
    model : NCSModel
        The plant; :math:`(\bar A, \bar B)` must be controllable.
    alpha : float, optional
        Decay rate (1/s), ``>= 0``.
    region : tuple or dict or None, optional
        Pole region; default the disk of center -6 and radius 5.
    gain_bound : float, optional
        Bound on :math:`\|M\| = \|L_2 X\|` (hence on :math:`\|L_2\|`);
        :math:`\|M\|` is minimised.
    hinf_bound : float, optional
        Require the certified H-infinity level :math:`h \le` `hinf_bound`.
    S, Q : array_like, optional
        Exosystem of the reference; default
        :func:`~ncsftc_control.design.default_exosystem`.
    outputs : sequence of int, optional
        Outputs tracked by the feedforward (default all).
    solver, solver_options
        As for :func:`design_lipschitz_observer`.

    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    L2 : ndarray, shape (m, n+m)
    L3 : ndarray, shape (m, l)
    N : ndarray, shape (m, q)
        Feedforward :math:`u_{ff} = N w`.
    info : LMIInfo

    """
    reject_kwargs(kwargs)
    aug = _check_model(model)
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    gain_bound = as_scalar(gain_bound, 'gain_bound', positive=True)
    hinf_bound = as_scalar(hinf_bound, 'hinf_bound', positive=True,
                           allow_none=True)
    reg = _check_region(region, alpha, 'region')
    S, Q = default_exosystem(model, S, Q)
    if not pbh_observable(aug.A.T, aug.B.T):
        raise ValueError("model: (Abar, Bbar) is not controllable")
    nb, m, l = aug.nbar, model.m, model.l
    s = _time_scale(aug)
    As, Bs = aug.A / s, aug.B / s
    Bw = np.hstack([aug.B, aug.E]) / s
    nw = m + l
    gs, als = model.gamma / s, alpha / s
    regs = _scale_region(reg, s)
    Bg, H = _lipschitz_structure(aug)
    n = Bg.shape[1]
    Cz = aug.C
    nz = Cz.shape[0]

    def blocks_of(X, M, mu, h, kappa, bmat, drop=(), data=None):
        As_, Bs_, Bw_, Bg_, H_, Cz_, Di2 = data or (As, Bs, Bw, Bg, H, Cz,
                                                    np.ones(nb))
        AX = As_ @ X - Bs_ @ M
        XAt = X @ As_.T - M.T @ Bs_.T
        neg = {'controller_brl': bmat([
            [AX + XAt + 2 * als * X + mu * (Bg_ @ Bg_.T), Bw_,
             gs * X @ H_.T, X @ Cz_.T],
            [Bw_.T, -h * np.eye(nw), np.zeros((nw, n)), np.zeros((nw, nz))],
            [gs * H_ @ X, np.zeros((n, nw)), -mu * np.eye(n),
             np.zeros((n, nz))],
            [Cz_ @ X, np.zeros((nz, nw)), np.zeros((nz, n)),
             -h * np.eye(nz)]])}
        for key, blk in _region_blocks(X, AX, regs, bmat,
                                       dual=True).items():
            if key not in drop:
                neg[key] = blk
        pos = {'X>I': X - np.diag(Di2),
               'M_norm': bmat([[kappa * np.eye(m), M],
                               [M.T, kappa * np.diag(Di2)]])}
        return {'neg': neg, 'pos': pos}

    # Exact diagonal change of coordinates x = D x' (D balances As):
    # X' = D^-1 X D^-1, M' = M D^-1, every LMI congruent to the original,
    # so the optimum is unchanged; the data are better scaled.
    d = _balancing(As)
    Di = 1.0 / d
    bal = (Di[:, None] * As * d, Di[:, None] * Bs, Di[:, None] * Bw,
           Di[:, None] * Bg, H * d, Cz * d, Di ** 2)
    dd = {'controller_brl': np.concatenate([Di ** 2, np.ones(nw + n + nz)]),
          'disk': np.concatenate([Di ** 2, Di ** 2]),
          'sector': np.concatenate([Di ** 2, Di ** 2])}

    def build(margin, drop):
        Xb = cp.Variable((nb, nb), symmetric=True, name='X')
        Mb = cp.Variable((m, nb), name='M')
        mu = cp.Variable(nonneg=True, name='mu')
        h = cp.Variable(nonneg=True, name='h')
        kappa = cp.Variable(nonneg=True, name='kappa')
        blk = blocks_of(Xb, Mb, mu, h, kappa, cp.bmat, drop, data=bal)
        cons = [b << -margin * np.diag(dd[key])
                for key, b in blk['neg'].items()]
        cons += [b >> 0 for b in blk['pos'].values()]
        if 'gain_bound' not in drop:
            cons.append(kappa <= gain_bound)
        if hinf_bound is not None and 'hinf_bound' not in drop:
            cons.append(h <= hinf_bound)
        prob = cp.Problem(cp.Minimize(kappa + _H_WEIGHT * h), cons)
        X = cp.multiply(np.outer(d, d), Xb)
        M = cp.multiply(d[None, :], Mb)
        return prob, {'X': X, 'M': M, 'mu': mu, 'h': h, 'kappa': kappa}

    def certify(v, margin):
        X = (v['X'] + v['X'].T) / 2
        L2 = np.linalg.solve(X.T, v['M'].T).T
        blk = blocks_of(X, L2 @ X, float(v['mu']), float(v['h']),
                        float(v['kappa']), np.block)
        margins, failed = _check_blocks(blk, margin)
        xmin = _min_eig(X)
        margins['X>0'] = xmin
        if not xmin > 0:
            failed.append('X>0')
        return margins, failed, (L2, dict(v, X=X))

    knobs = {'_main': 'controller_brl',
             'lmi': "lower alpha, enlarge the disk or raise gain_bound",
             'controller_brl': "lower alpha, enlarge the disk or raise "
                               "gain_bound",
             'disk': "enlarge the disk or move its center left",
             'sector': "widen the sector angle",
             'gain_bound': "raise gain_bound",
             'X>I': "raise gain_bound", 'X>0': "lower alpha"}
    (L2, v), margins, margin, slv, status, elapsed, attempts = \
        _solve_certified('design_ftc_controller', build, certify, knobs,
                         solver, solver_options)
    if not aug.assumption_41_holds():
        warnings.warn(
            "Assumption 4.1 (rank [Bbar, Ebar] = rank Bbar) fails for this "
            "model: the fault is not matched at the input; L3 is the "
            "DC-matching gain, which cancels constant faults at the outputs "
            "only", UserWarning, stacklevel=2)
    L3 = fault_matching_gain(model, L2)
    N, _ = regulator_feedforward(model, L2, S, Q, outputs)
    eig = _eigs(aug.A - aug.B @ L2)
    eig_lin = _eigs(aug.A_lin - aug.B @ L2)
    X = v['X']
    info = LMIInfo(design='ftc controller', status=status, solver=slv,
                   solve_time=elapsed, P=np.linalg.inv(X), X=X, alpha=alpha,
                   decay_rate=float(-eig_lin.real.max()),
                   hinf_level=float(v['h']),
                   eigenvalues=eig, eigenvalues_linearized=eig_lin,
                   margins=margins, margin=margin, scale=s,
                   extra={'mu': float(v['mu']),
                          'M_norm_bound': float(v['kappa']),
                          'L2_norm': float(np.linalg.norm(L2, 2)),
                          'S': S, 'Q': Q, 'attempts': attempts})
    return L2, L3, N, info


# ---------------------------------------------------------------------------
# everything at once


def design_lmi(model, *, tau1=0.01, observer='joint', observer_alpha=1.5,
               observer_region='auto', hinf_bound=10.0,
               observer_gain_bound=300.0, controller_alpha=1.5,
               controller_region=('disk', -6.0, 5.0), gain_bound=1e6,
               S=None, Q=None, D=None, outputs=None,
               solver=None, solver_options=None, **kwargs):
    r"""Design every loop gain by certified LMIs.

    Runs :func:`design_joint_observer` (or, with
    ``observer='lipschitz'``, the biased :func:`design_lipschitz_observer`)
    and :func:`design_ftc_controller`, then checks that the sampled
    learning loop is stable (:func:`learning_loop_decay_rate` > 0).  This is
    the default design of ``create_ncs_iosystem``.

    Parameters
    ----------
    model : NCSModel
        The plant.
    tau1 : float, optional
        Learning period (s).
    observer : {'joint', 'lipschitz'}, optional
        Which observer design to use; ``'joint'`` (unbiased) by default.
    observer_alpha : float, optional
        Observer decay rate (1/s); default 1.5.
    observer_region : tuple, dict, None or 'auto', optional
        Observer pole region.  ``'auto'`` (default): the disk with
        eigenvalues between :math:`-\max(10.5, 1.2\lambda)` and -1.5, i.e.
        center -6 and radius 4.5 for the robot; the observer's error
        dynamics contain the network filter's pole :math:`-\lambda`, so a
        fixed disk would make the design infeasible for fast networks.
    hinf_bound : float, optional
        H-infinity bound from :math:`\dot f` to the fault-estimation error
        (joint observer); default 10, and the gain norm is minimised under
        it.  ``None`` minimises the H-infinity level instead, which gives a
        faster but fragile observer: for the robot an input delay margin of
        about 20 ms, against 0.22 s with the defaults
        (:func:`~ncsftc_control.design.loop_margins`), which matters for a
        loop closed over a network.
    observer_gain_bound : float, optional
        Bound on :math:`\|[\bar L; \Gamma]\|` (joint observer).
    controller_alpha : float, optional
        Closed-loop decay rate (1/s).
    controller_region : tuple or dict or None, optional
        Closed-loop pole region.
    gain_bound : float, optional
        Bound on :math:`\|M\| = \|L_2 X\|` (controller).
    S, Q : array_like, optional
        Reference exosystem (default :func:`~ncsftc_control.design.default_exosystem`).
    D : array_like, shape (m, p), optional
        Output-error gain of eq. (28); zero by default.
    outputs : sequence of int, optional
        Outputs tracked by the feedforward.
    solver, solver_options
        As for :func:`design_lipschitz_observer`.

    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    LoopGains
        With ``method='lmi'`` and ``info`` an :class:`LMIDesignInfo`.

    Examples
    --------
    >>> import warnings
    >>> import ncsftc_control.robot as rb
    >>> from ncsftc_control.lmi import design_lmi
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter('ignore')
    ...     gains = design_lmi(rb.single_link_robot())
    >>> gains.method
    'lmi'

    """
    reject_kwargs(kwargs)
    aug = _check_model(model)
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    m, p = model.m, model.p
    if isinstance(observer_region, str):
        if observer_region != 'auto':
            raise ValueError("observer_region must be a region, None or "
                             f"'auto'; received {observer_region!r}")
        fastest = max(10.5, 1.2 * model.lam)
        observer_region = ('disk', -(fastest + 1.5) / 2, (fastest - 1.5) / 2)
    if observer == 'joint':
        L, K1, K2, oinfo = design_joint_observer(
            model, tau1=tau1, alpha=observer_alpha, region=observer_region,
            hinf_bound=hinf_bound, gain_bound=observer_gain_bound,
            solver=solver, solver_options=solver_options)
    elif observer == 'lipschitz':
        L, K1, K2, oinfo = design_lipschitz_observer(
            model, alpha=observer_alpha, region=observer_region,
            solver=solver, solver_options=solver_options)
    else:
        raise ValueError(f"observer must be 'joint' or 'lipschitz'; "
                         f"received {observer!r}")
    L2, L3, N, cinfo = design_ftc_controller(
        model, alpha=controller_alpha, region=controller_region,
        gain_bound=gain_bound, S=S, Q=Q, outputs=outputs, solver=solver,
        solver_options=solver_options)
    rate = learning_loop_decay_rate(model, L, K1, K2, tau1)
    if not rate > 0:
        raise LMIInfeasibleError(
            f"design_lmi: the sampled learning loop is unstable with tau1 = "
            f"{tau1:g} s (decay rate {rate:.3g} 1/s); lower tau1 or shrink "
            f"the observer disk", lmi='learning_loop')
    Sx, Qx = cinfo.extra['S'], cinfo.extra['Q']
    D = np.zeros((m, p)) if D is None else as_matrix(D, 'D', (m, p))
    info = LMIDesignInfo(observer=oinfo, controller=cinfo,
                         learning_decay_rate=rate,
                         fault_dc_gain=fault_estimate_dc_gain(model, L, K1,
                                                              K2, tau1),
                         assumption_41=bool(aug.assumption_41_holds()))
    return LoopGains(L=L, K1=K1, K2=K2, tau1=tau1, L2=L2, L3=L3, D=D,
                     feedforward=N, S=Sx, Q=Qx, method='lmi', info=info)


# ---------------------------------------------------------------------------
# diagnostics


def fault_estimate_dc_gain(model, L, K1, K2, tau1):
    r"""Steady-state fault-estimate gain :math:`Z_{ss}/f` of a learning law.

    .. math::

        Z_{ss} = (I - K_1 + K_2 G)^{-1} K_2 G f, \qquad
        G = \bar C (\bar L \bar C - \bar A_{lin})^{-1} \bar E.

    Wraps :func:`~ncsftc_control.design.fault_dc_gain`.

    Parameters
    ----------
    model : NCSModel
        The plant.
    L : array_like, shape (n+m, p)
        Observer gain.
    K1 : array_like, shape (l, l)
        Learning-law memory gain.
    K2 : array_like, shape (l, p)
        Learning-law residual gain.
    tau1 : float
        Learning period (s).

    Returns
    -------
    ndarray, shape (l, l)

    """
    _check_model(model)
    return fault_dc_gain(model, L, K1, K2, tau1)


def learning_loop_decay_rate(model, L, K1, K2, tau1):
    r"""Decay rate (1/s) of the sampled learning loop.

    Between samples the observer error obeys
    :math:`\dot e = (\bar A_{lin} - \bar L \bar C) e - \bar E Z_k` with
    :math:`Z` held; the learning law is
    :math:`Z_{k+1} = K_1 Z_k + K_2 \bar C e_k`.  Over one period

    .. math::

        \begin{bmatrix} e_{k+1} \\ Z_{k+1} \end{bmatrix} =
        \begin{bmatrix} \Phi & -\Psi \bar E \\ K_2 \bar C & K_1
        \end{bmatrix}
        \begin{bmatrix} e_k \\ Z_k \end{bmatrix},
        \quad \Phi = e^{F \tau_1}, \quad
        \Psi = \int_0^{\tau_1} e^{F s}\, ds,

    with :math:`F = \bar A_{lin} - \bar L \bar C`.  The rate is
    :math:`-\ln \rho / \tau_1` with :math:`\rho` the spectral radius of the
    map (negative: the loop diverges).

    Parameters
    ----------
    model : NCSModel
        The plant.
    L : array_like, shape (n+m, p)
        Observer gain.
    K1 : array_like, shape (l, l)
        Learning-law memory gain.
    K2 : array_like, shape (l, p)
        Learning-law residual gain.
    tau1 : float
        Learning period (s).
        Learning period (s).

    Returns
    -------
    float

    """
    aug = _check_model(model)
    nb, p, l = aug.nbar, model.p, model.l
    L = as_matrix(L, 'L', (nb, p))
    K1 = as_matrix(K1, 'K1', (l, l))
    K2 = as_matrix(K2, 'K2', (l, p))
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    F = aug.A_lin - L @ aug.C
    big = np.zeros((nb + l, nb + l))
    big[:nb, :nb] = F
    big[:nb, nb:] = -aug.E
    ex = expm(big * tau1)
    Phi, PsiE = ex[:nb, :nb], ex[:nb, nb:]
    Msamp = np.block([[Phi, PsiE], [K2 @ aug.C, K1]])
    rho = float(np.max(np.abs(np.linalg.eigvals(Msamp))))
    if rho == 0.0:
        return float('inf')
    return float(-np.log(rho) / tau1)


def observer_error_eigenvalues(model, L, Gamma=None, *, linearized=False):
    r"""Eigenvalues of the observer error dynamics.

    :math:`\bar A - \bar L \bar C`, or with `Gamma` the joint matrix
    :math:`A_a - [\bar L; \Gamma] C_a`; with ``linearized=True``
    :math:`\bar A_{lin}` replaces :math:`\bar A`.

    Parameters
    ----------
    model : NCSModel
        The plant.
    L : array_like, shape (n+m, p)
        Observer gain.
    Gamma : array_like, shape (l, p), optional
        Learning rate of the joint observer.
    linearized : bool, optional
        Use the Jacobian-corrected :math:`\bar A_{lin}`.

    Returns
    -------
    ndarray (complex), sorted by real part

    """
    aug = _check_model(model)
    nb, p, l = aug.nbar, model.p, model.l
    L = as_matrix(L, 'L', (nb, p))
    A = aug.A_lin if linearized else aug.A
    if Gamma is None:
        return _eigs(A - L @ aug.C)
    Gamma = as_matrix(Gamma, 'Gamma', (l, p))
    Aa, Ca = aug.joint_matrices()
    Aa[:nb, :nb] = A
    return _eigs(Aa - np.vstack([L, Gamma]) @ Ca)


def controller_eigenvalues(model, L2, *, linearized=False):
    r"""Eigenvalues of :math:`\bar A - \bar B L_2` (or :math:`\bar A_{lin}`).

    Parameters
    ----------
    model : NCSModel
        The plant.
    L2 : array_like, shape (m, n+m)
        State-feedback gain.
    linearized : bool, optional
        Use the Jacobian-corrected :math:`\bar A_{lin}`.

    Returns
    -------
    ndarray (complex), sorted by real part

    """
    aug = _check_model(model)
    L2 = as_matrix(L2, 'L2', (model.m, aug.nbar))
    A = aug.A_lin if linearized else aug.A
    return _eigs(A - aug.B @ L2)


def paper_gains_diagnostics(tau1=0.01):
    r"""Diagnose the gains printed in Section 5.

    Parameters
    ----------
    tau1 : float, optional
        Learning period assumed for the sampled loop (not given in the
        paper).

    Returns
    -------
    dict
        ``fault_dc_gain`` (:math:`Z_{ss}/f`, about -7.6e-5),
        ``observer_eigs`` (:math:`\bar A - L_1 \bar C`),
        ``observer_eigs_linearized``, ``controller_eigs``
        (:math:`\bar A - \bar B L_2`), ``P_eigs`` and
        ``P_positive_definite`` (the printed P is indefinite),
        ``learning_decay_rate`` and ``fast_pair_damping``.

    """
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    model = single_link_robot()
    L1 = PAPER_GAINS['L1']['value']
    K1 = PAPER_GAINS['K1']['value']
    K2 = PAPER_GAINS['K2']['value']
    L2 = PAPER_GAINS['L2']['value']
    P = PAPER_GAINS['P']['value']
    obs = observer_error_eigenvalues(model, L1)
    fast = obs[np.argmax(np.abs(obs))]
    P_eigs = np.linalg.eigvalsh(P)
    return {
        'fault_dc_gain': fault_estimate_dc_gain(model, L1, K1, K2, tau1),
        'observer_eigs': obs,
        'observer_eigs_linearized': observer_error_eigenvalues(
            model, L1, linearized=True),
        'controller_eigs': controller_eigenvalues(model, L2),
        'P_eigs': P_eigs,
        'P_positive_definite': bool(P_eigs.min() > 0),
        'learning_decay_rate': learning_loop_decay_rate(model, L1, K1, K2,
                                                        tau1),
        'fast_pair_damping': float(-fast.real / abs(fast)),
    }


def _eig_pairs(eigs):
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(eigs)]


def _margins_json(margins):
    return {k: float(v) for k, v in margins.items()}


def design_report(model=None, **kw):
    r"""Design for a model and summarise it as the CLI's JSON.

    Parameters
    ----------
    model : NCSModel, optional
        Default :func:`~ncsftc_control.robot.single_link_robot`.
    **kw
        Passed to :func:`design_lmi`.

    Returns
    -------
    dict
        ``{"lambda", "observer": {"L", "Gamma", "K1", "K2", "tau1"},
        "controller": {"L2", "L3", "feedforward"}, "solve_time_s":
        {"observer", "controller"}, "certificate": {...}, "paper_gains":
        {"fault_dc_gain", "observer_eigs", "controller_eigs"}}``; matrices
        as nested lists, complex eigenvalues as ``[re, im]`` pairs.  The
        paper's gains are diagnosed only for the robot (``None`` otherwise).

    """
    is_robot = model is None
    if model is None:
        model = single_link_robot()
    _check_model(model)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        gains = design_lmi(model, **kw)
    info = gains.info
    oi, ci = info.observer, info.controller

    def cert(i):
        return {'status': i.status, 'solver': i.solver,
                'alpha': float(i.alpha), 'decay_rate': float(i.decay_rate),
                'hinf_level': (None if i.hinf_level is None
                               else float(i.hinf_level)),
                'margin': float(i.margin),
                'lmi_max_eigs': _margins_json(i.margins),
                'P_min_eig': float(np.linalg.eigvalsh(i.P).min()),
                'eigenvalues': _eig_pairs(i.eigenvalues),
                'eigenvalues_linearized': _eig_pairs(
                    i.eigenvalues_linearized)}

    paper = None
    if is_robot:
        pg = paper_gains_diagnostics(gains.tau1)
        paper = {'fault_dc_gain': np.asarray(pg['fault_dc_gain']).tolist(),
                 'observer_eigs': _eig_pairs(pg['observer_eigs']),
                 'controller_eigs': _eig_pairs(pg['controller_eigs'])}
    return {
        'lambda': float(model.lam),
        'observer': {'L': gains.L.tolist(), 'Gamma': gains.Gamma.tolist(),
                     'K1': gains.K1.tolist(), 'K2': gains.K2.tolist(),
                     'tau1': float(gains.tau1)},
        'controller': {'L2': gains.L2.tolist(), 'L3': gains.L3.tolist(),
                       'feedforward': gains.feedforward.tolist()},
        'solve_time_s': {'observer': float(oi.solve_time),
                         'controller': float(ci.solve_time)},
        'certificate': {
            'observer': cert(oi), 'controller': cert(ci),
            'learning_decay_rate': float(info.learning_decay_rate),
            'fault_dc_gain': np.asarray(info.fault_dc_gain).tolist(),
            'assumption_41': info.assumption_41},
        'paper_gains': paper,
    }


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
    (:mod:`~ncsftc_control.baseline_design`).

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
        cvxpy solver (default Clarabel).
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
            prob.solve(solver=solver or 'CLARABEL', **(solver_options or {}))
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
