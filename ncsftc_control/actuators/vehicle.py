# vehicle.py - an over-actuated planar hovercraft with four thrusters
r"""A planar hovercraft with four thrusters: three degrees of freedom, four inputs.

A small laboratory hovercraft (air-cushion vehicle) moves on a flat floor.
States :math:`x = (p_x, p_y, \psi, v_x, v_y, \omega)`: position (m),
heading (rad), velocities (m/s) and yaw rate (rad/s).  Four bidirectional
ducted-fan thrusters (force in N) sit on the hull:

* thrusters 0 and 1 push along the hull's x axis at lateral offsets
  :math:`y = +d` and :math:`y = -d`;
* thrusters 2 and 3 push along the hull's y axis at longitudinal offsets
  :math:`x = +a` and :math:`x = -a`.

The generalised force (surge and sway force, yaw moment) is
:math:`\tau = T u` with the thruster configuration matrix

.. math::

    T = \begin{bmatrix} 1 & 1 & 0 & 0 \\ 0 & 0 & 1 & 1 \\
                        -d & d & a & -a \end{bmatrix},

of rank 3: one input is redundant, so a single thruster failure can be
absorbed by the other three.  The dynamics, in the floor frame for headings
near zero (the rotation of the thrust with :math:`\psi` is neglected: the
reference keeps :math:`\psi = 0`; at a heading error :math:`\psi` the
neglected cross-coupling is :math:`|\sin\psi|` of the thrust, 1 % at
0.01 rad),

.. math::

    M \dot v = -c\, v - \mu\, m g \tanh(v / v_0) + T u + f,

with the linear air drag :math:`c` and the cushion (skirt) friction, a
smoothed Coulomb friction of coefficient :math:`\mu` whose Lipschitz
constant is :math:`\mu m g / v_0` per unit mass (it enters the translational
rows; the yaw row has linear damping only).  The faults :math:`f \in
\mathbb R^3` are generalised forces (``E`` maps them as the thrust does),
so every actuator fault has an additive equivalent in the range of ``E``
(:mod:`ncsftc_control.blocks.actuator`).  Outputs: :math:`(p_x, p_y, \psi)`.
"""

import numpy as np

from ..blocks.actuator import ActuatorLimits
from ..model import NCSModel

__all__ = ['hovercraft', 'hovercraft_virtual', 'HOVERCRAFT', 'hovercraft_limits', 'thruster_matrix']

#: Physical data of the hovercraft (SI units).
HOVERCRAFT = {
    'mass': 2.0,              # kg
    'inertia': 0.04,          # kg m^2, yaw
    'drag': 0.6,              # N s/m, linear air drag per translational axis
    'yaw_damping': 0.02,      # N m s/rad
    'friction': 0.02,         # skirt friction coefficient mu (-)
    'friction_speed': 0.2,    # m/s, smoothing speed v0 of the friction
    'gravity': 9.81,          # m/s^2
    'd': 0.12,                # m, lateral offset of thrusters 0 and 1
    'a': 0.15,                # m, longitudinal offset of thrusters 2 and 3
    'thrust_max': 2.5,        # N, magnitude limit per thruster
    'thrust_rate': 6.0,       # N/s, rate limit per thruster
}


def thruster_matrix(d=None, a=None):
    """The thruster configuration matrix T (generalised force per unit thrust).

    Parameters
    ----------
    d, a : float, optional
        Thruster offsets (m); default :data:`HOVERCRAFT`.

    Returns
    -------
    ndarray, shape (3, 4)
        Generalised forces per unit thrust (force x, force y, torque).

    """
    d = HOVERCRAFT['d'] if d is None else float(d)
    a = HOVERCRAFT['a'] if a is None else float(a)
    return np.array([[1.0, 1.0, 0.0, 0.0],
                     [0.0, 0.0, 1.0, 1.0],
                     [-d, d, a, -a]])


def hovercraft(lam=20.0):
    r"""Return the hovercraft as an :class:`~ncsftc_control.model.NCSModel`.

    Parameters
    ----------
    lam : float, optional
        Rate of the exponential network delay (default 20 /s: a mean delay
        of 50 ms, a radio link).

    Returns
    -------
    NCSModel
        N = 6, m = 4, p = 3, l = 3; ``model.thrusters`` is T.

    Examples
    --------
    >>> from ncsftc_control.actuators.vehicle import hovercraft
    >>> model = hovercraft()
    >>> model.n, model.m, model.p, model.l
    (6, 4, 3, 3)

    """
    h = HOVERCRAFT
    M = np.diag([h['mass'], h['mass'], h['inertia']])
    Minv = np.linalg.inv(M)
    damp = np.diag([h['drag'], h['drag'], h['yaw_damping']])
    A = np.block([[np.zeros((3, 3)), np.eye(3)],
                  [np.zeros((3, 3)), -Minv @ damp]])
    E = np.vstack([np.zeros((3, 3)), Minv])
    T = thruster_matrix()
    B = E @ T
    C = np.hstack([np.eye(3), np.zeros((3, 3))])
    fric = h['friction'] * h['gravity']        # mu g (acceleration, m/s^2)
    v0 = h['friction_speed']

    def g(t, x):
        out = np.zeros_like(x)
        out[3:5] = -fric * np.tanh(x[3:5] / v0)
        return out

    def g_jacobian(t, x):
        jac = np.zeros((6, 6))
        sech2 = 1.0 - np.tanh(np.asarray(x[3:5]) / v0) ** 2
        jac[3, 3] = -fric / v0 * sech2[0]
        jac[4, 4] = -fric / v0 * sech2[1]
        return jac

    model = NCSModel(A, B, C, E, g=g, gamma=fric / v0, lam=lam,
                     g_jacobian=g_jacobian, name='hovercraft')
    model.thrusters = T
    return model


def hovercraft_virtual(lam=20.0):
    r"""The hovercraft with the generalised force as its input (m = 3).

    The four-thruster model has an unobservable mode: the part of the
    network filter's state in the null space of T never reaches the hull.
    The state/fault observer and the FTC law are therefore designed on this
    model, whose input is the generalised force :math:`\tau = T u`
    (``B = E``); the filter commutes with T (the same rate on every
    channel), so its filter state is :math:`T z`.  A control allocation
    (:mod:`ncsftc_control.actuators.allocation`) maps the law's :math:`\tau` to the
    four thrusters.

    Parameters
    ----------
    lam : float, optional
        Network rate (default 20 /s).

    Returns
    -------
    NCSModel
        N = 6, m = 3, p = 3, l = 3.

    """
    full = hovercraft(lam)
    model = NCSModel(full.A, full.E, full.C, full.E, g=full._g, gamma=full.gamma,
                     lam=lam, g_jacobian=full._g_jacobian,
                     name='hovercraft-virtual')
    model.thrusters = full.thrusters
    return model


def hovercraft_limits():
    """The thrusters' magnitude and rate limits (:data:`HOVERCRAFT`).

    Returns
    -------
    ActuatorLimits
        The thrusters' limits.

    """
    return ActuatorLimits(4, umax=HOVERCRAFT['thrust_max'],
                          rate=HOVERCRAFT['thrust_rate'])
