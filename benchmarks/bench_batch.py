"""Benchmark: batched engine vs interconnect, and 1000-run Monte Carlo wall times.

Run:  python benchmarks/bench_batch.py [--runs 1000] [--json results.json]

1. Per-run speed of :func:`simulate_batch` against the interconnect path
   (:func:`simulate_interconnect`) on the 100-s ``case2-disturbed`` loop,
   sampled at dt = 0.01 s (the interconnect run is timed over a shorter
   horizon and scaled per simulated second).
2. ``--runs`` full-length 100-s ``case2-disturbed`` runs (disturbance and
   noise seeded per run) through :func:`run_monte_carlo`, in-process, over
   the mean-value filter, over the exponential channel (the loop designed on
   the filter: runs diverge and stop early) and over the exponential channel
   with the loop designed for the channel's effective delay.

Gains: the toolbox's default design (:func:`default_gains`, the LMI design;
for the effective-delay model :func:`design_lmi`, with pole placement only as
a fallback if the LMI design fails).  One comparison study repeats the
effective-delay case with pole-placement gains.
"""

import argparse
import json
import os
import platform
import time
import warnings

import ncsftc_control as nc
from ncsftc_control.batch import simulate_batch, simulate_interconnect
from ncsftc_control.delaymodels import fit_effective_delay
from ncsftc_control.lmi import design_lmi
from ncsftc_control.montecarlo import Case, run_monte_carlo
from ncsftc_control.network import Exponential, NetworkSpec


def per_run_speed(model, gains, network, label, t_inter=10.0, batch_runs=256):
    t0 = time.perf_counter()
    ref = simulate_interconnect(model, gains=gains, network=network,
                                duration=t_inter)
    simulated = t_inter if ref['diverged_at'] is None else ref['diverged_at']
    inter = (time.perf_counter() - t0) / simulated      # s per simulated s
    t0 = time.perf_counter()
    res = simulate_batch(model, runs=batch_runs, gains=gains, network=network,
                         duration=100.0, store=(), metrics=True,
                         chunk_size=batch_runs)
    wall = time.perf_counter() - t0
    batch = wall / res.simulated_s.sum()
    return {'case': label, 'interconnect_s_per_run_100s': inter * 100,
            'batch_s_per_run_100s': batch * 100, 'speedup': inter / batch,
            'batch_runs': batch_runs,
            'batch_stable_fraction': res.stable_fraction}


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument('--runs', type=int, default=1000)
    parser.add_argument('--json')
    args = parser.parse_args(argv)
    warnings.simplefilter('ignore')
    robot = nc.single_link_robot()
    gains = nc.default_gains(robot)
    eff = fit_effective_delay(NetworkSpec(Exponential(1.0)), duration=100.0,
                              runs=4)
    robot_eff = nc.single_link_robot(lam=eff.rate)
    try:
        gains_eff, eff_method = design_lmi(robot_eff), 'lmi'
    except Exception as exc:  # infeasible or solver failure
        print(f'LMI design failed for the effective-delay model ({exc}); '
              'pole placement used')
        gains_eff, eff_method = nc.design_pole_placement(robot_eff), 'pole placement'
    gains_eff_pp = nc.design_pole_placement(robot_eff)
    exp1 = NetworkSpec(Exponential(1.0), protocol='newest')
    out = {'machine': {'cpus': os.cpu_count(), 'python': platform.python_version(),
                       'processor': platform.processor() or platform.machine()},
           'gains': gains.method, 'effective_design': eff_method,
           'effective_rate': eff.rate, 'speed': [], 'monte_carlo': []}
    out['speed'].append(per_run_speed(robot, gains, None, 'mean filter'))
    out['speed'].append(per_run_speed(robot_eff, gains_eff, exp1,
                                      'exp channel, effective-delay design'))
    for s in out['speed']:
        print(f"{s['case']}: interconnect {s['interconnect_s_per_run_100s']:.2f} s/run, "
              f"batch {s['batch_s_per_run_100s'] * 1e3:.2f} ms/run, "
              f"speedup {s['speedup']:.0f}x")
    studies = [
        ('mean filter', Case('mean', network=None, gains=gains, model=robot)),
        ('exp channel (newest), filter design',
         Case('exp', network=exp1, gains=gains, model=robot)),
        ('exp channel (newest), effective-delay design',
         Case('exp-eff', network=exp1, gains=gains_eff, model=robot_eff)),
        ('exp channel (newest), effective-delay design, pole placement',
         Case('exp-eff-pp', network=exp1, gains=gains_eff_pp, model=robot_eff)),
    ]
    for label, case in studies:
        t0 = time.perf_counter()
        res = run_monte_carlo([case], runs=args.runs, seed=0, duration=100.0,
                              progress=False, chunk_size=250)
        wall = time.perf_counter() - t0
        row = {'case': label, 'runs': args.runs, 'wall_s': wall,
               'simulated_s': res.simulated_s,
               'full_length_s': 100.0 * args.runs,
               'stable_fraction': res.stable_fraction()}
        out['monte_carlo'].append(row)
        print(f"{label}: {args.runs} runs in {wall:.1f} s, simulated "
              f"{res.simulated_s:.0f} of {100.0 * args.runs:.0f} s, "
              f"stable fraction {row['stable_fraction']:.3f}")
    if args.json:
        with open(args.json, 'w', encoding='utf-8') as fh:
            json.dump(out, fh, indent=2)
    return out


if __name__ == '__main__':
    main()
