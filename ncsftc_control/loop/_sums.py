# _sums.py - the kernels of the run metrics: sums in numpy's order, settling detectors
"""Kernels shared by the metrics on stored arrays and the streamed metrics.

:mod:`~ncsftc_control.loop.metrics` (a run's stored samples, fed as one
block) and :class:`~ncsftc_control.loop.streaming.StreamingMetrics` (blocks
of samples as a batch runs) compute every metric with these kernels, so the
two agree bit for bit: the sums over samples in the order numpy's reduction
of ``x[:, sel]`` uses, and the settling detector of a fault estimate.
"""

import numpy as np

#: Leaf length of numpy's pairwise summation (``PW_BLOCKSIZE``).
_PW_BLOCK = 128


def _pairwise_plan(n):
    """Leaves of numpy's pairwise sum of `n` terms, in order.

    Returns a list of ``(length, merges)``: after leaf ``i`` (its terms
    summed with eight interleaved accumulators, as numpy's leaf does), the
    top `merges` pairs of the stack of partial sums are added (left +
    right), which is numpy's recursion ``sum(a[:n2]) + sum(a[n2:])`` with
    ``n2 = n // 2`` rounded down to a multiple of 8.
    """
    plan = []

    def split(n):
        if n <= _PW_BLOCK:
            plan.append([n, 0])
            return
        n2 = n // 2
        n2 -= n2 % 8
        split(n2)
        split(n - n2)
        plan[-1][1] += 1

    if n > 0:
        split(n)
    return [tuple(p) for p in plan]


def _leaf_sum(x):
    """Sum over axis 0 of at most 128 terms, as numpy's pairwise leaf."""
    n = x.shape[0]
    if n < 8:
        res = np.full(x.shape[1:], -0.0)
        for i in range(n):
            res = res + x[i]
        return res
    r = x[:8].copy()
    m = n - n % 8
    for i in range(8, m, 8):
        r += x[i:i + 8]
    res = ((r[0] + r[1]) + (r[2] + r[3])) + ((r[4] + r[5]) + (r[6] + r[7]))
    for i in range(m, n):
        res = res + x[i]
    return res


def _sample_sum(x):
    """Sum over the samples (last axis) of a window ``x`` of shape (signals, n).

    In the order the metrics have always summed ``x[:, sel]``: numpy's
    pairwise summation along the samples for one signal, the running sum in
    sample order for several (numpy then adds sample after sample, the
    signals side by side).  :class:`_PairwiseSum` streams the same order.
    """
    x = np.asarray(x, dtype=float)
    if x.shape[0] == 1:
        return np.add.reduce(np.ascontiguousarray(x), axis=-1)
    return np.add.reduce(np.asfortranarray(x), axis=-1)


def _window_mean(x):
    """Mean over the samples (last axis) of a window (signals, n), :func:`_sample_sum` order."""
    return _sample_sum(x) / x.shape[-1]


class _PairwiseSum:
    """The sum over `n` samples fed in blocks, in :func:`_sample_sum`'s order.

    ``shape`` is that of one sample, (signals, runs).  With several signals
    the order is the running sum in sample order (a block continues it);
    with one, numpy's pairwise order: fed all at once, numpy's own
    reduction; fed in blocks, the leaves and merges of
    :func:`_pairwise_plan` reproduce it bit for bit.
    """

    def __init__(self, n, shape):
        self.n, self.shape = int(n), tuple(shape)
        self.sequential = self.shape[0] > 1
        self.running = None
        self.plan = _pairwise_plan(self.n)
        self.fed = 0
        self.leaf = 0
        self.buf = np.empty((min(self.n, _PW_BLOCK),) + self.shape)
        self.fill = 0
        self.stack = []

    def add(self, x):
        """Feed the next terms, shape (k,) + shape."""
        k = x.shape[0]
        if k == 0:
            return
        if self.sequential:
            # sample after sample: numpy's reduction over the leading axis
            # adds the samples in order, the signals side by side
            if self.running is not None:
                x = np.concatenate([self.running[None], x])
            self.running = np.add.reduce(x, axis=0)
            self.fed += k
            return
        if self.fed == 0 and k == self.n:
            # every term at once: numpy's pairwise reduction itself
            self.stack = [np.add.reduce(np.moveaxis(x, 0, -1).copy(), axis=-1)]
            self.fed, self.leaf = k, len(self.plan)
            return
        pos = 0
        while pos < k:
            length, merges = self.plan[self.leaf]
            take = min(length - self.fill, k - pos)
            self.buf[self.fill:self.fill + take] = x[pos:pos + take]
            self.fill += take
            pos += take
            if self.fill == length:
                self.stack.append(_leaf_sum(self.buf[:length]))
                for _ in range(merges):
                    right = self.stack.pop()
                    self.stack[-1] = self.stack[-1] + right
                self.fill = 0
                self.leaf += 1
        self.fed += k

    def total(self):
        """The sum (of the terms fed so far, if fewer than `n`)."""
        if self.sequential:
            return np.zeros(self.shape) if self.running is None else self.running
        if self.fed == self.n and self.n > 0:
            return self.stack[0]
        out = np.zeros(self.shape)
        for s in self.stack:
            out = out + s
        if self.fill:
            out = out + _leaf_sum(self.buf[:self.fill])
        return out


def _rms(sum_sq, count):
    """RMS from a sum of squares over `count` samples."""
    return np.sqrt(sum_sq / count)


class _SegmentSettling:
    """Settling of a fault estimate over one segment ``[tc, next)``, for R runs.

    The size ``D`` of the change (:func:`change_sizes`) is the largest
    ``|f - base|`` over the segment, known at its end; the settling time is
    from the last sample with ``not |fhat - f| <= tol * D``.  As samples
    arrive, each run keeps the samples that can still be that last one: the
    errors above ``tol`` times the size so far that no later error reaches
    (the size only grows, so the others never matter).
    """

    def __init__(self, t, tc, i0, i1, tol, runs):
        self.t, self.tc, self.i0, self.i1 = t, float(tc), int(i0), int(i1)
        self.tol = tol
        self.base = np.zeros(runs)
        self.size = np.full(runs, -np.inf)
        self.cand_val = np.empty((runs, 0))
        self.cand_idx = np.empty((runs, 0), dtype=np.int64)

    def add(self, k0, f, fhat, valid):
        """Feed samples ``k0 ..`` (f, fhat of shape (k, R); valid (k, R))."""
        k = f.shape[0]
        if self.i0 > 0 and k0 <= self.i0 - 1 < k0 + k:
            self.base = f[self.i0 - 1 - k0].copy()
        a, b = max(self.i0, k0), min(self.i1, k0 + k)
        if a >= b:
            return
        fs, es, ok = f[a - k0:b - k0], None, valid[a - k0:b - k0]
        dev = np.where(ok, np.abs(fs - self.base), -np.inf)
        self.size = np.maximum(self.size, np.max(dev, axis=0))
        es = np.abs(fhat[a - k0:b - k0] - fs)
        es = np.where(np.isnan(es), np.inf, es)       # not <= the band: outside
        es = np.where(ok, es, -np.inf)
        vals = np.concatenate([self.cand_val, es.T], axis=1)
        idx = np.concatenate([self.cand_idx, np.broadcast_to(
            np.arange(a, b), es.T.shape)], axis=1)
        later = np.maximum.accumulate(vals[:, ::-1], axis=1)[:, ::-1]
        later = np.concatenate([later[:, 1:], np.full((vals.shape[0], 1),
                                                      -np.inf)], axis=1)
        with np.errstate(invalid='ignore'):
            keep = (vals > later) & (vals > (self.tol * self.size)[:, None])
        count = keep.sum(axis=1)
        width = int(count.max()) if count.size else 0
        order = np.argsort(~keep, axis=1, kind='stable')[:, :width]
        self.cand_val = np.take_along_axis(vals, order, axis=1)
        self.cand_idx = np.take_along_axis(idx, order, axis=1)
        pad = np.arange(width)[None, :] >= count[:, None]
        self.cand_val[pad] = -np.inf

    def result(self, j, end):
        """Settling time of run `j` whose samples end before index `end` (or None)."""
        last = min(self.i1, end) - 1
        if last < self.i0:
            return None
        size = self.size[j]
        if not size != 0 or np.isnan(size):
            return None
        with np.errstate(invalid='ignore'):
            out = self.cand_idx[j][self.cand_val[j] > self.tol * size]
        if out.size == 0:
            return 0.0
        if out[-1] == last:
            return None
        return float(self.t[out[-1] + 1] - self.tc)

    def change_size(self, j, end):
        """The size of the change for run `j` (0 without a sample)."""
        if min(self.i1, end) <= self.i0:
            return 0.0
        return float(self.size[j])


def _segment_bounds(t, tc, nxt):
    """Sample indices ``[i0, i1)`` of the segment ``tc <= t < nxt``."""
    i0 = int(np.searchsorted(t, tc, side='left'))
    i1 = int(np.searchsorted(t, nxt, side='left')) if np.isfinite(nxt) else t.size
    return i0, max(i0, i1)
