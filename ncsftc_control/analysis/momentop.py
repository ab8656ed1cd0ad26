# momentop.py - the second-moment operator of a Markov jump linear system
r"""The second-moment operator :math:`\mathcal T` of a jump system and its adjoint.

:math:`\mathcal T(Q)_j = \sum_i P_{ij} A_i Q_i A_i^T` on stacked matrices,
applied on the structure of
:class:`~ncsftc_control.analysis.jumpsystem.JumpLinearSystem` (a loop plus a
shift register of past inputs), never on the dense :math:`A_s`; the mixing
over the chain's states is fused into the congruence's pass.  See
:mod:`~ncsftc_control.analysis.msanalysis` for what is computed with it.
"""

import functools

import numpy as np

from .._threads import one_blas_thread as _one_blas_thread

__all__ = ['MomentOperator', 'DENSE_MAX']

#: Largest operator (``S * nx**2`` unknowns) solved or diagonalised densely
#: when the iterative methods fail.
DENSE_MAX = 2500

#: Below this many entries (S * n) a mixing is one small matrix product
#: (fewer Python steps than the renewal chain's running sum).
_SMALL_MIX = 20000

def _renewal_form(P, rtol=1e-13):
    """``(a, sup)`` if ``P[i, j] = a[j]`` for ``i >= j`` and only a superdiagonal above."""
    S = P.shape[0]
    a = np.diag(P).copy()
    sup = np.diag(P, 1).copy()
    low = np.tril(np.broadcast_to(a, (S, S)))
    rebuilt = low + np.diag(sup, 1)
    if np.allclose(rebuilt, P, rtol=0, atol=rtol):
        return a, sup
    return None


class MomentOperator:
    r"""The second-moment operator :math:`\mathcal T` of a jump system and its adjoint.

    Parameters
    ----------
    jls : JumpLinearSystem
        The modes' structure.
    P : ndarray, shape (S, S)
        Row-stochastic transition matrix of the mode chain.
    age : ndarray of int, shape (S,)
        Age (buffer tap, 1 .. K) each chain state applies.

    """

    def __init__(self, jls, P, age):
        P = np.asarray(P, dtype=float)
        age = np.asarray(age)
        S = P.shape[0]
        if P.shape != (S, S) or not np.allclose(P.sum(axis=1), 1, atol=1e-9):
            raise ValueError(f"P must be a square row-stochastic matrix; "
                             f"received shape {P.shape}")
        if age.shape != (S,) or np.any(age < 1) or np.any(age > jls.K):
            raise ValueError(f"age must hold {S} ages in 1 .. K={jls.K}; "
                             f"received {age!r}")
        self.jls, self.P, self.age = jls, P, age.astype(np.int64)
        self.S, self.nx = S, jls.nx
        self.applications = 0
        self._renewal = _renewal_form(P)
        self._PT = np.ascontiguousarray(P.T)
        self._scratch = None

    def products(self, Q):
        r"""Compute :math:`A_s Q_s A_s^T` for every mode.

        Parameters
        ----------
        Q : ndarray, shape (S, nx, nx)
            Stacked matrices, one per state of the chain.

        Returns
        -------
        ndarray, shape (S, nx, nx)
            The products, stacked.
        """
        return self.jls.congruence(Q, self.age)

    def _scratch_rows(self, shape, dtype):
        """A reusable (S - 1, n) buffer (large arrays are not faulted in again)."""
        if self._scratch is None:
            self._scratch = {}
        key = (shape, np.dtype(dtype).str)
        buf = self._scratch.get(key)
        if buf is None:
            buf = self._scratch[key] = np.empty(shape, dtype=dtype)
        return buf

    def _mix_rows(self, src, dst):
        r"""``dst[j] = sum_i P_ij src[i]`` on 2-D arrays (S, n); views allowed, no overlap."""
        S = self.S
        if src.shape[1] * S < _SMALL_MIX:
            return np.matmul(self._PT, src, out=dst)
        if self._renewal is None:
            with _one_blas_thread():
                return np.matmul(self._PT, src, out=dst)
        a, sup = self._renewal
        # P_ij = a_j for i >= j, P_{j-1, j} = sup_{j-1}: a reverse running sum
        dst[S - 1] = src[S - 1]
        for j in range(S - 2, -1, -1):
            np.add(dst[j + 1], src[j], out=dst[j])
        dst *= a[:, None]
        if S > 1:
            tmp = np.multiply(src[:-1], sup[:, None],
                              out=self._scratch_rows((S - 1, src.shape[1]),
                                                     np.result_type(src, sup)))
            dst[1:] += tmp
        return dst

    def _mix_rows_transpose(self, src, dst):
        r"""``dst[i] = sum_j P_ij src[j]`` on 2-D arrays (S, n); views allowed, no overlap."""
        S = self.S
        if src.shape[1] * S < _SMALL_MIX:
            return np.matmul(self.P, src, out=dst)
        if self._renewal is None:
            with _one_blas_thread():
                return np.matmul(self.P, src, out=dst)
        a, sup = self._renewal
        # a running sum of a_j src_j, and the superdiagonal
        np.multiply(src, a[:, None], out=dst)
        for i in range(1, S):
            dst[i] += dst[i - 1]
        if S > 1:
            tmp = np.multiply(src[1:], sup[:, None],
                              out=self._scratch_rows((S - 1, src.shape[1]),
                                                     np.result_type(src, sup)))
            dst[:-1] += tmp
        return dst

    def mix(self, Y, out=None):
        r"""Compute :math:`\sum_i P_{ij} Y_i` for every j.

        Parameters
        ----------
        Y : ndarray, shape (S, ...)
            Stacked arrays, one per state of the chain (first axis).
        out : ndarray, shape (S, ...), optional
            Where to write the result.

        Returns
        -------
        ndarray, shape (S, ...)
            The mixtures, stacked on the first axis (`out` if given).
        """
        return self._mix_stack(self._mix_rows, Y, out)

    def mix_transpose(self, V, out=None):
        r"""Compute :math:`\sum_j P_{ij} V_j` for every i.

        Parameters
        ----------
        V : ndarray, shape (S, ...)
            Stacked arrays, one per state of the chain (first axis).
        out : ndarray, shape (S, ...), optional
            Where to write the result.

        Returns
        -------
        ndarray, shape (S, ...)
            The mixtures, stacked on the first axis (`out` if given).
        """
        return self._mix_stack(self._mix_rows_transpose, V, out)

    def _mix_stack(self, rows, X, out):
        """Apply a row mixing (:meth:`_mix_rows` or its transpose) to a stack (S, ...)."""
        X = np.ascontiguousarray(X)
        res = np.empty_like(X) if out is None else out
        rows(X.reshape(self.S, -1), res.reshape(self.S, -1))
        return res

    def __call__(self, Q, out=None):
        r"""Apply :math:`\mathcal T` to stacked matrices of shape (S, nx, nx).

        The mixing is fused into the products
        (:meth:`~ncsftc_control.analysis.jumpsystem.JumpLinearSystem.congruence`
        with ``mix``): the shifted taps are mixed straight from `Q` into
        their place in the result.

        Parameters
        ----------
        Q : ndarray, shape (S, nx, nx)
            Stacked symmetric matrices.
        out : ndarray, shape (S, nx, nx), optional
            Where to write the result (C-contiguous, not `Q`); reusing
            buffers avoids allocating (and faulting in) large arrays at every
            application.

        Returns
        -------
        ndarray, shape (S, nx, nx)
            :math:`\mathcal T(Q)`, stacked (`out` if given).

        """
        self.applications += 1
        return self.jls.congruence(Q, self.age, out=out, mix=self._mix_rows)

    def adjoint(self, V, out=None):
        r"""Apply :math:`\mathcal T^*(V)_i = A_i^T (\sum_j P_{ij} V_j) A_i`.

        Parameters
        ----------
        V : ndarray, shape (S, nx, nx)
            Stacked symmetric matrices, one per state of the chain.
        out : ndarray, shape (S, nx, nx), optional
            Where to write the result (C-contiguous, not `V`).

        Returns
        -------
        ndarray, shape (S, nx, nx)
            :math:`\mathcal T^*(V)`, stacked (`out` if given).

        """
        self.applications += 1
        return self.jls.congruence_transpose(V, self.age, out=out,
                                             mix=self._mix_rows_transpose)


def _single_blas_thread(func):
    """Run `func` with BLAS on one thread (see :func:`_one_blas_thread`)."""
    @functools.wraps(func)
    def wrapper(*args, **kwargs):
        with _one_blas_thread():
            return func(*args, **kwargs)
    return wrapper
