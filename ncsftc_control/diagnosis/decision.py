# decision.py - alarms and isolation from evaluated residuals
r"""The decision: evaluated residuals :math:`\theta` become alarms and an isolation.

* :class:`Decision`: thresholds, hold time, latching and the fault
  signature used for isolation.
* :func:`create_decision_iosystem` makes it a block with outputs
  ``alarm[j]`` and ``isolated`` (0: no alarm, ``j + 1``: fault ``j``, -1: an
  alarm pattern no single fault explains); :func:`decide` applies the same
  step function to arrays.
* :func:`isolate`: the isolation decision of alarm patterns;
  :func:`held_statistic`: the hold-filtered statistic whose exceedance is
  the alarm, used to calibrate thresholds.

Thresholds are fixed, or computed by
:func:`~ncsftc_control.diagnosis.thresholds.analytic_threshold` or
:func:`~ncsftc_control.diagnosis.calibration.calibrate_threshold`.
"""

from dataclasses import dataclass

import numpy as np
from control import nlsys
from numpy.lib.stride_tricks import sliding_window_view

from .._validation import as_scalar, check_dt, reject_kwargs, signal_labels

__all__ = ['Decision', 'create_decision_iosystem', 'decide', 'isolate',
           'held_statistic']


@dataclass(frozen=True)
class Decision:
    r"""Threshold decision with hold time, latching and isolation.

    Channel :math:`i` raises ``alarm[i]`` once :math:`\theta_i > \tau_i`
    has held for `hold` seconds (sampled: on ``hold/dt + 1`` consecutive
    samples; ``hold = 0``: at the first sample above).  With `latch` the
    alarm stays on.  The isolation decision is taken once,
    `isolation_delay` seconds after the first alarm, from the channels that
    are above their thresholds at that instant (the alarm pattern), by
    comparing the pattern with the columns of `signature` (residuals x
    faults): ``j + 1`` if it equals column :math:`j` only, -1 if it equals
    no column or several (or no channel is above any more); 0 until then.
    A delay lets the transient that a fault leaves on the other faults'
    residuals die out (their DC gain is zero for an unbiased estimator).

    Parameters
    ----------
    threshold : float or array_like, shape (nr,)
        Thresholds :math:`\tau_i` (> 0).
    hold : float, optional
        Hold time (s), >= 0.
    latch : bool, optional
        Keep alarms on (default True).
    signature : array_like of bool, shape (nr, l), optional
        Default: the identity (residual :math:`j` is fault :math:`j`'s
        estimate ``fhat[j]``).
    isolation_delay : float, optional
        Seconds between the first alarm and the isolation decision (>= 0).
    reset : float, optional
        Continuous time only: time constant (s) with which the hold timer
        resets after :math:`\theta` falls below the threshold (default
        0.01 s).
    """

    threshold: object
    hold: float = 0.0
    latch: bool = True
    signature: object = None
    isolation_delay: float = 0.0
    reset: float = 0.01

    def __post_init__(self):
        tau = np.atleast_1d(np.asarray(self.threshold, dtype=float))
        if tau.ndim != 1 or tau.size == 0 or not np.all(np.isfinite(tau)) \
                or np.any(tau <= 0):
            raise ValueError("threshold must be a positive number or a 1-D "
                             f"array of positive numbers; received "
                             f"{self.threshold!r}")
        object.__setattr__(self, 'threshold', tau)
        as_scalar(self.hold, 'hold', nonnegative=True)
        as_scalar(self.isolation_delay, 'isolation_delay', nonnegative=True)
        as_scalar(self.reset, 'reset', positive=True)
        nr = tau.size
        if self.signature is None:
            sig = np.eye(nr, dtype=bool)
        else:
            sig = np.asarray(self.signature)
            if sig.ndim != 2 or sig.shape[0] != nr:
                raise ValueError(f"signature must have shape ({nr}, l) (one "
                                 f"row per threshold); received shape "
                                 f"{sig.shape}")
            sig = sig.astype(bool)
        object.__setattr__(self, 'signature', sig)

    @property
    def nr(self):
        """Number of residual channels."""
        return self.threshold.size

    def steps(self, dt):
        """Hold time and isolation delay in samples (rounded).

        Parameters
        ----------
        dt : float
            Sample time (s).

        Returns
        -------
        (int, int)
            ``round(hold / dt)`` and ``round(isolation_delay / dt)``.
        """
        return (int(round(self.hold / dt)),
                int(round(self.isolation_delay / dt)))

    def step(self, state, theta, H, K):
        """One sampled step of the decision.

        Parameters
        ----------
        state : ndarray, shape (..., 2 nr + 2)
            The samples above threshold and the latched flag of each
            channel, the samples since the first alarm (-1 before) and the
            frozen isolation decision.
        theta : ndarray, shape (..., nr)
            Evaluated residuals at this sample.
        H, K : int
            Hold time and isolation delay in samples (:meth:`steps`).

        Returns
        -------
        state : ndarray, shape (..., 2 nr + 2)
            The next state.
        alarm : ndarray of bool, shape (..., nr)
            Alarm of each channel at this sample.
        isolated : ndarray of int, shape (...)
            Isolation decision: ``j + 1`` (fault `j` isolated), 0 (no
            alarm) or -1 (not isolable, or not decided yet).
        """
        nr = self.nr
        count, latched = state[..., :nr], state[..., nr:2 * nr] > 0
        since, frozen = state[..., 2 * nr], state[..., 2 * nr + 1]
        above = theta > self.threshold
        count = np.where(above, count + 1, 0.0)
        raw = count > H
        latched = latched | raw
        alarm = latched if self.latch else raw
        since = np.where(since >= 0, since + 1,
                         np.where(latched.any(axis=-1), 0.0, -1.0))
        iso = isolate(raw, self.signature)
        iso = np.where(iso == 0, -1, iso)
        decided = np.where(since == K, iso, frozen)
        out = np.concatenate([count, latched.astype(float), since[..., None],
                              decided[..., None]], axis=-1)
        return out, alarm, decided.astype(int)


def isolate(alarm, signature):
    """Isolation decision of alarm patterns: j + 1, 0 (no alarm) or -1.

    Parameters
    ----------
    alarm : array_like of bool, shape (..., nr)
        Alarm patterns.
    signature : array_like of bool, shape (nr, l)
        Which residuals each fault reaches (a structure matrix of
        :class:`~ncsftc_control.diagnosis.residuals.FaultSignature`).

    Returns
    -------
    ndarray of int, shape (...)
        ``j + 1`` where the pattern equals the column of fault `j` and of
        no other fault, 0 where no residual alarms, -1 otherwise.
    """
    alarm = np.asarray(alarm, dtype=bool)
    sig = np.asarray(signature, dtype=bool)
    match = np.all(alarm[..., :, None] == sig, axis=-2)
    nmatch = match.sum(axis=-1)
    out = np.where(nmatch == 1, np.argmax(match, axis=-1) + 1, -1)
    return np.where(alarm.any(axis=-1), out, 0).astype(int)


def _check_decision(decision):
    if not isinstance(decision, Decision):
        raise TypeError("decision must be a Decision; received "
                        f"{type(decision).__name__}")
    return decision


def create_decision_iosystem(decision, *, inputs=None, outputs=None,
                             states=None, name='decision', dt=0, **kwargs):
    r"""Decision block: ``theta[i]`` -> ``alarm[i]`` (0/1) and ``isolated``.

    Parameters
    ----------
    decision : Decision
        Thresholds, hold time, latching, signature and isolation delay.
    inputs : str or list of str, optional
        Default ``'theta[{i}]'``.
    outputs : list of str, optional
        Default ``alarm[i]`` then ``isolated``.
    states : list of str, optional
        Default ``count[i]``, ``latched[i]``, ``since``, ``iso`` (sampled:
        samples above the threshold, latched flags, samples since the first
        alarm, frozen isolation decision); continuous: ``count[i]``
        (seconds above), ``latched[i]`` (seconds in alarm), ``since``
        (seconds since the first alarm).
    name : str, optional
        System name (default ``'decision'``).
    dt : float, optional
        0 (continuous, default) or the sample time.  In continuous time the
        hold timer is :math:`\dot c = 1` above the threshold and
        :math:`\dot c = -c/` ``reset`` below it; the alarm is
        :math:`c \ge` ``hold``, and ``isolated`` is the isolation of the
        current pattern once ``since >= isolation_delay`` (not frozen);
        simulate with a step limit (the decision times are resolved to it).
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.NonlinearIOSystem
        The decision block.

    Examples
    --------
    >>> from ncsftc_control.diagnosis import Decision, create_decision_iosystem
    >>> dec = create_decision_iosystem(Decision([0.1, 0.1]), dt=0.01)
    >>> dec.output(0, [0] * 6, [0.5, 0.0]).tolist()   # fault 0 isolated
    [1.0, 0.0, 1.0]
    """
    reject_kwargs(kwargs)
    decision = _check_decision(decision)
    dt = check_dt(dt, block='decision')
    nr = decision.nr
    inputs = signal_labels(inputs, 'inputs', [f'theta[{i}]' for i in range(nr)])
    outputs = signal_labels(outputs, 'outputs',
                            [f'alarm[{i}]' for i in range(nr)] + ['isolated'])
    default_states = ([f'count[{i}]' for i in range(nr)]
                      + [f'latched[{i}]' for i in range(nr)] + ['since'])
    if dt:
        default_states.append('iso')
    states = signal_labels(states, 'states', default_states)
    sig = decision.signature
    if dt:
        H, K = decision.steps(dt)
        # the stored 'since' starts at -1 (no alarm yet): state 0 maps to -1
        def _state(x):
            x = np.array(x, dtype=float)
            x[2 * nr] -= 1.0
            return x

        def updfcn(t, x, u, params):
            nxt, _, _ = decision.step(_state(x), np.asarray(u, dtype=float),
                                      H, K)
            nxt[2 * nr] += 1.0
            return nxt

        def outfcn(t, x, u, params):
            _, alarm, iso = decision.step(_state(x),
                                          np.asarray(u, dtype=float), H, K)
            return np.concatenate([alarm.astype(float), [float(iso)]])
    else:
        hold, rst, tau = decision.hold, decision.reset, decision.threshold
        delay = decision.isolation_delay

        def _raw(x, u):
            above = np.asarray(u, dtype=float) > tau
            return above & (x[:nr] >= hold) if hold > 0 else above

        def updfcn(t, x, u, params):
            above = np.asarray(u, dtype=float) > tau
            dc = np.where(above, 1.0, -x[:nr] / rst)
            raw = _raw(x, u)
            started = raw.any() or np.any(x[nr:2 * nr] > 0)
            return np.concatenate([dc, raw.astype(float),
                                   [1.0 if started else 0.0]])

        def outfcn(t, x, u, params):
            raw = _raw(x, u)
            alarm = (raw | (x[nr:2 * nr] > 0)) if decision.latch else raw
            started = raw.any() or np.any(x[nr:2 * nr] > 0)
            iso = isolate(raw, sig)
            iso = -1 if iso == 0 else iso
            iso = iso if started and x[2 * nr] >= delay else 0
            return np.concatenate([alarm.astype(float), [float(iso)]])

    return nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs,
                 states=states, name=name, dt=dt)


def decide(theta, decision, dt=0.01):
    """Compute the alarms of evaluated residual arrays with the decision block's step.

    Parameters
    ----------
    theta : array_like, shape (..., nr, N)
        Evaluated residuals sampled every `dt`.
    decision : Decision
        Thresholds, hold time, latching, signature and isolation delay.
    dt : float, optional
        Sample time (> 0).

    Returns
    -------
    alarm : ndarray of bool, shape (..., nr, N)
        Alarm of each channel at each sample.
    isolated : ndarray of int, shape (..., N)
        The block's ``isolated`` output.
    """
    decision = _check_decision(decision)
    dt = as_scalar(dt, 'dt', positive=True)
    theta = np.asarray(theta, dtype=float)
    if theta.ndim < 2 or theta.shape[-2] != decision.nr:
        raise ValueError(f"theta must have shape (..., {decision.nr}, N); "
                         f"received shape {theta.shape}")
    H, K = decision.steps(dt)
    nr = decision.nr
    state = np.zeros(theta.shape[:-2] + (2 * nr + 2,))
    state[..., 2 * nr] = -1.0
    alarm = np.zeros(theta.shape, dtype=bool)
    iso = np.zeros(theta.shape[:-2] + theta.shape[-1:], dtype=int)
    for k in range(theta.shape[-1]):
        state, alarm[..., k], iso[..., k] = decision.step(state, theta[..., k],
                                                          H, K)
    return alarm, iso


def held_statistic(theta, hold, dt):
    r"""Smallest :math:`\theta` over each hold window (alarm iff it exceeds the threshold).

    :math:`m_k = \min_{k-H \le i \le k} \theta_i` with
    :math:`H = ` ``round(hold/dt)`` (:math:`m_k = -\infty` for
    :math:`k < H`), so a (non-latching) alarm is on at :math:`t_k`
    exactly when :math:`m_k > \tau`, and the first alarm of
    :func:`decide` is the first :math:`k` with :math:`m_k > \tau`.  Its
    maximum over a period is the smallest threshold that never alarms.

    Parameters
    ----------
    theta : array_like, shape (..., N)
        Evaluated residual sampled every `dt`.
    hold : float
        Hold time (s), >= 0.
    dt : float
        Sample time (s), > 0.

    Returns
    -------
    ndarray, shape (..., N)
        The windowed minima :math:`m_k`.
    """
    theta = np.asarray(theta, dtype=float)
    hold = as_scalar(hold, 'hold', nonnegative=True)
    dt = as_scalar(dt, 'dt', positive=True)
    H = int(round(hold / dt))
    if H == 0:
        return theta.copy()
    out = np.full(theta.shape, -np.inf)
    if theta.shape[-1] > H:
        out[..., H:] = sliding_window_view(theta, H + 1, axis=-1).min(axis=-1)
    return out
