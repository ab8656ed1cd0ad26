"""The compiled engine against the numpy engine: per run-step, Monte Carlo, continuous time.

Run by hand (never in the test suite)::

    python benchmarks/bench_compiled.py [--quick] [--skip-mc] [--skip-ct]

Every number is measured in this run, both engines side by side, on one
thread (BLAS limited to one thread; the kernel is single-threaded):

1. CPU time per run-step of ``simulate_batch`` (robot, pole-placement gains,
   ``case2-disturbed``, metrics streamed, nothing stored) at R = 1, 16, 256
   and 1024 runs: the marginal cost, a long batch minus a short one (best of
   3), so setup and compilation are excluded; at R = 1 it is the fixed cost
   per step.
2. 1000 runs x 100 s Monte Carlo (``run_monte_carlo``, ``grid()`` with the
   robot), 2 worker processes: wall time of a fresh process (import, kernel
   loaded from the disk cache, which a first process fills), both engines.
3. ``nc.simulate`` of the robot's 100-s Case 1 run in continuous time
   (designed gains): engine ``'fast'``, ``'compiled'`` and the one-matrix
   hand-fused right-hand side of ``bench_interconnect.py``, the same pieces
   and solver settings; error against the hand-fused loop at DOP853 rtol 1e-12.

The load average is printed before and after each part.
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time

for _var in ('OMP_NUM_THREADS', 'OPENBLAS_NUM_THREADS', 'MKL_NUM_THREADS'):
    os.environ[_var] = '1'

import numpy as np  # noqa: E402

import ncsftc_control as nc  # noqa: E402
from ncsftc_control.loop.batch import simulate_batch  # noqa: E402

HERE = os.path.dirname(os.path.abspath(__file__))
ROOT = os.path.dirname(HERE)

MC_CHILD = textwrap.dedent("""
    import json, os, sys, time, warnings
    warnings.simplefilter('ignore')
    t0 = time.perf_counter()
    import ncsftc_control as nc
    from ncsftc_control.loop.montecarlo import grid, run_monte_carlo
    runs, duration, engine = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
    cases = grid(model=nc.single_link_robot())
    load0 = os.getloadavg()[0]
    w0 = time.perf_counter()
    res = run_monte_carlo(cases, runs=runs, duration=duration, progress=False,
                          workers=2, engine=engine)
    print(json.dumps({'wall_s': time.perf_counter() - w0,
                      'with_import_s': time.perf_counter() - t0,
                      'load_before': load0, 'load_after': os.getloadavg()[0],
                      'runs': len(res.per_run)}))
""")


def load():
    return os.getloadavg()[0]


def step_cost(robot, gains, R, engine, d_short, d_long, repeat=3):
    """Marginal CPU time per run-step (us): a long batch minus a short one."""
    kw = dict(runs=R, gains=gains, store=(), chunk_size=R, engine=engine)
    simulate_batch(robot, duration=d_short, **kw)          # compile / warm up
    cost = []
    for _ in range(repeat):
        c0 = time.process_time()
        simulate_batch(robot, duration=d_short, **kw)
        c1 = time.process_time()
        simulate_batch(robot, duration=d_long, **kw)
        c2 = time.process_time()
        cost.append(((c2 - c1) - (c1 - c0)) / (R * (d_long - d_short) / 0.01))
    return 1e6 * min(cost)


def part_steps(args):
    robot = nc.single_link_robot()
    gains = nc.design_pole_placement(robot)
    d_short, d_long = (2.0, 6.0) if args.quick else (5.0, 25.0)
    print(f"## per run-step, one thread (load {load():.2f})\n")
    print('| R | numpy (us per run-step) | compiled (us per run-step) | ratio |')
    print('|---|---|---|---|')
    out = {}
    for R in (1, 16, 256, 1024):
        a = step_cost(robot, gains, R, 'numpy', d_short, d_long)
        b = step_cost(robot, gains, R, 'compiled', d_short, d_long)
        out[R] = (a, b)
        print(f'| {R} | {a:.3f} | {b:.3f} | {a / b:.1f}x |', flush=True)
    print(f"\nat R = 1 the numbers are the fixed cost per step (load after {load():.2f})\n")
    return out


def part_montecarlo(args):
    runs, duration = (200, 20.0) if args.quick else (1000, 100.0)
    env = dict(os.environ, PYTHONPATH=ROOT)
    env.setdefault('NCSFTC_CACHE_DIR', tempfile.mkdtemp(prefix='ncsftc-bench-'))
    with tempfile.NamedTemporaryFile('w', suffix='.py', delete=False) as fh:
        fh.write(MC_CHILD)
    try:
        # fill the kernel cache once (its compile time is reported apart)
        c = subprocess.run([sys.executable, fh.name, '4', '1.0', 'compiled'],
                           env=env, capture_output=True, text=True, check=True)
        first = json.loads(c.stdout.strip().splitlines()[-1])
        rows = {}
        for engine in ('compiled', 'numpy'):
            p = subprocess.run([sys.executable, fh.name, str(runs), str(duration),
                                engine], env=env, capture_output=True, text=True,
                               check=True)
            rows[engine] = json.loads(p.stdout.strip().splitlines()[-1])
    finally:
        os.unlink(fh.name)
    print(f"## Monte Carlo, {runs} runs x {duration:g} s, 2 workers\n")
    print('| engine | wall (s) | with import (s) | load before / after |')
    print('|---|---|---|---|')
    for engine, r in rows.items():
        print(f"| {engine} | {r['wall_s']:.2f} | {r['with_import_s']:.2f} | "
              f"{r['load_before']:.2f} / {r['load_after']:.2f} |")
    print(f"\nfirst process (compiles the kernel, 4 runs x 1 s): "
          f"{first['with_import_s']:.2f} s\n")
    return rows


def part_continuous(args):
    sys.path.insert(0, HERE)
    from bench_interconnect import fused_pieces, fused_rhs, fused_rhs_matrix

    robot = nc.single_link_robot()
    g = nc.default_gains(robot)
    duration = 30.0 if args.quick else 100.0
    T = np.linspace(0, duration, int(round(duration * 100)) + 1)
    breaks = [b for b in (20.0, 50.0) if b < T[-1]]
    cl = nc.create_ncs_iosystem(robot, gains=g)
    ref = fused_pieces(fused_rhs(robot, g), T, breaks, dict(
        method='DOP853', rtol=1e-12, atol=1e-14))
    opts = dict(nc.loop.simulation.SOLVER_DEFAULTS)
    rhs_m = fused_rhs_matrix(robot, g)
    nc.simulate(cl, T[:101], engine='compiled')             # compile / load

    def best(fn):
        times, out = [], None
        for _ in range(2 if args.quick else 3):
            c0 = time.process_time()
            out = fn()
            times.append(time.process_time() - c0)
        return min(times), out
    rows = [('`nc.simulate`, engine fast', *best(lambda: nc.simulate(cl, T).states)),
            ('`nc.simulate`, engine compiled',
             *best(lambda: nc.simulate(cl, T, engine='compiled').states)),
            ('hand-fused, one matrix product per call',
             *best(lambda: fused_pieces(rhs_m, T, breaks, opts)))]
    base = rows[-1][1]
    print(f"## continuous time, robot Case 1, {duration:g} s (load {load():.2f})\n")
    print('| path | CPU (s) | vs one-matrix | max abs error vs reference |')
    print('|---|---|---|---|')
    for name, t, states in rows:
        print(f'| {name} | {t:.3f} | {t / base:.2f}x | {np.abs(states - ref).max():.1e} |')
    print(f"\n(load after {load():.2f})\n")
    return rows


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--quick', action='store_true', help='short runs')
    parser.add_argument('--skip-mc', action='store_true')
    parser.add_argument('--skip-ct', action='store_true')
    parser.add_argument('--skip-steps', action='store_true')
    args = parser.parse_args()
    print(f"load average at start: {load():.2f}\n")
    if not args.skip_steps:
        part_steps(args)
    if not args.skip_mc:
        part_montecarlo(args)
    if not args.skip_ct:
        part_continuous(args)


if __name__ == '__main__':
    main()
