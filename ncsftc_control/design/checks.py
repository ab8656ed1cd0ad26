# checks.py - checks of designed gains: eigenvalues, sampled loops, extreme gains
r"""Checks of a set of loop gains, designed or given (numpy only).

* Structural tests the designs need: :func:`pbh_detectable`.
* The learning loop: :func:`fault_dc_gain` (its steady-state bias; the
  old name :func:`fault_estimate_dc_gain` is a deprecated alias),
  :func:`learning_loop_decay_rate`.
* Eigenvalues: :func:`observer_error_eigenvalues`,
  :func:`controller_eigenvalues`, and :func:`gains_diagnostics` for any
  printed or designed set.
* Extreme gains: :func:`sampled_loop_radii` (the discrete maps of the loop
  at the step `dt` it is simulated with) and :func:`extreme_gain_report`,
  which :func:`warn_extreme_gains` turns into an
  :class:`~ncsftc_control.errors.ExtremeGainWarning`.  Every design of the
  package calls it.
* Inputs the actuators must deliver: :func:`peak_input_bound` (the
  guaranteed peak :math:`|u_j|` from the initial state, on an invariant
  ellipsoid), with :func:`orbit_peak`, :func:`invariant_level` and
  :func:`lipschitz_structure` (the selectors of the nonlinearity, shared
  with the LMI designs).
"""

import warnings

import numpy as np
from scipy.linalg import expm, solve_continuous_lyapunov, solve_sylvester

from .._validation import as_matrix, as_scalar, as_vector
from ..errors import ExtremeGainWarning
from ..model import check_model
from .gains import _exosystem_modes, orbit_peak

__all__ = ['pbh_detectable', 'fault_dc_gain', 'fault_estimate_dc_gain',
           'learning_loop_decay_rate', 'observer_error_eigenvalues',
           'controller_eigenvalues', 'gains_diagnostics',
           'sampled_loop_radii', 'extreme_gain_report', 'warn_extreme_gains',
           'lipschitz_structure', 'peak_input_bound', 'invariant_level',
           'GAIN_NORM_BOUND']

#: Spectral norm above which a gain (:math:`\bar L`, :math:`\Gamma`,
#: :math:`L_2`, :math:`L_3`) is reported as extreme.  The designs of the
#: package give norms below 100 on the example plants; a norm of 1e4 means
#: error-dynamics rates of order 1e4 1/s for a plant of unit scale, which a
#: sampled loop at millisecond steps cannot follow and which amplify
#: measurement noise by as much.
GAIN_NORM_BOUND = 1e4


def pbh_detectable(A, C, alpha=0.0, tol=1e-9):
    r"""PBH test restricted to the modes slower than `alpha`.

    True if :math:`\mathrm{rank}[\lambda I - A; C] = n` for every
    eigenvalue :math:`\lambda` of `A` with :math:`\mathrm{Re}\,\lambda \ge
    -\alpha`: every mode that an error decaying at the rate `alpha` must
    move is observable (``alpha = 0``: detectability).  The dual pair
    ``(A.T, B.T)`` tests stabilisability.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.
    alpha : float, optional
        Decay rate (1/s), ``>= 0``.
    tol : float, optional
        Relative tolerance on the smallest singular value.

    Returns
    -------
    bool
        Whether every mode with real part ``>= -alpha`` is observable.
    """
    A = as_matrix(A, 'A')
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square; received shape {A.shape}")
    C = as_matrix(C, 'C', (None, n))
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    scale = max(1.0, np.linalg.norm(A, 2), np.linalg.norm(C, 2))
    for lam in np.linalg.eigvals(A):
        if lam.real < -alpha - tol * scale:
            continue
        sv = np.linalg.svd(np.vstack([lam * np.eye(n) - A, C]),
                           compute_uv=False)
        if sv[-1] < tol * scale:
            return False
    return True


def _eigs(mat):
    eig = np.linalg.eigvals(mat)
    return eig[np.lexsort((eig.imag, eig.real))]


def fault_dc_gain(model, L, K1, K2, tau1):
    r"""Steady-state fault-estimate gain :math:`Z_{ss}/f` of a learning law.

    For a constant fault the learning recursion
    :math:`Z_k = K_1 Z_{k-1} + K_2 \varepsilon_{k-1}` with the observer in
    steady state gives :math:`Z_{ss} = (I - K_1 + K_2 G)^{-1} K_2 G f`,
    where :math:`G = \bar C (\bar L \bar C - \bar A_{lin})^{-1} \bar E` is the
    DC gain from the fault-estimation error to the residual.  For
    :math:`K_1 = I` the gain is 1 (unbiased) whenever :math:`K_2 G` is
    invertible.  `tau1` does not enter the DC gain; it is validated.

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
        Learning period (s), validated only.

    Returns
    -------
    ndarray, shape (l, l)
        :math:`Z_{ss}/f`.

    Raises
    ------
    ValueError
        If :math:`\bar A_{lin} - \bar L \bar C` or the learning loop
        :math:`I - K_1 + K_2 G` is singular.

    """
    aug = check_model(model).augmented()
    l, p, nb = model.l, model.p, aug.nbar
    L = as_matrix(L, 'L', (nb, p))
    K1 = as_matrix(K1, 'K1', (l, l))
    K2 = as_matrix(K2, 'K2', (l, p))
    as_scalar(tau1, 'tau1', positive=True)
    F = L @ aug.C - aug.A_lin
    if _ill_conditioned(F):
        raise ValueError(
            "fault_dc_gain: Abar_lin - L Cbar is singular (an observer "
            "error mode at s = 0), so the steady state is not defined; "
            "received L with eigenvalues of Abar_lin - L Cbar "
            f"{np.linalg.eigvals(-F).round(6).tolist()}")
    G = aug.C @ np.linalg.solve(F, aug.E)
    loop = np.eye(l) - K1 + K2 @ G
    if _ill_conditioned(loop):
        raise ValueError(
            "fault_dc_gain: the learning loop I - K1 + K2 G is singular "
            "(G = Cbar (L Cbar - Abar_lin)^-1 Ebar): a constant fault has "
            "no unique steady-state estimate with these K1, K2; received "
            f"I - K1 + K2 G = {loop.tolist()}")
    return np.linalg.solve(loop, K2 @ G)


def _ill_conditioned(mat):
    return not np.linalg.cond(mat) < 1e12


def fault_estimate_dc_gain(model, L, K1, K2, tau1):
    """Deprecated name of :func:`fault_dc_gain` (warns :class:`DeprecationWarning`).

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
        Learning period (s), validated only.

    Returns
    -------
    ndarray, shape (l, l)
        :func:`fault_dc_gain` of the same arguments.
    """
    warnings.warn("fault_estimate_dc_gain is deprecated (one function, two names); use "
                  "ncsftc_control.design.checks.fault_dc_gain, which it calls",
                  DeprecationWarning, stacklevel=2)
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

    Returns
    -------
    float
        :math:`-\ln \rho / \tau_1` (1/s); ``inf`` when :math:`\rho = 0`.

    """
    aug = check_model(model).augmented()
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
    r"""Return the eigenvalues of the observer error dynamics.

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
    ndarray
        The eigenvalues (complex), sorted by real part.

    """
    aug = check_model(model).augmented()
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
    r"""Return the eigenvalues of :math:`\bar A - \bar B L_2` (or :math:`\bar A_{lin}`).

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
    ndarray
        The eigenvalues (complex), sorted by real part.

    """
    aug = check_model(model).augmented()
    L2 = as_matrix(L2, 'L2', (model.m, aug.nbar))
    A = aug.A_lin if linearized else aug.A
    return _eigs(A - aug.B @ L2)


def gains_diagnostics(model, L, K1, K2, L2, *, P=None, tau1=0.01):
    r"""Diagnose a set of gains: bias, eigenvalues, Lyapunov matrix.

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
    L2 : array_like, shape (m, n+m)
        State-feedback gain.
    P : array_like, shape (k, k), optional
        A Lyapunov matrix printed with the gains (checked for definiteness).
    tau1 : float, optional
        Learning period assumed for the sampled loop.

    Returns
    -------
    dict
        ``fault_dc_gain`` (:math:`Z_{ss}/f`), ``observer_eigs``
        (:math:`\bar A - \bar L \bar C`), ``observer_eigs_linearized``,
        ``controller_eigs`` (:math:`\bar A - \bar B L_2`),
        ``learning_decay_rate``, ``fast_pair_damping`` (damping ratio of
        the observer eigenvalue of largest modulus) and, with `P`,
        ``P_eigs`` and ``P_positive_definite``.
    """
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    obs = observer_error_eigenvalues(model, L)
    fast = obs[np.argmax(np.abs(obs))]
    out = {
        'fault_dc_gain': fault_dc_gain(model, L, K1, K2, tau1),
        'observer_eigs': obs,
        'observer_eigs_linearized': observer_error_eigenvalues(
            model, L, linearized=True),
        'controller_eigs': controller_eigenvalues(model, L2),
        'learning_decay_rate': learning_loop_decay_rate(model, L, K1, K2,
                                                        tau1),
        'fast_pair_damping': float(-fast.real / abs(fast)),
    }
    if P is not None:
        P = as_matrix(P, 'P')
        P_eigs = np.linalg.eigvalsh((P + P.T) / 2)
        out['P_eigs'] = P_eigs
        out['P_positive_definite'] = bool(P_eigs.min() > 0)
    return out


def _zoh(A, dt):
    """``(exp(A dt), int_0^dt exp(A s) ds)`` by one matrix exponential."""
    n = A.shape[0]
    big = np.zeros((2 * n, 2 * n))
    big[:n, :n] = A
    big[:n, n:] = np.eye(n)
    ex = expm(big * dt)
    return ex[:n, :n], ex[:n, n:]


def _rk4_amplification(eigs, dt):
    z = np.asarray(eigs) * dt
    return np.abs(1 + z + z ** 2 / 2 + z ** 3 / 6 + z ** 4 / 24)


def sampled_loop_radii(model, gains, dt=None):
    r"""Spectral radii of the sampled loop's discrete maps at the step `dt`.

    The sampled loop holds the residual and the actuator signal over each
    step `dt` and updates the learning law every :math:`\tau_1`.  On the
    linearisation :math:`\bar A_{lin}` (:math:`\Phi = e^{\bar A_{lin} dt}`,
    :math:`\Psi = \int_0^{dt} e^{\bar A_{lin} s} ds`):

    * ``observer``: the observer error and the learning state over one
      learning period, :math:`N = \tau_1/dt` steps of
      :math:`e_{k+1} = (\Phi - \Psi \bar L \bar C) e_k - \Psi \bar E Z`
      with :math:`Z` held, then :math:`Z \leftarrow K_1 Z + K_2 \bar C e`;
    * ``controller``: the state feedback with the input held,
      :math:`\Phi - \Psi \bar B L_2`;
    * ``closed_loop_rk4``: the largest RK4 amplification
      :math:`|R(\lambda\, dt)|` over the eigenvalues of the continuous
      closed loops :math:`\bar A_{lin} - \bar B L_2` and (the
      :math:`K_1 = I` law) :math:`A_a - [\bar L; \Gamma] C_a`, which the
      RK4 steps of the blocks must integrate stably (the open-loop plant
      may be unstable; its closed loops may not).

    A radius of 1 or more means the loop simulated at `dt` diverges (or
    does not decay) although the continuous design is stable.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        The loop gains.
    dt : float, optional
        Step of the sampled loop (s); default ``gains.tau1``, the largest
        step a sampled loop with this learning period can take.

    Returns
    -------
    dict
        ``{'observer', 'controller', 'closed_loop_rk4'}`` (floats) and ``dt``.
    """
    aug = check_model(model).augmented()
    tau1 = float(gains.tau1)
    dt = tau1 if dt is None else as_scalar(dt, 'dt', positive=True)
    N = int(round(tau1 / dt))
    if N < 1 or abs(N * dt - tau1) > 1e-9 * tau1:
        raise ValueError(f"dt must divide the learning period tau1 = "
                         f"{tau1:g} s; received dt={dt!r}")
    nb, l = aug.nbar, model.l
    A, C, E = aug.A_lin, aug.C, aug.E
    Phi, Psi = _zoh(A, dt)
    step = np.block([[Phi - Psi @ gains.L @ C, -Psi @ E],
                     [np.zeros((l, nb)), np.eye(l)]])
    period = np.linalg.matrix_power(step, N)
    period[nb:] = np.hstack([gains.K2 @ C, gains.K1])
    rho_obs = float(np.max(np.abs(np.linalg.eigvals(period))))
    rho_ctrl = float(np.max(np.abs(np.linalg.eigvals(
        Phi - Psi @ aug.B @ gains.L2))))
    eigs = [np.linalg.eigvals(A - aug.B @ gains.L2)]
    if np.allclose(gains.K1, np.eye(l)):
        Aa, Ca = aug.joint_matrices(linearized=True)
        eigs.append(np.linalg.eigvals(
            Aa - np.vstack([gains.L, gains.K2 / tau1]) @ Ca))
    rk4 = float(max(_rk4_amplification(e, dt).max() for e in eigs))
    return {'observer': rho_obs, 'controller': rho_ctrl, 'closed_loop_rk4': rk4,
            'dt': dt}


def extreme_gain_report(model, gains, dt=None, bound=GAIN_NORM_BOUND):
    """List the findings that make a set of gains extreme (empty when none).

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        The loop gains.
    dt : float, optional
        Step of the sampled loop; see :func:`sampled_loop_radii`.
    bound : float, optional
        Gain norm bound (default :data:`GAIN_NORM_BOUND`).

    Returns
    -------
    list of str
        One sentence per finding, each with its number.
    """
    bound = as_scalar(bound, 'bound', positive=True)
    found = []
    for name, val in (('L', gains.L), ('Gamma', gains.K2 / gains.tau1),
                      ('L2', gains.L2), ('L3', gains.L3)):
        norm = float(np.linalg.norm(val, 2))
        if norm > bound:
            found.append(f"|{name}| = {norm:.3g} exceeds the gain bound "
                         f"{bound:.3g}")
    radii = sampled_loop_radii(model, gains, dt)
    for key, what in (('observer', 'the sampled observer and learning loop'),
                      ('controller', 'the sampled state feedback'),
                      ('closed_loop_rk4', 'the RK4 step of the loop\'s blocks')):
        if not radii[key] < 1.0:
            found.append(f"{what} is unstable at dt = {radii['dt']:g} s "
                         f"(spectral radius {radii[key]:.4g} >= 1)")
    return found


def warn_extreme_gains(model, gains, dt=None, bound=GAIN_NORM_BOUND,
                       stacklevel=3):
    """Issue an :class:`~ncsftc_control.errors.ExtremeGainWarning` if needed.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        The loop gains.
    dt : float, optional
        Step of the sampled loop; see :func:`sampled_loop_radii`.
    bound : float, optional
        Gain norm bound (default :data:`GAIN_NORM_BOUND`).
    stacklevel : int, optional
        Passed to :func:`warnings.warn`.

    Returns
    -------
    list of str
        The findings of :func:`extreme_gain_report` (warned when not empty).
    """
    found = extreme_gain_report(model, gains, dt, bound)
    if found:
        warnings.warn(f"extreme gains ({gains.method}): " + "; ".join(found)
                      + "; the loop may diverge or amplify noise and model "
                      "error as much: choose other poles, a smaller dt or "
                      "the LMI design",
                      ExtremeGainWarning, stacklevel=stacklevel)
    return found



def lipschitz_structure(aug, n_samples=8, seed=0):
    r"""Input and output selectors ``(B_g, H)`` of the nonlinearity.

    The rows of :math:`\bar g` that can be nonzero and the states it depends
    on are read, independently, from the absolute Jacobian of
    :math:`\bar g` at the origin and at `n_samples` seeded random points;
    then :math:`\bar g(x) - \bar g(y) = B_g \phi` with
    :math:`|\phi| \le \gamma |H (x - y)|` (``gamma`` the model's Lipschitz
    constant: :math:`\phi` holds the nonzero rows of the difference, which
    depends on the selected states only).  :math:`B_g` has one column per
    nonzero row, :math:`H` one row per state `g` depends on; the two counts
    differ in general (``sin(theta)`` entering two rows gives two columns
    and one row).  Without a nonlinearity (:math:`\gamma = 0`) a single zero
    column and row are returned.

    Parameters
    ----------
    aug : AugmentedModel
        The augmented model (9).
    n_samples : int, optional
        Number of random points besides the origin.
    seed : int, optional
        Seed of the random points.

    Returns
    -------
    Bg : ndarray, shape (n+m, r)
        Columns of the identity at the rows of :math:`\bar g` that can be
        nonzero.
    H : ndarray, shape (c, n+m)
        Rows of the identity at the states :math:`\bar g` depends on.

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
    if rows.size == 0 or cols.size == 0:
        rows = np.arange(model.n)
        cols = np.arange(model.n)
    eye = np.eye(nb)
    return eye[:, rows], eye[cols, :]

# ---------------------------------------------------------------------------
# guaranteed peak input


#: Decay rates (fractions of the closed loop's slowest rate) and multiplier
#: scales tried by :func:`peak_input_bound` for each Lyapunov matrix.
_TAU_FRACTIONS = np.geomspace(0.02, 1.9, 10)
_NU_FACTORS = np.geomspace(1e-2, 1e2, 9)
#: Samples of the reference's orbit for the residual of the nonlinearity.
_ORBIT_SAMPLES = 1001


def _reference_state_map(aug, L2, N, S):
    """``Pi`` with ``(Abar_lin - Bbar L2) Pi - Pi S = -Bbar N`` (the
    regulator's state map, recovered from the gains).
    """
    if S.shape[0] == 0:
        return np.zeros((aug.nbar, 0))
    return solve_sylvester(aug.A_lin - aug.B @ L2, -S, -aug.B @ N)


def _residual_bound(aug, Pi, S, w0):
    r"""``max |gbar(t, Pi w) - J Pi w|`` over a sampled orbit of the reference."""
    model = aug.model
    if model.gamma == 0 or model._g is None or S.shape[0] == 0:
        return 0.0
    evals, evecs, coef = _exosystem_modes(S, w0)
    freqs = np.abs(evals.imag)
    slowest = freqs[freqs > 1e-9].min() if np.any(freqs > 1e-9) else 1.0
    times = np.linspace(0.0, 2 * np.pi / slowest, _ORBIT_SAMPLES)
    W = (evecs @ (np.exp(np.outer(evals, times)) * coef[:, None])).real
    X = Pi @ W
    J = aug.g_jacobian()
    res = [np.linalg.norm(aug.g(t, X[:, k]) - J @ X[:, k])
           for k, t in enumerate(times)]
    return float(max(res))


def _initial_offset(aug, x0, Pi, w0):
    """``e0 = xbar0 - Pi w0``; `x0` of the plant (n,) or augmented (n+m,)."""
    n, nb = aug.model.n, aug.nbar
    if x0 is None:
        xb = np.zeros(nb)
    else:
        x = as_vector(x0, 'x0')
        if x.size not in (n, nb):
            raise ValueError(f"x0 must have n = {n} (plant) or n+m = {nb} "
                             f"(plant and delay filter) entries; received "
                             f"{x.size}")
        xb = np.concatenate([x, np.zeros(nb - x.size)])
    return xb - Pi @ w0


def _reference_problem(model, gains, x0, w0):
    """Everything the peak bound needs from the gains and the reference."""
    aug = check_model(model).augmented()
    nb, m = aug.nbar, model.m
    L2 = as_matrix(gains.L2, 'gains.L2', (m, nb))
    S = np.asarray(gains.S, dtype=float)
    q = S.shape[0]
    w0 = gains.loop_w0 if w0 is None else as_vector(w0, 'w0', q)
    Pi = _reference_state_map(aug, L2, np.asarray(gains.feedforward), S)
    Gff = np.asarray(gains.feedforward) - L2 @ Pi
    return {'aug': aug, 'L2': L2, 'S': S, 'w0': w0, 'Pi': Pi,
            'feedforward_peak': orbit_peak(Gff, S, w0),
            'rbar': _residual_bound(aug, Pi, S, w0),
            'e0': _initial_offset(aug, x0, Pi, w0)}


def invariant_level(Acl, P, Bg, H, gamma, rbar, e0, tau, nu):
    r"""Level :math:`c` of an invariant ellipsoid :math:`e^T P e \le c` (or inf).

    For :math:`\dot e = A_{cl} e + B_g(\phi + \rho)`, :math:`|\phi| \le
    \gamma |H e|`, :math:`|\rho| \le \bar r`: with
    :math:`Q = A_{cl}^T P + P A_{cl} + \tau P + \nu\gamma^2 H^T H +
    P B_g B_g^T P/\nu \prec 0` the set is invariant for
    :math:`c \ge \bar r^2 \lambda_{max}(B_g^T P (-Q)^{-1} P B_g)/\tau`
    (S-procedure), and it holds :math:`e_0` for :math:`c \ge e_0^T P e_0`.

    Parameters
    ----------
    Acl : ndarray, shape (k, k)
        Closed-loop matrix.
    P : ndarray, shape (k, k)
        Positive definite Lyapunov matrix.
    Bg, H : ndarray
        Selectors of the nonlinearity (:func:`lipschitz_structure`).
    gamma, rbar : float
        Lipschitz constant and bound on the residual :math:`\rho`.
    e0 : ndarray, shape (k,)
        Initial offset.
    tau, nu : float
        S-procedure multipliers (``nu`` unused when ``gamma == 0``).

    Returns
    -------
    float
        The smallest certified level, ``inf`` when :math:`Q` is not
        negative definite.
    """
    Q = Acl.T @ P + P @ Acl + tau * P
    PB = P @ Bg
    if gamma > 0:
        Q = Q + nu * gamma ** 2 * H.T @ H + PB @ PB.T / nu
    Q = (Q + Q.T) / 2
    if not np.linalg.eigvalsh(Q).max() < 0:
        return float('inf')
    level = float(e0 @ P @ e0)
    if rbar > 0:
        inner = PB.T @ np.linalg.solve(-Q, PB)
        level = max(level, rbar ** 2 * float(
            np.linalg.eigvalsh((inner + inner.T) / 2).max()) / tau)
    return level


def _candidate_lyapunov(Acl, info):
    """Lyapunov matrices to try: the design's own certificate, then
    solutions of ``(Acl + b I)^T P + P (Acl + b I) = -I``.
    """
    k = Acl.shape[0]
    out = []
    ctrl = getattr(info, 'controller', None)
    P = getattr(ctrl, 'P', None)
    if P is not None and np.shape(P) == (k, k):
        out.append(np.asarray(P, dtype=float))
    rate = float(-np.linalg.eigvals(Acl).real.max())
    for frac in (0.0, 0.5):
        A = Acl + frac * rate * np.eye(k)
        P = solve_continuous_lyapunov(A.T, -np.eye(k))
        out.append((P + P.T) / 2)
    return [P for P in out if np.linalg.eigvalsh(P).min() > 0], rate


def peak_input_bound(model, gains, *, x0=None, w0=None):
    r"""Guaranteed peak :math:`|u_j|` of the loop from `x0`, per input.

    The fault-free loop with exact estimates (the package's scenarios start
    plant and observer at the same state, so the estimation errors stay
    zero until a fault, a disturbance or noise) is, relative to the
    reference's steady state :math:`\bar x = \Pi w`,
    :math:`\dot e = (\bar A - \bar B L_2) e + B_g(\phi + \rho)` with
    :math:`|\phi| \le \gamma|He|` (the Lipschitz term) and
    :math:`\rho = \bar g(\Pi w) - J \Pi w` the linearisation residual along
    the reference's orbit (:math:`|\rho| \le \bar r`, the maximum over 1001
    samples of the slowest period); :math:`u = -L_2 e + \Gamma_{ff} w`,
    :math:`\Gamma_{ff} = N - L_2 \Pi`.  On an invariant ellipsoid
    :math:`e^T P e \le c` through :math:`e_0 = \bar x_0 - \Pi w_0`
    (:func:`invariant_level`)

    .. math::

        |u_j| \le \sup_t |\Gamma_{ff,j} w(t)|
                  + \sqrt{c\, L_{2,j} P^{-1} L_{2,j}^T}.

    :math:`\Pi` solves :math:`(\bar A_{lin} - \bar B L_2)\Pi - \Pi S =
    -\bar B N` (the regulator's state map); the orbit term is
    :func:`orbit_peak`.  Lyapunov matrices tried: the design's certificate
    (``gains.info.controller.P`` of an LMI design) and the solutions of
    :math:`(A_{cl} + bI)^T P + P(A_{cl} + bI) = -I`, each over a grid of
    multipliers, for two splittings of :math:`\bar g`: all of it Lipschitz
    about :math:`\bar A` (constant :math:`\gamma`, as the LMI designs), or
    :math:`\bar g - J\bar x` about :math:`\bar A_{lin}` (constant
    :math:`\gamma + \|J\|`); the bound per input is the smallest certified
    one.  Not
    covered: the fault compensation :math:`-L_3 \hat f` (a constant fault
    adds :math:`|L_{3,j} f|` in steady state), disturbances, noise and
    estimation errors.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        The loop gains (any :math:`L_2` with :math:`\bar A - \bar B L_2`
        Hurwitz).
    x0 : array_like, shape (n,) or (n+m,), optional
        Initial plant state (the delay filter at 0), or plant and filter
        state; default zero, as the package's scenarios and
        :func:`~ncsftc_control.loop.simulate`.
    w0 : array_like, shape (q,), optional
        Initial exosystem state; default that of the loop's reference block
        (``gains.loop_w0``: ``gains.w0`` when set, else
        :func:`~ncsftc_control.design.gains.loop_exosystem_state`).

    Returns
    -------
    ndarray, shape (m,)
        The guaranteed peak :math:`|u_j|`; ``inf`` for every input when no
        tried Lyapunov matrix certifies the loop with its Lipschitz term
        (for pole placement on the robot, :math:`\gamma \|H(sI -
        A_{cl})^{-1} B_g\|_\infty = 2.2` about :math:`\bar A`, so no
        quadratic certificate exists).

    Raises
    ------
    ValueError
        If `x0` or `w0` has the wrong size, or the reference's orbit is
        unbounded.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> peak = peak_input_bound(robot, nc.design_pole_placement(robot))
    >>> peak.shape
    (1,)
    """
    ref = _reference_problem(model, gains, x0, w0)
    aug, L2 = ref['aug'], ref['L2']
    Bg, H = lipschitz_structure(aug)
    gamma = float(aug.model.gamma)
    J = aug.g_jacobian()
    best = np.full(aug.model.m, np.inf)
    # two splittings of gbar: all of it Lipschitz about Abar, or its
    # remainder gbar - J x (Lipschitz constant <= gamma + |J|) about Abar_lin
    splits = [(aug.A, gamma)]
    if np.any(J != 0):
        splits.append((aug.A_lin, gamma + float(np.linalg.norm(J, 2))))
    for A, gam in splits:
        Acl = A - aug.B @ L2
        if not np.all(np.linalg.eigvals(Acl).real < 0):
            continue
        cands, rate = _candidate_lyapunov(Acl, gains.info)
        for P in cands:
            best = np.minimum(best, _feedback_peak(Acl, P, Bg, H, gam, ref,
                                                   L2, rate))
    return ref['feedforward_peak'] + best


def _feedback_peak(Acl, P, Bg, H, gamma, ref, L2, rate):
    """``sqrt(c L2_j P^-1 L2_j^T)`` at the best level ``c`` on the grid."""
    gain2 = np.einsum('ij,jk,ik->i', L2, np.linalg.inv(P), L2)
    nu0 = (np.linalg.norm(P @ Bg, 2) / (gamma * np.linalg.norm(H, 2))
           if gamma > 0 else 1.0)
    levels = [invariant_level(Acl, P, Bg, H, gamma, ref['rbar'], ref['e0'],
                              frac * rate, fac * nu0)
              for frac in _TAU_FRACTIONS
              for fac in (_NU_FACTORS if gamma > 0 else (1.0,))]
    return np.sqrt(min(levels) * gain2)
