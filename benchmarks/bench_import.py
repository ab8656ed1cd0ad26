# bench_import.py - an imported ct.nlsys plant against the same plant written by hand
"""Benchmark: the cart-pole imported from a ``ct.nlsys`` vs written by hand.

Run:  python benchmarks/bench_import.py [--runs 64] [--duration 10]
            [--no-columns]

The cart-pole of ``tests/plants.py`` (``cart_pole``, written by hand as an
:class:`NCSModel` with a broadcasting ``g``) and the same equations written
as a ``ct.nlsys`` update function and imported with
:meth:`NCSModel.from_iosystem`, in :func:`simulate_batch` (64 runs of 10 s at
dt = 0.01 s, the ``case2-disturbed`` scenario, one chunk), with the same
gains (``design_lmi`` on the hand-written model, cart position tracked).  The
imported loop integrates the imported plant (``model.truth``, the user's
update function called once per step on all runs).  A third case imports an
update function that does not broadcast (it reads ``float(x[2])``), which
batches call once per run: the cost of the column-by-column fallback.

CPU times (``time.process_time``, the process's own, best of ``--repeat``),
their ratio and the machine's load (``os.getloadavg``) are printed.
"""

import argparse
import math
import os
import sys
import time
import warnings

import control as ct
import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tests'))

from plants import (  # noqa: E402
    CART_DAMP,
    CART_M,
    G0,
    POLE_LEN,
    POLE_M,
    cart_pole,
)

import ncsftc_control as nc  # noqa: E402
from ncsftc_control.design.lmi import design_lmi  # noqa: E402
from ncsftc_control.loop.batch import simulate_batch  # noqa: E402


def cart_pole_update(t, x, u, params):
    """The cart-pole's equations (tests/plants.py), rows of x and u: broadcasts."""
    s = np.sin(x[2])
    return np.array([
        x[1],
        (u[0] - CART_DAMP * x[1] - POLE_M * G0 * s) / CART_M,
        x[3],
        ((CART_M + POLE_M) * G0 * s - u[0] + CART_DAMP * x[1])
        / (CART_M * POLE_LEN)])


def cart_pole_update_scalar(t, x, u, params):
    """The same equations on one state only (``math.sin`` of a float)."""
    s = math.sin(float(x[2]))
    return np.array([
        x[1],
        (u[0] - CART_DAMP * x[1] - POLE_M * G0 * s) / CART_M,
        x[3],
        ((CART_M + POLE_M) * G0 * s - u[0] + CART_DAMP * x[1])
        / (CART_M * POLE_LEN)])


def imported(update, lam=2.0):
    """The cart-pole as a ct.nlsys, imported (E = B, region |theta| <= 0.3)."""
    sys_ = ct.nlsys(update, lambda t, x, u, params: x[[0, 2]], inputs=1,
                    states=4, outputs=2, name='cart_pole_nlsys')
    B = [[0], [1 / CART_M], [0], [-1 / (CART_M * POLE_LEN)]]
    return nc.NCSModel.from_iosystem(sys_, E=B, lam=lam,
                                     region=[1, 1, 0.3, 1])


def timed(model, gains, runs, duration, repeat):
    best, res = np.inf, None
    for _ in range(repeat):
        t0 = time.process_time()
        res = simulate_batch(model, runs=runs, gains=gains, duration=duration,
                             store=('y',), metrics=False, chunk_size=runs)
        best = min(best, time.process_time() - t0)
    return best, res


def main(argv=None):
    parser = argparse.ArgumentParser()
    parser.add_argument('--runs', type=int, default=64)
    parser.add_argument('--duration', type=float, default=10.0)
    parser.add_argument('--repeat', type=int, default=1)
    parser.add_argument('--no-columns', action='store_true',
                        help='skip the non-broadcasting import (slow)')
    args = parser.parse_args(argv)
    print(f'load average before: {os.getloadavg()}')
    hand = cart_pole()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = design_lmi(hand, outputs=[0])
    model = imported(cart_pole_update)
    cases = [('hand-written NCSModel', hand), ('imported ct.nlsys', model)]
    if not args.no_columns:
        cases.append(('imported, not broadcasting', imported(cart_pole_update_scalar)))
    times, outs = {}, {}
    for label, mdl in cases:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore')
            times[label], outs[label] = timed(mdl, gains, args.runs,
                                              args.duration, args.repeat)
    ref = times['hand-written NCSModel']
    print(f'{args.runs} runs of {args.duration:g} s at dt = 0.01 s, '
          f'simulate_batch, CPU time (time.process_time):')
    for label, sec in times.items():
        print(f'  {label:28s} {sec:8.2f} s   ratio {sec / ref:6.2f}')
    y0 = outs['hand-written NCSModel'].signals['y']
    for label, res in outs.items():
        gap = np.nanmax(np.abs(res.signals['y'] - y0))
        print(f'  max |y - y_hand| {label:28s} {gap:.2e}')
    print(f'load average after: {os.getloadavg()}')


if __name__ == '__main__':
    main()
