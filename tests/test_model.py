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


# Section 5 of the paper, copied from its text (the LaTeX source of the
# printed gains): the independent reference of PAPER_GAINS.
_PRINTED = {
    'L1': r"10 & 105.4 \\ -5943 & 58.5 \\ -391.8 & 6.2 \\ 105.2 & 1.1 \\ 23.8 & 1",
    'K1': r"-0.48",
    'K2': r"0.032 \quad 0.035",
    'L2': r"0.0758 \quad 0.2848 \quad -0.0262 \quad -0.050 \quad 0.1420",
    'L3': r"1.8",
    'P': (r"1.1518 & 0.0089 & -5.998 & -0.0213 & -0.1162 \\ * & 0.0254 & "
          r"-0.0176 & -0.0260 & -0.0004 \\ * & * & 0.6672 & -0.1215 & 0.0540 "
          r"\\ * & * & * & 2.5170 & -0.0976 \\ * & * & * & * & 1.1769"),
}


def _parse_printed(text):
    rows = [r.replace(r'\quad', '&').split('&') for r in text.split(r'\\')]
    return [[None if c.strip() == '*' else float(c) for c in r] for r in rows]


def test_paper_gains_verbatim():
    for key in ('L1', 'K1', 'K2', 'L2', 'L3'):
        np.testing.assert_array_equal(PAPER_GAINS[key]['value'],
                                      np.array(_parse_printed(_PRINTED[key])))
    # P: the printed upper triangle, the stored matrix its symmetric fill
    printed = _parse_printed(_PRINTED['P'])
    P = PAPER_GAINS['P']['value']
    for i, row in enumerate(printed):
        for j, val in enumerate(row):
            if val is not None:
                assert P[i, j] == val and P[j, i] == val
    for key in ('L1', 'K1', 'K2', 'L2', 'L3', 'P'):
        assert PAPER_GAINS[key]['equation'].startswith('(')


def test_paper_P_is_indefinite_and_L1_eigs():
    P = PAPER_GAINS['P']['value']
    # indefinite, by hand: the principal minor on rows/columns 1 and 3 is
    # 1.1518 * 0.6672 - 5.998^2 = -35.21 < 0
    minor = np.linalg.det(P[np.ix_([0, 2], [0, 2])])
    assert minor == pytest.approx(1.1518 * 0.6672 - 5.998 ** 2, rel=1e-12)
    assert minor < 0
    with pytest.raises(np.linalg.LinAlgError):
        np.linalg.cholesky(P)
    # paper-audit.md: with P13 = -0.5998 (a lost digit) P would be
    # positive definite (Cholesky succeeds)
    P_fixed = P.copy()
    P_fixed[0, 2] = P_fixed[2, 0] = -0.5998
    np.linalg.cholesky(P_fixed)
    # the audit's eigenvalues -5.10, 0.025, 1.17, 2.52, 6.92 sum to the
    # printed trace 5.5383 and multiply to det P
    audit = np.array([-5.10, 0.025, 1.17, 2.52, 6.92])
    assert audit.sum() == pytest.approx(np.trace(P), abs=0.01)
    assert np.prod(audit) == pytest.approx(np.linalg.det(P), rel=0.02)
    np.testing.assert_allclose(np.linalg.eigvalsh(P), audit, atol=0.01)
    # Abar - L1 Cbar on the printed augmented matrices: the audit's
    # -33.3 +- 784.2j, -1.67 +- 2.96j, -0.81; its trace (sum of the
    # eigenvalues) is trace(Abar) - trace(L1 Cbar) = -2.25 - (10 + 58.5)
    M = PAPER_AUGMENTED['Abar'] - PAPER_GAINS['L1']['value'] @ PAPER_AUGMENTED['Cbar']
    ev = np.linalg.eigvals(M)
    audit_ev = [-33.3 + 784.2j, -33.3 - 784.2j, -1.67 + 2.96j, -1.67 - 2.96j,
                -0.81]
    assert np.sum(audit_ev).real == pytest.approx(-2.25 - 68.5, abs=0.05)
    np.testing.assert_allclose(np.sort_complex(ev), np.sort_complex(audit_ev),
                               atol=0.06)
    aug = nc.single_link_robot().augmented()
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(aug.A - PAPER_GAINS['L1']['value'] @ aug.C)),
        np.sort_complex(ev), atol=1e-9)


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


# -- NCSModel.from_iosystem -------------------------------------------------

def _robot_nlsys():
    """The Section 5 robot written as a plain ct.nlsys from eq. (35), by hand."""
    import control as ct

    def f(t, x, u, params):
        th_m, om_m, th_1, om_1 = x
        return np.array([om_m,
                         -48.6 * th_m - 1.25 * om_m + 48.6 * th_1 + 21.6 * u[0],
                         10.0 * om_1,
                         1.95 * th_m - 1.95 * th_1 - 0.333 * np.sin(th_1)])
    return ct.nlsys(f, lambda t, x, u, params: x[:2], inputs=1, states=4, outputs=2,
                    name='robot')


def _pendulums_nlsys():
    """Two pendulums (g = 9.81, damping 0.5) coupled by a spring k = 2, a torque on each."""
    import control as ct

    def f(t, x, u, params):
        th1, om1, th2, om2 = x
        return np.array([om1, -9.81 * np.sin(th1) - 0.5 * om1 + 2 * (th2 - th1) + u[0],
                         om2, -9.81 * np.sin(th2) - 0.5 * om2 + 2 * (th1 - th2) + u[1]])
    return ct.nlsys(f, lambda t, x, u, params: x[[0, 2]], inputs=2, states=4, outputs=2,
                    name='pendulums')


def test_from_iosystem_round_trips_the_robot(robot):
    """The robot as a ct.nlsys gives the robot's plant: the same vector field, and
    A = the robot's linearisation A + dg/dx(0) (eq. (1) with g the remainder)."""
    model = nc.NCSModel.from_iosystem(_robot_nlsys(), E=robot.E, lam=1.0,
                                      region=[1, 1, 1, 1])
    np.testing.assert_allclose(model.A, robot.A + robot.g_jacobian(), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(model.B, robot.B)
    np.testing.assert_array_equal(model.C, robot.C)
    np.testing.assert_array_equal(model.E, robot.E)
    assert (model.n, model.m, model.p, model.l, model.lam) == (4, 1, 2, 1, 1.0)
    rng = np.random.default_rng(3)
    for x in rng.uniform(-2, 2, (20, 4)):
        np.testing.assert_allclose(model.A @ x + model.g(0, x), robot.A @ x + robot.g(0, x),
                                   rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.g_jacobian(), 0, atol=1e-8)
    # g = -0.333 (sin x3 - x3): Lipschitz constant on |x3| <= 1 is 0.333 (1 - cos 1),
    # attained at the box's vertices, which are sampled
    assert model.gamma == pytest.approx(0.333 * (1 - np.cos(1.0)), rel=1e-8)
    assert model.lipschitz_estimate['points'] >= 16
    # designs on the linearisation coincide with the robot's
    a, b = nc.design_pole_placement(model), nc.design_pole_placement(robot)
    for key in ('L', 'K2', 'L2', 'L3', 'feedforward'):
        np.testing.assert_allclose(getattr(a, key), getattr(b, key), rtol=1e-9, atol=1e-9)
    # and the loop runs the same trajectories (same vector field, same gains)
    T = np.linspace(0, 25, 251)
    ra = nc.simulate(nc.create_ncs_iosystem(model, gains=b), T)
    rb = nc.simulate(nc.create_ncs_iosystem(robot, gains=b), T)
    np.testing.assert_allclose(ra.states, rb.states, rtol=0, atol=1e-6)


def test_from_iosystem_two_input_plant():
    model = nc.NCSModel.from_iosystem(_pendulums_nlsys(), E=[[0, 0], [1, 0], [0, 0], [0, 1]],
                                      lam=2.0, region=[0.5, 2, 0.5, 2])
    # analytic linearisation of the pendulums at rest
    A = np.array([[0, 1, 0, 0], [-11.81, -0.5, 2, 0], [0, 0, 0, 1], [2, 0, -11.81, -0.5]])
    np.testing.assert_allclose(model.A, A, rtol=0, atol=1e-9)
    np.testing.assert_allclose(model.B, [[0, 0], [1, 0], [0, 0], [0, 1]], atol=1e-12)
    np.testing.assert_allclose(model.C, [[1, 0, 0, 0], [0, 0, 1, 0]], atol=1e-12)
    # Jacobian of g: -9.81 (cos th - 1) on the two omega rows, largest at |th| = 0.5
    assert model.gamma == pytest.approx(9.81 * (1 - np.cos(0.5)), rel=1e-8)
    assert model.is_observable() and model.is_controllable()
    g = nc.design_pole_placement(model, outputs=[0])
    cl = nc.create_ncs_iosystem(model, gains=g, inputs='fault')
    assert cl.ninputs == 2


def test_from_iosystem_linear_and_errors():
    import control as ct
    sys = ct.ss([[0, 1], [-2, -3]], [[0], [1]], [[1, 0]], 0, name='lin')
    model = nc.NCSModel.from_iosystem(sys, E=[[0], [1]])
    assert model.gamma == 0 and model._g is None and model.name == 'lin'
    with pytest.raises(ValueError, match=r'sys must have no direct feedthrough \(D = 0\)'):
        nc.NCSModel.from_iosystem(ct.ss([[-1]], [[1]], [[1]], [[1]]), E=[[1]])
    with pytest.raises(ValueError, match='sys must be a continuous-time plant'):
        nc.NCSModel.from_iosystem(ct.ss([[0.5]], [[1]], [[1]], 0, dt=0.1), E=[[1]])
    with pytest.raises(ValueError, match='xeq, ueq must be an equilibrium of sys'):
        nc.NCSModel.from_iosystem(_pendulums_nlsys(), E=np.zeros((4, 1)), xeq=[1, 0, 0, 0])
    bilinear = ct.nlsys(lambda t, x, u, p: np.array([-x[0] + x[0] * u[0]]), None,
                        inputs=1, states=1, outputs=1)
    with pytest.raises(ValueError, match='sys must be input-affine with a constant input'):
        nc.NCSModel.from_iosystem(bilinear, E=[[1]])
    squared = ct.nlsys(lambda t, x, u, p: -x, lambda t, x, u, p: x ** 2 + x,
                       inputs=1, states=1, outputs=1)
    with pytest.raises(ValueError, match='sys must have a linear output'):
        nc.NCSModel.from_iosystem(squared, E=[[1]])
    with pytest.raises(ValueError, match=r'E must have shape \(4, any\)'):
        nc.NCSModel.from_iosystem(_pendulums_nlsys(), E=np.zeros((3, 1)))
    with pytest.raises(TypeError, match='sys must be a python-control system'):
        nc.NCSModel.from_iosystem(np.eye(2), E=np.eye(2))


# -- NCSModel.with_lam --------------------------------------------------------

def test_with_lam_carries_everything():
    import control as ct

    # a lever arm: torque u cos(x0), B(x) = [0, cos x0] (operating-point mode)
    def f(t, x, u, params):
        return np.array([x[1], -np.sin(x[0]) - 0.5 * x[1] + np.cos(x[0]) * u[0]])
    sys = ct.nlsys(f, None, inputs=1, states=2, outputs=2, name='lever')
    model = nc.NCSModel.from_iosystem(sys, E=[[0], [1]], lam=2.0, region=0.5,
                                      input_matrix='operating-point')
    model.sensor_noise_std = (1e-3, 2e-3)
    fast = model.with_lam(5.0)
    assert (fast.lam, model.lam) == (5.0, 2.0)
    for key in ('A', 'B', 'C', 'E'):
        np.testing.assert_array_equal(getattr(fast, key), getattr(model, key))
    assert (fast.gamma, fast.name, fast.sensor_noise_std) == \
        (model.gamma, 'lever', (1e-3, 2e-3))
    for key in ('lipschitz_estimate', 'operating_point', 'truth', 'sys'):
        assert getattr(fast, key) is getattr(model, key)
    for key in ('lipschitz', 'operating_point', 'input_matrix'):
        assert fast.info[key] is model.info[key]
    # the remainder g = -sin x0 + x0 and the truth f are the user's equations
    x, u = np.array([0.3, -0.2]), np.array([0.7])
    np.testing.assert_allclose(fast.g(0, x), [0, -np.sin(0.3) + 0.3], atol=1e-12)
    np.testing.assert_allclose(fast.truth(0, x, u), f(0, x, u, None), atol=1e-12)
    # max ||B(x) - B0|| = 1 - cos(0.5), at the box's vertices
    assert fast.info['input_matrix']['max_deviation'] == pytest.approx(1 - np.cos(0.5),
                                                                       rel=1e-7)
    # the augmented model of eq. (9) with the new rate: -lam I and lam I blocks
    np.testing.assert_array_equal(fast.augmented().A[2:, 2:], [[-5.0]])
    np.testing.assert_array_equal(fast.augmented().B[2:], [[5.0]])
    # a hand-written model keeps its analytic Jacobian and its attributes
    robot = nc.single_link_robot()
    slow = robot.with_lam(0.5)
    x4 = np.array([0.1, 0.2, 1.3, -0.4])
    np.testing.assert_array_equal(slow.g_jacobian(0, x4), robot.g_jacobian(0, x4))
    assert slow._g_jacobian is robot._g_jacobian and slow.truth is None
    assert slow.sensor_noise_std == robot.sensor_noise_std
    with pytest.raises(ValueError, match='lam must be > 0; received 0'):
        robot.with_lam(0)


# -- batches of states: broadcasting g or column by column --------------------

def test_g_broadcast_detection_and_one_time_warning():
    import warnings

    A, B = [[0, 1], [-2, -3]], [[0], [1]]

    def g_rows(t, x):            # broadcasts: rows of x
        return np.array([np.zeros_like(x[0]), -0.1 * np.sin(x[0])])

    def g_close(t, x):           # broadcasts, off by 1e-14 relative on batches
        out = g_rows(t, x)
        return out * (1 + 1e-14) if np.ndim(x) == 2 else out

    def g_off(t, x):             # a batch result off by 1e-9: not accepted
        out = g_rows(t, x)
        return out * (1 + 1e-9) if np.ndim(x) == 2 else out

    def g_scalar(t, x):          # one state only
        return np.array([0.0, -0.1 * np.sin(float(x[0]))])

    X = np.random.default_rng(5).standard_normal((2, 4))
    # reference: -0.1 sin(x0) in the second row, written here
    want = np.vstack([np.zeros(4), -0.1 * np.sin(X[0])])
    for g in (g_rows, g_close):
        model = nc.NCSModel(A, B, [[1, 0]], B, g=g, gamma=0.1, name=g.__name__)
        with warnings.catch_warnings():
            warnings.simplefilter('error')
            np.testing.assert_allclose(model.g(0, X), want, rtol=0, atol=1e-13)
        assert model._g_columns is True
    for g in (g_off, g_scalar):
        model = nc.NCSModel(A, B, [[1, 0]], B, g=g, gamma=0.1, name=g.__name__)
        with pytest.warns(UserWarning, match=rf"g\(t, x\) of model '{g.__name__}' "
                                             r"does not broadcast.*us per call"):
            got = model.g(0, X)
        np.testing.assert_allclose(got, want, rtol=0, atol=1e-15)   # column by column
        with warnings.catch_warnings():
            warnings.simplefilter('error')       # warned once per model
            model.g(0, X)
        assert model._g_columns is False
