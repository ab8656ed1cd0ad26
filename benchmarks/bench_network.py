"""Benchmark of the exact network analysis and of the certified designs.

Run by hand: ``python benchmarks/bench_network.py [--design FILE] [--json OUT]``.

* one analysis of the robot on Exp(1), h = 10 ms, 'newest' (rho,
  certificate, cost, Lyapunov exponent), timed, for the design on the
  mean-value filter, the effective-rate pole placement and the certified
  design;
* the certified design (``design_for_network``), timed (or read from
  ``--design``, a JSON written by ``ncsftc design --network exp --json``);
* Monte Carlo: ``--runs`` runs of the 100-s ``case2-disturbed`` scenario on
  the nonlinear robot over the channel, for the certified design and the
  effective-rate pole placement (median tracking RMS, stable fraction,
  fault-estimate settling), beside the predicted stationary RMS;
* the two-pendulum plant of ``tests/plants.py`` on Exp(2): design, 200 runs;
* scaling of one analysis with K (mean delay) and the state size;
* ``--any-loop RUNS``: only the analysis on loops nobody tuned it for
  (seeded random plants up to n = 6, m = l = 2, among them one with rho
  0.99976, the cart-pole with a sine and with a constant set-point, the two
  pendulums): rho, certificate, the cost's solver, and every output's
  predicted RMS beside a Monte Carlo of the linear loop and of the
  nonlinear loop over the same channel.
"""

import argparse
import json
import sys
import time
import warnings
from pathlib import Path

import numpy as np

import ncsftc_control as nc
from ncsftc_control.analysis.agechain import age_chain
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.analysis.netdesign import (
    design_for_network,
    design_from_dict,
    design_to_dict,
    effective_rate_model,
)
from ncsftc_control.loop.montecarlo import Case, run_monte_carlo
from ncsftc_control.network import Exponential, NetworkSpec
from ncsftc_control.studies.reproduce import PAPER_RMS_WINDOWS

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / 'tests'))
from plants import two_pendulums  # noqa: E402


def summarize_mc(res, name, model):
    rows = res.rows(name)
    stable = [r for r in rows if not r.get('diverged')]
    out = {'runs': len(rows), 'stable_fraction': res.stable_fraction(name)}
    for key in ('track_rms_60_100[0]', 'track_rms_60_100[1]',
                'track_rms_5_20[0]'):
        vals = np.array([r.get(key, np.nan) for r in stable], dtype=float)
        out[key] = {'median': float(np.nanmedian(vals)),
                    'p95': float(np.nanpercentile(vals, 95))}
    for j in range(2):
        key = f'fault_est_settle_s[{j}]'
        vals = np.array([r.get(key, np.nan) for r in stable], dtype=float)
        out[key] = {'settled_fraction': float(np.mean(np.isfinite(vals))),
                    'median_s': float(np.nanmedian(vals)) if np.any(np.isfinite(vals))
                    else None}
    return out


def timed_analysis(model, gains, net, label):
    res = analyze_network(model, gains, net)
    d = res.as_dict()
    print(f"{label}: rho {res.rho:.5f}, certificate {res.certificate['ok']}, "
          f"RMS {res.predicted_tracking_rms}, Lyapunov "
          f"{res.lyapunov_exponent_per_s:+.3f} /s, {res.wall_s:.1f} s "
          f"({d['operator_applications']} operator applications)", flush=True)
    return d


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument('--runs', type=int, default=1000)
    parser.add_argument('--pendulum-runs', type=int, default=200)
    parser.add_argument('--design', help='read the robot design from this JSON')
    parser.add_argument('--json')
    parser.add_argument('--any-loop', type=int, default=0, metavar='RUNS')
    args = parser.parse_args(argv)
    warnings.simplefilter('ignore')
    if args.any_loop:
        out = any_loop(args.any_loop)
        if args.json:
            Path(args.json).write_text(json.dumps(out, indent=2, default=float))
        return out
    out = {}
    robot = nc.single_link_robot()
    net = NetworkSpec(Exponential(1.0))
    chain = age_chain(net, model=robot)
    eff = effective_rate_model(robot, 1 / chain.mean_age_s)
    pp = nc.design_pole_placement(eff)
    out['analysis'] = {
        'filter design': timed_analysis(robot, nc.default_gains(robot), net,
                                        'design on the filter'),
        'effective-rate pole placement': timed_analysis(eff, pp, net,
                                                        'effective-rate pole placement'),
    }
    if args.design:
        data = json.loads(Path(args.design).read_text())
        gains, dmodel = design_from_dict(data, robot)
        out['design_wall_s'] = data.get('design_wall_s')
    else:
        t0 = time.perf_counter()
        des = design_for_network(robot, net, progress=lambda m: print(m, flush=True))
        out['design_wall_s'] = time.perf_counter() - t0
        gains, dmodel = des.gains, des.model
        out['design'] = design_to_dict(gains, dmodel.lam, des.analysis)
    print(f"design: {out['design_wall_s']} s", flush=True)
    out['analysis']['certified design'] = timed_analysis(dmodel, gains, net,
                                                         'certified design')
    cases = [Case('certified', scenario='case2-disturbed', network=net,
                  gains=gains, model=dmodel),
             Case('pole placement', scenario='case2-disturbed', network=net,
                  gains=pp, model=eff)]
    t0 = time.perf_counter()
    mc = run_monte_carlo(cases, runs=args.runs, seed=0, duration=100.0,
                         progress=False, windows=PAPER_RMS_WINDOWS)
    out['monte_carlo_wall_s'] = time.perf_counter() - t0
    out['monte_carlo'] = {c.name: summarize_mc(mc, c.name, c.model) for c in cases}
    for name, s in out['monte_carlo'].items():
        print(name, json.dumps(s), flush=True)
    # two pendulums on Exp(2)
    plant = two_pendulums(lam=2.0)
    pnet = NetworkSpec(Exponential(2.0))
    t0 = time.perf_counter()
    pdes = design_for_network(plant, pnet)
    out['pendulums'] = {'design_wall_s': time.perf_counter() - t0,
                        'analysis': pdes.analysis.as_dict()}
    pm = effective_rate_model(plant, pdes.model.lam)
    pmc = run_monte_carlo([Case('pendulums', scenario='case1', network=pnet,
                                gains=pdes.gains, model=pm)],
                          runs=args.pendulum_runs, seed=0, duration=100.0,
                          progress=False, windows=PAPER_RMS_WINDOWS)
    out['pendulums']['monte_carlo'] = summarize_mc(pmc, 'pendulums', pm)
    print('pendulums', json.dumps(out['pendulums']), flush=True)
    # scaling with K and with the state size (rho + certificate + cost)
    out['scaling'] = []
    for mean in (0.3, 1.0, 2.0):
        n2 = NetworkSpec(Exponential(1 / mean))
        ch = age_chain(n2, model=robot)
        m2 = effective_rate_model(robot, 1 / ch.mean_age_s)
        res = analyze_network(m2, nc.design_pole_placement(m2), n2, lyapunov=False)
        row = {'plant': 'robot', 'mean_delay_s': mean, 'K': res.K,
               'states': res.info['jump_system'].nx, 'wall_s': res.wall_s,
               'applications': res.info['applications'], 'rho': res.rho}
        out['scaling'].append(row)
        print(row, flush=True)
    res = analyze_network(pdes.model, pdes.gains, pnet, lyapunov=False)
    row = {'plant': 'pendulums', 'mean_delay_s': 0.5, 'K': res.K,
           'states': res.info['jump_system'].nx, 'wall_s': res.wall_s,
           'applications': res.info['applications'], 'rho': res.rho}
    out['scaling'].append(row)
    print(row, flush=True)
    if args.json:
        Path(args.json).write_text(json.dumps(out, indent=2, default=float))
    return out


def _stationary_mc(model, gains, net, runs, linear):
    """RMS of y - yd in the stationary windows (8-20 s, and 8 s after the last fault step)."""
    from ncsftc_control.analysis.jumpsystem import linear_copy
    from ncsftc_control.loop.batch import simulate_batch
    b = simulate_batch(linear_copy(model) if linear else model, runs=runs, seed=0,
                       scenario='case2-disturbed', gains=gains, network=net,
                       duration=50.0, store=('y', 'yd'), metrics=False)
    T = b.t
    e = b.signals['y'] - b.signals['yd']
    win = ((T >= 8) & (T < 20)) | (T >= 28 + 5 * (model.l - 1))
    ok = ~np.asarray(b.diverged)
    ms = np.mean(e[ok][:, :, win] ** 2, axis=2)
    return {'stable_fraction': b.stable_fraction,
            'rms': np.sqrt(ms.mean(axis=0)).tolist()}


def any_loop(runs):
    """The analysis on random plants, the cart-pole and the pendulums (see the docstring)."""
    sys.path.insert(0, str(Path(__file__).parents[1] / 'tests'))
    sys.path.insert(0, str(Path(__file__).parents[1] / 'tests' / 'analysis'))
    from plants import cart_pole, two_pendulums
    from test_analysis_any_loop import FAST, random_plant
    cases = [(f'random seed {sd} n={n} m={m} p={p} l={ll}', random_plant(sd, n, m, p, ll),
              FAST, {'outputs': [0]})
             for sd, n, m, p, ll in [(0, 2, 1, 1, 1), (1, 3, 2, 2, 2), (1, 6, 2, 3, 2),
                                     (0, 6, 2, 3, 2), (2, 6, 2, 3, 2)]]
    e10 = NetworkSpec(Exponential(10.0))
    cases += [('cart-pole, sine', cart_pole(), e10, {'outputs': [0]}),
              ('cart-pole, set-point 0.5 m', cart_pole(), e10,
               {'outputs': [0], 'S': np.zeros((2, 2)), 'Q': [[0.0, 0.5], [0.0, 0.0]]}),
              ('two pendulums', two_pendulums(lam=10.0), FAST, {})]
    rows = []
    for label, model, net, kw in cases:
        chain = age_chain(net, model=model, tail=1e-6)
        dmodel = effective_rate_model(model, 1 / chain.mean_age_s)
        gains = nc.design_lmi(dmodel, **kw)
        res = analyze_network(dmodel, gains, net, tail=1e-6, lyapunov=False)
        row = {'case': label, 'rho': res.rho, 'certified': res.certificate['ok'],
               'certificate': res.certificate.get('reason'), 'cost_ok': res.cost_ok,
               'cost_method': res.info.get('cost_method'), 'wall_s': res.wall_s,
               'predicted_rms': res.predicted_tracking_rms}
        if res.cost_ok:
            row['linear_mc'] = _stationary_mc(dmodel, gains, net, runs, True)
            if dmodel._g is not None:
                row['nonlinear_mc'] = _stationary_mc(dmodel, gains, net, runs, False)
        rows.append(row)
        print(row, flush=True)
    return {'any_loop': rows}


if __name__ == '__main__':
    main()
