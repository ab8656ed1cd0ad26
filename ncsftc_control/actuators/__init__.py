# actuators - actuators
"""Actuators: estimation of actuator faults, control allocation and the
vehicle example.
"""

from . import (  # noqa: F401
    allocation,
    estimation,
    vehicle,
)
from .allocation import (
    AllocationStats,
    allocation_qp_terms,
    create_allocation_iosystem,
    pinv_allocation,
    solve_box_qp,
)
from .estimation import (
    ActuatorFault,
    ActuatorFaultSet,
    ActuatorLimits,
    ActuatorStage,
    Float,
    LockInPlace,
    LossOfEffectiveness,
    StuckAt,
    actuator_stage,
    create_actuator_iosystem,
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
    'ActuatorFault',
    'ActuatorFaultSet',
    'ActuatorLimits',
    'ActuatorStage',
    'AllocationStats',
    'Float',
    'HOVERCRAFT',
    'LockInPlace',
    'LossOfEffectiveness',
    'StuckAt',
    'actuator_stage',
    'allocation_qp_terms',
    'create_actuator_iosystem',
    'create_allocation_iosystem',
    'create_effectiveness_estimator_iosystem',
    'create_isolating_estimator_iosystem',
    'estimate_effectiveness',
    'hovercraft',
    'hovercraft_limits',
    'hovercraft_virtual',
    'pinv_allocation',
    'solve_box_qp',
    'thruster_matrix',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('actuators', __all__)
