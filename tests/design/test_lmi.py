# test_lmi.py - tests of the LMI design module
"""Tests of ncsftc_control.design.lmi: certificates, known answers, robot targets."""

import json
import warnings

import numpy as np
import pytest
from scipy.linalg import expm, solve_continuous_are

import ncsftc_control as nc
from ncsftc_control.design import lmi
from ncsftc_control.errors import LMIInfeasibleError
from ncsftc_control.model import NCSModel
from ncsftc_control.robot import PAPER_GAINS, single_link_robot


@pytest.fixture(scope='module')
def robot():
    return single_link_robot()


@pytest.fixture(scope='module')
def robot_gains(robot):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return lmi.design_lmi(robot)


# ---------------------------------------------------------------------------
# robot "done when"


def test_robot_learning_loop_decays_faster_than_1(robot, robot_gains):
    # independent reference: the sampled map built with scipy's own ZOH
    # discretisation of e' = F e - Ebar Z (Z the held input), then the
    # learning law Z+ = K1 Z + K2 Cbar e
    from scipy.signal import cont2discrete
    g = robot_gains
    aug = robot.augmented()
    F = aug.A_lin - g.L @ aug.C
    Ad, Bd, *_ = cont2discrete((F, -aug.E, np.eye(aug.nbar),
                                np.zeros((aug.nbar, 1))), g.tau1, 'zoh')
    Msamp = np.block([[Ad, Bd], [g.K2 @ aug.C, g.K1]])
    rate = -np.log(np.abs(np.linalg.eigvals(Msamp)).max()) / g.tau1
    assert rate > 1.0
    assert g.info.learning_decay_rate == pytest.approx(rate, rel=1e-9)
    assert lmi.learning_loop_decay_rate(robot, g.L, g.K1, g.K2, g.tau1) == \
        pytest.approx(rate, rel=1e-9)


def test_robot_learning_loop_rate_matches_independent_simulation(
        robot, robot_gains):
    # iterate the sampled loop directly: observer error over tau1 with Z
    # held (fine Euler-free matrix exponential), then the learning law.
    g = robot_gains
    aug = robot.augmented()
    F = aug.A_lin - g.L @ aug.C
    nb = aug.nbar
    e = np.ones(nb)
    z = np.ones(1)
    dt = g.tau1 / 50
    Phi = expm(F * dt)
    Psi = np.linalg.solve(F, Phi - np.eye(nb))
    norms = []
    for _ in range(1500):
        e_k = e.copy()
        for _ in range(50):
            e = Phi @ e - Psi @ aug.E @ z
        z = g.K1 @ z + g.K2 @ aug.C @ e_k
        norms.append(np.linalg.norm(np.concatenate([e, z])))
    measured = -np.log(norms[-1] / norms[-1001]) / (1000 * g.tau1)
    assert measured == pytest.approx(g.info.learning_decay_rate, rel=0.05)


def test_robot_controller_eigenvalues_left_of_minus_one(robot, robot_gains):
    aug = robot.augmented()
    eig = np.linalg.eigvals(aug.A - aug.B @ robot_gains.L2)
    assert np.all(eig.real < -1.0)
    eig_lin = np.linalg.eigvals(aug.A_lin - aug.B @ robot_gains.L2)
    assert np.all(eig_lin.real < -1.0)


def test_robot_fault_estimate_unbiased(robot, robot_gains):
    g = robot_gains
    dc = lmi.fault_dc_gain(robot, g.L, g.K1, g.K2, g.tau1)
    np.testing.assert_allclose(dc, np.eye(1), atol=1e-6)
    # independent: steady state of the joint error dynamics driven by a
    # constant fault through the learning law with K1 = I.
    aug = robot.augmented()
    Gmat = aug.C @ np.linalg.solve(g.L @ aug.C - aug.A_lin, aug.E)
    z_ss = np.linalg.solve(np.eye(1) - g.K1 + g.K2 @ Gmat, g.K2 @ Gmat)
    np.testing.assert_allclose(z_ss, np.eye(1), atol=1e-9)


def test_robot_design_is_certified(robot_gains):
    # (solve times are measured in benchmarks/bench_lmi.py, not asserted here)
    info = robot_gains.info
    for part in (info.observer, info.controller):
        assert part.solve_time > 0
        assert part.status in ('optimal', 'optimal_inaccurate')
        assert np.linalg.eigvalsh(part.P).min() > 0
        for name, val in part.margins.items():
            if '(min eig)' in name or name.endswith('>0'):
                assert val >= -part.margin
            else:
                assert val <= -part.margin
    assert robot_gains.method == 'lmi'
    assert info.assumption_41 is False


def test_robot_feedforward_and_L3_solve_their_equations(robot, robot_gains):
    # independent references: the DC matching condition written out (a
    # constant fault, exactly estimated, leaves no output offset) and the
    # regulator equations solved by scipy's Sylvester solver
    from scipy.linalg import solve_sylvester
    g = robot_gains
    aug = robot.augmented()
    Acl = aug.A_lin - aug.B @ g.L2
    x_ss = np.linalg.solve(Acl, aug.B @ g.L3 - aug.E)      # f = fhat = 1
    np.testing.assert_allclose(aug.C @ x_ss, 0, atol=1e-9)
    # steady state x = Pi w of x' = Acl x + Bbar N w, w' = S w:
    # Acl Pi - Pi S = -Bbar N; tracking needs Cbar Pi = Q
    Pi = solve_sylvester(Acl, -g.S, -aug.B @ g.feedforward)
    np.testing.assert_allclose(aug.C @ Pi, g.Q, atol=1e-9)


def test_controller_warns_when_assumption_41_fails(robot):
    with pytest.warns(UserWarning, match='Assumption 4.1'):
        lmi.design_ftc_controller(robot)


def test_joint_observer_hinf_level_bounds_true_norm(robot):
    L, K1, K2, info = lmi.design_joint_observer(robot)
    aug = robot.augmented()
    Aa, Ca = aug.joint_matrices()
    Acl = Aa - np.vstack([L, info.Gamma]) @ Ca
    nb = aug.nbar
    Bf = np.vstack([np.zeros((nb, 1)), np.eye(1)])
    Cf = np.hstack([np.zeros((1, nb)), np.eye(1)])
    w = np.logspace(-3, 3, 600)
    peak = max(abs((Cf @ np.linalg.solve(1j * wk * np.eye(nb + 1) - Acl,
                                         Bf))[0, 0]) for wk in w)
    assert peak <= info.hinf_level * (1 + 1e-6)
    np.testing.assert_allclose(K1, np.eye(1))
    np.testing.assert_allclose(K2, 0.01 * info.Gamma)
    # decay rate certified by the LMI holds for the linear error dynamics
    assert np.all(np.linalg.eigvals(Acl).real <= -info.alpha + 1e-9)


def test_joint_observer_hinf_bound_is_respected(robot):
    _, _, _, info = lmi.design_joint_observer(robot, hinf_bound=20.0)
    assert info.hinf_level <= 20.0 + 1e-6


def test_sector_region_places_eigenvalues(robot):
    theta = np.pi / 4
    L, _, _, info = lmi.design_joint_observer(
        robot, region={'disk': (-20.0, 18.0), 'sector': theta})
    eig = info.eigenvalues
    assert np.all(np.abs(eig.imag) <= np.tan(theta) * -eig.real + 1e-9)
    assert np.all(np.abs(eig + 20.0) < 18.0)


def test_design_report_json(robot_gains):
    rep = nc.studies.reproduce.design_report()
    text = json.dumps(rep)
    back = json.loads(text)
    # 'gains': the design as a gains file, so that --gains reads `ncsftc design --json`
    assert set(back) == {'lambda', 'observer', 'controller', 'solve_time_s',
                         'certificate', 'choices', 'paper_gains', 'gains'}
    assert back['choices']['controller_how'] == 'default'
    assert set(back['observer']) == {'L', 'Gamma', 'K1', 'K2', 'tau1'}
    assert set(back['controller']) == {'L2', 'L3', 'feedforward'}
    assert set(back['solve_time_s']) == {'observer', 'controller'}
    assert set(back['paper_gains']) == {'fault_dc_gain', 'observer_eigs',
                                        'controller_eigs'}
    assert back['lambda'] == 1.0
    assert np.array(back['observer']['L']).shape == (5, 2)
    # independent reference: Z_ss/f = sG / (1 - K1 + sG) (paper-audit.md)
    # evaluated on the augmented matrices printed in Section 5
    np.testing.assert_allclose(back['paper_gains']['fault_dc_gain'],
                               [[_paper_dc_gain()]], rtol=1e-9)
    assert all(len(pair) == 2 for pair in back['paper_gains']['observer_eigs'])


# ---------------------------------------------------------------------------
# the paper's printed gains


def _paper_dc_gain():
    """sG / (1 - K1 + sG), G = Cbar (L1 Cbar - Abar - dg)^-1 Ebar, on the
    augmented matrices printed in Section 5 (PAPER_AUGMENTED) and the
    Jacobian of g = -0.333 sin(x3) in row 4 (dg[3, 2] = -0.333)."""
    from ncsftc_control.robot import PAPER_AUGMENTED
    Ab, Cb, Eb = (PAPER_AUGMENTED[k] for k in ('Abar', 'Cbar', 'Ebar'))
    dg = np.zeros((5, 5))
    dg[3, 2] = -0.333
    L1 = PAPER_GAINS['L1']['value']
    Gm = Cb @ np.linalg.solve(L1 @ Cb - Ab - dg, Eb)
    sG = (PAPER_GAINS['K2']['value'] @ Gm)[0, 0]
    return sG / (1 - PAPER_GAINS['K1']['value'][0, 0] + sG)


def test_paper_gains_reproduce_audit():
    # references: the numbers of paper-audit.md ("The printed gains do not
    # work"), each verified here independently of the package's model code
    # on the augmented matrices printed in Section 5
    from ncsftc_control.robot import PAPER_AUGMENTED
    d = nc.studies.reproduce.paper_gains_diagnostics()
    assert d['fault_dc_gain'][0, 0] == pytest.approx(_paper_dc_gain(),
                                                     rel=1e-9)
    assert -2e-4 < d['fault_dc_gain'][0, 0] < 0    # audit: ~ -1e-4
    Ab, Bb, Cb = (PAPER_AUGMENTED[k] for k in ('Abar', 'Bbar', 'Cbar'))
    Mobs = Ab - PAPER_GAINS['L1']['value'] @ Cb
    got = np.sort_complex(d['observer_eigs'])
    np.testing.assert_allclose(got, np.sort_complex(np.linalg.eigvals(Mobs)),
                               atol=1e-9)
    np.testing.assert_allclose(
        np.sort_complex(got[got.imag >= 0]),
        np.sort_complex([-33.3 + 784.2j, -1.67 + 2.96j, -0.81]), atol=0.06)
    # P indefinite, shown by hand: v = e1 + e3 gives
    # v^T P v = 1.1518 + 0.6672 + 2 (-5.998) = -10.177 < 0
    P = PAPER_GAINS['P']['value']
    v = np.array([1.0, 0, 1.0, 0, 0])
    assert v @ P @ v == pytest.approx(1.1518 + 0.6672 - 2 * 5.998, abs=1e-12)
    assert d['P_positive_definite'] is False
    # the audit's eigenvalues sum to the printed diagonal's trace 5.5383
    assert sum([-5.10, 0.025, 1.17, 2.52, 6.92]) == pytest.approx(5.5383,
                                                                  abs=0.01)
    np.testing.assert_allclose(d['P_eigs'], [-5.10, 0.025, 1.17, 2.52, 6.92],
                               atol=0.006)
    # fast pair damping: zeta = 33.3 / |33.3 + 784.2j| = 0.0424 (audit ~0.04)
    assert d['fast_pair_damping'] == pytest.approx(
        33.3 / abs(33.3 + 784.2j), abs=5e-4)
    # Abar - Bbar L2 (printed matrices): slowest time constant about 6 s
    slow = -np.linalg.eigvals(Ab - Bb @ PAPER_GAINS['L2']['value']).real.max()
    assert -d['controller_eigs'].real.max() == pytest.approx(slow, rel=1e-9)
    assert 5.0 < 1 / slow < 7.0


def test_paper_dc_gain_independent_formula(robot):
    aug = robot.augmented()
    L1 = PAPER_GAINS['L1']['value']
    K1 = PAPER_GAINS['K1']['value'][0, 0]
    K2 = PAPER_GAINS['K2']['value']
    Gmat = aug.C @ np.linalg.solve(L1 @ aug.C - aug.A_lin, aug.E)
    sG = (K2 @ Gmat)[0, 0]
    ref = sG / (1 - K1 + sG)
    got = lmi.fault_dc_gain(robot, L1, [[K1]], K2, 0.01)[0, 0]
    assert got == pytest.approx(ref, rel=1e-12)


# ---------------------------------------------------------------------------
# known answers for the Lipschitz observer LMI


def _linear_model(A, C, E=None, B=None):
    A = np.atleast_2d(A)
    n = A.shape[0]
    B = np.ones((n, 1)) if B is None else B
    E = np.ones((n, 1)) if E is None else E
    return NCSModel(A, B, np.atleast_2d(C), E, lam=1.0)


def test_lipschitz_observer_certificate_proves_decay():
    # gamma = 0: the returned P must prove the decay rate by Lyapunov's
    # inequality (A - L C)^T P + P (A - L C) + 2 alpha P < 0, evaluated
    # here from P and L alone; and a decay faster than alpha is achievable
    # (a Riccati gain for (Abar + alpha I) shows it), so the design must
    # not fail.
    model = _linear_model([[0.0, 1.0], [-2.0, -0.5]], [[1.0, 0.0]])
    aug = model.augmented()
    alpha = 0.5
    Pr = solve_continuous_are((aug.A + alpha * np.eye(3)).T, aug.C.T,
                              np.eye(3), np.eye(1))
    assert np.all(np.linalg.eigvals(aug.A - Pr @ aug.C.T @ aug.C).real
                  < -alpha)
    L, K1, K2, info = lmi.design_lipschitz_observer(model, alpha=alpha)
    F = aug.A - L @ aug.C
    lyap = F.T @ info.P + info.P @ F + 2 * alpha * info.P
    assert np.linalg.eigvalsh(info.P).min() > 0
    assert np.linalg.eigvalsh((lyap + lyap.T) / 2).max() < 0
    assert np.all(np.linalg.eigvals(F).real < -alpha)


def test_lipschitz_observer_alpha_boundary_unobservable_mode():
    # x1' = -1.2 x1 is not seen by y = x2: no gain moves it, so the largest
    # certifiable decay rate equals minus the real part of the unobservable
    # eigenvalue, found here by the PBH test (independent of the LMI).
    model = NCSModel([[-1.2, 0.0], [0.0, 0.5]], [[0.0], [1.0]],
                     [[0.0, 1.0]], [[0.0], [1.0]], lam=1.0)
    aug = model.augmented()
    nb = aug.nbar
    unobs = [lam for lam in np.linalg.eigvals(aug.A)
             if np.linalg.matrix_rank(np.vstack([aug.A - lam * np.eye(nb),
                                                 aug.C])) < nb]
    alpha_max = -max(np.real(unobs))
    assert alpha_max == pytest.approx(1.2)
    _, _, _, info = lmi.design_lipschitz_observer(model,
                                                  alpha=alpha_max - 0.01)
    assert np.all(info.eigenvalues.real < -(alpha_max - 0.01) + 1e-9)
    with pytest.raises(LMIInfeasibleError, match='lower alpha') as exc:
        lmi.design_lipschitz_observer(model, alpha=alpha_max + 0.01,
                                      solver='CLARABEL')
    assert exc.value.lmi == 'observer_lmi'


def test_lipschitz_observer_bias_matches_formula(robot):
    L, K1, K2, info = lmi.design_lipschitz_observer(robot)
    assert (4 + 2 * 0.1) * K1[0, 0] ** 2 <= 1.0
    aug = robot.augmented()
    Gmat = aug.C @ np.linalg.solve(L @ aug.C - aug.A_lin, aug.E)
    kk = (K2 @ Gmat)[0, 0]
    expected = kk / (1 - K1[0, 0] + kk)
    np.testing.assert_allclose(info.extra['fault_dc_gain'], [[expected]],
                               rtol=1e-9)
    assert expected < 0.6          # (18) forces a biased estimate
    R = info.extra['R']
    W = K2 @ aug.C
    assert np.linalg.eigvalsh(R - 4.2 * W.T @ W).min() > -1e-8   # (19)


def test_lipschitz_observer_given_K1_K2(robot):
    L, K1, K2, info = lmi.design_lipschitz_observer(
        robot, K1=[[-0.48]], K2=[[0.032, 0.035]])
    np.testing.assert_allclose(K2, [[0.032, 0.035]])
    dc = lmi.fault_dc_gain(robot, L, K1, K2, 0.01)
    assert abs(dc[0, 0]) < 0.05    # still biased towards zero


# ---------------------------------------------------------------------------
# error paths


def test_bad_K1_violates_18(robot):
    with pytest.raises(ValueError, match=r'K1 must satisfy \(18\)'):
        lmi.design_lipschitz_observer(robot, K1=[[0.9]])


def test_bad_shapes(robot):
    with pytest.raises(ValueError, match='K2 must have shape'):
        lmi.design_lipschitz_observer(robot, K2=[[1.0, 2.0, 3.0]])
    with pytest.raises(ValueError, match='L must have shape'):
        lmi.learning_loop_decay_rate(robot, np.zeros((4, 2)), [[1.0]],
                                     [[0.0, 0.0]], 0.01)
    with pytest.raises(ValueError, match='L2 must have shape'):
        lmi.controller_eigenvalues(robot, np.zeros((2, 5)))


def test_negative_alpha(robot):
    with pytest.raises(ValueError, match='alpha must be >= 0'):
        lmi.design_joint_observer(robot, alpha=-1.0)
    with pytest.raises(ValueError, match='alpha must be >= 0'):
        lmi.design_ftc_controller(robot, alpha=-0.1)


def test_unknown_kwargs(robot):
    with pytest.raises(TypeError, match='unrecognized keywords: foo'):
        lmi.design_lmi(robot, foo=1)
    with pytest.raises(TypeError, match='unrecognized keywords: bar'):
        lmi.design_joint_observer(robot, bar=2)


def test_unknown_solver(robot):
    with pytest.raises(ValueError, match="solver must be one of"):
        lmi.design_joint_observer(robot, solver='NOPE')
    with pytest.raises(TypeError, match='solver_options must be a dict'):
        lmi.design_joint_observer(robot, solver_options=[1])


def test_bad_region(robot):
    with pytest.raises(ValueError, match='no point left of -alpha'):
        lmi.design_joint_observer(robot, alpha=2.0, region=('disk', -1, 0.5))
    with pytest.raises(TypeError, match='region must be None'):
        lmi.design_joint_observer(robot, region='disk')
    with pytest.raises(ValueError, match='sector angle must lie'):
        lmi.design_ftc_controller(robot, region=('sector', 2.0))
    with pytest.raises(ValueError, match="keys must be 'disk'"):
        lmi.design_ftc_controller(robot, region={'circle': (1, 2)})


def test_not_a_model():
    with pytest.raises(TypeError, match='model must be an NCSModel'):
        lmi.design_lmi('robot')


def test_infeasible_disk_raises_with_knob(robot):
    # a tiny disk far left cannot hold the observer poles with |gain|<=300
    with pytest.raises(LMIInfeasibleError, match='disk|gain_bound') as exc:
        lmi.design_joint_observer(robot, alpha=0.0,
                                  region=('disk', -200.0, 1.0))
    assert exc.value.lmi in ('disk', 'gain_bound', 'observer_brl')


def test_infeasible_controller_gain_bound_raises(robot):
    with pytest.raises(LMIInfeasibleError, match='raise gain_bound') as exc:
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', UserWarning)
            lmi.design_ftc_controller(robot, gain_bound=1.0,
                                      solver='CLARABEL')
    assert exc.value.lmi == 'gain_bound'


def _small_model():
    return NCSModel([[0.0, 1.0], [-2.0, -0.5]], [[0.0], [1.0]],
                    [[1.0, 0.0]], [[0.0], [1.0]], lam=1.0)


def test_scs_selectable_and_certified():
    L, K1, K2, info = lmi.design_joint_observer(
        _small_model(), alpha=0.5, region=('disk', -3.0, 2.5), solver='scs')
    assert info.solver == 'SCS'
    assert np.all(np.abs(info.eigenvalues + 3.0) < 2.5)


def test_user_solver_has_no_fallback_and_options_pass_through():
    # SCS cannot reach the certificate margin in 5 iterations; with the
    # solver chosen by the user nothing else is tried.
    with pytest.raises(LMIInfeasibleError, match='SCS') as exc:
        lmi.design_joint_observer(_small_model(), alpha=0.5,
                                  region=('disk', -3.0, 2.5), solver='SCS',
                                  solver_options={'max_iters': 5})
    assert 'CLARABEL' not in str(exc.value)


# ---------------------------------------------------------------------------
# seeded random Lipschitz systems


def _random_lipschitz(seed, n, m, p, l, gamma):
    """A random plant with g = gamma sin(x[col]) in row `row` (Lipschitz gamma)."""
    rng = np.random.default_rng(seed)
    A = rng.normal(size=(n, n)) / np.sqrt(n)
    B = rng.normal(size=(n, m))
    C = rng.normal(size=(p, n))
    E = rng.normal(size=(n, l))
    row, col = int(rng.integers(n)), int(rng.integers(n))

    def g(t, x):
        out = np.zeros(n)
        out[row] = gamma * np.sin(x[col])
        return out

    return NCSModel(A, B, C, E, g=g if gamma else None, gamma=gamma,
                    lam=float(rng.uniform(1.0, 5.0)))


@pytest.mark.parametrize('seed,n,m,p,l,gamma', [
    (0, 2, 1, 1, 1, 0.0), (1, 3, 1, 2, 1, 0.05), (2, 4, 2, 2, 1, 0.2),
    (3, 5, 2, 3, 2, 0.05), (4, 6, 3, 3, 2, 0.2), (5, 8, 2, 4, 2, 0.2)])
def test_design_lmi_certified_on_random_models(seed, n, m, p, l, gamma):
    # every model here is controllable and jointly observable (asserted),
    # so some setting is feasible and the default ('auto') call must
    # succeed; its claims are checked by eigenvalues, independent of the LMI
    model = _random_lipschitz(seed, n, m, p, l, gamma)
    aug = model.augmented()
    assert aug.is_controllable() and aug.joint_observable()
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        gains = lmi.design_lmi(model, outputs=[0])
    info = gains.info
    a_obs = info.choices['observer_alpha']
    a_ctl = info.choices['controller_alpha']
    Aa, Ca = aug.joint_matrices()
    La = np.vstack([gains.L, gains.Gamma])
    assert np.all(np.linalg.eigvals(Aa - La @ Ca).real <= -a_obs + 1e-7)
    assert np.all(np.linalg.eigvals(aug.A - aug.B @ gains.L2).real
                  <= -a_ctl + 1e-7)
    assert info.learning_decay_rate > 0
    for part in (info.observer, info.controller):
        assert np.linalg.eigvalsh(part.P).min() > 0
        assert all(v <= -part.margin for k, v in part.margins.items()
                   if not ('(min eig)' in k or k.endswith('>0')))
    # K1 = I: the steady state of Z' = Gamma Cbar e with the observer error
    # at rest solves Cbar e = 0, so fhat = f (unbiased); written out:
    Gm = aug.C @ np.linalg.solve(gains.L @ aug.C - aug.A_lin, aug.E)
    np.testing.assert_allclose(
        np.linalg.solve(gains.K2 @ Gm, gains.K2 @ Gm), np.eye(l), atol=1e-9)
    np.testing.assert_allclose(
        lmi.fault_dc_gain(model, gains.L, gains.K1, gains.K2,
                          gains.tau1), np.eye(l), atol=1e-6)


def test_scs_fallback_when_clarabel_fails():
    # options without `solver=` go to Clarabel; one iteration cannot
    # converge, so the SCS fallback (its own defaults) must certify.
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        L, K1, K2, info = lmi.design_joint_observer(
            _small_model(), alpha=0.5, region=('disk', -3.0, 2.5),
            solver_options={'max_iter': 1})
    assert info.solver == 'SCS'
    assert any('CLARABEL' in a for a in info.extra['attempts'])
    assert np.all(info.eigenvalues.real < -0.5)


def test_certify_decay_rate_known_answer():
    """x' = -x: every alpha < 1 is certified, alpha > 1 is not (analytic)."""
    from ncsftc_control.design.lmi import certify_decay_rate
    J = -np.eye(2)
    assert certify_decay_rate(J, 0.9) is not None
    assert certify_decay_rate(J, 1.1) is None
    # with a Lipschitz term: x' = -x + phi, |phi| <= g|x|, decay 1 - g is certified
    B, H = np.eye(2), np.eye(2)
    assert certify_decay_rate(J, 0.45, Bphi=B, H=H, gamma=0.5) is not None
    assert certify_decay_rate(J, 0.55, Bphi=B, H=H, gamma=0.5) is None
    with pytest.raises(ValueError, match='H must be given together with Bphi'):
        certify_decay_rate(J, 0.5, Bphi=B)


def test_design_lmi_auto_region_handles_fast_networks():
    """The default observer disk widens with the network rate (the filter pole is in the error)."""
    import ncsftc_control as nc
    fast = nc.single_link_robot(lam=50.0)
    g = lmi.design_lmi(fast)
    aug = fast.augmented()
    Aa, Ca = aug.joint_matrices(linearized=True)
    ev = np.linalg.eigvals(Aa - np.vstack([g.L, g.Gamma]) @ Ca)
    assert np.all(ev.real < 0) and np.all(ev.real >= -60.0 - 1e-6)
    np.testing.assert_allclose(nc.fault_dc_gain(fast, g.L, g.K1, g.K2, g.tau1), 1, atol=1e-6)
    with pytest.raises(ValueError, match="observer_region must be a region, None or 'auto'"):
        lmi.design_lmi(fast, observer_region='wide')
