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

from .._validation import as_scalar, as_vector, reject_kwargs
from ..errors import LMIInfeasibleError
from ..model import check_model
from .checks import _eigs, _initial_offset, _residual_bound, pbh_detectable
from .gains import loop_exosystem_state, orbit_peak
from .lmi_solve import (
    LMIInfo,
    _balancing,
    _check_blocks,
    _check_options,
    _check_region,
    _check_solver,
    _min_eig,
    _region_blocks,
    _scale_region,
    _solve,
    _solve_certified,
    _solver_settings,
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
#: With ``umax``: the scale ``q`` of the invariant ellipsoid ``X_e = q X``
#: (``X >= I``) is this fraction of the largest ball it can hold.
_ELLIPSOID_BALL = 0.5
#: Weight of the H-infinity level in the controller objective (the gain
#: proxy ||M|| is minimised first; h breaks ties and stays finite).
_H_WEIGHT = 1e-3


# ---------------------------------------------------------------------------
# FTC controller


def design_ftc_controller(model, *, alpha=CONTROLLER_ALPHA,
                          region=CONTROLLER_REGION,
                          gain_bound=CONTROLLER_GAIN_BOUND, hinf_bound=None,
                          S=None, Q=None,
                          outputs=None, umax=None, x0=None, w0=None, solver=None,
                          solver_options=None, **kwargs):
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
    umax : float or array_like, shape (m,), optional
        Input magnitudes the actuators can deliver: adds the
        input-magnitude LMIs (``lmi='input_magnitude'``; docs/lmi.md), so
        that the loop from `x0` keeps :math:`|u_j| \le` ``umax[j]``
        (fault-free, exact estimates).  ``None`` (default): no such LMI.
    x0 : array_like, shape (n,) or (n+m,), optional
        Initial plant state (or plant and delay-filter state) of the
        input-magnitude LMIs; default zero (the scenarios' start).
    w0 : array_like, shape (q,), optional
        Initial exosystem state of the input-magnitude LMIs; default
        :func:`~ncsftc_control.design.gains.loop_exosystem_state`, where
        the loop's reference block starts without ``LoopGains.w0``.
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
        ``M_norm_bound``, ``L2_norm``, ``S``, ``Q`` and, with `umax`,
        ``peak_u`` (the guaranteed peak :math:`|u_j|`), ``umax``,
        ``feedforward_peak``, ``residual_bound``, ``x0_offset``,
        ``ellipsoid_X`` (the invariant ellipsoid's matrix :math:`X_e = q X`)
        and ``ellipsoid_scale`` (:math:`q`, half the largest ball the
        ellipsoid can hold; docs/lmi.md).

    Raises
    ------
    LMIInfeasibleError
        If the LMIs are infeasible, the certificate does not re-check, or
        :math:`(\bar A, \bar B)` has an uncontrollable mode slower than
        `alpha` (``lmi='stabilizability'``); ``lmi='input_magnitude'`` when
        `umax` cannot be met.
    ValueError
        If `umax` is not positive and finite, of shape () or (m,).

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
    umax = check_umax(umax, model.m)
    data = _controller_data(aug, alpha, reg)
    if umax is not None:
        data['umax'] = _input_magnitude_data(aug, data, umax, x0, S, Q,
                                             outputs, w0)
        if not data['umax']['trivial']:
            data['umax']['q'] = _ellipsoid_scale(data, solver, solver_options)
    knobs = {'_main': 'controller_brl',
             **({'input_magnitude': "raise umax, or lower controller_alpha "
                 "(the invariance LMI decays at the rate alpha)"}
                if umax is not None else {}),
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


def check_umax(umax, m):
    """``umax`` as a positive finite array of shape (m,), or None.

    Parameters
    ----------
    umax : float or array_like or None
        A scalar (every input) or one value per input.
    m : int
        Number of inputs.

    Returns
    -------
    ndarray, shape (m,) or None
        The bounds.

    Raises
    ------
    ValueError
        If `umax` is not positive and finite, or has another shape.
    """
    if umax is None:
        return None
    try:
        arr = np.array(umax, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"umax must be a positive number or an array of shape "
                        f"({m},); received {umax!r}") from None
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ValueError(f"umax must be a number or an array of shape ({m},) "
                         f"(one bound per input); received shape {arr.shape}")
    if not np.all(np.isfinite(arr) & (arr > 0)):
        raise ValueError(f"umax must be positive and finite; received "
                         f"{arr.tolist()}")
    return arr


def _input_magnitude_data(aug, data, umax, x0, S, Q, outputs, w0=None):
    """Feedback share, initial offset and residual of the umax LMIs."""
    model = aug.model
    # the regulator's Pi and Gff do not depend on L2 (N = Gff + L2 Pi)
    Gff, Pi = regulator_feedforward(model, np.zeros((model.m, aug.nbar)),
                                    S, Q, outputs)
    w0 = (loop_exosystem_state(S.shape[0]) if w0 is None
          else as_vector(w0, 'w0', S.shape[0]))
    ff = orbit_peak(Gff, S, w0)
    ub = umax - ff
    if not np.all(ub > 0):
        raise LMIInfeasibleError(
            f"design_ftc_controller: LMI 'input_magnitude' is infeasible: the "
            f"reference's steady-state input alone peaks at {ff.tolist()} "
            f"against umax = {umax.tolist()}; raise umax or choose a "
            f"smaller reference", lmi='input_magnitude')
    e0 = _initial_offset(aug, None if x0 is None else as_vector(x0, 'x0'),
                         Pi, w0)
    rbar = _residual_bound(aug, Pi, S, w0)
    Di = 1.0 / data['d']
    return {'umax': umax, 'ub': ub, 'ff': ff, 'e0': e0, 'e0b': Di * e0,
            'rbar': rbar, 'rs': rbar / data['s'], 'q': 1.0,
            'trivial': not (np.any(e0 != 0) or rbar > 0)}


def _ellipsoid_scale(data, solver, solver_options):
    """Scale ``q`` of the invariant ellipsoid ``X_e = q X`` (``X >= I``).

    The largest ball the invariant ellipsoid can hold under every LMI of
    the design (``max t`` with ``X_e >= t I``, strictness margins relative
    to ``t``), times :data:`_ELLIPSOID_BALL`: so the normalised problem
    holds a point with room, and its ``X`` is of order one.  Raises
    ``LMIInfeasibleError`` (``lmi='input_magnitude'``) when no such
    ellipsoid exists.
    """
    nb = data['nb']
    Xb = cp.Variable((nb, nb), symmetric=True, name='X')
    Mb = cp.Variable((data['m'], nb), name='M')
    mu, h, mu2 = (cp.Variable(nonneg=True, name=k) for k in ('mu', 'h', 'mu2'))
    t = cp.Variable(name='t')
    blk = _controller_blocks(data, Xb, Mb, mu, h, 0.0, cp.bmat, (),
                             balanced=True, mu2=mu2)
    name = _check_solver(solver)[0]
    opts, margin = _solver_settings(name, _check_options(solver_options),
                                    solver is not None, True)
    cons = [b << -margin * t * np.diag(_congruence(data, key))
            for key, b in blk['neg'].items()]
    cons += [b >> 0 for b in blk['strict'].values()]
    cons += [Xb >> t * np.diag(data['balanced'][-1])]
    prob = cp.Problem(cp.Maximize(t), cons)
    try:
        with warnings.catch_warnings():
            # an inaccurate answer only sets the scale; the design re-checks
            warnings.simplefilter('ignore', UserWarning)
            _solve(prob, name, opts)
        status = prob.status
    except cp.error.SolverError as exc:
        status = f"solver error ({exc})"
    if status not in (cp.OPTIMAL, cp.OPTIMAL_INACCURATE) or not t.value > 0:
        raise LMIInfeasibleError(
            f"design_ftc_controller: LMI 'input_magnitude' is infeasible "
            f"({name}: {status}): no invariant ellipsoid through x0 keeps "
            f"|u_j| below umax with these settings; raise umax, or lower "
            f"controller_alpha", lmi='input_magnitude', status=status)
    return _ELLIPSOID_BALL * float(t.value)


def _input_magnitude_blocks(data, X, M, AX, XAt, mu2, bmat, balanced):
    """``(neg, strict)`` blocks of the input-magnitude LMIs."""
    um = data['umax']
    _, _, _, Bg_, H_, _, _ = data['balanced' if balanced else 'plain']
    # X_e = q X: e0, ub and the residual enter divided by sqrt(q)
    rq = np.sqrt(um['q'])
    e0 = (um['e0b'] if balanced else um['e0'])[:, None] / rq
    ng, nc = Bg_.shape[1], H_.shape[0]
    als, gs, rs = data['als'], data['gs'], um['rs'] / rq
    top = AX + XAt + als * X + mu2 * (Bg_ @ Bg_.T)
    if um['rbar'] > 0:
        inv = bmat([[top, rs * Bg_, gs * X @ H_.T],
                    [rs * Bg_.T, -als * np.eye(ng), np.zeros((ng, nc))],
                    [gs * H_ @ X, np.zeros((nc, ng)), -mu2 * np.eye(nc)]])
    else:
        inv = bmat([[top, gs * X @ H_.T],
                    [gs * H_ @ X, -mu2 * np.eye(nc)]])
    strict = {'input_magnitude[x0]': bmat([[np.ones((1, 1)), e0.T],
                                           [e0, X]])}
    for j, ub in enumerate(um['ub'] / rq):
        strict[f'input_magnitude[u{j}]'] = bmat([[np.full((1, 1), ub ** 2),
                                                  M[j:j + 1, :]],
                                                 [M[j:j + 1, :].T, X]])
    return {'input_magnitude[invariance]': inv}, strict


def _controller_blocks(data, X, M, mu, h, kappa, bmat, drop=(),
                       balanced=False, mu2=None):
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
    out = {'neg': neg, 'pos': pos}
    if _has_umax_lmis(data) and 'input_magnitude' not in drop:
        # in the scaled variable: the ellipsoid's matrix is q X (X >= I
        # keeps the plain LMIs' scale; q from _ellipsoid_scale)
        inv, strict = _input_magnitude_blocks(data, X, M, AX, XAt, mu2,
                                              bmat, balanced)
        neg.update(inv)
        out['strict'] = strict
    return out


def _controller_problem(data, gain_bound, hinf_bound, margin, drop):
    """The cvxpy problem in balanced coordinates and its variables."""
    nb, m, d = data['nb'], data['m'], data['d']
    Xb = cp.Variable((nb, nb), symmetric=True, name='X')
    Mb = cp.Variable((m, nb), name='M')
    mu = cp.Variable(nonneg=True, name='mu')
    h = cp.Variable(nonneg=True, name='h')
    kappa = cp.Variable(nonneg=True, name='kappa')
    mu2 = cp.Variable(nonneg=True, name='mu2')
    blk = _controller_blocks(data, Xb, Mb, mu, h, kappa, cp.bmat, drop,
                             balanced=True, mu2=mu2)
    cons = [b << -margin * np.diag(_congruence(data, key))
            for key, b in blk['neg'].items()]
    cons += [b >> 0 for b in blk['pos'].values()]
    cons += [b >> margin * np.diag(_congruence(data, key))
             for key, b in blk.get('strict', {}).items()]
    if 'gain_bound' not in drop:
        cons.append(kappa <= gain_bound)
    if hinf_bound is not None and 'hinf_bound' not in drop:
        cons.append(h <= hinf_bound)
    prob = cp.Problem(cp.Minimize(kappa + _H_WEIGHT * h), cons)
    X = cp.multiply(np.outer(d, d), Xb)
    M = cp.multiply(d[None, :], Mb)
    var = {'X': X, 'M': M, 'mu': mu, 'h': h, 'kappa': kappa}
    if _has_umax_lmis(data) and 'input_magnitude' not in drop:
        var['mu2'] = mu2
    return prob, var


def _has_umax_lmis(data):
    """Whether the design carries input-magnitude LMIs (not when the
    feedback share is zero: no offset and no residual).
    """
    return data.get('umax') is not None and not data['umax']['trivial']


def _congruence(data, key):
    """Diagonal congruence of an LMI between balanced and plain coordinates."""
    if key in data['congruence']:
        return data['congruence'][key]
    Di2 = data['balanced'][-1]
    if key == 'input_magnitude[invariance]':
        extra = (data['umax']['rbar'] > 0) * data['plain'][3].shape[1]
        return np.concatenate([Di2, np.ones(extra + data['nc'])])
    return np.concatenate([[1.0], Di2])      # input_magnitude[x0], [u_j]


def _controller_certify(data, v, margin):
    """Re-check every LMI in numpy at the gain ``L2 = M X^-1``."""
    X = (v['X'] + v['X'].T) / 2
    L2 = np.linalg.solve(X.T, v['M'].T).T
    blk = _controller_blocks(data, X, L2 @ X, float(v['mu']), float(v['h']),
                             float(v['kappa']), np.block,
                             mu2=float(v.get('mu2', 0.0)))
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
                          'S': S, 'Q': Q, 'attempts': attempts,
                          **_peak_extra(data, L2, X)})
    return L2, L3, N, info


def _peak_extra(data, L2, X):
    """The guaranteed peak input of a certified input-magnitude design."""
    um = data.get('umax')
    if um is None:
        return {}
    # V = e' (q X)^-1 e: e0 inside (V(e0) < 1), and {V <= 1} invariant
    # under the residual (any level when it is zero)
    Xe = um['q'] * X
    level = float(um['e0'] @ np.linalg.solve(Xe, um['e0']))
    if um['rbar'] > 0:
        level = max(level, 1.0)
    fb = np.sqrt(level * np.einsum('ij,jk,ik->i', L2, Xe, L2))
    return {'peak_u': um['ff'] + fb, 'umax': um['umax'],
            'feedforward_peak': um['ff'], 'residual_bound': um['rbar'],
            'x0_offset': um['e0'], 'ellipsoid_X': Xe,
            'ellipsoid_scale': um['q']}

