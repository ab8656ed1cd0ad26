# network.py - a random-delay, lossy packet channel as a sampled python-control block
r"""A real network between controller and actuator, packet by packet.

The mean-value model of :mod:`~ncsftc_control.delay` replaces the network by
the expectation :math:`E[u(t - \tau)]`.  :func:`create_network_iosystem`
simulates one realisation instead:

* the controller's output is sampled every `h` seconds: packet :math:`i`
  carries :math:`u(i h)` and its timestamp :math:`i h`;
* each packet gets an independent delay :math:`\tau_i` drawn from a delay
  distribution (:class:`Exponential` with the model's :math:`\lambda` by
  default, :class:`Gamma`/:class:`Erlang`, :class:`Uniform`,
  :class:`ConstantDelay`, :class:`LogNormal`, :class:`Empirical`);
* packets are lost independently (:class:`BernoulliLoss`) or in bursts
  (:class:`GilbertElliottLoss`);
* the actuator applies a packet on arrival and holds it (zero-order hold):
  with ``protocol='newest'`` a packet older than the one being applied is
  discarded; with ``protocol='last'`` the last packet to arrive wins.

Arrivals are resolved on the simulation grid `dt`: a packet arriving in
:math:`((j-1) dt, j dt]` is applied from :math:`t = j\,dt` (and never in the
step it is sent).  Every random number comes from
``numpy.random.default_rng([seed, run, stream, chunk])``, so a run is a
function of ``(seed, run)`` alone, whatever the simulation length.
"""

import math
import numbers

import numpy as np
from control import nlsys
from scipy import special, stats

from ._batching import mark_batched
from ._validation import as_scalar, multiple_of, reject_kwargs
from .model import check_model

__all__ = ['DelayDistribution', 'Exponential', 'Gamma', 'Erlang', 'Uniform',
           'ConstantDelay', 'LogNormal', 'Empirical', 'BernoulliLoss',
           'GilbertElliottLoss', 'NoLoss', 'NetworkChannel',
           'create_network_iosystem', 'delay_distribution', 'NETWORKS',
           'PROTOCOLS']

#: Actuator rules accepted by :func:`create_network_iosystem`.
PROTOCOLS = ('newest', 'last')

_CHUNK = 4096


class DelayDistribution:
    """Base class of packet-delay distributions (delays in seconds, >= 0)."""

    def sample(self, rng, size):
        """Draw `size` delays with the numpy Generator `rng`.

        Parameters
        ----------
        rng : numpy.random.Generator
        size : int

        Returns
        -------
        ndarray, shape (size,)

        """
        raise NotImplementedError

    @property
    def mean(self):
        """Mean delay (s)."""
        return self.moment(1)

    @property
    def var(self):
        """Variance of the delay (s^2)."""
        return self.moment(2) - self.moment(1) ** 2

    def moment(self, k):
        """Raw moment :math:`E[T^k]`.

        Parameters
        ----------
        k : int

        Returns
        -------
        float

        """
        raise NotImplementedError

    def laplace(self, s):
        r"""Laplace transform :math:`F_T(s) = E[e^{-sT}]`.

        Parameters
        ----------
        s : complex or ndarray

        Returns
        -------
        complex or ndarray

        """
        raise NotImplementedError

    def quantile(self, q):
        """Quantile function (inverse CDF) at `q` in [0, 1).

        Parameters
        ----------
        q : float

        Returns
        -------
        float

        """
        raise NotImplementedError

    def cdf(self, t):
        r"""Cumulative distribution function :math:`P(T \le t)`.

        Parameters
        ----------
        t : float or array_like
            Delays (s); any real values (``cdf`` is 0 below the support).

        Returns
        -------
        float or ndarray
            Same shape as `t`, non-decreasing and right-continuous in `t`.

        """
        raise NotImplementedError(
            f"{type(self).__name__} does not define cdf(t); subclasses of "
            "DelayDistribution must implement it to be used by age_chain")


class Gamma(DelayDistribution):
    r"""Gamma delay with `shape` :math:`k` and `rate` :math:`\beta`.

    :math:`F_T(s) = (\beta / (s + \beta))^k`, mean :math:`k/\beta`.

    Parameters
    ----------
    shape : float
        Shape :math:`k > 0`.
    rate : float, optional
        Rate :math:`\beta > 0` (1/s).
    mean : float, optional
        Mean delay (s), instead of `rate`.

    """

    def __init__(self, shape, rate=None, *, mean=None):
        self.shape = as_scalar(shape, 'shape', positive=True)
        if (rate is None) == (mean is None):
            raise ValueError("give exactly one of rate or mean; received "
                             f"rate={rate!r}, mean={mean!r}")
        if rate is None:
            rate = self.shape / as_scalar(mean, 'mean', positive=True)
        self.rate = as_scalar(rate, 'rate', positive=True)

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return rng.gamma(self.shape, 1.0 / self.rate, size)

    def moment(self, k):
        """See :meth:`DelayDistribution.moment`."""
        return float(np.exp(special.gammaln(self.shape + k)
                            - special.gammaln(self.shape)) / self.rate ** k)

    def laplace(self, s):
        """See :meth:`DelayDistribution.laplace`."""
        return (self.rate / (np.asarray(s) + self.rate)) ** self.shape

    def quantile(self, q):
        """See :meth:`DelayDistribution.quantile`."""
        return float(stats.gamma.ppf(q, self.shape, scale=1.0 / self.rate))

    def cdf(self, t):
        r"""CDF of the gamma delay (``scipy.stats.gamma``); 0 for ``t < 0``.

        Parameters
        ----------
        t : float or array_like
            Delays (s).

        Returns
        -------
        float or ndarray
            :math:`P(T \le t)`, same shape as `t`.

        """
        t = np.asarray(t, dtype=float)
        return stats.gamma.cdf(t, self.shape, scale=1.0 / self.rate)[()]

    def __repr__(self):
        return f"Gamma(shape={self.shape:g}, rate={self.rate:g})"


class Erlang(Gamma):
    r"""Erlang delay: a gamma delay with integer shape (a chain of `shape` exponentials).

    Parameters
    ----------
    shape : int
        Number of exponential stages, >= 1.
    rate : float, optional
        Rate of each stage (1/s).
    mean : float, optional
        Mean delay (s), instead of `rate`.

    """

    def __init__(self, shape, rate=None, *, mean=None):
        shape = as_scalar(shape, 'shape', integer=True, positive=True)
        super().__init__(shape, rate, mean=mean)
        self.shape = int(shape)

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return rng.gamma(self.shape, 1.0 / self.rate, size)

    def __repr__(self):
        return f"Erlang(shape={self.shape}, rate={self.rate:g})"


class Exponential(Erlang):
    r"""Exponential delay :math:`T \sim \mathrm{Exp}(\lambda)`, the paper's network.

    :math:`F_T(s) = \lambda / (s + \lambda)`.

    Parameters
    ----------
    rate : float, optional
        :math:`\lambda > 0` (1/s).
    mean : float, optional
        Mean delay :math:`1/\lambda` (s), instead of `rate`.

    """

    def __init__(self, rate=None, *, mean=None):
        super().__init__(1, rate, mean=mean)

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return rng.exponential(1.0 / self.rate, size)

    def cdf(self, t):
        r"""CDF :math:`1 - e^{-\lambda t}` for ``t >= 0``, 0 below.

        Parameters
        ----------
        t : float or array_like
            Delays (s).

        Returns
        -------
        float or ndarray
            :math:`P(T \le t)`, same shape as `t`.

        """
        t = np.asarray(t, dtype=float)
        return np.where(t > 0, -np.expm1(-self.rate * np.maximum(t, 0.0)),
                        0.0)[()]

    def __repr__(self):
        return f"Exponential(rate={self.rate:g})"


class Uniform(DelayDistribution):
    r"""Uniform delay on ``[low, high]``.

    :math:`F_T(s) = (e^{-s a} - e^{-s b}) / (s (b - a))`.

    Parameters
    ----------
    low, high : float
        Bounds (s), ``0 <= low < high``.

    """

    def __init__(self, low, high):
        self.low = as_scalar(low, 'low', nonnegative=True)
        self.high = as_scalar(high, 'high', positive=True)
        if not self.high > self.low:
            raise ValueError(f"high must be > low={self.low}; received "
                             f"{self.high}")

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return rng.uniform(self.low, self.high, size)

    def moment(self, k):
        """See :meth:`DelayDistribution.moment`."""
        a, b = self.low, self.high
        return (b ** (k + 1) - a ** (k + 1)) / ((k + 1) * (b - a))

    def laplace(self, s):
        """See :meth:`DelayDistribution.laplace`."""
        s = np.asarray(s, dtype=complex)
        a, b = self.low, self.high
        with np.errstate(invalid='ignore', divide='ignore'):
            val = (np.exp(-s * a) - np.exp(-s * b)) / (s * (b - a))
        return np.where(s == 0, 1.0, val)

    def quantile(self, q):
        """See :meth:`DelayDistribution.quantile`."""
        return self.low + q * (self.high - self.low)

    def cdf(self, t):
        r"""CDF :math:`(t - a) / (b - a)` clipped to [0, 1].

        Parameters
        ----------
        t : float or array_like
            Delays (s).

        Returns
        -------
        float or ndarray
            :math:`P(T \le t)`, same shape as `t`.

        """
        t = np.asarray(t, dtype=float)
        return np.clip((t - self.low) / (self.high - self.low), 0.0, 1.0)[()]

    def __repr__(self):
        return f"Uniform({self.low:g}, {self.high:g})"


class ConstantDelay(DelayDistribution):
    r"""A deterministic delay `value` (s): :math:`F_T(s) = e^{-s T}`.

    Parameters
    ----------
    value : float
        Delay (s), >= 0.

    """

    def __init__(self, value):
        self.value = as_scalar(value, 'value', nonnegative=True)

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return np.full(size, self.value)

    def moment(self, k):
        """See :meth:`DelayDistribution.moment`."""
        return self.value ** k

    def laplace(self, s):
        """See :meth:`DelayDistribution.laplace`."""
        return np.exp(-np.asarray(s) * self.value)

    def quantile(self, q):
        """See :meth:`DelayDistribution.quantile`."""
        return self.value

    def cdf(self, t):
        r"""Right-continuous step: 1 for ``t >= value``, else 0.

        Parameters
        ----------
        t : float or array_like
            Delays (s).

        Returns
        -------
        float or ndarray
            :math:`P(T \le t)`, same shape as `t`.

        """
        t = np.asarray(t, dtype=float)
        return np.where(t >= self.value, 1.0, 0.0)[()]

    def __repr__(self):
        return f"ConstantDelay({self.value:g})"


class LogNormal(DelayDistribution):
    r"""Log-normal delay: :math:`\ln T \sim N(\mu, \sigma^2)`.

    :math:`F_T(s)` has no closed form; :meth:`laplace` integrates it
    numerically (Gauss-Hermite).

    Parameters
    ----------
    mu, sigma : float, optional
        Parameters of :math:`\ln T`.
    mean, cv : float, optional
        Mean delay (s) and coefficient of variation, instead of `mu`,
        `sigma`.

    """

    def __init__(self, mu=None, sigma=None, *, mean=None, cv=None):
        if mean is not None or cv is not None:
            if mu is not None or sigma is not None:
                raise ValueError("give (mu, sigma) or (mean, cv), not both")
            mean = as_scalar(mean, 'mean', positive=True)
            cv = as_scalar(1.0 if cv is None else cv, 'cv', positive=True)
            sigma = math.sqrt(math.log1p(cv ** 2))
            mu = math.log(mean) - sigma ** 2 / 2
        if mu is None or sigma is None:
            raise ValueError("give (mu, sigma) or mean (and cv); received "
                             f"mu={mu!r}, sigma={sigma!r}")
        self.mu = as_scalar(mu, 'mu')
        self.sigma = as_scalar(sigma, 'sigma', positive=True)

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return rng.lognormal(self.mu, self.sigma, size)

    def moment(self, k):
        """See :meth:`DelayDistribution.moment`."""
        return math.exp(k * self.mu + (k * self.sigma) ** 2 / 2)

    def laplace(self, s):
        """See :meth:`DelayDistribution.laplace`."""
        x, w = np.polynomial.hermite.hermgauss(80)
        T = np.exp(self.mu + math.sqrt(2) * self.sigma * x)
        s = np.asarray(s, dtype=complex)
        return (np.exp(-s[..., None] * T) @ w) / math.sqrt(math.pi)

    def quantile(self, q):
        """See :meth:`DelayDistribution.quantile`."""
        return float(stats.lognorm.ppf(q, self.sigma, scale=math.exp(self.mu)))

    def cdf(self, t):
        r"""CDF of the log-normal delay (``scipy.stats.lognorm``); 0 for ``t <= 0``.

        Parameters
        ----------
        t : float or array_like
            Delays (s).

        Returns
        -------
        float or ndarray
            :math:`P(T \le t)`, same shape as `t`.

        """
        t = np.asarray(t, dtype=float)
        return stats.lognorm.cdf(t, self.sigma, scale=math.exp(self.mu))[()]

    def __repr__(self):
        return f"LogNormal(mu={self.mu:g}, sigma={self.sigma:g})"


class Empirical(DelayDistribution):
    """Delays resampled (with replacement) from observed `samples`.

    Parameters
    ----------
    samples : array_like, shape (N,)
        Observed delays (s), finite and >= 0.

    """

    def __init__(self, samples):
        self.samples = check_delays(samples, 'samples')

    def sample(self, rng, size):
        """See :meth:`DelayDistribution.sample`."""
        return rng.choice(self.samples, size)

    def moment(self, k):
        """See :meth:`DelayDistribution.moment`."""
        return float(np.mean(self.samples ** k))

    def laplace(self, s):
        """See :meth:`DelayDistribution.laplace`."""
        s = np.asarray(s, dtype=complex)
        return np.mean(np.exp(-s[..., None] * self.samples), axis=-1)

    def quantile(self, q):
        """See :meth:`DelayDistribution.quantile`."""
        return float(np.quantile(self.samples, q))

    def cdf(self, t):
        r"""Empirical CDF: the fraction of `samples` that are ``<= t``.

        Parameters
        ----------
        t : float or array_like
            Delays (s).

        Returns
        -------
        float or ndarray
            :math:`P(T \le t)`, same shape as `t`.

        """
        t = np.asarray(t, dtype=float)
        srt = np.sort(self.samples)
        return (np.searchsorted(srt, t, side='right') / srt.size)[()]

    def __repr__(self):
        return f"Empirical({self.samples.size} samples, mean={self.mean:g})"


def check_delays(samples, name):
    """Return `samples` as a 1-D array of finite, non-negative delays.

    Parameters
    ----------
    samples : array_like
    name : str
        Argument name for the error message.

    Returns
    -------
    ndarray

    """
    arr = np.asarray(samples, dtype=float).ravel()
    if arr.size == 0:
        raise ValueError(f"{name} must hold at least one delay; received none")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite delays; received "
                         f"{arr[~np.isfinite(arr)][:3]} among them")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative delays (s); received "
                         f"{arr[arr < 0][:3]} among them")
    return arr


__all__.append('check_delays')


def _probability(value, name):
    value = as_scalar(value, name)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1]; received "
                         f"{value!r}")
    return value


class NoLoss:
    """No packet is lost."""

    def lost(self, seed, run, count):
        """Loss flags of the first `count` packets of run (seed, run).

        Parameters
        ----------
        seed, run, count : int

        Returns
        -------
        ndarray of bool, shape (count,)

        """
        return np.zeros(count, dtype=bool)

    def __repr__(self):
        return "NoLoss()"


class BernoulliLoss(NoLoss):
    """Each packet is lost independently with probability `p`.

    Parameters
    ----------
    p : float
        Loss probability in [0, 1].

    """

    def __init__(self, p):
        self.p = _probability(p, 'p')

    def lost(self, seed, run, count):
        """See :meth:`NoLoss.lost`."""
        out = np.empty(count, dtype=bool)
        for c in range(-(-count // _CHUNK)):
            u = np.random.default_rng([seed, run, 1, c]).random(_CHUNK)
            n = min(_CHUNK, count - c * _CHUNK)
            out[c * _CHUNK:c * _CHUNK + n] = u[:n] < self.p
        return out

    def __repr__(self):
        return f"BernoulliLoss({self.p:g})"


class GilbertElliottLoss(NoLoss):
    r"""Bursty loss: a two-state (good/bad) Markov chain over packets.

    From good the chain goes bad with probability `p_gb` per packet, from
    bad it recovers with probability `p_bg`; a packet is lost with
    probability `loss_good` in the good state and `loss_bad` in the bad
    state.  The stationary loss rate is :math:`(p_{bg} l_g + p_{gb} l_b) /
    (p_{gb} + p_{bg})`.  The chain starts in the good state.

    Parameters
    ----------
    p_gb, p_bg : float
        Transition probabilities in [0, 1] (`p_bg` > 0).
    loss_good, loss_bad : float, optional
        Loss probabilities in each state (default 0 and 1).

    """

    def __init__(self, p_gb, p_bg, loss_good=0.0, loss_bad=1.0):
        self.p_gb = _probability(p_gb, 'p_gb')
        self.p_bg = _probability(p_bg, 'p_bg')
        if self.p_bg == 0:
            raise ValueError("p_bg must be > 0 (the bad state must be left); "
                             "received 0")
        self.loss_good = _probability(loss_good, 'loss_good')
        self.loss_bad = _probability(loss_bad, 'loss_bad')

    @property
    def loss_rate(self):
        """Stationary loss probability."""
        tot = self.p_gb + self.p_bg
        return (self.p_bg * self.loss_good + self.p_gb * self.loss_bad) / tot

    def bad_states(self, seed, run, count):
        """Bad-state flags of the first `count` packets.

        Sojourns are geometric and drawn in fixed batches from
        ``default_rng([seed, run, 2])``, so the first packets' states do not
        depend on `count`.

        Parameters
        ----------
        seed, run, count : int

        Returns
        -------
        ndarray of bool, shape (count,)

        """
        rng = np.random.default_rng([seed, run, 2])
        bad = np.zeros(count, dtype=bool)
        pos = 0
        while pos < count:
            good_len = (rng.geometric(self.p_gb, 1024) if self.p_gb > 0
                        else np.full(1024, count + 1))
            bad_len = rng.geometric(self.p_bg, 1024)
            for gl, bl in zip(good_len, bad_len, strict=True):
                # Sojourns alternate good, bad, ... from packet 0 (good);
                # a geometric(p) sojourn ends with probability p per packet.
                pos += int(gl)
                if pos >= count:
                    break
                bad[pos:pos + int(bl)] = True
                pos += int(bl)
                if pos >= count:
                    break
        return bad

    def lost(self, seed, run, count):
        """See :meth:`NoLoss.lost`."""
        bad = self.bad_states(seed, run, count)
        out = np.empty(count)
        for c in range(-(-count // _CHUNK)):
            draws = np.random.default_rng([seed, run, 1, c]).random(_CHUNK)
            n = min(_CHUNK, count - c * _CHUNK)
            out[c * _CHUNK:c * _CHUNK + n] = draws[:n]
        prob = np.where(bad, self.loss_bad, self.loss_good)
        return out < prob

    def __repr__(self):
        return (f"GilbertElliottLoss(p_gb={self.p_gb:g}, p_bg={self.p_bg:g}, "
                f"loss_good={self.loss_good:g}, loss_bad={self.loss_bad:g})")


def _as_loss(loss):
    if loss is None:
        return NoLoss()
    if isinstance(loss, NoLoss):
        return loss
    if isinstance(loss, numbers.Real) and not isinstance(loss, bool):
        return BernoulliLoss(_probability(loss, 'loss'))
    raise TypeError("loss must be None, a probability, BernoulliLoss or "
                    f"GilbertElliottLoss; received {type(loss).__name__}")


class NetworkChannel:
    r"""One realisation of the packet channel: which packet is applied when.

    Which packet the actuator applies at each grid step depends on the
    timestamps, delays and losses only, never on the values carried, so it
    is computed once per run (:meth:`schedule`); the values are filled in
    by the block (or the batched engine) as the controller sends them.

    Parameters
    ----------
    delay : DelayDistribution
    loss : NoLoss, BernoulliLoss or GilbertElliottLoss
    protocol : {'newest', 'last'}
    h : float
        Controller sampling period (s).
    dt : float
        Simulation step (s); `h` must be an integer multiple of it.
    seed, run : int
        The realisation's seeds.
    max_age : float, optional
        The actuator keeps the last ``K = ceil(max_age / h)`` packets sent;
        a packet whose delay exceeds ``K h`` is discarded.  Default: the
        delay's 1 - 1e-7 quantile plus `h` (at most 60 s).

    """

    def __init__(self, delay, loss, protocol, h, dt, seed, run, max_age=None):
        if not isinstance(delay, DelayDistribution):
            raise TypeError("delay must be a DelayDistribution; received "
                            f"{type(delay).__name__}")
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {list(PROTOCOLS)}; "
                             f"received {protocol!r}")
        self.delay = delay
        self.loss = _as_loss(loss)
        self.protocol = protocol
        self.h = as_scalar(h, 'h', positive=True)
        self.dt = as_scalar(dt, 'dt', positive=True)
        self.N = multiple_of(self.h, self.dt, 'h', 'dt')
        self.seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
        self.run = as_scalar(run, 'run', integer=True, nonnegative=True)
        if max_age is None:
            max_age = min(delay.quantile(1 - 1e-7), 60.0) + self.h
        self.max_age = as_scalar(max_age, 'max_age', positive=True)
        #: Ring-buffer length in packets.
        self.K = max(1, int(math.ceil(self.max_age / self.h - 1e-9)))
        self._sched = np.zeros(0, dtype=np.int64)

    def delays(self, count):
        """Delays (s) of the first `count` packets.

        Parameters
        ----------
        count : int

        Returns
        -------
        ndarray, shape (count,)

        """
        out = np.empty(count)
        for c in range(-(-count // _CHUNK)):
            rng = np.random.default_rng([self.seed, self.run, 0, c])
            n = min(_CHUNK, count - c * _CHUNK)
            out[c * _CHUNK:c * _CHUNK + n] = self.delay.sample(rng, _CHUNK)[:n]
        check_delays(out, 'delay samples')
        return out

    def schedule(self, nsteps):
        """Packet applied at each grid step ``0 .. nsteps-1`` (-1: hold).

        Parameters
        ----------
        nsteps : int

        Returns
        -------
        ndarray of int64, shape (nsteps,)

        """
        if nsteps <= self._sched.size:
            return self._sched[:nsteps]
        npk = (nsteps - 1) // self.N + 1
        idx = np.arange(npk)
        tau = self.delays(npk)
        lost = self.loss.lost(self.seed, self.run, npk)
        send = idx * self.N
        lag = np.maximum(1, np.ceil(tau / self.dt - 1e-9)).astype(np.int64)
        arrive = send + lag
        ok = (~lost) & (lag <= self.K * self.N) & (arrive < nsteps)
        sched = np.full(nsteps, -1, dtype=np.int64)
        a, i = arrive[ok], idx[ok]
        if self.protocol == 'newest':
            best = np.full(nsteps, -1, dtype=np.int64)
            np.maximum.at(best, a, i)
            prev = np.concatenate([[-1], np.maximum.accumulate(best)[:-1]])
            sched = np.where(best > prev, best, -1)
        else:
            exact = send[ok] * self.dt + tau[ok]
            order = np.lexsort((i, exact, a))
            a_s, i_s = a[order], i[order]
            last = np.ones(a_s.size, dtype=bool)
            last[:-1] = a_s[1:] != a_s[:-1]
            sched[a_s[last]] = i_s[last]
        self._sched = sched
        return sched

    def applied(self, k):
        """Packet index applied at step `k` (-1 if the actuator holds).

        Parameters
        ----------
        k : int

        Returns
        -------
        int

        """
        if k >= self._sched.size:
            self.schedule(max(2 * self._sched.size, k + 1, 16384))
        return int(self._sched[k])

    def age(self, nsteps):
        """Age (s) of the input the actuator applies at each step (nan: none yet).

        Parameters
        ----------
        nsteps : int

        Returns
        -------
        ndarray, shape (nsteps,)

        """
        sched = self.schedule(nsteps)
        held = np.maximum.accumulate(np.where(sched >= 0, np.arange(nsteps), -1))
        pk = np.where(held >= 0, sched[np.maximum(held, 0)], -1)
        k = np.arange(nsteps)
        return np.where(pk >= 0, (k - pk * self.N) * self.dt, np.nan)

    def __repr__(self):
        return (f"NetworkChannel({self.delay!r}, {self.loss!r}, "
                f"protocol={self.protocol!r}, h={self.h:g}, dt={self.dt:g}, "
                f"seed={self.seed}, run={self.run})")


def create_network_iosystem(model, *, h=0.01, delay=None, loss=None,
                            protocol='newest', seed=0, run=0, dt=None,
                            max_age=None, inputs=None, outputs=None,
                            states=None, name='delay', params=None, **kwargs):
    r"""Create a random-delay, lossy packet channel from ``u[k]`` to ``z[k]``.

    The block replaces the mean-value filter of
    :func:`~ncsftc_control.create_delay_iosystem` in
    :func:`~ncsftc_control.create_ncs_iosystem` (``delay=``).  Packet
    :math:`i` is sent at :math:`t_i = i h` with value :math:`u(t_i)` and
    arrives at :math:`t_i + \tau_i`; the actuator output is

    .. math::

        z(t) = u(t_{i^*(t)}), \qquad
        i^*(t) = \begin{cases}
          \max\{i : \text{arrived and kept by } t\}
            & \text{protocol 'newest'} \\
          \text{the last packet to arrive by } t
            & \text{protocol 'last'}
        \end{cases}

    held between arrivals (zero-order hold), zero before the first arrival.

    Parameters
    ----------
    model : NCSModel
        Gives the number of channels ``m`` and the default rate.
    h : float, optional
        Controller sampling period (s), a multiple of `dt` (default 0.01).
    delay : DelayDistribution, optional
        Packet delay; default ``Exponential(model.lam)``.
    loss : float, NoLoss, BernoulliLoss or GilbertElliottLoss, optional
        Packet loss; a float is a Bernoulli loss probability.  Default none.
    protocol : {'newest', 'last'}, optional
        Actuator rule (default ``'newest'``).
    seed : int, optional
        The realisation is a function of ``(seed, run)`` alone.
    run : int or sequence of int, optional
        The run; a sequence builds the channels of R runs at once, a block
        whose states and outputs have a trailing runs axis (the batch
        convention, :mod:`~ncsftc_control._batching`).
    dt : float, optional
        Simulation step (default `h`); the block is sampled-time.
    max_age : float, optional
        Buffer horizon of the actuator (see :class:`NetworkChannel`).
    inputs, outputs : list of str, optional
        Defaults ``u[k]`` and ``z[k]``.
    states : list of str, optional
        Defaults ``z[k]`` then the send buffer ``buf[j]``.
    name : str, optional
        System name (default ``'delay'``, the slot it fills).
    params : dict, optional
        Default parameters (none are used).

    Returns
    -------
    control.NonlinearIOSystem
        With attribute ``channel`` (:class:`NetworkChannel`, or the list of
        the runs' channels).

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.network import create_network_iosystem
    >>> net = create_network_iosystem(nc.single_link_robot(), h=0.01, seed=3)
    >>> net.input_labels, net.output_labels
    (['u[0]'], ['z[0]'])

    """
    reject_kwargs(kwargs)
    check_model(model)
    h = as_scalar(h, 'h', positive=True)
    dt = h if dt is None else as_scalar(dt, 'dt', positive=True)
    multiple_of(h, dt, 'h', 'dt')
    delay = Exponential(model.lam) if delay is None else delay
    batch = not isinstance(run, numbers.Integral)
    runs = [run] if not batch else list(run)
    if batch and (not runs or not all(isinstance(r, numbers.Integral)
                                      and not isinstance(r, bool) for r in runs)):
        raise ValueError("run must be an int or a non-empty sequence of ints "
                         f"(one channel per run); received {run!r}")
    chans = [NetworkChannel(delay, loss, protocol, h, dt, seed, int(r), max_age)
             for r in runs]
    chan = chans[0]
    m, K, N, R = model.m, chan.K, chan.N, len(chans)
    cols = np.arange(R)
    sched = np.zeros((0, R), dtype=np.int64)

    def applied(k):
        # packet applied at step k in every run (-1: hold), shape (R,)
        nonlocal sched
        if k >= sched.shape[0]:
            steps = max(2 * sched.shape[0], k + 1, 16384)
            sched = np.stack([c.schedule(steps) for c in chans], axis=1)
        return sched[k]

    # x = [z; buf] with buf the last K packets sent, slot (i mod K) holding
    # packet i; one run (m + K m,) or R runs as columns (m + K m, R).
    def updfcn(t, x, u, params):
        k = int(round(t / dt))
        z = x[:m]
        buf = x[m:].reshape((K, m) + x.shape[1:])
        if k % N == 0:
            buf = buf.copy()
            buf[(k // N) % K] = u
        pk = applied(k + 1)
        if x.ndim == 1:
            if pk[0] >= 0:
                z = buf[pk[0] % K]
        elif np.any(pk >= 0):
            z = np.where(pk >= 0, buf[pk % K, :, cols].T, z)
        return np.concatenate([z, buf.reshape((K * m,) + x.shape[1:])])

    def outfcn(t, x, u, params):
        return np.array(x[:m], dtype=float)

    if states is None:
        states = ([f'z[{k}]' for k in range(m)]
                  + [f'buf[{j}]' for j in range(K * m)])
    sys = nlsys(updfcn, outfcn,
                inputs=inputs or [f'u[{k}]' for k in range(m)],
                outputs=outputs or [f'z[{k}]' for k in range(m)],
                states=states, name=name, dt=dt, params=dict(params or {}))
    sys._ncs_param_schema = {}    # reads no run-time parameters
    sys.channel = chans if batch else chan
    return mark_batched(sys, feedthrough=(), runs=R if batch else None)


#: Network names accepted by :func:`delay_distribution` and the command line.
NETWORKS = ('mean', 'exp', 'erlang2', 'erlang4', 'uniform', 'constant',
            'lognormal')


def delay_distribution(name, mean):
    """The delay distribution of a named network with the given mean delay.

    ``exp``: exponential; ``erlangK``: Erlang with K stages; ``uniform``: on
    ``[0, 2 mean]``; ``constant``; ``lognormal``: coefficient of variation 1.
    (``mean`` is the mean-value filter, which has no packets.)

    Parameters
    ----------
    name : str
        One of :data:`NETWORKS` other than ``'mean'``.
    mean : float
        Mean delay (s), > 0.

    Returns
    -------
    DelayDistribution

    """
    mean = as_scalar(mean, 'mean_delay', positive=True)
    if name == 'exp':
        return Exponential(mean=mean)
    if isinstance(name, str) and name.startswith('erlang') and name[6:].isdigit():
        return Erlang(int(name[6:]), mean=mean)
    if name == 'uniform':
        return Uniform(0.0, 2 * mean)
    if name == 'constant':
        return ConstantDelay(mean)
    if name == 'lognormal':
        return LogNormal(mean=mean, cv=1.0)
    raise ValueError(f"network must be one of {[n for n in NETWORKS if n != 'mean']}"
                     f" (a packet channel); received {name!r}")



class NetworkSpec:
    """Everything that defines a packet channel except its realisation.

    A spec builds the same channel for both engines: the interconnect block
    (:meth:`iosystem`) and the batched engine (:meth:`channel`).

    Parameters
    ----------
    delay : DelayDistribution, optional
        Default ``Exponential(model.lam)``.
    loss : float, NoLoss, BernoulliLoss or GilbertElliottLoss, optional
    protocol : {'newest', 'last'}, optional
    h : float, optional
        Controller sampling period (s), default 0.01.
    max_age : float, optional
        Buffer horizon (see :class:`NetworkChannel`).
    """

    def __init__(self, delay=None, loss=None, protocol='newest', h=0.01,
                 max_age=None):
        if delay is not None and not isinstance(delay, DelayDistribution):
            raise TypeError("delay must be a DelayDistribution; received "
                            f"{type(delay).__name__}")
        if protocol not in PROTOCOLS:
            raise ValueError(f"protocol must be one of {list(PROTOCOLS)}; "
                             f"received {protocol!r}")
        self.delay = delay
        self.loss = _as_loss(loss)
        self.protocol = protocol
        self.h = as_scalar(h, 'h', positive=True)
        self.max_age = as_scalar(max_age, 'max_age', positive=True,
                                 allow_none=True)

    def _delay(self, model):
        return Exponential(model.lam) if self.delay is None else self.delay

    def channel(self, model, seed, run, dt):
        """The channel realisation of run (seed, run).

        Parameters
        ----------
        model : NCSModel
        seed, run : int
        dt : float

        Returns
        -------
        NetworkChannel
        """
        return NetworkChannel(self._delay(model), self.loss, self.protocol,
                              self.h, dt, seed, run, self.max_age)

    def iosystem(self, model, seed, run, dt, **kwargs):
        """The channel block of run (seed, run), see :func:`create_network_iosystem`.

        Parameters
        ----------
        model : NCSModel
        seed, run : int
        dt : float
        **kwargs
            Passed to :func:`create_network_iosystem`.

        Returns
        -------
        control.NonlinearIOSystem
        """
        return create_network_iosystem(
            model, h=self.h, delay=self._delay(model), loss=self.loss,
            protocol=self.protocol, seed=seed, run=run, dt=dt,
            max_age=self.max_age, **kwargs)

    def __repr__(self):
        return (f"NetworkSpec(delay={self.delay!r}, loss={self.loss!r}, "
                f"protocol={self.protocol!r}, h={self.h:g})")


__all__.append('NetworkSpec')


def network_spec(name, mean_delay=None, *, protocol='newest', loss=None,
                 h=0.01):
    """A named network: ``'mean'`` (a :class:`FilterSpec`) or a :class:`NetworkSpec`.

    Parameters
    ----------
    name : str
        One of :data:`NETWORKS`.
    mean_delay : float, optional
        Mean packet delay (s); default 1 (the paper's lambda = 1).
    protocol : {'newest', 'last'}, optional
    loss : optional
        Packet loss, as for :class:`NetworkSpec`.
    h : float, optional
        Controller sampling period (s).

    Returns
    -------
    FilterSpec or NetworkSpec
        For ``'mean'`` the filter's rate is ``1 / mean_delay``.
    """
    if name not in NETWORKS and not (isinstance(name, str)
                                     and name.startswith('erlang')):
        raise ValueError(f"network must be one of {list(NETWORKS)}; received "
                         f"{name!r}")
    mean_delay = 1.0 if mean_delay is None else as_scalar(
        mean_delay, 'mean_delay', positive=True)
    if name == 'mean':
        return FilterSpec(1.0 / mean_delay)
    return NetworkSpec(delay_distribution(name, mean_delay), loss=loss,
                       protocol=protocol, h=h)


__all__.append('network_spec')


class FilterSpec:
    r"""The mean-value filter :math:`\lambda/(s+\lambda)` as a network spec.

    Lets the engines run the paper's filter with a rate other than the
    model's (the design's) :math:`\lambda`.

    Parameters
    ----------
    lam : float, optional
        Filter rate (1/s); default ``model.lam``.
    """

    def __init__(self, lam=None):
        self.lam = as_scalar(lam, 'lam', positive=True, allow_none=True)

    def rate(self, model):
        """The filter rate for `model`.

        Parameters
        ----------
        model : NCSModel

        Returns
        -------
        float
        """
        return model.lam if self.lam is None else self.lam

    def iosystem(self, model, seed, run, dt, **kwargs):
        """The filter block (seed and run are unused).

        Parameters
        ----------
        model : NCSModel
        seed, run : int
        dt : float
        **kwargs
            Passed to :func:`~ncsftc_control.create_delay_iosystem`.

        Returns
        -------
        control.NonlinearIOSystem
        """
        from .delay import create_delay_iosystem
        return create_delay_iosystem(model, lam=self.rate(model), dt=dt,
                                     **kwargs)

    def __repr__(self):
        return f"FilterSpec(lam={self.lam})"


__all__.append('FilterSpec')
