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
"""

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
