"""Speed of the exact network analysis: this tree against a base tree, in one run.

Run by hand: ``python benchmarks/bench_analysis_speed.py [--base /tmp/base]
[--repeat 2] [--json OUT]``.

The case: ``analyze_network`` of the robot with the certified design of
``docs/data/robot_exp1_design.json`` over Exp(1), h = 10 ms, 'newest' (rho,
certificate, stationary cost, Lyapunov exponent).  Each tree runs in its own
subprocess (the base tree by ``PYTHONPATH``): ``--repeat`` analyses, the best
CPU time (``time.process_time``) and wall time, the operator applications,
and the cost of one application of the operator and of its adjoint (200 of
each on a random stacked symmetric matrix).  The table gives both, their
ratios, the relative differences of rho, of the predicted tracking RMS
(every output) and of the predicted fault-estimate RMS, the certificate
verdicts, and the load average before and after (the machine may be
shared: read the ratios with it).
"""

import argparse
import json
import os
import subprocess
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DESIGN = ROOT / 'docs' / 'data' / 'robot_exp1_design.json'


def worker(repeat):
    """One tree: the analyses and the per-application costs, as JSON on stdout."""
    import numpy as np

    import ncsftc_control as nc
    from ncsftc_control.analysis.msanalysis import MomentOperator
    from ncsftc_control.analysis.netanalysis import analyze_network
    from ncsftc_control.analysis.netdesign import design_from_dict
    from ncsftc_control.network import Exponential, NetworkSpec

    with open(DESIGN) as f:
        gains, robot = design_from_dict(json.load(f), nc.single_link_robot())
    net = NetworkSpec(Exponential(1.0))
    runs = []
    res = None
    for _ in range(repeat):
        c0, w0 = time.process_time(), time.perf_counter()
        res = analyze_network(robot, gains, net)
        runs.append((time.process_time() - c0, time.perf_counter() - w0))
    info = res.info
    jls, chain = info['jump_system'], info['chain']
    op = MomentOperator(jls, chain.P, chain.age)
    rng = np.random.default_rng(0)
    Q = rng.standard_normal((op.S, op.nx, op.nx))
    Q = Q + np.swapaxes(Q, 1, 2)
    out = np.empty_like(Q)
    per = {}
    for name, f in (('operator', op), ('adjoint', op.adjoint)):
        f(Q, out=out)
        c0 = time.process_time()
        for _ in range(200):
            f(Q, out=out)
        per[name] = (time.process_time() - c0) / 200
    cert = res.certificate
    print(json.dumps({
        'module': nc.__file__, 'cpu_s': min(r[0] for r in runs),
        'wall_s': min(r[1] for r in runs), 'runs': runs, 'rho': res.rho,
        'rms': res.predicted_tracking_rms,
        'fault_rms': info.get('predicted_fault_rms'),
        'cert_ok': cert['ok'], 'cert_method': cert['method'],
        'cert_margin': cert['min_margin'], 'eigen_method': info['eigen_method'],
        'cost_method': info.get('cost_method'), 'applications': info['applications'],
        'lyapunov_per_s': res.lyapunov_exponent_per_s,
        'per_application_s': per, 'S': op.S, 'nx': op.nx}))


def run_tree(path, repeat):
    env = dict(os.environ, PYTHONPATH=str(path))
    out = subprocess.run([sys.executable, __file__, '--worker', '--repeat', str(repeat)],
                         env=env, capture_output=True, text=True, check=True)
    return json.loads(out.stdout.strip().splitlines()[-1])


def rel(a, b):
    import numpy as np
    a, b = np.atleast_1d(np.asarray(a, dtype=float)), np.atleast_1d(np.asarray(b, dtype=float))
    return float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-300)))


def main():
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--base', default='/tmp/base', help='the base tree (PYTHONPATH)')
    ap.add_argument('--repeat', type=int, default=2, help='analyses per tree (best kept)')
    ap.add_argument('--json', help='write the results here')
    ap.add_argument('--worker', action='store_true', help=argparse.SUPPRESS)
    args = ap.parse_args()
    if args.worker:
        worker(args.repeat)
        return
    load0 = os.getloadavg()
    base = run_tree(Path(args.base), args.repeat)
    new = run_tree(ROOT, args.repeat)
    load1 = os.getloadavg()
    rows = [
        ('CPU (s)', base['cpu_s'], new['cpu_s']),
        ('wall (s)', base['wall_s'], new['wall_s']),
        ('operator applications', base['applications'], new['applications']),
        ('one application of T (ms)', 1e3 * base['per_application_s']['operator'],
         1e3 * new['per_application_s']['operator']),
        ('one application of T* (ms)', 1e3 * base['per_application_s']['adjoint'],
         1e3 * new['per_application_s']['adjoint']),
    ]
    print(f"robot, certified design, Exp(1), h = 10 ms: S = {new['S']} chain states, "
          f"nx = {new['nx']}")
    print(f"base: {base['module']}\nthis: {new['module']}\n")
    print('| quantity | base | this tree | base / this |')
    print('| --- | ---: | ---: | ---: |')
    for name, b, n in rows:
        print(f'| {name} | {b:.4g} | {n:.4g} | {b / n:.2f} |')
    print()
    print('| result | base | this tree | relative difference |')
    print('| --- | --- | --- | ---: |')
    print(f"| rho | {base['rho']:.12f} | {new['rho']:.12f} | {rel(new['rho'], base['rho']):.2e} |")
    print(f"| predicted tracking RMS | {base['rms']} | {new['rms']} | "
          f"{rel(new['rms'], base['rms']):.2e} |")
    print(f"| predicted fault RMS | {base['fault_rms']} | {new['fault_rms']} | "
          f"{rel(new['fault_rms'], base['fault_rms']):.2e} |")
    print(f"| certificate ok (method) | {base['cert_ok']} ({base['cert_method']}) | "
          f"{new['cert_ok']} ({new['cert_method']}) | "
          f"{'same' if base['cert_ok'] == new['cert_ok'] else 'DIFFERENT'} |")
    print(f"| Lyapunov exponent (1/s) | {base['lyapunov_per_s']:.10g} | "
          f"{new['lyapunov_per_s']:.10g} | "
          f"{rel(new['lyapunov_per_s'], base['lyapunov_per_s']):.2e} |")
    print(f"| eigen / cost method | {base['eigen_method']} / {base['cost_method']} | "
          f"{new['eigen_method']} / {new['cost_method']} | |")
    print(f"\nload average before {load0[0]:.2f} {load0[1]:.2f} {load0[2]:.2f}, "
          f"after {load1[0]:.2f} {load1[1]:.2f} {load1[2]:.2f}")
    if args.json:
        with open(args.json, 'w') as f:
            json.dump({'base': base, 'this': new, 'load_before': load0,
                       'load_after': load1}, f, indent=1)


if __name__ == '__main__':
    main()
