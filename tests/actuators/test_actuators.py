import numpy as np
import pytest

from ncsftc_control.actuators import (
    ActuatorFaultSet,
    ActuatorLimits,
    Float,
    LockInPlace,
    LossOfEffectiveness,
    StuckAt,
    create_effectiveness_estimator_iosystem,
    estimate_effectiveness,
)
from ncsftc_control.actuators.vehicle import hovercraft, thruster_matrix
from ncsftc_control.blocks.faults import Step


def test_limits_magnitude_and_rate():
    lim = ActuatorLimits(3, umin=[-1, 0, -2], umax=[1, 2, 2], rate=[10, 1, np.inf])
    u = np.array([5.0, -1.0, 1.5])
    # hand: magnitude clip -> [1, 0, 1.5]
    np.testing.assert_array_equal(lim.apply(u), [1.0, 0.0, 1.5])
    # rate window around uprev = [0, 1, 0] with dt = 0.1: [-1, 1], [0.9, 1.1], any
    np.testing.assert_allclose(lim.apply(u, uprev=np.array([0, 1.0, 0]), dt=0.1),
                               [1.0, 0.9, 1.5])
    # runs axis: each column limited the same way
    U = np.stack([u, -u, 0 * u], axis=1)
    np.testing.assert_array_equal(lim.apply(U), np.stack(
        [lim.apply(U[:, r]) for r in range(3)], axis=1))
    assert lim.has_rate and lim.has_magnitude
    np.testing.assert_allclose(lim.usage(np.array([[0.5, -1.0], [1.0, 0.0], [0.0, 0.0]])),
                               [1.0, 0.5, 0.0])
    sym = ActuatorLimits(2, umax=[1.0, 3.0])
    np.testing.assert_array_equal(sym.umin, [-1.0, -3.0])


def test_limit_errors():
    with pytest.raises(ValueError, match="umin must be <= umax"):
        ActuatorLimits(2, umin=1.0, umax=0.0)
    with pytest.raises(ValueError, match=r"rate must be > 0"):
        ActuatorLimits(2, rate=[1.0, 0.0])
    with pytest.raises(ValueError, match=r"umax must be a scalar or have shape \(2,\)"):
        ActuatorLimits(2, umax=[1.0, 2.0, 3.0])


def test_fault_types_deliver():
    ua = np.array([2.0, -1.0, 0.5, 3.0])
    held = np.array([0.0, 0.0, 0.0, 0.7])
    fs = ActuatorFaultSet(4, [LossOfEffectiveness(0, 10, 0.6), StuckAt(1, 10, 0.25),
                              Float(2, 10), LockInPlace(3, 10)])
    np.testing.assert_array_equal(fs.deliver(5.0, ua, held), ua)   # before onset
    # hand: 0.4 * 2, stuck 0.25, float 0, held 0.7
    np.testing.assert_allclose(fs.deliver(10.0, ua, held), [0.8, 0.25, 0.0, 0.7])
    # many runs at once
    U = np.stack([ua, 2 * ua], axis=1)
    Hd = np.stack([held, held], axis=1)
    np.testing.assert_allclose(fs.deliver(11.0, U, Hd)[:, 1], [1.6, 0.25, 0.0, 0.7])
    # a time-varying loss profile: k(t) = 0.3 from 12 s
    loe = ActuatorFaultSet(1, [LossOfEffectiveness(0, 0.0, Step(12.0, 0.3))])
    assert loe.deliver(11.0, np.array([1.0]), np.zeros(1))[0] == 1.0
    np.testing.assert_allclose(loe.deliver(12.0, np.array([1.0]), np.zeros(1)), [0.7])
    assert fs.needs_memory and not loe.needs_memory
    assert fs.change_times == (10.0,)


def test_lock_in_place_memory():
    # the memory follows the input until the onset, then freezes
    fs = ActuatorFaultSet(2, [LockInPlace(1, 0.25)])
    held = np.zeros(2)
    dt = 0.1
    for k in range(6):
        t = k * dt
        ua = np.array([k, 10.0 + k])
        held = fs.update_memory(t, ua, held, dt)
    # at t = 0.2 the memory took ua = 12 (k = 2); at t = 0.3 >= 0.25 it froze
    np.testing.assert_allclose(held, [5.0, 12.0])
    np.testing.assert_allclose(fs.deliver(0.5, np.array([5.0, 15.0]), held), [5.0, 12.0])


def test_fault_errors():
    with pytest.raises(ValueError, match="k must be in"):
        LossOfEffectiveness(0, 1.0, 1.5)
    with pytest.raises(TypeError, match="k must be a number or a FaultProfile"):
        LossOfEffectiveness(0, 1.0, 'big')
    with pytest.raises(ValueError, match=r"faults\[0\].actuator must be < m = 2"):
        ActuatorFaultSet(2, [Float(3, 1.0)])
    with pytest.raises(TypeError, match=r"faults\[0\] must be an ActuatorFault"):
        ActuatorFaultSet(2, [Step(1.0, 2.0)])


def test_effectiveness_single_sample_by_hand():
    # B = E = I: fhat = -k * ua  =>  k = -fhat / ua: k0 = 0.6/1, k1 = 0.5/2
    est = estimate_effectiveness([-0.6, -1.0], [1.0, 2.0], np.eye(2), np.eye(2),
                                 offset=False)
    np.testing.assert_allclose(est['k'], [0.6, 0.5], atol=1e-12)
    assert est['residual'] < 1e-12


def test_effectiveness_over_actuated_record():
    # hovercraft: 60 % loss on thruster 0 and thruster 2 stuck at 0.3 N.
    # The additive equivalent (module table) is E f = B (a - ua) with
    # a = deliver(ua); the regression recovers k = [0.6, 0, 1, 0] and the
    # offset T[:, 2] * 0.3 (the stuck thrust, a generalised force)
    model = hovercraft()
    T = thruster_matrix()
    rng = np.random.default_rng(5)
    fs = ActuatorFaultSet(4, [LossOfEffectiveness(0, 0, 0.6), StuckAt(2, 0, 0.3)])
    ua = rng.uniform(-1, 1, (60, 4))
    a = np.array([fs.deliver(1.0, u, np.zeros(4)) for u in ua])
    fhat = (a - ua) @ T.T                   # E f = B (a - ua), B = E T
    est = estimate_effectiveness(fhat, ua, model.B, model.E)
    np.testing.assert_allclose(est['k'], [0.6, 0.0, 1.0, 0.0], atol=1e-9)
    np.testing.assert_allclose(est['offset'], 0.3 * T[:, 2], atol=1e-9)


def test_effectiveness_estimator_block_matches_batch_lsq():
    # forgetting = 1 and a tiny regularisation: the recursion is the
    # least-squares solution of the whole record (estimate_effectiveness)
    model = hovercraft()
    T = thruster_matrix()
    rng = np.random.default_rng(9)
    N = 80
    ua = rng.uniform(-1, 1, (N, 4))
    k_true = np.array([0.3, 0.1, 0.2, 0.5])     # interior: no bound active
    fhat = (-(k_true * ua)) @ T.T + rng.normal(0, 1e-3, (N, 3))
    blk = create_effectiveness_estimator_iosystem(model, forgetting=1.0,
                                                  regularization=1e-12, dt=0.01)
    x = np.zeros(blk.nstates)
    X = np.zeros((blk.nstates, 2))
    for k in range(N):
        u = np.concatenate([fhat[k], ua[k]])
        x = blk.updfcn(k * 0.01, x, u, {})
        X = blk.updfcn(k * 0.01, X, np.stack([u, u], axis=1), {})
    khat = blk.outfcn(0.0, x, np.zeros(7), {})
    ref = estimate_effectiveness(fhat, ua, model.B, model.E)['k']
    np.testing.assert_allclose(khat, ref, atol=1e-6)
    np.testing.assert_allclose(khat, k_true, atol=1e-2)
    np.testing.assert_allclose(blk.outfcn(0.0, X, np.zeros((7, 2)), {})[:, 1], khat,
                               atol=1e-10)
    with pytest.raises(ValueError, match="forgetting must be in"):
        create_effectiveness_estimator_iosystem(model, forgetting=1.5)
    with pytest.raises(ValueError, match="dt must be a positive sample time"):
        create_effectiveness_estimator_iosystem(model, dt=0)


def test_isolating_estimator_finds_the_faulty_actuators():
    # synthetic exact fault estimates (E f = B (a - ua)) of a 60 % loss on
    # thruster 1 and thruster 3 stuck at 0.2 N: the best hypothesis of at most
    # two actuators is {1, 3} with k = [0, 0.6, 0, 1]
    from ncsftc_control.actuators import create_isolating_estimator_iosystem
    model = hovercraft()
    T = thruster_matrix()
    rng = np.random.default_rng(11)
    fs = ActuatorFaultSet(4, [LossOfEffectiveness(1, 0, 0.6), StuckAt(3, 0, 0.2)])
    blk = create_isolating_estimator_iosystem(model, forgetting=1.0, dt=0.01)
    assert len(blk.hypotheses) == 4 + 6
    x = np.zeros(blk.nstates)
    X = np.zeros((blk.nstates, 2))
    for _ in range(200):
        ua = rng.uniform(-1, 1, 4)
        fhat = (fs.deliver(1.0, ua, np.zeros(4)) - ua) @ T.T
        u = np.concatenate([fhat, ua])
        x = blk.updfcn(0.0, x, u, {})
        X = blk.updfcn(0.0, X, np.stack([u, u], axis=1), {})
    np.testing.assert_allclose(blk.outfcn(0.0, x, np.zeros(7), {}), [0, 0.6, 0, 1.0],
                               atol=1e-4)
    np.testing.assert_allclose(blk.outfcn(0.0, X, np.zeros((7, 2)), {})[:, 0],
                               blk.outfcn(0.0, x, np.zeros(7), {}), atol=1e-10)
    # no fault: the empty hypothesis, zero loss
    blk0 = create_isolating_estimator_iosystem(model, dt=0.01)
    x0 = np.zeros(blk0.nstates)
    for _ in range(50):
        x0 = blk0.updfcn(0.0, x0, np.concatenate([np.zeros(3), rng.uniform(-1, 1, 4)]), {})
    np.testing.assert_array_equal(blk0.outfcn(0.0, x0, np.zeros(7), {}), np.zeros(4))
