# evaluation.py - residual evaluation: the filter and the windowed RMS
r"""Residual evaluation: a residual :math:`r` becomes an evaluated residual :math:`\theta`.

* :class:`FilterEvaluator`, the filter
  :math:`\theta = \alpha |r| + \beta r_e` with
  :math:`r_e^+ = \gamma r_e + |r|` (sampled) or
  :math:`\dot r_e = -\gamma r_e + |r|` (continuous), and
  :class:`RMSEvaluator`, a windowed RMS.
* :func:`create_evaluator_iosystem` makes either a python-control block
  (``fhat[j]`` -> ``theta[j]``); :func:`evaluate` applies the same step
  function to arrays of many runs.

The evaluated residuals go to the decision of
:mod:`~ncsftc_control.diagnosis.decision`; the evaluator's ``gain`` enters
the bound of :func:`~ncsftc_control.diagnosis.thresholds.analytic_threshold`.
"""

from dataclasses import dataclass

import numpy as np
from control import nlsys

from .._validation import as_scalar, check_dt, reject_kwargs, signal_labels

__all__ = ['FilterEvaluator', 'RMSEvaluator', 'create_evaluator_iosystem',
           'evaluate']


@dataclass(frozen=True)
class FilterEvaluator:
    r"""The evaluation filter :math:`\theta = \alpha |r| + \beta r_e`.

    Sampled time: :math:`r_{e,k+1} = \gamma r_{e,k} + |r_k|`
    (:math:`0 \le \gamma < 1`); continuous time:
    :math:`\dot r_e = -\gamma r_e + |r|` (:math:`\gamma > 0`).  With
    ``beta = 0`` it is the instantaneous :math:`\alpha|r|`.

    Parameters
    ----------
    alpha, beta : float, optional
        Weights (>= 0, not both zero).  Default 1 and 0.
    gamma : float, optional
        Forgetting factor (sampled) or rate (continuous); default 0.9.
    """

    alpha: float = 1.0
    beta: float = 0.0
    gamma: float = 0.9

    def __post_init__(self):
        as_scalar(self.alpha, 'alpha', nonnegative=True)
        as_scalar(self.beta, 'beta', nonnegative=True)
        as_scalar(self.gamma, 'gamma', nonnegative=True)
        if self.alpha == 0 and self.beta == 0:
            raise ValueError("alpha and beta must not both be 0; received "
                             "alpha=0, beta=0")

    def nstates(self, dt):
        """Number of states per residual channel (1).

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        int
            1 (the filter state ``re``).
        """
        return 1

    def _check_dt(self, dt):
        if dt and self.gamma >= 1:
            raise ValueError("gamma must be in [0, 1) in sampled time; "
                             f"received gamma={self.gamma}")
        if not dt and self.gamma <= 0:
            raise ValueError("gamma must be > 0 in continuous time; received "
                             f"gamma={self.gamma}")

    def output(self, state, r, dt):
        r"""Evaluated residual :math:`\theta` from the state and the residual.

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr)
            :math:`\theta`.
        """
        return self.alpha * np.abs(r) + self.beta * state[..., 0]

    def update(self, state, r, dt):
        """Next state (sampled) or its derivative (continuous).

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr, s)
            The next state (sampled) or the state derivative (continuous).
        """
        if dt:
            return (self.gamma * state[..., 0] + np.abs(r))[..., None]
        return (-self.gamma * state[..., 0] + np.abs(r))[..., None]

    def gain(self, dt):
        r"""Bound on :math:`\sup \theta / \sup |r|`.

        :math:`\alpha + \beta/(1 - \gamma)` (sampled) or
        :math:`\alpha + \beta/\gamma` (continuous), reached by a constant
        :math:`|r|` in steady state.

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        float
            The bound.
        """
        self._check_dt(dt)
        return self.alpha + self.beta / ((1 - self.gamma) if dt else self.gamma)


@dataclass(frozen=True)
class RMSEvaluator:
    r"""Windowed RMS :math:`\theta_k = \sqrt{\frac1N \sum_{i=0}^{N-1} r_{k-i}^2}`.

    Sampled time: a sliding window of :math:`N = ` ``window/dt`` samples
    (samples before the start count as 0).  Continuous time: an
    exponential window, :math:`\dot m = (r^2 - m)/T_w`,
    :math:`\theta = \sqrt m`.

    Parameters
    ----------
    window : float, optional
        Window length :math:`T_w` (s); default 1.
    """

    window: float = 1.0

    def __post_init__(self):
        as_scalar(self.window, 'window', positive=True)

    def _nwin(self, dt):
        N = int(round(self.window / dt))
        if N < 1 or abs(N * dt - self.window) > 1e-9 * max(1.0, self.window):
            raise ValueError(f"window must be a positive multiple of dt={dt};"
                             f" received window={self.window}")
        return N

    def _check_dt(self, dt):
        if dt:
            self._nwin(dt)

    def nstates(self, dt):
        """Count the states per residual channel: N - 1 (sampled) or 1 (continuous).

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        int
            The number of states.
        """
        return max(self._nwin(dt) - 1, 0) if dt else 1

    def output(self, state, r, dt):
        r"""Evaluated residual :math:`\theta` from the state and the residual.

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr)
            :math:`\theta`.
        """
        if not dt:
            return np.sqrt(np.maximum(state[..., 0], 0.0))
        if state.shape[-1] == 0:
            return np.abs(r)
        N = state.shape[-1] + 1
        return np.sqrt((r * r + np.sum(state * state, axis=-1)) / N)

    def update(self, state, r, dt):
        """Next state (sampled) or its derivative (continuous).

        Parameters
        ----------
        state : ndarray, shape (..., nr, s)
            Evaluator state of each residual channel.
        r : ndarray, shape (..., nr)
            Residuals at this instant.
        dt : float
            Sample time (0: continuous).

        Returns
        -------
        ndarray, shape (..., nr, s)
            The next state (sampled) or the state derivative (continuous).
        """
        if not dt:
            return ((r * r - state[..., 0]) / self.window)[..., None]
        if state.shape[-1] == 0:
            return state
        return np.concatenate([r[..., None], state[..., :-1]], axis=-1)

    def gain(self, dt):
        r"""Bound on :math:`\sup \theta / \sup |r|`: 1.

        Parameters
        ----------
        dt : float
            Sample time (s), or 0 for continuous time.

        Returns
        -------
        float
            1.0 (a windowed RMS never exceeds the peak of `r`).
        """
        self._check_dt(dt)
        return 1.0


def _check_evaluator(evaluator):
    if not isinstance(evaluator, (FilterEvaluator, RMSEvaluator)):
        raise TypeError("evaluator must be a FilterEvaluator or an "
                        f"RMSEvaluator; received {type(evaluator).__name__}")
    return evaluator


def create_evaluator_iosystem(evaluator=None, nr=1, *, inputs=None,
                              outputs=None, states=None, name='evaluator',
                              dt=0, **kwargs):
    r"""Residual evaluator block: ``fhat[j]`` (or any residual) -> ``theta[j]``.

    Parameters
    ----------
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()`` (:math:`\theta = |r|`).
    nr : int, optional
        Number of residual channels.
    inputs : str or list of str, optional
        Default ``'fhat[{i}]'``; ``'eps[{i}]'`` evaluates the output residual.
    outputs : str or list of str, optional
        Default ``'theta[{i}]'``.
    states : str or list of str, optional
        Default ``'re[{i}]'`` (filter) or ``'rbuf[{i}]'`` (RMS).
    name : str, optional
        System name (default ``'evaluator'``).
    dt : float, optional
        0 (continuous, default) or the sample time.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.NonlinearIOSystem
        The evaluator block.

    Examples
    --------
    >>> from ncsftc_control.diagnosis import FilterEvaluator, create_evaluator_iosystem
    >>> ev = create_evaluator_iosystem(FilterEvaluator(0.0, 1.0, 0.5), dt=0.1)
    >>> float(ev.output(0, [2.0], [1.0])[0])    # beta * re
    2.0
    """
    reject_kwargs(kwargs)
    evaluator = _check_evaluator(FilterEvaluator() if evaluator is None
                                 else evaluator)
    nr = as_scalar(nr, 'nr', integer=True, positive=True)
    dt = check_dt(dt, block='evaluator')
    evaluator._check_dt(dt)
    ev = evaluator
    ns = ev.nstates(dt)
    inputs = signal_labels(inputs, 'inputs', [f'fhat[{i}]' for i in range(nr)])
    outputs = signal_labels(outputs, 'outputs',
                            [f'theta[{i}]' for i in range(nr)])
    stem = 're' if isinstance(ev, FilterEvaluator) else 'rbuf'
    states = signal_labels(states, 'states',
                           [f'{stem}[{i}]' for i in range(nr * ns)])

    def updfcn(t, x, u, params):
        return ev.update(np.reshape(x, (nr, ns)), np.asarray(u, dtype=float),
                         dt).ravel()

    def outfcn(t, x, u, params):
        return ev.output(np.reshape(x, (nr, ns)), np.asarray(u, dtype=float),
                         dt)

    return nlsys(updfcn if ns else None, outfcn, inputs=inputs,
                 outputs=outputs, states=states if ns else 0, name=name,
                 dt=dt)


def evaluate(r, evaluator=None, dt=0.01):
    r"""Evaluate residual arrays with the evaluator block's own step function.

    Parameters
    ----------
    r : array_like, shape (..., nr, N)
        Residuals sampled every `dt` (time last), e.g. ``BatchResult.fhat``.
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()``.
    dt : float, optional
        Sample time (> 0); the result equals the sampled block's output.

    Returns
    -------
    ndarray, shape (..., nr, N)
        :math:`\theta`.
    """
    evaluator = _check_evaluator(FilterEvaluator() if evaluator is None
                                 else evaluator)
    dt = as_scalar(dt, 'dt', positive=True)
    evaluator._check_dt(dt)
    r = np.asarray(r, dtype=float)
    if r.ndim < 2:
        raise ValueError("r must have shape (..., nr, N); received shape "
                         f"{r.shape}")
    ns = evaluator.nstates(dt)
    state = np.zeros(r.shape[:-1] + (ns,))
    theta = np.empty_like(r)
    for k in range(r.shape[-1]):
        rk = r[..., k]
        theta[..., k] = evaluator.output(state, rk, dt)
        state = evaluator.update(state, rk, dt)
    return theta
