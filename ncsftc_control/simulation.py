# simulation.py - running the loop: scenarios, divergence, metrics
"""Run the standard loop on a scenario and collect trajectories and metrics.

:func:`simulate` is :func:`control.input_output_response` with the
toolbox's conventions (a step limit in continuous time so fault steps are
resolved; divergence reported as :class:`SimulationDivergedError`).
:func:`run_scenario` builds the loop for a named scenario, runs it and
returns a :class:`ScenarioResult` with the metrics of the paper's figures.
"""

from dataclasses import dataclass, field

import numpy as np
from control import input_output_response

from ._validation import as_scalar, check_dt
from .closedloop import create_ncs_iosystem
from .errors import SimulationDivergedError
from .faults import SCENARIOS, fault_change_times
from .metrics import fault_settling_times, final_abs_error, peak_abs, tracking_rms
from .robot import single_link_robot

__all__ = ['simulate', 'run_scenario', 'ScenarioResult', 'signal_block',
           'time_vector']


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

    """
    duration = as_scalar(duration, 'duration', positive=True)
    step = as_scalar(step, 'step', positive=True)
    n = int(round(duration / step))
    if abs(n * step - duration) > 1e-9 * max(1.0, duration):
        raise ValueError(f"duration must be a multiple of the step {step}; "
                         f"received duration={duration}")
    return np.arange(n + 1) * step


def simulate(sys, T, X0=0, U=0, params=None, *, max_step=None, **kwargs):
    """Simulate a loop with :func:`control.input_output_response`.

    Parameters
    ----------
    sys : control.InputOutputSystem
        System to simulate (typically from :func:`create_ncs_iosystem`).
    T : array_like
        Time vector (in sampled time its step must equal ``sys.dt``).
    X0, U : array_like or float, optional
        Initial state and inputs (default 0).
    params : dict, optional
        Parameter overrides.
    max_step : float, optional
        Largest solver step in continuous time (default: the step of `T`),
        so that fault steps and noise samples are resolved.
    **kwargs
        Passed to :func:`control.input_output_response`.

    Returns
    -------
    control.TimeResponseData

    Raises
    ------
    SimulationDivergedError
        If the state leaves the plant's divergence bound or a result is not
        finite.

    """
    T = np.asarray(T, dtype=float)
    if sys.isctime():
        ivp = dict(kwargs.pop('solve_ivp_kwargs', {}))
        ivp.setdefault('max_step', max_step if max_step is not None
                       else float(np.min(np.diff(T))))
        kwargs['solve_ivp_kwargs'] = ivp
    resp = input_output_response(sys, T, U, X0, params=params or {}, **kwargs)
    states = np.atleast_2d(resp.states)
    bad = ~np.all(np.isfinite(states), axis=0)
    if bad.any():
        k = int(np.argmax(bad))
        raise SimulationDivergedError(T[k], float('inf'), float('nan'),
                                      sys.name)
    return resp


def signal_block(resp, prefix):
    """Rows of a response's outputs whose labels are ``prefix[i]``.

    Parameters
    ----------
    resp : control.TimeResponseData
    prefix : str
        e.g. ``'y'`` or ``'fhat'``.

    Returns
    -------
    ndarray, shape (k, N)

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
    y, yd, fhat, f, u : ndarray, shape (signals, N)
        Truncated at the divergence time if the run diverged.
    diverged : bool
    diverged_at : float or None
    metrics : dict
        ``fault_est_settle_s``, ``fault_est_final_abs_err``,
        ``track_rms_60_100``, ``track_rms_5_20``, ``peak_u``, ``diverged``.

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


def compute_metrics(t, y, yd, f, fhat, u, change_times, diverged):
    """The standard metric dict of a run (see :class:`ScenarioResult`).

    Parameters
    ----------
    t : ndarray, shape (N,)
    y, yd, f, fhat, u : ndarray, shape (signals, N)
    change_times : list of float
    diverged : bool

    Returns
    -------
    dict

    """
    inside = [tc for tc in change_times if tc <= t[-1]]
    settle = fault_settling_times(t, f[0], fhat[0], inside) if inside else []
    settle += [None] * (len(change_times) - len(inside))
    final = final_abs_error(t, f, fhat)
    return {
        'fault_est_settle_s': settle,
        'fault_est_final_abs_err': final[0] if len(final) == 1 else final,
        'track_rms_60_100': tracking_rms(t, y, yd, 60.0, 100.0),
        'track_rms_5_20': tracking_rms(t, y, yd, 5.0, 20.0),
        'peak_u': peak_abs(u),
        'diverged': bool(diverged),
    }


__all__.append('compute_metrics')


def run_scenario(scenario='case1', *, model=None, duration=100.0, dt=0,
                 step=0.01, seed=0, gains=None, config='ftc',
                 compensation=True, max_step=None, **kwargs):
    """Build the loop for a named scenario, simulate it, compute metrics.

    Parameters
    ----------
    scenario : str, optional
        One of ``case1``, ``case2``, ``case2-disturbed``, ``nofault``.
    model : NCSModel, optional
        Default: :func:`single_link_robot`.
    duration : float, optional
        Length of the run (s), default 100.
    dt : float, optional
        0 (continuous, default) or the sample time of a sampled loop.
    step : float, optional
        Output sample step in continuous time (default 0.01 s); equals `dt`
        in sampled time.
    seed : int, optional
        Seed of the disturbance and noise.
    gains : LoopGains, optional
        Default: the designed gains.
    config : str, optional
        Label stored in the result.
    compensation : bool, optional
        False gives the loop without fault compensation (L3 = 0).
    max_step : float, optional
        Largest solver step in continuous time; default 0.05 s, or the
        noise sample period when the scenario has measurement noise.
    **kwargs
        Passed to :func:`create_ncs_iosystem` (replacement blocks).

    Returns
    -------
    ScenarioResult
        A run that diverges is returned truncated with ``diverged=True``.

    """
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {list(SCENARIOS)}; "
                         f"received {scenario!r}")
    dt = check_dt(dt)
    model = single_link_robot() if model is None else model
    clsys = create_ncs_iosystem(model, gains=gains, scenario=scenario,
                                seed=seed, dt=dt, compensation=compensation,
                                **kwargs)
    T = time_vector(duration, dt if dt else step)
    exo = clsys.syslist[0]
    changes = fault_change_times(getattr(exo, 'fault_profiles', []))
    if max_step is None:
        noise = getattr(exo, 'noise', None)
        max_step = min(0.05, getattr(noise, 'period', 0.05))
    diverged_at = None
    try:
        resp = simulate(clsys, T, max_step=max_step)
        t = T
        out = {k: signal_block(resp, k) for k in ('y', 'yd', 'fhat', 'f', 'u')}
    except SimulationDivergedError as exc:
        diverged_at = exc.time
        t = T[T < exc.time] if np.any(T < exc.time) else T[:2]
        out = _rerun_truncated(clsys, t, max_step)
    res = ScenarioResult(scenario=scenario, config=config, t=t,
                         diverged=diverged_at is not None,
                         diverged_at=diverged_at, **out)
    res.metrics = compute_metrics(t, res.y, res.yd, res.f, res.fhat, res.u,
                                  changes, res.diverged)
    return res


def _rerun_truncated(clsys, t, max_step):
    # Re-run up to just before the divergence so the trajectory is returned.
    try:
        resp = simulate(clsys, t, max_step=max_step)
        return {k: signal_block(resp, k) for k in ('y', 'yd', 'fhat', 'f', 'u')}
    except SimulationDivergedError:
        nan = np.full((1, t.size), np.nan)
        return {k: nan for k in ('y', 'yd', 'fhat', 'f', 'u')}

