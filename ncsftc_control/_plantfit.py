# _plantfit.py - a python-control plant written as eq. (1): A, B, C, g, gamma
"""Split a python-control plant into the linear part and the remainder of eq. (1).

Used by :meth:`ncsftc_control.model.NCSModel.from_iosystem`.
"""

import itertools

import numpy as np
from control import InputOutputSystem, StateSpace

from ._validation import as_matrix, as_scalar, as_vector

__all__ = []

#: Central-difference step: a power of two, so x +- h is exact and the
#: differences of linear terms are exact.
_H = 2.0 ** -20
_MAX_VERTICES = 4096


def _jac(fun, x0, h=_H):
    f0 = fun(x0)
    out = np.empty((f0.size, x0.size))
    for k in range(x0.size):
        dx = np.zeros(x0.size)
        dx[k] = h
        out[:, k] = (fun(x0 + dx) - fun(x0 - dx)) / (2 * h)
    return out


def fit_iosystem(sys, E, *, xeq=None, ueq=None, region=1.0, samples=256,
                 seed=0):
    """A, B, C, E, g, gamma (and how gamma was found) of a plant ``sys``."""
    if not isinstance(sys, InputOutputSystem):
        raise TypeError("sys must be a python-control system (ct.nlsys or "
                        f"ct.ss); received {type(sys).__name__}")
    if not sys.isctime(strict=True):
        raise ValueError("sys must be a continuous-time plant (dt = 0); "
                         f"received dt={sys.dt!r}")
    n, m, p = sys.nstates, sys.ninputs, sys.noutputs
    if not n or not m or not p:
        raise ValueError("sys must have states, inputs and outputs; received "
                         f"{n} states, {m} inputs, {p} outputs")
    E = as_matrix(E, 'E', (n, None))
    xeq = np.zeros(n) if xeq is None else as_vector(xeq, 'xeq', n)
    ueq = np.zeros(m) if ueq is None else as_vector(ueq, 'ueq', m)
    r = np.asarray(region, dtype=float)
    r = np.full(n, float(r)) if r.ndim == 0 else as_vector(r, 'region', n)
    if np.any(r < 0):
        raise ValueError(f"region must be >= 0 (half-widths); received {r}")
    samples = as_scalar(samples, 'samples', integer=True, nonnegative=True)

    def F(t, x, u):
        return np.asarray(sys.dynamics(t, x, u), dtype=float).reshape(-1)

    def h(x, u):
        return np.asarray(sys.output(0.0, x, u), dtype=float).reshape(-1)

    f0 = F(0.0, xeq, ueq)
    scale = 1.0 + np.abs(f0).max()
    if np.abs(f0).max() > 1e-9 * scale:
        raise ValueError("xeq, ueq must be an equilibrium of sys: "
                         f"dynamics(0, xeq, ueq) = {f0} is not zero")
    if isinstance(sys, StateSpace):
        A, B, C = (np.asarray(sys.A, float), np.asarray(sys.B, float),
                   np.asarray(sys.C, float))
        if np.any(np.asarray(sys.D) != 0):
            raise ValueError("sys must have no direct feedthrough (D = 0); "
                             f"received D = {np.asarray(sys.D).tolist()}")
    else:
        A = _jac(lambda x: F(0.0, x, ueq), xeq)
        B = _jac(lambda u: F(0.0, xeq, u), ueq)
        C = _jac(lambda x: h(x, ueq), xeq)
    y0 = h(xeq, ueq)

    # sample points: box vertices (if few), the centre, seeded uniform points
    rng = np.random.default_rng([int(seed), 7])
    pts = [np.zeros(n)]
    if 2 ** n <= _MAX_VERTICES:
        pts += [np.array(v) * r for v in itertools.product((-1.0, 1.0), repeat=n)]
    pts += list(rng.uniform(-1, 1, (samples, n)) * r)
    pts = np.unique(np.array(pts), axis=0)

    # the input must enter affinely with constant B, the output linearly
    du = rng.standard_normal(m)
    for dx in pts[:: max(1, len(pts) // 16)]:
        x = xeq + dx
        lhs = F(0.0, x, ueq + du) - F(0.0, x, ueq)
        tol = 1e-6 * (1 + np.abs(lhs).max() + np.abs(B @ du).max())
        if np.abs(lhs - B @ du).max() > tol:
            raise ValueError(
                "sys must be input-affine with a constant input matrix "
                "(eq. (1): x' = A x + g(t, x) + B u); at x = "
                f"{x.round(6).tolist()} the input enters as {lhs} instead of "
                f"B du = {B @ du}")
        yx = h(x, ueq + du) - y0
        if np.abs(yx - C @ dx).max() > 1e-6 * (1 + np.abs(yx).max()):
            raise ValueError(
                "sys must have a linear output y = C x without feedthrough "
                f"(eq. (1)); at x = {x.round(6).tolist()} the output is {yx}, "
                f"C x gives {C @ dx}")

    def g(t, x, _A=A, _xeq=xeq, _ueq=ueq):
        return F(t, _xeq + x, _ueq) - _A @ x

    norms = np.array([np.linalg.norm(_jac(lambda xx: g(0.0, xx), dx), 2)
                      for dx in pts])
    values = np.array([np.abs(g(0.0, dx)).max() for dx in pts])
    k = int(np.argmax(norms))
    gamma = float(norms[k])
    linear = isinstance(sys, StateSpace) or (
        gamma <= 1e-9 * (1 + np.abs(A).max()) and values.max() <= 1e-9 * scale)
    info = {'gamma': 0.0 if linear else gamma, 'region': r,
            'points': int(len(pts)), 'argmax': pts[k] if not linear else None,
            'method': 'max spectral norm of the Jacobian of g (central '
                      'differences) over the box vertices, centre and '
                      f'{samples} seeded uniform points: a lower bound of '
                      'the Lipschitz constant on the box'}
    return {'A': A, 'B': B, 'C': C, 'E': E, 'g': None if linear else g,
            'gamma': info['gamma'], 'lipschitz': info,
            'operating_point': {'xeq': xeq, 'ueq': ueq, 'yeq': y0}}
