# delaymodels.py - rational mean-value models of general delay distributions
r"""Mean-value network models for general delay distributions (Section 2 generalized).

For a delay :math:`T` with density :math:`p_T`, the expected delayed input
is :math:`E[u(t - T)] = (p_T * u)(t)`, whose transfer function is the
Laplace transform of the density,

.. math::

    F_T(s) = E[e^{-sT}] = \int_0^\infty p_T(\tau) e^{-s\tau} d\tau .

The paper's filter :math:`\lambda/(s+\lambda)` is the exponential case.
:func:`rational_approximation` gives a rational :math:`F_T`: exact for a
gamma delay of integer shape :math:`k` (:math:`(\beta/(s+\beta))^k`), a
Pade approximant of :math:`e^{-sT}` for a constant delay, and otherwise the
moment-matching Pade approximant: with raw moments :math:`m_j = E[T^j]`,

.. math::

    F_T(s) = \sum_{j \ge 0} \frac{(-1)^j m_j}{j!} s^j
    \approx \frac{b_0 + \dots + b_{M-1} s^{M-1}}{1 + a_1 s + \dots + a_M s^M},

matching :math:`m_0, \dots, m_{2M-1}`.  :func:`create_delay_model_iosystem`
turns it into a block with the delay block's signal names, and
:func:`augmented_matrices` appends its states to the plant as eq. (9) does
for the exponential.  :func:`fit_delay` fits a distribution to observed
delays; :func:`effective_delay_samples` and :func:`fit_effective_delay`
measure the age of the input a channel actually applies, which differs
from the packet delay under the ``'newest'`` rule.
"""

import math

import numpy as np
from control import StateSpace, pade, sample_system, ss, tf
from scipy import interpolate, stats

from .._validation import as_scalar, check_dt, reject_kwargs
from ..model import check_model
from .channel import NetworkChannel
from .distributions import (
    ConstantDelay,
    DelayDistribution,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    LogNormal,
    Uniform,
    check_delays,
)
from .spec import NetworkSpec

__all__ = ['rational_approximation', 'create_delay_model_iosystem',
           'augmented_matrices', 'fit_delay', 'effective_delay_samples',
           'fit_effective_delay', 'FAMILIES']

#: Families accepted by :func:`fit_delay`.
FAMILIES = ('exponential', 'erlang', 'gamma', 'lognormal', 'uniform',
            'constant', 'empirical')


def _integer_gamma(dist):
    return isinstance(dist, Gamma) and float(dist.shape).is_integer()


def rational_approximation(dist, order=None, method='auto'):
    r"""Rational transfer function approximating :math:`F_T(s)`.

    Parameters
    ----------
    dist : DelayDistribution
        The delay.
    order : int, optional
        Denominator order :math:`M` (default 3; ignored when exact).
    method : {'auto', 'exact', 'pade', 'moments'}, optional
        ``'exact'``: gamma with integer shape only.  ``'pade'``: constant
        delay only (:func:`control.pade`).  ``'moments'``: moment-matching
        Pade approximant (the highest order up to `order` whose poles are
        stable).  ``'auto'`` picks exact, then pade, then moments.

    Returns
    -------
    control.TransferFunction
        SISO, unit DC gain.

    Examples
    --------
    >>> from ncsftc_control.network import Erlang
    >>> from ncsftc_control.network.delaymodels import rational_approximation
    >>> F = rational_approximation(Erlang(2, rate=4.0))
    >>> [float(c) for c in F.den[0][0]]
    [1.0, 8.0, 16.0]
    """
    if not isinstance(dist, DelayDistribution):
        raise TypeError("dist must be a DelayDistribution; received "
                        f"{type(dist).__name__}")
    if method not in ('auto', 'exact', 'pade', 'moments'):
        raise ValueError("method must be 'auto', 'exact', 'pade' or "
                         f"'moments'; received {method!r}")
    order = 3 if order is None else as_scalar(order, 'order', integer=True,
                                              positive=True)
    if method in ('auto', 'exact') and _integer_gamma(dist):
        k, beta = int(dist.shape), dist.rate
        num = [beta ** k]
        den = np.poly(np.full(k, -beta)).tolist()
        return tf(num, den)
    if method == 'exact':
        raise ValueError("method='exact' needs a gamma/Erlang delay with "
                         f"integer shape; received {dist!r}")
    if isinstance(dist, ConstantDelay) and method in ('auto', 'pade'):
        if dist.value == 0:
            return tf([1.0], [1.0])
        num, den = pade(dist.value, order)
        return tf(num, den)
    if method == 'pade':
        raise ValueError("method='pade' needs a ConstantDelay; received "
                         f"{dist!r}")
    return _moment_pade(dist, order)


def _moment_pade(dist, order):
    for M in range(order, 0, -1):
        coef = [(-1) ** j * dist.moment(j) / math.factorial(j)
                for j in range(2 * M)]
        try:
            p, q = interpolate.pade(coef, M, M - 1)
        except (np.linalg.LinAlgError, ValueError):
            continue
        num, den = np.asarray(p.coeffs), np.asarray(q.coeffs)
        if not (np.all(np.isfinite(num)) and np.all(np.isfinite(den))):
            continue
        if abs(den[0]) < 1e-14 * np.max(np.abs(den)):
            continue
        poles = np.roots(den)
        if np.all(poles.real < 0):
            scale = den[-1]
            return tf(num / scale, den / scale)
    raise ValueError(f"dist: no stable moment-matching approximation of "
                     f"{dist!r} up to order {order}")


def create_delay_model_iosystem(model, dist=None, *, order=None,
                                method='auto', dt=0, inputs=None,
                                outputs=None, states=None, name='delay',
                                **kwargs):
    r"""A mean-value network block :math:`z = F_T(s) u` for a general delay.

    One copy of :func:`rational_approximation` per input channel, with the
    default signal names of :func:`~ncsftc_control.create_delay_iosystem`,
    so it plugs into :func:`~ncsftc_control.create_ncs_iosystem`
    (``delay=``).

    Parameters
    ----------
    model : NCSModel
        Gives the number of channels ``m``.
    dist : DelayDistribution, optional
        Default ``Exponential(model.lam)`` (the paper's filter).
    order, method : optional
        See :func:`rational_approximation`.
    dt : float, optional
        0 (continuous) or the sample time of an exact zero-order-hold
        discretisation.
    inputs, outputs, states : list of str, optional
        Defaults ``u[k]``, ``z[k]``, ``xi[i]``.
    name : str, optional
        Default ``'delay'``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.StateSpace
        The block.
    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt, block='delay model')
    dist = Exponential(model.lam) if dist is None else dist
    Af, Bf, Cf, Df = _filter_matrices(dist, order, method, model.m)
    m = model.m
    sys = ss(Af, Bf, Cf, Df)
    if dt:
        sys = sample_system(sys, dt, 'zoh')
    nx = sys.nstates
    return StateSpace(sys.A, sys.B, sys.C, sys.D, sys.dt,
                      inputs=inputs or [f'u[{k}]' for k in range(m)],
                      outputs=outputs or [f'z[{k}]' for k in range(m)],
                      states=states or [f'xi[{i}]' for i in range(nx)],
                      name=name)


def _filter_matrices(dist, order, method, m):
    F = ss(rational_approximation(dist, order, method))
    A1, B1, C1, D1 = (np.atleast_2d(F.A), np.atleast_2d(F.B),
                      np.atleast_2d(F.C), np.atleast_2d(F.D))
    eye = np.eye(m)
    return (np.kron(eye, A1), np.kron(eye, B1), np.kron(eye, C1),
            np.kron(eye, D1))


def augmented_matrices(model, dist=None, *, order=None, method='auto'):
    r"""The augmented model of eq. (9) with a general delay filter.

    With the filter :math:`\dot\xi = A_f \xi + B_f u`,
    :math:`z = C_f \xi + D_f u`:

    .. math::

        \bar A = \begin{bmatrix} A & B C_f \\ 0 & A_f \end{bmatrix}, \quad
        \bar B = \begin{bmatrix} B D_f \\ B_f \end{bmatrix}, \quad
        \bar E = \begin{bmatrix} E \\ 0 \end{bmatrix}, \quad
        \bar C = \begin{bmatrix} C & 0 \end{bmatrix}.

    For ``Exponential(lam)`` this is :class:`~ncsftc_control.AugmentedModel`
    up to the sign convention of the filter state's realisation.

    Parameters
    ----------
    model : NCSModel
        The plant.
    dist : DelayDistribution, optional
        Default ``Exponential(model.lam)``.
    order, method : optional
        See :func:`rational_approximation`.

    Returns
    -------
    dict
        ``A``, ``B``, ``E``, ``C`` and the filter's ``Af``, ``Bf``, ``Cf``,
        ``Df``.
    """
    check_model(model)
    dist = Exponential(model.lam) if dist is None else dist
    Af, Bf, Cf, Df = _filter_matrices(dist, order, method, model.m)
    n, nf = model.n, Af.shape[0]
    A = np.block([[model.A, model.B @ Cf], [np.zeros((nf, n)), Af]])
    B = np.vstack([model.B @ Df, Bf])
    E = np.vstack([model.E, np.zeros((nf, model.l))])
    C = np.hstack([model.C, np.zeros((model.p, nf))])
    return {'A': A, 'B': B, 'E': E, 'C': C, 'Af': Af, 'Bf': Bf, 'Cf': Cf,
            'Df': Df}


def fit_delay(samples, family='exponential'):
    """Fit a delay distribution to observed delays.

    Maximum likelihood for ``exponential`` (rate = 1/mean), ``gamma``
    (:func:`scipy.stats.gamma.fit` with location 0) and ``lognormal``;
    moments for ``erlang`` (shape = round(mean^2/var), at least 1);
    ``uniform`` spans the observed range; ``constant`` is the mean;
    ``empirical`` keeps the samples.

    Parameters
    ----------
    samples : array_like
        Observed delays (s), finite and >= 0 (nan entries are an error).
    family : str, optional
        One of :data:`FAMILIES`.

    Returns
    -------
    DelayDistribution
        The fitted distribution.
    """
    x = check_delays(samples, 'samples')
    if family not in FAMILIES:
        raise ValueError(f"family must be one of {list(FAMILIES)}; received "
                         f"{family!r}")
    mean = float(np.mean(x))
    if family == 'constant':
        return ConstantDelay(mean)
    if family == 'empirical':
        return Empirical(x)
    if mean <= 0:
        raise ValueError(f"samples must have a positive mean to fit a "
                         f"{family} delay; received mean {mean}")
    if family == 'exponential':
        return Exponential(mean=mean)
    if family == 'erlang':
        var = float(np.var(x))
        k = max(1, int(round(mean ** 2 / var))) if var > 0 else 1
        return Erlang(k, mean=mean)
    if family == 'gamma':
        if np.any(x <= 0):
            raise ValueError("samples must be > 0 to fit a gamma delay; "
                             f"received {int(np.sum(x <= 0))} zero delays")
        shape, _, scale = stats.gamma.fit(x, floc=0)
        return Gamma(shape, 1.0 / scale)
    if family == 'lognormal':
        if np.any(x <= 0):
            raise ValueError("samples must be > 0 to fit a lognormal delay; "
                             f"received {int(np.sum(x <= 0))} zero delays")
        logs = np.log(x)
        return LogNormal(float(np.mean(logs)), float(np.std(logs)))
    lo, hi = float(np.min(x)), float(np.max(x))
    if not hi > lo:
        raise ValueError("samples must span an interval to fit a uniform "
                         f"delay; received all equal to {lo}")
    return Uniform(lo, hi)


def effective_delay_samples(network, *, model=None, duration=100.0, dt=0.01,
                            seed=0, runs=1, skip=None):
    """Sample the age of the input the actuator applies, every `dt`.

    The age at :math:`t` is :math:`t - t_{i^*(t)}`, the time since the
    applied packet was sent.  Under ``'newest'`` a fresh packet overtakes
    older ones, so the age is much smaller than the packet delay; under
    ``'last'`` it is about the delay.

    Parameters
    ----------
    network : NetworkSpec or NetworkChannel
        A spec (realisations ``(seed, run)`` for ``run < runs``) or one
        channel.
    model : NCSModel, optional
        Needed only for a spec without an explicit delay.
    duration, dt : float, optional
        Length of each realisation and grid step.
    seed, runs : int, optional
        Base seed of the channel realisations, and the number of runs
        (realisations ``(seed, 0) .. (seed, runs - 1)``).
    skip : float, optional
        Initial time left out (default: until the first packet arrives).

    Returns
    -------
    ndarray
        All ages (s), concatenated over the realisations.
    """
    nsteps = int(round(as_scalar(duration, 'duration', positive=True)
                       / as_scalar(dt, 'dt', positive=True))) + 1
    if isinstance(network, NetworkChannel):
        chans = [network]
    elif isinstance(network, NetworkSpec):
        if network.delay is None and model is None:
            raise ValueError("model must be given for a NetworkSpec without "
                             "an explicit delay (its rate is model.lam)")
        runs = as_scalar(runs, 'runs', integer=True, positive=True)
        chans = [network.channel(model, seed, r, dt) for r in range(runs)]
    else:
        raise TypeError("network must be a NetworkSpec or NetworkChannel; "
                        f"received {type(network).__name__}")
    skip = as_scalar(skip, 'skip', nonnegative=True, allow_none=True)
    if skip is not None and skip > duration:
        raise ValueError(f"skip must be <= duration={duration!r} (s); received {skip!r}")
    first = 0 if skip is None else int(round(skip / chans[0].dt))
    ages = [c.age(nsteps)[first:] for c in chans]
    ages = np.concatenate(ages)
    return ages[np.isfinite(ages)]


def fit_effective_delay(network, family='exponential', **kwargs):
    """Fit a delay distribution to the effective age of the applied input.

    The result is the delay a mean-value model should use for this channel
    (:func:`fit_delay` of :func:`effective_delay_samples`).

    Parameters
    ----------
    network : NetworkSpec or NetworkChannel
        The channel whose applied input's age is measured.
    family : str, optional
        One of :data:`FAMILIES`.
    **kwargs
        Passed to :func:`effective_delay_samples`.

    Returns
    -------
    DelayDistribution
        The distribution fitted to the ages.
    """
    return fit_delay(effective_delay_samples(network, **kwargs), family)
