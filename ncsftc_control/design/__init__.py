# design - gains
"""Gains: the gain set, pole placement, checks of any gains, the certified LMI
designs and the baseline's gains.
"""

from . import (  # noqa: F401
    baseline,
    checks,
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
    adaptive_joint_matrix,
    certify_adaptive_observer,
    design_adaptive_observer,
    design_pi_tracking,
)
from .checks import (
    GAIN_NORM_BOUND,
    controller_eigenvalues,
    extreme_gain_report,
    fault_estimate_dc_gain,
    gains_diagnostics,
    learning_loop_decay_rate,
    observer_error_eigenvalues,
    pbh_detectable,
    sampled_loop_radii,
    warn_extreme_gains,
)
from .lmi import (
    pbh_observable,
)
from .lmi_controller import (
    CONTROLLER_ALPHA,
    CONTROLLER_GAIN_BOUND,
    CONTROLLER_REGION,
    design_ftc_controller,
)
from .lmi_loop import (
    BISECTION_STEPS,
    FASTEST_OBSERVER_RATE,
    OBSERVER_ALPHA,
    OBSERVER_HINF_BOUND,
    LMIDesignInfo,
    design_lmi,
    observer_disk,
)
from .lmi_observer import (
    JOINT_OBSERVER_ALPHA,
    JOINT_OBSERVER_REGION,
    OBSERVER_GAIN_BOUND,
    design_joint_observer,
    design_lipschitz_observer,
)
from .lmi_solve import (
    LMIInfo,
    certify_decay_rate,
    lipschitz_structure,
)
from .placement import (
    LEARNING_PERIOD,
    POLE_PLACEMENT_RATES,
    LoopGains,
    default_exosystem,
    default_poles,
    design_pole_placement,
    fault_dc_gain,
    fault_matching_gain,
    loop_margins,
    place_joint_observer,
    place_state_feedback,
    regulator_feedforward,
    sine_exosystem,
)

__all__ = [
    'AdaptiveObserverGains',
    'BISECTION_STEPS',
    'CONTROLLER_ALPHA',
    'CONTROLLER_GAIN_BOUND',
    'CONTROLLER_REGION',
    'FASTEST_OBSERVER_RATE',
    'GAIN_NORM_BOUND',
    'JOINT_OBSERVER_ALPHA',
    'JOINT_OBSERVER_REGION',
    'LEARNING_PERIOD',
    'LMIDesignInfo',
    'LMIInfo',
    'LoopGains',
    'OBSERVER_ALPHA',
    'OBSERVER_GAIN_BOUND',
    'OBSERVER_HINF_BOUND',
    'PIGains',
    'POLE_PLACEMENT_RATES',
    'adaptive_joint_matrix',
    'certify_adaptive_observer',
    'certify_decay_rate',
    'controller_eigenvalues',
    'default_exosystem',
    'default_poles',
    'design_adaptive_observer',
    'design_ftc_controller',
    'design_joint_observer',
    'design_lipschitz_observer',
    'design_lmi',
    'design_pi_tracking',
    'design_pole_placement',
    'extreme_gain_report',
    'fault_dc_gain',
    'fault_estimate_dc_gain',
    'fault_matching_gain',
    'gains_diagnostics',
    'learning_loop_decay_rate',
    'lipschitz_structure',
    'loop_margins',
    'observer_disk',
    'observer_error_eigenvalues',
    'pbh_detectable',
    'pbh_observable',
    'place_joint_observer',
    'place_state_feedback',
    'regulator_feedforward',
    'sampled_loop_radii',
    'sine_exosystem',
    'warn_extreme_gains',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('design', __all__)
