# lmi_observer.py - LMI design of the learning observer: joint (unbiased) and Theorem 3.1
r"""LMI design of the observer and its learning law.

* :func:`design_joint_observer`: the fault appended to the state, one
  bounded-real-lemma LMI for the gain :math:`[\bar L; \Gamma]`; the
  learning law :math:`K_1 = I`, :math:`K_2 = \tau_1 \Gamma` (unbiased).
* :func:`design_lipschitz_observer`: Theorem 3.1, eqs. (17)-(19),
  corrected (biased; kept for reference).

Both are solved and certified by :mod:`~ncsftc_control.design.lmi_solve`.
"""

import cvxpy as cp
import numpy as np

from .._validation import as_matrix, as_scalar, reject_kwargs
from ..errors import LMIInfeasibleError
from ..model import check_model
from .checks import _eigs, fault_dc_gain, pbh_detectable
from .gains import LEARNING_PERIOD
from .lmi_solve import (
    LMIInfo,
    _balancing,
    _check_blocks,
    _check_region,
    _min_eig,
    _region_blocks,
    _scale_region,
    _solve_certified,
    _time_scale,
    lipschitz_structure,
)

__all__ = ['design_joint_observer', 'design_lipschitz_observer',
           'JOINT_OBSERVER_ALPHA', 'JOINT_OBSERVER_REGION',
           'OBSERVER_GAIN_BOUND']

#: Decay rate (1/s) of :func:`design_joint_observer` by default.
JOINT_OBSERVER_ALPHA = 2.0
#: Pole region of :func:`design_joint_observer` by default: eigenvalues
#: between -38 and -2.
JOINT_OBSERVER_REGION = ('disk', -20.0, 18.0)
#: Bound on :math:`\|[\bar L; \Gamma]\|` of the joint observer by default.
OBSERVER_GAIN_BOUND = 300.0
#: Weight 1/_PA_REG of trace(Pa) added to the joint observer's objective:
#: the H-infinity infimum is approached only as Pa becomes singular, so a
#: small trace penalty keeps the optimum interior and well conditioned.
_PA_REG = 1e3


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
        Observer gain :math:`\bar L = P^{-1} Y`.
    K1 : ndarray, shape (l, l)
        Learning-law memory gain (as given or the default).
    K2 : ndarray, shape (l, p)
        Learning-law residual gain (as given or designed).
    info : LMIInfo
        The re-checked certificate; ``info.extra`` holds ``R``, ``nu``,
        ``t``, ``sigma`` and the biased ``fault_dc_gain``.

    Raises
    ------
    LMIInfeasibleError
        If the LMIs are infeasible or the certificate does not re-check.

    """
    reject_kwargs(kwargs)
    aug = check_model(model).augmented()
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
    Bg, H = lipschitz_structure(aug)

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
        K2 = _theorem31_K2(aug, L, R, c418)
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


def _theorem31_K2(aug, L, R, c418):
    """The least biased K2 = k pinv(G) that keeps (19) with the solved R."""
    C, nb = aug.C, aug.nbar
    G = C @ np.linalg.solve(L @ C - aug.A_lin, aug.E)
    Gp = np.linalg.pinv(G)
    W = Gp @ C
    # largest k with c418 k^2 W^T W <= R  (generalised eigenvalue)
    Rr = (R + R.T) / 2 + 1e-12 * np.eye(nb)
    lam = np.max(np.real(np.linalg.eigvals(np.linalg.solve(Rr, W.T @ W))))
    K2 = 0.99 / np.sqrt(c418 * max(lam, 1e-300)) * Gp
    if _min_eig(R - c418 * (K2 @ C).T @ (K2 @ C)) < -1e-9 * max(
            1.0, np.linalg.norm(R)):
        raise LMIInfeasibleError(
            "design_lipschitz_observer: the designed K2 violates (19); "
            "lower alpha to leave room for R", lmi='R_bound_19')
    return K2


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



# ---------------------------------------------------------------------------
# joint state/fault observer


def design_joint_observer(model, *, tau1=LEARNING_PERIOD,
                          alpha=JOINT_OBSERVER_ALPHA,
                          region=JOINT_OBSERVER_REGION, hinf_bound=None,
                          gain_bound=OBSERVER_GAIN_BOUND, solver=None,
                          solver_options=None, **kwargs):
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
    solver : str, optional
        The cvxpy solver, as for :func:`design_lipschitz_observer`.
    solver_options : dict, optional
        Options passed to the solver, as for
        :func:`design_lipschitz_observer`.

    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    L : ndarray, shape (n+m, p)
        Observer gain :math:`\bar L`.
    K1 : ndarray, shape (l, l)
        The identity.
    K2 : ndarray, shape (l, p)
        :math:`\tau_1 \Gamma`.
    info : LMIInfo
        The re-checked certificate; ``info.Gamma`` holds :math:`\Gamma`.

    Raises
    ------
    LMIInfeasibleError
        If the LMIs are infeasible, the certificate does not re-check, or
        the joint pair has an unobservable mode slower than `alpha`
        (``lmi='detectability'``).

    """
    reject_kwargs(kwargs)
    aug = check_model(model).augmented()
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    hinf_bound = as_scalar(hinf_bound, 'hinf_bound', positive=True,
                           allow_none=True)
    gain_bound = as_scalar(gain_bound, 'gain_bound', positive=True)
    reg = _check_region(region, alpha, 'region')
    if not pbh_detectable(*aug.joint_matrices(), alpha):
        raise LMIInfeasibleError(
            "design_joint_observer: the joint pair ([[Abar, Ebar], [0, 0]], "
            "[Cbar, 0]) has an unobservable mode slower than the decay rate "
            f"alpha = {alpha:g}, so no gain certifies it (the fault cannot "
            "be estimated, or alpha is too large; the LMI designs on Abar); "
            "lower alpha or measure more outputs", lmi='detectability')
    data = _joint_data(aug, alpha, reg, gain_bound)
    knobs = {'_main': 'observer_brl',
             'lmi': "lower alpha, raise hinf_bound or enlarge the disk",
             'observer_brl': "lower alpha, raise hinf_bound or raise "
                             "gain_bound",
             'disk': "enlarge the disk or move its center left",
             'sector': "widen the sector angle",
             'hinf_bound': "raise hinf_bound",
             'Pa>I': "lower alpha"}
    solved = _solve_certified(
        'design_joint_observer',
        lambda margin, drop: _joint_problem(data, hinf_bound, margin, drop),
        lambda v, margin: _joint_certify(data, v, margin),
        knobs, solver, solver_options)
    return _joint_package(aug, data, solved, alpha, tau1, reg)


# the joint observer's steps: data, blocks, problem, re-check, package

def _joint_data(aug, alpha, reg, gain_bound):
    """Time-scaled and balanced data of the joint observer's LMIs."""
    model = aug.model
    nb, p, l = aug.nbar, model.p, model.l
    na = nb + l
    Aa, Ca = aug.joint_matrices()
    s = _time_scale(aug)
    As = Aa / s
    Bg0, H0 = lipschitz_structure(aug)
    nr = Bg0.shape[1]             # rows of gbar that can be nonzero
    Bg = np.vstack([Bg0, np.zeros((l, nr))])
    H = np.hstack([H0, np.zeros((H0.shape[0], l))])
    Bf = np.vstack([np.zeros((nb, l)), np.eye(l)]) / s
    Cf = np.hstack([np.zeros((l, nb)), np.eye(l)])
    # Exact diagonal change of coordinates xi = D xi' (D balances As):
    # P' = D Pa D, Y' = D Ya, every LMI congruent to the original, so the
    # optimum is unchanged; the data are better scaled for the solver.
    d = _balancing(As)
    Di = 1.0 / d
    return {
        'nb': nb, 'na': na, 'p': p, 'l': l, 'nr': nr, 's': s,
        'Aa': Aa, 'Ca': Ca, 'gs': model.gamma / s, 'als': alpha / s,
        'regs': _scale_region(reg, s), 'gbs': gain_bound / s, 'Di': Di,
        'plain': (As, Ca, Bg, H, Bf, Cf, np.eye(na)),
        'balanced': (Di[:, None] * As * d, Ca * d, Di[:, None] * Bg, H * d,
                     Di[:, None] * Bf, Cf * d, np.diag(d ** 2)),
        'congruence': {'observer_brl': np.concatenate([d ** 2,
                                                       np.ones(nr + 2 * l)]),
                       'disk': np.concatenate([d ** 2, d ** 2]),
                       'sector': np.concatenate([d ** 2, d ** 2])},
    }


def _joint_blocks(data, Pa, Ya, nu, h, bmat, drop=(), balanced=False):
    """``{'neg': ..., 'pos': ...}`` LMI blocks of the joint observer."""
    As_, Ca_, Bg_, H_, Bf_, Cf_, I_ = data['balanced' if balanced
                                           else 'plain']
    nr, l, p = data['nr'], data['l'], data['p']
    als, gs = data['als'], data['gs']
    PM = Pa @ As_ - Ya @ Ca_
    PMt = As_.T @ Pa - Ca_.T @ Ya.T
    neg = {'observer_brl': bmat([
        [PM + PMt + 2 * als * Pa + nu * gs ** 2 * (H_.T @ H_),
         Pa @ Bg_, Pa @ Bf_, Cf_.T],
        [Bg_.T @ Pa, -nu * np.eye(nr), np.zeros((nr, l)), np.zeros((nr, l))],
        [Bf_.T @ Pa, np.zeros((l, nr)), -h * np.eye(l), np.zeros((l, l))],
        [Cf_, np.zeros((l, nr)), np.zeros((l, l)), -h * np.eye(l)]])}
    for key, blk in _region_blocks(Pa, PM, data['regs'], bmat).items():
        if key not in drop:
            neg[key] = blk
    pos = {'Pa>I': Pa - I_}
    if 'gain_bound' not in drop:
        pos['gain_bound'] = bmat([[Pa, Ya],
                                  [Ya.T, data['gbs'] ** 2 * np.eye(p)]])
    return {'neg': neg, 'pos': pos}


def _joint_problem(data, hinf_bound, margin, drop):
    """The cvxpy problem in balanced coordinates and its variables."""
    na, p, Di = data['na'], data['p'], data['Di']
    Pb = cp.Variable((na, na), symmetric=True, name='Pa')
    Yb = cp.Variable((na, p), name='Ya')
    nu = cp.Variable(nonneg=True, name='nu')
    h = cp.Variable(nonneg=True, name='h')
    blk = _joint_blocks(data, Pb, Yb, nu, h, cp.bmat, drop, balanced=True)
    cons = [b << -margin * np.diag(data['congruence'][key])
            for key, b in blk['neg'].items()]
    cons += [b >> 0 for b in blk['pos'].values()]
    if hinf_bound is not None and 'hinf_bound' not in drop:
        cons.append(h <= hinf_bound)
        obj = cp.Minimize(cp.norm(cp.multiply(Di[:, None], Yb), 'fro'))
    else:
        obj = cp.Minimize(h + (Di ** 2) @ cp.diag(Pb) / (na * _PA_REG))
    Pa = cp.multiply(np.outer(Di, Di), Pb)
    Ya = cp.multiply(Di[:, None], Yb)
    return cp.Problem(obj, cons), {'Pa': Pa, 'Ya': Ya, 'nu': nu, 'h': h}


def _joint_certify(data, v, margin):
    """Re-check every LMI in numpy at the gain ``Pa^-1 Ya``."""
    Pa = (v['Pa'] + v['Pa'].T) / 2
    La_s = np.linalg.solve(Pa, v['Ya'])
    blk = _joint_blocks(data, Pa, Pa @ La_s, float(v['nu']), float(v['h']),
                        np.block)
    margins, failed = _check_blocks(blk, margin)
    return margins, failed, (La_s, dict(v, Pa=Pa))


def _joint_package(aug, data, solved, alpha, tau1, reg):
    """Gains ``(L, K1 = I, K2 = tau1 Gamma, info)`` from a certified solve."""
    (La_s, v), margins, margin, slv, status, elapsed, attempts = solved
    nb, l, Aa, Ca = data['nb'], data['l'], data['Aa'], data['Ca']
    La = data['s'] * La_s
    L, Gamma = La[:nb], La[nb:]
    eig = _eigs(Aa - La @ Ca)
    Aa_lin = Aa.copy()
    Aa_lin[:nb, :nb] = aug.A_lin
    eig_lin = _eigs(Aa_lin - La @ Ca)
    info = LMIInfo(design='joint observer', status=status, solver=slv,
                   solve_time=elapsed, P=v['Pa'], alpha=alpha,
                   decay_rate=float(-eig_lin.real.max()),
                   hinf_level=float(v['h']),
                   eigenvalues=eig, eigenvalues_linearized=eig_lin,
                   margins=margins, margin=margin, scale=data['s'],
                   Gamma=Gamma,
                   extra={'nu': float(v['nu']), 'tau1': tau1,
                          'region': reg, 'attempts': attempts})
    return L, np.eye(l), tau1 * Gamma, info

