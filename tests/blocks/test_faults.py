import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.blocks.scenarios import scenario_exogenous


def test_case1_and_case2_match_paper():
    t = np.array([0, 19.99, 20, 30, 49.99, 50, 60, 100])
    np.testing.assert_allclose(nc.case1()(t), [0, 0, .5, .5, .5, 1.5, 1.5, 1.5])
    f2 = nc.case2()(t)
    ref = np.where(t < 20, 0, np.where(t < 50, 0.5, 1.5 - np.exp(-0.15 * (t - 50))))
    np.testing.assert_allclose(f2, ref, atol=1e-15)
    assert nc.case1().change_times == (20.0, 50.0)


def test_profiles_and_algebra():
    t = np.linspace(0, 10, 101)
    np.testing.assert_allclose(nc.Ramp(2, 0.5, stop=4)(t), 0.5 * np.clip(t - 2, 0, 2))
    np.testing.assert_allclose(nc.Sinusoid(2, 3, start=1)(t),
                               np.where(t >= 1, 2 * np.sin(3 * (t - 1)), 0))
    inter = nc.Intermittent(1, 2, 0.25, 3.0)(t)
    ref = np.where((t >= 1) & (np.mod(t - 1, 2) < 0.5), 3.0, 0)
    np.testing.assert_allclose(inter, ref)
    combo = 2 * nc.Step(1, 1) + nc.ExponentialApproach(5, 1, 2)
    np.testing.assert_allclose(
        combo(t), 2 * (t >= 1) + np.where(t >= 5, 1 - np.exp(-2 * np.maximum(t - 5, 0)), 0))
    assert float(nc.Constant(0.3)(4.0)) == 0.3


def test_noise_is_reproducible_from_seed_and_time():
    a, b = nc.GaussianNoise([1e-3, 1e-2], 0.01, seed=7), nc.GaussianNoise([1e-3, 1e-2], 0.01, seed=7)
    for t in (0.0, 0.005, 40.96, 123.456):
        np.testing.assert_array_equal(a(t), b(t))
    assert not np.array_equal(a(1.0), nc.GaussianNoise([1e-3, 1e-2], 0.01, seed=8)(1.0))
    np.testing.assert_array_equal(a(0.011), a(0.019))   # held over one period
    samples = a.samples(np.arange(20000))
    np.testing.assert_allclose(samples.std(axis=0), [1e-3, 1e-2], rtol=0.03)
    assert abs(samples.mean(axis=0)[1]) < 4 * 1e-2 / np.sqrt(20000)


def test_fault_block_outputs(robot):
    exo = scenario_exogenous(robot, 'case2-disturbed', seed=3)
    blk = nc.create_fault_iosystem(1, exo['fault'], disturbance=exo['disturbance'],
                                   noise=exo['noise'])
    assert blk.output_labels[0] == 'f[0]'
    assert blk.output_labels[1:5] == ['d[0]', 'd[1]', 'd[2]', 'd[3]']
    assert blk.output_labels[5:] == ['v[0]', 'v[1]']
    out = blk.output(55.0, [], [])
    assert out[0] == pytest.approx(1.5 - np.exp(-0.15 * 5))
    np.testing.assert_allclose(out[1:5], exo['disturbance'](55.0))
    np.testing.assert_allclose(out[5:], exo['noise'](55.0))


def test_fault_errors():
    with pytest.raises(ValueError, match=r"fault must be one of \['case1', 'case2', 'nofault', 'none'\] or a FaultProfile; received 'case3'"):
        nc.create_fault_iosystem(1, 'case3')
    with pytest.raises(ValueError, match='fault must give 2 profiles'):
        nc.create_fault_iosystem(2, [nc.case1()] * 3)
    with pytest.raises(TypeError, match='fault\\[0\\] must be a FaultProfile; received int'):
        nc.create_fault_iosystem(1, [3])
    with pytest.raises(ValueError, match='duty must be in \\(0, 1\\]'):
        nc.Intermittent(0, 1, 1.5, 1)
    with pytest.raises(ValueError, match='stop must be > start=5.0'):
        nc.Ramp(5, 1, stop=2)
    with pytest.raises(ValueError, match='std must be >= 0'):
        nc.GaussianNoise([-1], 0.1)
    with pytest.raises(ValueError, match='scenario must be one of'):
        scenario_exogenous(nc.single_link_robot(), 'storm')
    with pytest.raises(TypeError, match='unrecognized keywords: colour'):
        nc.create_fault_iosystem(1, colour='red')


# --- named scenarios for any model -------------------------------------------

import sys  # noqa: E402
from pathlib import Path  # noqa: E402

from ncsftc_control.blocks.scenarios import (  # noqa: E402
    SCENARIOS,
    check_scenario,
    disturbance_direction,
    output_ranges,
    scenario_faults,
    scenario_noise_std,
)

sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
from plants import two_pendulums  # noqa: E402


def test_robot_scenarios_are_the_documented_ones(robot):
    """The robot's case2-disturbed, written out as docs/reproduction.md states it.

    A load torque on the link (the last state equation, omega_1) of
    0.02 (sin(0.7 t + p1) + 0.5 sin(2.3 t + p2) + 0.25 sin(6.1 t + p3)) and
    encoder noise of 0.5 mrad and 2 mrad/s sampled every 10 ms.
    """
    ref_d = nc.SinusoidalDisturbance([[0], [0], [0], [1]], [0.02, 0.01, 0.005],
                                     [0.7, 2.3, 6.1], seed=4)
    ref_v = nc.GaussianNoise([5e-4, 2e-3], 0.01, seed=4)
    exo = scenario_exogenous(robot, 'case2-disturbed', seed=4)
    for t in (0.0, 3.21, 55.0, 99.99):
        np.testing.assert_array_equal(exo['disturbance'](t), ref_d(t))
        np.testing.assert_array_equal(exo['noise'](t), ref_v(t))
    assert exo['noise'].period == 0.01
    t = np.linspace(0, 100, 10001)
    for name, ref in (('case1', nc.case1()), ('case2', nc.case2()),
                      ('case2-disturbed', nc.case2()), ('nofault', nc.no_fault())):
        faults = scenario_exogenous(robot, name)['fault']
        assert len(faults) == 1
        np.testing.assert_array_equal(faults[0](t), ref(t))


def test_every_fault_channel_is_faulted():
    model = two_pendulums()
    t = np.linspace(0, 100, 10001)
    f0, f1 = scenario_faults(model, 'case1')
    np.testing.assert_array_equal(f0(t), nc.case1()(t))
    # channel 1: Case 1 delayed by 5 s (0.5 from 25 s, 1.5 from 55 s)
    np.testing.assert_array_equal(f1(t), 0.5 * (t >= 25) + 1.0 * (t >= 55))
    g1 = scenario_faults(model, 'case2')[1]
    np.testing.assert_allclose(
        g1(t), np.where(t < 25, 0, np.where(t < 55, 0.5, 1.5 - np.exp(-0.15 * (t - 55)))),
        atol=1e-15)
    assert all(float(p(50.0)) == 0 for p in scenario_faults(model, 'nofault'))


@pytest.mark.parametrize('seed', [0, 1, 2])
def test_disturbance_outside_span_E_on_random_models(seed):
    rng = np.random.default_rng(seed)
    n, l = 3 + seed, 1 + seed
    E = rng.standard_normal((n, l))           # dense: no zero row
    model = nc.NCSModel(rng.standard_normal((n, n)), rng.standard_normal((n, 1)),
                        rng.standard_normal((2, n)), E)
    d = disturbance_direction(model)
    assert np.linalg.norm(d) == pytest.approx(1.0)
    # orthogonal to span(E), hence outside it
    np.testing.assert_allclose(E.T @ d, 0, atol=1e-12)
    assert np.linalg.matrix_rank(np.column_stack([E, d])) == l + 1


def test_disturbance_direction_rule():
    # the pendulums' faults enter rows 1 and 3: the last free row is 2 (theta_2)
    d = disturbance_direction(two_pendulums())
    np.testing.assert_array_equal(d, [0, 0, 1, 0])
    full = nc.NCSModel(np.eye(2), [[1], [0]], [[1, 0]], [[1, 1], [0, 1]])
    with pytest.raises(ValueError, match='model.E spans the whole state space'):
        disturbance_direction(full)
    with pytest.raises(ValueError, match='no disturbance direction lies outside span'):
        scenario_exogenous(full, 'case2-disturbed')
    assert scenario_exogenous(full, 'case2')['disturbance'] is None


def test_noise_scaled_to_output_range():
    model = nc.NCSModel(np.eye(3), np.ones((3, 1)), [[2, 0, -1], [0, 0.5, 0]],
                        [[1], [0], [0]])
    # ranges over the unit box of states: |2| + |-1| and |0.5|
    np.testing.assert_array_equal(output_ranges(model), [3.0, 0.5])
    np.testing.assert_allclose(scenario_noise_std(model), [1.5e-3, 2.5e-4])
    exo = scenario_exogenous(model, 'case2-disturbed', seed=1)
    np.testing.assert_allclose(exo['noise'].std, [1.5e-3, 2.5e-4])
    model.sensor_noise_std = [1e-3, -1.0]
    with pytest.raises(ValueError, match='model.sensor_noise_std must be >= 0'):
        scenario_noise_std(model)


def test_one_scenario_check_everywhere(robot):
    assert check_scenario('case1') == 'case1'
    with pytest.raises(TypeError, match=r'scenario must be a scenario name.*received 3 \(int\)'):
        check_scenario(3)
    with pytest.raises(ValueError, match=r"scenario must be one of \['case1', 'case2', "
                                         r"'case2-disturbed', 'nofault'\]; received 'case3'"):
        scenario_faults(robot, 'case3')
    assert SCENARIOS == ('case1', 'case2', 'case2-disturbed', 'nofault')
    with pytest.raises(ValueError, match="scenario must be one of .*received 'case3'"):
        nc.run_scenario('case3', model=robot)
