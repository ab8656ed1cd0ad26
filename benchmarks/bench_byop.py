"""Bring your own plant: the cost of each step of the pipeline on the Lagrange cart-pole.

Run by hand: ``python benchmarks/bench_byop.py [--quick]``.  The plant is
``tests/plants.py::cart_pole_lagrange`` (a ``ct.nlsys`` imported with
``input_matrix='operating-point'``), the steps those of notebook 08: import,
LMI design with and without ``umax``, a 20-s step response, the exact analysis
over Exp(20) packets (newest, h = 10 ms), the certified network design, a
Monte Carlo of 100 runs of 30 s and the diagnosis calibration and study.
CPU time (``time.process_time``, this process; the Monte Carlo runs
in-process) and wall time per step, with the load average at the start and
the end.
"""

import argparse
import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tests'))

from plants import cart_pole_lagrange  # noqa: E402

import ncsftc_control as nc  # noqa: E402
from ncsftc_control.analysis import analyze_network, design_for_network  # noqa: E402
from ncsftc_control.diagnosis import calibrate_threshold, diagnosis_study  # noqa: E402
from ncsftc_control.loop.montecarlo import Case, run_monte_carlo  # noqa: E402
from ncsftc_control.network import Exponential, NetworkSpec  # noqa: E402


def main(argv=None):
    """Time every step and print a Markdown table."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument('--quick', action='store_true', help='fewer runs, no optimiser steps')
    args = ap.parse_args(argv)
    warnings.simplefilter('ignore', UserWarning)
    rows = []
    load0 = os.getloadavg()[0]

    def step(name, fun):
        c0, w0 = time.process_time(), time.perf_counter()
        out = fun()
        rows.append((name, time.process_time() - c0, time.perf_counter() - w0, out[1]))
        return out[0]

    S, Q, umax, x0 = np.zeros((1, 1)), np.array([[1.0], [0.0]]), 50.0, [-0.5, 0, 0, 0]
    channel = NetworkSpec(Exponential(20.0), protocol='newest', h=0.01)
    model = step('import (from_iosystem)', lambda: (cart_pole_lagrange(20.0), ''))
    step('design_lmi', lambda: (nc.design_lmi(model, outputs=[0], S=S, Q=Q), ''))
    gains = step('design_lmi, umax = 50 N', lambda: (
        g := nc.design_lmi(model, outputs=[0], S=S, Q=Q, umax=umax, x0=x0),
        f'peak_u {g.info.peak_u[0]:.1f} N'))
    T = np.linspace(0, 20, 2001)

    def step_response():
        loop = nc.create_ncs_iosystem(model, gains=gains, inputs='reference',
                                      outputs=['y[0]', 'u[0]'])
        r = nc.simulate(loop, T, np.vstack([0.5 + 0 * T, 0 * T]))
        return r, f'final x {r.outputs[0, -1]:.4f} m, peak F {np.abs(r.outputs[1]).max():.1f} N'
    step('step response (nc.simulate, 20 s)', step_response)
    step('analyze_network', lambda: (
        a := analyze_network(model, gains, channel),
        f'rho {a.rho:.5f}, certificate {a.certificate["ok"]}, cost_ok {a.cost_ok}'))
    des = step('design_for_network', lambda: (
        d := design_for_network(model, channel, S=S, Q=Q, outputs=[0], umax=umax, x0=x0,
                                maxfev=0 if args.quick else 20, progress=False),
        f'rho {d.analysis.rho:.5f}, {len(d.history)} candidates'))
    runs = 10 if args.quick else 100
    step(f'run_monte_carlo ({runs} runs of 30 s)', lambda: (
        mc := run_monte_carlo([Case('c', network=channel, gains=des.gains, model=des.model)],
                              runs=runs, seed=0, duration=30.0, progress=False),
        'stable {stable_fraction:.2f}, tracking {tracking_fraction:.2f}'.format(
            **mc.summary('c'))))
    cal = step('calibrate_threshold', lambda: (
        c := calibrate_threshold(des.model, gains=des.gains, far_per_hour=0.01,
                                 runs=20 if args.quick else 100, seed=0, duration=30.0,
                                 bootstrap=20 if args.quick else 50),
        f'threshold {c.threshold[0]:.4f}'))
    step('diagnosis_study', lambda: (
        s := diagnosis_study(des.model, threshold=cal, gains=des.gains,
                             runs=10 if args.quick else 60, seed=100,
                             faulty_runs=10 if args.quick else 40, fault_sizes=(0.5, 2.0),
                             duration=30.0),
        f"P_D {[f['detection_probability'] for f in s.faults]}"))
    print(f'load average {load0:.1f} at the start, {os.getloadavg()[0]:.1f} at the end')
    print('| step | CPU (s) | wall (s) | result |\n|---|---|---|---|')
    for name, cpu, wall, note in rows:
        print(f'| {name} | {cpu:.2f} | {wall:.2f} | {note} |')


if __name__ == '__main__':
    main()
