# _plantfit.py - a python-control plant written as eq. (1): A, B, C, g, gamma
"""Split a python-control plant into the linear part and the remainder of eq. (1).

Used by :meth:`ncsftc_control.model.NCSModel.from_iosystem`.  The user's
system is kept as :class:`PlantDynamics`: its update function called on one
state or on a batch of states (the columns of an (n, R) array), at full
speed when the function broadcasts, column by column (with a one-time
warning stating the cost) when it does not.
"""

import itertools
import time
import warnings

import numpy as np
from control import InputOutputSystem, NonlinearIOSystem, StateSpace

from ._validation import as_matrix, as_scalar, as_vector
from .defaults import DEFAULT_DT

__all__ = []

#: Central-difference step: a power of two, so x +- h is exact and the
#: differences of linear terms are exact.
_H = 2.0 ** -20
_MAX_VERTICES = 4096
#: Input-box vertices used for the input remainder (random points beyond).
_MAX_INPUT_VERTICES = 16
#: Agreement of a batched evaluation with column-by-column evaluation.
_COLUMNS_RTOL = 1e-12
#: Modes of ``from_iosystem(..., input_matrix=)``.
INPUT_MATRIX_MODES = ('constant', 'operating-point')


def _jac(fun, x0, h=_H):
    f0 = fun(x0)
    out = np.empty((f0.size, x0.size))
    for k in range(x0.size):
        dx = np.zeros(x0.size)
        dx[k] = h
        out[:, k] = (fun(x0 + dx) - fun(x0 - dx)) / (2 * h)
    return out


# -- batches of columns ---------------------------------------------------

def columns_agree(trial, ref):
    """True if `trial` has the shape of `ref` and agrees with it to 1e-12."""
    trial = np.asarray(trial, dtype=float)
    if trial.shape != ref.shape or not np.all(np.isfinite(trial) == np.isfinite(ref)):
        return False
    ok = np.isfinite(ref)
    if not ok.any():
        return True
    size = max(1.0, float(np.abs(ref[ok]).max()))
    return bool(np.abs(trial[ok] - ref[ok]).max() <= _COLUMNS_RTOL * size)


def probe_columns(batched, column, args, ncols):
    """Compare one batched call with `ncols` column calls; time the latter.

    Parameters
    ----------
    batched : callable
        ``batched(*args)`` on the (., ncols) arrays `args`.
    column : callable
        ``column(r)``: the result for column `r` alone.
    args : tuple of ndarray
        The batched arguments.
    ncols : int
        Number of columns.

    Returns
    -------
    broadcasts : bool
        True if the batched call returns the columns' results (to 1e-12).
    seconds : float
        Measured time of one column call.
    """
    t0 = time.perf_counter()
    ref = np.stack([np.asarray(column(r), dtype=float).reshape(-1)
                    for r in range(ncols)], axis=1)
    seconds = (time.perf_counter() - t0) / ncols
    try:
        with np.errstate(all='ignore'):
            trial = batched(*args)
    except Exception:  # noqa: BLE001 - any failure means "one column at a time"
        return False, seconds
    return columns_agree(trial, ref), seconds


def warn_columns(what, name, seconds, calls_per_step=4, dt=DEFAULT_DT):
    """Warn (once, by the caller) that `what` of model `name` runs per column.

    Parameters
    ----------
    what : str
        The function, e.g. ``"g(t, x)"``.
    name : str
        The model's name.
    seconds : float
        Measured time of one call on one column.
    calls_per_step : int, optional
        Calls per step of a sampled run (4: RK4).
    dt : float, optional
        The step the cost per simulated second refers to.
    """
    per_s = seconds * calls_per_step / dt
    warnings.warn(
        f"{what} of model {name!r} does not broadcast over a batch of runs "
        f"(states (n, R) -> (n, R), agreeing with column-by-column evaluation "
        f"to {_COLUMNS_RTOL:g}); batches call it once per run: measured "
        f"{seconds * 1e6:.1f} us per call, {calls_per_step} calls per step "
        f"(RK4), i.e. {per_s:.3g} s of CPU per simulated second of each run "
        f"at dt = {dt:g} s.  Write it with numpy operations on the rows "
        f"(x[0], u[0], ...) so that one call evaluates every run",
        UserWarning, stacklevel=3)


class PlantDynamics:
    r"""A python-control plant's :math:`F(t, x, u)`, for one run or a batch.

    ``F(t, x, u)`` takes ``x`` of shape (n,) or (n, R) and ``u`` of shape
    (m,) or (m, R) (an (m,) input is used for every column).  A ``ct.ss``
    plant is evaluated from its matrices; a ``ct.nlsys`` by calling its
    update function with the system's parameters, as python-control does
    (``sys.params`` merged, no reshaping, so that a function written with
    numpy operations on the rows evaluates a whole batch in one call).
    Whether it does is probed once, on the first batch (agreement with
    column-by-column evaluation to 1e-12); if not, a ``UserWarning`` states
    the measured cost and batches are evaluated column by column.  Any other
    python-control system is evaluated column by column through
    ``sys.dynamics``.
    """

    def __init__(self, sys, name, xeq, ueq, scale):
        self.sys = sys
        self.name = name
        self.n, self.m = sys.nstates, sys.ninputs
        self._xeq, self._ueq = xeq, ueq
        self._scale = scale            # probe points: xeq + scale * U(-1, 1)
        self.broadcasts = None         # probed on the first batch
        # methods, not closures, so that the model pickles (process pools)
        if isinstance(sys, StateSpace):
            self._AB = np.asarray(sys.A, float), np.asarray(sys.B, float)
            self._fun = self._linear
            self.broadcasts = True
        elif (type(sys)._rhs is NonlinearIOSystem._rhs
              and getattr(sys, 'updfcn', None) is not None):
            self._fun = self._update
        else:
            self._fun = sys.dynamics
            self.broadcasts = False

    def _linear(self, t, x, u):
        return self._AB[0] @ x + self._AB[1] @ u

    def _update(self, t, x, u):
        return self.sys.updfcn(t, x, u, dict(self.sys.params))

    def one(self, t, x, u):
        """F at one state (n,) and input (m,), as ``sys.dynamics`` gives it."""
        return np.asarray(self._fun(t, x, u), dtype=float).reshape(-1)

    def __call__(self, t, x, u):
        """F at one state or at the columns of a batch (see the class)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return self.one(t, x, np.asarray(u, dtype=float))
        R = x.shape[1]
        u = np.asarray(u, dtype=float)
        if u.ndim == 1:
            u = np.repeat(u[:, None], R, axis=1)
        if self.broadcasts is None:
            self._probe()
        if self.broadcasts:
            return np.asarray(self._fun(t, x, u), dtype=float)
        out = np.empty((self.n, R))
        for r in range(R):
            out[:, r] = self.one(t, x[:, r], u[:, r])
        return out

    def _probe(self):
        rng = np.random.default_rng(0)
        X = self._xeq[:, None] + self._scale[:, None] * rng.uniform(-1, 1, (self.n, 3))
        U = self._ueq[:, None] + rng.uniform(-1, 1, (self.m, 3))
        self.broadcasts, seconds = probe_columns(
            lambda X, U: self._fun(0.37, X, U),
            lambda r: self.one(0.37, X[:, r], U[:, r]), (X, U), 3)
        if not self.broadcasts:
            warn_columns('the update function', self.name, seconds)

    def deviation(self, t, x, u):
        r"""The true plant in deviation coordinates, :math:`F(t, x_{eq} + x, u_{eq} + u)`.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (n,) or (n, R)
            Deviation of the state from ``xeq`` (a batch as columns).
        u : ndarray, shape (m,) or (m, R)
            Deviation of the input from ``ueq``.

        Returns
        -------
        ndarray, shape (n,) or (n, R)
            :math:`\dot x`.
        """
        x = np.asarray(x, dtype=float)
        u = np.asarray(u, dtype=float)
        if x.ndim == 1:
            return self.one(t, self._xeq + x, self._ueq + u)
        ueq = self._ueq if u.ndim == 1 else self._ueq[:, None]
        return self(t, self._xeq[:, None] + x, ueq + u)


class Remainder:
    r"""The remainder of eq. (1), :math:`g(t, x) = F(t, x_{eq} + x, u_{eq}) - A x`.

    Called with one state (n,) or a batch (n, R), through
    :class:`PlantDynamics` (broadcasting when the plant's function does).
    """

    def __init__(self, dyn, A):
        self.dyn, self.A = dyn, A

    def __call__(self, t, x):
        """The remainder at one state or at the columns of a batch."""
        dyn = self.dyn
        x = np.asarray(x, dtype=float)
        if x.ndim == 1:
            return dyn.one(t, dyn._xeq + x, dyn._ueq) - self.A @ x
        return dyn(t, dyn._xeq[:, None] + x, dyn._ueq) - self.A @ x


# -- the split ------------------------------------------------------------

def _check_args(sys, E, xeq, ueq, region, input_region, samples, input_matrix):
    if not isinstance(sys, InputOutputSystem):
        raise TypeError("sys must be a python-control system (ct.nlsys or "
                        f"ct.ss); received {type(sys).__name__}")
    if not sys.isctime(strict=True):
        raise ValueError("sys must be a continuous-time plant (dt = 0); "
                         f"received dt={sys.dt!r}")
    if input_matrix not in INPUT_MATRIX_MODES:
        raise ValueError(f"input_matrix must be one of {INPUT_MATRIX_MODES}; "
                         f"received {input_matrix!r}")
    n, m, p = sys.nstates, sys.ninputs, sys.noutputs
    if not n or not m or not p:
        raise ValueError("sys must have states, inputs and outputs; received "
                         f"{n} states, {m} inputs, {p} outputs")
    E = as_matrix(E, 'E', (n, None))
    xeq = np.zeros(n) if xeq is None else as_vector(xeq, 'xeq', n)
    ueq = np.zeros(m) if ueq is None else as_vector(ueq, 'ueq', m)
    r = _half_widths(region, 'region', n)
    ru = _half_widths(input_region, 'input_region', m)
    samples = as_scalar(samples, 'samples', integer=True, nonnegative=True)
    return E, xeq, ueq, r, ru, samples


def _half_widths(value, name, size):
    r = np.asarray(value, dtype=float)
    r = np.full(size, float(r)) if r.ndim == 0 else as_vector(r, name, size)
    if np.any(r < 0) or not np.all(np.isfinite(r)):
        raise ValueError(f"{name} must be finite and >= 0 (half-widths); "
                         f"received {r}")
    return r


def _sample_points(r, samples, rng):
    """Box vertices (if few), the centre, seeded uniform points."""
    n = r.size
    pts = [np.zeros(n)]
    if 2 ** n <= _MAX_VERTICES:
        pts += [np.array(v) * r for v in itertools.product((-1.0, 1.0), repeat=n)]
    pts += list(rng.uniform(-1, 1, (samples, n)) * r)
    return np.unique(np.array(pts), axis=0)


def _input_points(ru, rng):
    m = ru.size
    if 2 ** m <= _MAX_INPUT_VERTICES:
        return np.array([np.array(v) * ru
                         for v in itertools.product((-1.0, 1.0), repeat=m)])
    return rng.uniform(-1, 1, (_MAX_INPUT_VERTICES, m)) * ru


def _input_report(F, xeq, ueq, B0, pts, ru, mode, rng):
    """How far the input part of F is from B0 u over the sample points."""
    dev = np.empty(len(pts))
    rem, rem_at = 0.0, (pts[0], np.zeros(ueq.size))
    ups = _input_points(ru, rng)
    for i, dx in enumerate(pts):
        x = xeq + dx
        Bx = _jac(lambda u, x=x: F(0.0, x, u), ueq)
        dev[i] = np.linalg.norm(Bx - B0, 2)
        f0 = F(0.0, x, ueq)
        for du in ups:
            e = float(np.linalg.norm(F(0.0, x, ueq + du) - f0 - Bx @ du))
            if e > rem:
                rem, rem_at = e, (dx, du)
    k = int(np.argmax(dev))
    nb = float(np.linalg.norm(B0, 2))
    return {'mode': mode, 'B0': B0, 'max_deviation': float(dev[k]),
            'argmax': pts[k], 'relative': float(dev[k] / nb) if nb > 0 else np.inf,
            'input_region': ru, 'remainder': rem, 'remainder_argmax': rem_at,
            'points': int(len(pts)),
            'method': 'B(x) = dF/du(t=0, xeq + x, ueq) by central differences '
                      'at the sample points of the Lipschitz estimate; '
                      'max_deviation = max ||B(x) - B0||_2 (argmax: x), '
                      'relative = max_deviation / ||B0||_2; remainder = max '
                      '||F(xeq + x, ueq + u) - F(xeq + x, ueq) - B(x) u|| over '
                      'the same points and the vertices of |u_k| <= '
                      'input_region_k (the part of the input that is not '
                      'affine), argmax (x, u)'}


def _check_constant_input(report, scale_u):
    """The constant mode: B(x) = B0 and the input affine at every point."""
    B0 = report['B0']
    tol = 1e-6 * (1 + np.linalg.norm(B0, 2))
    hint = ("; pass input_matrix='operating-point' to take B at the operating "
            "point and keep sys as the true plant (the frozen model's distance "
            "from it is then reported in model.info['input_matrix'])")
    if report['max_deviation'] > tol:
        x = report['argmax']
        raise ValueError(
            "sys must be input-affine with a constant input matrix (eq. (1): "
            f"x' = A x + g(t, x) + B u); at x - xeq = {x.round(6).tolist()} "
            f"the input matrix dF/du differs from B0 = {B0.round(6).tolist()} "
            f"by ||B(x) - B0||_2 = {report['max_deviation']:.4g} "
            f"({report['relative']:.3g} of ||B0||_2){hint}")
    if report['remainder'] > 1e-6 * (1 + np.linalg.norm(B0, 2) * scale_u):
        x, u = report['remainder_argmax']
        raise ValueError(
            "sys must be input-affine with a constant input matrix (eq. (1): "
            f"x' = A x + g(t, x) + B u); at x - xeq = {x.round(6).tolist()}, "
            f"u - ueq = {u.round(6).tolist()} the input enters nonlinearly: "
            f"|F(x, u) - F(x, ueq) - B0 u| = {report['remainder']:.4g}{hint}")


def _check_output(h, xeq, ueq, C, y0, pts, rng):
    du = rng.standard_normal(ueq.size)
    for dx in pts[:: max(1, len(pts) // 16)]:
        x = xeq + dx
        yx = h(x, ueq + du) - y0
        if np.abs(yx - C @ dx).max() > 1e-6 * (1 + np.abs(yx).max()):
            raise ValueError(
                "sys must have a linear output y = C x without feedthrough "
                f"(eq. (1)); at x = {x.round(6).tolist()} the output is {yx}, "
                f"C x gives {C @ dx}")


def _lipschitz(g, A, pts, samples, scale, r):
    norms = np.array([np.linalg.norm(_jac(lambda xx: g(0.0, xx), dx), 2)
                      for dx in pts])
    values = np.array([np.abs(g(0.0, dx)).max() for dx in pts])
    k = int(np.argmax(norms))
    gamma = float(norms[k])
    linear = (gamma <= 1e-9 * (1 + np.abs(A).max())
              and values.max() <= 1e-9 * scale)
    return linear, {
        'gamma': 0.0 if linear else gamma, 'region': r,
        'points': int(len(pts)), 'argmax': None if linear else pts[k],
        'method': 'max spectral norm of the Jacobian of g (central '
                  'differences) over the box vertices, centre and '
                  f'{samples} seeded uniform points: a lower bound of '
                  'the Lipschitz constant on the box'}


def fit_iosystem(sys, E, *, xeq=None, ueq=None, region=1.0, samples=256,
                 seed=0, input_matrix='constant', input_region=1.0, name=None):
    """A, B, C, E, g, gamma, the truth and the reports of a plant ``sys``."""
    E, xeq, ueq, r, ru, samples = _check_args(
        sys, E, xeq, ueq, region, input_region, samples, input_matrix)
    name = sys.name if name is None else name
    if not isinstance(name, str):
        raise TypeError(f"name must be a str; received {name!r}")
    dyn = PlantDynamics(sys, name, xeq, ueq, np.maximum(r, 1e-3))
    F = dyn.one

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

    rng = np.random.default_rng([int(seed), 7])
    pts = _sample_points(r, samples, rng)
    report = _input_report(F, xeq, ueq, B, pts, ru, input_matrix, rng)
    if input_matrix == 'constant':
        _check_constant_input(report, float(np.linalg.norm(ru)))
    _check_output(h, xeq, ueq, C, y0, pts, rng)

    g = Remainder(dyn, A)
    linear, info = _lipschitz(g, A, pts, samples, scale, r)
    linear = linear or isinstance(sys, StateSpace)
    if isinstance(sys, StateSpace):
        info.update(gamma=0.0, argmax=None)
    return {'A': A, 'B': B, 'C': C, 'E': E, 'g': None if linear else g,
            'gamma': info['gamma'], 'lipschitz': info,
            'operating_point': {'xeq': xeq, 'ueq': ueq, 'yeq': y0},
            'input_matrix': report, 'truth': dyn.deviation, 'name': name}
