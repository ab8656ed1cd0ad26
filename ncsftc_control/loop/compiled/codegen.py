# codegen.py - the source text of one sampled step of a loop, written by its blocks
r"""Source text of a compiled loop step, written block by block.

Each block's declaration (:func:`~ncsftc_control._batching.mark_compiled`)
receives a :class:`BlockContext` and writes its outputs and next state as
Python statements on scalar names, from the matrices and parameters its
numpy functions use; :class:`StepSource` collects them, in the evaluator's
block order, and assembles the kernel's text (:meth:`StepSource.kernel`).

Two levels of statements:

* *step* statements depend on the time alone (a fault profile, the
  reference, a learning instant); they run once per step;
* *run* statements run once per run, as the inner loop over the runs of a
  tile (:data:`TILE` runs).  A call of a nonlinearity that takes all runs
  at once (``g(t, X)`` with ``X`` of shape (n, runs)) separates two such
  loops; each statement goes to the loop after the last call it depends on,
  so the calls of independent blocks (the plant's and the observer's RK4
  stages) share their separations.  A name used across loops is kept in a
  row of a scratch array.

A tile goes through every step of a block of steps before the next tile,
so its states and scratch rows stay in the cache.  Matrix entries are
written as literals and zero entries are skipped
(:func:`~ncsftc_control._batching.lincomb`); a held input's products are
written once per step, outside the RK4 stages.
"""

import re

import numpy as np

from ..._batching import lincomb, lit

__all__ = ['StepSource', 'BlockContext']

_RUN_NAME = re.compile(r'\bv\d+\b')
_BARE = re.compile(r'[vs]\d+|t|\d+\.\d*')

#: Runs evaluated together between two calls of a nonlinearity on all runs
#: (their scratch rows stay in the cache).
TILE = 64


class StepSource:
    """The statements of one step of a loop, and the kernel assembled from them.

    Parameters
    ----------
    nstates : int
        Rows of the loop's state array ``X`` (nstates, R).
    """

    def __init__(self, nstates):
        self.nstates = nstates
        self.step = []           # step statements (hoisted, in order)
        self.items = []          # run statements and batched calls, in order
        self.tail = []           # run statements after all others (records, writes)
        self.globals = {}        # name -> object the kernel's module holds
        self.datas = []          # (name, array): per-chunk array arguments
        self.feeds = []          # (name, fill): per-block array arguments
        self.scratch = []        # (name, shape text): arrays allocated per call
        self.tiles = []          # (name, shape text): arrays allocated per tile of runs
        self.norm = None         # state rows of the divergence test
        self.bound = None        # its bound, as the block declares it
        self.tested = None       # the name of the block that declares it
        self._count = 0

    def new(self, prefix='v'):
        """Return a fresh name.

        Parameters
        ----------
        prefix : str, optional
            ``'v'`` for a run value, ``'s'`` for a step value.

        Returns
        -------
        str
            The name.
        """
        self._count += 1
        return f'{prefix}{self._count}'

    def let(self, expr, step=False, ordered=False):
        """Bind `expr` to a fresh name at the step or run level.

        Parameters
        ----------
        expr : str
            The expression.  A bare name or a literal is returned as it is (no
            copy).
        step : bool, optional
            A step value (depends on the time alone) rather than a run value.
        ordered : bool, optional
            Keep the statement's place among the raw statements (it reads what
            one of them writes).

        Returns
        -------
        str
            The name.
        """
        if _BARE.fullmatch(expr):
            return expr
        name = self.new('s' if step else 'v')
        text = f'{name} = {expr}'
        if step:
            self.step.append(text)
        else:
            self.items.append(('ordered', text) if ordered else text)
        return name

    def line(self, text, step=False):
        """Add a raw statement (one line) at the step or run level.

        Raw run statements (in-place writes) keep their order among themselves.

        Parameters
        ----------
        text : str
            The statement.
        step : bool, optional
            At the step level.
        """
        if step:
            self.step.append(text)
        else:
            self.items.append(('ordered', text))

    def glob(self, obj, prefix='G'):
        """Return a module-level name holding `obj` (a compiled function).

        Parameters
        ----------
        obj : object
            The object.
        prefix : str, optional
            Prefix of the name.

        Returns
        -------
        str
            The name.
        """
        for name, have in self.globals.items():
            if have is obj:
                return name
        name = f'{prefix}{len(self.globals)}'
        self.globals[name] = obj
        return name

    def data(self, array, prefix='D'):
        """Add an array argument fixed for a chunk of runs.

        Parameters
        ----------
        array : ndarray
            The array, the run its last axis.
        prefix : str, optional
            Prefix of the name.

        Returns
        -------
        str
            The argument's name.
        """
        name = f'{prefix}{len(self.datas)}'
        self.datas.append((name, np.ascontiguousarray(array)))
        return name

    def feed(self, fill):
        """Add an array argument refilled for every block of steps.

        Parameters
        ----------
        fill : callable
            ``fill(times)`` returns the array of the steps at `times` (the
            block's times): the step its first axis (indexed by the kernel's
            ``kk``), the run its last.

        Returns
        -------
        str
            The argument's name.
        """
        name = f'F{len(self.feeds)}'
        self.feeds.append((name, fill))
        return name

    def batched_call(self, fn, t_expr, args):
        """Call ``fn(t, A)`` once per step on ``A`` of shape (len(args), runs).

        The call separates two loops over runs; the calls of one level share
        the separation.

        Parameters
        ----------
        fn : callable
            A numba function ``fn(t, A) -> ndarray`` of the same shape.
        t_expr : str
            The time (a step value).
        args : list of str
            Names of the argument's rows.

        Returns
        -------
        list of str
            Names of the result's rows.
        """
        q = len(self.scratch) + len(self.tiles)
        gin, gout = f'GIN{q}', f'GOUT{q}'
        self.tiles.append((gin, f'({len(args)}, m)'))     # contiguous, per tile
        self.items.extend(f'{gin}[{i}, q] = {a}' for i, a in enumerate(args))
        self.items.append(('call', f'{gout} = {self.glob(fn)}({t_expr}, {gin})'))
        return [self.let(f'{gout}[{i}, q]') for i in range(len(args))]

    def column_call(self, fn, t_expr, args):
        """Call ``fn(t, a)`` once per run on ``a`` of shape (len(args),).

        Parameters
        ----------
        fn : callable
            A numba function ``fn(t, a) -> ndarray`` of the same shape.
        t_expr : str
            The time (a step value).
        args : list of str
            Names of the argument's entries.

        Returns
        -------
        list of str
            Names of the result's entries.
        """
        q = len(self.scratch) + len(self.tiles)
        gin, gout = f'GIN{q}', f'GOUT{q}'
        self.scratch.append((gin, f'({len(args)},)'))
        self.items.extend(f'{gin}[{i}] = {a}' for i, a in enumerate(args))
        self.items.append(f'{gout} = {self.glob(fn)}({t_expr}, {gin})')
        return [self.let(f'{gout}[{i}]') for i in range(len(args))]

    # -- assembly -------------------------------------------------------

    def _segments(self):
        # Each statement goes to the loop over runs after the last batched
        # call it depends on (its level); the calls of one level run
        # between two loops, so independent blocks share their barriers.
        level, placed, calls, last = {}, [], {}, 0
        for item in self.items:
            kind, text = item if isinstance(item, tuple) else ('stmt', item)
            defined, uses = _tokens(text)
            lev = max((level.get(u, 0) for u in uses), default=0)
            if kind == 'call':
                calls.setdefault(lev, []).append(text)
                level[defined[0]] = lev + 1
                continue
            if kind == 'ordered':
                lev = last = max(lev, last)
            placed.append((lev, text))
            for d in defined:
                level[d] = max(level.get(d, 0), lev)
        nseg = 1 + max([lev for lev, _ in placed] + [k + 1 for k in calls] + [0])
        segs = [[] for _ in range(nseg)]
        for lev, text in placed:
            segs[lev].append(text)
        segs[-1].extend(self.tail)
        return segs, [calls.get(k, []) for k in range(nseg - 1)]

    def _spilled(self, segs):
        # names defined in one loop over runs and used in another
        where = {}
        for s, seg in enumerate(segs):
            for text in seg:
                defined, _ = _parse(text)
                if defined:
                    where[defined] = s
        spill = {}
        for s, seg in enumerate(segs):
            for text in seg:
                for name in _parse(text)[1]:
                    if where.get(name, s) != s and name not in spill:
                        spill[name] = len(spill)
        return spill, where

    def _loop(self, seg, s, spill, where):
        body, loaded = [], set()
        for text in seg:
            defined, uses = _parse(text)
            for name in uses:
                if name in spill and where.get(name) != s and name not in loaded:
                    body.append(f'{name} = SP[{spill[name]}, q]')
                    loaded.add(name)
            body.append(text)
            if defined in spill and where.get(defined) == s:
                body.append(f'SP[{spill[defined]}, q] = {defined}')
        return ['for q in range(m):', '    r = r0 + q'] + ['    ' + b for b in body]

    def kernel(self, name='kernel'):
        """Return the kernel's source text.

        ``kernel(X, T, k0, n, rec, kdiv, norms, dead, bound, *datas, *feeds)``
        advances the runs' states ``X`` (nstates, R) in place over the steps
        ``k0 .. k0+n-1`` of the times ``T``, writes the outputs of step
        ``k0 + kk`` to ``rec[kk, :, r]``, and tests divergence before each step
        as the numpy engine does (``kdiv``, ``norms``, ``dead``).  It returns
        ``(steps done, every run stopped)``.

        Parameters
        ----------
        name : str, optional
            The function's name.

        Returns
        -------
        str
            The source of the function.
        """
        args = ['X', 'T', 'k0', 'n', 'rec', 'kdiv', 'norms', 'dead', 'bound']
        args += [d for d, _ in self.datas] + [f for f, _ in self.feeds]
        head, tile, body = self._body()
        # a tile of runs goes through every step of the block before the
        # next tile (its states and scratch stay in the cache); a tile whose
        # runs have all stopped stops, and the block stops at the step where
        # the last run did
        out = [f"def {name}({', '.join(args)}):", '    R = X.shape[1]']
        out += ['    ' + b for b in head] + ['    last = -1']
        out += [f'    for r0 in range(0, R, {TILE}):', f'        m = min({TILE}, R - r0)']
        out += ['        ' + b for b in tile] + ['        stop = n']
        out += ['        for kk in range(n):', '            k = k0 + kk', '            t = T[k]']
        out += ['            ' + b for b in self._test() + body]
        out += ['        last = max(last, stop)']
        out += ['    if last == n:', '        return n, False', '    return last, True']
        return '\n'.join(out) + '\n'

    def derivative(self, name='kernel'):
        """Return the source text of a continuous-time loop's right-hand side.

        ``kernel(t, X, XD, Y, *datas)`` writes the derivative of the states
        ``X`` (nstates, R) at time `t` to ``XD`` and the outputs to ``Y``
        (noutputs, R); the tail statements write them.

        Parameters
        ----------
        name : str, optional
            The function's name.

        Returns
        -------
        str
            The source of the function.
        """
        if self.feeds:
            raise RuntimeError("a right-hand side takes no per-step arrays")
        head, tile, body = self._body()
        args = ['t', 'X', 'XD', 'Y'] + [d for d, _ in self.datas]
        out = [f"def {name}({', '.join(args)}):", '    R = X.shape[1]']
        out += ['    ' + b for b in head]
        out += [f'    for r0 in range(0, R, {TILE}):', f'        m = min({TILE}, R - r0)']
        out += ['        ' + b for b in tile + body] + ['    return 0']
        return '\n'.join(out) + '\n'

    def _body(self):
        # the allocations per call and per tile of runs, and the statements
        # of one step of a tile (runs r0 .. r0+m-1)
        segs, calls = self._segments()
        spill, where = self._spilled(segs)
        head = [f'SP = np.empty(({max(1, len(spill))}, {TILE}))']
        head += [f'{g} = np.empty({shape})' for g, shape in self.scratch]
        tile = [f'{g} = np.empty({shape})' for g, shape in self.tiles]
        body = list(self.step)
        for s, seg in enumerate(segs):
            body += self._loop(seg, s, spill, where)
            if s < len(calls):
                body += calls[s]
        return head, tile, body

    def _test(self):
        # the plant's divergence test (or: every state finite), before the step
        nx = self.nstates
        if self.norm is not None:
            total = ' + '.join(f'X[{i}, r]*X[{i}, r]' for i in self.norm) or '0.0'
            value = f'math.sqrt({total})'
            fail = 'not (nrm <= bound)'
        else:
            total = ' + '.join(f'X[{i}, r]' for i in range(nx)) or '0.0'
            value = total
            fail = 'not math.isfinite(nrm)'
        return ['alive = 0', 'for q in range(m):', '    r = r0 + q',
                '    if not dead[r]:',
                f'        nrm = {value}',
                f'        if {fail}:',
                '            kdiv[r] = k',
                '            norms[r] = nrm if math.isfinite(nrm) else INF'
                if self.norm is not None
                else '            norms[r] = INF',
                '            dead[r] = True',
                '        else:',
                '            alive += 1',
                '    if dead[r]:',
                f'        for i in range({nx}):',
                '            X[i, r] = 0.0',
                'if alive == 0:',
                '    stop = kk',
                '    break']


_TOKEN = re.compile(r'\b(?:v\d+|GIN\d+|GOUT\d+)\b')


def _tokens(text):
    """``(tokens defined, tokens used)`` of a run statement (names and scratch arrays)."""
    lhs, eq, rhs = text.partition(' = ')
    if not eq or ':' in lhs:
        return [], _TOKEN.findall(text)
    target = _TOKEN.match(lhs)
    return ([target.group()] if target else []), _TOKEN.findall(rhs)


def _parse(text):
    """``(name defined or None, run names used)`` of a run statement."""
    lhs, eq, rhs = text.partition(' = ')
    if eq and _RUN_NAME.fullmatch(lhs):
        return lhs, _RUN_NAME.findall(rhs)
    return None, _RUN_NAME.findall(text)


class _Inputs(list):
    """Input names; reading one whose source block has not written it raises."""

    def __init__(self, block, names):
        super().__init__(names)
        self.block = block

    def __getitem__(self, key):
        got = super().__getitem__(key)
        if got is None or (isinstance(got, list) and None in got):
            raise RuntimeError(f"block {self.block!r}: an input was read before "
                               "its source block wrote it")
        return got

    def __iter__(self):
        return iter(self[:])


class BlockContext:
    """What a block's declaration writes with: its names and the generator's helpers.

    Parameters
    ----------
    src : StepSource
        The step being written.
    name : str
        The block's name (for messages).
    resolve : callable
        ``resolve()`` returns the names of the signals feeding the block's
        inputs (``'0.0'`` for an unconnected input, None for a signal not
        written yet: an input without direct feedthrough read before the
        update).
    base, nstates : int
        The block's first row in ``X`` and its number of states.
    dt : float
        Sample time.
    gform : callable
        ``gform(fn)``: the compiled form of a nonlinearity ``fn(t, x)``
        (see :mod:`~ncsftc_control.loop.compiled.kernel`).

    Attributes
    ----------
    outputs : list of str or None
        The names of the block's outputs, as the declaration sets them.
    next_state : list of str or None
        The names of the block's next state.
    """

    t = 't'
    k = 'k'

    def __init__(self, src, name, resolve, base, nstates, dt, gform):
        self.src, self.name, self._resolve = src, name, resolve
        self.base, self.nstates, self.dt = base, nstates, dt
        self._gform = gform
        self.outputs, self.next_state = None, None
        self._x = {}

    @property
    def u(self):
        """Names of the block's inputs (reading one not written yet raises)."""
        return _Inputs(self.name, self._resolve())

    @property
    def x(self):
        """Names of the block's current state (read from ``X``)."""
        return [self.state(i) for i in range(self.nstates)]

    def state(self, i):
        """Return the name of state `i` of the block (read from ``X`` once).

        Parameters
        ----------
        i : int
            State index within the block.

        Returns
        -------
        str
            The name.
        """
        if i not in self._x:
            self._x[i] = self.src.let(f'X[{self.base + i}, r]')
        return self._x[i]

    def loaded(self, i):
        """Return the name state `i` was read into, or None if the step never read it.

        Parameters
        ----------
        i : int
            State index within the block.

        Returns
        -------
        str or None
            The name.
        """
        return self._x.get(i)

    def row(self, i):
        """Return the storage of state `i` of the run (``X[row, r]``), for in-place buffers.

        Parameters
        ----------
        i : int or str
            State index within the block (a literal or an expression).

        Returns
        -------
        str
            The element of ``X``.
        """
        return f'X[{self.base} + {i}, r]'

    def let(self, expr, step=False, ordered=False):
        """Bind `expr` to a fresh name (see :meth:`StepSource.let`).

        Parameters
        ----------
        expr : str
            The expression.
        step : bool, optional
            A step value.
        ordered : bool, optional
            Keep the statement's place among the raw statements.

        Returns
        -------
        str
            The name.
        """
        return self.src.let(expr, step=step, ordered=ordered)

    def line(self, text, step=False):
        """Add a raw statement (see :meth:`StepSource.line`).

        Parameters
        ----------
        text : str
            The statement.
        step : bool, optional
            At the step level.
        """
        self.src.line(text, step=step)

    def lin(self, M, names, add=None, step=False):
        """Return the names of ``M @ names (+ add)``, the entries of `M` as literals.

        Parameters
        ----------
        M : array_like, shape (k, len(names))
            The matrix.
        names : list of str
            The vector.
        add : list of str, optional
            Names added to each row's sum (after it).
        step : bool, optional
            Step values.

        Returns
        -------
        list of str
            The k names (``'0.0'`` for a row without terms).
        """
        M = np.atleast_2d(np.asarray(M, dtype=float))
        out = []
        for i in range(M.shape[0]):
            expr = lincomb(M[i], names)
            if add is not None and add[i] != '0.0':
                expr = add[i] if expr == '0.0' else f'{expr} + {add[i]}'
            out.append('0.0' if expr == '0.0' else self.let(expr, step=step))
        return out

    def add(self, a, b):
        """Return the names of ``a + b``, element by element (``'0.0'`` terms dropped).

        Parameters
        ----------
        a, b : list of str
            Names of equal length.

        Returns
        -------
        list of str
            The names of the sums.
        """
        return [x if y == '0.0' else y if x == '0.0' else self.let(f'{x} + {y}')
                for x, y in zip(a, b, strict=True)]

    def rk4(self, x, rhs):
        """Return the names of one RK4 step of ``x' = rhs(s, x)`` from ``t`` over ``dt``.

        The stages as :func:`~ncsftc_control._integrate.rk4_step` writes them.

        Parameters
        ----------
        x : list of str
            Names of the state.
        rhs : callable
            ``rhs(s, xs)``: the names of the derivative at the time named `s` (a
            step value) and the state named `xs`.

        Returns
        -------
        list of str
            Names of the state at ``t + dt``.
        """
        dt = self.dt
        h2, h6, h1 = lit(dt / 2), lit(dt / 6), lit(dt)
        th = self.let(f't + {h2}', step=True)
        t1 = self.let(f't + {h1}', step=True)
        k1 = rhs('t', x)
        k2 = rhs(th, [self.let(f'{a} + {h2}*{b}') for a, b in zip(x, k1, strict=True)])
        k3 = rhs(th, [self.let(f'{a} + {h2}*{b}') for a, b in zip(x, k2, strict=True)])
        k4 = rhs(t1, [self.let(f'{a} + {h1}*{b}') for a, b in zip(x, k3, strict=True)])
        return [self.let(f'{a} + {h6}*({p} + 2.0*{q} + 2.0*{s} + {w})')
                for a, p, q, s, w in zip(x, k1, k2, k3, k4, strict=True)]

    def g(self, fn, s, xs):
        """Return the names of ``fn(s, xs)``, a user's nonlinearity, through its compiled form.

        Parameters
        ----------
        fn : callable
            The nonlinearity ``g(t, x)`` (a numba function, or one numba can
            compile).
        s : str
            The time (a step value).
        xs : list of str
            Names of the state.

        Returns
        -------
        list of str
            Names of the value.
        """
        compiled, columns = self._gform(fn, len(xs), self.name)
        if columns:
            return self.src.batched_call(compiled, s, xs)
        return self.src.column_call(compiled, s, xs)

    def data(self, array):
        """Return the name of an array argument of the chunk (indexed ``[..., r]`` per run).

        Parameters
        ----------
        array : ndarray
            The array, the run its last axis.

        Returns
        -------
        str
            The argument's name.
        """
        return self.src.data(array)

    def feed(self, fill):
        """Return the name of an array refilled per block of steps (``[kk, ..., r]``).

        Parameters
        ----------
        fill : callable
            See :meth:`StepSource.feed`.

        Returns
        -------
        str
            The argument's name.
        """
        return self.src.feed(fill)

    def divergence_test(self, bound):
        """Declare the block's divergence test: the norm of its state above `bound`.

        The kernel takes the bound as its argument ``bound`` (the engine passes
        the bound in force), so one kernel serves any bound.

        Parameters
        ----------
        bound : float
            The bound the block's parameters give.
        """
        self.src.norm = range(self.base, self.base + self.nstates)
        self.src.bound, self.src.tested = float(bound), self.name

    def set_outputs(self, names):
        """Set the names of the block's outputs.

        Parameters
        ----------
        names : list of str
            One name per output.
        """
        self.outputs = list(names)

    def set_next(self, names):
        """Set the names of the block's next state.

        Parameters
        ----------
        names : list of str or None
            One name per state (None: a row written in place).
        """
        self.next_state = list(names)
