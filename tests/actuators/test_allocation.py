import warnings

import numpy as np
import pytest
from scipy.optimize import lsq_linear

from ncsftc_control.actuators import ActuatorLimits
from ncsftc_control.actuators.allocation import (
    allocation_qp_terms,
    create_allocation_iosystem,
    pinv_allocation,
    solve_box_qp,
)
from ncsftc_control.actuators.vehicle import hovercraft, thruster_matrix


def _random_problem(rng, m, nv, R):
    B = rng.standard_normal((nv, m))
    W2 = np.eye(nv)
    v = rng.standard_normal((nv, R)) * 3
    khat = rng.uniform(0, 0.8, (m, R))
    uprev = rng.uniform(-0.5, 0.5, (m, R))
    lo = -rng.uniform(0.2, 1.0, (m, R))
    hi = rng.uniform(0.2, 1.0, (m, R))
    return B, W2, v, khat, uprev, lo, hi


def _bvls_reference(B, v, khat, uprev, eps, lo, hi):
    # the QP is the bounded least-squares problem
    # min |[Be; sqrt(eps) I] u - [v; sqrt(eps) uprev]|^2, lo <= u <= hi,
    # solved by scipy's BVLS (an independent exact method)
    m = B.shape[1]
    A = np.vstack([B * (1 - khat), np.sqrt(eps) * np.eye(m)])
    b = np.concatenate([v, np.sqrt(eps) * uprev])
    return lsq_linear(A, b, bounds=(lo, hi), method='bvls', tol=1e-14).x


@pytest.mark.parametrize('m,nv', [(1, 1), (2, 1), (3, 2), (4, 3), (6, 3)])
def test_box_qp_exact_matches_bvls(m, nv):
    rng = np.random.default_rng(100 + m)
    R, eps = 40, 1e-2
    B, W2, v, khat, uprev, lo, hi = _random_problem(rng, m, nv, R)
    H, c = allocation_qp_terms(B, W2, v, khat, uprev, eps)
    u, info = solve_box_qp(H, c, lo.T, hi.T)
    for r in range(R):
        ref = _bvls_reference(B, v[:, r], khat[:, r], uprev[:, r], eps,
                              lo[:, r], hi[:, r])
        np.testing.assert_allclose(u[r], ref, atol=1e-9)
    assert np.all(u >= lo.T - 1e-12) and np.all(u <= hi.T + 1e-12)


def test_box_qp_enumeration_fallback_is_exact():
    # max_iter=0: no active-set step, every constrained run goes to enumeration
    rng = np.random.default_rng(7)
    B, W2, v, khat, uprev, lo, hi = _random_problem(rng, 3, 2, 30)
    H, c = allocation_qp_terms(B, W2, v, khat, uprev, 1e-2)
    u, info = solve_box_qp(H, c, lo.T, hi.T, max_iter=0)
    assert info['enumerated'] > 0
    for r in range(30):
        ref = _bvls_reference(B, v[:, r], khat[:, r], uprev[:, r], 1e-2,
                              lo[:, r], hi[:, r])
        np.testing.assert_allclose(u[r], ref, atol=1e-9)


@pytest.mark.parametrize('m,nv', [(2, 1), (4, 3), (5, 3), (8, 4)])
def test_batched_block_matches_osqp(m, nv):
    # the block's two paths: OSQP (one run) and the exact batched method
    rng = np.random.default_rng(200 + m)
    R = 25
    B = rng.standard_normal((nv, m))
    lim = ActuatorLimits(m, umax=rng.uniform(0.3, 1.0, m), rate=5.0)
    dt = 0.05
    alloc = create_allocation_iosystem(B, limits=lim, eps=1e-2, dt=dt,
                                       effectiveness='input')
    params = alloc.params
    x = rng.uniform(-0.3, 0.3, (m, R))
    u = np.vstack([rng.standard_normal((m, R)) * 2, rng.uniform(0, 0.7, (m, R))])
    batched = alloc.updfcn(0.0, x, u, params)
    assert batched.shape == (m, R)
    for r in range(R):
        one = alloc.updfcn(0.0, x[:, r].copy(), u[:, r].copy(), params)
        # OSQP's tolerance: eps_abs = eps_rel = 1e-8 (residuals), so 1e-6 on u
        np.testing.assert_allclose(one, batched[:, r], atol=1e-6)
    assert alloc.allocation_stats.solves == R
    assert alloc.allocation_stats.fallbacks == 0
    # limits respected: magnitude and the rate window around uprev
    assert np.all(np.abs(batched) <= lim.umax[:, None] + 1e-12)
    assert np.all(np.abs(batched - x) <= 5.0 * dt + 1e-12)


def test_single_actuator_is_saturation():
    # m = 1, eps = 0: min (b u - b unom)^2 over [-1, 1] is sat(unom)
    lim = ActuatorLimits(1, umax=1.0)
    for dt in (None, 0.1):
        alloc = create_allocation_iosystem([[2.5]], limits=lim, eps=0.0, dt=dt)
        for unom in (-3.0, -0.4, 0.0, 0.7, 1.0, 5.0):
            x = np.zeros(1) if dt else np.zeros(0)
            out = alloc.outfcn(0.0, x, np.array([unom]), alloc.params)
            np.testing.assert_allclose(out, [np.clip(unom, -1, 1)], atol=1e-7)
        batch = alloc.outfcn(0.0, np.zeros((1, 6)) if dt else np.zeros((0, 6)),
                             np.linspace(-3, 3, 6)[None, :], alloc.params)
        np.testing.assert_allclose(batch[0], np.clip(np.linspace(-3, 3, 6), -1, 1),
                                   atol=1e-12)


def test_redistribution_after_loss_of_effectiveness():
    # hovercraft thrusters: a 60 % loss on thruster 0 is absorbed exactly when
    # the other thrusters have room: T diag(1 - k) u = T unom
    T = thruster_matrix()
    lim = ActuatorLimits(4, umax=1.5)
    alloc = create_allocation_iosystem(T, limits=lim, eps=1e-8, dt=None,
                                       effectiveness='input')
    unom = np.array([0.5, 0.3, -0.2, 0.1])
    k = np.array([0.6, 0, 0, 0])
    u = alloc.outfcn(0.0, np.zeros(0), np.concatenate([unom, k]), alloc.params)
    np.testing.assert_allclose(T @ ((1 - k) * u), T @ unom, atol=1e-6)
    # the pseudo-inverse of the faulty matrix does the same when unsaturated
    up = pinv_allocation(T, T @ unom, k, -1.5 * np.ones(4), 1.5 * np.ones(4))
    np.testing.assert_allclose(T @ ((1 - k) * up), T @ unom, atol=1e-12)


def test_subtract_loe_removes_the_compensated_part():
    # v = B (unom - diag(khat) uprev): with unom = ud + diag(k) uprev (what an
    # additive compensation of the loss adds), the allocation aims at B ud
    T = thruster_matrix()
    alloc = create_allocation_iosystem(T, eps=1e-9, dt=0.01, subtract_loe=True,
                                       effectiveness='input')
    ud = np.array([0.2, 0.1, -0.1, 0.3])
    k = np.array([0.0, 0.6, 0.0, 0.0])
    uprev = np.array([0.3, 0.4, 0.0, 0.1])
    unom = ud + k * uprev
    u = alloc.outfcn(0.0, uprev, np.concatenate([unom, k]), alloc.params)
    np.testing.assert_allclose(T @ ((1 - k) * u), T @ ud, atol=1e-6)


def test_osqp_failure_falls_back_and_is_counted():
    rng = np.random.default_rng(3)
    B = rng.standard_normal((3, 4))
    lim = ActuatorLimits(4, umax=0.5)
    alloc = create_allocation_iosystem(
        B, limits=lim, eps=1e-2, dt=0.01,
        solver_options={'max_iter': 1, 'polish': False, 'eps_abs': 1e-12,
                        'eps_rel': 1e-12})
    with pytest.warns(RuntimeWarning, match="OSQP did not reach its tolerance"):
        out = alloc.outfcn(0.0, np.zeros(4), np.array([3.0, -2.0, 1.0, 0.5]),
                           alloc.params)
    ref = pinv_allocation(B, B @ np.array([3.0, -2.0, 1.0, 0.5]), np.zeros(4),
                          np.maximum(-0.5, -np.inf), 0.5 * np.ones(4))
    np.testing.assert_allclose(out, ref, atol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter('error')       # warns once only
        alloc.outfcn(0.1, np.zeros(4), np.array([2.0, -2.0, 1.0, 0.5]),
                     alloc.params)
    assert alloc.allocation_stats.fallbacks == 2
    assert alloc.allocation_stats.as_dict()['statuses']


def test_model_and_labels():
    model = hovercraft()
    alloc = create_allocation_iosystem(model, dt=0.01, effectiveness='input')
    assert alloc.input_labels == [f'unom[{k}]' for k in range(4)] + [
        f'khat[{k}]' for k in range(4)]
    assert alloc.output_labels == [f'u[{k}]' for k in range(4)]
    assert alloc.state_labels == [f'uprev[{k}]' for k in range(4)]
    assert alloc._ncs_feedthrough == list(range(8))
    named = create_allocation_iosystem(model, outputs='ucmd[{i}]', name='qp')
    assert named.output_labels[3] == 'ucmd[3]' and named.name == 'qp'
    np.testing.assert_array_equal(alloc.effectiveness_matrix, model.B)


def test_errors():
    T = thruster_matrix()
    with pytest.raises(ValueError, match="rate limits need a sampled"):
        create_allocation_iosystem(T, limits=ActuatorLimits(4, rate=1.0))
    with pytest.raises(ValueError, match="method must be 'qp' or 'pinv'"):
        create_allocation_iosystem(T, method='lsq')
    with pytest.raises(ValueError, match="eps must be > 0 when W B is rank"):
        create_allocation_iosystem(T, eps=0.0)
    with pytest.raises(TypeError, match="limits must be an ActuatorLimits"):
        create_allocation_iosystem(T, limits=1.5)
    with pytest.raises(ValueError, match="limits must be for 4 inputs"):
        create_allocation_iosystem(T, limits=ActuatorLimits(3))
    with pytest.raises(ValueError, match="effectiveness must be None or 'input'"):
        create_allocation_iosystem(T, effectiveness='fhat')
    with pytest.raises(ValueError, match="subtract_loe needs the previous"):
        create_allocation_iosystem(T, subtract_loe=True)
    with pytest.raises(TypeError, match="unrecognized keywords: foo"):
        create_allocation_iosystem(T, foo=1)
    with pytest.raises(ValueError, match="lo must be <= hi"):
        solve_box_qp(np.eye(2)[None], np.zeros((1, 2)), np.ones((1, 2)),
                     np.zeros((1, 2)))


def test_batched_loop_matches_osqp_loop():
    # the hovercraft loop with QP allocation: R runs through the exact batched
    # method equal one run through OSQP to OSQP's tolerance (eps 1e-8)
    from ncsftc_control.studies.actuator_study import hovercraft_loop, simulate_loop
    sys = hovercraft_loop('qp', effectiveness='true')
    _, Y1 = simulate_loop(sys, 0.5)
    _, YR = simulate_loop(sys, 0.5, runs=2)
    for r in range(2):
        np.testing.assert_allclose(YR[..., r], Y1, atol=1e-5)
    assert sys.allocation.allocation_stats.fallbacks == 0


def test_run_time_parameters():
    # alloc_khat as a parameter: the same as the khat input
    T = thruster_matrix()
    k = np.array([0.6, 0.0, 0.0, 0.0])
    by_param = create_allocation_iosystem(T, eps=1e-8, params={'alloc_khat': k})
    by_input = create_allocation_iosystem(T, eps=1e-8, effectiveness='input')
    unom = np.array([0.5, 0.3, -0.2, 0.1])
    np.testing.assert_allclose(
        by_param.outfcn(0.0, np.zeros(0), unom, by_param.params),
        by_input.outfcn(0.0, np.zeros(0), np.concatenate([unom, k]), by_input.params),
        atol=1e-6)
    with pytest.raises(ValueError, match="has no run-time parameter 'alloc_kaht'"):
        create_allocation_iosystem(T, params={'alloc_kaht': k})
    with pytest.raises(ValueError, match=r"alloc_khat.*length 4"):
        create_allocation_iosystem(T, params={'alloc_khat': [0.1, 0.2]})
