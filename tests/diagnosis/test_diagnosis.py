"""Tests of ncsftc_control.diagnosis: residuals, evaluation, decision, thresholds, studies.

Every expected number is derived independently of the code under test; where
it comes from is said next to it.

Hand-derived loop used below (one channel of the diagonal plant, with the
observer gain on the plant row only and the learning rate Gamma):

    plant     x' = -a x + b z + e f + d,   ym = x + v
    observer  xh' = -a xh + b zh + e Z + L1 (ym - xh),   Z' = Gamma (ym - xh)

With ex = x - xh the error obeys ex' = -(a + L1) ex + e (f - Z) + d - L1 v and
Z' = Gamma (ex + v), so with D(s) = s^2 + (a + L1) s + e Gamma:

    Z/f = e Gamma / D,   Z/d = Gamma / D,   Z/v = Gamma (s + a) / D,
    eps/f = e s / D      (eps = ym - xh = ex + v)

DC gains 1, 1/e, a/e and 0; |eps/f| peaks at s = j sqrt(e Gamma) with value
e / (a + L1); |Z/f| peaks at 1/(2 zeta sqrt(1 - zeta^2)) for zeta < 1/sqrt(2)
(zeta = (a + L1) / (2 sqrt(e Gamma))), else 1.  The controller and the delay
filter do not enter (separation, and the filter state's error decays on its
own when its observer row is zero).
"""
import json
import sys
from pathlib import Path

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.design import fault_matching_gain, place_state_feedback
from ncsftc_control.design.checks import fault_dc_gain
from ncsftc_control.diagnosis import (
    Decision,
    Diagnoser,
    FilterEvaluator,
    RMSEvaluator,
    analytic_threshold,
    calibrate_threshold,
    create_decision_iosystem,
    create_evaluator_iosystem,
    create_residual_iosystem,
    diagnosis_study,
    fault_signature,
    plot_detection_time,
    plot_roc,
)
from ncsftc_control.diagnosis.decision import decide, held_statistic, isolate
from ncsftc_control.diagnosis.evaluation import evaluate
from ncsftc_control.diagnosis.residuals import hinf_norm
from ncsftc_control.diagnosis.statistics import _block_quantile, rate_per_hour, wilson_interval
from ncsftc_control.diagnosis.thresholds import peak_to_peak_gain
from ncsftc_control.loop.batch import simulate_batch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/plants.py
from plants import two_pendulums  # noqa: E402

TAU1 = 0.01


def hand_gains(model, L1, Gam):
    """LoopGains with a diagonal observer: L on the plant rows, Gamma diagonal."""
    nb, p, l = model.n + model.m, model.p, model.l
    L = np.zeros((nb, p))
    L[np.arange(len(L1)), np.arange(len(L1))] = L1
    Gamma = np.zeros((l, p))
    for j, g in enumerate(Gam):
        Gamma[j, min(j, p - 1)] = g
    L2 = place_state_feedback(model, -np.arange(2.0, 2.0 + nb))
    return nc.LoopGains(L=L, K1=np.eye(l), K2=TAU1 * Gamma, tau1=TAU1, L2=L2,
                        L3=fault_matching_gain(model, L2),
                        D=np.zeros((model.m, p)),
                        feedforward=np.zeros((model.m, 2)),
                        S=np.array([[0.0, 1.0], [-1.0, 0.0]]),
                        Q=np.eye(p, 2))


def channel_tfs(a, e, L1, Gam):
    """The hand-derived transfer functions of the header, as callables of s."""
    def D(s):
        return s * s + (a + L1) * s + e * Gam
    return {'Z/f': lambda s: e * Gam / D(s), 'Z/d': lambda s: Gam / D(s),
            'Z/v': lambda s: Gam * (s + a) / D(s),
            'eps/f': lambda s: e * s / D(s)}


W = np.concatenate([[0.0], np.logspace(-3, 3, 40001)])


# ------------------------------------------------------------ signature
A_DIAG, B_DIAG, E_DIAG = np.array([1.0, 2.0]), np.array([1.0, 1.0]), \
    np.array([2.0, 0.5])
L1_DIAG, GAM_DIAG = np.array([0.5, 3.0]), np.array([20.0, 8.0])


@pytest.fixture(scope='module')
def diagonal():
    model = nc.NCSModel(A=np.diag(-A_DIAG), B=np.diag(B_DIAG), C=np.eye(2),
                        E=np.diag(E_DIAG), lam=3.0)
    return model, hand_gains(model, L1_DIAG, GAM_DIAG)


def test_signature_diagonal_plant_matches_hand_derivation(diagonal):
    model, gains = diagonal
    sig = fault_signature(model, gains, residuals='both')
    assert sig.residuals == ['fhat[0]', 'fhat[1]', 'eps[0]', 'eps[1]']
    assert sig.exogenous == ['d[0]', 'd[1]', 'v[0]', 'v[1]']
    for i in range(2):
        a, e, L1, G = A_DIAG[i], E_DIAG[i], L1_DIAG[i], GAM_DIAG[i]
        tf = channel_tfs(a, e, L1, G)
        zeta = (a + L1) / (2 * np.sqrt(e * G))
        peak_zf = 1 / (2 * zeta * np.sqrt(1 - zeta ** 2)) if zeta < 2 ** -0.5 \
            else 1.0
        np.testing.assert_allclose(sig.dc_gain[i, i], 1.0, atol=1e-9)
        np.testing.assert_allclose(sig.peak_gain[i, i], peak_zf, rtol=1e-6)
        np.testing.assert_allclose(sig.dc_gain[2 + i, i], 0.0, atol=1e-9)
        np.testing.assert_allclose(sig.peak_gain[2 + i, i], e / (a + L1),
                                   rtol=1e-6)
        np.testing.assert_allclose(sig.dc_gain_w[i, i], 1 / e, rtol=1e-7)
        np.testing.assert_allclose(sig.dc_gain_w[i, 2 + i], a / e, rtol=1e-7)
        np.testing.assert_allclose(
            sig.peak_gain_w[i, 2 + i], np.abs(tf['Z/v'](1j * W)).max(),
            rtol=1e-5)
        # the other channel's fault, disturbance and noise do not reach it
        k = 1 - i
        assert sig.peak_gain[i, k] < 1e-9 and sig.peak_gain_w[i, k] < 1e-9
    # channel 0 is underdamped (zeta = 0.12): a genuine resonance peak
    assert sig.peak_gain[0, 0] > 4
    np.testing.assert_array_equal(sig.structure, [[1, 0], [0, 1], [1, 0],
                                                  [0, 1]])
    np.testing.assert_array_equal(sig.structure_dc, [[1, 0], [0, 1], [0, 0],
                                                     [0, 0]])
    assert sig.weakly_isolable.all() and sig.strongly_isolable.all()
    assert sig.strongly_isolable_dc.all()


def test_fault_to_noise_gap_matches_hand_derivation(diagonal):
    model, gains = diagonal
    sig = fault_signature(model, gains)          # residuals fhat only
    # ||R_w||_inf: R_w is block diagonal, row i holds Z_i/d_i and Z_i/v_i
    rw = max(np.sqrt(np.abs(channel_tfs(A_DIAG[i], E_DIAG[i], L1_DIAG[i],
                                        GAM_DIAG[i])['Z/d'](1j * W)) ** 2
                     + np.abs(channel_tfs(A_DIAG[i], E_DIAG[i], L1_DIAG[i],
                                          GAM_DIAG[i])['Z/v'](1j * W)) ** 2
                     ).max() for i in range(2))
    expect = np.array([np.abs(channel_tfs(A_DIAG[j], E_DIAG[j], L1_DIAG[j],
                                          GAM_DIAG[j])['Z/f'](1j * W)).max()
                       for j in range(2)]) / rw
    np.testing.assert_allclose(sig.gap, expect, rtol=1e-4)
    # DC: R_f(0) = I, R_w(0) = [[1/e0, 0, a0/e0, 0], [0, 1/e1, 0, a1/e1]]
    rw0 = np.linalg.norm(np.array([[1 / E_DIAG[0], 0, A_DIAG[0] / E_DIAG[0], 0],
                                   [0, 1 / E_DIAG[1], 0, A_DIAG[1] / E_DIAG[1]]]),
                         2)
    np.testing.assert_allclose(sig.gap_dc, 1 / rw0, rtol=1e-7)


def test_signature_faults_in_the_same_row():
    # x' = -a x + b z + e (f0 + 2 f1): both faults enter the one state row.
    # Only Z0 learns (Gamma = [G, 0]), so fhat0 = Z0 estimates f0 + 2 f1 and
    # fhat1 stays 0: DC gains [[1, 2], [0, 0]]; fhat0/f1 = 2 e G / D(s).
    a, e, L1, G = 1.5, 1.0, 2.0, 9.0
    model = nc.NCSModel(A=[[-a]], B=[[1.0]], C=[[1.0]], E=[[e, 2 * e]],
                        lam=2.0)
    gains = hand_gains(model, [L1], [G, 0.0])
    sig = fault_signature(model, gains, residuals='both')
    np.testing.assert_allclose(sig.dc_gain, [[1, 2], [0, 0], [0, 0]],
                               atol=1e-9)
    peak = np.abs(channel_tfs(a, e, L1, G)['Z/f'](1j * W)).max()
    np.testing.assert_allclose(sig.peak_gain[0], [peak, 2 * peak], rtol=1e-5)
    np.testing.assert_allclose(sig.peak_gain[2], [e / (a + L1),
                                                  2 * e / (a + L1)], rtol=1e-6)
    np.testing.assert_array_equal(sig.structure, [[1, 1], [0, 0], [1, 1]])
    assert sig.detectable.all()
    assert not sig.weakly_isolable.any() and not sig.strongly_isolable.any()


def test_two_pendulums_isolable_at_dc_only():
    # E = B: each torque fault is estimated without bias (DC gains = I), but
    # the spring couples the transients, so the peak-gain structure is full.
    model = two_pendulums()
    gains = nc.design_pole_placement(model)
    sig = fault_signature(model, gains)
    np.testing.assert_allclose(sig.dc_gain, np.eye(2), atol=1e-8)
    assert sig.structure.all()
    assert not sig.weakly_isolable.any()
    assert sig.weakly_isolable_dc.all() and sig.strongly_isolable_dc.all()


def test_robot_signature_dc_gain_matches_the_learning_law_formula(robot,
                                                                  pp_gains):
    # design.checks.fault_dc_gain: Z_ss/f = (I - K1 + K2 G)^-1 K2 G, G = Cbar (L Cbar -
    # Abar)^-1 Ebar, an algebraic formula (1 for K1 = I); the signature gets it
    # from the linearised interconnected loop, continuous and sampled
    g = pp_gains
    ref = fault_dc_gain(robot, g.L, g.K1, g.K2, g.tau1)[0, 0]
    for dt in (0, 0.01):
        sig = fault_signature(robot, g, residuals='both', dt=dt)
        np.testing.assert_allclose(sig.dc_gain[0, 0], ref, rtol=1e-7)
        # eps is blind to a constant fault once the estimate has converged
        np.testing.assert_allclose(sig.dc_gain[1:, 0], 0.0, atol=1e-8)
        assert sig.detectable[0] and sig.strongly_isolable[0]


def test_hinf_norm_against_python_control_and_a_frequency_sweep():
    # square systems: control.system_norm; every system: the largest singular
    # value over a dense frequency grid (numpy svd) is a lower bound within
    # 0.1 % of it
    np.random.seed(7)        # control.rss draws from numpy's global state
    for n, p, m in [(3, 1, 1), (4, 2, 2), (5, 3, 1), (4, 1, 3)]:
        sys = ct.rss(n, p, m, strictly_proper=False)
        while np.max(sys.poles().real) > -0.05:
            sys = ct.rss(n, p, m, strictly_proper=False)
        A, B, C, D = sys.A, sys.B, sys.C, sys.D
        got = hinf_norm(A, B, C, D)
        if p == m:
            np.testing.assert_allclose(got, ct.system_norm(sys, p='inf'),
                                       rtol=1e-6)
        w = np.concatenate([[0], np.logspace(-3, 3, 6001)])
        sv = max(np.linalg.svd(C @ np.linalg.solve(1j * wk * np.eye(n) - A, B)
                               + D, compute_uv=False)[0] for wk in w)
        assert sv <= got * (1 + 1e-8) and got <= sv * (1 + 1e-3)


def test_residual_block_is_ym_minus_cbar_xhat(robot):
    res = create_residual_iosystem(robot)
    ym, xh = np.array([1.0, 2.0]), np.arange(5.0)
    # Cbar = [C, 0] = [[1,0,0,0,0],[0,1,0,0,0]]: eps = ym - xh[:2]
    np.testing.assert_allclose(res.output(0, [], np.r_[ym, xh]), [1.0, 1.0])
    assert res.dt is None and res.input_labels[:2] == ['ym[0]', 'ym[1]']


# ------------------------------------------------------------ evaluators
def test_filter_evaluator_constant_input_sampled_and_continuous():
    ev = FilterEvaluator(alpha=0.5, beta=2.0, gamma=0.8)
    R, dt, N = 0.3, 0.1, 50
    theta = evaluate(np.full((1, N), -R), ev, dt)[0]
    k = np.arange(N)
    # re_k = R (1 - gamma^k) / (1 - gamma), theta_k = alpha R + beta re_k
    np.testing.assert_allclose(theta, 0.5 * R + 2.0 * R * (1 - 0.8 ** k) / 0.2,
                               rtol=1e-12)
    assert ev.gain(dt) == pytest.approx(0.5 + 2.0 / 0.2)
    blk = create_evaluator_iosystem(ev, dt=dt)
    resp = ct.input_output_response(blk, k * dt, np.full((1, N), -R))
    np.testing.assert_allclose(resp.outputs, theta, rtol=1e-12)
    # continuous: re' = -gamma re + |r|, re(t) = R/gamma (1 - exp(-gamma t))
    evc = FilterEvaluator(alpha=0.5, beta=2.0, gamma=1.5)
    blk = create_evaluator_iosystem(evc, dt=0)
    T = np.linspace(0, 4, 81)
    resp = ct.input_output_response(blk, T, np.full((1, T.size), R),
                                    solve_ivp_kwargs={'rtol': 1e-10,
                                                      'atol': 1e-12})
    np.testing.assert_allclose(
        resp.outputs, 0.5 * R + 2.0 * R / 1.5 * (1 - np.exp(-1.5 * T)),
        rtol=1e-7)


def test_rms_evaluator_sine_and_continuous_window():
    dt, A = 0.01, 0.7
    t = np.arange(600) * dt
    r = A * np.sin(2 * np.pi * t)                 # 1 Hz: 100 samples/period
    theta = evaluate(r[None], RMSEvaluator(window=1.0), dt)[0]
    # a window of whole periods of equally spaced samples: mean sin^2 = 1/2
    np.testing.assert_allclose(theta[99:], A / np.sqrt(2), rtol=1e-10)
    # before the window is full the missing samples count as zero
    np.testing.assert_allclose(theta[49], np.sqrt(np.sum(r[:50] ** 2) / 100),
                               rtol=1e-12)
    blk = create_evaluator_iosystem(RMSEvaluator(1.0), dt=dt)
    assert blk.nstates == 99
    resp = ct.input_output_response(blk, t, r[None])
    np.testing.assert_allclose(resp.outputs, theta, rtol=1e-12)
    # continuous exponential window, constant input R: m = R^2 (1 - e^{-t/T})
    blk = create_evaluator_iosystem(RMSEvaluator(0.5), dt=0)
    T = np.linspace(0, 3, 31)
    resp = ct.input_output_response(blk, T, np.full((1, T.size), 2.0),
                                    solve_ivp_kwargs={'rtol': 1e-10,
                                                      'atol': 1e-12})
    np.testing.assert_allclose(resp.outputs, 2.0 * np.sqrt(1 - np.exp(-T / 0.5)),
                               rtol=1e-6)


# ------------------------------------------------------------- decision
def test_decision_hold_latch_and_isolation_by_hand():
    tau = np.array([1.0, 1.0])
    th = np.zeros((2, 12))
    th[0, 2:4] = 2.0          # 2 samples above: shorter than the hold
    th[0, 6:10] = 2.0         # 4 samples above
    th[1, 7] = 5.0            # 1-sample blip on channel 1
    dt = 0.1
    # hold 0.2 s = 2 samples: alarm on the 3rd consecutive sample above (k=8)
    alarm, iso = decide(th, Decision(tau, hold=0.2), dt)
    np.testing.assert_array_equal(np.nonzero(alarm[0])[0], np.arange(8, 12))
    assert not alarm[1].any()
    np.testing.assert_array_equal(iso, [0] * 8 + [1] * 4)
    alarm, _ = decide(th, Decision(tau, hold=0.2, latch=False), dt)
    np.testing.assert_array_equal(np.nonzero(alarm[0])[0], [8, 9])
    # no hold: alarms at the first sample above; the blip makes the pattern
    # at k = 7 (a delay of 5 samples after the first alarm at k = 2)...
    alarm, iso = decide(th, Decision(tau, isolation_delay=0.5), dt)
    assert alarm[0, 2] and alarm[1, 7] and not alarm[1, 6]
    # ... [1, 1], which no single fault explains: -1 from then on
    np.testing.assert_array_equal(iso, [0] * 7 + [-1] * 5)
    # isolation of patterns against a signature by hand
    sig = np.array([[1, 1], [0, 1]], dtype=bool)
    np.testing.assert_array_equal(
        isolate(np.array([[0, 0], [1, 0], [1, 1], [0, 1]], dtype=bool), sig),
        [0, 1, 2, -1])


def test_decision_block_sampled_and_continuous():
    dt = 0.01
    dec = Decision([0.5], hold=0.05)
    T = np.arange(200) * dt
    U = np.where(T >= 1.0, 1.0, 0.0)[None]
    blk = create_decision_iosystem(dec, dt=dt)
    resp = ct.input_output_response(blk, T, U)
    # above from k = 100; hold 5 samples: alarm from k = 105
    first = int(np.argmax(resp.outputs[0] > 0.5))
    assert first == 105 and resp.outputs[0, 105:].min() == 1.0
    alarm, iso = decide(U, dec, dt)
    np.testing.assert_array_equal(resp.outputs[0], alarm[0])
    np.testing.assert_array_equal(resp.outputs[1], iso)
    # continuous: timer c' = 1 above, alarm once c >= hold (t = 1.05 s)
    blk = create_decision_iosystem(dec, dt=0)
    resp = ct.input_output_response(blk, T, U,
                                    solve_ivp_kwargs={'max_step': dt / 2})
    t_alarm = T[int(np.argmax(resp.outputs[0] > 0.5))]
    assert abs(t_alarm - 1.05) <= 2 * dt
    assert resp.outputs[0, -1] == 1.0 and resp.outputs[1, -1] == 1.0


def test_held_statistic_against_brute_force(rng):
    theta = rng.random((3, 2, 60))
    m = held_statistic(theta, 0.04, 0.01)          # H = 4 samples
    for k in range(60):
        ref = theta[..., k - 4:k + 1].min(axis=-1) if k >= 4 else -np.inf
        np.testing.assert_array_equal(m[..., k], ref)
    # first alarm of the decision block = first k with m_k > tau
    tau = 0.3
    alarm, _ = decide(theta, Decision([tau, tau], hold=0.04), 0.01)
    for r in range(3):
        for i in range(2):
            above = np.nonzero(m[r, i] > tau)[0]
            got = np.nonzero(alarm[r, i])[0]
            assert (got[0] if got.size else None) == \
                (above[0] if above.size else None)


def test_blocks_drop_into_the_standard_loop(robot, pp_gains):
    # evaluator and decision connect to the loop's fhat[0] by name; the first
    # alarm is the first sample at which |fhat| > tau (fhat from the batch
    # engine, which equals the interconnect path to rounding)
    dt, tau = 0.01, 0.2
    step = nc.Step(1.0, 0.5)
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains, dt=dt, fault=step,
                                   outputs=['fhat[0]'])
    loop = ct.interconnect(
        [clsys, create_evaluator_iosystem(dt=dt),
         create_decision_iosystem(Decision(tau), dt=dt)],
        inplist=[], outlist=['fhat[0]', 'alarm[0]', 'isolated'],
        check_unused=False)
    T = np.arange(201) * dt
    resp = ct.input_output_response(loop, T, 0, 0)
    ref = simulate_batch(robot, runs=1, scenario='case1', gains=pp_gains,
                         fault=step, duration=2.0, store=('fhat',),
                         metrics=False)
    k_ref = int(np.argmax(np.abs(ref.fhat[0, 0]) > tau))
    assert 100 < k_ref < 200
    np.testing.assert_array_equal(np.nonzero(resp.outputs[1])[0],
                                  np.arange(k_ref, T.size))
    assert resp.outputs[2, -1] == 1


# -------------------------------------------------- analytic thresholds
def test_peak_to_peak_gain_analytic():
    # first order k/(s + a): positive impulse response, L1 = k/a
    np.testing.assert_allclose(peak_to_peak_gain(ct.ss(-2.0, 1.0, 3.0, 0.5)),
                               [[0.5 + 1.5]], rtol=1e-6)
    # w/(s^2 + 2 sig s + sig^2 + w^2): h = e^{-sig t} sin(w t);
    # int |h| = w/(sig^2 + w^2) coth(pi sig / (2 w))
    sig, w = 0.3, 2.0
    sys = ct.tf2ss(ct.tf([w], [1, 2 * sig, sig ** 2 + w ** 2]))
    expect = w / (sig ** 2 + w ** 2) / np.tanh(np.pi * sig / (2 * w))
    np.testing.assert_allclose(peak_to_peak_gain(sys), [[expect]], rtol=1e-6)
    # sampled first order 1/(z - 0.5): sum 0.5^k = 2
    np.testing.assert_allclose(peak_to_peak_gain(ct.ss(0.5, 1.0, 1.0, 0, 1)),
                               [[2.0]], rtol=1e-9)
    with pytest.raises(ValueError, match='sys must be stable'):
        peak_to_peak_gain(ct.ss(1.0, 1.0, 1.0, 0))


def test_analytic_threshold_diagonal_plant(diagonal):
    model, gains = diagonal
    # Z_i/d_i = Gamma/D(s).  Channel 0 is underdamped: the impulse response
    # is Gamma/wd e^{-sig t} sin(wd t), so ||.||_1 = Gamma/(sig^2 + wd^2)
    # coth(pi sig/(2 wd)) = coth(...)/e.  Channel 1 is overdamped
    # (sig^2 = 6.25 > e Gamma = 4): a difference of two decaying exponentials,
    # positive, so ||.||_1 = its DC gain 1/e.
    ev = FilterEvaluator(alpha=1.0, beta=0.5, gamma=0.9)
    dbar = 0.2
    thr = analytic_threshold(model, gains, {'d': dbar}, evaluator=ev)
    sig = (A_DIAG[0] + L1_DIAG[0]) / 2
    wd = np.sqrt(E_DIAG[0] * GAM_DIAG[0] - sig ** 2)
    expect = [dbar / E_DIAG[0] / np.tanh(np.pi * sig / (2 * wd)),
              dbar / E_DIAG[1]]
    # continuous filter gain alpha + beta/gamma
    np.testing.assert_allclose(thr, (1 + 0.5 / 0.9) * np.array(expect),
                               rtol=1e-5)
    with pytest.raises(ValueError, match="bounds must be a dict with keys"):
        analytic_threshold(model, gains, {'w': 1.0})


# ------------------------------------------------------------- statistics
def test_wilson_interval_and_rates():
    # k = 0: upper bound z^2/(n + z^2) (the Wilson formula with p = 0)
    z = 1.959963984540054
    lo, hi = wilson_interval(0, 1000)
    assert lo == 0.0 and hi == pytest.approx(z * z / (1000 + z * z))
    # k = 5, n = 100: (0.0215, 0.1118), the textbook example (Newcombe 1998)
    np.testing.assert_allclose(wilson_interval(5, 100), (0.0215, 0.1118),
                               atol=5e-5)
    # a Poisson process of rate 0.01/h over 100-s runs
    p = 1 - np.exp(-0.01 * 100 / 3600)
    assert rate_per_hour(p, 100.0) == pytest.approx(0.01, rel=1e-12)
    with pytest.raises(ValueError, match='k must be <= n'):
        wilson_interval(3, 2)


def test_block_quantile_recovers_a_gumbel_tail():
    # Gumbel(0, 1): the 1 - 1e-4 quantile is -ln(-ln(1 - 1e-4)) = 9.2103
    x = np.random.default_rng(3).gumbel(0.0, 1.0, 20000)
    q, method, par = _block_quantile(x, 1e-4)
    assert method == 'gumbel' and abs(q - 9.2103) < 0.3
    # when at least 10 maxima lie above it, the empirical quantile is used
    q, method, _ = _block_quantile(x, 1e-2)
    assert method == 'empirical' and q == np.quantile(np.sort(x), 0.99)


# ------------------------------------------------------------ studies
def test_study_counts_match_a_direct_computation(pp_gains):
    robot = nc.single_link_robot()
    tau = 0.0705        # inside the fault-free range of |fhat| (0.069-0.072)
    st = diagnosis_study(robot, threshold=tau, gains=pp_gains, runs=6,
                         seed=3, faulty_runs=4, fault_sizes=(0.3,),
                         duration=30.0, onset=10.0, window=5.0,
                         chunk_size=4)
    # fault-free runs: seeds 3..8, |fhat| > tau anywhere is a false alarm
    ff = simulate_batch(robot, runs=6, seed=3, gains=pp_gains,
                        fault='nofault', duration=30.0, store=('fhat',),
                        metrics=False)
    k = int(np.sum(np.any(np.abs(ff.fhat[:, 0]) > tau, axis=-1)))
    assert st.false_alarm_runs == k and st.fault_free_runs == 6
    assert 0 < k < 6       # the threshold is chosen to give some, not all
    assert st.false_alarm_rate_per_hour == pytest.approx(
        -np.log(1 - k / 6) * 3600 / 30.0)
    # faulty runs: seeds 9..12, step 0.3 at 10 s
    fr = simulate_batch(robot, runs=4, seed=9, gains=pp_gains,
                        fault=nc.Step(10.0, 0.3), duration=15.0,
                        store=('fhat',), metrics=False)
    first = np.argmax(np.abs(fr.fhat[:, 0]) > tau, axis=-1) * 0.01
    case = st.faults[0]
    early = int(np.sum(first < 10.0))
    assert case['early_alarms'] == early
    hits = first[(first >= 10.0) & (first < 15.0)] - 10.0
    assert case['detection_probability'] == pytest.approx(hits.size / 4)
    if hits.size:
        np.testing.assert_allclose(case['detection_time_s']['p50'],
                                   np.median(hits), atol=1e-9)
    m = np.array(st.confusion['matrix'])
    assert m.shape == (2, 3) and m[0].sum() == 6 and m[1].sum() == 4


def test_calibration_empirical_quantile_matches_direct(pp_gains):
    robot = nc.single_link_robot()
    # 4 runs x 15 blocks of 2 s; far = 360/h gives p_block = 1 - e^{-0.2}
    # = 0.181 for the one residual: 60 * 0.181 >= 10 maxima above it, so the
    # empirical quantile of the block maxima of |fhat| is used
    res = calibrate_threshold(robot, gains=pp_gains, far_per_hour=360.0,
                              runs=4, seed=1, duration=30.0, block_s=2.0,
                              bootstrap=5, chunk_size=2)
    ff = simulate_batch(robot, runs=4, seed=1, gains=pp_gains,
                        fault='nofault', duration=30.0, store=('fhat',),
                        metrics=False)
    a = np.abs(ff.fhat[:, 0, :3000]).reshape(4, 15, 200).max(axis=-1)
    p_block = 1 - np.exp(-0.2)
    assert res.method == ['empirical']
    np.testing.assert_allclose(res.threshold, np.quantile(a.ravel(),
                                                          1 - p_block))
    assert res.ci95[0, 0] <= res.ci95[0, 1]


def test_isolation_two_pendulums_small():
    model = two_pendulums()
    gains = nc.design_pole_placement(model)
    st = diagnosis_study(model, threshold=[0.05, 0.1], gains=gains, runs=2,
                         faulty_runs=3, fault_sizes=(0.5,), duration=20.0,
                         onset=5.0, window=5.0,
                         diagnoser=Diagnoser(isolation_delay=1.0))
    m = np.array(st.confusion['matrix'])
    # rows none, f[0], f[1]; a 0.5 N m step is ~5x either threshold
    np.testing.assert_array_equal(m[1:], [[0, 3, 0, 0], [0, 0, 3, 0]])
    import matplotlib.pyplot as plt
    plot_roc(st)
    plot_detection_time(st)
    plt.close('all')


def test_dask_cluster_gives_identical_results(pp_gains):
    distributed = pytest.importorskip('distributed')
    robot = nc.single_link_robot()
    kw = dict(gains=pp_gains, duration=10.0, chunk_size=2)
    loc_s = diagnosis_study(robot, threshold=0.05, runs=4, seed=5,
                            faulty_runs=3, onset=5.0, window=2.0, **kw)
    try:
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True,
            host='127.0.0.1', dashboard_address=None)
    except Exception:  # noqa: BLE001 - fall back to threads
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False,
            dashboard_address=None)
    with cluster:
        rem_s = diagnosis_study(robot, threshold=0.05, runs=4, seed=5,
                                faulty_runs=3, onset=5.0, window=2.0,
                                scheduler=cluster.scheduler_address, **kw)
    assert rem_s.engine != 'local'
    assert 0 < loc_s.false_alarm_runs     # the rates compared are not trivial
    a, b = rem_s.as_dict(), loc_s.as_dict()
    for key in ('wall_s', 'engine'):
        a.pop(key), b.pop(key)
    assert json.dumps(a, sort_keys=True, default=str) == \
        json.dumps(b, sort_keys=True, default=str)


# ------------------------------------------------------------ bad input
def test_bad_input_errors(robot, pp_gains):
    with pytest.raises(ValueError, match="residuals must be 'fhat', 'eps'"):
        fault_signature(robot, pp_gains, residuals='y')
    with pytest.raises(TypeError, match='gains must be a LoopGains'):
        fault_signature(robot, 'pp')
    with pytest.raises(ValueError, match='alpha and beta must not both be 0'):
        FilterEvaluator(0.0, 0.0)
    with pytest.raises(ValueError, match=r'gamma must be in \[0, 1\)'):
        create_evaluator_iosystem(FilterEvaluator(gamma=1.5), dt=0.1)
    with pytest.raises(ValueError, match='window must be a positive multiple'):
        evaluate(np.zeros((1, 5)), RMSEvaluator(0.015), 0.01)
    with pytest.raises(ValueError, match='threshold must be a positive number'):
        Decision([0.1, -1.0])
    with pytest.raises(ValueError, match=r'signature must have shape \(2, l\)'):
        Decision([0.1, 0.1], signature=[[1, 0, 0]])
    with pytest.raises(TypeError, match='decision must be a Decision'):
        create_decision_iosystem(0.1)
    with pytest.raises(ValueError, match=r'theta must have shape \(\.\.\., 1, N\)'):
        decide(np.zeros((2, 5)), Decision(0.1))
    with pytest.raises(ValueError, match='threshold must be a positive number or 1'):
        diagnosis_study(robot, threshold=[0.1, 0.2], gains=pp_gains, runs=1)
    with pytest.raises(ValueError, match='scenario must be one of'):
        calibrate_threshold(robot, gains=pp_gains, scenario='storm', runs=1)
    with pytest.raises(ValueError, match="tail must be 'gumbel' or 'gev'"):
        calibrate_threshold(robot, gains=pp_gains, tail='pareto', runs=1)
    with pytest.raises(TypeError, match='diagnoser must be a Diagnoser'):
        calibrate_threshold(robot, gains=pp_gains, diagnoser=1, runs=1)
    with pytest.raises(ValueError, match='channels must list fault channels'):
        diagnosis_study(robot, threshold=0.1, gains=pp_gains, runs=1,
                        channels=[1])


# ------------------------------------------------------------------ CLI
def test_cli_diagnose_keys(tmp_path):
    from ncsftc_control.cli import main
    js, out = tmp_path / 'd.json', tmp_path / 'plots'
    rc = main(['diagnose', '--scenario', 'case2-disturbed', '--runs', '3',
               '--seed', '4', '--network', 'mean', '--far-per-hour', '1',
               '--duration', '25', '--window', '4', '--json', str(js),
               '--out', str(out)])
    assert rc == 0
    d = json.loads(js.read_text())
    assert set(d['false_alarm_rate_per_hour']) >= {'value', 'ci95'}
    assert 0 <= d['detection_probability'] <= 1
    assert set(d['detection_time_s']) >= {'p05', 'p50', 'p95'}
    assert d['confusion']['labels'] == {'rows': ['none', 'f[0]'],
                                        'columns': ['none', 'f[0]',
                                                    'ambiguous']}
    m = np.array(d['confusion']['matrix'])
    assert m.shape == (2, 3) and m.sum() == 6
    assert len(d['threshold']) == 1 and d['threshold'][0] > 0
    # the seeds of the three sets (calibration, fault-free, faulty)
    assert d['seeds'] == {'calibration': [4, 6], 'fault_free': [7, 9],
                          'faulty': [10, 12]}
    # 3 fault-free runs of 25 s and the Wilson bound with k = 0:
    # p_hi = z^2/(3 + z^2), rate = -ln(1 - p_hi) * 3600/25
    if d['false_alarm_rate_per_hour']['alarms'] == 0:
        z2 = 1.959963984540054 ** 2
        np.testing.assert_allclose(d['false_alarm_rate_per_hour']['ci95'][1],
                                   -np.log(1 - z2 / (3 + z2)) * 144)
    assert (out / 'roc.png').exists() and (out / 'detection_time.png').exists()
    assert not [p.name for p in tmp_path.iterdir() if p.name.startswith('.tmp')]


def test_cli_diagnose_bad_arguments(tmp_path, capsys):
    from ncsftc_control.cli import main
    js = str(tmp_path / 'd.json')
    rc = main(['diagnose', '--runs', '2', '--json',
               str(tmp_path / 'missing' / 'd.json')])
    err = capsys.readouterr().err.strip()
    assert rc == 2 and err.count('\n') == 0
    assert err.startswith('ncsftc diagnose: error: argument --json')
    (tmp_path / 'file').write_text('x')
    assert main(['diagnose', '--runs', '2', '--json', js, '--out',
                 str(tmp_path / 'file')]) == 2
    assert 'argument --out: expected a folder' in capsys.readouterr().err
    assert main(['diagnose', '--scenario', 'nofault', '--runs', '2',
                 '--json', js]) == 2
    assert "received 'nofault'" in capsys.readouterr().err
    assert main(['diagnose', '--runs', '2', '--hold', '-1', '--json', js]) == 2
    assert 'argument --hold: expected a number >= 0' in capsys.readouterr().err
    assert main(['diagnose', '--runs', '2', '--duration', '5', '--json',
                 js]) == 2
    assert 'argument --duration' in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        main(['diagnose', '--runs', '0', '--json', js])
    assert exc.value.code == 2
    assert 'expected a positive integer' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['diagnose', '--far-per-hour', '-2', '--json', js])
    assert 'expected a positive number' in capsys.readouterr().err
    assert not (tmp_path / 'd.json').exists()


def test_atomic_writers_keep_existing_files(tmp_path):
    # write_json_atomic / savefig_atomic go through the package's staged
    # outputs: read back with json.load (nan written as null), and a failing
    # serialisation leaves the earlier file untouched and no temporary file.
    import json

    import matplotlib
    matplotlib.use('Agg')
    import matplotlib.pyplot as plt

    from ncsftc_control.diagnosis.report import savefig_atomic, write_json_atomic
    path = tmp_path / 'r.json'
    write_json_atomic(path, {'x': float('nan'), 'y': [1, 2]})
    assert json.loads(path.read_text()) == {'x': None, 'y': [1, 2]}
    with pytest.raises(TypeError, match='not JSON serialisable: object'):
        write_json_atomic(path, {'x': object()})
    assert json.loads(path.read_text()) == {'x': None, 'y': [1, 2]}
    fig = plt.figure()
    savefig_atomic(fig, tmp_path / 'f.png')
    plt.close(fig)
    assert sorted(p.name for p in tmp_path.iterdir()) == ['f.png', 'r.json']
    assert (tmp_path / 'f.png').read_bytes()[:8] == b'\x89PNG\r\n\x1a\n'
    with pytest.raises(FileNotFoundError, match='no such folder'):
        write_json_atomic(tmp_path / 'missing' / 'r.json', {})
