# simulation.py - running the loop: scenarios, divergence, metrics
"""Run the standard loop on a scenario and collect trajectories and metrics.

:func:`simulate` is :func:`control.input_output_response` with the
toolbox's conventions (a step limit in continuous time so fault steps are
resolved; divergence reported as :class:`SimulationDivergedError`).
:func:`run_scenario` builds the loop of a model for a named scenario, runs
it and returns a :class:`ScenarioResult` with its metrics
(:func:`compute_metrics`: per fault channel, output and input).
"""

from dataclasses import dataclass, field

import numpy as np
from control import InputOutputSystem, InterconnectedSystem, TimeResponseData, input_output_response

from .. import _compat
from .._batching import NotCompilableError
from .._integrate import SOLVER_OPTIONS, SolverOptions, solve_piece
from .._resources import array_bytes, require_memory
from .._validation import as_scalar, check_dt, check_params, check_time_vector
from ..blocks.faults import fault_change_times
from ..blocks.scenarios import check_scenario
from ..defaults import DEFAULT_STEP
from ..errors import SimulationDivergedError
from ..model import check_model
from ._runchecks import check_size, stiff, warn_gain_params
from .closedloop import create_ncs_iosystem
from .compiled import CompiledEvaluator, CompiledStepper, check_engine, warn_fallback
from .evaluator import LoopEvaluator
from .metrics import (
    SETTLE_TOL,
    _check_window,
    channel_change_times,
    channel_settling_times,
    default_final_window,
    default_rms_windows,
    final_abs_error,
    peak_abs,
    rms_window_key,
    settling_per_change,
    tracking_rms,
)

__all__ = ['simulate', 'run_scenario', 'ScenarioResult', 'signal_block',
           'time_vector', 'LoopEvaluator', 'exogenous_breaks', 'SOLVER_DEFAULTS']


def time_vector(duration, step):
    """Return ``0, step, ..., duration`` (inclusive, exact multiples).

    Parameters
    ----------
    duration : float
        Final time (s), > 0.
    step : float
        Sample step (s), > 0.

    Returns
    -------
    ndarray
        The samples ``k * step``, ``k = 0 .. duration / step``.

    Raises
    ------
    ValueError
        If `duration` is not a positive multiple of `step` (at least one
        step), or either is not finite and > 0; a :class:`MemoryError` too
        if the samples would not fit in memory.

    """
    duration = as_scalar(duration, 'duration', positive=True)
    step = as_scalar(step, 'step', positive=True)
    n = int(round(duration / step))
    if n < 1 or abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration must be a positive multiple of the step "
                         f"{step}; received duration={duration}")
    require_memory(array_bytes((3, n + 1)), 'time_vector',
                   f"duration={duration!r}, step={step!r}")
    return check_time_vector(np.arange(n + 1) * step, 'T')


#: Solver settings of :func:`simulate` in continuous time: with the loop
#: integrated in pieces between the exogenous signals' jumps these keep a
#: 100-s run with two fault steps within 1e-6 of a DOP853 rtol = 1e-12
#: reference (``benchmarks/bench_interconnect.py``).
SOLVER_DEFAULTS = {'method': 'DOP853', 'rtol': 1e-7, 'atol': 1e-10}


def exogenous_breaks(sys, T0=-np.inf, Tf=np.inf):
    """Return the times where a block's exogenous signal jumps (fault changes, noise samples).

    Read from the blocks' ``fault_profiles`` (their ``change_times``) and
    ``noise`` (its sample ``period``) attributes, as
    :func:`~ncsftc_control.blocks.faults.create_fault_iosystem` sets them.

    Parameters
    ----------
    sys : control.InputOutputSystem
        The loop.
    T0, Tf : float, optional
        Keep only times strictly inside ``(T0, Tf)``.

    Returns
    -------
    ndarray
        Sorted, unique.
    """
    blocks = getattr(sys, 'syslist', [sys])
    times = []
    for blk in blocks:
        times += fault_change_times(getattr(blk, 'fault_profiles', []) or [])
        period = getattr(getattr(blk, 'noise', None), 'period', None)
        if period and np.isfinite(Tf):
            k0 = max(int(np.floor(max(T0, 0.0) / period)), 0)
            k1 = int(np.ceil(Tf / period))
            times += list(np.arange(k0, k1 + 1) * period)
    times = np.unique(np.asarray(times, dtype=float))
    return times[(times > T0) & (times < Tf)]


def simulate(sys, T, U=0, X0=0, params=None, *, method=None, rtol=None,
             atol=None, max_step=None, breaks=None, solve_ivp_kwargs=None,
             engine='fast', max_steps=None):
    r"""Simulate a loop: :func:`control.input_output_response`, accurate and fast.

    In continuous time the run is integrated in pieces between the times
    where an exogenous signal jumps (the fault profile's change times and
    the noise samples, :func:`exogenous_breaks`, plus `breaks`), so the
    solver never integrates across a discontinuity, with the tolerances of
    :data:`SOLVER_DEFAULTS`.  Each piece is one
    :func:`scipy.integrate.solve_ivp` call on the loop's right-hand side,
    evaluated by :class:`LoopEvaluator` (every block once per call, in
    dependency order).  A run without breaks, with the same solver settings,
    is bitwise identical to :func:`control.input_output_response`.
    Sampled systems are stepped exactly as python-control steps them.

    Parameters
    ----------
    sys : control.InputOutputSystem
        System to simulate (typically from :func:`create_ncs_iosystem`).
    T : array_like
        Time vector (in sampled time its step must equal ``sys.dt``).
    U, X0 : array_like or float, optional
        External inputs and initial state (default 0), in the order of
        :func:`control.input_output_response`; `U` is linearly interpolated
        between the points of `T`, as there.
    params : dict, optional
        Run-time parameter overrides.  Every block of the package declares
        the parameters it reads; their values are checked before the run
        as the blocks' construction arguments are (``delay_lam`` > 0,
        ``plant_divergence_bound`` > 0, gain matrices of the right shape
        and finite, ...).  A key that no block reads raises ``ValueError``
        (with the nearest known key) unless the system holds a block that
        declares nothing (a user's own block, which may read any key).
    method, rtol, atol : optional
        Solver, relative and absolute tolerance; default
        :data:`SOLVER_DEFAULTS` (DOP853, 1e-7, 1e-10), with ``'Radau'``
        for a loop stiff at `X0`
        (:data:`~ncsftc_control._integrate.STIFF_RHO`).
    max_step : float, optional
        Largest solver step (default: none).
    breaks : array_like or False, optional
        Extra break times; ``False`` integrates in one piece.
    solve_ivp_kwargs : dict, optional
        Further solver options
        (:data:`~ncsftc_control._integrate.SOLVER_OPTIONS`).
    engine : {'fast', 'python-control', 'compiled'}, optional
        ``'python-control'`` runs :func:`control.input_output_response`
        on each piece instead (the reference path; same result, slower).
        ``'compiled'`` integrates (or steps) the loop's kernel generated
        from its blocks (:mod:`~ncsftc_control.loop.compiled`, numba; a loop
        without a compiled form runs ``'fast'`` after a warning).
    max_steps : int, optional
        Solver-step budget of the run (``'fast'``, ``'compiled'``); default
        the larger of 1e6 and 100 per sample and piece.  A run projected
        to exceed it raises
        :class:`~ncsftc_control._integrate.StepBudgetError`, after the
        default explicit method has handed over to ``'Radau'``.

    Returns
    -------
    control.TimeResponseData
        With states.

    Raises
    ------
    ValueError
        If `T` is not a finite, strictly increasing time vector of at
        least 2 samples (evenly spaced with step ``sys.dt`` for a sampled
        system), or `U`, `X0`, `params` or `solve_ivp_kwargs` are not
        valid for `sys`; a :class:`MemoryError` too if the outputs or the
        exogenous jumps over `T` would not fit in memory.
    SimulationDivergedError
        If the state leaves the plant's divergence bound or a result is not
        finite.  Its ``response`` attribute holds the run up to the
        divergence: the samples of `T` before ``time`` that were computed,
        all finite (every engine truncates the same way).

    Examples
    --------
    >>> import numpy as np
    >>> import ncsftc_control as nc
    >>> clsys = nc.create_ncs_iosystem(nc.single_link_robot())
    >>> resp = nc.simulate(clsys, np.linspace(0, 30, 3001))
    >>> float(resp.outputs[clsys.find_output('fhat[0]'), -1].round(3))
    0.5

    """
    T, X0, U, params, ivp = _check_simulate_args(
        sys, T, U, X0, params, engine, method, rtol, atol, max_step, breaks,
        solve_ivp_kwargs, max_steps)
    run = _simulate_ct if (engine == 'python-control' or not isinstance(
        sys, InterconnectedSystem)) else _simulate_fast
    if engine == 'compiled' and run is _simulate_fast:
        run = _simulate_compiled
    try:
        resp = run(sys, T, X0, U, params, ivp, breaks)
    except SimulationDivergedError as exc:
        if getattr(exc, 'response', None) is None:
            exc.response = _response_before(sys, T, X0, U, params, ivp,
                                            breaks, exc.time, run)
        raise
    states = np.atleast_2d(resp.states)
    bad = ~np.all(np.isfinite(states), axis=0)
    if bad.any():
        k = int(np.argmax(bad))
        exc = SimulationDivergedError(T[k], float('inf'), float('nan'),
                                      sys.name)
        exc.response = _head(resp, k)
        raise exc
    return resp


def _check_simulate_args(sys, T, U, X0, params, engine, method, rtol, atol,
                         max_step, breaks, solve_ivp_kwargs, max_steps):
    # Every argument of simulate checked before any work.
    if not isinstance(sys, InputOutputSystem):
        raise TypeError("sys must be a python-control system; received "
                        f"{type(sys).__name__}")
    if engine not in ('fast', 'python-control', 'compiled'):
        raise ValueError("engine must be 'fast' or 'python-control' (or "
                         f"'compiled', numba's kernel); received {engine!r}")
    if engine == 'compiled':
        check_engine(engine)            # numba is installed
    sampled = sys.isdtime(strict=True)
    T = check_time_vector(T, 'T', dt=sys.dt if sampled else None)
    params = check_params(sys, params)
    warn_gain_params(params, stacklevel=4)
    X0 = _state_vector(sys, X0)
    Uf = _input_array(sys, T, U)
    if not np.all(np.isfinite(Uf)):
        raise ValueError("U must have finite entries; received non-finite "
                         "values")
    ivp = SolverOptions(SOLVER_DEFAULTS)
    if solve_ivp_kwargs is not None and not isinstance(solve_ivp_kwargs, dict):
        raise TypeError("solve_ivp_kwargs must be a dict; received "
                        f"{type(solve_ivp_kwargs).__name__}")
    unknown = sorted(set(solve_ivp_kwargs or {}) - set(SOLVER_OPTIONS), key=str)
    if unknown:
        raise ValueError(f"solve_ivp_kwargs must hold solver options of "
                         f"{list(SOLVER_OPTIONS)}; received the unknown "
                         f"key(s) {unknown}")
    ivp.update(solve_ivp_kwargs or {})
    ivp.auto = method is None and 'method' not in (solve_ivp_kwargs or {})
    for key, val in (('method', method), ('rtol', rtol), ('atol', atol),
                     ('max_step', max_step)):
        if val is not None:
            ivp[key] = val
    methods = _compat.ivp_methods()
    if isinstance(ivp['method'], str) and ivp['method'] not in methods:
        raise ValueError(f"method must be one of {sorted(methods)}; received "
                         f"{ivp['method']!r}")
    for key in ('rtol', 'atol', 'max_step', 'first_step'):
        if key in ivp and not (key == 'atol' and np.ndim(ivp[key])):
            ivp[key] = as_scalar(ivp[key], key, positive=True)
    if max_steps is not None:
        ivp.max_steps = as_scalar(max_steps, 'max_steps', integer=True,
                                  positive=True)
    if breaks is not None and breaks is not False:
        try:
            extra = np.asarray(breaks, dtype=float).reshape(-1)
        except (TypeError, ValueError):
            raise TypeError("breaks must be False or an array of times; "
                            f"received {type(breaks).__name__}") from None
        if not np.all(np.isfinite(extra)):
            raise ValueError(f"breaks must be finite times; received {extra!r}")
    check_size(sys, T, breaks)
    if ivp.auto and sys.isctime() and stiff(sys, T[0], X0, Uf[:, 0], params):
        ivp['method'] = 'Radau'
    return T, X0, U, params, ivp


def _state_vector(sys, X0):
    # X0: a scalar (every state) or one finite value per state.
    try:
        x = np.asarray(X0, dtype=float)
    except (TypeError, ValueError):
        raise TypeError("X0 must be a number or an array of "
                        f"{sys.nstates} numbers; received "
                        f"{type(X0).__name__}") from None
    if x.ndim == 0:
        x = np.full(sys.nstates, float(x))
    x = x.reshape(-1) if x.size == sys.nstates else x
    if x.shape != (sys.nstates,):
        raise ValueError(f"X0 must have {sys.nstates} entries (one per state "
                         f"of {sys.name!r}); received shape {x.shape}")
    if not np.all(np.isfinite(x)):
        k = int(np.flatnonzero(~np.isfinite(x))[0])
        raise ValueError(f"X0 must have finite entries; received {float(x[k])!r} "
                         f"for the state {sys.state_labels[k]!r}")
    return x


def _head(resp, k):
    # The first k samples of a response.
    ninp = np.atleast_2d(resp.inputs).shape[0] if resp.inputs is not None \
        and np.size(resp.inputs) else 0
    return TimeResponseData(
        resp.time[:k], np.atleast_2d(resp.outputs)[:, :k],
        np.atleast_2d(resp.states)[:, :k],
        np.atleast_2d(resp.inputs)[:, :k] if ninp else np.zeros((0, k)),
        issiso=False, output_labels=resp.output_labels,
        input_labels=resp.input_labels, state_labels=resp.state_labels,
        sysname=resp.sysname, title=resp.title, return_x=True)


def _response_before(sys, T, X0, U, params, ivp, breaks, time, run):
    # The run on the samples before `time`, for an engine that cannot stop
    # where the divergence is detected (python-control's own loop).
    keep = int(np.sum(T < time))
    while keep >= 2:
        Uk = (np.asarray(U)[..., :keep] if np.ndim(U)
              and np.shape(U)[-1] == T.size else U)
        try:
            return run(sys, T[:keep], X0, Uk, params, ivp, breaks)
        except SimulationDivergedError as exc:
            keep = min(keep - 1, int(np.sum(T < exc.time)))
    return None


def _pieces(sys, T, breaks):
    if not sys.isctime() or breaks is False:
        return [T[0], T[-1]]
    cut = list(exogenous_breaks(sys, T[0], T[-1]))
    if breaks is not None:
        extra = np.asarray(breaks, dtype=float).reshape(-1)
        cut += [b for b in extra if T[0] < b < T[-1]]
    return [T[0]] + sorted(set(cut)) + [T[-1]]


def _input_array(sys, T, U):
    U = np.asarray(U, dtype=float)
    if U.ndim == 0 or U.size == 0:
        return np.full((sys.ninputs, T.size), float(U) if U.size else 0.0)
    U = U.reshape(-1, T.size) if U.size == sys.ninputs * T.size else U
    if U.ndim == 1 and U.size == sys.ninputs:
        return np.outer(U, np.ones(T.size))
    if U.shape != (sys.ninputs, T.size):
        raise ValueError(f"U must have shape ({sys.ninputs}, {T.size}) (one row "
                         f"per input of {sys.name!r}); received shape {U.shape}")
    return U


def _simulate_ct(sys, T, X0, U, params, ivp, breaks):
    # python-control on each piece, the state carried over.
    edges = _pieces(sys, T, breaks)
    if len(edges) == 2:
        opts = ({k: v for k, v in ivp.items()} if sys.isctime() else None)
        return input_output_response(sys, T, U, X0, params=params or {},
                                     solve_ivp_kwargs=opts, return_states=True)
    Uf = _input_array(sys, T, U)
    x = X0
    ts, ys, xs, us = [], [], [], []
    for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
        last = k == len(edges) - 2
        sel = (T >= a) & ((T <= b) if last else (T < b))
        tp = np.unique(np.concatenate([[a], T[sel], [b]]))
        Up = np.vstack([np.interp(tp, T, row) for row in Uf]) if sys.ninputs \
            else 0
        r = input_output_response(sys, tp, Up, x, params=params or {},
                                  solve_ivp_kwargs=dict(ivp), return_states=True)
        keep = np.isin(tp, T[sel])
        ts.append(tp[keep])
        ys.append(np.atleast_2d(r.outputs)[:, keep])
        xs.append(np.atleast_2d(r.states)[:, keep])
        us.append(np.atleast_2d(r.inputs)[:, keep] if sys.ninputs
                  else np.zeros((0, keep.sum())))
        x = np.atleast_2d(r.states)[:, -1]
    return TimeResponseData(
        np.concatenate(ts), np.hstack(ys), np.hstack(xs), np.hstack(us),
        params=params, issiso=sys.issiso(), output_labels=sys.output_labels,
        input_labels=sys.input_labels, state_labels=sys.state_labels,
        sysname=sys.name, title="Input/output response for " + sys.name,
        return_x=True)


def _simulate_compiled(sys, T, X0, U, params, ivp, breaks):
    # engine='compiled': the loop's compiled kernel, evaluated as LoopEvaluator
    def evaluator(loop):
        try:
            return (CompiledStepper if loop.isdtime(strict=True)
                    else CompiledEvaluator)(loop)
        except NotCompilableError as exc:
            warn_fallback(exc)
            return LoopEvaluator(loop)
    return _simulate_fast(sys, T, X0, U, params, ivp, breaks, evaluator)


def _simulate_fast(sys, T, X0, U, params, ivp, breaks, evaluator=LoopEvaluator):
    X0, _ = _compat.process_vector_argument(X0, "X0", sys.nstates)
    X0 = np.asarray(X0, dtype=float)
    Uf = _input_array(sys, T, U)
    _compat.update_params(sys, params)
    ev = evaluator(sys)
    nu = sys.ninputs

    def ufun(t):      # python-control's interpolation of U, verbatim
        idx = np.clip(np.searchsorted(T, t, side='left'), 1, len(T) - 1)
        dt = (t - T[idx - 1]) / (T[idx] - T[idx - 1])
        return Uf[..., idx - 1] * (1. - dt) + Uf[..., idx] * dt

    if sys.isdtime(strict=True):
        if not np.isclose(T[1] - T[0], sys.dt) and sys.dt is not True:
            raise ValueError("Time steps `T` must be equal to sampling time")
        x = X0
        Y = np.empty((sys.noutputs, T.size))
        Xs = np.empty((sys.nstates, T.size))
        for k, t in enumerate(T):
            Xs[:, k] = x
            try:
                y, x = ev.step(t, x, ufun(t) if nu else ())
            except SimulationDivergedError as exc:
                exc.response = _response(sys, T[:k], Y[:, :k], Xs[:, :k],
                                         Uf[:, :k], params)
                raise
            Y[:, k] = y
        success, message = True, None
    else:
        if nu:
            def rhs(t, x):
                return ev.rhs(t, x, ufun(t))
        else:
            rhs = ev.rhs
        edges = _pieces(sys, T, breaks)
        budget = ivp.budget(T[0], T[-1], T.size + len(edges))
        x = X0
        Xs = np.empty((sys.nstates, T.size))
        success, message = True, None
        for k, (a, b) in enumerate(zip(edges[:-1], edges[1:], strict=True)):
            last = k == len(edges) - 2
            sel = np.flatnonzero((T >= a) & ((T <= b) if last else (T < b)))
            t_eval = T[sel]
            if t_eval.size and t_eval[-1] != b:
                t_eval = np.append(t_eval, b)
            elif not t_eval.size:
                t_eval = np.array([b])
            try:
                sol = solve_piece(rhs, a, b, x, t_eval, ivp, budget)
            except SimulationDivergedError as exc:
                # keep the samples the solver had reached (all finite)
                reached = min(exc.partial.shape[1], sel.size)
                Xs[:, sel[:reached]] = exc.partial[:, :reached]
                done = int(np.sum(T < a)) + reached
                exc.response = _outputs_of(sys, ev, T[:done], Xs[:, :done],
                                           Uf[:, :done], ufun, nu, params)
                raise
            if not sol.success:
                raise RuntimeError("solve_ivp failed: " + sol.message)
            Xs[:, sel] = sol.y[:, :sel.size]
            x = sol.y[:, -1]
        return _outputs_of(sys, ev, T, Xs, Uf, ufun, nu, params,
                           success=success, message=message)
    return _response(sys, T, Y, Xs, Uf, params, success, message)


def _outputs_of(sys, ev, T, Xs, Uf, ufun, nu, params, success=True,
                message=None):
    Y = np.empty((sys.noutputs, T.size))
    for k, t in enumerate(T):
        Y[:, k] = ev.output(t, Xs[:, k], ufun(t) if nu else ())
    return _response(sys, T, Y, Xs, Uf, params, success, message)


def _response(sys, T, Y, Xs, Uf, params, success=True, message=None):
    return TimeResponseData(
        T, Y, Xs, Uf, params=params, issiso=sys.issiso(),
        output_labels=sys.output_labels, input_labels=sys.input_labels,
        state_labels=sys.state_labels, sysname=sys.name,
        title="Input/output response for " + sys.name, return_x=True,
        success=success, message=message)


def signal_block(resp, prefix):
    """Return the rows of a response's outputs whose labels are ``prefix[i]``.

    Parameters
    ----------
    resp : control.TimeResponseData
        A response.
    prefix : str
        E.g. ``'y'`` or ``'fhat'``.

    Returns
    -------
    ndarray, shape (k, N)
        The rows of that signal family.

    """
    labels = resp.output_labels
    rows = [i for i, lab in enumerate(labels) if lab.split('[')[0] == prefix]
    return np.atleast_2d(resp.outputs)[rows]


@dataclass
class ScenarioResult:
    """Trajectories and metrics of one scenario run.

    Attributes
    ----------
    scenario, config : str
        Scenario name and loop configuration.
    t : ndarray, shape (N,)
        Sample times; for a diverged run those before the divergence.
    y, yd, fhat, f, u : ndarray, shape (signals, N)
        Truncated at the divergence time if the run diverged.
    diverged : bool
        True if the run diverged.
    diverged_at : float or None
        Time at which the divergence was detected (s).
    diverged_norm : float or None
        State norm at that time (``SimulationDivergedError.norm``).
    metrics : dict
        :func:`compute_metrics` of the run.
    windows : list of tuple of float
        The RMS windows of ``metrics``.

    """

    scenario: str
    config: str
    t: np.ndarray
    y: np.ndarray
    yd: np.ndarray
    fhat: np.ndarray
    f: np.ndarray
    u: np.ndarray
    diverged: bool = False
    diverged_at: float = None
    metrics: dict = field(default_factory=dict)
    windows: list = field(default_factory=list)
    diverged_norm: float = None


def compute_metrics(t, y, yd, f, fhat, u, change_times, diverged, *,
                    windows=None, duration=None, changes_per_channel=None,
                    final_window=None, tol=SETTLE_TOL):
    r"""The metric dict of a run, per fault channel, output and input.

    Keys (``l`` fault channels, ``p`` outputs, ``m`` inputs):

    ``fault_est_settle_s``
        List over `change_times`: the settling time after that change of
        the slowest channel that changes then (for one channel: that
        channel's); None if it never settles, or the change is after the
        run.
    ``fault_est_settle_s_ch{j}``
        For each channel ``j``: its settling time after each of its own
        changes inside the run
        (:func:`~ncsftc_control.loop.metrics.channel_settling_times`), so
        another channel's change does not cut its window.
    ``fault_est_final_abs_err``
        Mean ``|fhat - f|`` over the final window: a float if ``l == 1``,
        else a list per channel.
    ``fault_est_final_abs_err_per_channel``
        The same, always a list of ``l``.
    ``track_rms_{t0:g}_{t1:g}``
        For each RMS window, the RMS of ``y - yd`` per output (a list of
        ``p``; None entries if the window holds no sample).
    ``peak_u``, ``peak_u_per_input``
        Largest ``|u|`` over all inputs, and per input.
    ``diverged``
        bool.

    Parameters
    ----------
    t : ndarray, shape (N,)
        Times (s), increasing.
    y, yd : ndarray, shape (p, N)
        Outputs and references.
    f, fhat : ndarray, shape (l, N)
        True and estimated faults.
    u : ndarray, shape (m, N)
        Control inputs.
    change_times : list of float
        Fault change times (the union over the channels).
    diverged : bool
        Whether the run diverged (the signals end before its duration).
    windows : sequence of (t0, t1), optional
        RMS windows (s).  Default
        :func:`~ncsftc_control.loop.metrics.default_rms_windows` of `duration`
        and `change_times`.
    duration : float, optional
        The run's intended length (s), default ``t[-1] - t[0]``; pass it for
        a diverged (truncated) run so the default windows are those of the
        full run.
    changes_per_channel : sequence of sequence of float, optional
        Each channel's change times (its profile's ``change_times``; those
        after ``t[0] + duration`` are dropped).  Default:
        :func:`~ncsftc_control.loop.metrics.channel_change_times` of `f` (the
        times of `change_times` inside the run where that channel changes;
        exact for faults constant between changes).
    final_window : float, optional
        Length (s) of the final-error window, ending at ``t[-1]``; default
        :func:`~ncsftc_control.loop.metrics.default_final_window` of `duration`.
    tol : float, optional
        Settling band relative to each change's size (default 0.05).

    Returns
    -------
    dict
        The keys above.

    """
    t = np.asarray(t, dtype=float)
    f, fhat = np.atleast_2d(f), np.atleast_2d(fhat)
    changes = sorted(float(c) for c in change_times)
    duration = (float(t[-1] - t[0]) if duration is None
                else as_scalar(duration, 'duration', positive=True))
    if windows is None:
        windows = default_rms_windows(duration, changes, start=float(t[0]))
    if changes_per_channel is None:
        changes_per_channel = channel_change_times(t, f, changes)
    end = float(t[0]) + duration
    changes_per_channel = [sorted(float(c) for c in ch if c <= end)
                           for ch in changes_per_channel]
    if len(changes_per_channel) != f.shape[0]:
        raise ValueError(f"changes_per_channel must give {f.shape[0]} lists "
                         "(one per fault channel); received "
                         f"{len(changes_per_channel)}")
    per_channel = channel_settling_times(t, f, fhat, changes_per_channel, tol)
    final_window = (default_final_window(duration) if final_window is None
                    else as_scalar(final_window, 'final_window', positive=True))
    final = final_abs_error(t, f, fhat, final_window)
    out = {
        'fault_est_settle_s': settling_per_change(changes, changes_per_channel,
                                                  per_channel),
    }
    for j, settle in enumerate(per_channel):
        out[f'fault_est_settle_s_ch{j}'] = settle
    out.update({
        'fault_est_final_abs_err': final[0] if len(final) == 1 else final,
        'fault_est_final_abs_err_per_channel': final,
    })
    for win in windows:
        key = rms_window_key(win)
        out[key] = tracking_rms(t, y, yd, *win)
    u = np.atleast_2d(u)
    out['peak_u'] = peak_abs(u)
    out['peak_u_per_input'] = [peak_abs(row) for row in u]
    out['diverged'] = bool(diverged)
    return out


__all__.append('compute_metrics')


def run_scenario(scenario='case1', *, model=None, duration=100.0, dt=0,
                 step=DEFAULT_STEP, seed=0, gains=None, config='ftc',
                 compensation=True, max_step=None, windows=None, **kwargs):
    """Build the loop for a named scenario, simulate it, compute metrics.

    Parameters
    ----------
    scenario : str, optional
        One of :data:`~ncsftc_control.blocks.scenarios.SCENARIOS` (default
        ``'case1'``).
    model : NCSModel
        The plant (required: there is no default model).
    duration : float, optional
        Length of the run (s), default 100.
    dt : float, optional
        0 (continuous, default) or the sample time of a sampled loop.
    step : float, optional
        Output sample step in continuous time (default
        :data:`~ncsftc_control.defaults.DEFAULT_STEP`); equals `dt` in
        sampled time.
    seed : int, optional
        Seed of the disturbance and noise.
    gains : LoopGains, optional
        Default: the designed gains.
    config : str, optional
        Label stored in the result.
    compensation : bool, optional
        False gives the loop without fault compensation (L3 = 0).
    max_step : float, optional
        Largest solver step in continuous time; default none (the run is
        integrated in pieces between the fault changes and noise samples,
        see :func:`simulate`).
    windows : sequence of (t0, t1), optional
        RMS windows of the metrics (default: derived from `duration` and the
        fault change times, see :func:`compute_metrics`).
    **kwargs
        Passed to :func:`create_ncs_iosystem` (replacement blocks).

    Returns
    -------
    ScenarioResult
        A run that diverges is returned truncated with ``diverged=True``.

    Raises
    ------
    TypeError
        If `model` is missing or not an NCSModel.

    """
    check_scenario(scenario)
    if model is None:
        raise TypeError("model must be an NCSModel: run_scenario has no "
                        "default model; received None")
    check_model(model)
    dt = check_dt(dt)
    duration = as_scalar(duration, 'duration', positive=True)
    T = time_vector(duration, dt if dt else step)       # before any work
    if not isinstance(compensation, (bool, np.bool_)):
        raise TypeError("compensation must be True or False; received "
                        f"{compensation!r}")
    clsys = create_ncs_iosystem(model, gains=gains, scenario=scenario,
                                seed=seed, dt=dt, compensation=compensation,
                                **kwargs)
    exo = clsys.syslist[0]
    profiles = list(getattr(exo, 'fault_profiles', []) or [])
    changes = fault_change_times(profiles)
    per_channel = ([list(p.change_times) for p in profiles]
                   if len(profiles) == model.l else None)
    diverged_at = norm = None
    try:
        resp = simulate(clsys, T, max_step=max_step)
    except SimulationDivergedError as exc:
        diverged_at, norm = exc.time, exc.norm
        resp = exc.response
    t, out = _scenario_signals(clsys, resp)
    if windows is None:
        windows = default_rms_windows(duration, changes)
    else:
        windows = [_check_window(w, f'windows[{k}]')
                   for k, w in enumerate(windows)]
    res = ScenarioResult(scenario=scenario, config=config, t=t,
                         diverged=diverged_at is not None,
                         diverged_at=diverged_at, diverged_norm=norm,
                         windows=list(windows), **out)
    res.metrics = _run_metrics(res, changes, windows, duration, per_channel)
    return res


def _run_metrics(res, changes, windows, duration, per_channel=None):
    # The metrics of a run; a run that diverged before its second sample has
    # every metric None (the same keys).
    if res.t.size >= 2:
        return compute_metrics(res.t, res.y, res.yd, res.f, res.fhat, res.u,
                               changes, res.diverged, windows=windows,
                               duration=duration,
                               changes_per_channel=per_channel)
    two = np.array([0.0, 1.0])
    keys = compute_metrics(two, *(np.zeros((max(len(getattr(res, k)), 1), 2))
                                  for k in ('y', 'yd', 'f', 'fhat', 'u')),
                           [], True, windows=windows, duration=duration)
    out = dict.fromkeys(keys)
    out['diverged'] = True
    return out


def _scenario_signals(clsys, resp):
    # Time and signal blocks of a (possibly truncated, possibly empty) run;
    # every block keeps its number of rows.
    names = ('y', 'yd', 'fhat', 'f', 'u')
    if resp is not None:
        return resp.time, {k: signal_block(resp, k) for k in names}
    rows = {k: sum(lab.split('[')[0] == k for lab in clsys.output_labels)
            for k in names}
    return np.zeros(0), {k: np.zeros((rows[k], 0)) for k in names}

