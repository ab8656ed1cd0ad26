# evaluator.py - one evaluation of an interconnection of blocks, for one run or a batch
r"""Evaluate an interconnected system's blocks once each, in dependency order.

:class:`LoopEvaluator` is the single evaluation path of the package's
engines: :func:`~ncsftc_control.simulate` (one run, continuous or sampled
time) and :func:`~ncsftc_control.loop.batch.simulate_batch` (R runs at once, each
signal a column).  It calls each block's own update and output functions,
so there is no second copy of any block's dynamics.  For a batch the blocks
follow the convention of :mod:`~ncsftc_control._batching` (states and
inputs with a trailing runs axis); a block that does not (a user's own
``ct.nlsys``) is evaluated one run at a time.
"""

import numpy as np
from control import InterconnectedSystem, NonlinearIOSystem, StateSpace

from .. import _compat
from .._batching import block_runs, declared_feedthrough, is_batched, state_norm_of
from .._validation import as_scalar

__all__ = ['LoopEvaluator']


class LoopEvaluator:
    r"""Evaluate an interconnected system once per call, blocks in dependency order.

    :class:`control.InterconnectedSystem` finds its internal signals by a
    fixed-point iteration over all blocks, several passes per call.  This
    evaluator orders the blocks once, so that every block is evaluated after
    the blocks its direct feedthrough depends on, and evaluates each block
    exactly once per call.  For unit connections (every block input fed by
    one signal with gain 1, as in :func:`create_ncs_iosystem`) it performs the
    same floating-point operations as python-control, so its right-hand side
    and outputs are bitwise identical to ``sys._rhs`` and ``sys._out``.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        The system; its parameters are read at construction (call
        ``sys._update_params(params)`` first, as :func:`simulate` does).
    runs : int, optional
        Evaluate R runs at once: states ``(nstates, R)``, inputs
        ``(ninputs, R)`` (or ``(ninputs,)``, the same for every run) and
        outputs ``(noutputs, R)``.  Blocks built for R runs (a batched
        channel or noise) must hold exactly `runs` runs.  Default: one run,
        1-D arrays.

    Attributes
    ----------
    order : list of str
        Block names in evaluation order.
    feedthrough : dict
        Block name -> indices of its inputs with a direct feedthrough (as
        the block declares them, or found by probing its output function).
    runs : int or None
        R, or None for one run.

    Raises
    ------
    ValueError
        If the blocks form an algebraic loop (a cycle of direct
        feedthroughs), which no evaluation order resolves, or a block holds
        a number of runs other than `runs`.
    """

    def __init__(self, sys, runs=None):
        if not isinstance(sys, InterconnectedSystem):
            raise TypeError("sys must be a control.InterconnectedSystem; "
                            f"received {type(sys).__name__}")
        self.runs = None if runs is None else as_scalar(
            runs, 'runs', integer=True, positive=True)
        blocks = sys.syslist
        for b in blocks:
            held = block_runs(b)
            if held is not None and held != self.runs:
                raise ValueError(
                    f"block {b.name!r} holds the realisations of {held} runs; "
                    f"the evaluation has runs={self.runs}")
        nout = sum(b.noutputs for b in blocks)
        nin = sum(b.ninputs for b in blocks)
        self.sys, self.nu = sys, sys.ninputs
        cmap, imap, omap = sys.connect_map, sys.input_map, sys.output_map
        full = np.hstack([cmap, imap])
        self.unit = bool(np.all((full == 0) | (full == 1))
                         and np.all((full != 0).sum(axis=1) <= 1)
                         and np.all((omap == 0) | (omap == 1))
                         and np.all((omap != 0).sum(axis=1) == 1))
        # buffer: block outputs | external inputs | a constant zero
        self._zero = nout + self.nu
        src = np.full(nin, self._zero)
        for r in range(nin):
            nz = np.flatnonzero(full[r])
            if nz.size:
                src[r] = nz[0]
        steps, xo, io, oo = [], 0, 0, 0
        for b in blocks:
            steps.append(dict(blk=b, xs=slice(xo, xo + b.nstates),
                              rows=slice(io, io + b.ninputs),
                              osl=slice(oo, oo + b.noutputs),
                              src=src[io:io + b.ninputs]))
            xo, io, oo = xo + b.nstates, io + b.ninputs, oo + b.noutputs
        self.nstates, self.nout, self.nin = xo, nout, nin
        owner = np.empty(nout, dtype=int)
        for k, st in enumerate(steps):
            owner[st['osl']] = k
        self.feedthrough = {}
        deps = []
        for st in steps:
            ft = _feedthrough(st['blk'])
            self.feedthrough[st['blk'].name] = ft
            deps.append({int(owner[st['src'][i]]) for i in ft
                         if st['src'][i] < nout})
        order = _topological(deps, [st['blk'].name for st in steps])
        self.order = [steps[k]['blk'].name for k in order]
        self._steps = [steps[k] for k in order]
        self._dynamic = [st for st in steps if st['blk'].nstates]
        self._omap_src = (np.array([int(np.flatnonzero(row)[0]) for row in omap],
                                   dtype=int)
                          if self.unit else None)
        self._omap, self._cmap, self._imap = omap, cmap, imap
        self._bind()

    def _bind(self):
        # Bind each block's functions and parameters once.
        for st in self._steps + self._dynamic:
            blk = st['blk']
            plain = type(blk) is NonlinearIOSystem
            par = _compat.current_params(blk)
            out = (_plain(blk.outfcn, par) if plain and blk.outfcn
                   is not None else _compat.out(blk))
            upd = _plain(blk.updfcn, par) if plain else _compat.rhs(blk)
            if self.runs is not None:
                if isinstance(blk, StateSpace):   # linear: columns at once
                    out, upd = _linear(blk)
                elif not (plain and is_batched(blk)):
                    out, upd = _by_column(out), _by_column(upd)
                out = _as_columns(out)     # a signal common to all runs
            st['out'], st['upd'] = out, upd
            idx = st['src']
            contiguous = (idx.size and np.all(np.diff(idx) == 1)
                          and idx[-1] < self._zero)
            st['take'] = (slice(int(idx[0]), int(idx[-1]) + 1) if contiguous
                          else idx)
            norm = state_norm_of(blk)
            st['norm'] = None if norm is None else (norm, par)
        tail = () if self.runs is None else (self.runs,)
        self._buf = np.zeros((self._zero + 1,) + tail)
        self._tail = tail

    def _inputs(self, st, buf, u):
        if self.unit:
            return buf[st['take']]
        rows = st['rows']
        return self._cmap[rows] @ buf[:self.nout] + self._imap[rows] @ u

    def _set_inputs(self, u):
        if self.nu:
            u = np.asarray(u, dtype=float)
            self._buf[self.nout:self._zero] = (u.reshape(-1) if not self._tail
                                               else u.reshape(self.nu, -1))
        return u

    def evaluate(self, t, x, u=()):
        """Block outputs and inputs at ``(t, x, u)``.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,) or (nstates, R)
            State of the interconnection.
        u : array_like, shape (ninputs,) or (ninputs, R), optional
            External inputs.

        Returns
        -------
        ndarray, shape (noutputs + ninputs of all blocks,) (trailing R for a batch)
            Outputs then inputs of every block, as python-control's
            ``_compute_static_io`` returns them.
        """
        u = self._set_inputs(u)
        buf = self._buf
        ulist = np.zeros((self.nin,) + self._tail)
        for st in self._steps:
            ub = self._inputs(st, buf, u)
            ulist[st['rows']] = ub
            buf[st['osl']] = np.asarray(st['out'](t, x[st['xs']], ub)).reshape(
                (-1,) + self._tail)
        return np.concatenate([buf[:self.nout], ulist])

    def output(self, t, x, u=()):
        """The system's outputs, as ``sys._out(t, x, u)``.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,) or (nstates, R)
            State of the interconnection.
        u : array_like, shape (ninputs,) or (ninputs, R), optional
            External inputs.

        Returns
        -------
        ndarray, shape (noutputs,) or (noutputs, R)
            The system's outputs.
        """
        ylist = self.evaluate(t, x, u)
        if self.unit:
            return ylist[self._omap_src]
        return self._omap @ ylist

    def rhs(self, t, x, u=()):
        """State derivative (or next state in sampled time), as ``sys._rhs(t, x, u)``.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,) or (nstates, R)
            State of the interconnection.
        u : array_like, shape (ninputs,) or (ninputs, R), optional
            External inputs.

        Returns
        -------
        ndarray, shape (nstates,) or (nstates, R)
            Derivative (continuous time) or next state (sampled time).
        """
        u = self._outputs_pass(t, x, u)
        xdot = np.empty((self.nstates,) + self._tail)
        for st in self._dynamic:
            xdot[st['xs']] = st['upd'](t, x[st['xs']], self._inputs(st, self._buf, u))
        return xdot

    def _outputs_pass(self, t, x, u):
        # Every block's output into the buffer, in dependency order.
        buf = self._buf
        u = self._set_inputs(u)
        for st in self._steps:
            buf[st['osl']] = st['out'](t, x[st['xs']], self._inputs(st, buf, u))
        return u

    def step(self, t, x, u=()):
        """Compute the outputs and next state of a sampled system in one evaluation.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,) or (nstates, R)
            State of the interconnection.
        u : array_like, shape (ninputs,) or (ninputs, R), optional
            External inputs.

        Returns
        -------
        y : ndarray, shape (noutputs,) or (noutputs, R)
            Outputs at `t`.
        x_next : ndarray, shape (nstates,) or (nstates, R)
            State at the next sample.  For a batch this is `x` itself,
            updated in place.
        """
        if self.runs is None:
            xn = self.rhs(t, x, u)
        else:
            xn = self._step_in_place(t, x, u)
        if self.unit and np.all(self._omap_src < self.nout):
            return self._buf[self._omap_src], xn    # the outputs just computed
        return self.output(t, x, u), xn

    def _step_in_place(self, t, x, u):
        # A batch: each block's next state overwrites its own rows of x once
        # every output is computed (a block's update reads only its own
        # state and its inputs).  A block may return its state view itself,
        # updated in place (the packet channel's large buffer).
        u = self._outputs_pass(t, x, u)
        for st in self._dynamic:
            view = x[st['xs']]
            new = st['upd'](t, view, self._inputs(st, self._buf, u))
            if new is not view:
                x[st['xs']] = new
        return x

    def ordered_steps(self):
        """The blocks in evaluation order, with where they read and write.

        Returns
        -------
        list of dict
            Per block: ``blk`` (the system), ``xs`` (its slice of the state),
            ``osl`` (its slice of the output buffer) and ``src`` (for each of
            its inputs, the buffer index it reads: a block output, an
            external input, or the constant zero after them).  The compiled
            engine (:mod:`~ncsftc_control.loop.compiled`) writes its kernel
            in this order.
        """
        return [{key: st[key] for key in ('blk', 'xs', 'osl', 'src')}
                for st in self._steps]

    def output_sources(self):
        """Buffer index of each of the system's outputs (unit connections only).

        Returns
        -------
        ndarray of int
            Index into the outputs of the blocks (see :meth:`ordered_steps`).

        Raises
        ------
        ValueError
            If the system's outputs are not unit selections of block outputs.
        """
        if self._omap_src is None:
            raise ValueError("the system's outputs are not unit selections of "
                             "block outputs")
        return self._omap_src

    def state_norms(self, t, x):
        """Return the norms and bounds of the blocks that declare a divergence test.

        Parameters
        ----------
        t : float
            Time.
        x : ndarray, shape (nstates,) or (nstates, R)
            State of the interconnection.

        Returns
        -------
        list of (str, ndarray, float)
            Block name, state norm (a float, or shape (R,)) and bound, for
            each block (the plant) that declares ``state_norm``.
        """
        out = []
        for st in self._dynamic:
            if st['norm'] is not None:
                fn, par = st['norm']
                nrm, bound = fn(t, x[st['xs']], par)
                out.append((st['blk'].name, nrm, bound))
        return out


def _plain(fn, par):
    def call(t, x, u):
        return fn(t, x, u, par)
    return call


def _linear(blk):
    A, B, C, D = (np.asarray(blk.A), np.asarray(blk.B), np.asarray(blk.C),
                  np.asarray(blk.D))
    return (lambda t, x, u: C @ x + D @ u), (lambda t, x, u: A @ x + B @ u)


def _as_columns(fn):
    def call(t, x, u):
        y = fn(t, x, u)
        return y[:, None] if np.ndim(y) == 1 else y
    return call


def _by_column(fn):
    # a block without the batch convention: one run (column) at a time
    def call(t, x, u):
        cols = [np.asarray(fn(t, x[:, r], u[:, r] if u.ndim == 2 else u),
                           dtype=float).reshape(-1) for r in range(x.shape[1])]
        return np.stack(cols, axis=1)
    return call


def _feedthrough(blk):
    """Indices of the inputs of `blk` that reach its outputs directly."""
    if blk.ninputs == 0:
        return []
    declared = declared_feedthrough(blk)
    if declared is not None:
        return list(declared)
    if isinstance(blk, StateSpace):
        return [int(k) for k in np.flatnonzero(np.any(np.asarray(blk.D) != 0, axis=0))]
    rng = np.random.default_rng(0)
    found = set()
    g = _compat.out(blk)
    try:
        for _ in range(2):
            x = rng.standard_normal(blk.nstates) * 0.1
            u0 = rng.standard_normal(blk.ninputs) * 0.1
            t = float(rng.uniform(0.1, 1.0))
            y0 = np.asarray(g(t, x, u0)).reshape(-1)
            for k in range(blk.ninputs):
                u1 = u0.copy()
                u1[k] += 0.5
                if not np.array_equal(np.asarray(g(t, x, u1)).reshape(-1), y0):
                    found.add(k)
    except Exception:      # noqa: BLE001 - a block that cannot be probed
        return list(range(blk.ninputs))
    return sorted(found)


def _topological(deps, names):
    order, done, busy = [], set(), set()

    def visit(k, path):
        if k in done:
            return
        if k in busy:
            cyc = [names[j] for j in path[path.index(k):]] + [names[k]]
            raise ValueError("the blocks form an algebraic loop (direct "
                             f"feedthroughs {' -> '.join(cyc)}); break it "
                             "with a block that has no direct feedthrough")
        busy.add(k)
        for j in sorted(deps[k]):
            visit(j, path + [k])
        busy.discard(k)
        done.add(k)
        order.append(k)

    for k in range(len(deps)):
        visit(k, [])
    return order
