"""Benchmark: batched engine vs interconnect, and 1000-run Monte Carlo wall times.

Run:  python benchmarks/bench_batch.py [--runs 1000] [--json results.json]
            [--compare-to DIR] [--step-cost-only]

0. The marginal CPU time per run-step of the batch engine on the robot's
   sampled loop (R = 256 and 1024 runs, mean-value filter and Exp(1)
   channel), optionally beside another checkout of the package, and the
   floating-point operations a compiled loop would need per run-step.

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
import subprocess
import sys
import time
import warnings

import ncsftc_control as nc
from ncsftc_control.design.lmi import design_lmi
from ncsftc_control.loop.batch import simulate_batch, simulate_interconnect
from ncsftc_control.loop.montecarlo import Case, run_monte_carlo
from ncsftc_control.network import Exponential, NetworkSpec
from ncsftc_control.network.delaymodels import fit_effective_delay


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


#: The marginal-cost measurement, run in a subprocess so that another
#: checkout of the package (``--compare-to``) can be measured the same way.
_STEP_COST = r"""
import json, sys, time, warnings
warnings.simplefilter('ignore')
import ncsftc_control as nc
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.network import NetworkSpec
from ncsftc_control.network import Exponential
out = []
for R in (256, 1024):
    # the channel case: Exp(8) delays and a design for lam = 8, stable, so
    # every run lasts the whole horizon in both versions
    for label, lam, net in (('mean filter', 1.0, None),
                            ('Exp(8) channel', 8.0,
                             NetworkSpec(Exponential(8.0)))):
        robot = nc.single_link_robot(lam=lam)
        gains = nc.design_pole_placement(robot)
        def cpu(duration):
            best = float('inf')
            for _ in range(3):
                t0 = time.process_time()
                simulate_batch(robot, runs=R, gains=gains, network=net,
                               duration=duration, store=(), metrics=False,
                               chunk_size=R)
                best = min(best, time.process_time() - t0)
            return best
        a, b = cpu(5.0), cpu(25.0)
        out.append({'runs': R, 'network': label,
                    'us_per_run_step': (b - a) / (R * 2000) * 1e6})
print(json.dumps(out))
"""


def step_cost(checkout=None):
    """Marginal CPU time per run-step of the batch engine (setup excluded).

    The difference of a 25-s and a 5-s batch (best of 3, CPU time, so other
    processes on the machine matter less) over 2000 steps; `checkout` runs
    the same measurement on another copy of the package (an earlier
    version, ``git worktree add DIR COMMIT``).
    """
    env = dict(os.environ)
    if checkout:
        env['PYTHONPATH'] = checkout
    res = subprocess.run([sys.executable, '-c', _STEP_COST], env=env,
                         capture_output=True, text=True, check=True)
    return json.loads(res.stdout.strip().splitlines()[-1])


def compiled_estimate(model):
    """Floating-point operations per run-step of the standard sampled loop.

    Counted from the blocks' matrix products (RK4: four right-hand sides
    for the plant and the observer; a multiply-add is two operations) plus
    the nonlinear term's evaluations; a compiled scalar loop doing these at
    1-2 GFLOP/s bounds what compilation could reach.
    """
    n, m, p, l = model.n, model.m, model.p, model.l
    nb = n + m
    plant = 4 * 2 * (n * n + n * (m + l)) + 4 * 3 * n      # rk4 stages, combos
    observer = 2 * (p * nb + nb * nb + nb * (m + l + p)) \
        + 4 * 2 * nb * nb + 4 * 3 * nb
    law = 2 * m * (nb + l + 2 * p + 2) + 2 * l * p
    flops = plant + observer + law + 2 * m
    return {'flops_per_run_step': flops, 'g_evaluations_per_run_step': 8,
            'compiled_us_per_run_step_at_1_gflops': flops / 1e3,
            'compiled_us_per_run_step_at_2_gflops': flops / 2e3}


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument('--runs', type=int, default=1000)
    parser.add_argument('--json')
    parser.add_argument('--compare-to', metavar='DIR',
                        help='another checkout of the package to measure the '
                             'per-step cost of (e.g. an earlier version)')
    parser.add_argument('--step-cost-only', action='store_true')
    args = parser.parse_args(argv)
    warnings.simplefilter('ignore')
    cost = {'this': step_cost()}
    if args.compare_to:
        cost['compared'] = step_cost(args.compare_to)
    cost['compiled_estimate'] = compiled_estimate(nc.single_link_robot())
    for key in ('this', 'compared'):
        for row in cost.get(key, []):
            print(f"{key}: R = {row['runs']}, {row['network']}: "
                  f"{row['us_per_run_step']:.3f} us per run-step (CPU)")
    print('compiled loop estimate:', cost['compiled_estimate'])
    if args.step_cost_only:
        return cost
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
           'effective_rate': eff.rate, 'speed': [], 'monte_carlo': [],
           'step_cost': cost}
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
