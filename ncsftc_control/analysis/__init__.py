# analysis - the loop over the packet channel
"""The loop over the packet channel: the age chain, the jump linear system,
its exact mean-square analysis and designs certified for the channel.
"""

from . import (  # noqa: F401
    agechain,
    jumpsystem,
    msanalysis,
    netanalysis,
    netdesign,
)
from .agechain import (
    AgeChain,
    ChainTooLargeError,
    age_chain,
)
from .jumpsystem import (
    VARIANTS,
    JumpLinearSystem,
    linear_copy,
    loop_jump_system,
)
from .msanalysis import (
    MomentOperator,
    lyapunov_certificate,
    spectral_radius,
    stationary_moments,
    top_lyapunov_exponent,
)
from .netanalysis import (
    NetworkAnalysis,
    analyze_network,
    stationary_inputs,
)
from .netdesign import (
    DEFAULT_KNOBS,
    RHO_MAX,
    NetworkDesign,
    design_for_network,
    design_from_dict,
    design_to_dict,
    effective_rate_model,
)

__all__ = [
    'AgeChain',
    'ChainTooLargeError',
    'DEFAULT_KNOBS',
    'JumpLinearSystem',
    'MomentOperator',
    'NetworkAnalysis',
    'NetworkDesign',
    'RHO_MAX',
    'VARIANTS',
    'age_chain',
    'analyze_network',
    'design_for_network',
    'design_from_dict',
    'design_to_dict',
    'effective_rate_model',
    'linear_copy',
    'loop_jump_system',
    'lyapunov_certificate',
    'spectral_radius',
    'stationary_inputs',
    'stationary_moments',
    'top_lyapunov_exponent',
]
