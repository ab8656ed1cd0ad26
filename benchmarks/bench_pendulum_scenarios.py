"""The two pendulums' certified design under the named scenarios (run by hand).

python benchmarks/bench_pendulum_scenarios.py [--runs 200] [--json F]

Loads the design of ``docs/data/pendulums_exp2.json`` (``bench_network.py``),
runs ``case1`` and ``case2-disturbed`` (every fault channel faulted, channel 1
5 s after channel 0) on the nonlinear plant over Exp(2) packets (newest,
h = 10 ms), `runs` runs of 100 s each, and reports the stable fraction, the
tracking RMS over 60-100 s and 5-20 s, the fraction of runs whose estimate
settles (+-5 %) after each channel's changes, and, for ``case1``, the mean
over runs of each channel's estimate over 30-50 s (fault 0.5 on both motors)
and 70-100 s (1.5).  The numbers go to docs/network.md.
"""
import argparse
import json
import os
import sys
import time
from pathlib import Path

import numpy as np

from ncsftc_control.analysis.netdesign import design_from_dict
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.montecarlo import Case, run_monte_carlo
from ncsftc_control.network import Exponential, NetworkSpec
from ncsftc_control.studies.reproduce import PAPER_RMS_WINDOWS

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / 'tests'))
from plants import two_pendulums  # noqa: E402


def summary(res, name):
    rows = res.rows(name)
    s = res.summary(name)
    out = {'runs': s['runs'], 'stable_fraction': s['stable_fraction']}
    for key in ('track_rms_60_100[0]', 'track_rms_60_100[1]', 'track_rms_5_20[0]'):
        out[key] = {'median': s['metrics'][key]['p50'],
                    'p95': float(np.percentile([r[key] for r in rows
                                                if not r['diverged']], 95))}
    for j in range(2):
        for k in range(2):
            key = f'fault_est_settle_s_ch{j}[{k}]'
            vals = np.array([r.get(key, np.nan) for r in rows], dtype=float)
            fin = vals[np.isfinite(vals)]
            out[key] = {'settled_fraction': float(np.mean(np.isfinite(vals))),
                        'median_s': float(np.median(fin)) if fin.size else None}
    return out


def main(argv=None):
    ap = argparse.ArgumentParser()
    ap.add_argument('--runs', type=int, default=200)
    ap.add_argument('--json')
    args = ap.parse_args(argv)
    data = json.loads((ROOT / 'docs' / 'data' / 'pendulums_exp2.json').read_text())
    gains, model = design_from_dict(data['design'], two_pendulums(lam=2.0))
    net = NetworkSpec(Exponential(2.0))
    out = {'load_average_start': os.getloadavg()}
    t0 = time.perf_counter()
    cases = [Case(sc, scenario=sc, network=net, gains=gains, model=model)
             for sc in ('case1', 'case2-disturbed')]
    mc = run_monte_carlo(cases, runs=args.runs, seed=0, duration=100.0,
                         progress=False, windows=PAPER_RMS_WINDOWS)
    out['mc'] = {c.name: summary(mc, c.name) for c in cases}
    b = simulate_batch(model, runs=args.runs, seed=0, scenario='case1',
                       gains=gains, network=net, duration=100.0,
                       store=('fhat',), metrics=False)
    T = b.t
    means = {}
    for lo, hi in ((30.0, 50.0), (70.0, 100.0)):
        sel = (T >= lo) & (T < hi)
        per_run = b.signals['fhat'][:, :, sel].mean(axis=2)     # (runs, 2)
        means[f'{lo:g}-{hi:g}'] = {'mean': per_run.mean(axis=0).tolist(),
                                  'spread': per_run.std(axis=0, ddof=1).tolist()}
    out['case1_fhat_means'] = means
    out['wall_s'] = time.perf_counter() - t0
    out['load_average_end'] = os.getloadavg()
    print(json.dumps(out, indent=1))
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=1) + '\n')
    return out


if __name__ == '__main__':
    main()
