# baseline.py - design of the [24]-style baseline: adaptive observer and PI law
r"""Design of the baseline the paper compares against ([24]).

Reference [24] uses an adaptive fault-estimation observer and a PI-based
fault-tolerant controller.  Its exact algorithm is not given in the paper;
this module designs the fast adaptive fault estimator (FAFE) of Zhang, Jiang
and Cocquempot (2008),

.. math::

    \dot{\hat x} = \bar A \hat x + \bar g(t, \hat x) + \bar B u + \bar E \hat f
                   + \bar L e_y, \qquad
    \dot{\hat f} = \Gamma F (\dot e_y + \sigma e_y), \qquad
    e_y = Y - \bar C \hat x,

(:func:`~ncsftc_control.blocks.observers.create_adaptive_observer_iosystem`) and a
PI tracking law (:func:`~ncsftc_control.blocks.controllers.create_pi_ftc_iosystem`).

Why the textbook LMI is not used
--------------------------------
The FAFE design of [24]-type papers solves, for :math:`V = e^T P e +
e_f^T \Gamma^{-1} e_f`, an LMI in :math:`P` and :math:`Y = P \bar L` under
the equality :math:`\bar E^T P = F \bar C`.  That equality is the observer
matching condition: it needs the triple :math:`(\bar A, \bar E, \bar C)` to
be strictly minimum phase.  For the robot the fault enters where the motor
torque does and the link resonance gives invariant zeros at
:math:`\pm 4.416 j`, on the imaginary axis, so that LMI is infeasible (also
with a free :math:`\Gamma^{-1}` and no equality: a block-diagonal
:math:`V` does not exist).  The design here therefore

1. places the poles of :math:`\bar A_{lin} - \bar L \bar C`
   (``observer_poles``);
2. chooses the learning gain :math:`K_p = \Gamma F` and :math:`\sigma` that
   minimise the spectral abscissa of the linearized joint error dynamics

   .. math::

       \begin{bmatrix} \dot e \\ \dot e_f \end{bmatrix} =
       \begin{bmatrix} A_L & \bar E \\
       -K_p \bar C (A_L + \sigma I) & -K_p \bar C \bar E \end{bmatrix}
       \begin{bmatrix} e \\ e_f \end{bmatrix}, \qquad
       A_L = \bar A_{lin} - \bar L \bar C

   (a constant fault, :math:`e_f = f - \hat f`), by Nelder-Mead from a few
   starting points;
3. certifies the nonlinear joint error, with a full (not block-diagonal)
   Lyapunov matrix :math:`P_j` and the S-procedure for
   :math:`|\bar g(x) - \bar g(\hat x)| \le \gamma |H e|`, by the LMI

   .. math::

       \begin{bmatrix} P_j J_0 + J_0^T P_j + 2 \alpha P_j
       + \nu \gamma^2 H_j^T H_j & P_j B_\phi \\
       B_\phi^T P_j & -\nu I \end{bmatrix} \prec 0, \qquad P_j \succ I,

   with :math:`J_0` the joint matrix built on :math:`\bar A`,
   :math:`B_\phi = [B_g; -K_p \bar C B_g]` and :math:`H_j = [H, 0]`; the
   largest certified :math:`\alpha` is found by bisection.  :math:`B_g`
   and :math:`H` select the rows of :math:`\bar g` that can be nonzero and
   the states it depends on
   (:func:`~ncsftc_control.design.lmi_solve.lipschitz_structure`, as in the LMI
   designs); for the robot (one row, one state) the certificate holds at
   a small rate (about 0.05 1/s, against 0.81 1/s for the linearized
   error).  When it is infeasible the design reports
   ``info['lipschitz_certified'] = False``; the linearized error is always
   certified (the same LMI on :math:`\bar A_{lin}` without the
   S-procedure block).

Its LMI certificate is solved by :func:`ncsftc_control.design.lmi_solve.certify_decay_rate`
(with cvxpy); the certificate is re-checked in numpy.

:func:`design_pi_tracking` places the poles of the state feedback with
integral action on the tracked outputs and adds the regulator feedforward
and the input-matched fault compensation :math:`L_3 = B^+ E`.
"""

import time
import warnings
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .._validation import as_indices, as_matrix, as_poles, as_scalar, reject_kwargs
from ..errors import LMIInfeasibleError
from ..model import check_model
from .lmi_solve import certify_decay_rate, lipschitz_structure
from .placement import default_exosystem, default_poles, place_poles, regulator_feedforward

__all__ = ['AdaptiveObserverGains', 'PIGains', 'design_adaptive_observer',
           'adaptive_joint_matrix', 'certify_adaptive_observer',
           'design_pi_tracking']


@dataclass
class AdaptiveObserverGains:
    r"""Gains of the adaptive fault-estimation observer.

    Attributes
    ----------
    L : ndarray, shape (n+m, p)
        Observer gain :math:`\bar L`.
    Gamma : ndarray, shape (l, l)
        Learning rate :math:`\Gamma` (symmetric positive definite).
    F : ndarray, shape (l, p)
        Residual direction :math:`F`.
    sigma : float
        Weight :math:`\sigma > 0` of :math:`e_y` in the adaptive law.
    info : dict
        ``joint_eigenvalues``, ``spectral_abscissa``, ``alpha`` (decay
        rate certified for the linearized error), ``P`` (its joint Lyapunov
        matrix), ``lipschitz_certified``, ``alpha_lipschitz`` and
        ``P_lipschitz``, ``nu_lipschitz`` (the S-procedure certificate and
        its multiplier, None when infeasible), ``status``, ``solve_time``.
    """

    L: np.ndarray
    Gamma: np.ndarray
    F: np.ndarray
    sigma: float
    info: dict = field(default_factory=dict, repr=False)

    @property
    def Kp(self):
        r"""Learning gain :math:`K_p = \Gamma F`."""
        return self.Gamma @ self.F


@dataclass
class PIGains:
    r"""Gains of the PI tracking FTC law.

    Attributes
    ----------
    Kp : ndarray, shape (m, n+m)
        Proportional (state-feedback) gain on :math:`\hat x`.
    Ki : ndarray, shape (m, r)
        Integral gain on :math:`q = \int (Y_r - Y_{d,r})`.
    L3 : ndarray, shape (m, l)
        Fault compensation gain.
    feedforward : ndarray, shape (m, q)
        Reference feedforward on the exosystem state.
    tracked : tuple of int
        Outputs whose error is integrated.
    poles : ndarray
        Closed-loop poles placed.
    """

    Kp: np.ndarray
    Ki: np.ndarray
    L3: np.ndarray
    feedforward: np.ndarray
    tracked: tuple
    poles: np.ndarray


def adaptive_joint_matrix(model, L, Kp, sigma, *, linearized=True):
    r"""Joint error matrix of the adaptive observer for a constant fault.

    Parameters
    ----------
    model : NCSModel
        The plant.
    L : array_like, shape (n+m, p)
        Observer gain :math:`\bar L`, shape (n+m, p).
    Kp : array_like, shape (l, p)
        :math:`\Gamma F`.
    sigma : float
        Weight of the output error.
    linearized : bool, optional
        Build on :math:`\bar A_{lin}` (default) or :math:`\bar A`.

    Returns
    -------
    ndarray, shape (n+m+l, n+m+l)
        The matrix of :math:`[\dot e; \dot e_f]` (module docstring).
    """
    aug = check_model(model).augmented()
    nb, p, l = aug.nbar, model.p, model.l
    L = as_matrix(L, 'L', (nb, p))
    Kp = as_matrix(Kp, 'Kp', (l, p))
    sigma = as_scalar(sigma, 'sigma', positive=True)
    A = aug.A_lin if linearized else aug.A
    AL = A - L @ aug.C
    return np.block([[AL, aug.E],
                     [-Kp @ aug.C @ (AL + sigma * np.eye(nb)),
                      -Kp @ aug.C @ aug.E]])


def _as_poles(poles, name, size):
    arr = np.atleast_1d(as_poles(poles, name, None, stable=False))
    if arr.shape != (size,):
        raise ValueError(f"{name} must have {size} entries; received shape "
                         f"{arr.shape}")
    if not np.all(arr.real < 0):
        raise ValueError(f"{name} must lie in the open left half-plane; "
                         f"received {arr}")
    return arr


def certify_adaptive_observer(model, L, Kp, sigma, alpha, *, lipschitz=True,
                              solver=None, solver_options=None):
    r"""Certify decay rate `alpha` of the joint error by an LMI (step 3).

    Parameters
    ----------
    model : NCSModel
        The plant.
    L : array_like, shape (n+m, p)
        Observer gain :math:`\bar L`, shape (n+m, p).
    Kp : array_like, shape (l, p)
        Fault-learning gain.
    sigma : float
        Weight of the output error.
    alpha : float
        Decay rate to certify (>= 0).
    lipschitz : bool, optional
        True (default): the nonlinear error on :math:`\bar A` with the
        S-procedure block; False: the linearized error on
        :math:`\bar A_{lin}` (plain Lyapunov LMI).  A model without `g`
        always uses the plain LMI.
    solver : str, optional
        Cvxpy solver (default Clarabel).
    solver_options : dict, optional
        Passed to ``Problem.solve``.

    Returns
    -------
    dict or None
        ``{'P', 'nu', 'max_eig', 'status'}`` if the certificate re-checks in
        numpy (largest eigenvalue of the LMI below ``-1e-7``, ``P`` positive
        definite), else None (see :func:`ncsftc_control.design.lmi_solve.certify_decay_rate`).
    """
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    aug = check_model(model).augmented()
    l = model.l
    Kp = as_matrix(Kp, 'Kp', (l, model.p))
    use_g = bool(lipschitz) and model._g is not None and model.gamma > 0
    J0 = adaptive_joint_matrix(model, L, Kp, sigma, linearized=not use_g)
    if not use_g:
        return certify_decay_rate(J0, alpha, solver=solver,
                                  solver_options=solver_options)
    Bg, H = lipschitz_structure(aug)
    Hj = np.hstack([H, np.zeros((H.shape[0], l))])
    Bphi = np.vstack([Bg, -Kp @ aug.C @ Bg])
    return certify_decay_rate(J0, alpha, Bphi=Bphi, H=Hj, gamma=model.gamma,
                              solver=solver, solver_options=solver_options)


def _bisect_alpha(model, L, Kp, s, hi, lipschitz, solver, solver_options):
    cert = certify_adaptive_observer(model, L, Kp, s, 0.0, lipschitz=lipschitz,
                                     solver=solver,
                                     solver_options=solver_options)
    if cert is None:
        return None, None
    lo = 0.0
    for _ in range(10):
        mid = 0.5 * (lo + hi)
        c = certify_adaptive_observer(model, L, Kp, s, mid,
                                      lipschitz=lipschitz, solver=solver,
                                      solver_options=solver_options)
        if c is None:
            hi = mid
        else:
            lo, cert = mid, c
    return lo, cert


def design_adaptive_observer(model, *, observer_poles=None, L=None,
                             sigma=None, gamma_scale=None, solver=None,
                             solver_options=None, **kwargs):
    r"""Design the adaptive fault-estimation observer (module docstring).

    Parameters
    ----------
    model : NCSModel
        The plant.
    observer_poles : array_like, shape (n+m,), optional
        Poles of :math:`\bar A_{lin} - \bar L \bar C`; default
        ``default_poles(n+m, 3, 5, nreal=p)``.  Ignored if `L` is given.
    L : array_like, shape (n+m, p), optional
        Observer gain to use instead of pole placement.
    sigma : float, optional
        Fix :math:`\sigma` (> 0); by default it is optimised with
        :math:`K_p`.
    gamma_scale : float, optional
        :math:`\Gamma = \gamma_s I`; default :math:`\|K_p\|_2`, so that
        :math:`F` has unit norm.
    solver : str, optional
        Cvxpy solver of the certificate (default Clarabel).
    solver_options : dict, optional
        Passed to ``Problem.solve``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    AdaptiveObserverGains
        The observer gains and their certificate.

    Raises
    ------
    ValueError
        If the optimised joint error matrix is not Hurwitz.
    LMIInfeasibleError
        If the linearized certificate cannot be solved.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.design.baseline import design_adaptive_observer
    >>> g = design_adaptive_observer(nc.single_link_robot())
    >>> g.info['alpha'] > 0
    True
    """
    reject_kwargs(kwargs)
    aug = check_model(model).augmented()
    nb, p, l = aug.nbar, model.p, model.l
    t0 = time.perf_counter()
    if L is None:
        if observer_poles is None:
            observer_poles = default_poles(nb, 3.0, 5.0, nreal=p)
        observer_poles = _as_poles(observer_poles, 'observer_poles', nb)
        L = place_poles(aug.A_lin.T, aug.C.T, observer_poles, 'observer_poles').T
    else:
        L = as_matrix(L, 'L', (nb, p))
    if sigma is not None:
        sigma = as_scalar(sigma, 'sigma', positive=True)

    def unpack(v):
        Kp = v[:l * p].reshape(l, p)
        s = sigma if sigma is not None else float(np.exp(v[-1]))
        return Kp, s

    def objective(v):
        Kp, s = unpack(v)
        J = adaptive_joint_matrix(model, L, Kp, s)
        return float(np.linalg.eigvals(J).real.max())

    # Starting points: the fault's output direction (C E)^T, scaled.
    CE = aug.C @ aug.E
    base = np.linalg.pinv(CE).ravel()
    best = None
    for scale in (1.0, 10.0, 30.0):
        for log_s in (0.0, 1.0, 2.0):
            v0 = np.concatenate([scale * base,
                                 [] if sigma is not None else [log_s]])
            res = minimize(objective, v0, method='Nelder-Mead',
                           options={'xatol': 1e-7, 'fatol': 1e-9,
                                    'maxiter': 3000})
            if best is None or res.fun < best.fun:
                best = res
    Kp, s = unpack(best.x)
    abscissa = float(best.fun)
    if not abscissa < 0:
        raise ValueError(
            "the adaptive observer's joint error cannot be made Hurwitz with "
            f"this L (best spectral abscissa {abscissa:.3g}); received "
            f"observer_poles={observer_poles}")
    # Certified decay rates: linearized (must exist) and Lipschitz (may not).
    alpha_lin, cert = _bisect_alpha(model, L, Kp, s, -abscissa, False,
                                    solver, solver_options)
    if cert is None:
        raise LMIInfeasibleError(
            "design_adaptive_observer: the Lyapunov LMI of the linearized "
            "joint error could not be solved or certified; check the solver")
    alpha_g, cert_g = _bisect_alpha(model, L, Kp, s, -abscissa, True,
                                    solver, solver_options)
    gs = float(np.linalg.norm(Kp, 2)) if gamma_scale is None else \
        as_scalar(gamma_scale, 'gamma_scale', positive=True)
    Gamma = gs * np.eye(l)
    F = Kp / gs
    info = {'joint_eigenvalues': np.sort_complex(np.linalg.eigvals(
                adaptive_joint_matrix(model, L, Kp, s))),
            'spectral_abscissa': abscissa, 'alpha': alpha_lin,
            'P': cert['P'], 'status': cert['status'],
            'lipschitz_certified': cert_g is not None,
            'alpha_lipschitz': alpha_g,
            'P_lipschitz': None if cert_g is None else cert_g['P'],
            'nu_lipschitz': None if cert_g is None else cert_g['nu'],
            'solve_time': time.perf_counter() - t0}
    return AdaptiveObserverGains(L=L, Gamma=Gamma, F=F, sigma=s, info=info)


def design_pi_tracking(model, *, poles=None, tracked=(0,), S=None, Q=None,
                       L3=None, **kwargs):
    r"""Design the PI tracking FTC law by pole placement.

    The integral state :math:`\dot q = \bar C_r \bar x - Y_{d,r}` (rows
    `tracked`) is appended and the poles of

    .. math::

        \begin{bmatrix} \bar A_{lin} & 0 \\ \bar C_r & 0 \end{bmatrix}
        - \begin{bmatrix} \bar B \\ 0 \end{bmatrix} [K_p, K_i]

    are placed.  The feedforward :math:`N` solves the regulator equations
    for :math:`K_p` (exact tracking with :math:`q` constant) and the fault
    compensation is the input-matched :math:`L_3 = B^+ E` (exact for the
    robot, where :math:`E = 0.5787 B`).

    Parameters
    ----------
    model : NCSModel
        The plant.
    poles : array_like, shape (n+m+r,), optional
        Default ``default_poles(n+m+r, 2, 5, nreal=m)``.
    tracked : sequence of int, optional
        Outputs with integral action (default ``(0,)``: integrating the
        error of both robot outputs makes the pair uncontrollable, since
        the second is the derivative of the first).
    S, Q : array_like, optional
        Reference exosystem (default the paper's sine).
    L3 : array_like, shape (m, l), optional
        Fault compensation gain; default :math:`B^+ E`.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    PIGains
        The PI law's gains.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.design.baseline import design_pi_tracking
    >>> pi = design_pi_tracking(nc.single_link_robot())
    >>> pi.Kp.shape, pi.Ki.shape
    ((1, 5), (1, 1))
    """
    reject_kwargs(kwargs)
    aug = check_model(model).augmented()
    nb, m, p, l = aug.nbar, model.m, model.p, model.l
    tracked = tuple(as_indices(tracked, 'tracked', p))
    r = len(tracked)
    Ai = np.block([[aug.A_lin, np.zeros((nb, r))],
                   [aug.C[list(tracked)], np.zeros((r, r))]])
    Bi = np.vstack([aug.B, np.zeros((r, m))])
    if poles is None:
        poles = default_poles(nb + r, 2.0, 5.0, nreal=m)
    poles = _as_poles(poles, 'poles', nb + r)
    with warnings.catch_warnings():
        # place()'s "convergence" refers to its robustness iteration, not to
        # where the poles land; that is checked just below
        warnings.simplefilter('ignore', UserWarning)
        K = place_poles(Ai, Bi, poles, 'poles')
    got = np.sort_complex(np.linalg.eigvals(Ai - Bi @ K))
    if not np.allclose(got, np.sort_complex(poles), atol=1e-6 * max(
            1.0, np.abs(poles).max())):
        raise ValueError(f"poles could not be placed accurately; requested "
                         f"{np.sort_complex(poles)}, got {got}")
    Kp, Ki = K[:, :nb], K[:, nb:]
    S, Q = default_exosystem(model, S, Q)
    N, _ = regulator_feedforward(model, Kp, S, Q)
    if L3 is None:
        L3 = np.linalg.pinv(model.B) @ model.E
    else:
        L3 = as_matrix(L3, 'L3', (m, l))
    return PIGains(Kp=Kp, Ki=Ki, L3=L3, feedforward=N, tracked=tracked,
                   poles=poles)
