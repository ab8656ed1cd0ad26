# design - gains
"""Gains of the loop, in the order a design goes:

* :mod:`~ncsftc_control.design.gains`: the gain set :class:`LoopGains` every
  design returns and every loop is built from, the default learning period
  and the paper's exosystem;
* :mod:`~ncsftc_control.design.placement`: gains without LMIs
  (:func:`design_pole_placement`, its steps and :func:`loop_margins`);
* :mod:`~ncsftc_control.design.checks`: checks of any gains (the learning
  law's DC gain :func:`fault_dc_gain`, eigenvalues, sampled loops, extreme
  gains);
* :mod:`~ncsftc_control.design.lmi_solve`, :mod:`~ncsftc_control.design.lmi_observer`,
  :mod:`~ncsftc_control.design.lmi_controller` and
  :mod:`~ncsftc_control.design.lmi_loop`: the certified LMI designs, with
  :func:`design_lmi` and the package's default gains :func:`default_gains`
  (all under one name in :mod:`~ncsftc_control.design.lmi`);
* :mod:`~ncsftc_control.design.baseline`: the gains of the baseline the paper
  compares against.
"""

from . import (  # noqa: F401
    baseline,
    checks,
    gains,
    lmi,
    lmi_controller,
    lmi_loop,
    lmi_observer,
    lmi_solve,
    placement,
)
from .baseline import (
    AdaptiveObserverGains,
    PIGains,
    design_adaptive_observer,
    design_pi_tracking,
)
from .checks import (
    controller_eigenvalues,
    extreme_gain_report,
    fault_dc_gain,
    gains_diagnostics,
    learning_loop_decay_rate,
    observer_error_eigenvalues,
    sampled_loop_radii,
)
from .gains import (
    LEARNING_PERIOD,
    LoopGains,
    sine_exosystem,
)
from .lmi_controller import (
    design_ftc_controller,
)
from .lmi_loop import (
    LMIDesignInfo,
    default_gains,
    design_lmi,
)
from .lmi_observer import (
    design_joint_observer,
    design_lipschitz_observer,
)
from .lmi_solve import (
    LMIInfo,
    certify_decay_rate,
)
from .placement import (
    default_poles,
    design_pole_placement,
    fault_matching_gain,
    loop_margins,
    place_joint_observer,
    place_state_feedback,
    regulator_feedforward,
)

__all__ = [
    # the gain set
    'LoopGains', 'LEARNING_PERIOD', 'sine_exosystem',
    # pole placement
    'design_pole_placement', 'default_poles', 'place_joint_observer',
    'place_state_feedback', 'fault_matching_gain', 'regulator_feedforward',
    # checks of any gains
    'fault_dc_gain', 'gains_diagnostics', 'learning_loop_decay_rate',
    'observer_error_eigenvalues', 'controller_eigenvalues', 'sampled_loop_radii',
    'extreme_gain_report', 'loop_margins',
    # the certified LMI designs
    'design_lmi', 'default_gains', 'LMIDesignInfo', 'LMIInfo',
    'design_joint_observer', 'design_lipschitz_observer', 'design_ftc_controller',
    'certify_decay_rate',
    # the baseline's gains
    'design_adaptive_observer', 'design_pi_tracking', 'AdaptiveObserverGains', 'PIGains',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('design', __all__)
