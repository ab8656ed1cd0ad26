"""Time the allocation: OSQP per sample (warm start) and the exact batched method.

Run by hand: ``python benchmarks/bench_allocation.py``.  For m = 2 ... 8
actuators and nv = min(m - 1, 4) virtual controls, a random effectiveness
matrix, limits |u| <= 1 and a rate limit; the virtual control follows a slow
sinusoid plus noise (as in a loop: consecutive samples are close, so the warm
start helps) and the estimated loss changes every 100 samples (a P update).
Reports the median and 90th percentile of one block evaluation (QP terms,
OSQP update, solve, clip: what the loop pays per sample), the median of
OSQP's own solve + update time, and the batched exact method's time per run
(R = 1000 random, heavily constrained problems: the worst case, where many
runs need the enumeration or BVLS fallback).
"""

import os
import time

import numpy as np

from ncsftc_control.actuators import ActuatorLimits
from ncsftc_control.actuators.allocation import create_allocation_iosystem


def bench_osqp(m, samples=2000, seed=0):
    rng = np.random.default_rng(seed)
    nv = min(m - 1, 4) if m > 1 else 1
    B = rng.standard_normal((nv, m))
    lim = ActuatorLimits(m, umax=1.0, rate=20.0)
    alloc = create_allocation_iosystem(B, limits=lim, eps=1e-3, dt=0.01,
                                       effectiveness='input', virtual_input=True)
    par = alloc.params
    x = np.zeros(m)
    times = np.empty(samples)
    solver_times = np.empty(samples)
    khat = np.zeros(m)
    for k in range(samples):
        if k % 100 == 0:
            khat = rng.uniform(0, 0.6, m) * (rng.random(m) < 0.3)
        v = 1.5 * np.sin(0.01 * k + np.arange(nv)) + 0.05 * rng.standard_normal(nv)
        u = np.concatenate([v, khat])
        t0 = time.perf_counter()
        x = alloc.updfcn(k * 0.01, x, u, par)
        times[k] = time.perf_counter() - t0
        info = alloc._osqp.last_info
        solver_times[k] = info.solve_time + getattr(info, 'update_time', 0.0)
    st = alloc.allocation_stats
    return (np.median(times[100:]) * 1e6, np.percentile(times[100:], 90) * 1e6, st,
            np.median(solver_times[100:]) * 1e6)


def bench_batched(m, R=1000, reps=20, seed=0):
    rng = np.random.default_rng(seed)
    nv = min(m - 1, 4) if m > 1 else 1
    B = rng.standard_normal((nv, m))
    lim = ActuatorLimits(m, umax=1.0, rate=20.0)
    alloc = create_allocation_iosystem(B, limits=lim, eps=1e-3, dt=0.01,
                                       effectiveness='input', virtual_input=True)
    par = alloc.params
    X = np.zeros((m, R))
    t = []
    for k in range(reps):
        v = 1.5 * np.sin(0.01 * k + np.arange(nv))[:, None] + 0.3 * rng.standard_normal((nv, R))
        khat = rng.uniform(0, 0.6, (m, R)) * (rng.random((m, R)) < 0.3)
        t0 = time.perf_counter()
        X = alloc.updfcn(k * 0.01, X, np.vstack([v, khat]), par)
        t.append(time.perf_counter() - t0)
    return np.median(t) / R * 1e6, np.median(t) * 1e3


if __name__ == '__main__':
    print(f"load average at start: {os.getloadavg()}")
    print("m  block median (us)  block p90 (us)  OSQP solve+update median (us)  "
          "fallbacks  batched per run (us)")
    for m in (2, 3, 4, 6, 8):
        med, p90, st, solver = bench_osqp(m)
        per_run, _ = bench_batched(m)
        print(f"{m}  {med:17.1f}  {p90:14.1f}  {solver:29.1f}  {st.fallbacks:9d}  "
              f"{per_run:20.2f}")
    print(f"load average at end: {os.getloadavg()}")
