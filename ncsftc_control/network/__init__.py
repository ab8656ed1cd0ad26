# network - the real network
"""The real network: delay distributions, packet loss, the packet channel
block, network specs and general delay models.
"""

from . import (  # noqa: F401
    channel,
    delaymodels,
    distributions,
    loss,
    spec,
)
from .channel import (
    PROTOCOLS,
    NetworkChannel,
    create_network_iosystem,
)
from .delaymodels import (
    FAMILIES,
    augmented_matrices,
    create_delay_model_iosystem,
    effective_delay_samples,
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
    check_delays,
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
    'BernoulliLoss',
    'ConstantDelay',
    'DelayDistribution',
    'Empirical',
    'Erlang',
    'Exponential',
    'FAMILIES',
    'FilterSpec',
    'Gamma',
    'GilbertElliottLoss',
    'LogNormal',
    'NETWORKS',
    'NetworkChannel',
    'NetworkSpec',
    'NoLoss',
    'PROTOCOLS',
    'Uniform',
    'augmented_matrices',
    'check_delays',
    'create_delay_model_iosystem',
    'create_network_iosystem',
    'delay_distribution',
    'effective_delay_samples',
    'fit_delay',
    'fit_effective_delay',
    'network_spec',
    'rational_approximation',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('network', __all__)
