# _integrate.py - one-step integrators used inside sampled-time blocks
"""Integration: fixed steps inside sampled blocks, and the continuous run's pieces.

:func:`rk4_step` and :func:`exp_filter_coefficients` integrate a block's
dynamics over one sample.  :func:`solve_piece` integrates a continuous loop
between two exogenous jumps with one of scipy's solvers, counting its steps
against a :class:`StepBudget`; :func:`spectral_radius` is the stiffness
test that chooses the default solver (:data:`STIFF_RHO`).
"""

import numpy as np
from scipy.integrate import DOP853, RK23, RK45
from scipy.optimize import OptimizeResult

from . import _compat
from .errors import SimulationDivergedError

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


# ---------------------------------------------- continuous-time pieces
#: Spectral radius (1/s) of the loop's Jacobian at the initial state above
#: which a continuous run uses the implicit ``'Radau'`` instead of the
#: explicit default: an explicit Runge-Kutta step is stable only for
#: ``h * rho`` below about 4-6, so above 1e3 / s it would need steps under
#: about 5 ms whatever its accuracy (the robot's loop has rho near 9 / s; a
#: delay filter with ``delay_lam = 1e6`` has 1e6 / s).
STIFF_RHO = 1e3

#: Default solver-step budget of a continuous run: at least this many, and
#: at least :data:`STEPS_PER_POINT` per output sample and integration piece.
MIN_STEP_BUDGET = 10**6
STEPS_PER_POINT = 100

#: Steps taken before the budget is first projected (a start-up transient
#: with small steps does not stop a run).
BUDGET_GRACE = 1000

#: Options :func:`simulate` passes to scipy's solver classes (those of
#: :func:`scipy.integrate.solve_ivp` that do not change what is returned).
SOLVER_OPTIONS = ('method', 'rtol', 'atol', 'max_step', 'first_step', 'jac',
                  'jac_sparsity', 'lband', 'uband', 'min_step')


class SolverFailureError(RuntimeError):
    """The ODE solver itself failed: its step or Jacobian overflowed (extreme gains)."""


class StepBudgetError(RuntimeError):
    """A continuous run would need more solver steps than its budget (a stalled solver).

    Attributes
    ----------
    time : float
        Time reached (s).
    steps : int
        Steps taken.
    projected : float
        Steps the whole run would need at the pace so far.
    """

    def __init__(self, message, time, steps, projected):
        super().__init__(message)
        self.time, self.steps, self.projected = time, steps, projected


class StepBudget:
    """Counts a run's solver steps and stops it when the projected total exceeds `max_steps`.

    Parameters
    ----------
    t0, tf : float
        Start and end of the run (s).
    max_steps : int
        The budget.
    method : str
        The solver's name (for the message).
    """

    def __init__(self, t0, tf, max_steps, method):
        self.t0, self.tf, self.max_steps = float(t0), float(tf), int(max_steps)
        self.method, self.steps = method, 0

    def step(self, t):
        """Count one step ending at `t`; raise :class:`StepBudgetError` if the pace is too slow."""
        self.steps += 1
        if self.steps <= BUDGET_GRACE:
            return
        done = t - self.t0
        projected = (self.steps * (self.tf - self.t0) / done if done > 0
                     else float('inf'))
        if projected > self.max_steps:
            raise StepBudgetError(
                f"the solver ({self.method}) would need about {projected:.3g} "
                f"steps for the run at its pace so far ({self.steps} steps "
                f"reached t = {t:.6g} s of [{self.t0:g}, {self.tf:g}] s), over "
                f"max_steps = {self.max_steps}: a stalled solver (a stiff loop "
                "on an explicit method, extreme gains) or a horizon too long; "
                "shorten T, give method='Radau', check the gains or raise "
                "max_steps", t, self.steps, projected)


class SolverOptions(dict):
    """The solver options of one continuous run, with its method policy and step budget.

    A dict of `method` and scipy's options; `auto` says the method is the
    package's choice (then a stalled explicit method is replaced by
    ``'Radau'``), `max_steps` is the budget (None: the default of
    :meth:`budget`).
    """

    auto = False
    max_steps = None

    def budget(self, t0, tf, points):
        """The :class:`StepBudget` of a run from `t0` to `tf` with `points` samples and pieces."""
        n = (max(MIN_STEP_BUDGET, STEPS_PER_POINT * points)
             if self.max_steps is None else self.max_steps)
        return StepBudget(t0, tf, n, self['method'])


def spectral_radius(rhs, t, x):
    """Largest eigenvalue modulus of the forward-difference Jacobian of `rhs` at ``(t, x)``.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x) -> dx/dt``.
    t : float
        Time.
    x : ndarray, shape (n,)
        State.

    Returns
    -------
    float
        ``inf`` if the Jacobian is not finite.
    """
    x = np.asarray(x, dtype=float)
    with np.errstate(all='ignore'):
        f0 = np.asarray(rhs(t, x), dtype=float)
        J = np.empty((f0.size, x.size))
        for i in range(x.size):
            h = 1.5e-8 * max(1.0, abs(x[i]))
            xi = x.copy()
            xi[i] += h
            J[:, i] = (np.asarray(rhs(t, xi), dtype=float) - f0) / h
        if not np.all(np.isfinite(J)):
            return float('inf')
        return float(np.max(np.abs(np.linalg.eigvals(J)))) if J.size else 0.0


def solve_piece(rhs, a, b, x, t_eval, ivp, budget=None):
    """:func:`scipy.integrate.solve_ivp` on ``(a, b)``, step by step.

    The same solver, steps and dense-output interpolation as
    :func:`~scipy.integrate.solve_ivp` with `t_eval` (so the same numbers);
    if the right-hand side raises :class:`SimulationDivergedError` the
    exception gets ``partial``, the states at the `t_eval` samples reached.
    Each step is counted by `budget` (a :class:`StepBudget`), which may
    raise :class:`StepBudgetError`.

    Parameters
    ----------
    rhs : callable
        ``rhs(t, x)``.
    a, b : float
        The piece.
    x : ndarray
        State at `a`.
    t_eval : ndarray
        Output times inside ``[a, b]``.
    ivp : dict
        ``method`` and the solver's options.
    budget : StepBudget, optional
        The run's step budget.

    Returns
    -------
    scipy.optimize.OptimizeResult
        ``y`` (states at `t_eval`), ``success``, ``message``.
    """
    try:
        return _solve(rhs, a, b, x, t_eval, ivp, budget)
    except StepBudgetError:
        if not (getattr(ivp, 'auto', False) and _explicit(ivp['method'])):
            raise
    # the explicit default stalled: the rest of the run with 'Radau'
    ivp['method'] = 'Radau'
    budget.t0, budget.steps, budget.method = float(a), 0, 'Radau'
    return _solve(rhs, a, b, x, t_eval, ivp, budget)


def _explicit(method):
    """Whether `method` (a name or solver class) is one of scipy's explicit Runge-Kutta methods."""
    cls = _compat.ivp_methods().get(method, method)
    return isinstance(cls, type) and issubclass(cls, (RK23, RK45, DOP853))


def _solve(rhs, a, b, x, t_eval, ivp, budget):
    """One piece with the method of `ivp` (:func:`solve_piece`)."""
    methods = _compat.ivp_methods()
    opts = dict(ivp)
    method = opts.pop('method', 'RK45')
    method = methods.get(method, method) if isinstance(method, str) else method
    ys, i = [], 0
    status, message = None, ''
    try:
        solver = method(rhs, float(a), x, float(b), vectorized=False, **opts)
        while status is None:
            try:
                message = solver.step() or ''
            except (ValueError, np.linalg.LinAlgError) as exc:
                # scipy's own checks: a Jacobian or step that overflowed
                raise SolverFailureError(
                    f"the solver ({getattr(method, '__name__', method)}) failed "
                    f"at t = {solver.t:.6g} s: {exc} (the loop's right-hand "
                    "side or its Jacobian overflows: extreme gains or "
                    "parameters)") from None
            if solver.status == 'finished':
                status = 0
            elif solver.status == 'failed':
                status = -1
                break
            j = int(np.searchsorted(t_eval, solver.t, side='right'))
            if j > i:
                ys.append(solver.dense_output()(t_eval[i:j]))
                i = j
            if budget is not None and status is None:
                budget.step(solver.t)
    except SimulationDivergedError as exc:
        if not ys and t_eval.size and t_eval[0] == a:
            ys = [np.reshape(x, (-1, 1))]     # the initial state is known
        exc.partial = (np.hstack(ys) if ys else np.zeros((np.size(x), 0)))
        raise
    return OptimizeResult(y=np.hstack(ys) if ys else np.zeros((np.size(x), 0)),
                          success=status >= 0, message=message)
