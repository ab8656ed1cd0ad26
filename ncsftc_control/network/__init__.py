# network - the real network
"""The real network between controller and actuator, in the order it is built:

* :mod:`~ncsftc_control.network.distributions`: packet delay distributions
  (:class:`Exponential`, :class:`Erlang`, :class:`Gamma`, :class:`Uniform`,
  :class:`ConstantDelay`, :class:`LogNormal`, :class:`Empirical`);
* :mod:`~ncsftc_control.network.loss`: packet loss (:class:`NoLoss`,
  :class:`BernoulliLoss`, :class:`GilbertElliottLoss`);
* :mod:`~ncsftc_control.network.channel`: the packet channel, one
  realisation (:class:`NetworkChannel`) and its block
  (:func:`create_network_iosystem`);
* :mod:`~ncsftc_control.network.spec`: which network a loop runs over
  (:class:`NetworkSpec`, the mean-value :class:`FilterSpec`, and
  :func:`network_spec` by name);
* :mod:`~ncsftc_control.network.delaymodels`: rational mean-value models of
  a delay distribution (:func:`create_delay_model_iosystem`).
"""

from . import (  # noqa: F401
    channel,
    delaymodels,
    distributions,
    loss,
    spec,
)
from .channel import (
    NetworkChannel,
    create_network_iosystem,
)
from .delaymodels import (
    create_delay_model_iosystem,
    fit_delay,
    fit_effective_delay,
    rational_approximation,
)
from .distributions import (
    ConstantDelay,
    DelayDistribution,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    LogNormal,
    Uniform,
)
from .loss import (
    BernoulliLoss,
    GilbertElliottLoss,
    NoLoss,
)
from .spec import (
    NETWORKS,
    FilterSpec,
    NetworkSpec,
    delay_distribution,
    network_spec,
)

__all__ = [
    # delay distributions
    'DelayDistribution', 'Exponential', 'Erlang', 'Gamma', 'Uniform', 'ConstantDelay',
    'LogNormal', 'Empirical',
    # packet loss
    'NoLoss', 'BernoulliLoss', 'GilbertElliottLoss',
    # the packet channel
    'NetworkChannel', 'create_network_iosystem',
    # network specs
    'NetworkSpec', 'FilterSpec', 'network_spec', 'delay_distribution', 'NETWORKS',
    # mean-value delay models
    'create_delay_model_iosystem', 'fit_delay', 'fit_effective_delay',
    'rational_approximation',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('network', __all__)
