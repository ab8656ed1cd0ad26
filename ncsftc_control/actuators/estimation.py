# actuators.py - actuator limits, actuator faults and effectiveness estimation
r"""Actuators as they are: limits, non-additive faults, effectiveness.

**Limits.**  :class:`ActuatorLimits` holds a magnitude interval
:math:`[\underline u_j, \bar u_j]` and a rate bound :math:`\bar r_j` (units
of the input per second) per input; :meth:`ActuatorLimits.apply` acts on
arrays of shape ``(m,)`` or ``(m, R)`` (R runs).  A rate limit is a per-sample
bound :math:`|u_k - u_{k-1}| \le \bar r\,dt`, so it needs the previous
applied input (a state) and a sample time.

**Faults.**  The plant's actuator delivers :math:`a = \phi(t, u_a)` for the
signal :math:`u_a` it receives (after the limits).  The paper's plant (1)
knows only the additive fault :math:`B u_a + E f`; writing each actuator
fault in that form shows what the learning observer (10), which is given
:math:`u_a`, then estimates (its :math:`\hat f` tracks the *additive
equivalent* :math:`f_{eq}` with :math:`E f_{eq} = B(a - u_a)`, when
:math:`B(a - u_a)` lies in the range of :math:`E`):

======================  ===============================  =====================================
fault (actuator j)      delivered :math:`a_j`            additive equivalent :math:`E f_{eq}`
======================  ===============================  =====================================
loss of effectiveness   :math:`(1 - k_j(t)) u_{a,j}`     :math:`-b_j k_j u_{a,j}` (depends on u)
lock-in-place at t0     :math:`u_{a,j}(t_0)`             :math:`b_j (u_{a,j}(t_0) - u_{a,j})`
stuck at s              :math:`s`                        :math:`b_j (s - u_{a,j})`
float                   :math:`0`                        :math:`-b_j u_{a,j}` (LOE with k = 1)
======================  ===============================  =====================================

(:math:`b_j` is column j of :math:`B`).  None of them is a constant
:math:`f`: each depends on the input, so the observer estimates a
time-varying :math:`f_{eq}` and lags it by its learning dynamics; it is
unbiased only where :math:`u_a` is constant.  Every one is
:math:`b_j(\theta_{0,j} - k_j u_{a,j})` with a loss :math:`k_j` and an
offset :math:`\theta_{0,j}` (LOE: :math:`k_j`, 0; stuck at s and
lock-in-place: 1, s; float: 1, 0), so :math:`-E\hat f \approx
B\,\mathrm{diag}(u_a) k - B\theta_0`: regressing :math:`E \hat f` on
:math:`u_a` over time gives the effectiveness (:func:`estimate_effectiveness`
for a record, :func:`create_effectiveness_estimator_iosystem` recursively in
the loop).  The additive faults of :mod:`ncsftc_control.blocks.faults` add to the
actuator faults: the plant delivers :math:`B a + E f`.
"""

import numbers

import numpy as np
from control import nlsys

from .._batching import mark_batched
from .._docs import inherit_docstrings
from .._validation import (
    as_matrix,
    as_scalar,
    block_params,
    check_dt,
    reject_kwargs,
    signal_labels,
)
from ..blocks.faults import Constant, FaultProfile

__all__ = ['ActuatorLimits', 'ActuatorFault', 'LossOfEffectiveness',
           'LockInPlace', 'StuckAt', 'Float', 'ActuatorFaultSet',
           'estimate_effectiveness', 'create_effectiveness_estimator_iosystem',
           'create_actuator_iosystem', 'ActuatorStage', 'actuator_stage',
           'create_isolating_estimator_iosystem']


def _per_input(value, name, m, default):
    if value is None:
        return np.full(m, default)
    arr = np.array(value, dtype=float)
    if arr.ndim == 0:
        arr = np.full(m, float(arr))
    if arr.shape != (m,):
        raise ValueError(f"{name} must be a scalar or have shape ({m},); "
                         f"received shape {arr.shape}")
    if np.any(np.isnan(arr)):
        raise ValueError(f"{name} must not contain NaN; received {arr}")
    return arr


class ActuatorLimits:
    r"""Magnitude and rate limits of `m` actuators.

    Parameters
    ----------
    m : int
        Number of inputs.
    umin, umax : float or array_like, shape (m,), optional
        Magnitude limits (default :math:`\mp\infty`).  `umax` with `umin`
        omitted gives the symmetric interval ``[-umax, umax]``.
    rate : float or array_like, shape (m,), optional
        Rate bound (input units per second, > 0; default none).

    Examples
    --------
    >>> import numpy as np
    >>> from ncsftc_control.actuators import ActuatorLimits
    >>> lim = ActuatorLimits(2, umax=1.0, rate=10.0)
    >>> lim.apply(np.array([2.0, -0.5]), uprev=np.zeros(2), dt=0.01).tolist()
    [0.1, -0.1]

    """

    def __init__(self, m, umin=None, umax=None, rate=None):
        self.m = as_scalar(m, 'm', integer=True, positive=True)
        self.umax = _per_input(umax, 'umax', self.m, np.inf)
        if umin is None and umax is not None:
            umin = -self.umax
        self.umin = _per_input(umin, 'umin', self.m, -np.inf)
        if np.any(self.umin > self.umax):
            raise ValueError(f"umin must be <= umax; received umin={self.umin}, "
                             f"umax={self.umax}")
        self.rate = _per_input(rate, 'rate', self.m, np.inf)
        if np.any(self.rate <= 0):
            raise ValueError(f"rate must be > 0; received {self.rate}")

    @property
    def has_magnitude(self):
        """True if some magnitude limit is finite."""
        return bool(np.any(np.isfinite(self.umin)) or np.any(np.isfinite(self.umax)))

    @property
    def has_rate(self):
        """True if some rate limit is finite."""
        return bool(np.any(np.isfinite(self.rate)))

    def bounds(self, uprev=None, dt=None, like=None):
        r"""Lower and upper bounds of the next input.

        Parameters
        ----------
        uprev : ndarray, shape (m,) or (m, R), optional
            Previous input; with `dt` it adds the rate window
            :math:`u_{prev} \pm \bar r\,dt`.
        dt : float, optional
            Sample time (s).
        like : ndarray, shape (m,) or (m, R), optional
            Array whose shape the bounds take (default the shape of `uprev`,
            else (m,)).

        Returns
        -------
        lo : ndarray
            Lower bounds.
        hi : ndarray
            Upper bounds, ``lo <= hi``.

        """
        shape = (np.shape(like) if like is not None else
                 np.shape(uprev) if uprev is not None else (self.m,))
        if len(shape) == 1:                      # one run: no broadcasting
            if uprev is None or dt is None or not self.has_rate:
                return self.umin.copy(), self.umax.copy()
            step = self.rate * dt
            hi = np.minimum(self.umax, uprev + step)
            return np.minimum(np.maximum(self.umin, uprev - step), hi), hi
        col = (slice(None),) + (None,) * (len(shape) - 1)
        lo = np.broadcast_to(self.umin[col], shape)
        hi = np.broadcast_to(self.umax[col], shape)
        if uprev is not None and dt is not None and self.has_rate:
            step = self.rate[col] * dt
            lo = np.maximum(lo, uprev - step)
            hi = np.minimum(hi, uprev + step)
            # a previous input outside the magnitude interval (possible only
            # for an input that was never limited) moves towards it
            lo = np.minimum(lo, hi)
        return np.array(lo, dtype=float), np.array(hi, dtype=float)

    def apply(self, u, uprev=None, dt=None):
        r"""Limit `u`: clip to the magnitude interval and the rate window.

        Parameters
        ----------
        u : ndarray, shape (m,) or (m, R)
            Requested input.
        uprev : ndarray, optional
            Previous applied input (for the rate limit).
        dt : float, optional
            Sample time (for the rate limit).

        Returns
        -------
        ndarray
            The limited input, same shape as `u`.

        """
        lo, hi = self.bounds(uprev, dt, like=u)
        return np.minimum(hi, np.maximum(lo, u))

    def usage(self, u):
        r"""Largest fraction of the magnitude limit used, per input.

        Parameters
        ----------
        u : ndarray, shape (m, N)
            Input record.

        Returns
        -------
        ndarray, shape (m,)
            :math:`\max_k u_{jk}/\bar u_j` or :math:`u_{jk}/\underline u_j`
            (whichever is larger; 0 for unlimited inputs).

        """
        u = np.asarray(u, dtype=float).reshape(self.m, -1)
        with np.errstate(divide='ignore', invalid='ignore'):
            up = np.where(np.isfinite(self.umax) & (self.umax > 0),
                          u.max(axis=1) / self.umax, 0.0)
            dn = np.where(np.isfinite(self.umin) & (self.umin < 0),
                          u.min(axis=1) / self.umin, 0.0)
        return np.maximum(up, dn)

    def __repr__(self):
        return (f"ActuatorLimits(m={self.m}, umin={self.umin.tolist()}, "
                f"umax={self.umax.tolist()}, rate={self.rate.tolist()})")


def _profile(value, name):
    if isinstance(value, FaultProfile):
        return value
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise TypeError(f"{name} must be a number or a FaultProfile; received "
                        f"{type(value).__name__}")
    return Constant(float(value))


class ActuatorFault:
    """Base class of actuator faults: one actuator, an onset time.

    Parameters
    ----------
    actuator : int
        Index of the faulty input.
    time : float
        Onset (s).

    """

    #: True if the fault needs the input held at onset (a memory state).
    needs_memory = False

    def __init__(self, actuator, time):
        self.actuator = as_scalar(actuator, 'actuator', integer=True,
                                  nonnegative=True)
        self.time = as_scalar(time, 'time', nonnegative=True)
        self.change_times = (self.time,)

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        inherit_docstrings(cls, ActuatorFault, ('deliver',))

    def deliver(self, t, ua, held):
        """Return what the faulty actuator delivers (see subclasses).

        Parameters
        ----------
        t : float
            Time (s).
        ua : ndarray, shape () or (R,)
            Signal the actuator receives.
        held : ndarray, shape () or (R,)
            Its value held at the onset (lock-in-place).

        Returns
        -------
        ndarray
            Delivered input, shape of `ua`.

        """
        raise NotImplementedError

    def active(self, t):
        """True at and after the onset.

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        bool
            True once the fault has started.

        """
        return t >= self.time


class LossOfEffectiveness(ActuatorFault):
    r"""Loss of effectiveness: the actuator delivers :math:`(1 - k(t)) u_a`.

    Parameters
    ----------
    actuator : int
        Index of the input.
    time : float
        Onset (s).
    k : float or FaultProfile
        Loss in [0, 1] (0.6: 60 % loss); a profile is evaluated at the time
        ``t`` itself, and the loss acts from ``time`` on.

    """

    def __init__(self, actuator, time, k):
        super().__init__(actuator, time)
        self.k = _profile(k, 'k')
        if isinstance(self.k, Constant) and not 0 <= self.k.value <= 1:
            raise ValueError(f"k must be in [0, 1]; received {self.k.value}")
        self.change_times = tuple(sorted({self.time, *self.k.change_times}))

    def deliver(self, t, ua, held):
        """Deliver ``(1 - k(t)) ua``."""
        return (1.0 - self.k.at(t)) * ua

    def __repr__(self):
        return f"LossOfEffectiveness({self.actuator}, {self.time:g}, {self.k!r})"


class LockInPlace(ActuatorFault):
    """Lock-in-place: the actuator holds the value it received at the onset.

    Parameters
    ----------
    actuator : int
        Index of the input.
    time : float
        Onset (s).

    """

    needs_memory = True

    def deliver(self, t, ua, held):
        """Deliver the value held at the onset."""
        return held + 0.0 * ua

    def __repr__(self):
        return f"LockInPlace({self.actuator}, {self.time:g})"


class StuckAt(ActuatorFault):
    """Stuck at a given value: the actuator delivers `value` from the onset.

    Parameters
    ----------
    actuator : int
        Index of the input.
    time : float
        Onset (s).
    value : float
        The stuck value.

    """

    def __init__(self, actuator, time, value):
        super().__init__(actuator, time)
        self.value = as_scalar(value, 'value')

    def deliver(self, t, ua, held):
        """Deliver the stuck value."""
        return self.value + 0.0 * ua

    def __repr__(self):
        return f"StuckAt({self.actuator}, {self.time:g}, {self.value:g})"


class Float(ActuatorFault):
    """Float: the actuator delivers nothing (zero) from the onset.

    Parameters
    ----------
    actuator : int
        Index of the input.
    time : float
        Onset (s).

    """

    def deliver(self, t, ua, held):
        """Deliver zero."""
        return 0.0 * ua

    def __repr__(self):
        return f"Float({self.actuator}, {self.time:g})"


class ActuatorFaultSet:
    r"""The actuator faults of a plant with `m` inputs.

    Faults on the same actuator compose in the order given, each acting on
    the output of the previous one once active (a 60 % loss then a lock
    gives the locked value of the reduced signal).  The held values of
    lock-in-place faults are a memory the plant block keeps as states
    (``ualock[j]``); :meth:`update_memory` captures them.

    Parameters
    ----------
    m : int
        Number of inputs.
    faults : list of ActuatorFault
        The faults.

    Examples
    --------
    >>> import numpy as np
    >>> from ncsftc_control.actuators import ActuatorFaultSet, LossOfEffectiveness
    >>> fs = ActuatorFaultSet(2, [LossOfEffectiveness(0, 10.0, 0.6)])
    >>> fs.deliver(12.0, np.array([1.0, 1.0]), np.zeros(2)).tolist()
    [0.4, 1.0]

    """

    def __init__(self, m, faults=()):
        self.m = as_scalar(m, 'm', integer=True, positive=True)
        if isinstance(faults, ActuatorFault):
            faults = [faults]
        faults = list(faults)
        for k, flt in enumerate(faults):
            if not isinstance(flt, ActuatorFault):
                raise TypeError(f"faults[{k}] must be an ActuatorFault; "
                                f"received {type(flt).__name__}")
            if flt.actuator >= self.m:
                raise ValueError(f"faults[{k}].actuator must be < m = {self.m}; "
                                 f"received {flt.actuator}")
        self.faults = faults
        self.change_times = tuple(sorted({c for f in faults for c in f.change_times}))

    @property
    def needs_memory(self):
        """True if some fault needs a held value (lock-in-place)."""
        return any(f.needs_memory for f in self.faults)

    def deliver(self, t, ua, held):
        """Delivered inputs for the received inputs `ua`.

        Parameters
        ----------
        t : float
            Time (s).
        ua : ndarray, shape (m,) or (m, R)
            Signals the actuators receive.
        held : ndarray, shape of `ua`
            Values held at the onsets (the ``ualock`` memory).

        Returns
        -------
        ndarray, shape of `ua`
            What the actuators deliver.

        """
        if not self.faults:
            return ua
        out = np.array(ua, dtype=float, copy=True)
        for flt in self.faults:
            if flt.active(t):
                j = flt.actuator
                out[j] = flt.deliver(t, out[j], held[j])
        return out

    def update_memory(self, t, ua, held, dt):
        r"""The held values after a step from `t` to `t + dt`.

        A lock-in-place fault with onset in :math:`[t, t + dt)` captures
        the signal at `t` (the sampled plant holds its input over the step);
        before the onset the memory follows the input, after it it is
        frozen.

        Parameters
        ----------
        t : float
            Time (s).
        ua : ndarray, shape (m,) or (m, R)
            Signal received at `t`.
        held : ndarray, shape of `ua`
            Current memory.
        dt : float
            Step (s).

        Returns
        -------
        ndarray, shape of `ua`
            The held values for the next step.

        """
        out = np.array(ua, dtype=float, copy=True)
        for flt in self.faults:
            if flt.needs_memory and t >= flt.time:
                out[flt.actuator] = held[flt.actuator]
        return out

    def __repr__(self):
        return f"ActuatorFaultSet({self.m}, {self.faults!r})"


def estimate_effectiveness(fhat, ua, B, E, *, offset=True, bounds=(0.0, 1.0)):
    r"""Loss of effectiveness (and offset) from a record of :math:`\hat f` and :math:`u_a`.

    Solves the bounded least-squares problem

    .. math::

        \min_{k, \theta_0} \sum_t \| E \hat f_t + B\,\mathrm{diag}(u_{a,t}) k
                                  - E \theta_0 \|^2, \qquad
        k \in [0, 1]^m,

    from the additive equivalent of the module's table (:math:`\theta_0`,
    the constant part, is in the fault space: a stuck actuator's
    :math:`b_j s` when it lies in the range of E).  The loss of actuator j is
    identifiable when :math:`u_{a,j}` varies over the record (one sample
    suffices when ``B diag(ua)`` has full column rank and ``offset=False``).

    Parameters
    ----------
    fhat : array_like, shape (N, l) or (l,)
        Fault estimates.
    ua : array_like, shape (N, m) or (m,)
        Applied inputs at the same times.
    B : array_like, shape (n, m)
        Input matrix.
    E : array_like, shape (n, l)
        Fault matrix.
    offset : bool, optional
        Estimate the constant :math:`\theta_0` as well (default True).
    bounds : tuple of float, optional
        Bounds of `k` (default [0, 1]).

    Returns
    -------
    dict
        ``k`` (ndarray (m,)), ``offset`` (ndarray (l,), zeros if not
        estimated), ``residual`` (RMS of the fit).

    Examples
    --------
    >>> import numpy as np
    >>> from ncsftc_control.actuators import estimate_effectiveness
    >>> B = E = np.eye(2)
    >>> est = estimate_effectiveness([-0.6, 0.0], [1.0, 2.0], B, E, offset=False)
    >>> np.round(est['k'], 6).tolist()
    [0.6, 0.0]

    """
    from scipy.optimize import lsq_linear
    Bm = as_matrix(B, 'B')
    n, m = Bm.shape
    Em = as_matrix(E, 'E', (n, None))
    l = Em.shape[1]
    fh = np.atleast_2d(np.asarray(fhat, dtype=float))
    uu = np.atleast_2d(np.asarray(ua, dtype=float))
    if fh.shape[1] != l:
        raise ValueError(f"fhat must have {l} columns (E has {l}); received "
                         f"shape {np.shape(fhat)}")
    if uu.shape != (fh.shape[0], m):
        raise ValueError(f"ua must have shape ({fh.shape[0]}, {m}) to match "
                         f"fhat; received shape {np.shape(ua)}")
    N = fh.shape[0]
    rows = [Bm * uu[k] for k in range(N)]            # B diag(ua_k)
    Phi = np.vstack(rows)
    if offset:
        Phi = np.hstack([Phi, -np.tile(Em, (N, 1))])
    y = -(fh @ Em.T).reshape(-1)
    lo = np.full(Phi.shape[1], -np.inf)
    hi = np.full(Phi.shape[1], np.inf)
    lo[:m], hi[:m] = bounds
    res = lsq_linear(Phi, y, bounds=(lo, hi), method='bvls')
    theta = res.x
    return {'k': theta[:m],
            'offset': theta[m:] if offset else np.zeros(l),
            'residual': float(np.sqrt(np.mean((Phi @ theta - y) ** 2)))}


def create_effectiveness_estimator_iosystem(
        model, *, forgetting=0.999, regularization=1e-6, offset=True,
        inputs=None, outputs=None, states=None, name='effectiveness', dt=0.01,
        params=None, **kwargs):
    r"""Recursive effectiveness estimator (a sampled block).

    Exponentially weighted least squares for the regression of
    :func:`estimate_effectiveness`: with
    :math:`\Phi_k = [B\,\mathrm{diag}(u_{a,k}), -E]` and
    :math:`y_k = -E \hat f_k`,

    .. math::

        M_{k+1} = \rho M_k + \Phi_k^T \Phi_k, \qquad
        b_{k+1} = \rho b_k + \Phi_k^T y_k, \qquad
        [\hat k; \hat\theta_0] = (M + \delta I)^{-1} b,

    and the output is :math:`\hat k` clipped to [0, 1].  States and inputs
    may carry a trailing runs axis.

    Parameters
    ----------
    model : NCSModel
        The plant (its B and E).
    forgetting : float, optional
        :math:`\rho \in (0, 1]` per sample (default 0.999: a memory of
        about ``dt / (1 - rho)`` = 10 s at dt = 0.01).
    regularization : float, optional
        :math:`\delta > 0`.
    offset : bool, optional
        Estimate the constant offset :math:`\theta_0` (default True).
    inputs, outputs, states : str or list of str, optional
        Labels.  Defaults: inputs ``fhat[j]``, ``ua[k]``; outputs
        ``khat[k]``; states ``M[i]`` (the upper triangle of M, row-major)
        then ``b[i]``.
    name : str, optional
        Default ``'effectiveness'``.
    dt : float, optional
        Sample time (> 0).
    params : dict, optional
        Must be empty or None: the block has no run-time parameters.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With ``_ncs_feedthrough = []`` (the output uses the state only).

    """
    reject_kwargs(kwargs)
    from ..model import check_model
    check_model(model)
    dt = check_dt(dt)
    if not (isinstance(dt, float) and dt > 0):
        raise ValueError(f"dt must be a positive sample time; received {dt!r}")
    rho = as_scalar(forgetting, 'forgetting', positive=True)
    if rho > 1:
        raise ValueError(f"forgetting must be in (0, 1]; received {rho}")
    delta = as_scalar(regularization, 'regularization', positive=True)
    Bm, Em = model.B, model.E
    m, l = model.m, model.l
    q = m + (l if offset else 0)
    iu = np.triu_indices(q)
    nM = iu[0].size

    def unpack(x):
        R = x.shape[1:] if x.ndim == 2 else ()
        M = np.zeros((q, q) + R)
        M[iu] = x[:nM]
        M[iu[1], iu[0]] = x[:nM]          # symmetric: lower = upper
        return M, x[nM:]

    def updfcn(t, x, u, params):
        fh, ua = u[:l], u[l:l + m]
        M, b = unpack(x)
        if x.ndim == 1:
            Phi = Bm * ua
            if offset:
                Phi = np.hstack([Phi, -Em])
            y = -Em @ fh
            M = rho * M + Phi.T @ Phi
            b = rho * b + Phi.T @ y
            return np.concatenate([M[iu], b])
        Phi = Bm[:, :, None] * ua[None, :, :]                   # (n, m, R)
        if offset:
            Phi = np.concatenate(
                [Phi, np.broadcast_to(-Em[:, :, None], Em.shape + ua.shape[1:])],
                axis=1)
        y = -Em @ fh                                            # (n, R)
        M = rho * M + np.einsum('niR,njR->ijR', Phi, Phi)
        b = rho * b + np.einsum('niR,nR->iR', Phi, y)
        return np.concatenate([M[iu], b])

    def outfcn(t, x, u, params):
        M, b = unpack(x)
        if x.ndim == 1:
            theta = np.linalg.solve(M + delta * np.eye(q), b)
            return np.clip(theta[:m], 0.0, 1.0)
        Mr = np.moveaxis(M, -1, 0) + delta * np.eye(q)
        theta = np.linalg.solve(Mr, b.T[:, :, None])[:, :, 0].T
        return np.clip(theta[:m], 0.0, 1.0)

    inputs = signal_labels(inputs, 'inputs', [f'fhat[{j}]' for j in range(l)]
                           + [f'ua[{k}]' for k in range(m)])
    outputs = signal_labels(outputs, 'outputs', [f'khat[{k}]' for k in range(m)])
    states = signal_labels(states, 'states', [f'M[{i}]' for i in range(nM)]
                           + [f'b[{i}]' for i in range(q)])
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs, states=states,
                name=name, dt=dt, params=block_params({}, {}, params, name))
    return mark_batched(sys, feedthrough=())



class ActuatorStage:
    r"""Limits then faults, with their memory: what the plant block and the actuator block share.

    The memory (states) is ``[uaprev (m, with a rate limit); ualock (m, with
    a lock-in-place fault)]``; every method takes arrays of shape ``(., )``
    or ``(., R)``.

    Parameters
    ----------
    m : int
        Number of inputs.
    limits : ActuatorLimits
        Limits.
    faults : ActuatorFaultSet
        Faults.
    dt : float
        0 (continuous: no memory allowed) or the sample time.

    """

    def __init__(self, m, limits, faults, dt):
        self.m, self.limits, self.faults, self.dt = m, limits, faults, dt
        self.rate, self.lock = limits.has_rate, faults.needs_memory
        if dt == 0 and (self.rate or self.lock):
            raise ValueError(
                "a rate limit or a lock-in-place fault needs the previous "
                f"sample (a state): use dt > 0; received dt=0 with rate "
                f"limit={self.rate}, lock-in-place={self.lock}")
        self.nr = m if self.rate else 0
        self.nl = m if self.lock else 0
        self.nstates = self.nr + self.nl
        self.state_labels = ([f'uaprev[{k}]' for k in range(self.nr)]
                             + [f'ualock[{k}]' for k in range(self.nl)])

    def received(self, xa, z):
        """The applied command :math:`u_a`: `z` limited (rate window around ``uaprev``).

        Parameters
        ----------
        xa : ndarray
            Memory.
        z : ndarray, shape (m,) or (m, R)
            Signal the actuators receive.

        Returns
        -------
        ndarray, shape of `z`
            The command after the limits (the applied command).

        """
        if self.rate:
            return self.limits.apply(z, uprev=xa[:self.nr], dt=self.dt)
        return self.limits.apply(z)

    def deliver(self, t, ua, xa):
        """What the (faulty) actuators deliver for the command `ua`.

        Parameters
        ----------
        t : float
            Time (s).
        ua : ndarray, shape (m,) or (m, R)
            Applied command.
        xa : ndarray
            Memory.

        Returns
        -------
        ndarray, shape of `ua`
            What the actuators deliver.

        """
        held = xa[self.nr:self.nr + self.nl] if self.lock else ua
        return self.faults.deliver(t, ua, held)

    def advance(self, t, ua, xa):
        """The memory at the next sample.

        Parameters
        ----------
        t : float
            Time (s).
        ua : ndarray, shape (m,) or (m, R)
            Applied command at `t`.
        xa : ndarray
            Memory.

        Returns
        -------
        ndarray
            The stage's memory state for the next step.

        """
        parts = [ua] if self.rate else []
        if self.lock:
            parts.append(self.faults.update_memory(
                t, ua, xa[self.nr:self.nr + self.nl], self.dt))
        if not parts:
            return xa[:0]
        return np.concatenate(parts)


def actuator_stage(m, limits=None, faults=None, dt=0):
    """Validate limits and faults for `m` inputs and return their :class:`ActuatorStage`.

    Parameters
    ----------
    m : int
        Number of inputs.
    limits : ActuatorLimits, optional
        Default none.
    faults : ActuatorFaultSet or list of ActuatorFault, optional
        Default none.
    dt : float, optional
        Sample time, 0 for continuous time.

    Returns
    -------
    ActuatorStage
        The limits and faults as one stage.

    Raises
    ------
    TypeError, ValueError
        For a wrong kind, a size other than `m`, or memory in continuous time.

    """
    limits = ActuatorLimits(m) if limits is None else limits
    if not isinstance(limits, ActuatorLimits):
        raise TypeError(f"limits must be an ActuatorLimits; received "
                        f"{type(limits).__name__}")
    if limits.m != m:
        raise ValueError(f"limits must be for m = {m} inputs; received limits "
                         f"for {limits.m}")
    if faults is None:
        faults = ActuatorFaultSet(m)
    elif not isinstance(faults, ActuatorFaultSet):
        faults = ActuatorFaultSet(m, faults)
    if faults.m != m:
        raise ValueError(f"faults must be for m = {m} inputs; received {faults.m}")
    return ActuatorStage(m, limits, faults, dt)


def create_actuator_iosystem(m, *, limits=None, faults=None, inputs=None,
                             outputs=None, states=None, name='actuator', dt=0,
                             params=None, **kwargs):
    r"""Create the actuator block: limits, then the actuator faults.

    The block receives the signal ``z[k]`` the network delivers, limits it
    to :math:`u_a` (``ua[k]``, the applied command: magnitude clip, then the
    rate window around the previous :math:`u_a`) and outputs what the faulty
    actuators deliver, ``za[k]`` (:meth:`ActuatorFaultSet.deliver`), which
    drives the plant (build the plant with ``inputs=['za[0]', ..., 'f[0]',
    ...]``).  :math:`u_a` is an output so observers can use it.

    Parameters
    ----------
    m : int or NCSModel
        Number of actuators (or the plant, for its ``m``).
    limits : ActuatorLimits, optional
        Default: none.
    faults : ActuatorFaultSet or list of ActuatorFault, optional
        Default: none.
    inputs, outputs, states : str or list of str, optional
        Labels.  Defaults: inputs ``z[k]``; outputs ``ua[k]`` then ``za[k]``;
        states ``uaprev[k]`` (with a rate limit) then ``ualock[k]`` (with a
        lock-in-place fault).
    name : str, optional
        Default ``'actuator'``.
    dt : float, optional
        0 (continuous) or a sample time.  A rate limit and a lock-in-place
        fault need memory of the previous sample, so they need ``dt > 0``
        (a continuous-time rate limiter is a different, stiff system; sample
        the loop instead).
    params : dict, optional
        Must be empty or None: the block has no run-time parameters.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With ``_ncs_feedthrough`` (every input) and ``limits``,
        ``actuator_faults``.

    Examples
    --------
    >>> import numpy as np
    >>> from ncsftc_control.actuators import (ActuatorLimits, StuckAt,
    ...                                       create_actuator_iosystem)
    >>> act = create_actuator_iosystem(2, limits=ActuatorLimits(2, umax=1.0),
    ...                                faults=[StuckAt(1, 5.0, 0.2)])
    >>> act.output(6.0, [], [3.0, -0.5]).tolist()    # ua, then za
    [1.0, -0.5, 1.0, 0.2]

    """
    reject_kwargs(kwargs)
    from ..model import NCSModel
    if isinstance(m, NCSModel):
        m = m.m
    m = as_scalar(m, 'm', integer=True, positive=True)
    dt = check_dt(dt)
    if dt is True or dt is None:
        raise ValueError(f"dt must be 0 or a positive sample time; received {dt!r}")
    stage = actuator_stage(m, limits, faults, dt)

    def outfcn(t, x, u, params):
        ua = stage.received(x, u[:m])
        return np.concatenate([ua, stage.deliver(t, ua, x)])

    def updfcn(t, x, u, params):
        return stage.advance(t, stage.received(x, u[:m]), x)

    inputs = signal_labels(inputs, 'inputs', [f'z[{k}]' for k in range(m)])
    outputs = signal_labels(outputs, 'outputs', [f'ua[{k}]' for k in range(m)]
                            + [f'za[{k}]' for k in range(m)])
    state_labels = stage.state_labels
    defaults = block_params({}, {}, params, name)
    if state_labels:
        sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs,
                    states=signal_labels(states, 'states', state_labels),
                    name=name, dt=dt, params=defaults)
    else:
        sys = nlsys(None, outfcn, inputs=inputs, outputs=outputs, name=name,
                    dt=None, params=defaults)
    mark_batched(sys, feedthrough=range(m))
    sys.limits = stage.limits
    sys.actuator_faults = stage.faults
    return sys


def create_isolating_estimator_iosystem(
        model, *, max_faulty=2, forgetting=0.998, penalty=0.02,
        regularization=1e-6, inputs=None, outputs=None, states=None,
        name='effectiveness', dt=0.01, params=None, **kwargs):
    r"""Effectiveness by isolation: the few faulty actuators that explain :math:`\hat f`.

    Every actuator fault of the module's table is :math:`b_j(\theta_{0,j} -
    k_j u_{a,j})`, so :math:`-E\hat f \approx \sum_{j \in S} b_j (k_j u_{a,j}
    - s_j)` for the set S of faulty actuators.  With exponentially weighted
    statistics of the regressor :math:`\Phi = [B\,\mathrm{diag}(u_a), -B]`
    and :math:`y = -E \hat f` (as
    :func:`create_effectiveness_estimator_iosystem`), each hypothesis S of at
    most `max_faulty` actuators is fitted (2 parameters per actuator) and
    scored by its residual plus ``penalty * |S| * y'y``; the output is the
    loss of the best hypothesis (0 for the others), clipped to [0, 1].  With
    only two parameters per suspected actuator (the offset along
    :math:`b_j`, not a free offset) the fit stays identifiable where the
    joint regression is not.

    Parameters
    ----------
    model : NCSModel
        The plant (its B and E).
    max_faulty : int, optional
        Largest number of simultaneously faulty actuators considered.
    forgetting : float, optional
        :math:`\rho \in (0, 1]` per sample.
    penalty : float, optional
        Weight of the hypothesis size (a fraction of :math:`y^T y`).
    regularization : float, optional
        Ridge :math:`\delta > 0` of each fit.
    inputs, outputs, states : str or list of str, optional
        Labels.  Defaults: inputs ``fhat[j]``, ``ua[k]``; outputs
        ``khat[k]``; states ``M[i]`` (upper triangle), ``b[i]``, ``yy``.
    name : str, optional
        Default ``'effectiveness'``.
    dt : float, optional
        Sample time (> 0).
    params : dict, optional
        Must be empty or None.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With ``hypotheses`` (the tuples of actuators considered).

    """
    import itertools
    reject_kwargs(kwargs)
    from ..model import check_model
    check_model(model)
    dt = check_dt(dt)
    if not (isinstance(dt, float) and dt > 0):
        raise ValueError(f"dt must be a positive sample time; received {dt!r}")
    rho = as_scalar(forgetting, 'forgetting', positive=True)
    if rho > 1:
        raise ValueError(f"forgetting must be in (0, 1]; received {rho}")
    lam = as_scalar(penalty, 'penalty', nonnegative=True)
    delta = as_scalar(regularization, 'regularization', positive=True)
    Bm, Em = model.B, model.E
    m, l = model.m, model.l
    kmax = as_scalar(max_faulty, 'max_faulty', integer=True, positive=True)
    hyps = [S for size in range(1, min(kmax, m) + 1)
            for S in itertools.combinations(range(m), size)]
    q = 2 * m
    iu = np.triu_indices(q)
    nM = iu[0].size

    def unpack(x):
        R = x.shape[1:]
        M = np.zeros((q, q) + R)
        M[iu] = x[:nM]
        M[iu[1], iu[0]] = x[:nM]
        return M, x[nM:nM + q], x[nM + q]

    def updfcn(t, x, u, params):
        fh, ua = u[:l], u[l:l + m]
        M, b, yy = unpack(x)
        y = -Em @ fh
        if x.ndim == 1:
            Phi = np.hstack([Bm * ua, -Bm])
            M = rho * M + Phi.T @ Phi
            b = rho * b + Phi.T @ y
        else:
            Phi = np.concatenate([Bm[:, :, None] * ua[None], np.broadcast_to(
                -Bm[:, :, None], Bm.shape + ua.shape[1:])], axis=1)
            M = rho * M + np.einsum('niR,njR->ijR', Phi, Phi)
            b = rho * b + np.einsum('niR,nR->iR', Phi, y)
        yy = rho * yy + np.einsum('n...,n...->...', y, y)
        return np.concatenate([M[iu], b, np.reshape(yy, (1,) + np.shape(yy))])

    def outfcn(t, x, u, params):
        M, b, yy = unpack(x)
        batch = x.ndim == 2
        R = x.shape[1] if batch else 1
        Mr = np.moveaxis(M, -1, 0) if batch else M[None]
        br = b.T if batch else b[None]
        yyr = np.atleast_1d(yy)
        best = yyr.copy()                       # the empty hypothesis
        khat = np.zeros((R, m))
        for S in hyps:
            idx = np.array(list(S) + [j + m for j in S])
            sub = Mr[:, idx[:, None], idx[None, :]] + delta * np.eye(idx.size)
            theta = np.linalg.solve(sub, br[:, idx, None])[:, :, 0]
            score = yyr - np.einsum('ri,ri->r', br[:, idx], theta) + lam * len(S) * yyr
            better = score < best
            if np.any(better):
                best = np.where(better, score, best)
                kk = np.zeros((R, m))
                kk[:, list(S)] = theta[:, :len(S)]
                khat = np.where(better[:, None], kk, khat)
        khat = np.clip(khat, 0.0, 1.0)
        return khat.T if batch else khat[0]

    inputs = signal_labels(inputs, 'inputs', [f'fhat[{j}]' for j in range(l)]
                           + [f'ua[{k}]' for k in range(m)])
    outputs = signal_labels(outputs, 'outputs', [f'khat[{k}]' for k in range(m)])
    states = signal_labels(states, 'states', [f'M[{i}]' for i in range(nM)]
                           + [f'b[{i}]' for i in range(q)] + ['yy'])
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs, states=states,
                name=name, dt=dt, params=block_params({}, {}, params, name))
    sys.hypotheses = hyps
    return mark_batched(sys, feedthrough=())
