"""Plants other than the robot, for tests of general code.

``cart_pole``: an inverted pendulum on a cart, m = 1 (see its docstring).

``random_jump_system``, ``random_chain``: a seeded random jump linear system
(a loop with a K-tap input buffer) and a random age chain, for the
moment-operator tests.

``two_pendulums``: two hanging pendulums (length 1 m, mass 1 kg, damping
0.5 N m s/rad) coupled by a torsion spring k = 2 N m/rad, a torque motor on
each, angles measured; faults are additive actuator faults (E = B).  States
[theta1, omega1, theta2, omega2]:

    theta_i'' = -9.81 sin(theta_i) - 0.5 theta_i' + 2 (theta_j - theta_i) + tau_i

The linear part holds -9.81 theta_i; g(x) = -9.81 (sin(theta_i) - theta_i)
in the omega rows.  Its Lipschitz constant over |theta_i| <= 0.5 rad (the
operating region) is 9.81 (1 - cos 0.5) = 1.2.
"""

import numpy as np

from ncsftc_control import NCSModel
from ncsftc_control.analysis.jumpsystem import JumpLinearSystem

G0, DAMP, SPRING = 9.81, 0.5, 2.0


def _g(t, x):
    x = np.asarray(x, dtype=float)
    out = np.zeros_like(x)
    out[1] = -G0 * (np.sin(x[0]) - x[0])
    out[3] = -G0 * (np.sin(x[2]) - x[2])
    return out


def two_pendulums(lam=2.0):
    """Two spring-coupled pendulums, m = l = p = 2, network rate `lam`."""
    A = np.array([[0, 1, 0, 0],
                  [-G0 - SPRING, -DAMP, SPRING, 0],
                  [0, 0, 0, 1],
                  [SPRING, 0, -G0 - SPRING, -DAMP]], dtype=float)
    B = np.array([[0, 0], [1, 0], [0, 0], [0, 1]], dtype=float)
    C = np.array([[1, 0, 0, 0], [0, 0, 1, 0]], dtype=float)
    return NCSModel(A, B, C, B.copy(), g=_g, gamma=G0 * (1 - np.cos(0.5)),
                    lam=lam, name='pendulums')


# ---------------------------------------------------------------------------
# inverted pendulum on a cart

CART_M, POLE_M, POLE_LEN, CART_DAMP = 1.0, 0.1, 0.5, 0.1
#: Angle range (rad) over which the cart-pole's Lipschitz constant holds.
CART_POLE_RANGE = 0.3
#: Coefficients of sin(theta) in the cart and pole acceleration rows.
_SIN_ROWS = np.array([0.0, -POLE_M * G0 / CART_M, 0.0,
                      (CART_M + POLE_M) * G0 / (CART_M * POLE_LEN)])


def _cart_pole_g(linear_gravity):
    def g(t, x):
        x = np.asarray(x, dtype=float)
        s = np.sin(x[2]) - (x[2] if linear_gravity else 0.0)
        return _SIN_ROWS.reshape((4,) + (1,) * (x.ndim - 1)) * s
    return g


def cart_pole(lam=2.0, *, linear_gravity=True):
    r"""Inverted pendulum on a cart, force input (m = 1), x and theta measured.

    Cart of mass M = 1 kg with viscous friction b = 0.1 N s/m, a pole of
    mass m_p = 0.1 kg concentrated at l = 0.5 m, theta measured from the
    upright, force u on the cart; the fault is an additive actuator fault
    (E = B).  States [x, x', theta, theta'].  Lagrange's equations,

        (M + m_p) x'' + m_p l (theta'' cos(theta) - theta'^2 sin(theta)) = u - b x'
        l theta'' = g sin(theta) - x'' cos(theta),

    are taken with the inertia coupling at the upright (cos(theta) = 1)
    and without the centripetal term m_p l theta'^2 sin(theta) (both exact
    to first order about the upright; the force still enters affinely, as
    eq. (1) needs).  Eliminating theta'' from the first and x'' from the
    second:

        x''     = (u - b x' - m_p g sin(theta)) / M
        theta'' = ((M + m_p) g sin(theta) - u + b x') / (M l)

    so sin(theta) enters two rows (x'' and theta'') while depending on one
    state (theta): c = [0, -m_p g/M, 0, (M + m_p) g/(M l)] =
    [0, -0.981, 0, 21.58].

    ``linear_gravity=True`` (default): A holds the linearised gravity
    (sin(theta) ~ theta) and g(x) = c (sin(theta) - theta).  Its Lipschitz
    constant: |g(x) - g(y)| = |c| |s(theta_x) - s(theta_y)| with
    s(theta) = sin(theta) - theta, |s'(theta)| = 1 - cos(theta) <= 1 - cos(r)
    over |theta| <= r = 0.3 rad (the operating range), so
    gamma = |c| (1 - cos 0.3) = 21.60 * 0.04466 = 0.965.

    ``linear_gravity=False``: A holds only the linear kinematics and
    friction, g(x) = c sin(theta), gamma = |c| = 21.60 (|d sin/d theta| <= 1
    everywhere).  Then (A, B) is not stabilisable (the cart and the pole are
    two double integrators driven by the same force) while the linearisation
    A + dg/dx(0) is controllable: pole placement designs on the latter.
    """
    c = _SIN_ROWS
    A = np.array([[0, 1, 0, 0],
                  [0, -CART_DAMP / CART_M, 0, 0],
                  [0, 0, 0, 1],
                  [0, CART_DAMP / (CART_M * POLE_LEN), 0, 0]], dtype=float)
    if linear_gravity:
        A[:, 2] += c
        gamma = float(np.linalg.norm(c) * (1 - np.cos(CART_POLE_RANGE)))
    else:
        gamma = float(np.linalg.norm(c))
    B = np.array([[0], [1 / CART_M], [0], [-1 / (CART_M * POLE_LEN)]])
    C = np.array([[1.0, 0, 0, 0], [0, 0, 1.0, 0]])
    return NCSModel(A, B, C, B.copy(), g=_cart_pole_g(linear_gravity),
                    gamma=gamma, lam=lam, name='cart_pole')


# ---------------------------------------------------------------------------
# the cart-pole as a user writes it: Lagrange's equations as a ct.nlsys

def cart_pole_lagrange_update(t, x, u, params):
    r"""Lagrange's equations of the cart-pole, the full coupling.

    .. math::
        \ddot x = \frac{u - b \dot x + m_p \sin\theta (l \dot\theta^2 - g \cos\theta)}
                       {M + m_p \sin^2\theta}, \qquad
        \ddot\theta = (g \sin\theta - \ddot x \cos\theta) / l

    (same constants as :func:`cart_pole`); the force enters through the
    state-dependent input matrix ``[0, 1/D, 0, -cos(theta)/(l D)]``,
    ``D = M + m_p sin^2(theta)``.  Written on rows of `x`, so it also
    evaluates a batch of states given as columns.
    """
    s, c = np.sin(x[2]), np.cos(x[2])
    xdd = ((u[0] - CART_DAMP * x[1] + POLE_M * s * (POLE_LEN * x[3] ** 2 - G0 * c))
           / (CART_M + POLE_M * s ** 2))
    return np.array([x[1], xdd, x[3], (G0 * s - xdd * c) / POLE_LEN])


def cart_pole_lagrange(lam=20.0):
    """The Lagrange cart-pole imported with ``input_matrix='operating-point'``.

    Box |x| <= 1 m, |x'| <= 1 m/s, |theta| <= 0.3 rad, |theta'| <= 1 rad/s;
    additive force fault (E = B(0)); cart position and angle measured.
    """
    import control as ct

    plant = ct.nlsys(cart_pole_lagrange_update, lambda t, x, u, params: x[[0, 2]],
                     inputs=['F'], states=['x', 'v', 'theta', 'omega'],
                     outputs=['x', 'theta'], name='cart_pole_lagrange')
    E = [[0.0], [1 / CART_M], [0.0], [-1 / (CART_M * POLE_LEN)]]
    return NCSModel.from_iosystem(plant, E=E, lam=lam, region=[1.0, 1.0, 0.3, 1.0],
                                  input_matrix='operating-point')


def random_jump_system(rng, nl, m, K, nw=2, scale=0.9):
    """A random loop with a K-tap input buffer, loop matrix of spectral radius `scale`."""
    Al = rng.standard_normal((nl, nl))
    Al *= scale / max(abs(np.linalg.eigvals(Al)))
    return JumpLinearSystem(
        Al=Al, Bz=0.3 * rng.standard_normal((nl, m)), Bl=rng.standard_normal((nl, nw)),
        Cu=0.3 * rng.standard_normal((m, nl)), Du=rng.standard_normal((m, nw)),
        Ce=rng.standard_normal((1, nl)), De=rng.standard_normal((1, nw)),
        Cf=np.zeros((0, nl)), K=K, m=m, dt=0.1,
        loop_states=tuple(f'x{i}' for i in range(nl)),
        inputs=tuple(f'w{i}' for i in range(nw)), errors=('e[0]',), variant='test')


def stationary(P):
    w, v = np.linalg.eig(P.T)
    pi = np.real(v[:, np.argmin(abs(w - 1))])
    return pi / pi.sum()


def random_chain(rng, K, kind, S=None):
    """(P, pi, age): 'renewal' (the 'newest' form), 'dense', or 'ages' (S > K states, repeated ages)."""
    if kind == 'renewal':
        # P_ij = a_j (i >= j), the rest of row i to i + 1 (the age grows)
        a = rng.uniform(0.05, 0.5, K)
        a /= a.sum()
        P = np.zeros((K, K))
        for i in range(K):
            P[i, :i + 1] = a[:i + 1]
            if i < K - 1:
                P[i, i + 1] = 1 - a[:i + 1].sum()
        age = np.arange(1, K + 1)
    elif kind == 'dense':
        P = rng.uniform(0, 1, (K, K))
        P /= P.sum(axis=1, keepdims=True)
        age = np.arange(1, K + 1)
    else:
        P = rng.uniform(0, 1, (S, S)) ** 4
        P /= P.sum(axis=1, keepdims=True)
        age = rng.integers(1, K + 1, S)
    return P, stationary(P), age
