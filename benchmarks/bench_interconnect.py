"""Time and accuracy of the 100-s Case 1 run: python-control, nc.simulate, hand-fused.

Run by hand: ``python benchmarks/bench_interconnect.py``.  Prints markdown
tables (wall time per run, best of ``--repeat``).  Continuous time: the error
of each path against a reference (the hand-fused loop integrated in pieces
between the fault steps by DOP853 at rtol 1e-12); sampled time: the
difference to the hand-fused sampled loop (the same equations).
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


def fused_rhs_matrix(robot, g):
    """The same loop as one matrix product per call plus the two sin terms.

    A lean hand-written right-hand side: s' = M s + Nw w(t) + Ef f(t)
    + g terms, with M assembled once from the design matrices.
    """
    A, B, C, E = robot.A, robot.B, robot.C, robot.E
    aug = robot.augmented()
    Ab, Bb, Eb, Cb = aug.A, aug.B, aug.E, aug.C
    Gam = g.K2 / g.tau1
    Ku = np.hstack([np.zeros((1, 5)), -g.L2, -g.L3])          # u = Ku s + N w
    M = np.zeros((11, 11))
    M[:4, :4], M[:4, 4:5] = A, B
    M[4:5] = robot.lam * Ku
    M[4, 4] -= robot.lam
    M[5:10] = Bb @ Ku
    M[5:10, 5:10] += Ab - g.L @ Cb
    M[5:10, :4] += g.L @ C
    M[5:10, 10:11] += Eb
    M[10:11, :4], M[10:11, 5:10] = Gam @ C, -Gam @ Cb
    Nw = np.zeros((11, 2))
    Nw[4:5] = robot.lam * g.feedforward
    Nw[5:10] = Bb @ g.feedforward
    e = E[:, 0]

    def rhs(t, s):
        out = M @ s + Nw @ np.array([np.sin(t), np.cos(t)])
        out[:4] += e * (0.5 * (t >= 20) + 1.0 * (t >= 50))
        out[3] -= 0.333 * np.sin(s[2])
        out[8] -= 0.333 * np.sin(s[7])
        return out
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


def fused_pieces(rhs, T, breaks, opts):
    """The hand-fused loop integrated in pieces between `breaks` (one solve_ivp each)."""
    edges = [T[0]] + list(breaks) + [T[-1]]
    x = np.zeros(11)
    out = np.empty((11, T.size))
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        last = k == len(edges) - 2
        sel = np.flatnonzero((T >= a) & ((T <= b) if last else (T < b)))
        te = T[sel] if T[sel[-1]] == b else np.append(T[sel], b)
        sol = solve_ivp(rhs, (a, b), x, t_eval=te, **opts)
        out[:, sel] = sol.y[:, :sel.size]
        x = sol.y[:, -1]
    return out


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
    T = np.linspace(0, args.duration, int(round(args.duration * 100)) + 1)
    breaks = [b for b in (20.0, 50.0) if b < T[-1]]       # Case 1 fault steps
    cl = nc.create_ncs_iosystem(robot, gains=g)
    rhs = fused_rhs(robot, g)

    # accuracy reference: hand-fused loop, in pieces, DOP853 rtol 1e-12
    t_ref, ref = best(lambda: fused_pieces(rhs, T, breaks, dict(
        method='DOP853', rtol=1e-12, atol=1e-14)), 1)
    print(f"reference (hand-fused, pieces, DOP853 rtol 1e-12): {t_ref:.1f} s\n")

    rows = []
    # 1. python-control as the README used it: one piece, RK45 defaults
    t1, r1 = best(lambda: ct.input_output_response(cl, T, 0, 0), args.repeat)
    rows.append(('`ct.input_output_response`, solver defaults (RK45, rtol 1e-3)',
                 t1, np.abs(r1.states - ref).max()))
    t2, r2 = best(lambda: ct.input_output_response(
        cl, T, 0, 0, solve_ivp_kwargs=dict(max_step=0.05)), args.repeat)
    rows.append(('`ct.input_output_response`, max_step 0.05 s', t2,
                 np.abs(r2.states - ref).max()))
    # 2. python-control at nc.simulate's settings, in the same pieces
    opts = dict(nc.loop.simulation.SOLVER_DEFAULTS)
    t3, r3 = best(lambda: nc.simulate(cl, T, engine='python-control'), 1)
    rows.append(('`ct.input_output_response` in pieces, '
                 f"{opts['method']} rtol {opts['rtol']:g}", t3,
                 np.abs(r3.states - ref).max()))
    # 3. nc.simulate: pieces, same settings, the loop evaluated once per call
    t4, r4 = best(lambda: nc.simulate(cl, T), args.repeat)
    rows.append(('`nc.simulate` (pieces, blocks once per call in order)', t4,
                 np.abs(r4.states - ref).max()))
    # 4. the hand-fused function, same pieces and settings
    t5, r5 = best(lambda: fused_pieces(rhs, T, breaks, opts), args.repeat)
    rows.append(('hand-fused function, same pieces and settings', t5,
                 np.abs(r5 - ref).max()))
    # 5. the one-matrix hand-fused function, same pieces and settings
    rhs_m = fused_rhs_matrix(robot, g)
    t6, r6 = best(lambda: fused_pieces(rhs_m, T, breaks, opts), args.repeat)
    rows.append(('hand-fused, one matrix product per call, same pieces and settings',
                 t6, np.abs(r6 - ref).max()))
    same = np.array_equal(r3.states, r4.states)

    print(f"100-s Case 1 run of the robot's loop (continuous), best of {args.repeat}\n")
    print('| path | wall (s) | vs hand-fused | vs one-matrix | max abs error vs reference |')
    print('|---|---|---|---|---|')
    for name, t, err in rows:
        print(f'| {name} | {t:.2f} | {t / t5:.1f}x | {t / t6:.1f}x | {err:.1e} |')
    print(f"\nnc.simulate bitwise equal to ct.input_output_response on the same "
          f"pieces and settings: {same}\n")

    # sampled time, dt = tau1 = 0.01 s
    dt = 0.01
    Ts = np.arange(int(round(args.duration / dt)) + 1) * dt
    cls = nc.create_ncs_iosystem(robot, gains=g, dt=dt, tau1=dt)
    t_is, r_is = best(lambda: ct.input_output_response(cls, Ts, 0, 0), args.repeat)
    t_ns, r_ns = best(lambda: nc.simulate(cls, Ts), args.repeat)
    t_fs, y_fs = best(lambda: fused_sampled(robot, g, dt, Ts), args.repeat)
    iy = [cls.find_output('y[0]'), cls.find_output('y[1]')]
    print('| sampled (dt = 0.01 s, RK4 inside blocks) | wall (s) | vs hand-fused | '
          'max abs diff of y vs hand-fused |')
    print('|---|---|---|---|')
    print(f'| `ct.input_output_response` | {t_is:.2f} | {t_is / t_fs:.1f}x | '
          f'{np.abs(r_is.outputs[iy] - y_fs).max():.1e} |')
    print(f'| `nc.simulate` | {t_ns:.2f} | {t_ns / t_fs:.1f}x | '
          f'{np.abs(r_ns.outputs[iy] - y_fs).max():.1e} |')
    print(f'| hand-fused | {t_fs:.2f} | 1.0x | - |')
    print(f"\nsampled nc.simulate bitwise equal to ct.input_output_response: "
          f"{np.array_equal(r_is.outputs, r_ns.outputs)}")


if __name__ == '__main__':
    main()
