import json

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.cli import main
from ncsftc_control.studies.actuator_study import run_actuator_scenario


@pytest.fixture(scope='module')
def robot_pp():
    robot = nc.single_link_robot()
    return robot, nc.design_pole_placement(robot)


def test_loe_scenario_estimates_the_loss(robot_pp):
    # 60 % loss from 20 s, no limit: the observer sees the additive equivalent
    # -(B/E) k ua; regressing fhat on ua over the last 20 s gives k.  The
    # observer lags the sinusoidal ua, so the estimate is close, not exact.
    robot, gains = robot_pp
    res = run_actuator_scenario(robot, 'loe', gains=gains, duration=60.0, dt=0.01)
    k = res['metrics']['effectiveness_estimate'][0]
    assert abs(k - 0.6) < 0.1
    # hand check of the additive equivalent: E fhat ~ -B k ua late in the run
    sel = res['t'] >= 50.0
    ratio = -(12.5 * res['fhat'][0, sel]) @ res['ua'][0, sel] / (
        21.6 * res['ua'][0, sel] @ res['ua'][0, sel])
    assert abs(ratio - k) < 0.1


def test_limits_never_exceeded_and_stuck_needs_sampling(robot_pp):
    robot, gains = robot_pp
    res = run_actuator_scenario(robot, 'case1', gains=gains, umax=1.0,
                                duration=60.0, dt=0.0)     # 1.5 from 50 s saturates
    assert np.all(np.abs(res['ua']) <= 1.0 + 1e-12)
    assert res['metrics']['saturated_fraction'] > 0.0
    res = run_actuator_scenario(robot, 'stuck', gains=gains, duration=70.0)
    assert 'dt=0.01' in res['metrics']['note']
    # locked in place from 50 s: the delivered input is constant, so its
    # additive equivalent is (B/E)(held - ua), a total loss (k = 1) plus an
    # offset (module table of ncsftc_control.actuators)
    assert res['metrics']['effectiveness_estimate'][0] > 0.8
    with pytest.raises(ValueError, match="scenario must be one of"):
        run_actuator_scenario(robot, 'broken', gains=gains)


def test_cli_loe_with_limits(tmp_path):
    js = tmp_path / 'm.json'
    code = main(['simulate', '--scenario', 'loe', '--limits', '3', '--duration', '25',
                 '--dt', '0.01', '--json', str(js)])
    assert code == 0
    metrics = json.loads(js.read_text())
    assert metrics['scenario'] == 'loe' and metrics['limits'] == 3.0
    assert metrics['peak_ua'] <= 3.0
    assert len(metrics['effectiveness_estimate']) == 1


def test_cli_rejects_batch_engine_with_limits(capsys):
    code = main(['simulate', '--limits', '1', '--engine', 'batch', '--duration', '1'])
    assert code != 0
    assert 'run the interconnect engine' in capsys.readouterr().err


def test_cli_montecarlo_stuck_with_limits(tmp_path):
    js = tmp_path / 'mc.json'
    code = main(['montecarlo', '--scenario', 'stuck', '--limits', '2', '--runs', '3',
                 '--duration', '5', '--network', 'mean', '--json', str(js),
                 '--no-progress'])
    assert code == 0
    rep = json.loads(js.read_text())
    assert rep['scenario'] == 'stuck' and rep['limits'] == 2.0 and rep['runs'] == 3
    assert rep['engine'] == 'batch' and len(rep['per_run']) == 3
    assert rep['stable_fraction'] == 1.0
