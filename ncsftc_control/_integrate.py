# _integrate.py - one-step integrators used inside sampled-time blocks
"""Fixed-step integration of continuous dynamics over exactly one sample."""

import numpy as np

__all__ = []


def rk4_step(rhs, t, x, dt):
    """Advance ``x' = rhs(t, x)`` from ``t`` to ``t + dt`` by one RK4 step."""
    k1 = rhs(t, x)
    k2 = rhs(t + dt / 2, x + dt / 2 * k1)
    k3 = rhs(t + dt / 2, x + dt / 2 * k2)
    k4 = rhs(t + dt, x + dt * k3)
    return x + dt / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


def exp_filter_coefficients(lam, dt):
    """Exact ZOH discretisation of ``z' = -lam z + lam u`` over ``dt``."""
    a = float(np.exp(-lam * dt))
    return a, 1.0 - a
