import numpy as np
import pytest
from control.exception import ControlArgument

import ncsftc_control as nc
from ncsftc_control.robot import PAPER_AUGMENTED, PAPER_GAINS


def small(**kw):
    args = dict(A=[[0, 1], [-2, -3]], B=[[0], [1]], C=[[1, 0]], E=[[0], [1]])
    args.update(kw)
    return nc.NCSModel(**args)


def test_robot_matches_printed_matrices(robot):
    aug = robot.augmented()
    np.testing.assert_array_equal(aug.A, PAPER_AUGMENTED['Abar'])
    np.testing.assert_array_equal(aug.B, PAPER_AUGMENTED['Bbar'])
    np.testing.assert_array_equal(aug.E, PAPER_AUGMENTED['Ebar'])
    np.testing.assert_array_equal(aug.C, PAPER_AUGMENTED['Cbar'])
    assert (robot.n, robot.m, robot.p, robot.l) == (4, 1, 2, 1)
    assert robot.gamma == 0.333 and robot.lam == 1.0
    # g(t, x) = [0, 0, 0, -0.333 sin x3] (Section 5)
    x = np.array([0.1, 0.2, 0.7, -0.3])
    np.testing.assert_allclose(robot.g(0, x), [0, 0, 0, -0.333 * np.sin(0.7)])


def test_robot_structure_facts(robot):
    aug = robot.augmented()
    assert robot.is_observable() and robot.is_controllable()
    assert aug.is_observable() and aug.is_controllable()
    assert aug.joint_observable()
    # Assumption 4.1 fails for the augmented system, holds for the original
    assert not aug.assumption_41_holds()
    assert np.linalg.matrix_rank(np.hstack([robot.B, robot.E])) == 1
    np.testing.assert_allclose(aug.B_pinv, [[0, 0, 0, 0, 1]])


def test_paper_gains_verbatim():
    assert PAPER_GAINS['L1']['value'][1, 0] == -5943
    assert PAPER_GAINS['K1']['value'][0, 0] == -0.48
    np.testing.assert_array_equal(PAPER_GAINS['K2']['value'], [[0.032, 0.035]])
    np.testing.assert_array_equal(PAPER_GAINS['L2']['value'],
                                  [[0.0758, 0.2848, -0.0262, -0.050, 0.1420]])
    assert PAPER_GAINS['L3']['value'][0, 0] == 1.8
    P = PAPER_GAINS['P']['value']
    np.testing.assert_array_equal(P, P.T)
    assert P[0, 2] == -5.998
    for key in ('L1', 'K1', 'K2', 'L2', 'L3', 'P'):
        assert PAPER_GAINS[key]['equation'].startswith('(')


def test_paper_P_is_indefinite_and_L1_eigs():
    eig = np.linalg.eigvalsh(PAPER_GAINS['P']['value'])
    np.testing.assert_allclose(eig, [-5.10, 0.025, 1.17, 2.52, 6.92], atol=0.01)
    aug = nc.single_link_robot().augmented()
    ev = np.linalg.eigvals(aug.A - PAPER_GAINS['L1']['value'] @ aug.C)
    ev = ev[np.argsort(ev.real)]
    np.testing.assert_allclose(sorted(ev.real), [-33.30, -33.30, -1.67, -1.67, -0.81],
                               atol=0.01)
    assert np.max(np.abs(ev.imag)) == pytest.approx(784.2, abs=0.1)


@pytest.mark.parametrize('n,m,p,l', [(3, 2, 2, 2), (5, 3, 1, 2), (2, 1, 1, 1)])
def test_augmented_any_size(n, m, p, l, rng):
    A, B = rng.standard_normal((n, n)), rng.standard_normal((n, m))
    C, E = rng.standard_normal((p, n)), rng.standard_normal((n, l))
    model = nc.NCSModel(A, B, C, E, lam=2.5)
    aug = model.augmented()
    assert aug.A.shape == (n + m, n + m)
    np.testing.assert_array_equal(aug.A[n:, n:], -2.5 * np.eye(m))
    np.testing.assert_array_equal(aug.A[:n, n:], B)
    np.testing.assert_array_equal(aug.B[n:], 2.5 * np.eye(m))
    np.testing.assert_array_equal(aug.E[:n], E)
    np.testing.assert_array_equal(aug.C[:, :n], C)
    assert not np.any(aug.B[:n]) and not np.any(aug.E[n:]) and not np.any(aug.C[:, n:])


def test_numeric_jacobian_matches_analytic(robot):
    model = nc.NCSModel(robot.A, robot.B, robot.C, robot.E, g=robot._g,
                        gamma=robot.gamma)
    x = np.array([0.3, -0.1, 0.4, 0.2])
    np.testing.assert_allclose(model.g_jacobian(0, x), robot.g_jacobian(0, x),
                               atol=1e-8)


def test_unobservable_detected():
    model = nc.NCSModel([[1, 0], [0, 2]], [[1], [1]], [[1, 0]], [[0], [1]])
    assert not model.is_observable()
    assert model.is_controllable()


@pytest.mark.parametrize('kw,exc,match', [
    (dict(A=[[0, 1, 2], [1, 2, 3]]), ValueError, 'A must be square'),
    (dict(B=[[0], [1], [2]]), ValueError, r'B must have shape \(2, any\)'),
    (dict(C=[[1, 0, 0]]), ValueError, r'C must have shape \(any, 2\)'),
    (dict(E=[[0, 1]]), ValueError, r'E must have shape \(2, any\)'),
    (dict(A=[[0, np.nan], [1, 1]]), ValueError, 'A must have finite entries'),
    (dict(lam=0.0), ValueError, r'lam must be > 0; received 0.0'),
    (dict(lam=-1), ValueError, 'lam must be > 0'),
    (dict(gamma=-0.1), ValueError, r'gamma must be >= 0; received -0.1'),
    (dict(gamma='big'), ControlArgument, 'gamma must be a real number'),
    (dict(g=3), TypeError, 'g must be a callable'),
    (dict(g=lambda t, x: np.zeros(3)), ValueError, r'g\(t, x\) must return an array of shape \(2,\)'),
    (dict(A='abc'), ControlArgument, 'A must be a real matrix'),
    (dict(color='red'), TypeError, 'unrecognized keywords: color'),
])
def test_model_bad_input(kw, exc, match):
    with pytest.raises(exc, match=match):
        small(**kw)


def test_augmented_requires_model():
    with pytest.raises(TypeError, match='model must be an NCSModel; received int'):
        nc.AugmentedModel(3)


def test_pbh_agrees_with_python_control_rank_on_small_systems(rng):
    """PBH test against python-control's observability matrix rank (small, well scaled)."""
    import control as ct

    from ncsftc_control.model import pbh_observable
    for _ in range(20):
        n, p = 3, 1
        A = rng.standard_normal((n, n))
        C = rng.standard_normal((p, n))
        want = np.linalg.matrix_rank(ct.obsv(A, C)) == n
        assert pbh_observable(A, C) == want
    # an unobservable mode: decoupled state not seen by C
    A = np.diag([-1.0, -2.0, -3.0])
    assert not pbh_observable(A, [[1.0, 1.0, 0.0]])
    # 20 states in a chain: observable, although obsv() is badly scaled
    A = np.diag(np.ones(19), 1) * 10.0 - np.eye(20)
    C = np.zeros((1, 20))
    C[0, 0] = 1.0
    assert pbh_observable(A, C)
