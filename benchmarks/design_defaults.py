# design_defaults.py - what design_lmi's defaults choose on the test plants and random models
"""Print the settings ``design_lmi(model)`` chooses, the gain norms, the
decay rates and the solve time, for the robot, the cart-pole, the two
pendulums and the seeded random models of ``tests/design/test_lmi.py``.  Run by
hand: ``python benchmarks/design_defaults.py``."""

import os
import sys
import time
import warnings

import numpy as np

sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tests'))
sys.path.insert(0, os.path.join(os.path.dirname(__file__), '..', 'tests', 'design'))

from plants import cart_pole, two_pendulums  # noqa: E402
from test_lmi import _random_lipschitz  # noqa: E402

import ncsftc_control as nc  # noqa: E402
from ncsftc_control.design.lmi import design_lmi  # noqa: E402


def main():
    cases = [('robot', nc.single_link_robot(), {}),
             ('cart-pole', cart_pole(), {'outputs': [0]}),
             ('two pendulums', two_pendulums(), {})]
    for args in [(2, 4, 2, 2, 1, 0.2), (4, 6, 3, 3, 2, 0.2),
                 (3, 5, 2, 3, 2, 0.05), (5, 8, 2, 4, 2, 0.2)]:
        cases.append((f'random seed {args[0]}, n = {args[1]}',
                      _random_lipschitz(*args), {'outputs': [0]}))
    print('| plant | observer (alpha, region, how) | controller (alpha, region, how) '
          '| |L|, |Gamma|, |L2|, |L3| | learning decay (1/s) | time (s) |')
    print('|---|---|---|---|---|---|')
    for name, model, kw in cases:
        t0 = time.perf_counter()
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            g = design_lmi(model, **kw)
        wall = time.perf_counter() - t0
        ch = g.info.choices

        def reg(r):
            return 'none' if r is None else f"disk {r[1]:.3g}/{r[2]:.3g}"

        norms = ', '.join(f"{np.linalg.norm(x, 2):.3g}"
                          for x in (g.L, g.Gamma, g.L2, g.L3))
        print(f"| {name} | {ch['observer_alpha']:.3g}, {reg(ch['observer_region'])}, "
              f"{ch['observer_how']} | {ch['controller_alpha']:.3g}, "
              f"{reg(ch['controller_region'])}, {ch['controller_how']} | {norms} "
              f"| {g.info.learning_decay_rate:.3g} | {wall:.1f} |")
    print('load average:', os.getloadavg())


if __name__ == '__main__':
    main()
