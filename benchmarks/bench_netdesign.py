"""Benchmark of design_for_network on plants other than the robot.

Run by hand: ``python benchmarks/bench_netdesign.py [--seeds N] [--maxfev N] [--json OUT]``.

* the cart-pole of ``tests/plants.py`` (one input, the cart position
  tracked) on Exp(2) and Exp(5), ``newest``, h = 10 ms, with the default
  knobs and observer-rate knobs;
* the two pendulums of ``tests/plants.py`` on Exp(2);
* ``--seeds`` seeded random plants (2-4 states, 1-2 inputs, Lipschitz
  terms 0-0.2) on Exp(10): how many certify.

Prints, per design, whether it certified, its rho, the number of
evaluations (and how many were infeasible), the wall and CPU time, and the
load average before and after (the machine is shared).
"""

import argparse
import json
import os
import sys
import time
import warnings
from pathlib import Path

import numpy as np

from ncsftc_control.analysis.netdesign import design_for_network
from ncsftc_control.errors import NetworkDesignError
from ncsftc_control.network import Exponential, NetworkSpec

sys.path.insert(0, str(Path(__file__).parents[1] / 'tests'))
sys.path.insert(0, str(Path(__file__).parents[1] / 'tests' / 'analysis'))
from plants import cart_pole, two_pendulums  # noqa: E402
from test_netdesign_any_plant import _random_plant  # noqa: E402

OBSERVER_KNOBS = ({'controller_alpha': 0.5, 'observer_alpha': 0.75, 'observer_region': None},
                  {'controller_alpha': 0.5, 'observer_alpha': 1.0, 'observer_region': None})


def run(name, model, net, **kw):
    """One design, timed; a JSON-friendly summary."""
    load0 = os.getloadavg()[0]
    t0, c0 = time.perf_counter(), time.process_time()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        try:
            des = design_for_network(model, net, **kw)
            hist, ok, rho = des.history, True, des.analysis.rho
        except NetworkDesignError as exc:
            hist, ok, rho = exc.tried, False, exc.best_rho
    out = {'case': name, 'certified': ok, 'rho': float(rho), 'evaluations': len(hist),
           'infeasible': sum(not r['feasible'] for r in hist),
           'failed_analyses': sum('failed' in (r['reason'] or '') for r in hist),
           'wall_s': time.perf_counter() - t0, 'cpu_s': time.process_time() - c0,
           'load': [load0, os.getloadavg()[0]]}
    print(json.dumps(out), flush=True)
    return out


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--seeds', type=int, default=20)
    ap.add_argument('--maxfev', type=int, default=10)
    ap.add_argument('--json', default=None)
    args = ap.parse_args(argv)
    res = []
    for rate in (2.0, 5.0):
        net = NetworkSpec(Exponential(rate))
        res.append(run(f'cart_pole Exp({rate:g}) default knobs', cart_pole(), net,
                       outputs=[0], maxfev=args.maxfev))
        res.append(run(f'cart_pole Exp({rate:g}) observer knobs', cart_pole(), net,
                       outputs=[0], maxfev=args.maxfev, knobs=OBSERVER_KNOBS))
    res.append(run('two_pendulums Exp(2)', two_pendulums(), NetworkSpec(Exponential(2.0)),
                   maxfev=args.maxfev))
    rng = np.random.default_rng(12345)
    for seed in range(args.seeds):
        n = int(rng.integers(2, 5))
        m, l = int(rng.integers(1, 3)), int(rng.integers(1, 3))
        p = int(rng.integers(max(1, m), 3))
        gamma = float(rng.choice([0.0, 0.05, 0.1, 0.2]))
        res.append(run(f'random seed {seed} (n={n}, m={m}, p={p}, l={l}, gamma={gamma})',
                       _random_plant(seed, n, m, p, l, gamma),
                       NetworkSpec(Exponential(10.0)), outputs=[0], maxfev=args.maxfev,
                       knobs=({}, {'controller_alpha': 0.5})))
    rand = [r for r in res if r['case'].startswith('random')]
    print(f"random plants certified: {sum(r['certified'] for r in rand)} of {len(rand)}")
    if args.json:
        Path(args.json).write_text(json.dumps(res, indent=2))


if __name__ == '__main__':
    main()
