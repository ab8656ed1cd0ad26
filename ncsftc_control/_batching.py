# _batching.py - what a block declares so that many runs can share one evaluation
r"""The batch convention of the package's blocks.

Every block factory of the package builds its system from update and output
functions ``fcn(t, x, u, params)`` that accept one state ``x`` of shape
``(nx,)`` with inputs ``u`` of shape ``(nu,)``, **or** a batch of R runs as
the columns of arrays of shapes ``(nx, R)`` and ``(nu, R)`` (numpy
broadcasting: matrices multiply from the left).  The python-control system
and the batch engine (:func:`~ncsftc_control.loop.batch.simulate_batch`) call the
same functions, so the loop's dynamics are written once.

:func:`mark_batched` records on the system what the engine needs besides the
functions:

* ``feedthrough``: the inputs that reach the outputs directly (the engine
  orders the blocks by them; without it they are found by probing);
* ``state_norm``: for the plant, ``state_norm(t, x, params) -> (norms,
  bound)``, the divergence test the block applies to one run and the engine
  to a batch;
* ``runs``: for a block whose realisation differs between runs (a seeded
  disturbance, noise or packet channel built for R runs at once), R.  Its
  states and outputs then always have the trailing runs axis.

A system without the mark (a user's own ``ct.nlsys``) is batched one run at
a time: correct, but at the speed of a Python loop over runs.

:func:`mark_compiled` records the block's *compiled form* for the compiled
engine (:mod:`~ncsftc_control.loop.compiled`): a function
``emit(cx, params)`` that writes the block's output and update as source
text through the generator's context ``cx``, from the same matrices and
parameters its numpy functions use.  A block without it makes a compiled
loop fall back to the numpy engine.
"""

import math

import numpy as np

from ._compat import get_mark, set_mark

__all__ = []


def mark_batched(sys, *, feedthrough=None, state_norm=None, runs=None):
    """Declare that a block's functions accept a trailing runs axis.

    Use it on a block of your own whose update and output functions work on
    states ``(nx, R)`` and inputs ``(nu, R)`` as well as on one run, so that
    :func:`~ncsftc_control.loop.batch.simulate_batch` evaluates it for all runs
    at once instead of one run at a time.

    Parameters
    ----------
    sys : control.NonlinearIOSystem
        The block.
    feedthrough : iterable of int, optional
        Indices of the inputs that reach the outputs directly (a superset
        is safe; omitted, they are found by probing the output function).
    state_norm : callable, optional
        ``state_norm(t, x, params) -> (norms, bound)``: the divergence test
        of a plant block, applied by the engine before each update.
    runs : int, optional
        For a block built for R runs at once (its realisation differs
        between runs), R.

    Returns
    -------
    control.NonlinearIOSystem
        `sys` itself, marked.

    Examples
    --------
    >>> import numpy as np
    >>> import control as ct
    >>> from ncsftc_control.loop.batch import mark_batched
    >>> gain = ct.nlsys(None, lambda t, x, u, params: 2.0 * u, inputs=1,
    ...                 outputs=1, dt=None)
    >>> mark_batched(gain, feedthrough=[0]) is gain
    True
    """
    set_mark(sys, 'batched', True)
    if feedthrough is not None:
        set_mark(sys, 'feedthrough', sorted(int(k) for k in feedthrough))
    if state_norm is not None:
        set_mark(sys, 'state_norm', state_norm)
    if runs is not None:
        set_mark(sys, 'runs', int(runs))
    return sys


def mark_compiled(sys, emit):
    """Declare a block's compiled form (for ``engine='compiled'``).

    Parameters
    ----------
    sys : control.NonlinearIOSystem
        The block.
    emit : callable
        ``emit(cx, params)``: writes the block's outputs through the
        generator's context `cx`
        (:class:`~ncsftc_control.loop.compiled.codegen.BlockContext`) for the
        block's parameters `params` (``cx.set_outputs``), reading only the
        inputs with a direct feedthrough, and returns, for a block with
        states, a function ``update()`` that writes the next state
        (``cx.set_next``; every input may be read then), else None.  The
        generator calls every block's `emit` in evaluation order, then every
        ``update``.  It raises :class:`NotCompilableError` when the block, as
        built, has no compiled form (a user's plant, a nonlinearity numba
        cannot compile).

    Returns
    -------
    control.NonlinearIOSystem
        `sys` itself, marked.
    """
    set_mark(sys, 'compiled', emit)
    return sys


def compiled_form(sys):
    """The block's ``emit(cx, params)`` (:func:`mark_compiled`), else None."""
    return get_mark(sys, 'compiled')


class NotCompilableError(Exception):
    """A block, or a function it calls, that has no compiled form."""


def is_batched(sys):
    """True if `sys`'s functions accept a trailing runs axis."""
    return bool(get_mark(sys, 'batched', False))


def block_runs(sys):
    """R of a block built for R runs at once, else None."""
    return get_mark(sys, 'runs')


def declared_feedthrough(sys):
    """The inputs with a direct feedthrough, if `sys` declares them, else None."""
    return get_mark(sys, 'feedthrough')


def state_norm_of(sys):
    """The block's ``state_norm(t, x, params)`` (the plant's), else None."""
    return get_mark(sys, 'state_norm')


class ColumnStack:
    """Signals of R runs, ``s(t) -> (k,)`` each, evaluated as one ``(k, R)`` array.

    The generic way to batch a time signal that has no batched form of its
    own (a user's disturbance callable): one call per run and time.

    Parameters
    ----------
    signals : sequence of callable
        One signal per run.
    """

    def __init__(self, signals):
        self.signals = list(signals)
        self.runs = len(self.signals)

    def __call__(self, t):
        """Values of every run at time `t`: ndarray of shape (k, R)."""
        return np.stack([np.asarray(s(t), dtype=float).reshape(-1)
                         for s in self.signals], axis=1)


def stack_runs(signals):
    """One batched signal from the signals of R runs.

    Uses the class's own ``stack`` (for example
    :meth:`~ncsftc_control.blocks.faults.SinusoidalDisturbance.stack`) when every
    signal is of the same class and it has one, else :class:`ColumnStack`.
    None if every signal is None.
    """
    signals = list(signals)
    if all(s is None for s in signals):
        return None
    if any(s is None for s in signals):
        raise ValueError("the runs of a batch must all have this signal or "
                         "none of them")
    kind = type(signals[0])
    if all(type(s) is kind for s in signals) and hasattr(kind, 'stack'):
        return kind.stack(signals)
    return ColumnStack(signals)


def lit(v):
    """The literal of float `v` (round-trip exact; inf and nan by name)."""
    v = float(v)
    if math.isnan(v):
        return 'NAN'
    if math.isinf(v):
        return 'INF' if v > 0 else '(-INF)'
    return repr(v) if v >= 0 else f'({v!r})'


def lincomb(coefs, names):
    """Source of ``sum_j coefs[j] * names[j]``, zero terms skipped.

    A coefficient 1 or -1 adds or subtracts the name itself (exact); an
    empty sum is ``0.0``.
    """
    terms = []
    for c, name in zip(coefs, names, strict=True):
        c = float(c)
        if c == 0.0 or name == '0.0':
            continue
        if c == 1.0 or c == -1.0:
            body = name
        else:
            body = f'{abs(c)!r}*{name}' if math.isfinite(c) else f'{lit(abs(c))}*{name}'
        terms.append(('-' if c < 0 else '+', body))
    if not terms:
        return '0.0'
    text = ('-' if terms[0][0] == '-' else '') + terms[0][1]
    for sign, body in terms[1:]:
        text += f' {sign} {body}'
    return text
