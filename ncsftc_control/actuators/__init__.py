# actuators - over-actuated plants: effectiveness estimation, allocation, the vehicle example
"""Over-actuated plants on the controller side, in the order of the loop.

* the actuators themselves, limits and actuator faults, are blocks of the
  plant: :mod:`~ncsftc_control.blocks.actuator` (re-exported here:
  :class:`ActuatorLimits`, :class:`LossOfEffectiveness`,
  :class:`LockInPlace`, :class:`StuckAt`, :class:`Float`,
  :class:`ActuatorFaultSet`, :func:`create_actuator_iosystem`);
* :mod:`~ncsftc_control.actuators.estimation`: the actuators' effectiveness
  estimated from the observer's fault estimate, from a record
  (:func:`estimate_effectiveness`) or in the loop
  (:func:`create_effectiveness_estimator_iosystem`,
  :func:`create_isolating_estimator_iosystem`);
* :mod:`~ncsftc_control.actuators.allocation`: control allocation of a
  virtual control over redundant actuators with limits and the estimated
  effectiveness (:func:`create_allocation_iosystem`);
* :mod:`~ncsftc_control.actuators.vehicle`: the four-thruster hovercraft
  example (:func:`hovercraft`).

The other names (the QP's terms and solver, the allocation's statistics,
the actuator stage) have their home in their modules.
"""

from ..blocks.actuator import (
    ActuatorFaultSet,
    ActuatorLimits,
    Float,
    LockInPlace,
    LossOfEffectiveness,
    StuckAt,
    create_actuator_iosystem,
)
from . import (  # noqa: F401
    allocation,
    estimation,
    vehicle,
)
from .allocation import (
    create_allocation_iosystem,
    pinv_allocation,
)
from .estimation import (
    create_effectiveness_estimator_iosystem,
    create_isolating_estimator_iosystem,
    estimate_effectiveness,
)
from .vehicle import (
    HOVERCRAFT,
    hovercraft,
    hovercraft_limits,
    hovercraft_virtual,
    thruster_matrix,
)

__all__ = [
    # the plant's actuators (limits and faults; home: blocks.actuator)
    'ActuatorLimits',
    'LossOfEffectiveness',
    'LockInPlace',
    'StuckAt',
    'Float',
    'ActuatorFaultSet',
    'create_actuator_iosystem',
    # effectiveness estimation
    'estimate_effectiveness',
    'create_effectiveness_estimator_iosystem',
    'create_isolating_estimator_iosystem',
    # allocation
    'create_allocation_iosystem',
    'pinv_allocation',
    # the vehicle example
    'HOVERCRAFT',
    'hovercraft',
    'hovercraft_limits',
    'hovercraft_virtual',
    'thruster_matrix',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('actuators', __all__)
