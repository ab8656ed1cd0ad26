# engine.py - a loop's compiled step built from its blocks' declarations, and its driver
r"""Build the compiled step of a sampled loop and run it in blocks of steps.

:func:`build_step` takes the interconnection the batched engine steps (the
same blocks, the same order: :class:`~ncsftc_control.loop.evaluator.LoopEvaluator`)
and writes one kernel from what each block declares
(:func:`~ncsftc_control._batching.mark_compiled`; a python-control
``StateSpace`` block from its own matrices).  :func:`run_steps` advances R
runs over the time grid block by block, handing each block's outputs to the
same sink as the numpy engine.
"""

import time
import warnings

import numpy as np
from control import StateSpace

from ... import _compat
from ..._batching import NotCompilableError, compiled_form
from ..evaluator import LoopEvaluator
from .codegen import BlockContext, StepSource
from .kernel import GForms, compile_kernel, require_numba

__all__ = ['CompiledStep', 'build_step', 'compose', 'run_steps',
           'CompiledFallbackWarning', 'ENGINES', 'check_engine', 'warn_fallback']

#: Engines of :func:`~ncsftc_control.loop.batch.simulate_batch`.
ENGINES = ('numpy', 'compiled')


class CompiledFallbackWarning(UserWarning):
    """``engine='compiled'`` met a block without a compiled form and used the numpy engine."""


def check_engine(engine, choices=ENGINES):
    """Check the name of an engine (numba installed for ``'compiled'``).

    Parameters
    ----------
    engine : str
        The engine's name.
    choices : tuple of str, optional
        The names allowed.

    Returns
    -------
    str
        `engine`.

    Raises
    ------
    ValueError
        If `engine` is not one of `choices`.
    ImportError
        For ``'compiled'`` without numba, naming the extra that installs it.
    """
    if not isinstance(engine, str) or engine not in choices:
        raise ValueError(f"engine must be one of {list(choices)}; received "
                         f"{engine!r}")
    if engine == 'compiled':
        require_numba()
    return engine


class CompiledStep:
    """A loop's compiled kernel with the arrays it takes.

    Parameters
    ----------
    kernel : numba dispatcher
        See :meth:`~ncsftc_control.loop.compiled.codegen.StepSource.kernel`.
    source : str
        The kernel's source text.
    nstates, noutputs : int
        Rows of the state and of the recorded outputs.
    datas : list of ndarray
        The chunk's fixed array arguments.
    feeds : list of callable
        ``fill(times)`` of the per-block array arguments (the times of the
        block's steps).

    Attributes
    ----------
    compile_s : float
        Time of the kernel's first call (compilation, or loading from the
        cache); 0 for a kernel already loaded in this process.
    bound : float or None
        The divergence bound the plant declares (None: no test, every state
        must be finite).
    tested : str or None
        The name of the block that declares it.
    """

    def __init__(self, kernel, source, nstates, noutputs, datas, feeds):
        self.kernel, self.source = kernel, source
        self.nstates, self.noutputs = nstates, noutputs
        self.datas, self.feeds = datas, feeds
        self.compile_s = 0.0
        self.bound = self.tested = None


def build_step(clsys, runs, dt):
    """Write and compile the step of the sampled loop `clsys` for `runs` runs.

    Parameters
    ----------
    clsys : control.InterconnectedSystem
        The loop (its parameters already set).
    runs : int
        Number of runs R.
    dt : float
        Sample time.

    Returns
    -------
    CompiledStep
        The kernel and its arguments.

    Raises
    ------
    NotCompilableError
        Naming the block (or the nonlinearity) without a compiled form.
    """
    ev = LoopEvaluator(clsys, runs=runs)
    src, names, dynamic = compose(ev, dt)
    for j, b in enumerate(ev.output_sources()):
        src.tail.append(f'rec[kk, {j}, r] = {names[b]}')
    for cx in dynamic:
        for i, name in enumerate(cx.next_state):
            if name is not None and name != cx.loaded(i):
                src.tail.append(f'X[{cx.base + i}, r] = {name}')
    source = src.kernel() + ''.join(f'# g {p}\n' for p in src.prints)
    kernel = compile_kernel(source, src.globals)
    step = CompiledStep(kernel, source, ev.nstates, clsys.noutputs,
                        [a for _, a in src.datas], [f for _, f in src.feeds])
    step.bound, step.tested = src.bound, src.tested
    return step


def compose(ev, dt):
    """Write every block's outputs and next state, in the evaluator's order.

    Parameters
    ----------
    ev : LoopEvaluator
        The loop's evaluator (its order and connections).
    dt : float
        Sample time (0: continuous time, the next state is the derivative).

    Returns
    -------
    src : StepSource
        The statements (the caller adds the tail that stores the results).
    names : list of str
        The name of every block output, by buffer index.
    dynamic : list of BlockContext
        The contexts of the blocks with states, their ``next_state`` set.

    Raises
    ------
    NotCompilableError
        Naming the block (or the nonlinearity) without a compiled form.
    """
    if not ev.unit or ev.nu:
        raise NotCompilableError("the loop has external inputs or connections "
                                 "other than one signal per input")
    src = StepSource(ev.nstates)
    names = [None] * ev.nout + ['0.0'] * (ev.nu + 1)
    gforms = GForms()
    updates = []
    for st in ev.ordered_steps():
        blk = st['blk']
        emit = _declaration(blk)
        cx = BlockContext(src, blk.name, lambda idx=st['src']: [names[i] for i in idx],
                          st['xs'].start, blk.nstates, dt, gforms)
        update = emit(cx, _compat.current_params(blk))
        if cx.outputs is None or len(cx.outputs) != blk.noutputs:
            raise NotCompilableError(f"block {blk.name!r}: its declaration set "
                                     f"{cx.outputs and len(cx.outputs)} outputs, "
                                     f"the block has {blk.noutputs}")
        names[st['osl']] = cx.outputs
        updates.append((blk, cx, update))
    dynamic = []
    for blk, cx, update in updates:
        if blk.nstates:
            update()
            if cx.next_state is None or len(cx.next_state) != blk.nstates:
                raise NotCompilableError(f"block {blk.name!r}: its declaration set "
                                         f"no next state of its {blk.nstates} states")
            dynamic.append(cx)
    src.prints = gforms.prints
    return src, names, dynamic


def _declaration(blk):
    emit = compiled_form(blk)
    if emit is not None:
        return emit
    if isinstance(blk, StateSpace):
        return _linear_form(blk)
    raise NotCompilableError(f"block {blk.name!r} ({type(blk).__name__}) declares "
                        "no compiled form")


def _linear_form(blk):
    # a python-control StateSpace block, from its own matrices
    A, B, C, D = (np.asarray(blk.A), np.asarray(blk.B), np.asarray(blk.C),
                  np.asarray(blk.D))

    def emit(cx, params):
        x, u = cx.x, None
        held = {}

        def inputs():
            if 'u' not in held:
                held['u'] = cx.u
            return held['u']
        if np.any(D):
            u = inputs()
        y = cx.lin(np.hstack([C, D]), x + (u if u is not None else ['0.0'] * D.shape[1]))
        cx.set_outputs(y)

        def update():
            cx.set_next(cx.lin(np.hstack([A, B]), x + inputs()))
        return update
    return emit


def run_steps(step, T, R, bound, flush, block):
    """Advance R runs of a compiled step over the times `T`.

    Parameters
    ----------
    step : CompiledStep
        The loop's kernel.
    T : ndarray
        Time grid.
    R : int
        Number of runs.
    bound : float
        The divergence bound (the plant's test).
    flush : callable
        ``flush(k0, rec, kdiv)`` with the outputs ``rec`` (samples,
        noutputs, R) of the samples ``k0 ..`` (the numpy engine's sink; it
        sets nan from each run's divergence step on).
    block : int
        Steps per kernel call.

    Returns
    -------
    kdiv : ndarray of int
        Divergence step of each run (-1: none).
    norms : ndarray
        State norm the test failed on (nan: none).
    """
    X = np.zeros((step.nstates, R))
    B = max(1, min(int(block), T.size))
    rec = np.empty((B, step.noutputs, R))
    kdiv = np.full(R, -1, dtype=np.int64)
    norms = np.full(R, np.nan)
    dead = np.zeros(R, dtype=np.bool_)
    T = np.ascontiguousarray(T, dtype=float)
    if step.compile_s == 0.0 and not getattr(step.kernel, 'overloads', None):
        t0 = time.perf_counter()
        step.kernel(X, T, 0, 0, rec, kdiv, norms, dead, float(bound),
                    *step.datas, *[f(T[:1]) for f in step.feeds])
        step.compile_s = time.perf_counter() - t0
    k0 = 0
    while k0 < T.size:
        n = min(B, T.size - k0)
        feeds = [f(T[k0:k0 + n]) for f in step.feeds]
        done, stopped = step.kernel(X, T, k0, n, rec, kdiv, norms, dead,
                                    float(bound), *step.datas, *feeds)
        if stopped:
            flush(k0, rec[:done + 1], kdiv)
            break
        flush(k0, rec[:n], kdiv)
        k0 += n
    return kdiv, norms


def warn_fallback(exc):
    """Warn, in one line, that the compiled engine falls back to numpy (and why).

    Parameters
    ----------
    exc : NotCompilableError
        The reason (it names the block).
    """
    warnings.warn(f"engine='compiled' falls back to the numpy engine: {exc}",
                  CompiledFallbackWarning, stacklevel=4)
