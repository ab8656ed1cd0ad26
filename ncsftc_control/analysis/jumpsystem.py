# jumpsystem.py - the sampled loop over the packet channel as a Markov jump linear system
r"""The sampled loop over the packet channel as a Markov jump linear system.

Under ``protocol='newest'`` with arrivals resolved on the grid
(:math:`dt = h`) the actuator applies :math:`z_k = u_{k - d_k}`, where the
age :math:`d_k \ge 1` of the applied packet is a Markov chain
(:mod:`~ncsftc_control.analysis.agechain`).  Appending the last :math:`K` controller
outputs to the loop's state,

.. math::

    X_k = [\,x_k,\ \hat x_k,\ Z_k,\ u_{k-1},\ \dots,\ u_{k-K}\,],

the loop is a Markov jump linear system

.. math::

    X_{k+1} = A_{s_k} X_k + B_w w_k, \qquad e_k = C_e X_k + D_e w_k,

whose modes :math:`A_s = A_0 + B_z S_{d(s)}` differ only in which delayed
input :math:`S_{d} X_k = u_{k-d}` feeds the plant, with the exogenous
signals :math:`w = [f, d, v, y_d, w_{ref}]` (fault, disturbance, noise,
reference and exosystem state) and the tracking error
:math:`e = y - y_d`.

Nothing of the loop is written here: :func:`loop_jump_system` builds the
standard sampled blocks (:func:`~ncsftc_control.loop.closedloop.loop_blocks`:
plant, learning observer, FTC law) on a linear copy of the model, joins them
with :func:`control.interconnect` with the actuator signal ``z`` and the
exogenous signals as inputs, and reads the matrices off with
:func:`control.linearize` (exact for a linear loop).  Two linear copies:

* ``'small-signal'``: :math:`g` replaced by its Jacobian at the origin
  (the linearisation of the nonlinear loop);
* ``'large-signal'``: :math:`g` dropped (its Jacobian left out; a bounded
  :math:`g` such as :math:`\sin x_3` acts as a bounded input).
"""

import warnings
from dataclasses import dataclass

import numpy as np
from control import interconnect, linearize

from .._validation import as_scalar
from ..design.gains import LoopGains
from ..loop.closedloop import loop_blocks
from ..model import NCSModel, check_model

__all__ = ['JumpLinearSystem', 'loop_jump_system', 'linear_copy', 'LINEARIZATIONS']

#: Linearisations accepted by :func:`loop_jump_system` (its ``variant``).
LINEARIZATIONS = ('small-signal', 'large-signal')


def __getattr__(name):  # noqa: N807 - the module hook's name
    # VARIANTS: the old name of LINEARIZATIONS (studies.actuator_study has
    # its own VARIANTS, the allocation variants)
    if name == 'VARIANTS':
        warnings.warn(f"{__name__}.VARIANTS is deprecated: it is "
                      f"{__name__}.LINEARIZATIONS (the old name works until "
                      "version 0.3)", DeprecationWarning, stacklevel=2)
        return LINEARIZATIONS
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def _check_linearization(variant):
    """Raise ValueError unless `variant` is one of :data:`LINEARIZATIONS`."""
    if variant not in LINEARIZATIONS:
        raise ValueError(f"variant must be one of {list(LINEARIZATIONS)}; received "
                         f"{variant!r}")
    return variant


def linear_copy(model, variant='small-signal'):
    r"""A linear copy of `model`: g replaced by its Jacobian at 0, or dropped.

    Parameters
    ----------
    model : NCSModel
        The plant.
    variant : {'small-signal', 'large-signal'}, optional
        ``'small-signal'``: :math:`A + \\partial g / \\partial x (0, 0)`;
        ``'large-signal'``: :math:`A` (g left out).

    Returns
    -------
    NCSModel
        Without ``g``; same B, C, E, lam, name and ``sensor_noise_std``.

    """
    check_model(model)
    _check_linearization(variant)
    A = model.A + (model.g_jacobian(0.0) if variant == 'small-signal' else 0.0)
    out = NCSModel(A, model.B, model.C, model.E, lam=model.lam,
                   name=model.name)
    out.sensor_noise_std = getattr(model, 'sensor_noise_std', None)
    return out


@dataclass(frozen=True, eq=False)
class JumpLinearSystem:
    r"""A loop with a tapped input buffer whose modes select the tap.

    .. math::

        x^l_{k+1} &= A_l x^l_k + B_z u_{k-d(s_k)} + B_l w_k, \\
        u_k &= C_u x^l_k + D_u w_k, \\
        e_k &= C_e x^l_k + D_e w_k,

    with the buffer :math:`[u_{k-1}, \dots, u_{k-K}]` appended to the loop
    state :math:`x^l` (plant, observer and learning-law states).

    Attributes
    ----------
    Al, Bz, Bl, Cu, Du, Ce, De, Cf : ndarray
        Loop matrices (``Cf``: the fault estimate ``fhat = Cf x^l``).
    K : int
        Buffer length (largest age, in steps).
    m : int
        Number of inputs.
    dt : float
        Step (s).
    loop_states, inputs, errors : tuple of str
        Labels of :math:`x^l`, of :math:`w` and of :math:`e`.
    variant : str
        Linearisation (:data:`LINEARIZATIONS`).

    """

    Al: np.ndarray
    Bz: np.ndarray
    Bl: np.ndarray
    Cu: np.ndarray
    Du: np.ndarray
    Ce: np.ndarray
    De: np.ndarray
    Cf: np.ndarray
    K: int
    m: int
    dt: float
    loop_states: tuple
    inputs: tuple
    errors: tuple
    variant: str

    @property
    def nl(self):
        """Number of loop states."""
        return self.Al.shape[0]

    @property
    def nx(self):
        """Number of states of the jump system (loop plus buffer)."""
        return self.nl + self.K * self.m

    @property
    def nw(self):
        """Number of exogenous inputs."""
        return self.Bl.shape[1]

    def mode_matrix(self, age):
        """The dense state matrix :math:`A_s` of a mode applying age `age`.

        Parameters
        ----------
        age : int
            Age of the applied input, ``1 .. K`` (0: nothing applied yet).

        Returns
        -------
        ndarray, shape (nx, nx)
            The mode's state matrix :math:`A_s`.

        """
        age = as_scalar(age, 'age', integer=True, nonnegative=True)
        if age > self.K:
            raise ValueError(f"age must be in 0 .. K={self.K}; received {age}")
        nl, m, K = self.nl, self.m, self.K
        A = np.zeros((self.nx, self.nx))
        A[:nl, :nl] = self.Al
        if age:
            A[:nl, nl + (age - 1) * m:nl + age * m] = self.Bz
        A[nl:nl + m, :nl] = self.Cu
        A[nl + m:, nl:nl + (K - 1) * m] = np.eye((K - 1) * m)
        return A

    @property
    def Bw(self):
        """Dense exogenous input matrix, shape (nx, nw)."""
        out = np.zeros((self.nx, self.nw))
        out[:self.nl] = self.Bl
        out[self.nl:self.nl + self.m] = self.Du
        return out

    @property
    def Cx(self):
        """Dense tracking-error output matrix, shape (ne, nx)."""
        out = np.zeros((self.Ce.shape[0], self.nx))
        out[:, :self.nl] = self.Ce
        return out

    def apply(self, M, age):
        r"""Left-multiply stacked matrices by their modes: :math:`A_{s} M_s`.

        Uses the structure (a loop plus a shift register), never the dense
        :math:`A_s`.

        Parameters
        ----------
        M : ndarray, shape (S, nx, c)
            Stacked matrices.
        age : ndarray of int, shape (S,)
            Age (1 .. K; 0 for "nothing applied") of each slice's mode.

        Returns
        -------
        ndarray, shape (S, nx, c)
            The products :math:`A_s M_s`.

        """
        nl, m, K = self.nl, self.m, self.K
        S, _, c = M.shape
        out = np.empty_like(M)
        Ml = M[:, :nl]
        Mt = M[:, nl:].reshape(S, K, m, c)
        sel = Mt[np.arange(S), np.maximum(age, 1) - 1]
        if np.any(age == 0):
            sel = np.where((age == 0)[:, None, None], 0.0, sel)
        out[:, :nl] = np.matmul(self.Al, Ml) + np.matmul(self.Bz, sel)
        ot = out[:, nl:].reshape(S, K, m, c)
        ot[:, 0] = np.matmul(self.Cu, Ml)
        ot[:, 1:] = Mt[:, :-1]
        return out

    def apply_transpose(self, M, age):
        r"""Left-multiply stacked matrices by the transposed modes: :math:`A_s^T M_s`.

        Parameters
        ----------
        M : ndarray, shape (S, nx, c)
            Stacked matrices.
        age : ndarray of int, shape (S,)
            Age (1 .. K; 0 for "nothing applied") of each slice's mode.

        Returns
        -------
        ndarray, shape (S, nx, c)
            The products :math:`A_s^T M_s`.

        """
        nl, m, K = self.nl, self.m, self.K
        S, _, c = M.shape
        out = np.empty_like(M)
        Ml = M[:, :nl]
        Mt = M[:, nl:].reshape(S, K, m, c)
        out[:, :nl] = np.matmul(self.Al.T, Ml) + np.matmul(self.Cu.T, Mt[:, 0])
        ot = out[:, nl:].reshape(S, K, m, c)
        ot[:, :-1] = Mt[:, 1:]
        ot[:, -1] = 0.0
        add = np.matmul(self.Bz.T, Ml)
        rows = np.nonzero(age > 0)[0]
        ot[rows, age[rows] - 1] += add[rows]
        return out

    def apply_right(self, M, age):
        r"""Right-multiply stacked matrices by their transposed modes: :math:`M_s A_s^T`.

        Parameters
        ----------
        M : ndarray, shape (S, r, nx)
            Stacked matrices.
        age : ndarray of int, shape (S,)
            Age (1 .. K; 0 for "nothing applied") of each slice's mode.

        Returns
        -------
        ndarray, shape (S, r, nx)
            The products :math:`M_s A_s^T`.

        """
        # M A^T = (A M^T)^T: the structure lives in :meth:`apply` alone
        return np.swapaxes(self.apply(np.swapaxes(M, 1, 2), age), 1, 2)

    def apply_right_transpose(self, M, age):
        r"""Right-multiply stacked matrices by their modes: :math:`M_s A_s`.

        Parameters
        ----------
        M : ndarray, shape (S, r, nx)
            Stacked matrices.
        age : ndarray of int, shape (S,)
            Age (1 .. K; 0 for "nothing applied") of each slice's mode.

        Returns
        -------
        ndarray, shape (S, r, nx)
            The products :math:`M_s A_s`.

        """
        # M A = (A^T M^T)^T: the structure lives in :meth:`apply_transpose`
        return np.swapaxes(self.apply_transpose(np.swapaxes(M, 1, 2), age), 1, 2)

    def _tap_rows(self, age):
        """Index (S, m) of the rows of tap ``age`` in the state, per slice."""
        return self.nl + (np.maximum(age, 1) - 1)[:, None] * self.m \
            + np.arange(self.m)[None, :]

    def _new_rows(self):
        r"""``(H, F)``: the new rows :math:`R = [H\ \ F e_d^T]` of every mode.

        The first ``nl + m`` rows of :math:`A_s` (the new loop state and the
        new tap 1) read the loop state through ``H = [Al; Cu]`` and the
        applied tap through ``F = [Bz; 0]``; the other rows shift the taps.
        """
        cache = self.__dict__.get('_rows_cache')
        if cache is None:
            H = np.vstack([self.Al, self.Cu])
            F = np.vstack([self.Bz, np.zeros((self.m, self.m))])
            cache = (H, F, np.ascontiguousarray(H.T), np.ascontiguousarray(F.T))
            object.__setattr__(self, '_rows_cache', cache)   # frozen dataclass
        return cache

    def congruence(self, Q, age, out=None, mix=None):
        r"""Stacked :math:`A_s Q_s A_s^T`, or their mixture :math:`\sum_s P_{sj} A_s Q_s A_s^T`.

        The rows of :math:`A_s` past the new ones only shift the taps, so
        three quarters of the result (the taps against the taps) are `Q`'s
        own block moved by one tap: in the row-major layout that is a
        constant offset ``m (nx + 1)`` of the flattened slices, and it is
        written (mixed, if `mix` is given) straight to its place in `out`,
        without an intermediate.  The new rows are then computed from the
        mixed loop rows of `Q` and its mixed applied-tap rows (mixing is
        linear, so it commutes with the mode-independent products).

        Parameters
        ----------
        Q : ndarray, shape (S, nx, nx)
            Stacked symmetric matrices.
        age : ndarray of int, shape (S,), entries 1 .. K
            Age of each slice's mode.
        out : ndarray, shape (S, nx, nx), optional
            Where to write the result (C-contiguous, not `Q` itself).
        mix : callable, optional
            ``mix(src, dst)`` writes :math:`\sum_s P_{sj}\, src_s` into
            ``dst[j]`` for 2-D arrays of shape (S, n) (rows may be strided
            views); default the identity (no mixing: the plain products).

        Returns
        -------
        ndarray, shape (S, nx, nx)
            The products :math:`A_s Q_s A_s^T`, mixed by `mix` if given (in
            `out` if given).

        """
        nl, m = self.nl, self.m
        S, nx, _ = Q.shape
        nn, n2, off = nl + m, nx * nx, m * (nx + 1)
        Q, Y, mix = _congruence_buffers(Q, out, mix, 'Q')
        H, F, Ht, Ft = self._new_rows()
        # the shifted taps: Y[nn + a, nn + b] = Q[nl + a, nl + b], mixed
        mix(Q.reshape(S, n2)[:, :n2 - off], Y.reshape(S, n2)[:, off:])
        # the same pass mixed Q's loop rows (against the loop and taps 1 .. K-1)
        # into Y[m:nn, m:]: read them before the new rows overwrite them
        Zl = Y[:, m:nn, m:].copy()
        rows = self._tap_rows(age)
        # rows of the applied tap and its diagonal block, mixed together
        g = np.empty((S, m, nx + m))
        g[:, :, :nx] = Q[np.arange(S)[:, None], rows]
        g[:, :, nx:] = np.take_along_axis(g[:, :, :nx], rows[:, None, :], axis=2)
        Wg = np.empty_like(g)
        mix(g.reshape(S, -1), Wg.reshape(S, -1))
        # mixed R Q, columns of the loop and taps 1 .. K-1
        Gn = np.matmul(H, Zl)
        Gn += np.matmul(F, Wg[:, :, :nx - m])
        Y[:, :nn, nn:] = Gn[:, :, nl:]
        Y[:, nn:, :nn] = np.swapaxes(Gn[:, :, nl:], 1, 2)
        # new-new block: sum P (G R^T) = Gn_loop H^T + (H c + F t) F^T, with
        # c = Q[loop, tap] (mixed: Wg's loop columns) and t = Q[tap, tap]
        NN = np.matmul(Gn[:, :, :nl], Ht)
        ct = np.matmul(H, np.swapaxes(Wg[:, :, :nl], 1, 2))
        ct += np.matmul(F, Wg[:, :, nx:])
        NN += np.matmul(ct, Ft)
        # symmetric by construction: G R^T is symmetric only up to rounding,
        # and the rounding's antisymmetric part, fed back, can grow faster
        # than T's own modes (the formula is not T off the symmetric matrices)
        NN += np.swapaxes(NN, 1, 2)
        NN *= 0.5
        Y[:, :nn, :nn] = NN
        return Y

    def congruence_transpose(self, V, age, out=None, mix=None):
        r"""Stacked :math:`A_s^T V_s A_s`, or :math:`A_s^T (\sum_j P_{sj} V_j) A_s`.

        The transpose of :meth:`congruence`'s layout: the taps-taps block
        of the (mixed) `V` is written straight to its place in `out`, moved
        back by one tap, and only the rows and columns of the loop and of
        the applied tap are computed.

        Parameters
        ----------
        V : ndarray, shape (S, nx, nx)
            Stacked symmetric matrices.
        age : ndarray of int, shape (S,), entries 1 .. K
            Age of each slice's mode.
        out : ndarray, shape (S, nx, nx), optional
            Where to write the result (C-contiguous, not `V` itself).
        mix : callable, optional
            ``mix(src, dst)`` writes :math:`\sum_j P_{sj}\, src_j` into
            ``dst[s]`` for 2-D arrays of shape (S, n), applied to `V` before
            the congruence; default the identity.

        Returns
        -------
        ndarray, shape (S, nx, nx)
            The products :math:`A_s^T V_s A_s` (of the mixed `V` if `mix`
            is given; in `out` if given).

        """
        nl, m = self.nl, self.m
        S, nx, _ = V.shape
        nn, n2, off = nl + m, nx * nx, m * (nx + 1)
        V, Out, mix = _congruence_buffers(V, out, mix, 'V')
        H, F, Ht, Ft = self._new_rows()
        Of = Out.reshape(S, n2)
        # Out[nl + a, nl + b] = W[nn + a, nn + b] (W the mixed V), in place
        mix(V.reshape(S, n2)[:, off:], Of[:, :n2 - off])
        # W's first nn rows: the first m(nx + 1) entries mixed apart, the
        # rest read from where the pass above put them
        Wn = np.empty((S, nn * nx))
        mix(V.reshape(S, n2)[:, :off], Wn[:, :off])
        Wn[:, off:] = Of[:, :nn * nx - off]
        Wn = Wn.reshape(S, nn, nx)
        U = slice(nl, nx - m)                        # old taps 1 .. K-1
        Out[:, :nl, nx - m:] = 0.0
        Out[:, U, nx - m:] = 0.0
        Out[:, nx - m:, :] = 0.0
        rows = self._tap_rows(age)
        ar = np.arange(S)[:, None]
        # W_UN R and its transpose: R's nonzero columns are the loop and tap d
        WUN = np.swapaxes(Wn[:, :, nn:], 1, 2)                  # (S, r, nn)
        loopcols = np.matmul(WUN, H)
        tapcols = np.matmul(WUN, F)                             # (S, r, m)
        Out[:, U, :nl] = loopcols
        Out[:, :nl, U] = np.swapaxes(loopcols, 1, 2)
        r = WUN.shape[1]
        ri = np.arange(nl, nl + r)[None, :, None]
        Out[ar[:, :, None], ri, rows[:, None, :]] += tapcols
        Out[ar[:, :, None], rows[:, None, :], ri] += tapcols
        # R^T W_NN R: rows and columns of the loop and tap d only, computed
        # as a symmetric matrix (lower blocks the transposes of the upper
        # ones), as in :meth:`congruence`
        WNN = Wn[:, :, :nn]
        C_l = np.matmul(WNN, H)
        C_t = np.matmul(WNN, F)                                 # (S, nn, m)
        ll = np.matmul(Ht, C_l)
        ll += np.swapaxes(ll, 1, 2)
        ll *= 0.5
        lt = np.matmul(Ht, C_t)
        tt = np.matmul(Ft, C_t)
        tt = (tt + np.swapaxes(tt, 1, 2)) / 2
        Out[:, :nl, :nl] = ll
        Out[ar[:, :, None], np.arange(nl)[None, :, None], rows[:, None, :]] += lt
        Out[ar[:, :, None], rows[:, :, None], np.arange(nl)[None, None, :]] += \
            np.swapaxes(lt, 1, 2)
        Out[ar[:, :, None], rows[:, :, None], rows[:, None, :]] += tt
        return Out

    def simulate(self, ages, W, X0=None):
        r"""Simulate :math:`X_{k+1} = A_{d_k} X_k + B_w w_k` on a given age path.

        Parameters
        ----------
        ages : array_like of int, shape (N,)
            Age of the applied input at each step (0: nothing applied yet,
            the actuator outputs 0).
        W : array_like, shape (N, nw)
            Exogenous inputs, in the order of :attr:`inputs`.
        X0 : array_like, shape (nx,), optional
            Initial state (default 0).

        Returns
        -------
        dict
            ``e`` (N, ne), ``u`` (N, m), ``fhat`` (N, l), ``z`` (N, m) and
            ``X`` (N, nx).

        """
        ages = np.asarray(ages)
        W = np.asarray(W, dtype=float)
        N = ages.size
        if ages.ndim != 1 or ages.dtype.kind not in 'iu':
            raise ValueError(f"ages must be a 1-D integer array; received "
                             f"dtype {ages.dtype} and shape {ages.shape}")
        if np.any(ages < 0) or np.any(ages > self.K):
            raise ValueError(f"ages must be in 0 .. K={self.K}; received "
                             f"{ages.min()} .. {ages.max()}")
        if W.shape != (N, self.nw):
            raise ValueError(f"W must have shape ({N}, {self.nw}); received "
                             f"{W.shape}")
        X = np.zeros(self.nx) if X0 is None else np.asarray(X0, dtype=float)
        nl, m = self.nl, self.m
        Xs = np.empty((N, self.nx))
        z = np.zeros((N, m))
        Bw = self.Bw
        for k in range(N):
            Xs[k] = X
            if ages[k]:
                z[k] = X[nl + (ages[k] - 1) * m:nl + ages[k] * m]
            X = self.apply(X[None, :, None], ages[k:k + 1])[0, :, 0] + Bw @ W[k]
        xl = Xs[:, :nl]
        return {'X': Xs, 'z': z, 'u': xl @ self.Cu.T + W @ self.Du.T,
                'e': xl @ self.Ce.T + W @ self.De.T, 'fhat': xl @ self.Cf.T}


def _congruence_buffers(X, out, mix, name):
    """The input (C-contiguous), the output buffer and the mixing of a congruence."""
    if out is X:
        raise ValueError(f"out must not be the input {name}")
    X = np.ascontiguousarray(X)
    res = np.empty_like(X) if out is None else out
    if not res.flags.c_contiguous:
        raise ValueError("out must be C-contiguous")
    return X, res, (_copy_rows if mix is None else mix)


def _copy_rows(src, dst):
    """The identity mixing: ``dst[:] = src`` (2-D arrays, rows may be strided)."""
    np.copyto(dst, src)


def _exogenous_labels(model, q):
    return ([f'f[{j}]' for j in range(model.l)]
            + [f'd[{i}]' for i in range(model.n)]
            + [f'v[{i}]' for i in range(model.p)]
            + [f'yd[{i}]' for i in range(model.p)]
            + [f'w[{i}]' for i in range(q)])


def loop_jump_system(model, gains, K, *, h=None, variant='small-signal',
                     compensation=True):
    r"""The standard sampled loop as a jump linear system with a K-step buffer.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        Loop gains; the learning period ``gains.tau1`` must equal `h`.
    K : int
        Buffer length: the largest age of the applied input (steps).
    h : float, optional
        Sampling period = simulation step (s); default ``gains.tau1``.
    variant : {'small-signal', 'large-signal'}, optional
        Linearisation of :math:`g` (:func:`linear_copy`).
    compensation : bool, optional
        If False, ``L3 = 0``.

    Returns
    -------
    JumpLinearSystem
        The loop's modes (one per age of the applied input) and its input
        and output matrices.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.analysis.jumpsystem import loop_jump_system
    >>> robot = nc.single_link_robot()
    >>> jls = loop_jump_system(robot, nc.design_pole_placement(robot), K=8)
    >>> jls.nl, jls.nx
    (10, 18)

    """
    check_model(model)
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    K = as_scalar(K, 'K', integer=True, positive=True)
    h = float(gains.tau1) if h is None else as_scalar(h, 'h', positive=True)
    if not np.isclose(gains.tau1, h, rtol=1e-9, atol=0):
        raise ValueError(
            f"the jump-system analysis needs the learning period equal to the "
            f"sampling period; received gains.tau1={gains.tau1!r} and h={h!r}")
    lin = linear_copy(model, variant)
    blocks = loop_blocks(lin, gains, dt=h, compensation=compensation,
                         disturbance=True, noise=True)
    ctrl = blocks['controller']
    q = sum(1 for lab in ctrl.input_labels if lab.startswith('w['))
    exo = _exogenous_labels(model, q)
    zin = [f'z[{k}]' for k in range(model.m)]
    outs = ([f'y[{i}]' for i in range(model.p)]
            + [f'u[{k}]' for k in range(model.m)]
            + [f'fhat[{j}]' for j in range(model.l)])
    loop = interconnect([blocks['plant'], blocks['observer'], ctrl],
                        inplist=zin + exo, inputs=zin + exo, outlist=outs,
                        outputs=outs, name='jump-loop', dt=h)
    # The loop is linear with no offset, so python-control's forward
    # difference with a unit step is exact to rounding.
    lsys = linearize(loop, np.zeros(loop.nstates), np.zeros(loop.ninputs),
                     eps=1.0)
    A, B, C, D = (np.asarray(lsys.A), np.asarray(lsys.B), np.asarray(lsys.C),
                  np.asarray(lsys.D))
    m, p, _l = model.m, model.p, model.l
    Bz, Bl = B[:, :m], B[:, m:]
    Cy, Cu, Cf = C[:p], C[p:p + m], C[p + m:]
    Dy, Du = D[:p, m:], D[p:p + m, m:]
    if np.any(D[:, :m] != 0):
        raise ValueError("the loop has a direct feedthrough from the actuator "
                         "signal z; the jump system needs a plant without one")
    iyd = len(exo) - q - p
    De = Dy.copy()
    De[:, iyd:iyd + p] -= np.eye(p)
    keep = _live_states(A, np.vstack([Cu, Cy, Cf]))
    labels = tuple(lab for lab, k in zip(loop.state_labels, keep, strict=True) if k)
    return JumpLinearSystem(
        Al=A[np.ix_(keep, keep)], Bz=Bz[keep], Bl=Bl[keep], Cu=Cu[:, keep],
        Du=Du, Ce=Cy[:, keep], De=De, Cf=Cf[:, keep], K=K, m=m, dt=h,
        loop_states=labels, inputs=tuple(exo),
        errors=tuple(f'e[{i}]' for i in range(p)), variant=variant)


def _live_states(A, C):
    """States that something reads: drop those with zero columns, repeatedly."""
    keep = np.ones(A.shape[0], dtype=bool)
    while True:
        used = (np.any(A[np.ix_(keep, keep)] != 0, axis=0)
                | np.any(C[:, keep] != 0, axis=0))
        if used.all():
            return keep
        idx = np.nonzero(keep)[0]
        keep[idx[~used]] = False
