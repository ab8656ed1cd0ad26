# ncsftc_control - integrated fault diagnosis and FTC for networked systems
"""Integrated fault diagnosis and fault-tolerant control for nonlinear
networked control systems, as python-control blocks.

The loop's data flow, one module per block family:

* :mod:`~ncsftc_control.model` and :mod:`~ncsftc_control.robot`: the plant
  model (1), its augmented form (9), and the Section 5 example;
* :mod:`~ncsftc_control.blocks.faults`: fault profiles, disturbance and noise;
* :mod:`~ncsftc_control.blocks.reference`: the reference generator;
* :mod:`~ncsftc_control.blocks.plant`: the nonlinear plant block;
* :mod:`~ncsftc_control.blocks.delay`: the mean-value network filter;
* :mod:`~ncsftc_control.network.distributions`, :mod:`~ncsftc_control.network.loss`,
  :mod:`~ncsftc_control.network.channel`, :mod:`~ncsftc_control.network` and
  :mod:`~ncsftc_control.network.delaymodels`: the real network (delay
  distributions, packet loss, the packet channel block, network specs) and
  general delay models;
* :mod:`~ncsftc_control.analysis.agechain`, :mod:`~ncsftc_control.analysis.jumpsystem`,
  :mod:`~ncsftc_control.analysis.msanalysis`, :mod:`~ncsftc_control.analysis.netanalysis` and
  :mod:`~ncsftc_control.analysis.netdesign`: the channel's age chain, the loop over it
  as a jump linear system, its exact mean-square analysis, and designs
  certified for the channel;
* :mod:`~ncsftc_control.blocks.observers`: the learning observer (10) and the
  adaptive baseline observer;
* :mod:`~ncsftc_control.blocks.controllers`: the FTC law (28) and the PI baseline;
* :mod:`~ncsftc_control.loop.closedloop`: the loop, via ``control.interconnect``;
* :mod:`~ncsftc_control.design` and :mod:`~ncsftc_control.design.checks`:
  gains without LMIs and checks of any gains;
  :mod:`~ncsftc_control.design.lmi_solve`, :mod:`~ncsftc_control.design.lmi_observer`,
  :mod:`~ncsftc_control.design.lmi_controller` and
  :mod:`~ncsftc_control.design.lmi_loop` (re-exported by
  :mod:`~ncsftc_control.design.lmi`): the certified LMI designs;
  :mod:`~ncsftc_control.design.baseline`: the baseline's gains;
* :mod:`~ncsftc_control.loop.evaluator`, :mod:`~ncsftc_control.loop.simulation`,
  :mod:`~ncsftc_control.loop.metrics`, :mod:`~ncsftc_control.loop.batch`,
  :mod:`~ncsftc_control.loop.montecarlo`: evaluating a loop's blocks (one run or
  a batch), running scenarios one at a time, batched, or as Monte Carlo
  studies;
* :mod:`~ncsftc_control.studies.reproduce`, :mod:`~ncsftc_control.studies.plotting`,
  :mod:`~ncsftc_control.cli`: the paper's figures and the command line.
"""

import importlib
from importlib.metadata import PackageNotFoundError, version

from .blocks.controllers import create_ftc_iosystem, create_pi_ftc_iosystem
from .blocks.delay import create_delay_iosystem
from .blocks.faults import (
    SCENARIOS,
    Constant,
    ExponentialApproach,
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
from .blocks.observers import create_adaptive_observer_iosystem, create_learning_observer_iosystem
from .blocks.plant import create_plant_iosystem
from .blocks.reference import create_reference_iosystem
from .design.placement import (
    LoopGains,
    design_pole_placement,
    fault_dc_gain,
    fault_matching_gain,
    place_joint_observer,
    place_state_feedback,
    regulator_feedforward,
    sine_exosystem,
)
from .errors import ExtremeGainWarning, LMIInfeasibleError, SimulationDivergedError
from .loop.closedloop import create_ncs_iosystem, default_gains
from .loop.simulation import run_scenario, simulate
from .model import AugmentedModel, NCSModel
from .network.channel import create_network_iosystem
from .network.delaymodels import create_delay_model_iosystem
from .robot import PAPER_GAINS, single_link_robot

try:
    __version__ = version('ncsftc_control')
except PackageNotFoundError:  # pragma: no cover - running from a checkout
    __version__ = '0.1.0'

__all__ = [
    'NCSModel', 'AugmentedModel', 'single_link_robot', 'PAPER_GAINS',
    'create_plant_iosystem', 'create_delay_iosystem',
    'create_learning_observer_iosystem', 'create_ftc_iosystem',
    'create_fault_iosystem', 'create_reference_iosystem',
    'create_adaptive_observer_iosystem', 'create_pi_ftc_iosystem',
    'create_network_iosystem', 'create_delay_model_iosystem',
    'simulate', 'run_scenario',
    'create_ncs_iosystem', 'default_gains', 'LoopGains',
    'design_pole_placement', 'place_joint_observer', 'place_state_feedback',
    'fault_matching_gain', 'regulator_feedforward', 'fault_dc_gain',
    'sine_exosystem', 'SimulationDivergedError', 'LMIInfeasibleError',
    'ExtremeGainWarning',
    'Constant', 'Step', 'Ramp', 'ExponentialApproach', 'Sinusoid',
    'Intermittent', 'case1', 'case2', 'no_fault', 'SinusoidalDisturbance',
    'GaussianNoise', 'SCENARIOS', '__version__',
]

# Fault diagnosis: residuals, fault signatures, evaluation and decision blocks,
# thresholds and Monte Carlo performance studies.
from .diagnosis.residuals import (  # noqa: E402
    Decision,
    FaultSignature,
    FilterEvaluator,
    RMSEvaluator,
    analytic_threshold,
    create_accommodating_ftc_iosystem,
    create_decision_iosystem,
    create_evaluator_iosystem,
    create_residual_iosystem,
    fault_signature,
)
from .diagnosis.study import (  # noqa: E402
    Diagnoser,
    DiagnosisStudy,
    ThresholdResult,
    calibrate_threshold,
    diagnosis_study,
)

__all__ += [
    'create_residual_iosystem', 'fault_signature', 'FaultSignature',
    'FilterEvaluator', 'RMSEvaluator', 'create_evaluator_iosystem',
    'Decision', 'create_decision_iosystem', 'analytic_threshold',
    'create_accommodating_ftc_iosystem', 'Diagnoser', 'calibrate_threshold',
    'diagnosis_study', 'DiagnosisStudy', 'ThresholdResult',
]

# The loop over the packet channel: age chain, jump system, exact analysis,
# certified designs.
from .analysis.agechain import AgeChain, ChainTooLargeError, age_chain  # noqa: E402
from .analysis.netanalysis import NetworkAnalysis, analyze_network  # noqa: E402
from .analysis.netdesign import NetworkDesign, design_for_network  # noqa: E402

__all__ += [
    'AgeChain', 'ChainTooLargeError', 'age_chain', 'NetworkAnalysis',
    'analyze_network', 'NetworkDesign', 'design_for_network',
]

# The old flat module paths (ncsftc_control.batch, ...) forward to the new
# homes for one release, with a DeprecationWarning.
from . import (  # noqa: E402, F401 - the subpackages, as nc.loop, nc.network, ...
    _deprecated,
    actuators,
    analysis,
    blocks,
    design,
    diagnosis,
    loop,
    network,
    studies,
)

_deprecated.install()


def __getattr__(name):
    # ``nc.batch`` and the other old module attributes, deprecated
    if name in _deprecated.OLD_MODULES:
        return importlib.import_module(f'{__name__}.{name}')
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
