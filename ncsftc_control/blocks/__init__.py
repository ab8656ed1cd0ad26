# blocks - the loop's blocks
"""The loop's blocks, in the order a signal meets them.

* :mod:`~ncsftc_control.blocks.faults`: what enters from outside, the fault
  profiles (:class:`Step`, :class:`Ramp`, ..., :func:`case1`,
  :func:`case2`), the seeded disturbance and noise, and the exogenous block
  :func:`create_fault_iosystem`;
* :mod:`~ncsftc_control.blocks.scenarios`: the named scenarios
  (:data:`SCENARIOS`) built from them for any model
  (:func:`scenario_exogenous`);
* :mod:`~ncsftc_control.blocks.reference`: the reference generator;
* :mod:`~ncsftc_control.blocks.controllers`: the FTC law (28) and the PI
  baseline;
* :mod:`~ncsftc_control.blocks.delay`: the mean-value network filter between
  controller and plant;
* :mod:`~ncsftc_control.blocks.actuator`: the plant's actuators as they are,
  magnitude and rate limits (:class:`ActuatorLimits`) and non-additive
  actuator faults (loss of effectiveness, lock-in-place, stuck, float), in
  the plant block or as the block :func:`create_actuator_iosystem`;
* :mod:`~ncsftc_control.blocks.plant`: the nonlinear plant (1);
* :mod:`~ncsftc_control.blocks.observers`: the learning observer (10) and the
  adaptive baseline observer.

Every other name (the profiles' sum and scale, the scenario constants and
sizing helpers, the actuator stage) has its home in its module.
"""

from . import (  # noqa: F401
    actuator,
    controllers,
    delay,
    faults,
    observers,
    plant,
    reference,
    scenarios,
)
from .actuator import (
    ActuatorFaultSet,
    ActuatorLimits,
    Float,
    LockInPlace,
    LossOfEffectiveness,
    StuckAt,
    create_actuator_iosystem,
)
from .controllers import (
    create_ftc_iosystem,
    create_pi_ftc_iosystem,
)
from .delay import (
    create_delay_iosystem,
)
from .faults import (
    Constant,
    ExponentialApproach,
    FaultProfile,
    GaussianNoise,
    Intermittent,
    Ramp,
    Sinusoid,
    SinusoidalDisturbance,
    Step,
    case1,
    case2,
    create_fault_iosystem,
    no_fault,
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
from .scenarios import (
    SCENARIOS,
    scenario_exogenous,
    scenario_faults,
)

__all__ = [
    # exogenous signals: fault profiles, disturbance, noise, their block
    'FaultProfile',
    'Constant',
    'Step',
    'Ramp',
    'ExponentialApproach',
    'Sinusoid',
    'Intermittent',
    'case1',
    'case2',
    'no_fault',
    'SinusoidalDisturbance',
    'GaussianNoise',
    'create_fault_iosystem',
    # named scenarios
    'SCENARIOS',
    'scenario_exogenous',
    'scenario_faults',
    # reference, controllers, network filter
    'create_reference_iosystem',
    'create_ftc_iosystem',
    'create_pi_ftc_iosystem',
    'create_delay_iosystem',
    # actuators and plant
    'ActuatorLimits',
    'LossOfEffectiveness',
    'LockInPlace',
    'StuckAt',
    'Float',
    'ActuatorFaultSet',
    'create_actuator_iosystem',
    'create_plant_iosystem',
    # observers
    'create_learning_observer_iosystem',
    'create_adaptive_observer_iosystem',
]
