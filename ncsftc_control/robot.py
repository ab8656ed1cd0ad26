# robot.py - the Section 5 example: a single-link flexible-joint robot
"""The paper's Section 5 example and every number the paper prints for it.

All numbers quoted from the paper live in this module, verbatim, with the
equation or section they come from.  :data:`PAPER_GAINS` holds the printed
gains as data only: the toolbox's defaults are designed, not copied (see
the "Deviations from the paper" section of the documentation).
"""

import numpy as np

from .model import NCSModel

__all__ = ['single_link_robot', 'PAPER_GAINS', 'PAPER_AUGMENTED',
           'PAPER_FAULT_CASES', 'ROBOT_GAMMA', 'ROBOT_SENSOR_NOISE_STD']

#: Lipschitz constant of g(t, x) = [0, 0, 0, -0.333 sin x3] (Section 5).
ROBOT_GAMMA = 0.333

#: Standard deviation of the robot's sensor noise (encoder grade: 0.5 mrad on
#: theta_m, 2 mrad/s on omega_m); not from the paper, which gives none.  The
#: ``case2-disturbed`` scenario reads it as the model's ``sensor_noise_std``.
ROBOT_SENSOR_NOISE_STD = (5e-4, 2e-3)

_A = [[0.0, 1.0, 0.0, 0.0],
      [-48.6, -1.25, 48.6, 0.0],
      [0.0, 0.0, 0.0, 10.0],
      [1.95, 0.0, -1.95, 0.0]]
_B = [[0.0], [21.6], [0.0], [0.0]]
_E = [[0.0], [12.5], [0.0], [0.0]]
_C = [[1.0, 0.0, 0.0, 0.0],
      [0.0, 1.0, 0.0, 0.0]]

#: The augmented matrices printed in Section 5 (eq. (9) with lambda = 1).
PAPER_AUGMENTED = {
    'Abar': np.array([[0, 1, 0, 0, 0],
                      [-48.6, -1.25, 48.6, 0, 21.6],
                      [0, 0, 0, 10, 0],
                      [1.95, 0, -1.95, 0, 0],
                      [0, 0, 0, 0, -1]], dtype=float),
    'Bbar': np.array([[0], [0], [0], [0], [1]], dtype=float),
    'Ebar': np.array([[0], [12.5], [0], [0], [0]], dtype=float),
    'Cbar': np.array([[1, 0, 0, 0, 0], [0, 1, 0, 0, 0]], dtype=float),
}

#: The gains printed in Section 5, verbatim, with where they belong.
#: ``L1`` is the observer gain written :math:`\bar L` in eq. (10); ``K1`` and
#: ``K2`` are the learning-law gains of eq. (10); ``L2`` and ``L3`` are the
#: FTC gains of eq. (28); ``P`` is the matrix printed as the solution of
#: LMI (34) (its upper triangle; the full symmetric matrix is stored).
PAPER_GAINS = {
    'L1': {'value': np.array([[10, 105.4],
                              [-5943, 58.5],
                              [-391.8, 6.2],
                              [105.2, 1.1],
                              [23.8, 1]], dtype=float),
           'equation': '(10)', 'role': 'observer gain Lbar'},
    'K1': {'value': np.array([[-0.48]]), 'equation': '(10)',
           'role': 'learning-law memory gain'},
    'K2': {'value': np.array([[0.032, 0.035]]), 'equation': '(10)',
           'role': 'learning-law residual gain'},
    'L2': {'value': np.array([[0.0758, 0.2848, -0.0262, -0.050, 0.1420]]),
           'equation': '(28)', 'role': 'state-feedback gain'},
    'L3': {'value': np.array([[1.8]]), 'equation': '(28)',
           'role': 'fault-compensation gain'},
    'P': {'value': np.array([
        [1.1518, 0.0089, -5.998, -0.0213, -0.1162],
        [0.0089, 0.0254, -0.0176, -0.0260, -0.0004],
        [-5.998, -0.0176, 0.6672, -0.1215, 0.0540],
        [-0.0213, -0.0260, -0.1215, 2.5170, -0.0976],
        [-0.1162, -0.0004, 0.0540, -0.0976, 1.1769]]),
          'equation': '(34)', 'role': 'Lyapunov matrix of LMI (34)'},
}

#: The fault profiles of Section 5 (Case 1 constant, Case 2 time-varying).
PAPER_FAULT_CASES = {
    'case1': 'f = 0 (t < 20), 0.5 (20 <= t < 50), 1.5 (t >= 50)',
    'case2': 'f = 0 (t < 20), 0.5 (20 <= t < 50), 1.5 - exp(-0.15 (t - 50)) '
             '(t >= 50)',
}


def _robot_g(t, x):
    # x of shape (4,) or (4, R): one state or a batch of them as columns
    out = np.zeros(np.shape(x))
    out[3] = -ROBOT_GAMMA * np.sin(x[2])
    return out


def _robot_g_jacobian(t, x):
    jac = np.zeros((4, 4))
    jac[3, 2] = -ROBOT_GAMMA * np.cos(x[2])
    return jac


def single_link_robot(lam=1.0):
    r"""Return the single-link flexible-joint robot of Section 5, eq. (35).

    States :math:`x = (\theta_m, \omega_m, \theta_1, \omega_1)`, outputs
    :math:`y = (\theta_m, \omega_m)`, one actuator input and one fault, with
    :math:`g(t, x) = [0, 0, 0, -0.333 \sin x_3]` and Lipschitz constant
    :math:`\gamma = 0.333`.

    Parameters
    ----------
    lam : float, optional
        Rate of the exponential network delay; the paper uses 1.

    Returns
    -------
    NCSModel
        The robot's model.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> robot.n, robot.m, robot.p, robot.l
    (4, 1, 2, 1)

    """
    model = NCSModel(_A, _B, _C, _E, g=_robot_g, gamma=ROBOT_GAMMA, lam=lam,
                     g_jacobian=_robot_g_jacobian, name='robot')
    model.sensor_noise_std = ROBOT_SENSOR_NOISE_STD
    return model
