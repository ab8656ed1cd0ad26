# _lags.py - the lag of a packet on the simulation grid, and who wins within a step
r"""The lag of a packet on the grid of :class:`~ncsftc_control.network.NetworkChannel`.

A packet with delay :math:`\tau` arrives after
:math:`\ell = \max(1, \lceil \tau/dt - 10^{-9}\rceil)` grid steps, unless
:math:`\ell` exceeds the buffer horizon.  :class:`_LagCDF` is the CDF of
:math:`\ell`; :class:`_Order` the probability that a packet is the last of
those arriving in one step (protocol ``'last'``).  Both are used by
:mod:`~ncsftc_control.analysis.agechain`.
"""

import math

import numpy as np

from ..network.distributions import ConstantDelay, Empirical

#: The channel's lag rule: ``max(1, ceil(tau / dt - _LAG_EPS))``.
_LAG_EPS = 1e-9
#: Cells per grid step for the within-step arrival ordering ('last').
_ORDER_CELLS = 256


def _atoms(delay):
    """The atoms of a purely discrete delay (Empirical, ConstantDelay) or None."""
    if isinstance(delay, Empirical):
        return np.asarray(delay.samples, dtype=float)
    if isinstance(delay, ConstantDelay):
        return np.array([delay.value])
    return None


class _LagCDF:
    """F(q) = P(lag <= min(q, maxlag)) on integer steps q (0 for q <= 0)."""

    def __init__(self, delay, dt, N, h, max_age):
        self.delay, self.dt = delay, dt
        if max_age is None:   # NetworkChannel's default buffer horizon
            max_age = min(delay.quantile(1 - 1e-7), 60.0) + h
        kbuf = max(1, int(math.ceil(max_age / h - 1e-9)))
        self.maxlag = kbuf * N
        atoms = _atoms(delay)
        if atoms is not None:
            lags = np.maximum(1, np.ceil(atoms / dt - _LAG_EPS)).astype(np.int64)
            self.atom_lags = lags
            self.atoms = atoms
            self._sorted = np.sort(lags)
        else:
            self.atom_lags = self.atoms = None
            try:
                delay.cdf(0.0)
            except NotImplementedError:
                raise TypeError(f"network.delay must define cdf(t); received "
                                f"{type(delay).__name__} without one") from None

    def __call__(self, q):
        q = np.minimum(np.asarray(q, dtype=np.int64), self.maxlag)
        if self.atoms is not None:
            out = np.searchsorted(self._sorted, q, side='right') / self._sorted.size
        else:
            out = np.asarray(self.delay.cdf((q + _LAG_EPS) * self.dt),
                             dtype=float)
        return np.where(q >= 1, out, 0.0)


class _Order:
    """P(packet i arrives last in the step | the lags of the arrivals)."""

    def __init__(self, F, delay, dt):
        self.F, self.delay, self.dt = F, delay, dt
        self.cache = {}
        if F.atoms is not None:
            lag = F.atom_lags
            off = np.round((F.atoms - (lag - 1) * dt) / dt, 9)
            self.offsets = {int(x): off[lag == x] for x in np.unique(lag)}
        else:
            self.v = np.linspace(0.0, dt, _ORDER_CELLS + 1)

    def _grid(self, x):
        lo, hi = self.F(x - 1), self.F(x)      # F(0) = 0
        t = (x - 1 + _LAG_EPS) * self.dt + self.v
        G = np.asarray(self.delay.cdf(t), dtype=float) - lo
        return np.clip(G / (hi - lo), 0.0, 1.0)

    def __call__(self, lags):
        """Probabilities (same order as `lags`, a sorted tuple of ages)."""
        if len(lags) == 1:
            return (1.0,)
        if lags in self.cache:
            return self.cache[lags]
        if self.F.atoms is not None:
            out = self._discrete(lags)
        else:
            out = self._continuous(lags)
        out = tuple(float(p) for p in np.asarray(out) / np.sum(out))
        self.cache[lags] = out
        return out

    def _continuous(self, lags):
        G = np.array([self._grid(x) for x in lags])         # (n, M+1)
        g0, dg = G[:, :-1], np.diff(G, axis=1)
        out = []
        for i in range(len(lags)):
            coef = [np.ones(g0.shape[1])]                    # poly in t
            for j in range(len(lags)):
                if j == i:
                    continue
                new = [g0[j] * coef[0]]
                for k in range(1, len(coef)):
                    new.append(g0[j] * coef[k] + dg[j] * coef[k - 1])
                new.append(dg[j] * coef[-1])
                coef = new
            integral = sum(c / (k + 1) for k, c in enumerate(coef))
            out.append(float(np.sum(dg[i] * integral)))
        return out

    def _discrete(self, lags):
        out = []
        for i, xi in enumerate(lags):
            vi = self.offsets[xi]
            prob = np.full(vi.size, 1.0 / vi.size)
            for j, xj in enumerate(lags):
                if j == i:
                    continue
                vj = np.sort(self.offsets[xj])
                # the newer packet (smaller age) wins exact ties
                side = 'right' if xj > xi else 'left'
                prob = prob * np.searchsorted(vj, vi, side=side) / vj.size
            out.append(float(prob.sum()))
        return out
