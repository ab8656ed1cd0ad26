# actuator.py - the plant-side actuator stage: limits, actuator faults, their block
r"""The plant's actuators as they are: limits and non-additive faults.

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
lock-in-place: 1, s; float: 1, 0); the controller-side estimators of
:mod:`ncsftc_control.actuators.estimation` regress on that form.  The
additive faults of :mod:`ncsftc_control.blocks.faults` add to the actuator
faults: the plant delivers :math:`B a + E f`.

**The stage.**  :func:`actuator_stage` validates limits and faults into an
:class:`ActuatorStage` (limits, then faults, with their memory), which both
the plant block (:func:`~ncsftc_control.blocks.plant.create_plant_iosystem`
with ``limits=`` / ``actuator_faults=``) and the separate actuator block
:func:`create_actuator_iosystem` use.
"""

import numbers

import numpy as np
from control import nlsys

from .._batching import NotCompilableError, lit, mark_batched, mark_compiled
from .._docs import inherit_docstrings
from .._validation import (
    as_scalar,
    block_params,
    check_dt,
    reject_kwargs,
    signal_labels,
)
from ..model import NCSModel
from .faults import Constant, FaultProfile

__all__ = ['ActuatorLimits', 'ActuatorFault', 'LossOfEffectiveness',
           'LockInPlace', 'StuckAt', 'Float', 'ActuatorFaultSet',
           'ActuatorStage', 'actuator_stage', 'create_actuator_iosystem']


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
    >>> from ncsftc_control.blocks.actuator import ActuatorLimits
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

    def _source(self, t, ua, held):
        # the compiled form: the text of `deliver` for one run (names ua, held)
        raise NotCompilableError(f"actuator fault {self!r} declares no compiled form")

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

    def _source(self, t, ua, held):
        return f'(1.0 - {self.k._source(t)})*{ua}'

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

    def _source(self, t, ua, held):
        return f'{held} + 0.0*{ua}'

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

    def _source(self, t, ua, held):
        return f'{lit(self.value)} + 0.0*{ua}'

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

    def _source(self, t, ua, held):
        return f'0.0*{ua}'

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
    >>> from ncsftc_control.blocks.actuator import ActuatorFaultSet, LossOfEffectiveness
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

    # -- the compiled form (docs/compiled.md): received, deliver and advance
    # as names of a generated kernel (cx its context; xa, z, ua lists of names)

    def _received_source(self, cx, xa, z):
        lim = self.limits
        out = []
        for j in range(self.m):
            lo, hi = lit(lim.umin[j]), lit(lim.umax[j])
            if self.rate:
                step = lit(lim.rate[j] * self.dt)
                hi = cx.let(f'min({hi}, {xa[j]} + {step})')
                lo = cx.let(f'min(max({lo}, {xa[j]} - {step}), {hi})')
            out.append(cx.let(f'min({hi}, max({lo}, {z[j]}))'))
        return out

    def _deliver_source(self, cx, ua, xa):
        held = xa[self.nr:self.nr + self.nl] if self.lock else ua
        out = list(ua)
        for flt in self.faults.faults:
            on = cx.let(f't >= {lit(flt.time)}', step=True)
            j = flt.actuator
            out[j] = cx.let(f'({flt._source("t", out[j], held[j])} if {on} '
                            f'else {out[j]})')
        return out

    def _advance_source(self, cx, ua, xa):
        parts = list(ua) if self.rate else []
        if self.lock:
            held, mem = xa[self.nr:self.nr + self.nl], list(ua)
            for flt in self.faults.faults:
                if flt.needs_memory:
                    on = cx.let(f't >= {lit(flt.time)}', step=True)
                    mem[flt.actuator] = cx.let(f'({held[flt.actuator]} if {on} '
                                               f'else {mem[flt.actuator]})')
            parts += mem
        return parts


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
    >>> from ncsftc_control.blocks.actuator import (ActuatorLimits, StuckAt,
    ...                                             create_actuator_iosystem)
    >>> act = create_actuator_iosystem(2, limits=ActuatorLimits(2, umax=1.0),
    ...                                faults=[StuckAt(1, 5.0, 0.2)])
    >>> act.output(6.0, [], [3.0, -0.5]).tolist()    # ua, then za
    [1.0, -0.5, 1.0, 0.2]

    """
    reject_kwargs(kwargs)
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
    def emit(cx, params):
        # the compiled form: the stage's own sources
        xa = cx.x
        ua = stage._received_source(cx, xa, cx.u[:m])
        cx.set_outputs(ua + stage._deliver_source(cx, ua, xa))
        return lambda: cx.set_next(stage._advance_source(cx, ua, xa))

    mark_batched(sys, feedthrough=range(m))
    mark_compiled(sys, emit)
    sys.limits = stage.limits
    sys.actuator_faults = stage.faults
    return sys
