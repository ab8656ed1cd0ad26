# bench_lmi.py - solve times of the LMI designs (run by hand, not a test)
"""Time the LMI designs on random plants and on the robot.

Run ``python benchmarks/bench_lmi.py``; prints a markdown table.  For each
plant size ``nbar = n + m`` (5, 10, 20) a few random Lipschitz plants are
drawn; each design is solved ``REPEATS`` times and the median wall time of
one solve (problem construction included) is reported.
"""

import time
import warnings

import numpy as np

from ncsftc_control.design.lmi import (
    design_ftc_controller,
    design_joint_observer,
    design_lipschitz_observer,
    learning_loop_decay_rate,
)
from ncsftc_control.errors import LMIInfeasibleError
from ncsftc_control.model import NCSModel, pbh_observable
from ncsftc_control.robot import single_link_robot

REPEATS = 3
PLANTS_PER_SIZE = 2


def random_plant(nbar, seed, gamma=0.2):
    """Random Lipschitz plant with ``n + m = nbar`` (a multiple of 5).

    ``k = nbar // 5`` randomly perturbed copies of the robot's flexible
    joint (each entry of A, B scaled by a factor in [0.7, 1.3]), weakly
    coupled (random 0.05-level entries), each with its own input, two
    outputs (motor angle and speed) and a sine nonlinearity; one fault on
    the first input channel.  Generic random single-input plants of order
    10-20 are so weakly controllable that any stabilising gain is of order
    1e4-1e7, which measures the plant, not the solver.
    """
    rng = np.random.default_rng(seed)
    while True:
        model = _robot_chain(rng, max(1, nbar // 5), gamma)
        aug = model.augmented()
        if (pbh_observable(aug.A.T, aug.B.T)
                and pbh_observable(*aug.joint_matrices())):
            return model


def _robot_chain(rng, k, gamma):
    n = 4 * k
    base = single_link_robot()
    A = 0.05 * rng.normal(size=(n, n))
    B = np.zeros((n, k))
    C = np.zeros((2 * k, n))
    for i in range(k):
        sl = slice(4 * i, 4 * i + 4)
        A[sl, sl] = base.A * rng.uniform(0.7, 1.3, size=(4, 4))
        B[sl, i] = base.B[:, 0] * rng.uniform(0.7, 1.3)
        C[2 * i:2 * i + 2, sl] = base.C
    E = B[:, :1] * 0.58
    rows = [4 * i + 3 for i in range(k)]
    cols = [4 * i + 2 for i in range(k)]

    def g(t, x):
        out = np.zeros(n)
        out[rows] = -gamma * np.sin(x[cols])
        return out

    return NCSModel(A, B, C, E, g=g, gamma=gamma, lam=1.0,
                    name=f'robot chain x{k}')


def _time(fn):
    times = []
    out = None
    for _ in range(REPEATS):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return float(np.median(times)), out


def bench_model(label, model):
    """Return a table row for one model."""
    row = [label, str(model.augmented().nbar)]
    try:
        t_obs, (L, K1, K2, info) = _time(lambda: design_joint_observer(model))
        rate = learning_loop_decay_rate(model, L, K1, K2, 0.01)
        row += [f"{1e3 * t_obs:.0f}", info.solver, f"{rate:.2f}"]
    except LMIInfeasibleError as exc:
        row += ["infeasible", exc.lmi, "-"]
    try:
        t_lip, _ = _time(lambda: design_lipschitz_observer(model))
        row += [f"{1e3 * t_lip:.0f}"]
    except LMIInfeasibleError as exc:
        row += [f"infeasible ({exc.lmi})"]
    try:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            t_ctl, (L2, _, _, cinfo) = _time(
                lambda: design_ftc_controller(model, outputs=[0]))
        row += [f"{1e3 * t_ctl:.0f}", cinfo.solver,
                f"{-cinfo.eigenvalues.real.max():.2f}"]
    except LMIInfeasibleError as exc:
        row += ["infeasible", exc.lmi, "-"]
    except ValueError as exc:
        row += [f"error: {exc}"[:40], "-", "-"]
    return row


def main():
    """Print the markdown table."""
    header = ["plant", "nbar", "joint observer (ms)", "solver",
              "learning decay (1/s)", "Thm 3.1 observer (ms)",
              "controller (ms)", "solver", "controller decay (1/s)"]
    print("| " + " | ".join(header) + " |")
    print("|" + "---|" * len(header), flush=True)
    models = [("robot", single_link_robot())]
    for nbar in (5, 10, 20):
        models += [(f"random #{k}", random_plant(nbar, k))
                   for k in range(PLANTS_PER_SIZE)]
    for label, model in models:
        row = bench_model(label, model)
        print("| " + " | ".join(row) + " |", flush=True)


if __name__ == '__main__':
    main()
