# spec.py - network specs: which network a loop runs over, by name
r"""Network specs: the network a loop runs over, for every engine.

A :class:`NetworkSpec` holds everything that defines a packet channel
(:mod:`~ncsftc_control.network.channel`: delay distribution, loss, protocol,
sampling period) except its realisation, and builds the same channel for
one run or a batch; :class:`FilterSpec` is the paper's mean-value filter
(:mod:`~ncsftc_control.blocks.delay`).  :func:`network_spec` builds either from a
name of :data:`NETWORKS` and a mean delay, as the command line does.

For convenience this module also re-exports the delay distributions
(:mod:`~ncsftc_control.network.distributions`), the loss models
(:mod:`~ncsftc_control.network.loss`) and the channel.
"""

from .._validation import as_scalar
from ..blocks.delay import create_delay_iosystem
from .channel import PROTOCOLS, NetworkChannel, _check_channel, create_network_iosystem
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
from .loss import BernoulliLoss, GilbertElliottLoss, NoLoss

__all__ = ['NetworkSpec', 'FilterSpec', 'network_spec', 'delay_distribution',
           'NETWORKS',
           # re-exported
           'DelayDistribution', 'Exponential', 'Gamma', 'Erlang', 'Uniform',
           'ConstantDelay', 'LogNormal', 'Empirical', 'check_delays',
           'BernoulliLoss', 'GilbertElliottLoss', 'NoLoss', 'NetworkChannel',
           'create_network_iosystem', 'PROTOCOLS']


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
        The distribution of that family with the given mean.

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
        Packet loss; a float is a Bernoulli loss probability.
    protocol : {'newest', 'last'}, optional
    h : float, optional
        Controller sampling period (s), default 0.01.
    max_age : float, optional
        Buffer horizon (see :class:`NetworkChannel`).
    """

    def __init__(self, delay=None, loss=None, protocol='newest', h=0.01,
                 max_age=None):
        self.delay, self.loss, self.protocol, self.h, self.max_age = _check_channel(
            delay, loss, protocol, h, max_age, delay_optional=True)

    def _delay(self, model):
        return Exponential(model.lam) if self.delay is None else self.delay

    def channel(self, model, seed, run, dt):
        """The channel realisation of run (seed, run).

        Parameters
        ----------
        model : NCSModel
            The plant.
        seed, run : int
            Base seed and run index of the realisation.
        dt : float
            Simulation step (s).

        Returns
        -------
        NetworkChannel
            The run's channel.
        """
        return NetworkChannel(self._delay(model), self.loss, self.protocol,
                              self.h, dt, seed, run, self.max_age)

    def iosystem(self, model, seed, run, dt, **kwargs):
        """The channel block of run (seed, run), see :func:`create_network_iosystem`.

        Parameters
        ----------
        model : NCSModel
            The plant.
        seed, run : int
            Base seed and run index of the realisation (a sequence of run
            indices: a batch of runs).
        dt : float
            Simulation step (s).
        **kwargs
            Passed to :func:`create_network_iosystem`.

        Returns
        -------
        control.NonlinearIOSystem
            The block, ready for :func:`control.interconnect`.
        """
        return create_network_iosystem(
            model, h=self.h, delay=self._delay(model), loss=self.loss,
            protocol=self.protocol, seed=seed, run=run, dt=dt,
            max_age=self.max_age, **kwargs)

    def __repr__(self):
        return (f"NetworkSpec(delay={self.delay!r}, loss={self.loss!r}, "
                f"protocol={self.protocol!r}, h={self.h:g})")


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
            The plant.

        Returns
        -------
        float
            The filter rate (1/s).
        """
        return model.lam if self.lam is None else self.lam

    def iosystem(self, model, seed, run, dt, **kwargs):
        """The filter block (seed and run are unused).

        Parameters
        ----------
        model : NCSModel
            The plant.
        seed, run : int
            Base seed and run index of the realisation (a sequence of run
            indices: a batch of runs).
        dt : float
            Simulation step (s).
        **kwargs
            Passed to :func:`~ncsftc_control.create_delay_iosystem`.

        Returns
        -------
        control.NonlinearIOSystem
            The block, ready for :func:`control.interconnect`.
        """
        return create_delay_iosystem(model, lam=self.rate(model), dt=dt,
                                     **kwargs)

    def __repr__(self):
        return f"FilterSpec(lam={self.lam})"
