# residuals.py - the residuals of the loop and their fault signature
r"""The residuals of the loop and their fault signature.

The learning observer already gives two residuals of the loop: the output
residual :math:`\varepsilon = Y - \bar C \hat x`
(:func:`create_residual_iosystem` makes it a signal, ``eps[i]``) and the
fault estimate :math:`\hat f = Z` (``fhat[j]``, one channel per fault), the
natural residual of fault :math:`j`.

* :func:`create_residual_iosystem`: the output residual as a block.
* :func:`fault_signature`: the structure matrices and the DC and peak
  (:math:`H_\infty`, :func:`hinf_norm`) gains from each fault and from each
  disturbance/noise input to each residual of the linearised loop, the
  fault-to-noise gap, and weak and strong isolability
  (:class:`FaultSignature`).

The residuals are evaluated by :mod:`~ncsftc_control.diagnosis.evaluation`
and turned into alarms by :mod:`~ncsftc_control.diagnosis.decision`.
"""

from dataclasses import dataclass, field

import numpy as np
from control import interconnect, linearize, nlsys

from .._validation import as_scalar, check_dt, reject_kwargs, signal_labels
from ..blocks.delay import create_delay_iosystem
from ..design.gains import LoopGains
from ..loop.closedloop import loop_blocks
from ..model import check_model

__all__ = ['create_residual_iosystem', 'FaultSignature', 'fault_signature',
           'hinf_norm']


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
    >>> res = nc.diagnosis.create_residual_iosystem(nc.single_link_robot())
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
    >>> sig = nc.diagnosis.fault_signature(robot, nc.design_pole_placement(robot))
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
