# analysis - the loop over the packet channel
"""The loop over the packet channel, exactly, in the order of the analysis:

* :mod:`~ncsftc_control.analysis.agechain`: the age of the applied packet as
  a finite Markov chain (:func:`age_chain`, :class:`AgeChain`);
* :mod:`~ncsftc_control.analysis.jumpsystem`: the sampled loop over the
  channel as a Markov jump linear system (:func:`loop_jump_system`, on one
  of the :data:`LINEARIZATIONS`);
* :mod:`~ncsftc_control.analysis.msanalysis`: its mean-square analysis
  (:class:`MomentOperator`, :func:`spectral_radius`,
  :func:`stationary_moments`, :func:`lyapunov_certificate`,
  :func:`top_lyapunov_exponent`);
* :mod:`~ncsftc_control.analysis.netanalysis`: all of it for a loop and a
  network (:func:`analyze_network`, :class:`NetworkAnalysis`);
* :mod:`~ncsftc_control.analysis.netdesign`: gains certified for the channel
  (:func:`design_for_network`, :class:`NetworkDesign`,
  :class:`NetworkDesignError`) and their file
  (:func:`design_to_dict`, :func:`design_from_dict`).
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
    LINEARIZATIONS,
    JumpLinearSystem,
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
)
from .netdesign import (
    NetworkDesign,
    NetworkDesignError,
    design_for_network,
    design_from_dict,
    design_to_dict,
)

__all__ = [
    # the age chain
    'age_chain', 'AgeChain', 'ChainTooLargeError',
    # the jump linear system
    'loop_jump_system', 'JumpLinearSystem', 'LINEARIZATIONS',
    # its mean-square analysis
    'MomentOperator', 'spectral_radius', 'stationary_moments', 'lyapunov_certificate',
    'top_lyapunov_exponent',
    # a loop on a network
    'analyze_network', 'NetworkAnalysis',
    # gains certified for the channel
    'design_for_network', 'NetworkDesign', 'NetworkDesignError', 'design_to_dict',
    'design_from_dict',
]
