# ncsftc_control - integrated fault diagnosis and FTC for networked systems
"""Integrated fault diagnosis and fault-tolerant control for nonlinear
networked control systems, as python-control blocks.

The subpackages follow the loop's data flow:

* :mod:`~ncsftc_control.model` and :mod:`~ncsftc_control.robot`: the plant
  model (1), its augmented form (9), and the Section 5 example;
* :mod:`~ncsftc_control.design`: gains (the gain set, pole placement, the
  certified LMI designs, checks of any gains, the baseline's gains);
* :mod:`~ncsftc_control.blocks`: the loop's blocks (plant, mean-value delay
  filter, reference, faults and scenarios, observers, controllers, the
  plant-side actuator stage);
* :mod:`~ncsftc_control.network`: the real network (delay distributions,
  packet loss, the packet channel block, network specs, delay models);
* :mod:`~ncsftc_control.loop`: the closed loop and its runs (assembly with
  ``control.interconnect``, evaluation, simulation, metrics, batches, Monte
  Carlo);
* :mod:`~ncsftc_control.analysis`: the loop over the packet channel (age
  chain, jump system, exact mean-square analysis, certified designs);
* :mod:`~ncsftc_control.diagnosis` and :mod:`~ncsftc_control.actuators`:
  fault diagnosis, actuator faults and control allocation;
* :mod:`~ncsftc_control.studies` and :mod:`~ncsftc_control.cli`: the paper's
  study, its figures and the command line.

The names below are the loop's essentials, grouped as python-control's
reference groups its functions; everything else has one home in its
subpackage (``nc.network.Erlang``, ``nc.diagnosis.calibrate_threshold``).
"""

import importlib
import sys
from importlib.metadata import PackageNotFoundError, version

from . import (  # noqa: F401 - the subpackages, as nc.loop, nc.network, ...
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
from .analysis import NetworkAnalysis, NetworkDesign, analyze_network, design_for_network
from .analysis.agechain import ChainTooLargeError
from .blocks import (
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
    create_adaptive_observer_iosystem,
    create_delay_iosystem,
    create_fault_iosystem,
    create_ftc_iosystem,
    create_learning_observer_iosystem,
    create_pi_ftc_iosystem,
    create_plant_iosystem,
    create_reference_iosystem,
    no_fault,
)
from .design import (
    LoopGains,
    default_gains,
    design_lmi,
    design_pole_placement,
    fault_dc_gain,
    sine_exosystem,
)
from .errors import (
    ExtremeGainWarning,
    LMIInfeasibleError,
    NetworkDesignError,
    SimulationDivergedError,
)
from .loop import (
    MonteCarloResult,
    create_ncs_iosystem,
    run_monte_carlo,
    run_scenario,
    simulate,
    simulate_batch,
)
from .model import AugmentedModel, NCSModel
from .network import (
    NetworkSpec,
    create_delay_model_iosystem,
    create_network_iosystem,
    network_spec,
)
from .robot import PAPER_GAINS, single_link_robot

try:
    __version__ = version('ncsftc_control')
except PackageNotFoundError:  # pragma: no cover - running from a checkout
    __version__ = '0.1.0'

__all__ = [
    # model and example
    'NCSModel', 'AugmentedModel', 'single_link_robot', 'PAPER_GAINS',
    # blocks
    'create_plant_iosystem', 'create_delay_iosystem', 'create_reference_iosystem',
    'create_fault_iosystem', 'create_learning_observer_iosystem',
    'create_adaptive_observer_iosystem', 'create_ftc_iosystem', 'create_pi_ftc_iosystem',
    'create_network_iosystem', 'create_delay_model_iosystem',
    # the loop
    'create_ncs_iosystem',
    # gains
    'LoopGains', 'default_gains', 'design_lmi', 'design_pole_placement',
    'design_for_network', 'NetworkDesign', 'fault_dc_gain', 'sine_exosystem',
    # runs
    'simulate', 'run_scenario', 'simulate_batch', 'run_monte_carlo', 'MonteCarloResult',
    # the network and its analysis
    'NetworkSpec', 'network_spec', 'analyze_network', 'NetworkAnalysis',
    # faults, disturbance and noise
    'Constant', 'Step', 'Ramp', 'ExponentialApproach', 'Sinusoid', 'Intermittent',
    'case1', 'case2', 'no_fault', 'SinusoidalDisturbance', 'GaussianNoise', 'SCENARIOS',
    # errors
    'SimulationDivergedError', 'LMIInfeasibleError', 'NetworkDesignError', 'ExtremeGainWarning',
    'ChainTooLargeError',
    '__version__',
]

# The top-level names of earlier releases that now live only in their
# subpackage, forwarded with a DeprecationWarning for one release.
_MOVED = {
    'create_residual_iosystem': 'diagnosis', 'fault_signature': 'diagnosis',
    'FaultSignature': 'diagnosis', 'FilterEvaluator': 'diagnosis',
    'RMSEvaluator': 'diagnosis', 'create_evaluator_iosystem': 'diagnosis',
    'Decision': 'diagnosis', 'create_decision_iosystem': 'diagnosis',
    'analytic_threshold': 'diagnosis', 'create_accommodating_ftc_iosystem': 'diagnosis',
    'Diagnoser': 'diagnosis', 'calibrate_threshold': 'diagnosis',
    'diagnosis_study': 'diagnosis', 'DiagnosisStudy': 'diagnosis',
    'ThresholdResult': 'diagnosis', 'AgeChain': 'analysis', 'age_chain': 'analysis',
    'place_joint_observer': 'design', 'place_state_feedback': 'design',
    'fault_matching_gain': 'design', 'regulator_feedforward': 'design',
}

# The old flat module paths (ncsftc_control.batch, ...) forward to the new
# homes for one release, with a DeprecationWarning.
_deprecated.install()
_deprecated.keep_names(sys.modules[__name__], set(_MOVED) & set(_deprecated.OLD_MODULES))


def __getattr__(name):
    # ``nc.batch`` (an old module path) and the moved top-level names, deprecated
    if name in _MOVED:          # first: nc.diagnosis_study was the function
        home = f'{__name__}.{_MOVED[name]}'
        obj = getattr(importlib.import_module(home), name)
        _deprecated.warn_moved(f'{__name__}.{name}', f'{home}.{name}')
        return obj
    if name in _deprecated.OLD_MODULES:
        return importlib.import_module(f'{__name__}.{name}')
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
