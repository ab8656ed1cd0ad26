# evaluators.py - one run of a loop, compiled: continuous right-hand side, sampled step
r"""One run of a loop through its compiled kernel, for :func:`~ncsftc_control.simulate`.

:class:`CompiledEvaluator` is generated from the same declarations as the
sampled kernel (:func:`~ncsftc_control.loop.compiled.engine.compose` with
``dt = 0``: each block's next state is its derivative) and offers the
interface of :class:`~ncsftc_control.loop.evaluator.LoopEvaluator` that
:func:`~ncsftc_control.simulate` integrates piece by piece: :meth:`rhs`
and :meth:`output`.  It raises
:class:`~ncsftc_control.SimulationDivergedError` where the plant block does
(its state norm above the bound, tested at every evaluation of the
right-hand side).  :class:`CompiledStepper` steps a sampled loop with the
kernel of the batched engine
(:func:`~ncsftc_control.loop.compiled.engine.build_step`, one run), with
the interface :meth:`~ncsftc_control.loop.evaluator.LoopEvaluator.step`.
"""

import math
import time

import numpy as np

from ...errors import SimulationDivergedError
from ..evaluator import LoopEvaluator
from .engine import build_step, compose
from .kernel import compile_kernel

__all__ = ['CompiledEvaluator', 'CompiledStepper']


class CompiledEvaluator:
    """The compiled right-hand side and outputs of a continuous-time loop (one run).

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The loop, continuous-time, without external inputs (its parameters
        already set, as :func:`~ncsftc_control.simulate` sets them).

    Attributes
    ----------
    compile_s : float
        Time of the kernel's first call (compilation, or loading from the
        cache); 0 if it was already loaded in this process.
    source : str
        The kernel's source text.

    Raises
    ------
    NotCompilableError
        Naming the block (or the nonlinearity) without a compiled form.
    """

    def __init__(self, sys):
        ev = LoopEvaluator(sys)
        src, names, dynamic = compose(ev, 0)
        for j, b in enumerate(ev.output_sources()):
            src.tail.append(f'Y[{j}, r] = {names[b]}')
        for cx in dynamic:
            for i, name in enumerate(cx.next_state):
                src.tail.append(f'XD[{cx.base + i}, r] = {name}')
        self.source = src.derivative() + ''.join(f'# g {p}\n' for p in src.prints)
        self._kernel = compile_kernel(self.source, src.globals)
        self._datas = [a for _, a in src.datas]
        self.nstates, self.noutputs = ev.nstates, sys.noutputs
        self._xd = np.empty((ev.nstates, 1))
        self._y = np.empty((sys.noutputs, 1))
        self._norm = None
        if src.norm is not None:
            self._norm = (src.norm, src.bound, src.tested)
        fresh = not getattr(self._kernel, 'overloads', None)
        t0 = time.perf_counter()
        self._call(0.0, np.zeros(ev.nstates))
        self.compile_s = time.perf_counter() - t0 if fresh else 0.0

    def _call(self, t, x):
        X = np.ascontiguousarray(x, dtype=float).reshape(-1, 1)
        self._kernel(float(t), X, self._xd, self._y, *self._datas)
        return X[:, 0]

    def rhs(self, t, x, u=()):
        """Return the state derivative at ``(t, x)``, as ``LoopEvaluator.rhs``.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,)
            State of the loop.
        u : tuple, optional
            No external inputs (the compiled loop has none).

        Returns
        -------
        ndarray, shape (nstates,)
            The derivative.

        Raises
        ------
        SimulationDivergedError
            If the plant's state norm is above its bound (or not finite).
        """
        x = self._call(t, x)
        if self._norm is not None:
            rows, bound, block = self._norm
            xp = x[rows.start:rows.stop]
            nrm = math.sqrt(float(xp @ xp))
            nrm = nrm if math.isfinite(nrm) else math.inf   # as the plant's state_norm
            if not nrm <= bound:
                raise SimulationDivergedError(t, nrm, bound, block)
        return self._xd[:, 0].copy()

    def output(self, t, x, u=()):
        """Return the loop's outputs at ``(t, x)``, as ``LoopEvaluator.output``.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,)
            State of the loop.
        u : tuple, optional
            No external inputs (the compiled loop has none).

        Returns
        -------
        ndarray, shape (noutputs,)
            The outputs.
        """
        self._call(t, x)
        return self._y[:, 0].copy()


class CompiledStepper:
    """The compiled step of a sampled loop (one run), as ``LoopEvaluator.step``.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The loop, sampled, without external inputs (its parameters already
        set).

    Attributes
    ----------
    compile_s : float
        Time of the kernel's first call (0 if already loaded).

    Raises
    ------
    NotCompilableError
        Naming the block (or the nonlinearity) without a compiled form.
    """

    def __init__(self, sys):
        self._step = build_step(sys, 1, sys.dt)
        self.name = self._step.tested or sys.name
        self._bound = np.inf if self._step.bound is None else self._step.bound
        self._rec = np.empty((1, self._step.noutputs, 1))
        fresh = not getattr(self._step.kernel, 'overloads', None)
        t0 = time.perf_counter()
        self._run(0.0, np.zeros(self._step.nstates))
        self.compile_s = time.perf_counter() - t0 if fresh else 0.0

    def _run(self, t, x):
        X = np.array(x, dtype=float).reshape(-1, 1)
        T = np.array([float(t)])
        kdiv, norms = np.full(1, -1, dtype=np.int64), np.full(1, np.nan)
        st = self._step
        _, stopped = st.kernel(X, T, 0, 1, self._rec, kdiv, norms,
                               np.zeros(1, dtype=np.bool_), self._bound,
                               *st.datas, *[f(T) for f in st.feeds])
        return X[:, 0], stopped, float(norms[0])

    def step(self, t, x, u=()):
        """Return the outputs at `t` and the next state.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,)
            State of the loop.
        u : tuple, optional
            No external inputs (the compiled loop has none).

        Returns
        -------
        y : ndarray, shape (noutputs,)
            Outputs at `t`.
        x_next : ndarray, shape (nstates,)
            State at the next sample.

        Raises
        ------
        SimulationDivergedError
            If the plant's state norm is above its bound (or not finite).
        """
        xn, stopped, nrm = self._run(t, x)
        if stopped:
            raise SimulationDivergedError(t, nrm, self._bound, self.name)
        return self._rec[0, :, 0].copy(), xn
