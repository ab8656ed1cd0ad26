# metrics.py - performance metrics of fault estimation and tracking
"""Metrics of a closed-loop run: fault-estimate settling, final error,
tracking RMS and peak control.  All take plain arrays (time first).
"""

import numpy as np

from ._validation import as_scalar

__all__ = ['fault_settling_times', 'final_abs_error', 'tracking_rms',
           'peak_abs', 'change_sizes']


def _check_t(t, name='t'):
    t = np.asarray(t, dtype=float)
    if t.ndim != 1 or t.size < 2 or np.any(np.diff(t) <= 0):
        raise ValueError(f"{name} must be a strictly increasing 1-D array of "
                         f"at least 2 times; received shape {t.shape}")
    return t


def _as_signals(x, nt, name):
    x = np.asarray(x, dtype=float)
    if x.ndim == 1:
        x = x[None, :]
    if x.ndim != 2 or x.shape[1] != nt:
        raise ValueError(f"{name} must have shape (signals, {nt}); received "
                         f"{x.shape}")
    return x


def change_sizes(t, f, change_times):
    """Size of each fault change: the largest departure from the pre-change value.

    Parameters
    ----------
    t : ndarray, shape (N,)
    f : ndarray, shape (N,)
        One fault channel.
    change_times : sequence of float

    Returns
    -------
    list of float

    """
    t = _check_t(t)
    f = np.asarray(f, dtype=float)
    out = []
    bounds = list(change_times) + [np.inf]
    for k, tc in enumerate(change_times):
        before = f[t < tc]
        base = before[-1] if before.size else 0.0
        sel = (t >= tc) & (t < bounds[k + 1])
        out.append(float(np.max(np.abs(f[sel] - base))) if sel.any() else 0.0)
    return out


def fault_settling_times(t, f, fhat, change_times, tol=0.05):
    """Settling time of the fault estimate after each fault change.

    For a change at ``tc`` of size ``D`` (:func:`change_sizes`), the
    settling time is the time after ``tc`` from which ``|fhat - f|`` stays
    within ``tol * D`` until the next change (or the end of the run);
    ``None`` if it never does (including when it is still outside at the
    last sample of the window).

    Parameters
    ----------
    t : ndarray, shape (N,)
    f, fhat : ndarray, shape (N,)
        True and estimated fault (one channel).
    change_times : sequence of float
    tol : float, optional
        Relative band (default 5 %).

    Returns
    -------
    list of float or None

    """
    t = _check_t(t)
    tol = as_scalar(tol, 'tol', positive=True)
    f = np.asarray(f, dtype=float)
    fhat = np.asarray(fhat, dtype=float)
    if f.shape != t.shape or fhat.shape != t.shape:
        raise ValueError(f"f and fhat must have shape {t.shape}; received "
                         f"{f.shape} and {fhat.shape}")
    sizes = change_sizes(t, f, change_times)
    bounds = list(change_times) + [np.inf]
    out = []
    for k, tc in enumerate(change_times):
        sel = (t >= tc) & (t < bounds[k + 1])
        if not sel.any() or sizes[k] == 0:
            out.append(None)
            continue
        ts, err = t[sel], np.abs(fhat[sel] - f[sel])
        outside = np.nonzero(~(err <= tol * sizes[k]))[0]
        if outside.size == 0:
            out.append(0.0)
        elif outside[-1] == ts.size - 1:
            out.append(None)
        else:
            out.append(float(ts[outside[-1] + 1] - tc))
    return out


def final_abs_error(t, f, fhat, window=5.0):
    """Mean ``|fhat - f|`` over the last `window` seconds, per channel.

    Parameters
    ----------
    t : ndarray, shape (N,)
    f, fhat : ndarray, shape (l, N) or (N,)
    window : float, optional

    Returns
    -------
    list of float

    """
    t = _check_t(t)
    f = _as_signals(f, t.size, 'f')
    fhat = _as_signals(fhat, t.size, 'fhat')
    sel = t >= t[-1] - as_scalar(window, 'window', positive=True)
    return [float(v) for v in np.mean(np.abs(fhat - f)[:, sel], axis=1)]


def tracking_rms(t, y, yd, t0, t1):
    """RMS of ``y - yd`` over ``t0 <= t <= t1``, per output.

    Parameters
    ----------
    t : ndarray, shape (N,)
    y, yd : ndarray, shape (p, N)
    t0, t1 : float
        Window (s); ``None`` entries are returned if it holds no sample.

    Returns
    -------
    list of float or None

    """
    t = _check_t(t)
    y = _as_signals(y, t.size, 'y')
    yd = _as_signals(yd, t.size, 'yd')
    sel = (t >= t0) & (t <= t1)
    if not sel.any():
        return [None] * y.shape[0]
    return [float(v) for v in np.sqrt(np.mean((y - yd)[:, sel] ** 2, axis=1))]


def peak_abs(x):
    """Largest absolute value of an array (``nan`` if empty).

    Parameters
    ----------
    x : array_like

    Returns
    -------
    float

    """
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else float('nan')
