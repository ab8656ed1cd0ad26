# model.py - the networked plant model and its augmented form (9)
r"""Model of a Lipschitz nonlinear networked control system.

The plant of the paper, eq. (1),

.. math::

    \dot x = A x + g(t, x) + B u(t - \tau) + E f(t), \qquad y = C x,

receives its actuator signal through a network whose delay
:math:`\tau \sim \mathrm{Exp}(\lambda)`.  The expected delayed input is the
first-order filter :math:`\lambda/(s + \lambda)` (eq. (4)-(8)); appending its
state :math:`z \in \mathbb R^m` gives the augmented model of eq. (9),

.. math::

    \dot{\bar x} = \bar A \bar x + \bar g(t, \bar x) + \bar B u + \bar E f,
    \qquad Y = \bar C \bar x,

with :math:`\bar A = [[A, B], [0, -\lambda I_m]]`,
:math:`\bar B = [0; \lambda I_m]`, :math:`\bar E = [E; 0]`,
:math:`\bar C = [C, 0]` and :math:`\bar g = [g; 0]`.
"""

import copy
import types

import numpy as np

from ._plantfit import fit_iosystem, probe_columns, warn_columns
from ._validation import as_matrix, as_scalar, as_vector, reject_kwargs

__all__ = ['NCSModel', 'AugmentedModel', 'pbh_observable', 'check_model']


class NCSModel:
    r"""Lipschitz nonlinear plant with an exponentially delayed input.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    B : array_like, shape (n, m)
        Actuator input matrix.
    C : array_like, shape (p, n)
        Output matrix.
    E : array_like, shape (n, l)
        Fault distribution matrix.
    g : callable, optional
        Nonlinear term ``g(t, x) -> ndarray (n,)``; zero if omitted.
    gamma : float, optional
        Lipschitz constant of `g` (``>= 0``): ``|g(t,x1)-g(t,x2)| <=
        gamma |x1 - x2|``.  Must be 0 when `g` is omitted.
    lam : float, optional
        Rate :math:`\lambda > 0` of the exponential network delay (mean
        delay ``1/lam`` seconds).  Default 1.
    g_jacobian : callable, optional
        ``g_jacobian(t, x) -> ndarray (n, n)``, the Jacobian of `g`.  If
        omitted it is computed by central differences.
    name : str, optional
        Name used for the plant block.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Attributes
    ----------
    n, m, p, l : int
        Numbers of states, inputs, outputs and faults.
    truth : callable or None
        The true plant, ``truth(t, x, u) -> xdot`` in deviation coordinates
        (states (n,) or (n, R), inputs (m,) or (m, R)), when it is not the
        model itself: set by :meth:`from_iosystem`, run by the plant block
        (:func:`~ncsftc_control.blocks.plant.create_plant_iosystem`) by
        default.  None for a model written by hand.
    sys : control.InputOutputSystem or None
        The imported python-control plant (:meth:`from_iosystem`).
    info : mapping
        Read-only reports of :meth:`from_iosystem` (``'lipschitz'``,
        ``'operating_point'``, ``'input_matrix'``); empty otherwise.

    Examples
    --------
    >>> import numpy as np
    >>> import ncsftc_control as nc
    >>> model = nc.NCSModel(A=[[0, 1], [-2, -3]], B=[[0], [1]],
    ...                     C=[[1, 0]], E=[[0], [1]], lam=2.0)
    >>> model.augmented().A.shape
    (3, 3)

    """

    def __init__(self, A, B, C, E, g=None, gamma=0.0, lam=1.0,
                 g_jacobian=None, name='plant', **kwargs):
        reject_kwargs(kwargs)
        self.A = as_matrix(A, 'A')
        n = self.A.shape[0]
        if self.A.shape != (n, n):
            raise ValueError(
                f"A must be square (n, n); received shape {self.A.shape}")
        self.B = as_matrix(B, 'B', (n, None))
        self.C = as_matrix(C, 'C', (None, n))
        self.E = as_matrix(E, 'E', (n, None))
        self.gamma = as_scalar(gamma, 'gamma', nonnegative=True)
        self.lam = as_scalar(lam, 'lam', positive=True)
        if g is None and self.gamma > 0:
            raise ValueError(
                f"gamma must be 0 when g is omitted (gamma is the Lipschitz "
                f"constant of g); received gamma={self.gamma!r} and g=None")
        if g is not None and not callable(g):
            raise TypeError(
                f"g must be a callable g(t, x) -> ndarray of shape ({n},); "
                f"received {type(g).__name__}")
        if g_jacobian is not None and not callable(g_jacobian):
            raise TypeError(
                f"g_jacobian must be a callable g_jacobian(t, x) -> ndarray "
                f"of shape ({n}, {n}); received {type(g_jacobian).__name__}")
        if not isinstance(name, str):
            raise TypeError(f"name must be a str; received {name!r}")
        self._g = g
        self._g_columns = None      # does g accept an (n, R) batch? (probed once)
        self._g_jacobian = g_jacobian
        self.name = name
        self.truth = None
        self.sys = None
        self.info = types.MappingProxyType({})
        if g is not None:
            val = np.asarray(g(0.0, np.zeros(n)), dtype=float)
            if val.shape != (n,):
                raise ValueError(
                    f"g(t, x) must return an array of shape ({n},); "
                    f"received shape {val.shape}")
            if not np.all(np.isfinite(val)):
                raise ValueError(f"g(0, 0) must be finite; received {val}")

    @classmethod
    def from_iosystem(cls, sys, E, *, lam=1.0, xeq=None, ueq=None, region=1.0,
                      samples=256, seed=0, name=None, input_matrix='constant',
                      input_region=1.0, **kwargs):
        r"""Build the model from a python-control plant (``ct.nlsys`` or ``ct.ss``).

        The plant :math:`\dot x = F(t, x, u)`, :math:`y = h(x)` is written as
        eq. (1) in deviation coordinates about the equilibrium
        :math:`(x_{eq}, u_{eq})`: :math:`A, B, C` are its linearisation
        (central differences of the dynamics and ``sys.output`` with the
        step :math:`2^{-20}`; the matrices themselves for ``ct.ss``), and
        :math:`g(t, x) = F(t, x_{eq} + x, u_{eq}) - A x` is the remainder.
        The output must be linear (checked at the sample points).

        The input: with ``input_matrix='constant'`` (default) eq. (1) holds
        exactly, so the input must enter affinely with a constant `B`:
        :math:`B(x) = \partial F / \partial u (x_{eq} + x, u_{eq})` must equal
        :math:`B_0 = B(0)` at every sample point and
        :math:`F(x, u_{eq} + u) - F(x, u_{eq}) - B(x) u` vanish on the input
        box :math:`|u_k| \le` `input_region`.  With
        ``input_matrix='operating-point'`` a plant whose input enters as
        :math:`B(x) u` (or nonlinearly) is accepted: the model takes
        :math:`B = B_0`, and ``model.info['input_matrix']`` reports how far
        the frozen model is from the plant over the box
        (``max_deviation`` :math:`= \max \|B(x) - B_0\|_2` over the sample
        points, its ``argmax``, ``relative`` to :math:`\|B_0\|_2`, and the
        largest non-affine ``remainder`` over the input box).  In both modes
        the plant itself is kept: ``model.truth(t, x, u)`` is
        :math:`F(t, x_{eq} + x, u_{eq} + u)` and ``model.sys`` is `sys`; the
        loops, batches and Monte Carlo runs of the model integrate the truth
        (:func:`~ncsftc_control.blocks.plant.create_plant_iosystem`,
        ``dynamics='truth'``), while the designs and the analyses use the
        model.  The certificates of a design hold for the model; for the
        plant they hold where the plant is the model (see the documentation
        page "Bringing your own plant").

        Batches: the update function of `sys` is called as python-control
        calls it (``sys.params`` merged) but without reshaping, so a function
        written with numpy operations on the rows (``x[0]``, ``u[0]``)
        evaluates a batch of R runs, states (n, R), in one call.  This is
        checked once, on the first batch, against column-by-column
        evaluation (to 1e-12); a function that does not broadcast is called
        once per run, with a one-time ``UserWarning`` stating the measured
        cost.

        The Lipschitz constant of `g` over the box
        :math:`|x_i| \le r_i` (`region`) is estimated as the largest spectral
        norm of the Jacobian of `g` over the box's vertices (up to 2^12 of
        them), its centre and `samples` seeded uniform points: by the mean
        value theorem the true constant is the supremum of that norm over the
        box, so the estimate is a lower bound, exact when the supremum is at a
        sampled point (a vertex, for the pendulum-type terms
        :math:`\sin\theta - \theta`).  It is reported in
        ``model.lipschitz_estimate``.  The input report uses the same points.

        Parameters
        ----------
        sys : control.NonlinearIOSystem or control.StateSpace
            Continuous-time plant with `m` inputs (the actuator signal) and
            `p` outputs, no direct feedthrough.
        E : array_like, shape (n, l)
            Fault distribution matrix (the fault is not an input of `sys`).
        lam : float, optional
            Network rate :math:`\lambda` (default 1).
        xeq, ueq : array_like, optional
            Equilibrium (default 0): :math:`F(0, x_{eq}, u_{eq}) = 0`.
        region : float or array_like, shape (n,), optional
            Half-widths :math:`r_i` of the box around `xeq` over which the
            Lipschitz constant and the input report are estimated (default 1).
        samples : int, optional
            Number of random sample points (default 256).
        seed : int, optional
            Seed of the sample points.
        name : str, optional
            Model name; default ``sys.name``.
        input_matrix : {'constant', 'operating-point'}, optional
            ``'constant'`` (default): the input must enter as a constant
            `B`; ``'operating-point'``: `B` is taken at the operating point
            and the mismatch reported (see above).
        input_region : float or array_like, shape (m,), optional
            Half-widths of the input box :math:`|u_k - u_{eq,k}|` over which
            the non-affine remainder is measured (default 1).
        **kwargs
            Unrecognised keywords raise ``TypeError`` (as in python-control).

        Returns
        -------
        NCSModel
            With ``truth`` and ``sys`` (above), ``lipschitz_estimate`` (dict:
            ``gamma``, ``region``, ``points``, ``argmax``, ``method``),
            ``operating_point`` (dict: ``xeq``, ``ueq``, ``yeq``) and
            ``info``, a read-only mapping of ``'lipschitz'``,
            ``'operating_point'`` and ``'input_matrix'`` (dict: ``mode``,
            ``B0``, ``max_deviation``, ``argmax``, ``relative``,
            ``input_region``, ``remainder``, ``remainder_argmax``,
            ``points``, ``method``).

        Raises
        ------
        ValueError
            If `sys` is not continuous, ``(xeq, ueq)`` is not an equilibrium,
            the output is not linear, `input_matrix` is not one of the modes,
            or (``input_matrix='constant'``) the input does not enter
            affinely with a constant matrix.

        Examples
        --------
        >>> import numpy as np
        >>> import control as ct
        >>> import ncsftc_control as nc
        >>> def f(t, x, u, params):
        ...     return np.array([x[1], -np.sin(x[0]) - 0.5 * x[1] + u[0]])
        >>> pend = ct.nlsys(f, None, inputs=1, states=2, outputs=2, name='pend')
        >>> model = nc.NCSModel.from_iosystem(pend, E=[[0], [1]], region=0.5)
        >>> model.A.round(6).tolist()
        [[0.0, 1.0], [-1.0, -0.5]]
        >>> round(model.gamma, 4)     # 1 - cos(0.5)
        0.1224

        A torque through a cos(theta) lever arm, u cos(x0), enters as B(x) u:

        >>> def f2(t, x, u, params):
        ...     return np.array([x[1], -np.sin(x[0]) + np.cos(x[0]) * u[0]])
        >>> lever = ct.nlsys(f2, None, inputs=1, states=2, outputs=2)
        >>> model = nc.NCSModel.from_iosystem(
        ...     lever, E=[[0], [1]], region=0.5, input_matrix='operating-point')
        >>> round(model.info['input_matrix']['max_deviation'], 4)  # 1 - cos(0.5)
        0.1224

        """
        reject_kwargs(kwargs)
        parts = fit_iosystem(sys, E, xeq=xeq, ueq=ueq, region=region,
                             samples=samples, seed=seed, name=name,
                             input_matrix=input_matrix,
                             input_region=input_region)
        model = cls(parts['A'], parts['B'], parts['C'], parts['E'],
                    g=parts['g'], gamma=parts['gamma'], lam=lam,
                    name=parts['name'])
        model.lipschitz_estimate = parts['lipschitz']
        model.operating_point = parts['operating_point']
        model.truth = parts['truth']
        model.sys = sys
        model.info = types.MappingProxyType({
            'lipschitz': model.lipschitz_estimate,
            'operating_point': model.operating_point,
            'input_matrix': parts['input_matrix']})
        return model

    def with_lam(self, lam):
        r"""Return a copy of the model with the network rate `lam`.

        Everything else is carried over: ``A, B, C, E``, `g` and its
        Jacobian, ``gamma``, ``name`` and every attribute set on the model
        (``sensor_noise_std``, ``lipschitz_estimate``, ``operating_point``,
        ``info``, ``truth``, ``sys``, ...).  None of these depends on the
        rate; the copy shares them with the model (the reports are read, not
        edited).

        Parameters
        ----------
        lam : float
            The new rate :math:`\lambda > 0` (1/s).

        Returns
        -------
        NCSModel
            The copy.

        Raises
        ------
        ValueError
            If `lam` is not a positive finite number.

        Examples
        --------
        >>> import ncsftc_control as nc
        >>> model = nc.single_link_robot()
        >>> fast = model.with_lam(50.0)
        >>> (fast.lam, fast.gamma == model.gamma, fast.name == model.name)
        (50.0, True, True)

        """
        lam = as_scalar(lam, 'lam', positive=True)
        out = copy.copy(self)
        out.lam = lam
        return out

    def __getstate__(self):
        # the read-only info view does not pickle: store its dict
        state = self.__dict__.copy()
        state['info'] = dict(self.info)
        return state

    def __setstate__(self, state):
        state = dict(state)
        state['info'] = types.MappingProxyType(state.get('info', {}))
        self.__dict__.update(state)

    # Sizes
    @property
    def n(self):
        """Number of plant states."""
        return self.A.shape[0]

    @property
    def m(self):
        """Number of control inputs."""
        return self.B.shape[1]

    @property
    def p(self):
        """Number of measured outputs."""
        return self.C.shape[0]

    @property
    def l(self):  # noqa: E743 - the paper's name for the fault dimension
        """Number of fault channels."""
        return self.E.shape[1]

    def g(self, t, x):
        """Evaluate the nonlinear term :math:`g(t, x)` (zeros if absent).

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (n,) or (n, R)
            Plant state, or R states as the columns of an array (a batch of
            runs).

        Returns
        -------
        ndarray, shape (n,) or (n, R)
            :math:`g(t, x)`, column by column for a batch.  A user's `g` that
            accepts an (n, R) array and returns (n, R) (numpy broadcasting)
            is called once per batch; any other `g` once per column.

        """
        x = np.asarray(x, dtype=float)
        if self._g is None:
            return np.zeros(x.shape)
        if x.ndim == 1:
            return np.asarray(self._g(t, x), dtype=float)
        if self._g_columns is None:
            self._g_columns = _accepts_columns(self._g, self.n, self.name)
        if self._g_columns:
            return np.asarray(self._g(t, x), dtype=float)
        out = np.empty(x.shape)
        for r in range(x.shape[1]):
            out[:, r] = self._g(t, x[:, r])
        return out

    def g_jacobian(self, t=0.0, x=None):
        """Jacobian of `g` at ``(t, x)`` (default ``x = 0``).

        Parameters
        ----------
        t : float, optional
            Time.
        x : ndarray, shape (n,), optional
            Plant state; zero if omitted.

        Returns
        -------
        ndarray, shape (n, n)
            The Jacobian of `g`.

        """
        n = self.n
        x = np.zeros(n) if x is None else as_vector(x, 'x', n)
        if self._g is None:
            return np.zeros((n, n))
        if self._g_jacobian is not None:
            return as_matrix(self._g_jacobian(t, x), 'g_jacobian(t, x)', (n, n))
        jac = np.zeros((n, n))
        h = 1e-6
        for k in range(n):
            dx = np.zeros(n)
            dx[k] = h
            jac[:, k] = (self.g(t, x + dx) - self.g(t, x - dx)) / (2 * h)
        return jac

    def augmented(self):
        """Return the augmented model of eq. (9).

        Returns
        -------
        AugmentedModel
            The augmented model.

        """
        return AugmentedModel(self)

    def is_observable(self):
        """Test whether (A, C) is observable (PBH test, :func:`pbh_observable`).

        Returns
        -------
        bool
            True if every mode of `A` is seen by `C`.
        """
        return pbh_observable(self.A, self.C)

    def is_controllable(self):
        """Test whether (A, B) is controllable (PBH test on the dual pair).

        Returns
        -------
        bool
            True if `B` reaches every mode of `A`.
        """
        return pbh_observable(self.A.T, self.B.T)

    def __repr__(self):
        return (f"NCSModel(n={self.n}, m={self.m}, p={self.p}, l={self.l}, "
                f"gamma={self.gamma:g}, lam={self.lam:g}, name={self.name!r})")


class AugmentedModel:
    r"""Augmented model of eq. (9): the plant with the delay filter state.

    Parameters
    ----------
    model : NCSModel
        The networked plant.

    Attributes
    ----------
    A, B, E, C : ndarray
        :math:`\bar A, \bar B, \bar E, \bar C` of eq. (9), of shapes
        (n+m, n+m), (n+m, m), (n+m, l), (p, n+m).
    model : NCSModel
        The original model.
    nbar : int
        Augmented state dimension ``n + m``.

    """

    def __init__(self, model):
        check_model(model)
        n, m, p, l = model.n, model.m, model.p, model.l
        lam = model.lam
        self.model = model
        self.nbar = n + m
        self.A = np.block([[model.A, model.B],
                           [np.zeros((m, n)), -lam * np.eye(m)]])
        self.B = np.vstack([np.zeros((n, m)), lam * np.eye(m)])
        self.E = np.vstack([model.E, np.zeros((m, l))])
        self.C = np.hstack([model.C, np.zeros((p, m))])

    def g(self, t, xbar):
        r"""Evaluate :math:`\bar g(t, \bar x) = [g(t, x); 0]`.

        Parameters
        ----------
        t : float
            Time.
        xbar : ndarray, shape (n+m,) or (n+m, R)
            Augmented state, or a batch of them as columns.

        Returns
        -------
        ndarray, shape (n+m,) or (n+m, R)
            :math:`\bar g(t, \bar x)`.

        """
        n = self.model.n
        xbar = np.asarray(xbar, dtype=float)
        out = np.zeros(xbar.shape)
        out[:n] = self.model.g(t, xbar[:n])
        return out

    def g_jacobian(self, t=0.0, xbar=None):
        r"""Jacobian of :math:`\bar g` at ``(t, xbar)`` (default 0).

        Parameters
        ----------
        t : float, optional
            Time.
        xbar : ndarray, shape (n+m,), optional
            Augmented state; zero if omitted.

        Returns
        -------
        ndarray, shape (n+m, n+m)
            The Jacobian of :math:`\bar g`.

        """
        n = self.model.n
        x = None if xbar is None else as_vector(xbar, 'xbar', self.nbar)[:n]
        jac = np.zeros((self.nbar, self.nbar))
        jac[:n, :n] = self.model.g_jacobian(t, x)
        return jac

    @property
    def A_lin(self):
        r""":math:`\bar A` plus the Jacobian of :math:`\bar g` at the origin."""
        return self.A + self.g_jacobian()

    @property
    def B_pinv(self):
        r""":math:`\bar B^* = \bar B^+`, the pseudo-inverse used in eq. (28)."""
        return np.linalg.pinv(self.B)

    def is_observable(self):
        r"""Test whether :math:`(\bar A, \bar C)` is observable (PBH test).

        Returns
        -------
        bool
            True if every mode of :math:`\bar A` is seen by :math:`\bar C`.
        """
        return pbh_observable(self.A, self.C)

    def is_controllable(self):
        r"""Test whether :math:`(\bar A, \bar B)` is controllable (PBH test).

        Returns
        -------
        bool
            True if :math:`\bar B` reaches every mode of :math:`\bar A`.
        """
        return pbh_observable(self.A.T, self.B.T)

    def joint_observable(self):
        r"""Test whether the joint state/fault pair is observable.

        The pair is :math:`([[\bar A, \bar E], [0, 0]], [\bar C, 0])`, the
        model a fault estimator with integral action (constant faults) uses.

        Returns
        -------
        bool
            True if the pair passes the PBH test.
        """
        return pbh_observable(*self.joint_matrices())

    def joint_matrices(self, linearized=False):
        r"""Return :math:`([[\bar A, \bar E], [0, 0]], [\bar C, 0])`.

        Parameters
        ----------
        linearized : bool, optional
            Use :attr:`A_lin` (with the Jacobian of :math:`\bar g` at the
            origin) in place of :math:`\bar A`.

        Returns
        -------
        Aa : ndarray, shape (n+m+l, n+m+l)
            Joint state matrix of the state and fault errors.
        Ca : ndarray, shape (p, n+m+l)
            Joint output matrix.

        """
        l = self.model.l
        A = self.A_lin if linearized else self.A
        Aa = np.block([[A, self.E],
                       [np.zeros((l, self.nbar)), np.zeros((l, l))]])
        Ca = np.hstack([self.C, np.zeros((self.C.shape[0], l))])
        return Aa, Ca

    def assumption_41_holds(self, tol=1e-9):
        r"""Check Assumption 4.1: rank [B̄, Ē] = rank B̄.

        Parameters
        ----------
        tol : float, optional
            Rank tolerance (singular values below it count as zero).

        Returns
        -------
        bool
            True if the fault enters where the input does (matched).
        """
        r1 = np.linalg.matrix_rank(np.hstack([self.B, self.E]), tol)
        return r1 == np.linalg.matrix_rank(self.B, tol)

    def __repr__(self):
        m = self.model
        return f"AugmentedModel(nbar={self.nbar}, m={m.m}, p={m.p}, l={m.l})"


def pbh_observable(A, C, tol=1e-9):
    r"""PBH test: True if :math:`\mathrm{rank}[\lambda I - A; C] = n` for every eigenvalue of `A`.

    Numerically robust where the rank of the observability matrix is not
    (its entries grow like :math:`\|A\|^{n-1}`).  Controllability of
    ``(A, B)`` is ``pbh_observable(A.T, B.T)``.

    Parameters
    ----------
    A : array_like, shape (n, n)
        State matrix.
    C : array_like, shape (p, n)
        Output matrix.
    tol : float, optional
        Relative tolerance on the smallest singular value.

    Returns
    -------
    bool
        True if every eigenvalue of `A` passes the PBH rank test.
    """
    A = as_matrix(A, 'A')
    n = A.shape[0]
    if A.shape != (n, n):
        raise ValueError(f"A must be square; received shape {A.shape}")
    C = as_matrix(C, 'C', (None, n))
    scale = max(1.0, np.linalg.norm(A, 2), np.linalg.norm(C, 2))
    for lam in np.linalg.eigvals(A):
        sv = np.linalg.svd(np.vstack([lam * np.eye(n) - A, C]), compute_uv=False)
        if sv[-1] < tol * scale:
            return False
    return True


def _accepts_columns(g, n, name):
    """True if ``g(t, X)`` on an (n, R) array equals g column by column.

    Agreement to 1e-12 of the values' size on three seeded columns; if it
    does not hold, a ``UserWarning`` names the model and the measured cost.
    """
    X = np.random.default_rng(0).standard_normal((n, 3))
    ok, seconds = probe_columns(lambda X: g(0.37, X),
                                lambda r: g(0.37, X[:, r]), (X,), 3)
    if not ok:
        warn_columns('g(t, x)', name, seconds)
    return ok


def check_model(model, name='model'):
    """Return `model` if it is an :class:`NCSModel`, else raise ``TypeError``.

    Parameters
    ----------
    model : object
        The value to check.
    name : str, optional
        Argument name used in the error message.

    Returns
    -------
    NCSModel
        `model`, checked.
    """
    if not isinstance(model, NCSModel):
        raise TypeError(
            f"{name} must be an NCSModel; received {type(model).__name__}")
    return model
