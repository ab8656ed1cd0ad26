# diagnosis.py - residuals, fault signatures, residual evaluation and decision
r"""Fault diagnosis that decides: residuals, signatures, evaluation, decision.

The learning observer already gives two residuals of the loop: the output
residual :math:`\varepsilon = Y - \bar C \hat x`
(:func:`create_residual_iosystem` makes it a signal, ``eps[i]``) and the
fault estimate :math:`\hat f = Z` (``fhat[j]``, one channel per fault), the
natural residual of fault :math:`j`.  This module turns them into decisions:

* :func:`fault_signature`: the structure matrices and the DC and peak
  (:math:`H_\infty`) gains from each fault and from each disturbance/noise
  input to each residual of the linearised loop, the fault-to-noise gap, and
  weak and strong isolability.
* Evaluation: :class:`FilterEvaluator`, the filter
  :math:`\theta = \alpha |r| + \beta r_e` with
  :math:`r_e^+ = \gamma r_e + |r|` (sampled) or
  :math:`\dot r_e = -\gamma r_e + |r|` (continuous), and
  :class:`RMSEvaluator`, a windowed RMS.  :func:`create_evaluator_iosystem`
  makes either a python-control block; :func:`evaluate` applies the same
  step function to arrays of many runs.
* Decision: :class:`Decision` (threshold, hold time, latching, fault
  signature for isolation); :func:`create_decision_iosystem` makes it a
  block with outputs ``alarm[j]`` and ``isolated`` (0: no alarm,
  ``j + 1``: fault ``j``, -1: an alarm pattern no single fault explains);
  :func:`decide` applies the same step function to arrays.
* Thresholds: fixed, or :func:`analytic_threshold` from bounds on the
  disturbance and noise (the peak-to-peak gain of the disturbance/noise to
  residual map times the bound, times the evaluator's gain).  Empirical
  thresholds for a target false-alarm rate are in
  :mod:`~ncsftc_control.diagnosis.study`.

Blocks connect by name: residual ``fhat[j]`` -> evaluator ``theta[j]`` ->
decision ``alarm[j]``, so ``control.interconnect`` of the standard loop's
blocks with an evaluator and a decision block needs no connection list.
"""

from dataclasses import dataclass, field

import numpy as np
from control import interconnect, linearize, nlsys, ss

from .._validation import as_scalar, as_vector, check_dt, reject_kwargs, signal_labels
from ..blocks.delay import create_delay_iosystem
from ..design.placement import LoopGains
from ..loop.closedloop import loop_blocks
from ..model import check_model

__all__ = ['create_residual_iosystem', 'FaultSignature', 'fault_signature',
           'FilterEvaluator', 'RMSEvaluator', 'create_evaluator_iosystem',
           'evaluate', 'Decision', 'create_decision_iosystem', 'decide',
           'isolate', 'held_statistic', 'peak_to_peak_gain', 'hinf_norm',
           'analytic_threshold', 'create_accommodating_ftc_iosystem']


# ---------------------------------------------------------------- residuals
def create_residual_iosystem(model, *, inputs=None, outputs=None,
                             name='residual', dt=None, **kwargs):
    r"""The observer's output residual :math:`\varepsilon = Y_m - \bar C \hat x` as a block.

    Parameters
    ----------
    model : NCSModel
        The plant (``Cbar`` of its augmented model is used).
    inputs : str or list of str, optional
        Default ``ym[i]`` (p) then ``xhat[i]`` (n+m), the loop's names.
    outputs : str or list of str, optional
        Default ``'eps[{i}]'``.
    name : str, optional
        System name (default ``'residual'``).
    dt : None, 0 or float, optional
        Static block; ``None`` (default) fits either timebase.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.NonlinearIOSystem
        The static residual block.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> res = nc.create_residual_iosystem(nc.single_link_robot())
    >>> res.output_labels
    ['eps[0]', 'eps[1]']
    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt)
    aug = model.augmented()
    p, nb = model.p, aug.nbar
    Cb = aug.C.copy()
    inputs = signal_labels(inputs, 'inputs',
                           [f'ym[{i}]' for i in range(p)]
                           + [f'xhat[{i}]' for i in range(nb)])
    outputs = signal_labels(outputs, 'outputs', [f'eps[{i}]' for i in range(p)])

    def outfcn(t, x, u, params):
        return u[:p] - Cb @ u[p:]

    return nlsys(None, outfcn, inputs=inputs, outputs=outputs, name=name,
                 dt=dt)


# --------------------------------------------------------- fault signature
@dataclass
class FaultSignature:
    r"""Fault signature of the linearised loop (see :func:`fault_signature`).

    Attributes
    ----------
    residuals : list of str
        Residual labels (rows).
    faults : list of str
        Fault labels ``f[j]`` (columns of the fault matrices).
    exogenous : list of str
        Disturbance and noise labels ``d[i]``, ``v[i]``.
    dc_gain, peak_gain : ndarray, shape (nr, l)
        DC gain and :math:`H_\infty` norm of each fault-to-residual entry.
    dc_gain_w, peak_gain_w : ndarray, shape (nr, nw)
        The same for each disturbance/noise input.
    structure : ndarray of bool, shape (nr, l)
        Residual :math:`i` responds to fault :math:`j` (at some frequency:
        ``peak_gain > tol``), the structure matrix of Varga's ``fditspec``.
    structure_dc : ndarray of bool, shape (nr, l)
        Residual :math:`i` responds to a constant fault :math:`j`
        (``|dc_gain| > tol``), as ``fdisspec`` at frequency 0.
    detectable, weakly_isolable, strongly_isolable : ndarray of bool, shape (l,)
        From `structure`: column :math:`j` nonzero; column :math:`j`
        nonzero and different from every other column (a single fault is
        identified by its alarm pattern); some residual responds to fault
        :math:`j` only (fault :math:`j` is identified even while other
        faults are present).
    weakly_isolable_dc, strongly_isolable_dc : ndarray of bool, shape (l,)
        The same from `structure_dc` (constant faults).
    gap, gap_dc : ndarray, shape (l,)
        Fault-to-noise gap of each fault,
        :math:`\|R_{f_j}\|_\infty / \|R_w\|_\infty` (peak gains) and
        :math:`\|R_{f_j}(0)\| / \|R_w(0)\|` (DC), where :math:`R_{f_j}`
        is column :math:`j` of the fault-to-residual map and :math:`R_w`
        the whole disturbance/noise-to-residual map.  ``min(gap)`` is
        Varga's gap with the :math:`H_{\infty-}` index
        :math:`\min_j \|R_{f_j}\|_\infty`.
    system : control.StateSpace
        The linearised loop, inputs ``f``, ``d``, ``v``, outputs the
        residuals.
    tol : float
        Threshold of the structure matrices.
    """

    residuals: list
    faults: list
    exogenous: list
    dc_gain: np.ndarray
    peak_gain: np.ndarray
    dc_gain_w: np.ndarray
    peak_gain_w: np.ndarray
    structure: np.ndarray
    structure_dc: np.ndarray
    detectable: np.ndarray
    weakly_isolable: np.ndarray
    strongly_isolable: np.ndarray
    weakly_isolable_dc: np.ndarray
    strongly_isolable_dc: np.ndarray
    gap: np.ndarray
    gap_dc: np.ndarray
    system: object = field(repr=False, default=None)
    tol: float = 1e-6

    def as_dict(self):
        """JSON-friendly dict of the signature (without the system).

        Returns
        -------
        dict
            Every attribute but ``system``, arrays as nested lists.
        """
        out = {}
        for key, val in self.__dict__.items():
            if key == 'system':
                continue
            out[key] = val.tolist() if isinstance(val, np.ndarray) else val
        return out


def _krylov_basis(A, B, tol):
    """Orthonormal basis of the controllable subspace of (A, B) (block Arnoldi)."""
    n = A.shape[0]
    scale = max(1.0, np.linalg.norm(A, 2), np.linalg.norm(B, 2))
    basis = np.zeros((n, 0))
    block = B
    for _ in range(n):
        cand = block - basis @ (basis.T @ block)
        cand = cand - basis @ (basis.T @ cand)   # re-orthogonalise
        if cand.size == 0:
            break
        U, s, _ = np.linalg.svd(cand, full_matrices=False)
        keep = s > tol * scale
        if not keep.any():
            break
        new = U[:, keep]
        basis = np.hstack([basis, new])
        if basis.shape[1] >= n:
            break
        block = A @ new
    return basis


def _minimal(A, B, C, tol=1e-9):
    """Controllable and observable part of (A, B, C), by orthogonal projection."""
    V = _krylov_basis(A, B, tol)
    A1, B1, C1 = V.T @ A @ V, V.T @ B, C @ V
    W = _krylov_basis(A1.T, C1.T, tol)
    return W.T @ A1 @ W, W.T @ B1, C1 @ W


def _gains(A, B, C, D, dt, tol=1e-9):
    """DC gain and H-infinity norm of the map (A, B, C, D) (minimal part)."""
    Am, Bm, Cm = _minimal(A, B, C, tol)
    if Am.shape[0] == 0:
        return D.copy(), float(np.linalg.norm(D, 2))
    disc = bool(dt)
    M = (np.eye(Am.shape[0]) - Am) if disc else -Am
    eig = np.linalg.eigvals(Am)
    unstable = np.any(np.abs(eig) >= 1 - 1e-12) if disc else \
        np.any(eig.real >= -1e-12)
    if np.linalg.matrix_rank(M) < M.shape[0]:
        dc = np.full(D.shape, np.inf)
    else:
        dc = Cm @ np.linalg.solve(M, Bm) + D
    if unstable:
        return dc, float('inf')
    return dc, hinf_norm(Am, Bm, Cm, D, dt)


def hinf_norm(A, B, C, D, dt=0, tol=1e-10):
    r"""H-infinity norm of a stable system by Hamiltonian bisection.

    Continuous time: :math:`\gamma > \|G\|_\infty` iff the Hamiltonian
    :math:`[[A + B R^{-1} D^T C, B R^{-1} B^T], [-C^T (I + D R^{-1} D^T) C,
    -(A + B R^{-1} D^T C)^T]]`, :math:`R = \gamma^2 I - D^T D`, has no
    imaginary eigenvalue (Boyd, Balakrishnan and Kabamba, 1989).  Sampled
    systems are first mapped by the inverse bilinear transform.  This is the
    algorithm of :func:`control.system_norm` without Slycot, for any
    numbers of inputs and outputs (control 0.10.2 handles square `D` only).

    Parameters
    ----------
    A, B, C, D : array_like
        A stable state-space realisation.
    dt : float, optional
        0 (continuous) or the sample time.
    tol : float, optional
        Relative tolerance of the bisection.

    Returns
    -------
    float
        The :math:`H_\infty` norm.
    """
    A, B, C, D = (np.atleast_2d(np.asarray(M, dtype=float)) for M in (A, B, C, D))
    if dt:
        n = A.shape[0]
        Ainv = np.linalg.inv(A + np.eye(n))
        A, B, C, D = (2 * (A - np.eye(n)) @ Ainv, 2 * Ainv @ B, 2 * C @ Ainv,
                      D - C @ Ainv @ B)
    m, p = B.shape[1], C.shape[0]
    Im, Ip = np.eye(m), np.eye(p)

    def crosses(gam):
        Rinv = np.linalg.inv(gam ** 2 * Im - D.T @ D)
        F = A + B @ Rinv @ D.T @ C
        H = np.block([[F, B @ Rinv @ B.T],
                      [-C.T @ (Ip + D @ Rinv @ D.T) @ C, -F.T]])
        ev = np.linalg.eigvals(H)
        return np.any(np.abs(ev.real) <= 1e-9 * max(1.0, np.abs(ev).max()))

    # lower bound: the gain at 0 and at the poles' frequencies
    w = np.concatenate([[0.0], np.abs(np.linalg.eigvals(A).imag)])
    lo = max(float(np.linalg.norm(C @ np.linalg.solve(1j * wk * np.eye(A.shape[0])
                                                       - A, B) + D, 2))
             for wk in w)
    lo = max(lo, float(np.linalg.norm(D, 2)))
    if lo == 0:
        return 0.0
    hi = 2 * lo
    while crosses(hi):
        hi *= 2
    lo = lo * (1 - 1e-12)
    while (hi - lo) > tol * hi:
        mid = 0.5 * (hi + lo)
        if crosses(mid):
            lo = mid
        else:
            hi = mid
    return 0.5 * (hi + lo)


def _signature_loop(model, gains, residuals, dt):
    """The loop with inputs f, d, v and the residuals as outputs."""
    std = loop_blocks(model, gains, dt=dt, disturbance=True, noise=True)
    blocks = [std['plant'], create_delay_iosystem(model, dt=dt),
              std['observer'], std['controller']]
    if residuals in ('eps', 'both'):
        blocks.append(create_residual_iosystem(model))
    outs = []
    if residuals in ('fhat', 'both'):
        outs += [f'fhat[{j}]' for j in range(model.l)]
    if residuals in ('eps', 'both'):
        outs += [f'eps[{i}]' for i in range(model.p)]
    faults = [f'f[{j}]' for j in range(model.l)]
    exo = ([f'd[{i}]' for i in range(model.n)]
           + [f'v[{i}]' for i in range(model.p)])
    sys = interconnect(blocks, inplist=faults + exo, inputs=faults + exo,
                       outlist=outs, outputs=outs, check_unused=False,
                       name='signature')
    return sys, outs, faults, exo


def _isolability(S):
    S = np.asarray(S, dtype=bool)
    l = S.shape[1]
    det = S.any(axis=0)
    weak = np.array([det[j] and all(not np.array_equal(S[:, j], S[:, k])
                                    for k in range(l) if k != j)
                     for j in range(l)], dtype=bool)
    strong = np.array([any(S[i, j] and S[i].sum() == 1
                           for i in range(S.shape[0])) for j in range(l)],
                      dtype=bool)
    return det, weak, strong


def fault_signature(model, gains, *, residuals='fhat', dt=0, tol=1e-6,
                    **kwargs):
    r"""Fault signature of the linearised loop: structure, gains, gap, isolability.

    The standard loop (plant, mean-value delay filter, learning observer,
    FTC law; the blocks of :func:`~ncsftc_control.loop.closedloop.loop_blocks`)
    is assembled with :func:`control.interconnect` with inputs ``f[j]``,
    ``d[i]``, ``v[i]`` and the residuals as outputs, and linearised at the
    origin with :func:`control.linearize` (the reference is zero: in the
    linearised loop it does not reach the residuals).  Each entry's DC gain
    and :math:`H_\infty` norm are computed on its controllable and
    observable part (so a mode the inputs cannot reach, such as an
    estimate that never learns, does not make a gain infinite); the norm is
    :func:`control.system_norm`.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        Loop gains (continuous time needs the :math:`K_1 = I` law).
    residuals : {'fhat', 'eps', 'both'}, optional
        The fault estimates ``fhat[j]`` (default), the output residual
        ``eps[i]``, or both (``fhat`` first).
    dt : float, optional
        0 (default): the continuous loop; ``dt > 0``: the sampled loop.
    tol : float, optional
        Gains at or below `tol` count as zero in the structure matrices.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    FaultSignature
        Structure, DC and :math:`H_\infty` gains, fault-to-noise gap and
        isolability of the residuals.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> sig = nc.fault_signature(robot, nc.design_pole_placement(robot))
    >>> bool(sig.detectable[0]), round(float(sig.dc_gain[0, 0]), 6)
    (True, 1.0)
    """
    reject_kwargs(kwargs)
    check_model(model)
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    if residuals not in ('fhat', 'eps', 'both'):
        raise ValueError("residuals must be 'fhat', 'eps' or 'both'; "
                         f"received {residuals!r}")
    dt = check_dt(dt)
    tol = as_scalar(tol, 'tol', positive=True)
    sys, outs, faults, exo = _signature_loop(model, gains, residuals, dt)
    lin = linearize(sys, np.zeros(sys.nstates), np.zeros(sys.ninputs))
    A, B, C, D = (np.asarray(lin.A), np.asarray(lin.B), np.asarray(lin.C),
                  np.asarray(lin.D))
    l, nr, nw = len(faults), len(outs), len(exo)
    dc = np.zeros((nr, l + nw))
    peak = np.zeros((nr, l + nw))
    for i in range(nr):
        for k in range(l + nw):
            g0, gi = _gains(A, B[:, [k]], C[[i]], D[[i]][:, [k]], dt)
            dc[i, k], peak[i, k] = g0[0, 0], gi
    col_norm = np.zeros(l)
    col_dc = np.zeros(l)
    for j in range(l):
        g0, gi = _gains(A, B[:, [j]], C, D[:, [j]], dt)
        col_norm[j], col_dc[j] = gi, float(np.linalg.norm(g0, 2))
    g0w, giw = _gains(A, B[:, l:], C, D[:, l:], dt)
    w_dc = float(np.linalg.norm(g0w, 2))
    with np.errstate(divide='ignore', invalid='ignore'):
        gap = np.where(giw > 0, col_norm / giw, np.inf)
        gap_dc = np.where(w_dc > 0, col_dc / w_dc, np.inf)
    S = peak[:, :l] > tol
    Sdc = np.abs(dc[:, :l]) > tol
    det, weak, strong = _isolability(S)
    _, weak_dc, strong_dc = _isolability(Sdc)
    return FaultSignature(
        residuals=outs, faults=faults, exogenous=exo,
        dc_gain=dc[:, :l], peak_gain=peak[:, :l], dc_gain_w=dc[:, l:],
        peak_gain_w=peak[:, l:], structure=S, structure_dc=Sdc,
        detectable=det, weakly_isolable=weak, strongly_isolable=strong,
        weakly_isolable_dc=weak_dc, strongly_isolable_dc=strong_dc,
        gap=np.asarray(gap, dtype=float), gap_dc=np.asarray(gap_dc, dtype=float),
        system=lin, tol=tol)


# ---------------------------------------------------------------- evaluators
@dataclass(frozen=True)
class FilterEvaluator:
    r"""The evaluation filter :math:`\theta = \alpha |r| + \beta r_e`.

    Sampled time: :math:`r_{e,k+1} = \gamma r_{e,k} + |r_k|`
    (:math:`0 \le \gamma < 1`); continuous time:
    :math:`\dot r_e = -\gamma r_e + |r|` (:math:`\gamma > 0`).  With
    ``beta = 0`` it is the instantaneous :math:`\alpha|r|`.

    Parameters
    ----------
    alpha, beta : float, optional
        Weights (>= 0, not both zero).  Default 1 and 0.
    gamma : float, optional
        Forgetting factor (sampled) or rate (continuous); default 0.9.
    """

    alpha: float = 1.0
    beta: float = 0.0
    gamma: float = 0.9

    def __post_init__(self):
        as_scalar(self.alpha, 'alpha', nonnegative=True)
        as_scalar(self.beta, 'beta', nonnegative=True)
        as_scalar(self.gamma, 'gamma', nonnegative=True)
        if self.alpha == 0 and self.beta == 0:
            raise ValueError("alpha and beta must not both be 0; received "
                             "alpha=0, beta=0")

    def nstates(self, dt):
        """Number of states per residual channel (1).

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        int
            1 (the filter state ``re``).
        """
        return 1

    def _check_dt(self, dt):
        if dt and self.gamma >= 1:
            raise ValueError("gamma must be in [0, 1) in sampled time; "
                             f"received gamma={self.gamma}")
        if not dt and self.gamma <= 0:
            raise ValueError("gamma must be > 0 in continuous time; received "
                             f"gamma={self.gamma}")

    def output(self, state, r, dt):
        r"""Evaluated residual :math:`\theta` from the state and the residual.

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr)
            :math:`\theta`.
        """
        return self.alpha * np.abs(r) + self.beta * state[..., 0]

    def update(self, state, r, dt):
        """Next state (sampled) or its derivative (continuous).

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr, s)
            The next state (sampled) or the state derivative (continuous).
        """
        if dt:
            return (self.gamma * state[..., 0] + np.abs(r))[..., None]
        return (-self.gamma * state[..., 0] + np.abs(r))[..., None]

    def gain(self, dt):
        r"""Bound on :math:`\sup \theta / \sup |r|`.

        :math:`\alpha + \beta/(1 - \gamma)` (sampled) or
        :math:`\alpha + \beta/\gamma` (continuous), reached by a constant
        :math:`|r|` in steady state.

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        float
            The bound.
        """
        self._check_dt(dt)
        return self.alpha + self.beta / ((1 - self.gamma) if dt else self.gamma)


@dataclass(frozen=True)
class RMSEvaluator:
    r"""Windowed RMS :math:`\theta_k = \sqrt{\frac1N \sum_{i=0}^{N-1} r_{k-i}^2}`.

    Sampled time: a sliding window of :math:`N = ` ``window/dt`` samples
    (samples before the start count as 0).  Continuous time: an
    exponential window, :math:`\dot m = (r^2 - m)/T_w`,
    :math:`\theta = \sqrt m`.

    Parameters
    ----------
    window : float, optional
        Window length :math:`T_w` (s); default 1.
    """

    window: float = 1.0

    def __post_init__(self):
        as_scalar(self.window, 'window', positive=True)

    def _nwin(self, dt):
        N = int(round(self.window / dt))
        if N < 1 or abs(N * dt - self.window) > 1e-9 * max(1.0, self.window):
            raise ValueError(f"window must be a positive multiple of dt={dt};"
                             f" received window={self.window}")
        return N

    def _check_dt(self, dt):
        if dt:
            self._nwin(dt)

    def nstates(self, dt):
        """Count the states per residual channel: N - 1 (sampled) or 1 (continuous).

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        int
            The number of states.
        """
        return max(self._nwin(dt) - 1, 0) if dt else 1

    def output(self, state, r, dt):
        r"""Evaluated residual :math:`\theta` from the state and the residual.

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr)
            :math:`\theta`.
        """
        if not dt:
            return np.sqrt(np.maximum(state[..., 0], 0.0))
        if state.shape[-1] == 0:
            return np.abs(r)
        N = state.shape[-1] + 1
        return np.sqrt((r * r + np.sum(state * state, axis=-1)) / N)

    def update(self, state, r, dt):
        """Next state (sampled) or its derivative (continuous).

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr, s)
            The next state (sampled) or the state derivative (continuous).
        """
        if not dt:
            return ((r * r - state[..., 0]) / self.window)[..., None]
        if state.shape[-1] == 0:
            return state
        return np.concatenate([r[..., None], state[..., :-1]], axis=-1)

    def gain(self, dt):
        r"""Bound on :math:`\sup \theta / \sup |r|`: 1.

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        float
            1.0 (a windowed RMS never exceeds the peak of `r`).
        """
        self._check_dt(dt)
        return 1.0


def _check_evaluator(evaluator):
    if not isinstance(evaluator, (FilterEvaluator, RMSEvaluator)):
        raise TypeError("evaluator must be a FilterEvaluator or an "
                        f"RMSEvaluator; received {type(evaluator).__name__}")
    return evaluator


def create_evaluator_iosystem(evaluator=None, nr=1, *, inputs=None,
                              outputs=None, states=None, name='evaluator',
                              dt=0, **kwargs):
    r"""Residual evaluator block: ``fhat[j]`` (or any residual) -> ``theta[j]``.

    Parameters
    ----------
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()`` (:math:`\theta = |r|`).
    nr : int, optional
        Number of residual channels.
    inputs : str or list of str, optional
        Default ``'fhat[{i}]'``; ``'eps[{i}]'`` evaluates the output residual.
    outputs : str or list of str, optional
        Default ``'theta[{i}]'``.
    states : str or list of str, optional
        Default ``'re[{i}]'`` (filter) or ``'rbuf[{i}]'`` (RMS).
    name : str, optional
        System name (default ``'evaluator'``).
    dt : float, optional
        0 (continuous, default) or the sample time.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.NonlinearIOSystem
        The evaluator block.

    Examples
    --------
    >>> import numpy as np
    >>> import ncsftc_control as nc
    >>> ev = nc.create_evaluator_iosystem(nc.FilterEvaluator(0.0, 1.0, 0.5),
    ...                                   dt=0.1)
    >>> float(ev.output(0, [2.0], [1.0])[0])    # beta * re
    2.0
    """
    reject_kwargs(kwargs)
    evaluator = _check_evaluator(FilterEvaluator() if evaluator is None
                                 else evaluator)
    nr = as_scalar(nr, 'nr', integer=True, positive=True)
    dt = check_dt(dt, block='evaluator')
    evaluator._check_dt(dt)
    ev = evaluator
    ns = ev.nstates(dt)
    inputs = signal_labels(inputs, 'inputs', [f'fhat[{i}]' for i in range(nr)])
    outputs = signal_labels(outputs, 'outputs',
                            [f'theta[{i}]' for i in range(nr)])
    stem = 're' if isinstance(ev, FilterEvaluator) else 'rbuf'
    states = signal_labels(states, 'states',
                           [f'{stem}[{i}]' for i in range(nr * ns)])

    def updfcn(t, x, u, params):
        return ev.update(np.reshape(x, (nr, ns)), np.asarray(u, dtype=float),
                         dt).ravel()

    def outfcn(t, x, u, params):
        return ev.output(np.reshape(x, (nr, ns)), np.asarray(u, dtype=float),
                         dt)

    return nlsys(updfcn if ns else None, outfcn, inputs=inputs,
                 outputs=outputs, states=states if ns else 0, name=name,
                 dt=dt)


def evaluate(r, evaluator=None, dt=0.01):
    r"""Evaluate residual arrays with the evaluator block's own step function.

    Parameters
    ----------
    r : array_like, shape (..., nr, N)
        Residuals sampled every `dt` (time last), e.g. ``BatchResult.fhat``.
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()``.
    dt : float, optional
        Sample time (> 0); the result equals the sampled block's output.

    Returns
    -------
    ndarray, shape (..., nr, N)
        :math:`\theta`.
    """
    evaluator = _check_evaluator(FilterEvaluator() if evaluator is None
                                 else evaluator)
    dt = as_scalar(dt, 'dt', positive=True)
    evaluator._check_dt(dt)
    r = np.asarray(r, dtype=float)
    if r.ndim < 2:
        raise ValueError("r must have shape (..., nr, N); received shape "
                         f"{r.shape}")
    ns = evaluator.nstates(dt)
    state = np.zeros(r.shape[:-1] + (ns,))
    theta = np.empty_like(r)
    for k in range(r.shape[-1]):
        rk = r[..., k]
        theta[..., k] = evaluator.output(state, rk, dt)
        state = evaluator.update(state, rk, dt)
    return theta


# ------------------------------------------------------------------ decision
@dataclass(frozen=True)
class Decision:
    r"""Threshold decision with hold time, latching and isolation.

    Channel :math:`i` raises ``alarm[i]`` once :math:`\theta_i > \tau_i`
    has held for `hold` seconds (sampled: on ``hold/dt + 1`` consecutive
    samples; ``hold = 0``: at the first sample above).  With `latch` the
    alarm stays on.  The isolation decision is taken once,
    `isolation_delay` seconds after the first alarm, from the channels that
    are above their thresholds at that instant (the alarm pattern), by
    comparing the pattern with the columns of `signature` (residuals x
    faults): ``j + 1`` if it equals column :math:`j` only, -1 if it equals
    no column or several (or no channel is above any more); 0 until then.
    A delay lets the transient that a fault leaves on the other faults'
    residuals die out (their DC gain is zero for an unbiased estimator).

    Parameters
    ----------
    threshold : float or array_like, shape (nr,)
        Thresholds :math:`\tau_i` (> 0).
    hold : float, optional
        Hold time (s), >= 0.
    latch : bool, optional
        Keep alarms on (default True).
    signature : array_like of bool, shape (nr, l), optional
        Default: the identity (residual :math:`j` is fault :math:`j`'s
        estimate ``fhat[j]``).
    isolation_delay : float, optional
        Seconds between the first alarm and the isolation decision (>= 0).
    reset : float, optional
        Continuous time only: time constant (s) with which the hold timer
        resets after :math:`\theta` falls below the threshold (default
        0.01 s).
    """

    threshold: object
    hold: float = 0.0
    latch: bool = True
    signature: object = None
    isolation_delay: float = 0.0
    reset: float = 0.01

    def __post_init__(self):
        tau = np.atleast_1d(np.asarray(self.threshold, dtype=float))
        if tau.ndim != 1 or tau.size == 0 or not np.all(np.isfinite(tau)) \
                or np.any(tau <= 0):
            raise ValueError("threshold must be a positive number or a 1-D "
                             f"array of positive numbers; received "
                             f"{self.threshold!r}")
        object.__setattr__(self, 'threshold', tau)
        as_scalar(self.hold, 'hold', nonnegative=True)
        as_scalar(self.isolation_delay, 'isolation_delay', nonnegative=True)
        as_scalar(self.reset, 'reset', positive=True)
        nr = tau.size
        if self.signature is None:
            sig = np.eye(nr, dtype=bool)
        else:
            sig = np.asarray(self.signature)
            if sig.ndim != 2 or sig.shape[0] != nr:
                raise ValueError(f"signature must have shape ({nr}, l) (one "
                                 f"row per threshold); received shape "
                                 f"{sig.shape}")
            sig = sig.astype(bool)
        object.__setattr__(self, 'signature', sig)

    @property
    def nr(self):
        """Number of residual channels."""
        return self.threshold.size

    def steps(self, dt):
        """Hold time and isolation delay in samples (rounded).

        Parameters
        ----------
        dt : float
            Sample time (s).

        Returns
        -------
        (int, int)
            ``round(hold / dt)`` and ``round(isolation_delay / dt)``.
        """
        return (int(round(self.hold / dt)),
                int(round(self.isolation_delay / dt)))

    def step(self, state, theta, H, K):
        """One sampled step of the decision.

        Parameters
        ----------
        state : ndarray, shape (..., 2 nr + 2)
            The samples above threshold and the latched flag of each
            channel, the samples since the first alarm (-1 before) and the
            frozen isolation decision.
        theta : ndarray, shape (..., nr)
            Evaluated residuals at this sample.
        H, K : int
            Hold time and isolation delay in samples (:meth:`steps`).

        Returns
        -------
        state : ndarray, shape (..., 2 nr + 2)
            The next state.
        alarm : ndarray of bool, shape (..., nr)
            Alarm of each channel at this sample.
        isolated : ndarray of int, shape (...)
            Isolation decision: ``j + 1`` (fault `j` isolated), 0 (no
            alarm) or -1 (not isolable, or not decided yet).
        """
        nr = self.nr
        count, latched = state[..., :nr], state[..., nr:2 * nr] > 0
        since, frozen = state[..., 2 * nr], state[..., 2 * nr + 1]
        above = theta > self.threshold
        count = np.where(above, count + 1, 0.0)
        raw = count > H
        latched = latched | raw
        alarm = latched if self.latch else raw
        since = np.where(since >= 0, since + 1,
                         np.where(latched.any(axis=-1), 0.0, -1.0))
        iso = isolate(raw, self.signature)
        iso = np.where(iso == 0, -1, iso)
        decided = np.where(since == K, iso, frozen)
        out = np.concatenate([count, latched.astype(float), since[..., None],
                              decided[..., None]], axis=-1)
        return out, alarm, decided.astype(int)


def isolate(alarm, signature):
    """Isolation decision of alarm patterns: j + 1, 0 (no alarm) or -1.

    Parameters
    ----------
    alarm : array_like of bool, shape (..., nr)
        Alarm patterns.
    signature : array_like of bool, shape (nr, l)
        Which residuals each fault reaches (a structure matrix of
        :class:`FaultSignature`).

    Returns
    -------
    ndarray of int, shape (...)
        ``j + 1`` where the pattern equals the column of fault `j` and of
        no other fault, 0 where no residual alarms, -1 otherwise.
    """
    alarm = np.asarray(alarm, dtype=bool)
    sig = np.asarray(signature, dtype=bool)
    match = np.all(alarm[..., :, None] == sig, axis=-2)
    nmatch = match.sum(axis=-1)
    out = np.where(nmatch == 1, np.argmax(match, axis=-1) + 1, -1)
    return np.where(alarm.any(axis=-1), out, 0).astype(int)


def _check_decision(decision):
    if not isinstance(decision, Decision):
        raise TypeError("decision must be a Decision; received "
                        f"{type(decision).__name__}")
    return decision


def create_decision_iosystem(decision, *, inputs=None, outputs=None,
                             states=None, name='decision', dt=0, **kwargs):
    r"""Decision block: ``theta[i]`` -> ``alarm[i]`` (0/1) and ``isolated``.

    Parameters
    ----------
    decision : Decision
        Thresholds, hold time, latching, signature and isolation delay.
    inputs : str or list of str, optional
        Default ``'theta[{i}]'``.
    outputs : list of str, optional
        Default ``alarm[i]`` then ``isolated``.
    states : list of str, optional
        Default ``count[i]``, ``latched[i]``, ``since``, ``iso`` (sampled:
        samples above the threshold, latched flags, samples since the first
        alarm, frozen isolation decision); continuous: ``count[i]``
        (seconds above), ``latched[i]`` (seconds in alarm), ``since``
        (seconds since the first alarm).
    name : str, optional
        System name (default ``'decision'``).
    dt : float, optional
        0 (continuous, default) or the sample time.  In continuous time the
        hold timer is :math:`\dot c = 1` above the threshold and
        :math:`\dot c = -c/` ``reset`` below it; the alarm is
        :math:`c \ge` ``hold``, and ``isolated`` is the isolation of the
        current pattern once ``since >= isolation_delay`` (not frozen);
        simulate with a step limit (the decision times are resolved to it).
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.NonlinearIOSystem
        The decision block.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> dec = nc.create_decision_iosystem(nc.Decision([0.1, 0.1]), dt=0.01)
    >>> dec.output(0, [0] * 6, [0.5, 0.0]).tolist()   # fault 0 isolated
    [1.0, 0.0, 1.0]
    """
    reject_kwargs(kwargs)
    decision = _check_decision(decision)
    dt = check_dt(dt, block='decision')
    nr = decision.nr
    inputs = signal_labels(inputs, 'inputs', [f'theta[{i}]' for i in range(nr)])
    outputs = signal_labels(outputs, 'outputs',
                            [f'alarm[{i}]' for i in range(nr)] + ['isolated'])
    default_states = ([f'count[{i}]' for i in range(nr)]
                      + [f'latched[{i}]' for i in range(nr)] + ['since'])
    if dt:
        default_states.append('iso')
    states = signal_labels(states, 'states', default_states)
    sig = decision.signature
    if dt:
        H, K = decision.steps(dt)
        # the stored 'since' starts at -1 (no alarm yet): state 0 maps to -1
        def _state(x):
            x = np.array(x, dtype=float)
            x[2 * nr] -= 1.0
            return x

        def updfcn(t, x, u, params):
            nxt, _, _ = decision.step(_state(x), np.asarray(u, dtype=float),
                                      H, K)
            nxt[2 * nr] += 1.0
            return nxt

        def outfcn(t, x, u, params):
            _, alarm, iso = decision.step(_state(x),
                                          np.asarray(u, dtype=float), H, K)
            return np.concatenate([alarm.astype(float), [float(iso)]])
    else:
        hold, rst, tau = decision.hold, decision.reset, decision.threshold
        delay = decision.isolation_delay

        def _raw(x, u):
            above = np.asarray(u, dtype=float) > tau
            return above & (x[:nr] >= hold) if hold > 0 else above

        def updfcn(t, x, u, params):
            above = np.asarray(u, dtype=float) > tau
            dc = np.where(above, 1.0, -x[:nr] / rst)
            raw = _raw(x, u)
            started = raw.any() or np.any(x[nr:2 * nr] > 0)
            return np.concatenate([dc, raw.astype(float),
                                   [1.0 if started else 0.0]])

        def outfcn(t, x, u, params):
            raw = _raw(x, u)
            alarm = (raw | (x[nr:2 * nr] > 0)) if decision.latch else raw
            started = raw.any() or np.any(x[nr:2 * nr] > 0)
            iso = isolate(raw, sig)
            iso = -1 if iso == 0 else iso
            iso = iso if started and x[2 * nr] >= delay else 0
            return np.concatenate([alarm.astype(float), [float(iso)]])

    return nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs,
                 states=states, name=name, dt=dt)


def decide(theta, decision, dt=0.01):
    """Compute the alarms of evaluated residual arrays with the decision block's step.

    Parameters
    ----------
    theta : array_like, shape (..., nr, N)
        Evaluated residuals sampled every `dt`.
    decision : Decision
        Thresholds, hold time, latching, signature and isolation delay.
    dt : float, optional
        Sample time (> 0).

    Returns
    -------
    alarm : ndarray of bool, shape (..., nr, N)
        Alarm of each channel at each sample.
    isolated : ndarray of int, shape (..., N)
        The block's ``isolated`` output.
    """
    decision = _check_decision(decision)
    dt = as_scalar(dt, 'dt', positive=True)
    theta = np.asarray(theta, dtype=float)
    if theta.ndim < 2 or theta.shape[-2] != decision.nr:
        raise ValueError(f"theta must have shape (..., {decision.nr}, N); "
                         f"received shape {theta.shape}")
    H, K = decision.steps(dt)
    nr = decision.nr
    state = np.zeros(theta.shape[:-2] + (2 * nr + 2,))
    state[..., 2 * nr] = -1.0
    alarm = np.zeros(theta.shape, dtype=bool)
    iso = np.zeros(theta.shape[:-2] + theta.shape[-1:], dtype=int)
    for k in range(theta.shape[-1]):
        state, alarm[..., k], iso[..., k] = decision.step(state, theta[..., k],
                                                          H, K)
    return alarm, iso


def held_statistic(theta, hold, dt):
    r"""Smallest :math:`\theta` over each hold window (alarm iff it exceeds the threshold).

    :math:`m_k = \min_{k-H \le i \le k} \theta_i` with
    :math:`H = ` ``round(hold/dt)`` (:math:`m_k = -\infty` for
    :math:`k < H`), so a (non-latching) alarm is on at :math:`t_k`
    exactly when :math:`m_k > \tau`, and the first alarm of
    :func:`decide` is the first :math:`k` with :math:`m_k > \tau`.  Its
    maximum over a period is the smallest threshold that never alarms.

    Parameters
    ----------
    theta : array_like, shape (..., N)
        Evaluated residual sampled every `dt`.
    hold : float
        Hold time (s), >= 0.
    dt : float
        Sample time (s), > 0.

    Returns
    -------
    ndarray, shape (..., N)
        The windowed minima :math:`m_k`.
    """
    theta = np.asarray(theta, dtype=float)
    hold = as_scalar(hold, 'hold', nonnegative=True)
    dt = as_scalar(dt, 'dt', positive=True)
    H = int(round(hold / dt))
    if H == 0:
        return theta.copy()
    from numpy.lib.stride_tricks import sliding_window_view
    out = np.full(theta.shape, -np.inf)
    if theta.shape[-1] > H:
        out[..., H:] = sliding_window_view(theta, H + 1, axis=-1).min(axis=-1)
    return out


# -------------------------------------------------------------- accommodation
def create_accommodating_ftc_iosystem(model, gains, decision, *,
                                      evaluator=None, name='ftc', dt=0,
                                      **kwargs):
    r"""FTC law that compensates a fault only after it has been detected.

    The standard FTC law (eq. (28), :func:`~ncsftc_control.create_ftc_iosystem`)
    fed with the gated estimate :math:`\hat f_j \cdot \mathrm{alarm}_j`
    instead of :math:`\hat f_j`: the evaluator and decision blocks run on
    ``fhat[j]`` inside the block.  It has the standard law's inputs and
    outputs plus ``alarm[j]`` and ``isolated``, so it replaces the
    controller of :func:`~ncsftc_control.create_ncs_iosystem`
    (``controller=``; list ``alarm[j]`` and ``isolated`` in its
    ``outputs``).  Use a latching `decision` for "compensate from the
    detection on".

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        Loop gains (``L2``, ``L3``, ``D``, ``feedforward``).
    decision : Decision
        One threshold per fault channel.
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()``.
    name : str, optional
        System name (default ``'ftc'``).
    dt : float, optional
        0 (continuous) or the sample time of the loop.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.InterconnectedSystem
        The gated law: inputs ``xhat[i]``, ``fhat[j]``, ``ym[i]``,
        ``yd[i]``, ``w[i]``; outputs ``u[k]``, ``alarm[j]``, ``isolated``.
    """
    reject_kwargs(kwargs)
    from ..blocks.controllers import create_ftc_iosystem
    check_model(model)
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    decision = _check_decision(decision)
    l, nb, p, m = model.l, model.n + model.m, model.p, model.m
    if decision.nr != l:
        raise ValueError(f"decision must have {l} thresholds (one per fault "
                         f"channel); received {decision.nr}")
    ev = create_evaluator_iosystem(evaluator, l, dt=dt, name='evaluator')
    dec = create_decision_iosystem(decision, dt=dt, name='decision')

    def gate(t, x, u, params):
        return u[:l] * (u[l:] > 0.5)

    gated = nlsys(None, gate, inputs=[f'fhat[{j}]' for j in range(l)]
                  + [f'alarm[{j}]' for j in range(l)],
                  outputs=[f'fhatc[{j}]' for j in range(l)], name='gate',
                  dt=None)
    q = np.shape(gains.feedforward)[1]
    law = create_ftc_iosystem(
        model, gains.L2, gains.L3, D=gains.D, feedforward=gains.feedforward,
        inputs=([f'xhat[{i}]' for i in range(nb)]
                + [f'fhatc[{j}]' for j in range(l)]
                + [f'ym[{i}]' for i in range(p)]
                + [f'yd[{i}]' for i in range(p)]
                + [f'w[{i}]' for i in range(q)]), name='law')
    inputs = ([f'xhat[{i}]' for i in range(nb)] + [f'fhat[{j}]' for j in range(l)]
              + [f'ym[{i}]' for i in range(p)] + [f'yd[{i}]' for i in range(p)]
              + [f'w[{i}]' for i in range(q)])
    outputs = ([f'u[{k}]' for k in range(m)] + [f'alarm[{j}]' for j in range(l)]
               + ['isolated'])
    return interconnect([ev, dec, gated, law], inplist=inputs, inputs=inputs,
                        outlist=outputs, outputs=outputs, name=name,
                        check_unused=False)


# -------------------------------------------------------- analytic threshold
def peak_to_peak_gain(sys, *, horizon=None, step=None):
    r"""Peak-to-peak (:math:`\ell_1` / :math:`L_1`) gain of each SISO entry of a stable system.

    :math:`\sup_t |y_i| \le \|h_{ik}\|_1 \sup_t |u_k|` for zero initial
    state, with :math:`\|h\|_1 = |D| + \int_0^\infty |C e^{At} B| dt`
    (continuous) or :math:`\sum_k |h_k|` (sampled).  The :math:`H_\infty`
    norm does not bound peaks; this gain does, and it is at least the
    :math:`H_\infty` norm.

    Parameters
    ----------
    sys : control.StateSpace
        A stable system.
    horizon : float, optional
        Integration horizon (s); default 40 times the slowest time constant.
    step : float, optional
        Continuous time: integration step (composite Simpson rule);
        default the larger of a 200th of the fastest time constant and
        ``horizon / 2e5``.

    Returns
    -------
    ndarray, shape (noutputs, ninputs)
        The gains :math:`\|h_{ik}\|_1`.
    """
    A, B, C, D = (np.asarray(sys.A), np.asarray(sys.B), np.asarray(sys.C),
                  np.asarray(sys.D))
    disc = bool(sys.dt)
    eig = np.linalg.eigvals(A) if A.size else np.zeros(0)
    if disc:
        if eig.size and np.max(np.abs(eig)) >= 1:
            raise ValueError("sys must be stable (|poles| < 1); received "
                             f"poles {eig}")
        rho = np.max(np.abs(eig)) if eig.size else 0.0
        nsteps = int(np.ceil(np.log(1e-12) / np.log(max(rho, 1e-12)))) + 1
        nsteps = min(max(nsteps, 10), 10 ** 6)
        out = np.abs(D).astype(float)
        X = B.copy()
        for _ in range(nsteps):
            out += np.abs(C @ X)
            X = A @ X
        return out
    if eig.size and np.max(eig.real) >= 0:
        raise ValueError("sys must be stable (poles in the open left half "
                         f"plane); received poles {eig}")
    if not eig.size:
        return np.abs(D).astype(float)
    slow = 1.0 / np.min(-eig.real)
    fast = 1.0 / np.max(np.abs(eig))
    horizon = 40 * slow if horizon is None else as_scalar(horizon, 'horizon',
                                                          positive=True)
    h = max(fast / 200, horizon / 2e5) if step is None else \
        as_scalar(step, 'step', positive=True)
    from scipy.linalg import expm
    Phi = expm(A * h)
    N = int(np.ceil(horizon / h))
    X = B.copy()
    vals = np.empty((N + 1,) + D.shape)
    for k in range(N + 1):
        vals[k] = np.abs(C @ X)
        X = Phi @ X
    # composite Simpson on the absolute impulse response
    if N % 2:
        vals = vals[:-1]
        N -= 1
    w = np.ones(N + 1)
    w[1:-1:2], w[2:-1:2] = 4, 2
    return np.abs(D) + h / 3 * np.tensordot(w, vals, axes=(0, 0))


def _bound(value, name, size):
    vec = as_vector(np.atleast_1d(np.asarray(value, dtype=float)), name)
    if vec.size == 1:
        return np.full(size, vec[0])
    return as_vector(vec, name, size)


def analytic_threshold(model, gains, bounds, *, evaluator=None,
                       residuals='fhat', dt=0, **kwargs):
    r"""Compute thresholds no bounded disturbance or noise can exceed (linearised loop).

    With :math:`|d_k(t)| \le \bar d_k` and :math:`|v_k(t)| \le \bar v_k`,
    residual :math:`i` of the linearised loop started at rest satisfies
    :math:`|r_i| \le \sum_k \|h_{ik}\|_1 \bar w_k`
    (:func:`peak_to_peak_gain`), and the evaluator's output is at most its
    gain (``evaluator.gain(dt)``) times that.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        Loop gains.
    bounds : dict
        ``'d'``: bound(s) on the process disturbance (scalar or shape (n,));
        ``'v'``: bound(s) on the measurement noise (scalar or shape (p,)).
        Missing keys mean 0.
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()``.
    residuals : {'fhat', 'eps', 'both'}, optional
        The fault estimates ``fhat[j]`` (default), the output residual
        ``eps[i]``, or both (``fhat`` first).
    dt : float, optional
        0 (continuous loop, default) or the sample time.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    ndarray, shape (nr,)
        Thresholds (the bound itself; add a margin for the nonlinearity
        and the network).
    """
    reject_kwargs(kwargs)
    evaluator = _check_evaluator(FilterEvaluator() if evaluator is None
                                 else evaluator)
    check_model(model)
    if not isinstance(bounds, dict) or not set(bounds) <= {'d', 'v'}:
        raise ValueError("bounds must be a dict with keys 'd' and/or 'v'; "
                         f"received {bounds!r}")
    wbar = np.concatenate([_bound(bounds.get('d', 0.0), "bounds['d']", model.n),
                           _bound(bounds.get('v', 0.0), "bounds['v']", model.p)])
    if np.any(wbar < 0):
        raise ValueError(f"bounds must be >= 0; received {bounds!r}")
    sig = fault_signature(model, gains, residuals=residuals, dt=dt)
    lin = sig.system
    l = model.l
    sub = ss(lin.A, np.asarray(lin.B)[:, l:], lin.C,
             np.asarray(lin.D)[:, l:], lin.dt)
    G1 = np.zeros((len(sig.residuals), wbar.size))
    for k in np.nonzero(wbar > 0)[0]:
        A, B, C = _minimal(np.asarray(sub.A), np.asarray(sub.B)[:, [k]],
                           np.asarray(sub.C))
        one = ss(A, B, C, np.asarray(sub.D)[:, [k]], lin.dt) if lin.dt else \
            ss(A, B, C, np.asarray(sub.D)[:, [k]])
        G1[:, k] = peak_to_peak_gain(one)[:, 0]
    return evaluator.gain(dt) * (G1 @ wbar)
