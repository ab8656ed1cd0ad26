"""Imported plants: the frozen model, the true plant in the loop, batches.

The plants are written here by hand as ``ct.nlsys`` from their textbook
equations; every expected number comes from those equations (analytic
maxima, scipy's ``solve_ivp`` of the user's own function), never from the
package's own output.
"""

import math
import pickle
import warnings

import control as ct
import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ncsftc_control as nc
from ncsftc_control.blocks.actuator import ActuatorLimits
from ncsftc_control.errors import SimulationDivergedError
from ncsftc_control.loop.batch import simulate_batch

# the cart-pole with its full Lagrange equations (cart M, pole mass mp at
# length l, cart friction b):  (M + mp) x'' + mp l (th'' cos th - th'^2 sin th)
# = u - b x',  l th'' = g sin th - x'' cos th.  Eliminating th'':
#   x''  = (u - b x' + mp sin th (l th'^2 - g cos th)) / (M + mp sin^2 th)
#   th'' = (g sin th - x'' cos th) / l
# so the force enters as B(x) u with B(x) = [0, 1/D, 0, -cos th / (l D)],
# D = M + mp sin^2 th.
M, MP, LEN, DAMP, G0 = 1.0, 0.1, 0.5, 0.1, 9.81
E_CART = [[0.0], [1.0], [0.0], [-2.0]]     # = B(0): an additive actuator fault
REGION = [1.0, 1.0, 0.3, 1.0]


def cart_pole_f(t, x, u, params):
    s, c = np.sin(x[2]), np.cos(x[2])
    xdd = (u[0] - DAMP * x[1] + MP * s * (LEN * x[3] ** 2 - G0 * c)) / (M + MP * s ** 2)
    return np.array([x[1], xdd, x[3], (G0 * s - xdd * c) / LEN])


def cart_pole_f_scalar(t, x, u, params):
    """The same equations, written for one state only (math on floats)."""
    s, c = math.sin(float(x[2])), math.cos(float(x[2]))
    xdd = (u[0] - DAMP * x[1] + MP * s * (LEN * x[3] ** 2 - G0 * c)) / (M + MP * s ** 2)
    return np.array([x[1], xdd, x[3], (G0 * s - xdd * c) / LEN])


def _positions(t, x, u, params):
    return x[[0, 2]]


def _cart_pole_sys(update=cart_pole_f, name='cartpole'):
    return ct.nlsys(update, _positions, inputs=1, states=4, outputs=2, name=name)


def _cart_pole_model(update=cart_pole_f, name='cartpole', **kw):
    return nc.NCSModel.from_iosystem(_cart_pole_sys(update, name), E=E_CART, lam=2.0,
                                     region=REGION, input_matrix='operating-point', **kw)


@pytest.fixture(scope='module')
def cart_model():
    return _cart_pole_model()


def test_input_matrix_report_against_the_analytic_maximum(cart_model):
    rep = cart_model.info['input_matrix']
    # B0 = B(0) = [0, 1/M, 0, -1/(l M)]
    B0 = np.array([[0.0], [1 / M], [0.0], [-1 / (LEN * M)]])
    np.testing.assert_allclose(cart_model.B, B0, rtol=0, atol=1e-9)
    np.testing.assert_allclose(rep['B0'], B0, rtol=0, atol=1e-9)
    # ||B(x) - B0||_2 depends on th alone and grows with |th| (1/D and cos th / D
    # both fall), so its maximum over |th| <= 0.3 is at the box's vertices
    # (sampled): ||[1/D - 1/M, 1/(l M) - cos(0.3)/(l D)]||, D = M + mp sin^2 0.3
    D = M + MP * np.sin(0.3) ** 2
    want = np.hypot(1 / D - 1 / M, 1 / (LEN * M) - np.cos(0.3) / (LEN * D))
    assert rep['max_deviation'] == pytest.approx(want, rel=1e-7)
    assert rep['relative'] == pytest.approx(want / np.linalg.norm(B0), rel=1e-7)
    assert abs(rep['argmax'][2]) == 0.3 and rep['mode'] == 'operating-point'
    # the force enters affinely (x'' is linear in u): no remainder
    assert rep['remainder'] < 1e-8
    assert rep['points'] == cart_model.lipschitz_estimate['points']
    # the reports are read-only and gathered in info
    assert cart_model.info['lipschitz'] is cart_model.lipschitz_estimate
    assert cart_model.info['operating_point'] is cart_model.operating_point
    with pytest.raises(TypeError):
        cart_model.info['input_matrix'] = None


def test_constant_mode_refuses_a_state_dependent_input_and_names_the_option():
    with pytest.raises(ValueError, match=r"constant input matrix .*x - xeq = \[.*"
                                         r"input_matrix='operating-point'"):
        nc.NCSModel.from_iosystem(_cart_pole_sys(), E=E_CART, region=REGION)
    with pytest.raises(ValueError, match="input_matrix must be one of"):
        nc.NCSModel.from_iosystem(_cart_pole_sys(), E=E_CART, input_matrix='frozen')


def test_nonlinear_input_remainder_against_tanh():
    # x0' = x1, x1' = -x0 - x1 + tanh(u): B(x) = 1 everywhere, the remainder
    # |tanh(u) - u| grows with |u|, so over |u| <= 0.5 it is 0.5 - tanh(0.5)
    sys = ct.nlsys(lambda t, x, u, p: np.array([x[1], -x[0] - x[1] + np.tanh(u[0])]),
                   None, inputs=1, states=2, outputs=2)
    with pytest.raises(ValueError, match='the input enters nonlinearly'):
        nc.NCSModel.from_iosystem(sys, E=[[0], [1]], input_region=0.5)
    model = nc.NCSModel.from_iosystem(sys, E=[[0], [1]], input_region=0.5,
                                      input_matrix='operating-point')
    rep = model.info['input_matrix']
    assert rep['max_deviation'] < 1e-9
    assert rep['remainder'] == pytest.approx(0.5 - np.tanh(0.5), rel=1e-7)
    assert abs(rep['remainder_argmax'][1][0]) == 0.5


def _reference_run(update, E, z, f, dt, x0):
    """solve_ivp of the user's equations, x' = F(x, z_k) + E f_k on [t_k, t_k+1)."""
    E = np.asarray(E, float)
    xs = [np.asarray(x0, float)]
    for k in range(z.shape[1] - 1):
        sol = solve_ivp(lambda t, x: update(t, x, z[:, k], None) + E @ f[:, k],
                        (k * dt, (k + 1) * dt), xs[-1], rtol=1e-11, atol=1e-13)
        xs.append(sol.y[:, -1])
    return np.array(xs).T


def test_the_loop_runs_the_true_plant(cart_model):
    """simulate_batch's loop against solve_ivp of the user's cart-pole, driven by
    the applied input z and fault f the loop recorded; the frozen model's loop
    (dynamics='model') is far from it, so the comparison can tell them apart.

    The reference is open loop on an unstable plant (pole eigenvalue sqrt(21.6)
    = 4.6 /s): the loop's integration error grows as exp(4.6 t), so the loop is
    sampled at dt = 1e-3 s (RK4's local error about 1e-14) over 1.5 s.
    """
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_pole_placement(cart_model, outputs=[0])
    dt = 1e-3
    kw = dict(runs=1, gains=gains, scenario='nofault', fault=[nc.Step(0.5, 0.2)],
              duration=1.5, dt=dt, store=('y', 'z', 'f'), metrics=False)
    res = simulate_batch(cart_model, **kw)
    z, f, y = res.signals['z'][0], res.signals['f'][0], res.signals['y'][0]
    assert not res.diverged[0] and np.abs(f).max() > 0 and np.abs(z).max() > 0.1
    ref = _reference_run(cart_pole_f, E_CART, z, f, dt, np.zeros(4))
    np.testing.assert_allclose(y, ref[[0, 2]], rtol=0, atol=1e-8)
    frozen = nc.create_plant_iosystem(cart_model, dt=dt, dynamics='model')
    y_model = simulate_batch(cart_model, plant=frozen, **kw).signals['y'][0]
    assert np.abs(y_model - ref[[0, 2]]).max() > 1e-3


def test_plant_block_truth_limits_disturbance_and_batches(cart_model):
    """One RK4 step of the block (saturated actuator, fault, disturbance) on a
    batch of runs, against solve_ivp of the user's equations per run (RK4's
    local error at dt = 1e-3 s is below 1e-13 here)."""
    lim = ActuatorLimits(1, umax=0.5)
    plant = nc.create_plant_iosystem(cart_model, dt=1e-3, limits=lim, disturbance=True)
    rng = np.random.default_rng(4)
    R = 5
    X = rng.uniform(-0.3, 0.3, (4, R))
    U = np.vstack([rng.uniform(-1, 1, (1, R)),        # z: beyond the limit 0.5
                   rng.uniform(-1, 1, (1, R)),        # f
                   rng.uniform(-0.1, 0.1, (4, R))])   # d
    batch = plant.updfcn(0.2, X, U, plant.params)
    for r in range(R):
        one = plant.updfcn(0.2, X[:, r], U[:, r], plant.params)
        np.testing.assert_allclose(batch[:, r], one, rtol=0, atol=1e-12)
        ua = np.clip(U[0, r], -0.5, 0.5)
        sol = solve_ivp(lambda t, x, r=r, ua=ua: cart_pole_f(t, x, [ua], None)
                        + np.asarray(E_CART)[:, 0] * U[1, r] + U[2:, r],
                        (0.2, 0.201), X[:, r], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(one, sol.y[:, -1], rtol=0, atol=1e-11)
    # outputs: y = x[[0, 2]] (twice) and the applied command
    out = plant.outfcn(0.2, X, U, plant.params)
    np.testing.assert_allclose(out[:2], X[[0, 2]], atol=1e-12)
    np.testing.assert_allclose(out[4], np.clip(U[0], -0.5, 0.5), atol=0)
    # continuous time, and the divergence check of one run
    cont = nc.create_plant_iosystem(cart_model)
    xdot = cont.updfcn(0.0, X[:, 0], U[:2, 0], cont.params)
    np.testing.assert_allclose(
        xdot, cart_pole_f(0, X[:, 0], U[:1, 0], None) + np.asarray(E_CART)[:, 0] * U[1, 0],
        rtol=0, atol=1e-12)
    with pytest.raises(SimulationDivergedError):
        cont.updfcn(1.0, np.full(4, 1e7), U[:2, 0], cont.params)


def test_dynamics_option_errors():
    robot = nc.single_link_robot()
    with pytest.raises(ValueError, match="dynamics='truth' needs a model with a true plant"):
        nc.create_plant_iosystem(robot, dynamics='truth')
    with pytest.raises(ValueError, match="dynamics must be 'truth' or 'model'; received 'x'"):
        nc.create_plant_iosystem(robot, dynamics='x')


def test_broadcast_detection_and_the_one_time_warning():
    X = np.random.default_rng(1).uniform(-0.3, 0.3, (4, 6))
    U = np.random.default_rng(2).uniform(-1, 1, (1, 6))
    # reference: the user's own function, one column at a time
    want = np.stack([cart_pole_f(0, X[:, r], U[:, r], None) for r in range(6)], axis=1)
    fast = _cart_pole_model()
    with warnings.catch_warnings():
        warnings.simplefilter('error')
        got = fast.truth(0.0, X, U)
        fast.g(0.0, X)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    assert fast.truth.__self__.broadcasts is True
    # the model pickles (process pools), truth and g with it
    again = pickle.loads(pickle.dumps(fast))
    np.testing.assert_allclose(again.truth(0.0, X, U), want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(again.g(0.0, X), fast.g(0.0, X), rtol=0, atol=0)

    slow = _cart_pole_model(cart_pole_f_scalar, name='scalar-cartpole')
    with pytest.warns(UserWarning, match=r"'scalar-cartpole' does not broadcast.*"
                                         r"us per call.*per simulated second"):
        got = slow.truth(0.0, X, U)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    with warnings.catch_warnings():
        warnings.simplefilter('error')       # once per model: no second warning
        slow.truth(0.0, X, U)
        slow.g(0.0, X)
        slow.with_lam(3.0).truth(0.0, X, U)
    assert slow.truth.__self__.broadcasts is False


@pytest.mark.parametrize('seed,n,m', [(0, 2, 1), (1, 4, 2), (2, 6, 3)])
def test_seeded_random_plants(seed, n, m):
    """F(x, u) = A (x - xe) + 0.1 tanh(W (x - xe)) + (B0 + sin(c.(x - xe)) B1) (u - ue):
    analytic linearisation, input mismatch, batched truth and one block step."""
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - 2 * np.eye(n)
    W = rng.standard_normal((n, n))
    B0, B1 = rng.standard_normal((n, m)), rng.standard_normal((n, m))
    r = rng.uniform(0.2, 1.0, n)
    c = rng.uniform(-1, 1, n)
    c /= np.abs(c) @ r                 # max of |c.x| over the box: 1 < pi/2
    xe, ue = rng.standard_normal(n), rng.standard_normal(m)

    def F(t, x, u, params):
        dx = x - (xe if x.ndim == 1 else xe[:, None])
        du = u - (ue if u.ndim == 1 else ue[:, None])
        return A @ dx + 0.1 * np.tanh(W @ dx) + B0 @ du + np.sin(c @ dx) * (B1 @ du)

    sys = ct.nlsys(F, lambda t, x, u, p: x[:1], inputs=m, states=n, outputs=1)
    model = nc.NCSModel.from_iosystem(sys, E=B0, xeq=xe, ueq=ue, region=r,
                                      input_matrix='operating-point')
    # linearisation: A + 0.1 W (tanh'(0) = 1), B0
    np.testing.assert_allclose(model.A, A + 0.1 * W, rtol=0, atol=1e-8)
    np.testing.assert_allclose(model.B, B0, rtol=0, atol=1e-8)
    # ||B(x) - B0|| = |sin(c.x)| ||B1||: largest at the vertex sign(c) r, sin(1) ||B1||
    rep = model.info['input_matrix']
    assert rep['max_deviation'] == pytest.approx(np.sin(1.0) * np.linalg.norm(B1, 2),
                                                 rel=1e-7)
    assert rep['relative'] == pytest.approx(
        rep['max_deviation'] / np.linalg.norm(B0, 2), rel=1e-12)
    # the truth in deviation coordinates, batched, against F column by column
    R = 7
    X, U = rng.uniform(-1, 1, (n, R)) * r[:, None], rng.uniform(-1, 1, (m, R))
    want = np.stack([F(0, xe + X[:, k], ue + U[:, k], None) for k in range(R)], axis=1)
    np.testing.assert_allclose(model.truth(0.0, X, U), want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.truth(0.0, X[:, 3], U[:, 3]), want[:, 3],
                               rtol=0, atol=1e-12)
    # the frozen model's g is the remainder at u = ue: F(xe + x, ue) - A x
    g_want = np.stack([F(0, xe + X[:, k], ue, None) for k in range(R)], axis=1) \
        - model.A @ X
    np.testing.assert_allclose(model.g(0.0, X), g_want, rtol=0, atol=1e-12)
    # one step of the sampled block (inputs z, f), against solve_ivp (dt = 1e-3 s:
    # RK4's local error (|eig| dt)^5 / 120 is below 1e-13)
    plant = nc.create_plant_iosystem(model, dt=1e-3)
    Fz = rng.uniform(-1, 1, (m, R))
    step = plant.updfcn(0.0, X, np.vstack([U, Fz]), plant.params)
    for k in range(2):
        sol = solve_ivp(lambda t, x, k=k: F(t, xe + x, ue + U[:, k], None) + B0 @ Fz[:, k],
                        (0.0, 1e-3), X[:, k], rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(step[:, k], sol.y[:, -1], rtol=0, atol=1e-11)
