"""Monte Carlo study: in-process vs local worker processes, and its memory.

Run by hand (never in the test suite)::

    python benchmarks/bench_montecarlo.py [--quick] [--base /tmp/base] [--json F]

Each measurement runs in its own subprocess (``PYTHONPATH`` the tree under
test): the default case (``grid()`` with the robot, case2-disturbed, the
mean-value filter), ``runs`` runs of ``duration`` s.  Reported per row: wall
time, CPU time of the process and of its children
(``resource.getrusage``), peak resident memory of the process and of its
children (``ru_maxrss``), the peak over the run of the proportional set size
summed over the process and its workers (``/proc/PID/smaps_rollup``; pages
shared by the forked workers counted once, the machine's real footprint),
and the load average before and after.  Ratios are
against the first row of the same run (the base tree in-process when
``--base`` is given).
"""

import argparse
import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time

HERE = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

CHILD = textwrap.dedent("""
    import json, os, resource, sys, time, warnings
    warnings.simplefilter('ignore')
    import ncsftc_control as nc
    from ncsftc_control.loop.montecarlo import grid, run_monte_carlo
    runs, duration, workers = int(sys.argv[1]), float(sys.argv[2]), sys.argv[3]
    kw = {} if workers == 'base' else {'workers': int(workers)}
    cases = grid(model=nc.single_link_robot())
    load0 = os.getloadavg()[0]
    w0, c0 = time.perf_counter(), time.process_time()
    res = run_monte_carlo(cases, runs=runs, duration=duration, progress=False, **kw)
    wall, cpu = time.perf_counter() - w0, time.process_time() - c0
    ch = resource.getrusage(resource.RUSAGE_CHILDREN)
    me = resource.getrusage(resource.RUSAGE_SELF)
    rows = [[r[k] for k in sorted(r)] for r in res.per_run]
    print(json.dumps({'wall_s': wall, 'cpu_s': cpu,
                      'children_cpu_s': ch.ru_utime + ch.ru_stime,
                      'maxrss_mb': me.ru_maxrss / 1024,
                      'children_maxrss_mb': ch.ru_maxrss / 1024,
                      'load_before': load0, 'load_after': os.getloadavg()[0],
                      'rows': repr(rows)}))
""")


def _tree(pid):
    """`pid` and its descendants (Linux /proc)."""
    out = [pid]
    try:
        with open(f'/proc/{pid}/task/{pid}/children') as fh:
            kids = fh.read().split()
    except OSError:
        return out
    for c in kids:
        out += _tree(int(c))
    return out


def _pss_mb(pid):
    """Proportional set size of `pid` (MB): shared pages split among their users."""
    try:
        with open(f'/proc/{pid}/smaps_rollup') as fh:
            for line in fh:
                if line.startswith('Pss:'):
                    return int(line.split()[1]) / 1024
    except OSError:
        pass
    return 0.0


def measure(tree, runs, duration, workers):
    """One study in a subprocess; its record, with the peak PSS of its process tree."""
    env = dict(os.environ, PYTHONPATH=tree)
    # the child's output goes to files: a full pipe would block it while
    # this process samples its memory
    with tempfile.TemporaryFile('w+') as fo, tempfile.TemporaryFile('w+') as fe:
        proc = subprocess.Popen([sys.executable, '-c', CHILD, str(runs), str(duration),
                                 str(workers)], env=env, stdout=fo, stderr=fe,
                                text=True, cwd='/')
        peak = 0.0
        while proc.poll() is None:
            peak = max(peak, sum(_pss_mb(p) for p in _tree(proc.pid)))
            time.sleep(0.25)
        fo.seek(0)
        fe.seek(0)
        out, err = fo.read(), fe.read()
    if proc.returncode:
        raise RuntimeError(f"the study failed:\n{err[-2000:]}")
    rec = json.loads(out.strip().splitlines()[-1])
    rec['peak_total_pss_mb'] = peak
    return rec


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true',
                    help='200 runs x 100 s, memory at 200 runs x 200 s')
    ap.add_argument('--base', default=None, metavar='TREE',
                    help="the base commit's tree, measured in-process beside")
    ap.add_argument('--runs', type=int, default=None)
    ap.add_argument('--memory-runs', type=int, default=None)
    ap.add_argument('--memory-duration', type=float, default=None)
    ap.add_argument('--skip-memory', action='store_true')
    ap.add_argument('--memory-only', action='store_true',
                    help='only the memory measurement')
    ap.add_argument('--json', default=None, metavar='F')
    args = ap.parse_args(argv)
    runs = args.runs or (200 if args.quick else 1000)
    mruns = args.memory_runs or (200 if args.quick else 1000)
    mdur = args.memory_duration or (200.0 if args.quick else 1000.0)
    table = []
    plan = []
    if args.base:
        plan.append(('base, in-process', args.base, runs, 100.0, 'base'))
    plan += [('this tree, workers=1', HERE, runs, 100.0, 1),
             ('this tree, workers=2', HERE, runs, 100.0, 2)]
    if args.memory_only:
        plan = []
    if not args.skip_memory:
        plan.append((f'memory: {mruns} x {mdur:g} s, workers=2', HERE, mruns,
                     mdur, 2))
    for label, tree, r, d, w in plan:
        m = measure(tree, r, d, w)
        m.update(label=label, runs=r, duration_s=d)
        table.append(m)
        print(f"{label}: wall {m['wall_s']:.1f} s", file=sys.stderr)
    ref = table[0]
    print('| case | runs x s | wall s | CPU s (self + children) | peak RSS MB '
          '(self / children) | peak PSS MB, all processes | load before/after '
          '| wall / first | rows = first |')
    print('|---|---|---|---|---|---|---|---|---|')
    for m in table:
        same = (m['rows'] == ref['rows']) if m['runs'] == ref['runs'] and \
            m['duration_s'] == ref['duration_s'] else None
        print(f"| {m['label']} | {m['runs']} x {m['duration_s']:g} | "
              f"{m['wall_s']:.2f} | {m['cpu_s'] + m['children_cpu_s']:.2f} "
              f"({m['cpu_s']:.2f} + {m['children_cpu_s']:.2f}) | "
              f"{m['maxrss_mb']:.0f} / {m['children_maxrss_mb']:.0f} | "
              f"{m['peak_total_pss_mb']:.0f} | "
              f"{m['load_before']:.2f} / {m['load_after']:.2f} | "
              f"{m['wall_s'] / ref['wall_s']:.2f} | {same} |")
    if args.json:
        with open(args.json, 'w') as fh:
            json.dump([{k: v for k, v in m.items() if k != 'rows'} for m in table],
                      fh, indent=2)
    return 0


if __name__ == '__main__':
    sys.exit(main())
