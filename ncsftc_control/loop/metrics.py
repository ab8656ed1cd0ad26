# metrics.py - performance metrics of fault estimation and tracking
"""Metrics of a closed-loop run: fault-estimate settling, final error,
tracking RMS and peak control, per channel.  All take plain arrays: the
time vector ``t`` of shape (N,) first, signals of shape (signals, N).

Default windows
---------------
The defaults depend on the run alone, its length and its fault change
times, never on one plant:

* **RMS windows** (:func:`default_rms_windows`): the events of a run are
  its start, the fault change times inside it and its end; each segment
  between two consecutive events gives one window, the segment's second
  half ``[(a + b) / 2, b]`` (the response to the event at ``a`` has had
  half the segment to decay).
* **Final-error window** (:func:`default_final_window`): the last 5 % of
  the run's length.
* **Settling band**: 5 % of each change's size (``tol=0.05``).
"""

import numpy as np

from .._validation import as_scalar

__all__ = ['flatten_metrics', 'fault_settling_times', 'final_abs_error', 'tracking_rms',
           'peak_abs', 'change_sizes', 'default_rms_windows',
           'default_final_window', 'rms_window_key', 'channel_change_times',
           'channel_settling_times', 'settling_per_change',
           'FINAL_WINDOW_FRACTION', 'SETTLE_TOL']

#: Fraction of the run's length over which the final error is averaged.
FINAL_WINDOW_FRACTION = 0.05

#: Settling band, relative to the size of each fault change.
SETTLE_TOL = 0.05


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
        Sample times (s), increasing.
    f : ndarray, shape (N,)
        One fault channel.
    change_times : sequence of float
        Times (s) at which the fault changes.

    Returns
    -------
    list of float
        Size of the fault change at each change time.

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


def fault_settling_times(t, f, fhat, change_times, tol=SETTLE_TOL):
    """Settling time of the fault estimate after each fault change.

    For a change at ``tc`` of size ``D`` (:func:`change_sizes`), the
    settling time is the time after ``tc`` from which ``|fhat - f|`` stays
    within ``tol * D`` until the next change (or the end of the run);
    ``None`` if it never does (including when it is still outside at the
    last sample of the window).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s), increasing.
    f, fhat : ndarray, shape (N,)
        True and estimated fault (one channel).
    change_times : sequence of float
        Times (s) at which the fault changes.
    tol : float, optional
        Relative band (default 5 %).

    Returns
    -------
    list of float or None
        Settling time after each change (None if it never settles).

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
        Sample times (s), increasing.
    f, fhat : ndarray, shape (l, N) or (N,)
        True fault, shape (l, N) or (N,). Fault estimate, the same shape as `f`.
    window : float, optional
        Length (s) of the final window.

    Returns
    -------
    list of float
        Mean absolute error per channel over the final window.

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
        Sample times (s), increasing.
    y, yd : ndarray, shape (p, N)
        Output, shape (p, N) or (N,). Reference, the same shape as `y`.
    t0, t1 : float
        Window (s); ``None`` entries are returned if it holds no sample.

    Returns
    -------
    list of float or None
        RMS of ``y - yd`` per output (None for an empty window).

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
        Signal.

    Returns
    -------
    float
        Largest absolute value.

    """
    x = np.asarray(x, dtype=float)
    return float(np.max(np.abs(x))) if x.size else float('nan')


def default_rms_windows(duration, change_times=(), start=0.0):
    """RMS windows derived from the run's length and its fault change times.

    The events are `start`, the change times strictly inside
    ``(start, start + duration)`` and the end; each segment ``[a, b]``
    between consecutive events gives the window ``[(a + b) / 2, b]``.

    Parameters
    ----------
    duration : float
        Length of the run (s), > 0.
    change_times : sequence of float, optional
        Fault change times (s).
    start : float, optional
        Start time of the run (default 0).

    Returns
    -------
    list of tuple of float
        ``(t0, t1)`` per segment, in time order.

    Examples
    --------
    >>> from ncsftc_control.loop.metrics import default_rms_windows
    >>> default_rms_windows(100.0, [20.0, 50.0])
    [(10.0, 20.0), (35.0, 50.0), (75.0, 100.0)]
    """
    duration = as_scalar(duration, 'duration', positive=True)
    start = as_scalar(start, 'start')
    end = start + duration
    inside = sorted({float(c) for c in change_times if start < c < end})
    events = [start] + inside + [end]
    return [(0.5 * (a + b), b) for a, b in zip(events[:-1], events[1:],
                                                strict=True)]


def default_final_window(duration):
    """Length of the final-error window: :data:`FINAL_WINDOW_FRACTION` of the run.

    Parameters
    ----------
    duration : float
        Length of the run (s), > 0.

    Returns
    -------
    float
        Seconds (5 s for a 100-s run).
    """
    return as_scalar(duration, 'duration', positive=True) * FINAL_WINDOW_FRACTION


def rms_window_key(window):
    """Metric key of the tracking RMS over a window: ``'track_rms_{t0:g}_{t1:g}'``.

    Parameters
    ----------
    window : tuple of float
        ``(t0, t1)``.

    Returns
    -------
    str
        The key, times in ``%g`` format.

    Examples
    --------
    >>> from ncsftc_control.loop.metrics import rms_window_key
    >>> rms_window_key((60.0, 100.0))
    'track_rms_60_100'
    """
    t0, t1 = _check_window(window)
    return f"track_rms_{t0:g}_{t1:g}"


def _check_window(window, name='window'):
    """Return `window` as ``(t0, t1)`` floats with ``t0 < t1``.

    Parameters
    ----------
    window : sequence of 2 float
    name : str, optional
        Argument name used in the error message.

    Returns
    -------
    tuple of float
    """
    try:
        t0, t1 = window
    except (TypeError, ValueError):
        raise ValueError(f"{name} must be a pair (t0, t1) of times; received "
                         f"{window!r}") from None
    t0, t1 = as_scalar(t0, f"{name}[0]"), as_scalar(t1, f"{name}[1]")
    if not t0 < t1:
        raise ValueError(f"{name} must satisfy t0 < t1; received ({t0:g}, "
                         f"{t1:g})")
    return t0, t1


def channel_change_times(t, f, change_times):
    """Per fault channel, the change times at which that channel changes.

    A time of `change_times` belongs to channel ``j`` when
    :func:`change_sizes` of ``f[j]`` over the segments of `change_times` is
    non-zero there.  Use it when only the union of the channels' change
    times is known (the fault profiles' own ``change_times`` are exact).
    It is exact for faults that are constant between their changes; a fault
    still varying at another channel's change time (an exponential approach)
    is attributed that time too.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times (s), increasing.
    f : ndarray, shape (l, N) or (N,)
        True fault.
    change_times : sequence of float
        Union of the change times (only those ``<= t[-1]`` are examined).

    Returns
    -------
    list of list of float
        One list per channel.
    """
    t = _check_t(t)
    f = _as_signals(f, t.size, 'f')
    inside = sorted(float(c) for c in change_times if c <= t[-1])
    if not inside:
        return [[] for _ in range(f.shape[0])]
    out = []
    for fj in f:
        sizes = change_sizes(t, fj, inside)
        out.append([c for c, s in zip(inside, sizes, strict=True) if s > 0])
    return out


def channel_settling_times(t, f, fhat, changes_per_channel, tol=SETTLE_TOL):
    """Settling time of every fault channel's estimate after each of its changes.

    Channel ``j`` is measured with :func:`fault_settling_times` over its own
    change times ``changes_per_channel[j]``, so another channel's change
    does not cut its window.  Change times after the last sample give None.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times (s), increasing.
    f, fhat : ndarray, shape (l, N)
        True and estimated faults.
    changes_per_channel : sequence of sequence of float
        One list of change times per channel.
    tol : float, optional
        Relative band (default :data:`SETTLE_TOL`).

    Returns
    -------
    list of list of (float or None)
        ``[j][k]``: channel ``j``, its ``k``-th change.
    """
    t = _check_t(t)
    f = _as_signals(f, t.size, 'f')
    fhat = _as_signals(fhat, t.size, 'fhat')
    if fhat.shape != f.shape:
        raise ValueError(f"fhat must have shape {f.shape} (as f); received "
                         f"{fhat.shape}")
    changes_per_channel = list(changes_per_channel)
    if len(changes_per_channel) != f.shape[0]:
        raise ValueError(f"changes_per_channel must give {f.shape[0]} lists "
                         "(one per fault channel); received "
                         f"{len(changes_per_channel)}")
    out = []
    for j, changes in enumerate(changes_per_channel):
        changes = sorted(float(c) for c in changes)
        inside = [c for c in changes if c <= t[-1]]
        settle = (fault_settling_times(t, f[j], fhat[j], inside, tol)
                  if inside else [])
        out.append(settle + [None] * (len(changes) - len(inside)))
    return out


def settling_per_change(change_times, changes_per_channel, settle_per_channel):
    """Settling after each change time: the slowest channel that changes then.

    Parameters
    ----------
    change_times : sequence of float
        Union of the change times.
    changes_per_channel : sequence of sequence of float
        As given to :func:`channel_settling_times`.
    settle_per_channel : list of list of (float or None)
        Its result.

    Returns
    -------
    list of (float or None)
        One entry per change time: the largest settling time of the channels
        that change at it; None if none of them changes then or one of them
        never settles.
    """
    out = []
    for tc in change_times:
        vals = [settle[list(changes).index(tc)]
                for changes, settle in zip(changes_per_channel,
                                           settle_per_channel, strict=True)
                if tc in list(changes)]
        if not vals or any(v is None for v in vals):
            out.append(None)
        else:
            out.append(float(max(vals)))
    return out


def flatten_metrics(metrics):
    """Flatten a metric dict: list entries become ``name[i]``; None -> nan.

    Parameters
    ----------
    metrics : dict
        Metric dict of a run (values: numbers, lists or None).

    Returns
    -------
    dict of str to float
        One number per scalar metric or list entry (nan for None).
    """
    out = {}
    for key, val in metrics.items():
        if key == 'diverged':
            continue
        if isinstance(val, (list, tuple)):
            for i, v in enumerate(val):
                out[f'{key}[{i}]'] = float('nan') if v is None else float(v)
        else:
            out[key] = float('nan') if val is None else float(val)
    return out
