# ncsftc_control - integrated fault diagnosis and FTC for networked systems
"""Integrated fault diagnosis and fault-tolerant control for nonlinear
networked control systems, as python-control blocks.

The loop's data flow, one module per block family:

* :mod:`~ncsftc_control.model` and :mod:`~ncsftc_control.robot`: the plant
  model (1), its augmented form (9), and the Section 5 example;
* :mod:`~ncsftc_control.faults`: fault profiles, disturbance and noise;
* :mod:`~ncsftc_control.reference`: the reference generator;
* :mod:`~ncsftc_control.plant`: the nonlinear plant block;
* :mod:`~ncsftc_control.delay`: the mean-value network filter;
* :mod:`~ncsftc_control.distributions`, :mod:`~ncsftc_control.loss`,
  :mod:`~ncsftc_control.channel`, :mod:`~ncsftc_control.network` and
  :mod:`~ncsftc_control.delaymodels`: the real network (delay
  distributions, packet loss, the packet channel block, network specs) and
  general delay models;
* :mod:`~ncsftc_control.agechain`, :mod:`~ncsftc_control.jumpsystem`,
  :mod:`~ncsftc_control.msanalysis`, :mod:`~ncsftc_control.netanalysis` and
  :mod:`~ncsftc_control.netdesign`: the channel's age chain, the loop over it
  as a jump linear system, its exact mean-square analysis, and designs
  certified for the channel;
* :mod:`~ncsftc_control.observers`: the learning observer (10) and the
  adaptive baseline observer;
* :mod:`~ncsftc_control.controllers`: the FTC law (28) and the PI baseline;
* :mod:`~ncsftc_control.closedloop`: the loop, via ``control.interconnect``;
* :mod:`~ncsftc_control.design` and :mod:`~ncsftc_control.gainchecks`:
  gains without LMIs and checks of any gains;
  :mod:`~ncsftc_control.lmi_solve`, :mod:`~ncsftc_control.lmi_observer`,
  :mod:`~ncsftc_control.lmi_controller` and
  :mod:`~ncsftc_control.lmi_loop` (re-exported by
  :mod:`~ncsftc_control.lmi`): the certified LMI designs;
  :mod:`~ncsftc_control.baseline_design`: the baseline's gains;
* :mod:`~ncsftc_control.evaluator`, :mod:`~ncsftc_control.simulation`,
  :mod:`~ncsftc_control.metrics`, :mod:`~ncsftc_control.batch`,
  :mod:`~ncsftc_control.montecarlo`: evaluating a loop's blocks (one run or
  a batch), running scenarios one at a time, batched, or as Monte Carlo
  studies;
* :mod:`~ncsftc_control.reproduce`, :mod:`~ncsftc_control.plotting`,
  :mod:`~ncsftc_control.cli`: the paper's figures and the command line.
"""

from importlib.metadata import PackageNotFoundError, version

from .channel import create_network_iosystem
from .closedloop import create_ncs_iosystem, default_gains
from .controllers import create_ftc_iosystem, create_pi_ftc_iosystem
from .delay import create_delay_iosystem
from .delaymodels import create_delay_model_iosystem
from .design import (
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
from .faults import (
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
from .model import AugmentedModel, NCSModel
from .observers import create_adaptive_observer_iosystem, create_learning_observer_iosystem
from .plant import create_plant_iosystem
from .reference import create_reference_iosystem
from .robot import PAPER_GAINS, single_link_robot
from .simulation import run_scenario, simulate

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
from .diagnosis import (  # noqa: E402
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
from .diagnosis_study import (  # noqa: E402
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
from .agechain import AgeChain, ChainTooLargeError, age_chain  # noqa: E402
from .netanalysis import NetworkAnalysis, analyze_network  # noqa: E402
from .netdesign import NetworkDesign, design_for_network  # noqa: E402

__all__ += [
    'AgeChain', 'ChainTooLargeError', 'age_chain', 'NetworkAnalysis',
    'analyze_network', 'NetworkDesign', 'design_for_network',
]
