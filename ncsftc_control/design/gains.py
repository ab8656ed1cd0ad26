# gains.py - the gain set of the loop and the exosystem it tracks
r"""The gain set of the standard loop: :class:`LoopGains`.

Every design of the package (pole placement, the LMI designs, the designs for
the packet channel) returns a :class:`LoopGains`, and every loop of the
package is built from one.  Here too: the learning period every design uses
by default (:data:`LEARNING_PERIOD`) and the exosystem of the paper's
reference (:func:`sine_exosystem`), the loop's initial exosystem state
(:func:`loop_exosystem_state`) and the peak of a signal on its orbit
(:func:`orbit_peak`); and :class:`LazyInfo`, the design information dict
whose costly entries are computed on first access.
"""

from collections.abc import MutableMapping
from dataclasses import dataclass, field

import numpy as np

from .._validation import as_matrix, as_scalar, as_vector
from ..defaults import DEFAULT_TAU1

__all__ = ['LoopGains', 'LazyInfo', 'LEARNING_PERIOD', 'sine_exosystem',
           'orbit_peak', 'loop_exosystem_state']

#: Learning period :math:`\tau_1` (s) of every design by default: the
#: sampling period of the learning law (10); the package's one default
#: (:data:`~ncsftc_control.defaults.DEFAULT_TAU1`).
LEARNING_PERIOD = DEFAULT_TAU1

# field: (rows, cols) in terms of the sizes nb, p, l, m, q
_GAIN_SHAPES = {'L': ('nb', 'p'), 'K1': ('l', 'l'), 'K2': ('l', 'p'),
                'L2': ('m', 'nb'), 'L3': ('m', 'l'), 'D': ('m', 'p'),
                'feedforward': ('m', 'q'), 'S': ('q', 'q'), 'Q': ('p', 'q')}

#: Keys of a gain set written by :meth:`LoopGains.as_dict`, besides ``Gamma``.
_GAIN_KEYS = ('L', 'K1', 'K2', 'tau1', 'L2', 'L3', 'D', 'feedforward', 'S', 'Q')


def _check_model_shapes(arr, sizes):
    """Check the gains whose shapes the model fixes (all but the exosystem's)."""
    for key, (r, c) in _GAIN_SHAPES.items():
        if 'q' in (r, c):
            continue
        shape = (sizes[r], sizes[c])
        if arr[key].shape != shape:
            raise ValueError(f"gains[{key!r}] must have shape {shape} for this "
                             f"model; received {arr[key].shape}")
        if not np.all(np.isfinite(arr[key])):
            raise ValueError(f"gains[{key!r}] must be finite")


def _exosystem_arrays(arr, m, p):
    """Return feedforward, S and Q of a written gain set in their 2-D shapes.

    A written exosystem of order 0 loses its shape (``S`` is ``[]``), so the
    shapes are read from ``S`` and the model's sizes `m` and `p`.
    """
    S, ff = arr['S'], arr['feedforward']
    q = S.shape[0] if S.ndim == 2 else 0
    ff = ff.reshape(m, -1) if ff.size else np.zeros((m, 0))
    return {'feedforward': ff, 'S': S.reshape(q, q), 'Q': arr['Q'].reshape(p, q)}


def _frozen_array(value, name):
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError):
        raise TypeError(f"LoopGains.{name} must be a real 2-D array; "
                        f"received {type(value).__name__}") from None
    if arr.ndim != 2:
        raise ValueError(f"LoopGains.{name} must be a 2-D array; received "
                         f"shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"LoopGains.{name} must be finite; received "
                         f"{arr.tolist()}")
    arr.setflags(write=False)
    return arr


@dataclass(frozen=True)
class LoopGains:
    r"""Every gain the standard loop needs, as read-only numpy arrays.

    Immutable: the fields cannot be reassigned and the arrays are
    read-only copies (so a cached default cannot be changed by a caller);
    use :func:`dataclasses.replace` for a modified copy.  The shapes are
    checked against each other when the object is built, with the sizes
    read from `L` (``n+m`` rows, ``p`` columns), `K1` (``l``), `L2`
    (``m`` rows) and `S` (``q``), and every entry must be finite.
    :meth:`as_dict` writes the gains as nested lists (JSON) and
    :meth:`from_dict` reads them back.

    Attributes
    ----------
    L : ndarray, shape (n+m, p)
        Observer gain :math:`\bar L` of eq. (10).
    K1 : ndarray, shape (l, l)
        Learning-law memory gain.
    K2 : ndarray, shape (l, p)
        Learning-law residual gain.
    tau1 : float
        Learning period (s).
    L2 : ndarray, shape (m, n+m)
        State-feedback gain of eq. (28).
    L3 : ndarray, shape (m, l)
        Fault-compensation gain of eq. (28).
    D : ndarray, shape (m, p)
        Output-error gain of eq. (28) (zero by default).
    feedforward : ndarray, shape (m, q)
        Reference feedforward :math:`u_{ff} = N w` on the exosystem state.
    S, Q : ndarray, shapes (q, q) and (p, q)
        Exosystem the feedforward was designed for.
    method : str
        How the gains were obtained.
    info : object
        Design information (certificates, eigenvalues), method dependent.
    w0 : ndarray, shape (q,), or None
        Initial exosystem state of the loop's reference,
        :math:`Y_d(t) = Q e^{St} w_0`; ``None`` (default): that of
        :func:`loop_exosystem_state` (``[0, 1]`` for ``q == 2``, zeros
        otherwise).  :attr:`loop_w0` is the state the loop starts at.

    Raises
    ------
    ValueError
        If a field has the wrong shape (the message names the field, the
        expected and the received shape) or is not finite, or `tau1` is
        not positive, or `w0` has not ``q`` finite entries.

    Examples
    --------
    A constant set-point :math:`Y_d = 0.5` (``S = 0``, ``w0 = [0.5]``):

    >>> import dataclasses
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> gains = nc.design_pole_placement(robot, S=[[0.0]], Q=[[1.0], [0.0]])
    >>> gains.loop_w0
    array([0.])
    >>> dataclasses.replace(gains, w0=[0.5]).loop_w0
    array([0.5])

    """

    L: np.ndarray
    K1: np.ndarray
    K2: np.ndarray
    tau1: float
    L2: np.ndarray
    L3: np.ndarray
    D: np.ndarray
    feedforward: np.ndarray
    S: np.ndarray
    Q: np.ndarray
    method: str = 'pole placement'
    info: object = field(default=None, repr=False, compare=False)
    w0: np.ndarray = None

    def __post_init__(self):
        arrays = {key: _frozen_array(getattr(self, key), key)
                  for key in _GAIN_SHAPES}
        sizes = {'nb': arrays['L'].shape[0], 'p': arrays['L'].shape[1],
                 'l': arrays['K1'].shape[0], 'm': arrays['L2'].shape[0],
                 'q': arrays['S'].shape[0]}
        for key, (r, c) in _GAIN_SHAPES.items():
            want = (sizes[r], sizes[c])
            if arrays[key].shape != want:
                raise ValueError(
                    f"LoopGains.{key} must have shape ({r}, {c}) = {want} "
                    f"(sizes from L {arrays['L'].shape}, K1 "
                    f"{arrays['K1'].shape}, L2 rows and S); received shape "
                    f"{arrays[key].shape}")
            object.__setattr__(self, key, arrays[key])
        if self.w0 is not None:
            w0 = as_vector(self.w0, 'LoopGains.w0 (initial exosystem state)',
                           sizes['q'])
            w0.setflags(write=False)
            object.__setattr__(self, 'w0', w0)
        tau1 = as_scalar(self.tau1, 'LoopGains.tau1', positive=True)
        object.__setattr__(self, 'tau1', tau1)
        if not isinstance(self.method, str):
            raise TypeError(f"LoopGains.method must be a str; received "
                            f"{type(self.method).__name__}")

    @property
    def Gamma(self):
        r"""Continuous learning rate :math:`\Gamma = K_2/\tau_1` (K1 = I form)."""
        return self.K2 / self.tau1

    @property
    def loop_w0(self):
        """Initial exosystem state the loop starts at: `w0` or the default.

        Returns
        -------
        ndarray, shape (q,)
            ``w0`` when set, else :func:`loop_exosystem_state` of ``q``.
        """
        if self.w0 is not None:
            return np.array(self.w0)
        return loop_exosystem_state(self.S.shape[0])

    def as_dict(self):
        """Return the gains as a dict of nested lists (JSON friendly).

        Returns
        -------
        dict
            ``L, K1, K2, L2, L3, D, feedforward, S, Q, Gamma`` as nested
            lists, ``tau1``, ``method`` and ``w0`` (a list, or None for
            the default initial exosystem state).

        """
        out = {}
        for key in _GAIN_SHAPES:
            out[key] = np.asarray(getattr(self, key)).tolist()
        out['Gamma'] = self.Gamma.tolist()
        out['tau1'] = float(self.tau1)
        out['method'] = self.method
        out['w0'] = None if self.w0 is None else self.w0.tolist()
        return out

    @classmethod
    def from_dict(cls, data, *, model=None):
        """Return the gains written by :meth:`as_dict` (its inverse).

        Parameters
        ----------
        data : dict
            ``L, K1, K2, tau1, L2, L3, D, feedforward, S, Q`` (nested lists
            or arrays), optionally ``method`` (default ``'file'``) and
            ``w0`` (absent or None: the default initial exosystem state,
            as files written before it existed); a ``Gamma`` entry is
            ignored (it is ``K2 / tau1``).
        model : NCSModel, optional
            The plant the gains are for: the shapes of ``L, K1, K2, L2, L3,
            D`` are then checked against its sizes.

        Returns
        -------
        LoopGains
            The gains (``info`` is None).

        Raises
        ------
        ValueError
            If a key is missing, or a gain has the wrong shape or is not
            finite, or ``w0`` has not ``q`` finite entries (the message
            names the key).

        Examples
        --------
        >>> import ncsftc_control as nc
        >>> robot = nc.single_link_robot()
        >>> gains = nc.design_pole_placement(robot)
        >>> back = nc.LoopGains.from_dict(gains.as_dict(), model=robot)
        >>> bool((back.L2 == gains.L2).all())
        True
        """
        missing = [k for k in _GAIN_KEYS if k not in data]
        if missing:
            raise ValueError(f"the design's 'gains' lacks {missing}")
        arr = {k: np.array(data[k], dtype=float) for k in _GAIN_SHAPES}
        if model is not None:
            sizes = {'nb': model.n + model.m, 'p': model.p, 'l': model.l,
                     'm': model.m}
            _check_model_shapes(arr, sizes)
            arr.update(_exosystem_arrays(arr, model.m, model.p))
        elif arr['S'].size == 0:
            arr['S'] = arr['S'].reshape(0, 0)     # an exosystem of order 0
        w0 = data.get('w0')
        return cls(tau1=float(data['tau1']), method=str(data.get('method', 'file')),
                   w0=None if w0 is None else np.array(w0, dtype=float), **arr)


def sine_exosystem(omega=1.0):
    r"""Exosystem of the paper's reference :math:`Y_d = [\sin t, \cos t]`.

    Parameters
    ----------
    omega : float, optional
        Angular frequency (1 rad/s in the paper).

    Returns
    -------
    S : ndarray, shape (2, 2)
        :math:`\dot w = S w` with :math:`w = [\sin \omega t, \cos \omega t]`.
    Q : ndarray, shape (2, 2)
        :math:`Y_d = Q w` (the identity).
    w0 : ndarray, shape (2,)
        Initial exosystem state ``[0, 1]``.

    """
    omega = as_scalar(omega, 'omega', positive=True)
    S = np.array([[0.0, omega], [-omega, 0.0]])
    return S, np.eye(2), np.array([0.0, 1.0])


def loop_exosystem_state(q):
    """Initial exosystem state of the loop's reference block for order `q`.

    ``[0, 1]`` for ``q == 2`` (``Yd = [sin t, cos t]``), zeros otherwise, as
    :func:`~ncsftc_control.blocks.reference.create_reference_iosystem`.

    Parameters
    ----------
    q : int
        Order of the exosystem.

    Returns
    -------
    ndarray, shape (q,)
        The initial exosystem state.
    """
    q = as_scalar(q, 'q', integer=True, nonnegative=True)
    return np.eye(q)[-1] if q == 2 else np.zeros(q)


def _exosystem_modes(S, w0):
    """``(evals, evecs, coef)`` of the orbit ``w(t) = V diag(e^{lt}) coef``."""
    evals, evecs = np.linalg.eig(S)
    scale = max(1.0, float(np.max(np.abs(evals)))) if evals.size else 1.0
    if evals.size and (np.linalg.cond(evecs) > 1e8
                       or np.any(evals.real > 1e-9 * scale)):
        raise ValueError(
            "S: the exosystem's orbit must be bounded (S diagonalisable with "
            "eigenvalues of non-positive real part) for a peak input to "
            f"exist; received S with eigenvalues {evals.round(6).tolist()}")
    return evals, evecs, np.linalg.solve(evecs, w0.astype(complex))


def orbit_peak(C, S, w0):
    r"""Upper bound on :math:`\sup_{t \ge 0} |C_j e^{St} w_0|`, per row `j`.

    With :math:`S = V \Lambda V^{-1}` and :math:`c = V^{-1} w_0`,
    :math:`C_j e^{St} w_0 = \sum_i (C_j v_i) c_i e^{\lambda_i t}`, so the
    sum of :math:`|C_j v_i c_i|` bounds it for every
    :math:`\mathrm{Re}\,\lambda_i \le 0`; the bound is the exact supremum
    for one frequency (and for incommensurate ones).

    Parameters
    ----------
    C : array_like, shape (k, q)
        Rows to bound.
    S : array_like, shape (q, q)
        Exosystem matrix (diagonalisable, no eigenvalue in the open right
        half plane).
    w0 : array_like, shape (q,)
        Initial exosystem state.

    Returns
    -------
    ndarray, shape (k,)
        The bound per row.

    Raises
    ------
    ValueError
        If the orbit is not bounded (or `S` is not diagonalisable).
    """
    S = as_matrix(S, 'S')
    q = S.shape[0]
    if S.shape != (q, q):
        raise ValueError(f"S must be square; received shape {S.shape}")
    C = as_matrix(C, 'C', (None, q), allow_empty=True)
    w0 = as_vector(w0, 'w0', q)
    if q == 0:
        return np.zeros(C.shape[0])
    _, evecs, coef = _exosystem_modes(S, w0)
    return np.abs((C @ evecs) * coef[None, :]).sum(axis=1)


class LazyInfo(MutableMapping):
    """A dict of design information whose costly entries are computed on access.

    Behaves as a ``dict`` (indexing, ``in``, ``get``, iteration, ``len``,
    assignment); an entry added by :meth:`add_lazy` is listed among the
    keys at once and computed by its function the first time its value
    is read, then cached (pole placement's ``info['peak_u']``).

    Parameters
    ----------
    *args, **kwargs
        Initial entries, as for ``dict``.

    Examples
    --------
    >>> info = LazyInfo(poles=[-1.0])
    >>> info.add_lazy('peak', lambda: 2.0)
    >>> sorted(info), info['peak']
    (['peak', 'poles'], 2.0)
    """

    def __init__(self, *args, **kwargs):
        self._data = dict(*args, **kwargs)
        self._lazy = {}

    def add_lazy(self, key, compute):
        """Add the entry `key`, computed by ``compute()`` on first access.

        Parameters
        ----------
        key : hashable
            The entry's key.
        compute : callable
            Called without arguments once, when the value is first read.

        Raises
        ------
        TypeError
            If `compute` is not callable.
        """
        if not callable(compute):
            raise TypeError(f"compute must be callable; received "
                            f"{type(compute).__name__}")
        self._data.pop(key, None)
        self._lazy[key] = compute

    def __getitem__(self, key):
        if key in self._lazy:
            self._data[key] = self._lazy.pop(key)()
        return self._data[key]

    def __setitem__(self, key, value):
        self._lazy.pop(key, None)
        self._data[key] = value

    def __delitem__(self, key):
        if key in self._lazy:
            del self._lazy[key]
        else:
            del self._data[key]

    def __iter__(self):
        yield from self._data
        yield from list(self._lazy)

    def __len__(self):
        return len(self._data) + len(self._lazy)

    def __contains__(self, key):
        return key in self._data or key in self._lazy

    def __repr__(self):
        shown = dict(self._data)
        shown.update({k: '<computed on first access>' for k in self._lazy})
        return f'LazyInfo({shown!r})'
