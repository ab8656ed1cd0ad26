import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.actuators import (
    ActuatorLimits,
    LockInPlace,
    LossOfEffectiveness,
    StuckAt,
    create_actuator_iosystem,
)
from ncsftc_control.blocks.faults import Step
from ncsftc_control.loop.evaluator import LoopEvaluator

DT = 0.01


@pytest.fixture(scope='module')
def robot_gains():
    robot = nc.single_link_robot()
    return robot, nc.design_pole_placement(robot)


def _robot_loop(robot, gains, umax, applied, fault=None):
    lim = None if umax is None else ActuatorLimits(1, umax=umax)
    plant = nc.create_plant_iosystem(robot, dt=DT, limits=lim) if lim else None
    obs = (nc.create_learning_observer_iosystem(
        robot, gains.L, gains.K1, gains.K2, gains.tau1, dt=DT, applied_input=True)
        if applied else None)
    outs = ['y[0]', 'fhat[0]', 'u[0]', 'z[0]'] + (['ua[0]'] if lim else [])
    return nc.create_ncs_iosystem(robot, gains=gains, dt=DT,
                                  fault=Step(2.0, 1.5) if fault is None else fault,
                                  plant=plant, observer=obs, outputs=outs)


def _run(sys, duration, runs=None):
    T = np.arange(int(round(duration / DT)) + 1) * DT
    ev = LoopEvaluator(sys, runs=runs)
    X = np.zeros((ev.nstates,) + (() if runs is None else (runs,)))
    Y = np.empty((sys.noutputs, T.size) + (() if runs is None else (runs,)))
    for k, t in enumerate(T):
        Y[:, k], X = ev.step(t, X)
    return T, Y


def test_plant_limits_and_faults_by_hand():
    robot = nc.single_link_robot()
    lim = ActuatorLimits(1, umax=1.0, rate=50.0)      # 0.5 per 10-ms step
    plant = nc.create_plant_iosystem(robot, dt=DT, limits=lim,
                                     actuator_faults=[LockInPlace(0, 0.015)])
    assert plant.output_labels[-1] == 'ua[0]'
    assert plant.state_labels[-2:] == ['uaprev[0]', 'ualock[0]']
    assert plant._ncs_feedthrough == [0]
    ref = nc.create_plant_iosystem(robot, dt=DT)
    x = np.zeros(6)
    # step 0: z = 3 is rate limited to 0.5 (from uaprev = 0); the plant gets 0.5
    out = plant.outfcn(0.0, x, np.array([3.0, 0.0]), plant.params)
    assert out[-1] == 0.5
    xn = plant.updfcn(0.0, x, np.array([3.0, 0.0]), plant.params)
    np.testing.assert_allclose(xn[:4], ref.updfcn(0.0, np.zeros(4), np.array([0.5, 0.0]),
                                                  ref.params), rtol=1e-15)
    np.testing.assert_array_equal(xn[4:], [0.5, 0.5])
    # step 1 (t = 0.01): ua = 1.0 (rate, then magnitude); the lock captures it
    xn2 = plant.updfcn(0.01, xn, np.array([3.0, 0.0]), plant.params)
    np.testing.assert_array_equal(xn2[4:], [1.0, 1.0])
    # step 2 (t = 0.02 >= onset): locked at 1.0 whatever z is
    xn3 = plant.updfcn(0.02, xn2, np.array([-3.0, 0.0]), plant.params)
    np.testing.assert_allclose(xn3[:4], ref.updfcn(0.02, xn2[:4], np.array([1.0, 0.0]),
                                                   ref.params), rtol=1e-15)
    np.testing.assert_array_equal(xn3[4:], [0.5, 1.0])    # uaprev 1 - 0.5
    with pytest.raises(ValueError, match="needs the previous sample"):
        nc.create_plant_iosystem(robot, limits=ActuatorLimits(1, rate=1.0))
    with pytest.raises(ValueError, match="limits must be for m = 1"):
        nc.create_plant_iosystem(robot, limits=ActuatorLimits(2))
    cont = nc.create_plant_iosystem(robot, limits=ActuatorLimits(1, umax=1.0),
                                    actuator_faults=[LossOfEffectiveness(0, 0.0, 0.5)])
    # continuous: xdot with the delivered 0.5 * sat(3) = 0.5
    np.testing.assert_allclose(cont.updfcn(0.0, np.zeros(4), np.array([3.0, 0.0]),
                                           cont.params)[1], 21.6 * 0.5)


def test_actuator_block_matches_plant_stage():
    # the actuator block and the plant's own limits share ActuatorStage
    lim = ActuatorLimits(2, umax=[1.0, 2.0], rate=20.0)
    act = create_actuator_iosystem(2, limits=lim, faults=[StuckAt(1, 0.0, 0.3)], dt=DT)
    out = act.outfcn(0.0, np.zeros(2), np.array([5.0, -5.0]), act.params)
    np.testing.assert_allclose(out, [0.2, -0.2, 0.2, 0.3])    # ua, delivered
    X = np.zeros((2, 3))
    Z = np.array([[5.0, 0.1, -1.0], [-5.0, 0.0, 0.1]])
    np.testing.assert_allclose(act.outfcn(0.0, X, Z, act.params)[:2], lim.apply(
        Z, uprev=X, dt=DT))


def test_limit_aware_observer_is_unbiased_under_saturation(robot_gains):
    # constant fault 1.5 from 2 s; |u| <= 1 saturates the actuator part of
    # the time.  The reference is the unsaturated loop, whose estimate
    # converges to the true 1.5 (learning law with K1 = I: unbiased for a
    # constant fault).  With the applied input the estimate stays unbiased;
    # fed the commanded input it is not (the test can fail).
    robot, gains = robot_gains
    T, Yfree = _run(_robot_loop(robot, gains, None, False), 30.0)
    T, Yaware = _run(_robot_loop(robot, gains, 1.0, True), 30.0)
    T, Ynaive = _run(_robot_loop(robot, gains, 1.0, False), 30.0)
    late = T >= 20.0
    sat = np.mean(np.abs(Yaware[3, late]) > 1.0)
    assert sat > 0.1                                  # the input saturates
    np.testing.assert_allclose(Yfree[1, late].mean(), 1.5, atol=1e-9)
    np.testing.assert_allclose(Yaware[1, late], 1.5, atol=1e-6)
    assert abs(Ynaive[1, late].mean() - 1.5) > 1e-2
    assert np.all(np.abs(Yaware[4]) <= 1.0)


def test_batch_matches_interconnect_for_a_saturating_loop(robot_gains):
    # the same block functions on a runs axis: R identical runs of the
    # saturating loop equal python-control's own stepping of one run
    robot, gains = robot_gains
    sys = _robot_loop(robot, gains, 1.0, True,
                      fault=Step(1.0, 1.5))
    T = np.arange(301) * DT
    resp = ct.input_output_response(sys, T)
    _, Yb = _run(sys, 3.0, runs=3)
    for r in range(3):
        np.testing.assert_allclose(Yb[:, :, r], resp.outputs, rtol=1e-10, atol=1e-12)
