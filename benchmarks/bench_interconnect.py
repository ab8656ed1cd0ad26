"""Time the 100-s Case 1 run through control.interconnect against a hand-fused loop.

Run by hand: ``python benchmarks/bench_interconnect.py``.  Prints a markdown
table (wall time per run, best of ``--repeat``) for each timebase, and the
largest difference between the two paths (they simulate the same equations).
"""
import argparse
import time

import control as ct
import numpy as np
from scipy.integrate import solve_ivp

import ncsftc_control as nc


def fused_rhs(robot, g):
    A, B, C, E = robot.A, robot.B, robot.C, robot.E
    aug = robot.augmented()
    Ab, Bb, Eb, Cb = aug.A, aug.B, aug.E, aug.C
    Gam = g.K2 / g.tau1

    def rhs(t, s):
        x, z, xh, Z = s[:4], s[4:5], s[5:10], s[10:11]
        w = np.array([np.sin(t), np.cos(t)])
        f = 0.5 * (t >= 20) + 1.0 * (t >= 50)
        y = C @ x
        u = -g.L2 @ xh - g.L3 @ Z + g.feedforward @ w
        eps = y - Cb @ xh
        gx = np.array([0, 0, 0, -0.333 * np.sin(x[2])])
        gxh = np.array([0, 0, 0, -0.333 * np.sin(xh[2]), 0])
        return np.concatenate([A @ x + gx + B @ z + E[:, 0] * f, -z + u,
                               Ab @ xh + gxh + Bb @ u + Eb @ Z + g.L @ eps, Gam @ eps])
    return rhs


def fused_sampled(robot, g, dt, T):
    A, B, C, E = robot.A, robot.B, robot.C, robot.E
    aug = robot.augmented()
    Bb, Eb, Cb = aug.B, aug.E, aug.C
    a = np.exp(-robot.lam * dt)

    def rk4(f, x):
        k1 = f(x)
        k2 = f(x + dt / 2 * k1)
        k3 = f(x + dt / 2 * k2)
        k4 = f(x + dt * k3)
        return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)

    x, z, xh, Z = np.zeros(4), np.zeros(1), np.zeros(5), np.zeros(1)
    Y = np.empty((2, T.size))
    for k, t in enumerate(T):
        f = 0.5 * (t >= 20) + 1.0 * (t >= 50)
        w = np.array([np.sin(t), np.cos(t)])
        y = C @ x
        Y[:, k] = y
        u = -g.L2 @ xh - g.L3 @ Z + g.feedforward @ w
        x_n = rk4(lambda xx: A @ xx + np.array([0, 0, 0, -0.333 * np.sin(xx[2])])
                  + B @ z + E[:, 0] * f, x)
        eps = y - Cb @ xh
        Zn = Z + g.K2 @ eps
        held = Bb @ u + Eb @ Z + g.L @ eps + np.concatenate([B @ xh[4:], [0.0]])
        xh = rk4(lambda xx: np.concatenate([A @ xx[:4], -robot.lam * xx[4:]])
                 + np.array([0, 0, 0, -0.333 * np.sin(xx[2]), 0]) + held, xh)
        x, z, Z = x_n, a * z + (1 - a) * u, Zn
    return Y


def best(fn, repeat):
    times = []
    for _ in range(repeat):
        t0 = time.perf_counter()
        out = fn()
        times.append(time.perf_counter() - t0)
    return min(times), out


def main():
    parser = argparse.ArgumentParser(description=__doc__)
    parser.add_argument('--repeat', type=int, default=2)
    parser.add_argument('--duration', type=float, default=100.0)
    args = parser.parse_args()
    robot = nc.single_link_robot()
    g = nc.default_gains(robot)
    rows = []
    # continuous time: solve_ivp (RK45) with max_step 0.05 s on both paths
    T = np.linspace(0, args.duration, int(args.duration * 100) + 1)
    opts = dict(max_step=0.05)
    cl = nc.create_ncs_iosystem(robot, gains=g)
    t_ic, r_ic = best(lambda: ct.input_output_response(cl, T, 0, 0, solve_ivp_kwargs=opts),
                      args.repeat)
    rhs = fused_rhs(robot, g)
    t_f, r_f = best(lambda: solve_ivp(rhs, (0, T[-1]), np.zeros(11), t_eval=T, **opts),
                    args.repeat)
    diff = np.max(np.abs(r_ic.states - r_f.y))
    rows.append(('continuous (RK45, max_step 0.05 s)', t_ic, t_f, diff))
    # sampled time, dt = tau1 = 0.01 s
    dt = 0.01
    Ts = np.arange(int(round(args.duration / dt)) + 1) * dt
    cls = nc.create_ncs_iosystem(robot, gains=g, dt=dt, tau1=dt)
    t_is, r_is = best(lambda: ct.input_output_response(cls, Ts, 0, 0), args.repeat)
    t_fs, y_fs = best(lambda: fused_sampled(robot, g, dt, Ts), args.repeat)
    y_is = r_is.outputs[[cls.find_output('y[0]'), cls.find_output('y[1]')]]
    rows.append(('sampled (dt = 0.01 s, RK4 inside blocks)', t_is, t_fs,
                 np.max(np.abs(y_is - y_fs))))
    print(f"100-s Case 1 run of the robot's loop, best of {args.repeat}\n")
    print('| timebase | interconnect (s) | hand-fused (s) | ratio | max abs diff |')
    print('|---|---|---|---|---|')
    for name, a, b, d in rows:
        print(f'| {name} | {a:.2f} | {b:.2f} | {a / b:.1f}x | {d:.1e} |')


if __name__ == '__main__':
    main()
