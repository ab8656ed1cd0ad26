# bench_design_speed.py - the certified network design, timed, against an earlier tree
"""Benchmark: ``design_for_network`` on the robot and on the two pendulums.

Run by hand::

    python benchmarks/bench_design_speed.py [--base PATH] [--cases robot pendulums]
                                            [--json OUT]

* ``robot``: the single-link robot over ``Exponential(1.0)``, h = 10 ms,
  'newest', default knobs (what ``ncsftc design --network exp`` runs);
* ``pendulums``: the two pendulums of ``tests/plants.py`` over
  ``Exponential(2.0)``.

Each design runs in a fresh subprocess (so one does not warm the caches of
the next) and reports its CPU time (``time.process_time`` of that process),
wall time, evaluations, the certified rho, the certificate and the
predicted tracking RMS.  With ``--base PATH`` (a checkout of an earlier
version, e.g. ``git worktree add /tmp/base <commit>``) the same designs run
on that tree too, in the same invocation, and the ratios and the relative
differences of rho and the predicted RMS are printed.  The load average is
printed before and after: the machine may be shared.
"""

import argparse
import json
import os
import subprocess
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

#: The design run in the subprocess; prints one JSON line.
_CHILD = r"""
import json, sys, time, warnings
sys.path.insert(0, sys.argv[2])
import numpy as np
import ncsftc_control as nc
from ncsftc_control.analysis.netdesign import design_for_network
from ncsftc_control.network import Exponential, NetworkSpec
from plants import two_pendulums
case = sys.argv[1]
if case == 'robot':
    model, net = nc.single_link_robot(), NetworkSpec(Exponential(1.0))
else:
    model, net = two_pendulums(lam=2.0), NetworkSpec(Exponential(2.0))
warnings.simplefilter('ignore')
c0, w0 = time.process_time(), time.perf_counter()
des = design_for_network(model, net)
cpu, wall = time.process_time() - c0, time.perf_counter() - w0
a = des.analysis
import ncsftc_control
print(json.dumps({'case': case, 'cpu_s': cpu, 'wall_s': wall,
                  'package': ncsftc_control.__file__,
                  'evaluations': len(des.history), 'rho': a.rho,
                  'certified': bool(a.certificate['ok']),
                  'rms': a.predicted_tracking_rms,
                  'L2': np.asarray(des.gains.L2).tolist()}))
"""


def run(tree, case):
    """One design in a subprocess on `tree`; its JSON record."""
    env = dict(os.environ, PYTHONPATH=str(tree))
    # cwd = the tree: a script's own folder comes first on sys.path, before
    # PYTHONPATH and an editable install of another tree
    out = subprocess.run([sys.executable, '-c', _CHILD, case, str(ROOT / 'tests')],
                         env=env, capture_output=True, text=True, check=False,
                         cwd=str(tree))
    if out.returncode:
        raise RuntimeError(f"the {case} design on {tree} failed:\n{out.stderr[-2000:]}")
    return json.loads(out.stdout.strip().splitlines()[-1])


def rel(a, b):
    """Largest relative difference of two numbers or lists of numbers."""
    a, b = (a if isinstance(a, list) else [a]), (b if isinstance(b, list) else [b])
    return max(abs(x - y) / max(abs(y), 1e-300) for x, y in zip(a, b, strict=True))


def main(argv=None):
    """Run the benchmark; see the module docstring."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--base', type=Path, default=None,
                    help='a checkout of an earlier version to compare with')
    ap.add_argument('--cases', nargs='+', default=['robot', 'pendulums'],
                    choices=['robot', 'pendulums'])
    ap.add_argument('--json', type=Path, default=None)
    args = ap.parse_args(argv)
    if args.base is not None and not (args.base / 'ncsftc_control').is_dir():
        ap.error(f"--base: expected a checkout holding ncsftc_control/; received {args.base}")
    load0 = os.getloadavg()
    print(f"load average at start: {load0}", flush=True)
    rows = []
    for case in args.cases:
        new = run(ROOT, case)
        print(f"{case} (this tree): {json.dumps(new)}", flush=True)
        row = {'case': case, 'now': new}
        if args.base is not None:
            old = run(args.base, case)
            print(f"{case} (base): {json.dumps(old)}", flush=True)
            row.update(base=old, cpu_ratio=new['cpu_s'] / old['cpu_s'],
                       wall_ratio=new['wall_s'] / old['wall_s'],
                       rho_rel_diff=rel(new['rho'], old['rho']),
                       rms_rel_diff=rel(new['rms'], old['rms']))
        rows.append(row)
    load1 = os.getloadavg()
    print(f"load average at end: {load1}\n")
    print("| case | CPU s | wall s | evaluations | rho | certified |"
          + (" base CPU s | base wall s | CPU ratio | rho rel. diff | RMS rel. diff |"
             if args.base else ""))
    print("|---|---|---|---|---|---|" + ("---|---|---|---|---|" if args.base else ""))
    for r in rows:
        n = r['now']
        line = (f"| {r['case']} | {n['cpu_s']:.1f} | {n['wall_s']:.1f} | {n['evaluations']} "
                f"| {n['rho']:.5f} | {n['certified']} |")
        if 'base' in r:
            b = r['base']
            line += (f" {b['cpu_s']:.1f} | {b['wall_s']:.1f} | {r['cpu_ratio']:.3f} "
                     f"| {r['rho_rel_diff']:.2e} | {r['rms_rel_diff']:.2e} |")
        print(line)
    if args.json is not None:
        tmp = args.json.with_suffix(args.json.suffix + '.tmp')
        tmp.write_text(json.dumps({'load_start': load0, 'load_end': load1, 'rows': rows},
                                  indent=1))
        tmp.replace(args.json)


if __name__ == '__main__':
    main()
