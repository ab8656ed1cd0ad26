# distributions.py - packet delay distributions of a network
r"""Delay distributions for the packets of a network.

Each distribution draws samples, and gives its moments, Laplace transform
(the mean-value filter :math:`E[e^{-s\tau}]`), quantiles and distribution
function: :class:`Exponential` (the paper's), :class:`Gamma` and
:class:`Erlang`, :class:`Uniform`, :class:`ConstantDelay`,
:class:`LogNormal` and :class:`Empirical`.  The packet channel
(:mod:`~ncsftc_control.network.channel`) draws its delays from them; the mean-value
models (:mod:`~ncsftc_control.network.delaymodels`) and the age chain
(:mod:`~ncsftc_control.analysis.agechain`) use their transforms and distribution
functions.
"""

import math

import numpy as np
from scipy import special, stats

from .._docs import inherit_docstrings
from .._validation import as_reals, as_scalar

__all__ = ['DelayDistribution', 'Exponential', 'Gamma', 'Erlang', 'Uniform',
           'ConstantDelay', 'LogNormal', 'Empirical', 'check_delays']


class DelayDistribution:
    """Base class of packet-delay distributions (delays in seconds, >= 0)."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        inherit_docstrings(cls, DelayDistribution,
                           ('sample', 'moment', 'laplace', 'quantile', 'cdf'))

    def sample(self, rng, size):
        """Draw `size` delays with the numpy Generator `rng`.

        Parameters
        ----------
        rng : numpy.random.Generator
            Source of the random numbers.
        size : int
            Number of delays.

        Returns
        -------
        ndarray, shape (size,)
            Independent delays (s).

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
            Order, >= 0.

        Returns
        -------
        float
            :math:`E[T^k]` (s^k).

        """
        raise NotImplementedError

    def laplace(self, s):
        r"""Laplace transform :math:`F_T(s) = E[e^{-sT}]`.

        Parameters
        ----------
        s : complex or ndarray
            Laplace variable(s), Re s >= 0.

        Returns
        -------
        complex or ndarray
            :math:`E[e^{-sT}]`, the mean-value filter's transfer function
            at `s`; the same shape as `s`.

        """
        raise NotImplementedError

    def quantile(self, q):
        r"""Quantile function (inverse CDF) at `q` in [0, 1).

        Parameters
        ----------
        q : float
            Probability in [0, 1).

        Returns
        -------
        float
            The delay :math:`t` with :math:`P(T \le t) = q` (s).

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
        r"""Evaluate the right-continuous step: 1 for ``t >= value``, else 0.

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
        Delays (s).
    name : str
        Argument name for the error message.

    Returns
    -------
    ndarray
        The delays, flattened, as floats.

    """
    arr = as_reals(samples, name).ravel()
    if arr.size == 0:
        raise ValueError(f"{name} must hold at least one delay; received none")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite delays; received "
                         f"{arr[~np.isfinite(arr)][:3]} among them")
    if np.any(arr < 0):
        raise ValueError(f"{name} must be non-negative delays (s); received "
                         f"{arr[arr < 0][:3]} among them")
    return arr
