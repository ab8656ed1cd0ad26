"""Plants other than the robot, for tests of general code.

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
