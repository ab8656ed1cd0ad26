# lmi_controller.py - LMI design of the fault-tolerant state feedback (Lemma 4.1, corrected)
r"""LMI design of the FTC law (28): :math:`L_2` by the bounded real lemma.

:func:`design_ftc_controller` certifies the closed loop
:math:`\bar A - \bar B L_2` with the Lipschitz term and the estimation
errors as disturbance (eqs. (31)-(34), corrected), then adds the
fault-matching gain :math:`L_3` and the regulator feedforward
(:mod:`~ncsftc_control.design`).  Solved and certified by
:mod:`~ncsftc_control.design.lmi_solve`.
"""

import warnings

import cvxpy as cp
import numpy as np

from .._validation import as_scalar, reject_kwargs
from ..errors import LMIInfeasibleError
from ..model import check_model
from .checks import _eigs, pbh_detectable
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
from .placement import default_exosystem, fault_matching_gain, regulator_feedforward

__all__ = ['design_ftc_controller', 'CONTROLLER_ALPHA', 'CONTROLLER_REGION',
           'CONTROLLER_GAIN_BOUND']

#: Closed-loop decay rate (1/s) of the controller by default.
CONTROLLER_ALPHA = 1.5
#: Closed-loop pole region by default: eigenvalues between -11 and -1.
CONTROLLER_REGION = ('disk', -6.0, 5.0)
#: Bound on :math:`\|M\| = \|L_2 X\|` by default (loose: :math:`\|M\|` is
#: minimised).
CONTROLLER_GAIN_BOUND = 1e6
#: Weight of the H-infinity level in the controller objective (the gain
#: proxy ||M|| is minimised first; h breaks ties and stays finite).
_H_WEIGHT = 1e-3


# ---------------------------------------------------------------------------
# FTC controller


def design_ftc_controller(model, *, alpha=CONTROLLER_ALPHA,
                          region=CONTROLLER_REGION,
                          gain_bound=CONTROLLER_GAIN_BOUND, hinf_bound=None,
                          S=None, Q=None,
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
        :func:`~ncsftc_control.design.placement.default_exosystem`.
    outputs : sequence of int, optional
        Outputs tracked by the feedforward (default all).
    solver : str, optional
        The cvxpy solver, as for :func:`design_lipschitz_observer`.
    solver_options : dict, optional
        Options passed to the solver, as for
        :func:`design_lipschitz_observer`.

    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    L2 : ndarray, shape (m, n+m)
        State-feedback gain :math:`L_2 = M X^{-1}`.
    L3 : ndarray, shape (m, l)
        Fault-compensation gain (DC matching).
    N : ndarray, shape (m, q)
        Feedforward :math:`u_{ff} = N w`.
    info : LMIInfo
        The re-checked certificate; ``info.extra`` holds ``mu``,
        ``M_norm_bound``, ``L2_norm``, ``S``, ``Q``.

    Raises
    ------
    LMIInfeasibleError
        If the LMIs are infeasible, the certificate does not re-check, or
        :math:`(\bar A, \bar B)` has an uncontrollable mode slower than
        `alpha` (``lmi='stabilizability'``).

    """
    reject_kwargs(kwargs)
    aug = check_model(model).augmented()
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    gain_bound = as_scalar(gain_bound, 'gain_bound', positive=True)
    hinf_bound = as_scalar(hinf_bound, 'hinf_bound', positive=True,
                           allow_none=True)
    reg = _check_region(region, alpha, 'region')
    S, Q = default_exosystem(model, S, Q)
    if not pbh_detectable(aug.A.T, aug.B.T, alpha):
        raise LMIInfeasibleError(
            "design_ftc_controller: (Abar, Bbar) has an uncontrollable mode "
            f"slower than the decay rate alpha = {alpha:g}: the LMI designs "
            "on Abar and treats all of gbar as a Lipschitz uncertainty, so "
            "no gain certifies it; lower alpha, or move the Jacobian of g at "
            "the operating point into A (g(x) - J x, with its own Lipschitz "
            "constant)", lmi='stabilizability')
    data = _controller_data(aug, alpha, reg)
    knobs = {'_main': 'controller_brl',
             'lmi': "lower alpha, enlarge the disk or raise gain_bound",
             'controller_brl': "lower alpha, enlarge the disk or raise "
                               "gain_bound",
             'disk': "enlarge the disk or move its center left",
             'sector': "widen the sector angle",
             'gain_bound': "raise gain_bound",
             'X>I': "raise gain_bound", 'X>0': "lower alpha"}
    solved = _solve_certified(
        'design_ftc_controller',
        lambda margin, drop: _controller_problem(data, gain_bound,
                                                 hinf_bound, margin, drop),
        lambda v, margin: _controller_certify(data, v, margin),
        knobs, solver, solver_options)
    if not aug.assumption_41_holds():
        warnings.warn(
            "Assumption 4.1 (rank [Bbar, Ebar] = rank Bbar) fails for this "
            "model: the fault is not matched at the input; L3 is the "
            "DC-matching gain, which cancels constant faults at the outputs "
            "only", UserWarning, stacklevel=2)
    return _controller_package(aug, data, solved, alpha, S, Q, outputs)


# the controller's steps: data, blocks, problem, re-check, package

def _controller_data(aug, alpha, reg):
    """Time-scaled and balanced data of the controller's LMIs."""
    model = aug.model
    nb, m = aug.nbar, model.m
    s = _time_scale(aug)
    As, Bs = aug.A / s, aug.B / s
    Bw = np.hstack([aug.B, aug.E]) / s
    Bg, H = lipschitz_structure(aug)
    Cz = aug.C
    # Exact diagonal change of coordinates x = D x' (D balances As):
    # X' = D^-1 X D^-1, M' = M D^-1, every LMI congruent to the original,
    # so the optimum is unchanged; the data are better scaled.
    d = _balancing(As)
    Di = 1.0 / d
    nw, nc, nz = m + model.l, H.shape[0], Cz.shape[0]
    return {
        'nb': nb, 'm': m, 'nw': nw, 'nc': nc, 'nz': nz, 's': s, 'd': d,
        'gs': model.gamma / s, 'als': alpha / s,
        'regs': _scale_region(reg, s),
        'plain': (As, Bs, Bw, Bg, H, Cz, np.ones(nb)),
        'balanced': (Di[:, None] * As * d, Di[:, None] * Bs,
                     Di[:, None] * Bw, Di[:, None] * Bg, H * d, Cz * d,
                     Di ** 2),
        'congruence': {'controller_brl': np.concatenate(
                           [Di ** 2, np.ones(nw + nc + nz)]),
                       'disk': np.concatenate([Di ** 2, Di ** 2]),
                       'sector': np.concatenate([Di ** 2, Di ** 2])},
    }


def _controller_blocks(data, X, M, mu, h, kappa, bmat, drop=(),
                       balanced=False):
    """``{'neg': ..., 'pos': ...}`` LMI blocks of the controller."""
    As_, Bs_, Bw_, Bg_, H_, Cz_, Di2 = data['balanced' if balanced
                                            else 'plain']
    m, nw, nc, nz = data['m'], data['nw'], data['nc'], data['nz']
    als, gs = data['als'], data['gs']
    AX = As_ @ X - Bs_ @ M
    XAt = X @ As_.T - M.T @ Bs_.T
    neg = {'controller_brl': bmat([
        [AX + XAt + 2 * als * X + mu * (Bg_ @ Bg_.T), Bw_,
         gs * X @ H_.T, X @ Cz_.T],
        [Bw_.T, -h * np.eye(nw), np.zeros((nw, nc)), np.zeros((nw, nz))],
        [gs * H_ @ X, np.zeros((nc, nw)), -mu * np.eye(nc),
         np.zeros((nc, nz))],
        [Cz_ @ X, np.zeros((nz, nw)), np.zeros((nz, nc)),
         -h * np.eye(nz)]])}
    for key, blk in _region_blocks(X, AX, data['regs'], bmat,
                                   dual=True).items():
        if key not in drop:
            neg[key] = blk
    pos = {'X>I': X - np.diag(Di2),
           'M_norm': bmat([[kappa * np.eye(m), M],
                           [M.T, kappa * np.diag(Di2)]])}
    return {'neg': neg, 'pos': pos}


def _controller_problem(data, gain_bound, hinf_bound, margin, drop):
    """The cvxpy problem in balanced coordinates and its variables."""
    nb, m, d = data['nb'], data['m'], data['d']
    Xb = cp.Variable((nb, nb), symmetric=True, name='X')
    Mb = cp.Variable((m, nb), name='M')
    mu = cp.Variable(nonneg=True, name='mu')
    h = cp.Variable(nonneg=True, name='h')
    kappa = cp.Variable(nonneg=True, name='kappa')
    blk = _controller_blocks(data, Xb, Mb, mu, h, kappa, cp.bmat, drop,
                             balanced=True)
    cons = [b << -margin * np.diag(data['congruence'][key])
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


def _controller_certify(data, v, margin):
    """Re-check every LMI in numpy at the gain ``L2 = M X^-1``."""
    X = (v['X'] + v['X'].T) / 2
    L2 = np.linalg.solve(X.T, v['M'].T).T
    blk = _controller_blocks(data, X, L2 @ X, float(v['mu']), float(v['h']),
                             float(v['kappa']), np.block)
    margins, failed = _check_blocks(blk, margin)
    xmin = _min_eig(X)
    margins['X>0'] = xmin
    if not xmin > 0:
        failed.append('X>0')
    return margins, failed, (L2, dict(v, X=X))


def _controller_package(aug, data, solved, alpha, S, Q, outputs):
    """``(L2, L3, N, info)`` from a certified solve."""
    (L2, v), margins, margin, slv, status, elapsed, attempts = solved
    model = aug.model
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
                   margins=margins, margin=margin, scale=data['s'],
                   extra={'mu': float(v['mu']),
                          'M_norm_bound': float(v['kappa']),
                          'L2_norm': float(np.linalg.norm(L2, 2)),
                          'S': S, 'Q': Q, 'attempts': attempts})
    return L2, L3, N, info

