# faults.py - fault profiles, disturbances, measurement noise and their block
r"""Fault injection: profiles, disturbances, noise, and the exogenous block.

A *profile* is a callable ``f(t)`` that accepts a scalar or an array of
times.  Profiles add (``Step(20, 0.5) + Ramp(60, 0.1)``) and scale
(``2 * Sinusoid(1, 0.5)``).  :func:`case1` and :func:`case2` are the
paper's Section 5 faults.  :class:`SinusoidalDisturbance` and
:class:`GaussianNoise` are seeded, deterministic functions of time, so a
run is reproducible from its seed alone and the block fits either
timebase.  :func:`create_fault_iosystem` turns them into the block that
feeds ``f[j]`` (and ``d[i]``, ``v[i]``) to the plant.  The named scenarios
built from them (``case1``, ``case2``, ``case2-disturbed``, ``nofault``)
are in :mod:`ncsftc_control.blocks.scenarios`.
"""

import math
import numbers

import numpy as np
from control import nlsys

from .._batching import NotCompilableError, lit, mark_batched, mark_compiled
from .._docs import inherit_docstrings
from .._validation import (
    as_later,
    as_matrix,
    as_scalar,
    as_vector,
    block_params,
    check_dt,
    declare_params,
    no_inputs,
    param_scalar,
    reject_kwargs,
    signal_labels,
)
from ._forms import disturbance_source, fault_block_form, noise_source

__all__ = ['FaultProfile', 'Constant', 'Step', 'Ramp', 'ExponentialApproach',
           'Sinusoid', 'Intermittent', 'SumProfile', 'ScaledProfile',
           'case1', 'case2', 'no_fault', 'SinusoidalDisturbance',
           'GaussianNoise', 'create_fault_iosystem', 'fault_change_times']


class FaultProfile:
    """Base class of fault profiles: a function of time, scalar or array."""

    #: Times at which the profile changes abruptly or starts (s).
    change_times = ()

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        inherit_docstrings(cls, FaultProfile, ('__call__', 'at'))

    def __call__(self, t):
        """Evaluate the profile at time(s) `t`.

        Parameters
        ----------
        t : float or ndarray
            Time(s) (s).

        Returns
        -------
        float or ndarray
            Same shape as `t`.

        """
        raise NotImplementedError

    def at(self, t):
        """Evaluate the profile at one time `t` (a float; the fast path of blocks).

        Parameters
        ----------
        t : float
            Time (s).

        Returns
        -------
        float
            The profile's value at `t`.

        """
        return float(self(t))

    def _source(self, t):
        # the compiled form (docs/compiled.md): the text of `at` at the time
        # expression t of a generated kernel
        raise NotCompilableError(f"fault profile {self!r} ({type(self).__name__}) "
                                 "declares no compiled form")

    def __add__(self, other):
        if not isinstance(other, FaultProfile):
            return NotImplemented
        return SumProfile(self, other)

    def __mul__(self, k):
        if isinstance(k, bool) or not isinstance(k, numbers.Real):
            return NotImplemented
        return ScaledProfile(self, float(k))

    __rmul__ = __mul__


def _on(t, start):
    return np.asarray(t, dtype=float) >= start


class Constant(FaultProfile):
    """A constant fault ``value`` at all times.

    Parameters
    ----------
    value : float
        The fault's value.

    """

    def __init__(self, value):
        self.value = as_scalar(value, 'value')

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        return np.zeros_like(np.asarray(t, dtype=float)) + self.value

    def at(self, t):
        """See :meth:`FaultProfile.at`."""
        return self.value

    def _source(self, t):
        return lit(self.value)

    def __repr__(self):
        return f"Constant({self.value:g})"


class Step(FaultProfile):
    """A step of height ``value`` at time ``time``.

    Parameters
    ----------
    time : float
        Onset (s).
    value : float
        Height.

    """

    def __init__(self, time, value):
        self.time = as_scalar(time, 'time', nonnegative=True)
        self.value = as_scalar(value, 'value')
        self.change_times = (self.time,)

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        return np.where(_on(t, self.time), self.value, 0.0)

    def at(self, t):
        """See :meth:`FaultProfile.at`."""
        return self.value if t >= self.time else 0.0

    def _source(self, t):
        return f'({lit(self.value)} if {t} >= {lit(self.time)} else 0.0)'

    def __repr__(self):
        return f"Step({self.time:g}, {self.value:g})"


class Ramp(FaultProfile):
    """A ramp of slope ``slope`` from ``start``, saturating at ``stop``.

    Parameters
    ----------
    start : float
        Start time (s).
    slope : float
        Slope (per s).
    stop : float, optional
        Time after which the ramp holds its value (never, if omitted).

    """

    def __init__(self, start, slope, stop=None):
        self.start = as_scalar(start, 'start', nonnegative=True)
        self.slope = as_scalar(slope, 'slope')
        self.stop = as_later(stop, self.start, 'stop', 'start')
        self.change_times = (self.start,)

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        t = np.asarray(t, dtype=float)
        end = np.inf if self.stop is None else self.stop
        return self.slope * np.clip(t - self.start, 0.0, end - self.start)

    def _source(self, t):
        end = np.inf if self.stop is None else self.stop
        return (f'({lit(self.slope)}*min(max({t} - {lit(self.start)}, 0.0), '
                f'{lit(end - self.start)}))')

    def __repr__(self):
        return f"Ramp({self.start:g}, {self.slope:g}, stop={self.stop})"


class ExponentialApproach(FaultProfile):
    r"""``value * (1 - exp(-rate (t - start)))`` for ``t >= start``.

    Parameters
    ----------
    start : float
        Start time (s).
    value : float
        Final value.
    rate : float
        Rate (1/s), > 0.

    """

    def __init__(self, start, value, rate):
        self.start = as_scalar(start, 'start', nonnegative=True)
        self.value = as_scalar(value, 'value')
        self.rate = as_scalar(rate, 'rate', positive=True)
        self.change_times = (self.start,)

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        t = np.asarray(t, dtype=float)
        s = np.maximum(t - self.start, 0.0)
        return np.where(t >= self.start,
                        self.value * (1.0 - np.exp(-self.rate * s)), 0.0)

    def at(self, t):
        """See :meth:`FaultProfile.at`."""
        if t < self.start:
            return 0.0
        return self.value * (1.0 - math.exp(-self.rate * (t - self.start)))

    def _source(self, t):
        return (f'(0.0 if {t} < {lit(self.start)} else {lit(self.value)}*(1.0 - '
                f'math.exp({lit(-self.rate)}*({t} - {lit(self.start)}))))')

    def __repr__(self):
        return (f"ExponentialApproach({self.start:g}, {self.value:g}, "
                f"{self.rate:g})")


class Sinusoid(FaultProfile):
    """``amplitude * sin(omega (t - start) + phase)`` for ``t >= start``.

    Parameters
    ----------
    amplitude : float
        Amplitude.
    omega : float
        Angular frequency (rad/s), > 0.
    phase : float, optional
        Phase (rad).
    start : float, optional
        Onset (s); default 0.

    """

    def __init__(self, amplitude, omega, phase=0.0, start=0.0):
        self.amplitude = as_scalar(amplitude, 'amplitude')
        self.omega = as_scalar(omega, 'omega', positive=True)
        self.phase = as_scalar(phase, 'phase')
        self.start = as_scalar(start, 'start', nonnegative=True)
        self.change_times = (self.start,)

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        t = np.asarray(t, dtype=float)
        val = self.amplitude * np.sin(self.omega * (t - self.start) + self.phase)
        return np.where(t >= self.start, val, 0.0)

    def _source(self, t):
        return (f'({lit(self.amplitude)}*math.sin({lit(self.omega)}*({t} - '
                f'{lit(self.start)}) + {lit(self.phase)}) if {t} >= '
                f'{lit(self.start)} else 0.0)')

    def __repr__(self):
        return f"Sinusoid({self.amplitude:g}, {self.omega:g})"


class Intermittent(FaultProfile):
    """A fault of height ``value`` that is on for ``duty * period`` of each period.

    Parameters
    ----------
    start : float
        First onset (s).
    period : float
        Repetition period (s), > 0.
    duty : float
        Fraction of each period the fault is on, in (0, 1].
    value : float
        Height.
    stop : float, optional
        No fault after this time.

    """

    def __init__(self, start, period, duty, value, stop=None):
        self.start = as_scalar(start, 'start', nonnegative=True)
        self.period = as_scalar(period, 'period', positive=True)
        self.duty = as_scalar(duty, 'duty', positive=True)
        if self.duty > 1:
            raise ValueError(f"duty must be in (0, 1]; received {self.duty}")
        self.value = as_scalar(value, 'value')
        self.stop = as_later(stop, self.start, 'stop', 'start')
        self.change_times = (self.start,)

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        t = np.asarray(t, dtype=float)
        phase = np.mod(t - self.start, self.period)
        on = (t >= self.start) & (phase < self.duty * self.period)
        if self.stop is not None:
            on &= t < self.stop
        return np.where(on, self.value, 0.0)

    def _source(self, t):
        on = (f'{t} >= {lit(self.start)} and ({t} - {lit(self.start)}) % '
              f'{lit(self.period)} < {lit(self.duty * self.period)}')
        if self.stop is not None:
            on += f' and {t} < {lit(self.stop)}'
        return f'({lit(self.value)} if {on} else 0.0)'

    def __repr__(self):
        return (f"Intermittent({self.start:g}, {self.period:g}, "
                f"{self.duty:g}, {self.value:g})")


class SumProfile(FaultProfile):
    """Sum of profiles (built by ``+``).

    Parameters
    ----------
    *terms : FaultProfile
        The profiles to add.

    """

    def __init__(self, *terms):
        for k, term in enumerate(terms):
            if not isinstance(term, FaultProfile):
                raise TypeError(f"terms[{k}] must be a FaultProfile; received "
                                f"{type(term).__name__}")
        self.terms = terms
        self.change_times = tuple(sorted({c for term in terms
                                          for c in term.change_times}))

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        return sum(term(t) for term in self.terms)

    def at(self, t):
        """See :meth:`FaultProfile.at`."""
        return sum(term.at(t) for term in self.terms)

    def _source(self, t):
        return '(0.0' + ''.join(f' + {term._source(t)}' for term in self.terms) + ')'

    def __repr__(self):
        return " + ".join(repr(term) for term in self.terms)


class ScaledProfile(FaultProfile):
    """A profile multiplied by a constant (built by ``k * profile``).

    Parameters
    ----------
    profile : FaultProfile
        The profile to scale.
    gain : float
        The factor.

    """

    def __init__(self, profile, gain):
        self.profile, self.gain = profile, as_scalar(gain, 'gain')
        self.change_times = profile.change_times

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        return self.gain * self.profile(t)

    def at(self, t):
        """See :meth:`FaultProfile.at`."""
        return self.gain * self.profile.at(t)

    def _source(self, t):
        return f'({lit(self.gain)}*{self.profile._source(t)})'

    def __repr__(self):
        return f"{self.gain:g} * ({self.profile!r})"


def no_fault():
    """Return the zero fault profile.

    Returns
    -------
    Constant
        The zero profile.

    """
    return Constant(0.0)


def case1():
    """The paper's Case 1: 0, then 0.5 from 20 s, then 1.5 from 50 s.

    Returns
    -------
    FaultProfile
        The profile.

    """
    return Step(20.0, 0.5) + Step(50.0, 1.0)


def case2():
    """The paper's Case 2: 0.5 from 20 s, then 1.5 - exp(-0.15 (t - 50)) from 50 s.

    Returns
    -------
    FaultProfile
        The profile.

    """
    return Step(20.0, 0.5) + ExponentialApproach(50.0, 1.0, 0.15)


class SinusoidalDisturbance:
    r"""Seeded band-limited process disturbance :math:`d(t) = E_d s(t)`.

    :math:`s(t) = \sum_k a_k \sin(\omega_k t + \phi_k)` with phases drawn
    from ``numpy.random.default_rng([seed, 0])``.

    Parameters
    ----------
    Ed : array_like, shape (n, r)
        Distribution of the r disturbance channels into the state.
    amplitudes : array_like, shape (K,)
        Amplitudes of the K sinusoids (the same on each channel).
    omegas : array_like, shape (K,)
        Angular frequencies (rad/s).
    seed : int, optional
        Seed of the phases (default 0).

    """

    def __init__(self, Ed, amplitudes, omegas, seed=0):
        self.Ed = as_matrix(Ed, 'Ed')
        self.amplitudes = as_vector(amplitudes, 'amplitudes')
        self.omegas = as_vector(omegas, 'omegas', self.amplitudes.size)
        self.seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
        rng = np.random.default_rng([self.seed, 0])
        self.phases = rng.uniform(0, 2 * np.pi,
                                  (self.Ed.shape[1], self.amplitudes.size))

    @property
    def n(self):
        """State dimension the disturbance enters."""
        return self.Ed.shape[0]

    #: None for one realisation; R for a batch made by :meth:`stack`.
    runs = None

    @classmethod
    def stack(cls, disturbances):
        """One disturbance holding the realisations of R runs.

        Parameters
        ----------
        disturbances : sequence of SinusoidalDisturbance
            The runs' disturbances: the same `Ed`, amplitudes and
            frequencies, their own phases.

        Returns
        -------
        SinusoidalDisturbance
            Calling it at `t` gives an (n, R) array, column r equal to run
            r's disturbance.

        """
        first = disturbances[0]
        for d in disturbances[1:]:
            if not (np.array_equal(d.Ed, first.Ed)
                    and np.array_equal(d.amplitudes, first.amplitudes)
                    and np.array_equal(d.omegas, first.omegas)):
                raise ValueError("disturbances to stack must share Ed, "
                                 "amplitudes and omegas")
        out = cls.__new__(cls)
        out.Ed, out.amplitudes, out.omegas = first.Ed, first.amplitudes, first.omegas
        out.seed = [d.seed for d in disturbances]
        out.phases = np.stack([d.phases for d in disturbances], axis=-1)
        out.runs = len(disturbances)
        return out

    def __call__(self, t):
        """Disturbance at time `t` (scalar).

        Parameters
        ----------
        t : float

        Returns
        -------
        ndarray, shape (n,) or (n, R)
            One realisation, or R of them as columns (:meth:`stack`).

        """
        if self.runs is None:
            s = np.sin(self.omegas * t + self.phases) @ self.amplitudes
        else:                             # phases (r, K, R)
            s = self.amplitudes @ np.sin(self.omegas[:, None] * t + self.phases)
        return self.Ed @ s


class GaussianNoise:
    """Seeded zero-mean Gaussian noise, held constant over each sample period.

    Sample ``k`` covers ``[k h, (k + 1) h)``; the samples of chunk ``c``
    (indices ``c * 4096`` to ``c * 4096 + 4095``) are the first rows of
    ``numpy.random.default_rng([seed, 1, c]).standard_normal((4096, p))``,
    scaled by `std`, so the value at any time depends on (seed, time) alone.
    Only the rows a simulation reaches are drawn (a prefix of the same
    stream: the draws are sequential, so a chunk drawn in part holds the same
    values), growing by doubling, and only the two most recent chunks are
    kept: the memory does not grow with the horizon.

    Parameters
    ----------
    std : array_like, shape (p,)
        Standard deviation of each channel.
    period : float
        Sample period h (s), > 0.
    seed : int, optional
        Seed (default 0).

    """

    _CHUNK = 4096

    def __init__(self, std, period, seed=0):
        self.std = as_vector(std, 'std')
        if np.any(self.std < 0):
            raise ValueError(f"std must be >= 0; received {self.std}")
        self.period = as_scalar(period, 'period', positive=True)
        self.seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
        self._chunks = {}

    @property
    def p(self):
        """Number of channels."""
        return self.std.size

    #: None for one realisation; R for a batch made by :meth:`stack`.
    runs = None

    @classmethod
    def stack(cls, noises):
        """One noise holding the realisations of R runs.

        Parameters
        ----------
        noises : sequence of GaussianNoise
            The runs' noises: the same `std` and period, their own seeds.

        Returns
        -------
        GaussianNoise
            Calling it at `t` gives a (p, R) array, column r equal to run
            r's noise.

        """
        first = noises[0]
        for v in noises[1:]:
            if not (np.array_equal(v.std, first.std) and v.period == first.period):
                raise ValueError("noises to stack must share std and period")
        out = cls(first.std, first.period, 0)
        out.seed = [v.seed for v in noises]
        out.runs = len(noises)
        return out

    #: Chunks kept in memory (a simulation moves forward through them).
    _KEEP = 2
    #: Fewest rows drawn of a chunk at once.
    _MIN_ROWS = 64

    def _chunk(self, c, rows):
        """The first `rows` (or more) samples of chunk `c`, shape (n, p[, R])."""
        block = self._chunks.get(c)
        if block is not None and block.shape[0] >= rows:
            return block
        have = 0 if block is None else block.shape[0]
        n = min(self._CHUNK, max(rows, 2 * have, self._MIN_ROWS))
        seeds = [self.seed] if self.runs is None else self.seed
        block = np.stack([np.random.default_rng([s, 1, c]).standard_normal(
            (n, self.p)) * self.std for s in seeds], axis=-1)
        if self.runs is None:
            block = block[..., 0]
        self._chunks.pop(c, None)
        while len(self._chunks) >= self._KEEP:
            self._chunks.pop(next(iter(self._chunks)))
        self._chunks[c] = block
        return block

    def samples(self, k):
        """Noise samples of indices `k` (int array).

        Parameters
        ----------
        k : int or ndarray of int
            Sample indices (sample k holds over [k h, (k + 1) h)).

        Returns
        -------
        ndarray
            Shape ``k.shape + (p,)``, or ``k.shape + (p, R)`` for R runs.

        """
        k = np.asarray(k, dtype=np.int64)
        chunk, off = np.divmod(k, self._CHUNK)
        tail = (self.p,) if self.runs is None else (self.p, self.runs)
        out = np.empty(k.shape + tail)
        for c in np.unique(chunk):
            sel = chunk == c
            rows = off[sel]
            out[sel] = self._chunk(int(c), int(rows.max()) + 1)[rows]
        return out

    def __call__(self, t):
        """Noise at time `t` (scalar).

        Parameters
        ----------
        t : float

        Returns
        -------
        ndarray, shape (p,) or (p, R)
            One realisation, or R of them as columns (:meth:`stack`).

        """
        c, off = divmod(int(self._index(t)), self._CHUNK)
        return self._chunk(c, off + 1)[off]

    def _index(self, t):
        # the sample in force at time(s) t (sample k covers [k h, (k + 1) h))
        k = np.floor(np.asarray(t, dtype=float) / self.period + 1e-9)
        return np.maximum(k, 0).astype(np.int64)


def fault_change_times(profiles):
    """Sorted union of the change times of a list of profiles.

    Parameters
    ----------
    profiles : list of FaultProfile
        Fault profiles.

    Returns
    -------
    list of float
        The change times (s), sorted, without repeats.

    """
    return sorted({c for prof in profiles for c in prof.change_times})


def _as_profiles(fault, l):
    if isinstance(fault, str):
        if fault not in _CASES:
            raise ValueError(f"fault must be one of {sorted(_CASES)} or a "
                             f"FaultProfile; received {fault!r}")
        fault = _CASES[fault]()
    if isinstance(fault, FaultProfile):
        fault = [fault] + [no_fault() for _ in range(l - 1)]
    fault = list(fault)
    if len(fault) != l:
        raise ValueError(f"fault must give {l} profiles (one per fault "
                         f"channel); received {len(fault)}")
    for j, prof in enumerate(fault):
        if not isinstance(prof, FaultProfile):
            raise TypeError(f"fault[{j}] must be a FaultProfile; received "
                            f"{type(prof).__name__}")
    return fault


_CASES = {'case1': case1, 'case2': case2, 'nofault': no_fault,
          'none': no_fault}


def create_fault_iosystem(l=1, fault='case1', *, disturbance=None, noise=None,
                          inputs=None, outputs=None, name='fault', dt=None,
                          params=None, **kwargs):
    r"""Create the exogenous block: fault ``f[j]``, disturbance, noise.

    Parameters
    ----------
    l : int, optional
        Number of fault channels (``model.l``).
    fault : str, FaultProfile or list of FaultProfile, optional
        ``'case1'`` (default), ``'case2'``, ``'nofault'``, a profile (fault
        channel 0; others zero) or one profile per channel.
    disturbance : SinusoidalDisturbance or callable, optional
        Process disturbance ``d(t)`` of shape (n,): adds outputs ``d[i]``.
    noise : GaussianNoise or callable, optional
        Measurement noise ``v(t)`` of shape (p,): adds outputs ``v[i]``.
    inputs : None or 0, optional
        The block has no inputs: fault, disturbance and noise are seeded
        functions of time, so a run is reproducible from its seed.  To
        drive the loop with signals of your own, expose them:
        ``create_ncs_iosystem(model, inputs='fault')`` (or
        ``'disturbance'``, ``'noise'``, ``'f[{i}]'``).
    outputs : str or list of str, optional
        Labels (a list, or a format string expanded over all outputs);
        defaults ``f[j]`` then ``d[i]`` and ``v[i]``.
    name : str, optional
        System name (default ``'fault'``).
    dt : None, 0 or float, optional
        Static block; ``None`` (default) fits either timebase.
    params : dict, optional
        Run-time key ``fault_scale`` (multiplies the fault, default 1).
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        The block, ready for :func:`control.interconnect`.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> flt = nc.create_fault_iosystem(1, 'case1')
    >>> float(flt.output(30.0, [], [])[0])
    0.5

    """
    reject_kwargs(kwargs)
    no_inputs(inputs, 'fault')
    l = as_scalar(l, 'l', integer=True, positive=True)
    dt = check_dt(dt)
    profiles = _as_profiles(fault, l)
    nd = nv = 0
    runs = {getattr(sig, 'runs', None) for sig in (disturbance, noise)
            if sig is not None} - {None}
    if len(runs) > 1:
        raise ValueError("disturbance and noise hold different numbers of "
                         f"runs: {sorted(runs)}")
    R = runs.pop() if runs else None
    if disturbance is not None:
        if not callable(disturbance):
            raise TypeError("disturbance must be callable d(t) -> ndarray; "
                            f"received {type(disturbance).__name__}")
        nd = np.asarray(disturbance(0.0)).shape[0]
    if noise is not None:
        if not callable(noise):
            raise TypeError("noise must be callable v(t) -> ndarray; received "
                            f"{type(noise).__name__}")
        nv = np.asarray(noise(0.0)).shape[0]

    evals = [prof.at for prof in profiles]

    def outfcn(t, x, u, params):
        scale = params.get('fault_scale', 1.0)
        f = np.array([scale * ev(t) for ev in evals])
        if not (nd or nv):
            return f
        out = np.empty((l + nd + nv,) if R is None else (l + nd + nv, R))
        out[:l] = f if R is None else f[:, None]   # f: the same in every run
        if nd:
            out[l:l + nd] = disturbance(t)
        if nv:
            out[l + nd:] = noise(t)
        return out

    outputs = signal_labels(outputs, 'outputs',
                            [f'f[{j}]' for j in range(l)]
                            + [f'd[{i}]' for i in range(nd)]
                            + [f'v[{i}]' for i in range(nv)])
    schema = {'fault_scale': param_scalar()}
    defaults = block_params(schema, {'fault_scale': 1.0}, params, 'fault')
    sys = nlsys(None, outfcn, inputs=0, outputs=outputs, name=name,
                dt=dt, params=defaults)
    declare_params(sys, schema)
    sys.fault_profiles = profiles
    sys.disturbance = disturbance
    sys.noise = noise
    mark_compiled(sys, fault_block_form(name, profiles, {
        SinusoidalDisturbance: disturbance_source, GaussianNoise: noise_source},
        disturbance, noise))
    return mark_batched(sys, feedthrough=(), runs=R)
