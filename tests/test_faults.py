import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.faults import scenario_exogenous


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
