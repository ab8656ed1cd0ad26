"""Where the blocks' names live: faults vs. scenarios, plant-side actuator vs. estimation.

Reference: the layout the subpackages document. ``blocks.faults`` holds the
fault profiles, disturbance and noise; ``blocks.scenarios`` the named
scenarios built from them (and the one check of scenario names);
``blocks.actuator`` the plant-side actuator stage (limits, actuator faults,
the actuator block); ``actuators.estimation`` only the controller-side
effectiveness estimators. The old flat ``actuators`` names stay reachable as
``ncsftc_control.actuators.<name>`` (the list below is the ``__all__`` of the
flat module ``actuators.py`` before the move).
"""

import ast
import importlib
import pathlib
import warnings

import pytest

import ncsftc_control as nc
from ncsftc_control import _validation
from ncsftc_control.actuators import estimation
from ncsftc_control.blocks import actuator, faults, scenarios

#: __all__ of the flat module actuators.py before the move.
OLD_ACTUATORS = ('ActuatorFault', 'ActuatorFaultSet', 'ActuatorLimits', 'ActuatorStage',
                 'Float', 'LockInPlace', 'LossOfEffectiveness', 'StuckAt', 'actuator_stage',
                 'create_actuator_iosystem', 'create_effectiveness_estimator_iosystem',
                 'create_isolating_estimator_iosystem', 'estimate_effectiveness')

#: the scenario names moved out of blocks.faults.
SCENARIO_NAMES = ('SCENARIOS', 'SCENARIO_CHANNEL_STAGGER', 'SCENARIO_DISTURBANCE',
                  'SCENARIO_NOISE_RELATIVE_STD', 'check_scenario', 'check_scenarios',
                  'scenario_faults', 'disturbance_direction', 'output_ranges',
                  'scenario_noise_std', 'scenario_exogenous')


def test_scenarios_have_one_home():
    assert sorted(scenarios.__all__) == sorted(SCENARIO_NAMES)
    for name in SCENARIO_NAMES + ('_Delayed',):
        assert name in vars(scenarios)
        assert name not in vars(faults), f"blocks.faults still holds {name}"
    assert scenarios.check_scenario.__module__ == 'ncsftc_control.blocks.scenarios'


def test_validation_imports_no_block():
    # _validation is layer 0: no scenario check, no import of the package's blocks
    assert not hasattr(_validation, 'check_scenario')
    tree = ast.parse(pathlib.Path(_validation.__file__).read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.ImportFrom):
            assert node.level == 0 or node.module is None or not node.module.startswith(
                'blocks'), node.module


def test_plant_side_actuator_has_one_home():
    plant_side = set(actuator.__all__)
    assert plant_side == {'ActuatorLimits', 'ActuatorFault', 'LossOfEffectiveness',
                          'LockInPlace', 'StuckAt', 'Float', 'ActuatorFaultSet',
                          'ActuatorStage', 'actuator_stage', 'create_actuator_iosystem'}
    assert not plant_side & set(vars(estimation))
    assert set(estimation.__all__) == {'estimate_effectiveness',
                                       'create_effectiveness_estimator_iosystem',
                                       'create_isolating_estimator_iosystem'}


@pytest.mark.parametrize('name', OLD_ACTUATORS)
def test_old_actuators_names_reachable(name):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter('always')
        obj = getattr(nc.actuators, name)
    home = actuator if name in actuator.__all__ else estimation
    assert obj is getattr(home, name)
    warned = any(issubclass(w.category, DeprecationWarning) for w in caught)
    # a name of the curated __all__ is at home here; the others forward and warn
    assert warned == (name not in nc.actuators.__all__)


@pytest.mark.parametrize('pkg', ['ncsftc_control.blocks', 'ncsftc_control.actuators'])
def test_curated_all_resolves_without_warning(pkg):
    mod = importlib.import_module(pkg)
    assert mod.__doc__ and len(mod.__all__) == len(set(mod.__all__))
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        for name in mod.__all__:
            assert name in vars(mod), name
