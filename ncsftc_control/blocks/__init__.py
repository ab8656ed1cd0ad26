# blocks - the loop's blocks
"""The loop's blocks: plant, mean-value delay filter, reference, faults and
scenarios, the learning and adaptive observers, the FTC and PI laws.
"""

from . import (  # noqa: F401
    controllers,
    delay,
    faults,
    observers,
    plant,
    reference,
)
from .controllers import (
    create_ftc_iosystem,
    create_pi_ftc_iosystem,
)
from .delay import (
    create_delay_iosystem,
)
from .faults import (
    SCENARIO_CHANNEL_STAGGER,
    SCENARIO_DISTURBANCE,
    SCENARIO_NOISE_RELATIVE_STD,
    SCENARIOS,
    Constant,
    ExponentialApproach,
    FaultProfile,
    GaussianNoise,
    Intermittent,
    Ramp,
    ScaledProfile,
    Sinusoid,
    SinusoidalDisturbance,
    Step,
    SumProfile,
    case1,
    case2,
    create_fault_iosystem,
    disturbance_direction,
    fault_change_times,
    no_fault,
    output_ranges,
    scenario_exogenous,
    scenario_faults,
    scenario_noise_std,
)
from .observers import (
    create_adaptive_observer_iosystem,
    create_learning_observer_iosystem,
)
from .plant import (
    create_plant_iosystem,
)
from .reference import (
    create_reference_iosystem,
)

__all__ = [
    'Constant',
    'ExponentialApproach',
    'FaultProfile',
    'GaussianNoise',
    'Intermittent',
    'Ramp',
    'SCENARIOS',
    'SCENARIO_CHANNEL_STAGGER',
    'SCENARIO_DISTURBANCE',
    'SCENARIO_NOISE_RELATIVE_STD',
    'ScaledProfile',
    'Sinusoid',
    'SinusoidalDisturbance',
    'Step',
    'SumProfile',
    'case1',
    'case2',
    'create_adaptive_observer_iosystem',
    'create_delay_iosystem',
    'create_fault_iosystem',
    'create_ftc_iosystem',
    'create_learning_observer_iosystem',
    'create_pi_ftc_iosystem',
    'create_plant_iosystem',
    'create_reference_iosystem',
    'disturbance_direction',
    'fault_change_times',
    'no_fault',
    'output_ranges',
    'scenario_exogenous',
    'scenario_faults',
    'scenario_noise_std',
]
