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

Steady tracking
---------------
A run *tracks* when, over its steady window (the latest-ending RMS window,
:func:`steady_rms_key`), the RMS of ``y_i - yd_i`` of every output is at
most that output's tolerance (:func:`tracks`); a diverged run never tracks.
The default tolerance (:func:`default_tracking_tol`) of output ``i`` is
:data:`TRACK_TOL_FRACTION` of the largest ``|yd_i|`` over the window (the
reference's amplitude; for a constant set-point, its magnitude), at least
:data:`TRACK_TOL_FLOOR` of the output's range over the unit box of states
(the floor of a zero reference).
"""

import numpy as np

from .._validation import as_scalar, as_vector
from ._sums import _rms, _sample_sum, _segment_bounds, _SegmentSettling, _window_mean

__all__ = ['flatten_metrics', 'fault_settling_times', 'final_abs_error', 'tracking_rms',
           'peak_abs', 'change_sizes', 'default_rms_windows',
           'default_final_window', 'rms_window_key', 'channel_change_times',
           'channel_settling_times', 'settling_per_change',
           'FINAL_WINDOW_FRACTION', 'SETTLE_TOL', 'steady_rms_key',
           'rms_key_window', 'reference_amplitudes', 'default_tracking_tol',
           'check_tracking_tol', 'tracks', 'run_tracking',
           'TRACK_TOL_FRACTION', 'TRACK_TOL_FLOOR']

#: Fraction of the run's length over which the final error is averaged.
FINAL_WINDOW_FRACTION = 0.05

#: Settling band, relative to the size of each fault change.
SETTLE_TOL = 0.05

#: Default tracking tolerance, relative to each output's reference amplitude.
TRACK_TOL_FRACTION = 0.1

#: Floor of the default tracking tolerance, relative to each output's range
#: over the unit box of states (the tolerance of a zero reference).
TRACK_TOL_FLOOR = 0.01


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
    # the streaming kernel fed with the whole run (one block, one run)
    bounds = list(change_times) + [np.inf]
    ok = np.ones((t.size, 1), dtype=bool)
    out = []
    for k, tc in enumerate(change_times):
        seg = _SegmentSettling(t, tc, *_segment_bounds(t, tc, bounds[k + 1]),
                               tol, 1)
        seg.add(0, f[:, None], fhat[:, None], ok)
        out.append(seg.result(0, t.size))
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
    return [float(v) for v in _window_mean(np.abs(fhat - f)[:, sel])]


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
    t0 = as_scalar(t0, 't0')
    if not as_scalar(t1, 't1') >= t0:
        raise ValueError(f"t1 must be >= t0={t0!r}; received {t1!r}")
    sel = (t >= t0) & (t <= t1)
    if not sel.any():
        return [None] * y.shape[0]
    sq = (y - yd)[:, sel] ** 2
    return [float(v) for v in _rms(_sample_sum(sq), sq.shape[1])]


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


def rms_key_window(key):
    """Window ``(t0, t1)`` of a tracking-RMS metric key.

    Parameters
    ----------
    key : str
        ``'track_rms_{t0:g}_{t1:g}'`` (:func:`rms_window_key`), with or
        without a flattened ``[i]``.

    Returns
    -------
    tuple of float
        ``(t0, t1)``.

    Raises
    ------
    ValueError
        If `key` is not a tracking-RMS key.

    Examples
    --------
    >>> from ncsftc_control.loop.metrics import rms_key_window
    >>> rms_key_window('track_rms_22.5_25[1]')
    (22.5, 25.0)
    """
    base = str(key).split('[')[0]
    parts = base[len('track_rms_'):].split('_')
    if not base.startswith('track_rms_') or len(parts) != 2:
        raise ValueError("key must be a tracking-RMS key 'track_rms_{t0}_{t1}'; "
                         f"received {key!r}")
    try:
        return float(parts[0]), float(parts[1])
    except ValueError:
        raise ValueError("key must be a tracking-RMS key 'track_rms_{t0}_{t1}'; "
                         f"received {key!r}") from None


def steady_rms_key(keys):
    """The steady tracking-RMS key among metric keys: the latest-ending window.

    Windows are ordered by their end, then by their start (of two windows
    ending together, the later-starting one).

    Parameters
    ----------
    keys : iterable of str
        Metric keys (a run's metric dict or a flattened row).

    Returns
    -------
    str or None
        ``'track_rms_{t0:g}_{t1:g}'`` (without ``[i]``); None if no key is a
        tracking RMS.

    Examples
    --------
    >>> from ncsftc_control.loop.metrics import steady_rms_key
    >>> steady_rms_key(['peak_u', 'track_rms_60_100[0]', 'track_rms_5_20[0]'])
    'track_rms_60_100'
    """
    bases = sorted({str(k).split('[')[0] for k in keys
                    if str(k).startswith('track_rms_')})
    if not bases:
        return None
    return max(bases, key=lambda k: rms_key_window(k)[::-1])


def reference_amplitudes(t, yd, window):
    """Amplitude of each reference over a window: the largest ``|yd_i|``.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s), increasing.
    yd : ndarray, shape (p, N) or (N,)
        References.
    window : tuple of float
        ``(t0, t1)``, samples with ``t0 <= t <= t1``.

    Returns
    -------
    list of float or None
        One amplitude per output (None if the window holds no sample; NaN
        if a reference sample in it is NaN).
    """
    t = _check_t(t)
    yd = _as_signals(yd, t.size, 'yd')
    t0, t1 = _check_window(window)
    sel = (t >= t0) & (t <= t1)
    if not sel.any():
        return [None] * yd.shape[0]
    return [float(v) for v in np.max(np.abs(yd[:, sel]), axis=1)]


def default_tracking_tol(amplitudes, ranges, fraction=TRACK_TOL_FRACTION,
                         floor=TRACK_TOL_FLOOR):
    r"""Default tracking tolerance per output, from the reference's amplitude.

    .. math:: \mathrm{tol}_i = \max(\mathrm{fraction} \cdot A_i,\;
              \mathrm{floor} \cdot r_i)

    with :math:`A_i` the amplitude of reference ``i`` over the steady window
    (:func:`reference_amplitudes`) and :math:`r_i` the range of output ``i``
    over the unit box of states,
    :func:`~ncsftc_control.blocks.scenarios.output_ranges` (the floor, so a
    zero reference gets a tolerance too).

    Parameters
    ----------
    amplitudes : sequence of float or None
        :math:`A_i` (None: unknown, the tolerance is NaN).
    ranges : array_like, shape (p,)
        :math:`r_i`.
    fraction : float, optional
        Default :data:`TRACK_TOL_FRACTION` (0.1).
    floor : float, optional
        Default :data:`TRACK_TOL_FLOOR` (0.01).

    Returns
    -------
    ndarray, shape (p,)
        One tolerance per output.

    Examples
    --------
    >>> from ncsftc_control.loop.metrics import default_tracking_tol
    >>> default_tracking_tol([1.0, 0.0], [1.0, 2.0])
    array([0.1 , 0.02])
    """
    amp = np.array([np.nan if a is None else a for a in amplitudes], dtype=float)
    ranges = np.asarray(ranges, dtype=float)
    if ranges.shape != amp.shape:
        raise ValueError(f"ranges must have shape {amp.shape} (one per output); "
                         f"received {ranges.shape}")
    fraction = as_scalar(fraction, 'fraction', positive=True)
    floor = as_scalar(floor, 'floor', nonnegative=True)
    return np.maximum(fraction * amp, floor * ranges)


def check_tracking_tol(tracking_tol, p, name='tracking_tol'):
    """Return a tracking tolerance as one absolute value per output.

    Parameters
    ----------
    tracking_tol : float or array_like, shape (p,)
        A scalar (every output) or one value per output, finite and > 0, in
        the outputs' units.
    p : int
        Number of outputs.
    name : str, optional
        Argument name used in the error messages.

    Returns
    -------
    ndarray, shape (p,)
        The tolerances.

    Raises
    ------
    TypeError
        If `tracking_tol` is not a real number or vector.
    ValueError
        If it is not finite and > 0, or not of length `p`.
    """
    if np.ndim(tracking_tol) == 0:
        if isinstance(tracking_tol, np.generic):
            tracking_tol = tracking_tol.item()
        return np.full(p, as_scalar(tracking_tol, name, positive=True))
    if np.ndim(tracking_tol) != 1:
        raise ValueError(f"{name} must be a scalar or a 1-D sequence of {p} "
                         f"values (one per output); received shape "
                         f"{np.shape(tracking_tol)}")
    tol = as_vector(tracking_tol, name)
    if tol.size != p:
        raise ValueError(f"{name} must be a scalar or give {p} values (one per "
                         f"output); received {tol.size}")
    if not np.all(tol > 0):
        raise ValueError(f"{name} must be > 0; received {tol.tolist()}")
    return tol


def tracks(rms, tolerance, diverged=False):
    """Whether a run tracks: every output's steady RMS within its tolerance.

    Parameters
    ----------
    rms : sequence of float or None
        Steady tracking RMS per output (None or NaN: not measured).
    tolerance : array_like, shape (p,)
        Tolerance per output (NaN: never met).
    diverged : bool, optional
        A diverged run never tracks.

    Returns
    -------
    bool
        True iff the run did not diverge and ``rms[i] <= tolerance[i]`` for
        every output (a run exactly at its tolerance tracks; a NaN RMS or
        tolerance does not).

    Examples
    --------
    >>> from ncsftc_control.loop.metrics import tracks
    >>> tracks([0.01, 0.1], [0.1, 0.1]), tracks([0.01, 0.2], [0.1, 0.1])
    (True, False)
    """
    if diverged:
        return False
    rms = np.array([np.nan if v is None else v for v in rms], dtype=float)
    tol = np.asarray(tolerance, dtype=float)
    if tol.shape != rms.shape:
        raise ValueError(f"tolerance must have shape {rms.shape} (one per "
                         f"output); received {tol.shape}")
    return bool(np.all(rms <= tol))


def run_tracking(metrics, t, yd, ranges, diverged, tracking_tol=None, *,
                 amplitudes=None):
    """The tracking decision of one run, from its metric dict.

    Parameters
    ----------
    metrics : dict
        The run's :func:`~ncsftc_control.loop.simulation.compute_metrics`
        (its ``track_rms_*`` lists; the steady one is :func:`steady_rms_key`).
    t : ndarray, shape (N,)
        The run's times (s).
    yd : ndarray, shape (p, N)
        Its references.
    ranges : array_like, shape (p,)
        The outputs' ranges over the unit box of states (the floor of
        :func:`default_tracking_tol`).
    diverged : bool
        Whether the run diverged (it then never tracks; with the default
        tolerance, its tolerance is NaN: not judged).
    tracking_tol : float or array_like, optional
        Absolute tolerance (:func:`check_tracking_tol`); default
        :func:`default_tracking_tol` of the references over the window.
    amplitudes : sequence of float or None, optional
        The references' amplitudes over the steady window, when known
        (:meth:`~ncsftc_control.loop.streaming.StreamingMetrics.amplitudes`); default
        :func:`reference_amplitudes` of `t` and `yd` (which may then be
        None).

    Returns
    -------
    dict
        ``tracking`` (bool) and ``tracking_tol`` (list of float, one per
        output).

    Raises
    ------
    ValueError
        If `metrics` holds no tracking RMS.
    """
    key = steady_rms_key(metrics)
    if key is None:
        raise ValueError("metrics must hold a tracking RMS ('track_rms_{t0}_{t1}'); "
                         f"received the keys {sorted(metrics)}")
    rms = list(metrics[key])
    if tracking_tol is not None:
        tol = check_tracking_tol(tracking_tol, len(rms))
    elif diverged:
        tol = np.full(len(rms), np.nan)
    else:
        if amplitudes is None:
            amplitudes = reference_amplitudes(t, yd, rms_key_window(key))
        tol = default_tracking_tol(amplitudes, ranges)
    return {'tracking': tracks(rms, tol, diverged),
            'tracking_tol': [float(v) for v in tol]}
