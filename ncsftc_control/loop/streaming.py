# streaming.py - the metrics of a batch of runs, computed as their samples arrive
"""The metrics of R runs computed as their samples arrive.

:class:`StreamingMetrics` gives each run the metric dict of
:func:`~ncsftc_control.loop.simulation.compute_metrics` from blocks of
samples, so a batch (:func:`~ncsftc_control.loop.batch.simulate_batch`, a
Monte Carlo study) keeps neither its trajectories nor memory that grows with
their length.  The definitions are those of
:mod:`~ncsftc_control.loop.metrics`; both use the kernels of
``loop/_sums.py``.
"""

import numpy as np

from .._validation import as_scalar
from ._sums import _PairwiseSum, _rms, _segment_bounds, _SegmentSettling, _window_mean
from .metrics import (
    SETTLE_TOL,
    _check_t,
    _check_window,
    default_final_window,
    default_rms_windows,
    rms_window_key,
    settling_per_change,
    steady_rms_key,
)

__all__ = ['StreamingMetrics']


class StreamingMetrics:
    """The metrics of R runs, computed as their samples arrive.

    The same metric dict as
    :func:`~ncsftc_control.loop.simulation.compute_metrics` of each run
    (truncated at its end), from blocks of samples fed in time order, so a
    batch of runs needs neither its trajectories nor memory that grows
    with their length.  Kept per run: the running sums of the RMS windows
    (in numpy's pairwise order), the running size of each fault change and
    the errors that can still end its settling, the peaks, and the last
    samples of ``|fhat - f|`` (the final-error window, a fixed fraction of
    the run).

    A run's metrics are those of its samples before its end (a diverged
    run: before its divergence step, at least 2).  They equal
    ``compute_metrics`` of the stored run bit for bit (the sums in the same
    order, :func:`_sample_sum`), except, for a model with one output, the
    RMS of a window that a run's end cuts: its sum is the pairwise sum of
    the whole window with the missing samples as zeros, which differs from
    numpy's pairwise sum of the shorter window in the last bits (a relative
    difference of order 1e-16 times the log of the window's length).

    Parameters
    ----------
    t : ndarray, shape (N,)
        Sample times (s), increasing.
    runs : int
        Number of runs R.
    shapes : tuple of int
        ``(p, l, m)``: outputs, fault channels and inputs.
    change_times : sequence of float
        Fault change times (the union over channels).
    changes_per_channel : sequence of sequence of float
        Each channel's change times.
    windows : sequence of (t0, t1), optional
        RMS windows; default
        :func:`default_rms_windows` of `duration` and `change_times`.
    duration : float, optional
        The runs' intended length (s), default ``t[-1] - t[0]``.
    final_window : float, optional
        Final-error window (s), default :func:`default_final_window` of
        `duration`.
    tol : float, optional
        Settling band (default :data:`SETTLE_TOL`).
    block : int, optional
        The largest number of samples fed at once (default 512).
    """

    def __init__(self, t, runs, shapes, change_times, changes_per_channel, *,
                 windows=None, duration=None, final_window=None,
                 tol=SETTLE_TOL, block=512):
        self.t = t = _check_t(t)
        self.R = as_scalar(runs, 'runs', integer=True, positive=True)
        self.p, self.l, self.m = (int(v) for v in shapes)
        self.changes = sorted(float(c) for c in change_times)
        self.duration = (float(t[-1] - t[0]) if duration is None
                         else as_scalar(duration, 'duration', positive=True))
        if windows is None:
            windows = default_rms_windows(self.duration, self.changes,
                                          start=float(t[0]))
        self.windows = [_check_window(w, f'windows[{k}]')
                        for k, w in enumerate(windows)]
        end_t = float(t[0]) + self.duration
        per_channel = [sorted(float(c) for c in ch if c <= end_t)
                       for ch in changes_per_channel]
        if len(per_channel) != self.l:
            raise ValueError(f"changes_per_channel must give {self.l} lists "
                             "(one per fault channel); received "
                             f"{len(per_channel)}")
        self.per_channel = per_channel
        self.final_window = (default_final_window(self.duration)
                             if final_window is None else
                             as_scalar(final_window, 'final_window',
                                       positive=True))
        tol = as_scalar(tol, 'tol', positive=True)
        self.block = as_scalar(block, 'block', integer=True, positive=True)
        R = self.R
        self.rms = []
        for t0, t1 in self.windows:
            a = int(np.searchsorted(t, t0, side='left'))
            b = int(np.searchsorted(t, t1, side='right'))
            self.rms.append((a, max(a, b), _PairwiseSum(max(0, b - a),
                                                        (self.p, R))))
        self.steady = None
        keys = [rms_window_key(w) for w in self.windows]
        if keys:
            skey = steady_rms_key(keys)
            self.steady = keys.index(skey)
            self.amp = np.full((self.p, R), -np.inf)
        self.settle = []
        for ch in per_channel:
            bounds = ch + [np.inf]
            self.settle.append([_SegmentSettling(t, tc, *_segment_bounds(
                t, tc, bounds[k + 1]), tol, R) for k, tc in enumerate(ch)])
        self.peak = np.full((self.m, R), -np.inf)
        # the final window: the last samples of |fhat - f| before each end
        ends = np.arange(1, t.size + 1)
        starts = np.searchsorted(t, t - self.final_window, side='left')
        self.final_len = int(np.max(ends - starts))
        self.ring = np.empty((self.final_len + self.block, self.l, R))
        self.final = np.full((self.l, R), np.nan)
        self.done = np.zeros(R, dtype=bool)
        self.fed = 0

    def update(self, k0, y, yd, f, fhat, u, end):
        """Feed the samples ``k0, k0 + 1, ...`` of every run.

        Parameters
        ----------
        k0 : int
            Index of the first sample (the samples so far, in order).
        y, yd, f, fhat, u : ndarray, shape (k, signals, R)
            The block's outputs, references, faults, estimates and inputs.
        end : ndarray of int, shape (R,)
            Each run's end: its samples from this index on are left out
            (``t.size`` for a run that has not ended).
        """
        k = y.shape[0]
        if k0 != self.fed or k > self.block:
            raise ValueError(f"samples must be fed in order, at most {self.block} "
                             f"at a time: expected k0={self.fed}; received "
                             f"k0={k0} and {k} samples")
        end = np.asarray(end, dtype=np.int64)
        idx = np.arange(k0, k0 + k)
        valid = idx[:, None] < end[None, :]                 # (k, R)
        v3 = valid[:, None, :]
        for w, (a, b, acc) in enumerate(self.rms):
            lo, hi = max(a, k0), min(b, k0 + k)
            if lo >= hi:
                continue
            e = y[lo - k0:hi - k0] - yd[lo - k0:hi - k0]
            acc.add(np.where(v3[lo - k0:hi - k0], e ** 2, 0.0))
            if w == self.steady:
                ref = np.where(v3[lo - k0:hi - k0], np.abs(yd[lo - k0:hi - k0]),
                               -np.inf)
                self.amp = np.maximum(self.amp, np.max(ref, axis=0))
        self.peak = np.maximum(self.peak, np.max(
            np.where(v3, np.abs(u), -np.inf), axis=0))
        for j, segs in enumerate(self.settle):
            for seg in segs:
                seg.add(k0, f[:, j], fhat[:, j], valid)
        cap = self.ring.shape[0]
        self.ring[idx % cap] = np.abs(fhat - f)
        self.fed = k0 + k
        closing = ~self.done & (end <= self.fed)
        for r in np.flatnonzero(closing):
            stop = int(end[r])
            start = int(np.searchsorted(self.t, self.t[stop - 1]
                                        - self.final_window, side='left'))
            rows = np.arange(start, stop) % cap
            self.final[:, r] = _window_mean(self.ring[rows, :, r].T)
        self.done |= closing

    def metrics(self, j, end, diverged):
        """The metric dict of run `j` (the keys of ``compute_metrics``).

        Parameters
        ----------
        j : int
            Run (column) index.
        end : int
            Its end (as given to :meth:`update`).
        diverged : bool
            Whether it diverged.

        Returns
        -------
        dict
            As :func:`~ncsftc_control.loop.simulation.compute_metrics`.
        """
        end = int(end)
        t_last = self.t[end - 1]
        per_channel = []
        for ch, segs in zip(self.per_channel, self.settle, strict=True):
            per_channel.append([seg.result(j, end) if tc <= t_last else None
                                for tc, seg in zip(ch, segs, strict=True)])
        out = {'fault_est_settle_s': settling_per_change(
            self.changes, self.per_channel, per_channel)}
        for c, settle in enumerate(per_channel):
            out[f'fault_est_settle_s_ch{c}'] = settle
        final = [float(v) for v in self.final[:, j]]
        out['fault_est_final_abs_err'] = final[0] if len(final) == 1 else final
        out['fault_est_final_abs_err_per_channel'] = final
        for win, (a, b, acc) in zip(self.windows, self.rms, strict=True):
            n = min(b, end) - a
            if n <= 0:
                out[rms_window_key(win)] = [None] * self.p
            else:
                out[rms_window_key(win)] = [
                    float(v) for v in _rms(acc.total()[:, j], n)]
        peaks = [float(v) for v in self.peak[:, j]]
        out['peak_u'] = float(np.max(self.peak[:, j]))
        out['peak_u_per_input'] = peaks
        out['diverged'] = bool(diverged)
        return out

    def amplitudes(self, j, end):
        """Reference amplitudes of run `j` over the steady window (:func:`reference_amplitudes`).

        Parameters
        ----------
        j : int
            Run (column) index.
        end : int
            Its end.

        Returns
        -------
        list of float or None
            One per output (None if the window holds no sample of the run).
        """
        a = self.rms[self.steady][0]
        if min(self.rms[self.steady][1], int(end)) <= a:
            return [None] * self.p
        return [float(v) for v in self.amp[:, j]]
