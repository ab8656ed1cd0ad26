"""The packet channel at its boundaries: exact ties and the buffer horizon.

Delays are drawn from an empirical distribution on the grid (multiples of
``dt = 0.25 s``, exact in binary floating point), so that

* several packets arrive at the same step, some at exactly the same time
  (under ``'last'`` the later-sent packet wins an exact tie);
* some delays are exactly the buffer horizon ``K h`` (kept: a packet is
  discarded only when its lag exceeds ``K N`` steps) and some are one step
  beyond it (discarded);
* some delays are exactly a whole number of steps (the lag is that number,
  not one more).

Reference: a packet-by-packet actuator written here as a plain loop over
packets and steps, from the rules above (lag = max(1, ceil(tau / dt)) for
delays on the grid), independent of the vectorised schedule.
"""

import math

import numpy as np
import pytest

from ncsftc_control.network import BernoulliLoss, Empirical, NetworkChannel

DT = 0.25


def reference_schedule(tau, lost, protocol, N, K, nsteps):
    """Packet applied at each step (-1: hold), one packet and one step at a time."""
    arrivals = {}
    for i, d in enumerate(tau):
        steps = d / DT
        assert steps == round(steps)          # the delays are on the grid
        lag = max(1, int(round(steps)))
        if lost[i] or lag > K * N:
            continue
        arrivals.setdefault(i * N + lag, []).append((i * N * DT + d, i))
    applied = np.full(nsteps, -1)
    current = -1
    for k in range(nsteps):
        if k not in arrivals:
            continue
        if protocol == 'newest':
            best = max(i for _, i in arrivals[k])
            if best > current:
                applied[k] = current = best
        else:
            # the latest timestamp + delay; an exact tie goes to the later packet
            applied[k] = current = max(arrivals[k])[1]
    return applied


@pytest.mark.parametrize('protocol', ['newest', 'last'])
@pytest.mark.parametrize('N,K,seed', [(1, 3, 0), (2, 3, 1), (2, 2, 2), (4, 2, 3)])
@pytest.mark.parametrize('loss', [None, 0.2])
def test_schedule_at_ties_and_horizon(protocol, N, K, seed, loss):
    h = N * DT
    horizon = K * N                           # steps
    # delays 0, 1 .. horizon + 1 steps: ties, whole steps, the horizon and beyond
    grid = DT * np.arange(0, horizon + 2)
    ch = NetworkChannel(Empirical(grid), BernoulliLoss(loss) if loss else None,
                        protocol, h=h, dt=DT, seed=seed, run=0, max_age=K * h)
    assert ch.K == K
    nsteps = 400
    npk = (nsteps - 1) // N + 1
    tau = ch.delays(npk)
    lost = ch.loss.lost(seed, 0, npk)
    ref = reference_schedule(tau, lost, protocol, N, K, nsteps)
    sched = ch.schedule(nsteps)
    np.testing.assert_array_equal(sched, ref)
    # the cases the test is about did occur
    lag = np.maximum(1, np.round(tau / DT)).astype(int)
    kept = ~np.asarray(lost, dtype=bool)
    assert np.any(kept & (lag == horizon)) and np.any(kept & (lag == horizon + 1))
    arrive = np.arange(npk) * N + lag
    ok = kept & (lag <= horizon)
    exact = np.arange(npk) * N * DT + tau
    pairs = [(a, e) for a, e in zip(arrive[ok], exact[ok], strict=True)]
    assert len(pairs) > len(set(pairs)), "no exact tie in arrival time occurred"


def test_delay_exactly_at_the_horizon_is_kept():
    # one packet per step (N = 1), K = 3: a constant delay of exactly 3 steps
    # is applied 3 steps after sending; 3 steps + dt/2 would be discarded
    for d, first in [(3 * DT, 3), (3.5 * DT, -1)]:
        ch = NetworkChannel(Empirical([d]), None, 'newest', h=DT, dt=DT, seed=0,
                            run=0, max_age=3 * DT)
        sched = ch.schedule(20)
        k = int(np.flatnonzero(sched >= 0)[0]) if np.any(sched >= 0) else -1
        assert k == first
        if first >= 0:
            # packet i applied at step i + 3 (lag ceil(d / dt) = 3)
            np.testing.assert_array_equal(sched[3:], np.arange(17))
            assert math.ceil(d / DT) == 3
