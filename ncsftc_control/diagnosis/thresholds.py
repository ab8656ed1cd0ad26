# thresholds.py - thresholds from bounds on the disturbance and the noise
r"""Thresholds that no bounded disturbance or noise can exceed.

* :func:`peak_to_peak_gain`: the :math:`\ell_1` / :math:`L_1` gain of each
  entry of a stable system, which bounds peaks (the :math:`H_\infty` norm
  does not).
* :func:`analytic_threshold`: the peak-to-peak gain of the
  disturbance/noise to residual map of the linearised loop
  (:func:`~ncsftc_control.diagnosis.residuals.fault_signature`) times the
  bounds, times the evaluator's gain.

Empirical thresholds for a target false-alarm rate are
:func:`~ncsftc_control.diagnosis.calibration.calibrate_threshold`.
"""

import numpy as np
from control import ss
from scipy.linalg import expm

from .._validation import as_scalar, as_vector, reject_kwargs
from ..model import check_model
from .evaluation import FilterEvaluator, _check_evaluator
from .residuals import _minimal, fault_signature

__all__ = ['peak_to_peak_gain', 'analytic_threshold']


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
