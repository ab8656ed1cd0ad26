# channel.py - a random-delay, lossy packet channel as a sampled python-control block
r"""A real network between controller and actuator, packet by packet.

The mean-value model of :mod:`~ncsftc_control.blocks.delay` replaces the network by
the expectation :math:`E[u(t - \tau)]`.  :func:`create_network_iosystem`
simulates one realisation instead:

* the controller's output is sampled every `h` seconds: packet :math:`i`
  carries :math:`u(i h)` and its timestamp :math:`i h`;
* each packet gets an independent delay :math:`\tau_i` drawn from a delay
  distribution (:class:`Exponential` with the model's :math:`\lambda` by
  default, :class:`Gamma`/:class:`Erlang`, :class:`Uniform`,
  :class:`ConstantDelay`, :class:`LogNormal`, :class:`Empirical`);
* packets are lost independently (:class:`BernoulliLoss`) or in bursts
  (:class:`GilbertElliottLoss`);
* the actuator applies a packet on arrival and holds it (zero-order hold):
  with ``protocol='newest'`` a packet older than the one being applied is
  discarded; with ``protocol='last'`` the last packet to arrive wins.

Arrivals are resolved on the simulation grid `dt`: a packet arriving in
:math:`((j-1) dt, j dt]` is applied from :math:`t = j\,dt` (and never in the
step it is sent).  Every random number comes from
``numpy.random.default_rng([seed, run, stream, chunk])``, so a run is a
function of ``(seed, run)`` alone, whatever the simulation length.
"""

import math
import numbers

import numpy as np
from control import nlsys

from .._batching import lit, mark_batched, mark_compiled
from .._compat import set_mark
from .._validation import as_scalar, multiple_of, reject_kwargs
from ..model import check_model
from .distributions import DelayDistribution, Exponential, check_delays
from .loss import _CHUNK, _as_loss

__all__ = ['NetworkChannel', 'create_network_iosystem', 'PROTOCOLS']

#: Actuator rules accepted by :func:`create_network_iosystem`.
PROTOCOLS = ('newest', 'last')


def _check_channel(delay, loss, protocol, h, max_age, *, delay_optional=False):
    """Check what defines a packet channel; return ``(delay, loss, protocol, h, max_age)``.

    The one check of :class:`NetworkChannel` and
    :class:`~ncsftc_control.network.spec.NetworkSpec`: `delay` a
    :class:`DelayDistribution` (or None with `delay_optional`), `protocol`
    one of :data:`PROTOCOLS`, `loss` a loss model or probability, `h` > 0 and
    `max_age` > 0 or None.
    """
    if not (delay is None and delay_optional) and not isinstance(delay, DelayDistribution):
        raise TypeError("delay must be a DelayDistribution; received "
                        f"{type(delay).__name__}")
    if protocol not in PROTOCOLS:
        raise ValueError(f"protocol must be one of {list(PROTOCOLS)}; "
                         f"received {protocol!r}")
    loss = _as_loss(loss)
    h = as_scalar(h, 'h', positive=True)
    max_age = as_scalar(max_age, 'max_age', positive=True, allow_none=True)
    return delay, loss, protocol, h, max_age


class NetworkChannel:
    r"""One realisation of the packet channel: which packet is applied when.

    Which packet the actuator applies at each grid step depends on the
    timestamps, delays and losses only, never on the values carried, so it
    is computed once per run (:meth:`schedule`); the values are filled in
    by the block (or the batched engine) as the controller sends them.

    Parameters
    ----------
    delay : DelayDistribution
        Packet delay distribution.
    loss : NoLoss, BernoulliLoss or GilbertElliottLoss
        Packet loss; a float is a Bernoulli loss probability.
    protocol : {'newest', 'last'}
    h : float
        Controller sampling period (s).
    dt : float
        Simulation step (s); `h` must be an integer multiple of it.
    seed, run : int
        The realisation's seeds.
    max_age : float, optional
        The actuator keeps the last ``K = ceil(max_age / h)`` packets sent;
        a packet whose delay exceeds ``K h`` is discarded.  Default: the
        delay's 1 - 1e-7 quantile plus `h` (at most 60 s).

    """

    def __init__(self, delay, loss, protocol, h, dt, seed, run, max_age=None):
        self.delay, self.loss, self.protocol, self.h, max_age = _check_channel(
            delay, loss, protocol, h, max_age)
        self.dt = as_scalar(dt, 'dt', positive=True)
        self.N = multiple_of(self.h, self.dt, 'h', 'dt')
        self.seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
        self.run = as_scalar(run, 'run', integer=True, nonnegative=True)
        if max_age is None:
            max_age = as_scalar(min(delay.quantile(1 - 1e-7), 60.0) + self.h,
                                'max_age', positive=True)
        self.max_age = max_age
        #: Ring-buffer length in packets.
        self.K = max(1, int(math.ceil(self.max_age / self.h - 1e-9)))
        self._sched = np.zeros(0, dtype=np.int64)

    def delays(self, count):
        """Draw the delays (s) of the first `count` packets.

        Parameters
        ----------
        count : int
            Number of packets.

        Returns
        -------
        ndarray, shape (count,)
            The delays (s).

        """
        out = np.empty(count)
        for c in range(-(-count // _CHUNK)):
            rng = np.random.default_rng([self.seed, self.run, 0, c])
            n = min(_CHUNK, count - c * _CHUNK)
            out[c * _CHUNK:c * _CHUNK + n] = self.delay.sample(rng, _CHUNK)[:n]
        check_delays(out, 'delay samples')
        return out

    def schedule(self, nsteps):
        """Packet applied at each grid step ``0 .. nsteps-1`` (-1: hold).

        Parameters
        ----------
        nsteps : int
            Number of grid steps.

        Returns
        -------
        ndarray of int64, shape (nsteps,)
            Packet applied at each step, -1 where the actuator holds.

        """
        if nsteps <= self._sched.size:
            return self._sched[:nsteps]
        npk = (nsteps - 1) // self.N + 1
        idx = np.arange(npk)
        tau = self.delays(npk)
        lost = self.loss.lost(self.seed, self.run, npk)
        send = idx * self.N
        lag = np.maximum(1, np.ceil(tau / self.dt - 1e-9)).astype(np.int64)
        arrive = send + lag
        ok = (~lost) & (lag <= self.K * self.N) & (arrive < nsteps)
        sched = np.full(nsteps, -1, dtype=np.int64)
        a, i = arrive[ok], idx[ok]
        if self.protocol == 'newest':
            best = np.full(nsteps, -1, dtype=np.int64)
            np.maximum.at(best, a, i)
            prev = np.concatenate([[-1], np.maximum.accumulate(best)[:-1]])
            sched = np.where(best > prev, best, -1)
        else:
            exact = send[ok] * self.dt + tau[ok]
            order = np.lexsort((i, exact, a))
            a_s, i_s = a[order], i[order]
            last = np.ones(a_s.size, dtype=bool)
            last[:-1] = a_s[1:] != a_s[:-1]
            sched[a_s[last]] = i_s[last]
        self._sched = sched
        return sched

    def applied(self, k):
        """Packet index applied at step `k` (-1 if the actuator holds).

        Parameters
        ----------
        k : int
            Grid step.

        Returns
        -------
        int
            Packet index applied at step `k`, or -1 if the actuator holds.

        """
        if k >= self._sched.size:
            self.schedule(max(2 * self._sched.size, k + 1, 16384))
        return int(self._sched[k])

    def age(self, nsteps):
        """Age (s) of the input the actuator applies at each step (nan: none yet).

        Parameters
        ----------
        nsteps : int
            Number of grid steps.

        Returns
        -------
        ndarray, shape (nsteps,)
            Age (s) of the applied input at each step; nan before the first arrival.

        """
        sched = self.schedule(nsteps)
        held = np.maximum.accumulate(np.where(sched >= 0, np.arange(nsteps), -1))
        pk = np.where(held >= 0, sched[np.maximum(held, 0)], -1)
        k = np.arange(nsteps)
        return np.where(pk >= 0, (k - pk * self.N) * self.dt, np.nan)

    def __repr__(self):
        return (f"NetworkChannel({self.delay!r}, {self.loss!r}, "
                f"protocol={self.protocol!r}, h={self.h:g}, dt={self.dt:g}, "
                f"seed={self.seed}, run={self.run})")


def create_network_iosystem(model, *, h=0.01, delay=None, loss=None,
                            protocol='newest', seed=0, run=0, dt=None,
                            max_age=None, inputs=None, outputs=None,
                            states=None, name='delay', params=None, **kwargs):
    r"""Create a random-delay, lossy packet channel from ``u[k]`` to ``z[k]``.

    The block replaces the mean-value filter of
    :func:`~ncsftc_control.create_delay_iosystem` in
    :func:`~ncsftc_control.create_ncs_iosystem` (``delay=``).  Packet
    :math:`i` is sent at :math:`t_i = i h` with value :math:`u(t_i)` and
    arrives at :math:`t_i + \tau_i`; the actuator output is

    .. math::

        z(t) = u(t_{i^*(t)}), \qquad
        i^*(t) = \begin{cases}
          \max\{i : \text{arrived and kept by } t\}
            & \text{protocol 'newest'} \\
          \text{the last packet to arrive by } t
            & \text{protocol 'last'}
        \end{cases}

    held between arrivals (zero-order hold), zero before the first arrival.

    Parameters
    ----------
    model : NCSModel
        Gives the number of channels ``m`` and the default rate.
    h : float, optional
        Controller sampling period (s), a multiple of `dt` (default 0.01).
    delay : DelayDistribution, optional
        Packet delay; default ``Exponential(model.lam)``.
    loss : float, NoLoss, BernoulliLoss or GilbertElliottLoss, optional
        Packet loss; a float is a Bernoulli loss probability.  Default none.
    protocol : {'newest', 'last'}, optional
        Actuator rule (default ``'newest'``).
    seed : int, optional
        The realisation is a function of ``(seed, run)`` alone.
    run : int or sequence of int, optional
        The run; a sequence builds the channels of R runs at once, a block
        whose states and outputs have a trailing runs axis (the batch
        convention, :mod:`~ncsftc_control._batching`).
    dt : float, optional
        Simulation step (default `h`); the block is sampled-time.
    max_age : float, optional
        Buffer horizon of the actuator (see :class:`NetworkChannel`).
    inputs, outputs : list of str, optional
        Defaults ``u[k]`` and ``z[k]``.
    states : list of str, optional
        Defaults ``z[k]`` then the send buffer ``buf[j]``.
    name : str, optional
        System name (default ``'delay'``, the slot it fills).
    params : dict, optional
        Default parameters (none are used).
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With attribute ``channel`` (:class:`NetworkChannel`, or the list of
        the runs' channels).

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.network import create_network_iosystem
    >>> net = create_network_iosystem(nc.single_link_robot(), h=0.01, seed=3)
    >>> net.input_labels, net.output_labels
    (['u[0]'], ['z[0]'])

    """
    reject_kwargs(kwargs)
    check_model(model)
    h = as_scalar(h, 'h', positive=True)
    dt = h if dt is None else as_scalar(dt, 'dt', positive=True)
    multiple_of(h, dt, 'h', 'dt')
    delay = Exponential(model.lam) if delay is None else delay
    batch = not isinstance(run, numbers.Integral)
    runs = [run] if not batch else list(run)
    if batch and (not runs or not all(isinstance(r, numbers.Integral)
                                      and not isinstance(r, bool) for r in runs)):
        raise ValueError("run must be an int or a non-empty sequence of ints "
                         f"(one channel per run); received {run!r}")
    chans = [NetworkChannel(delay, loss, protocol, h, dt, seed, int(r), max_age)
             for r in runs]
    chan = chans[0]
    m, K, N, R = model.m, chan.K, chan.N, len(chans)
    cols = np.arange(R)
    sched = np.zeros((0, R), dtype=np.int64)

    def applied(k):
        # packet applied at step k in every run (-1: hold), shape (R,)
        nonlocal sched
        if k >= sched.shape[0]:
            steps = max(2 * sched.shape[0], k + 1, 16384)
            sched = np.stack([c.schedule(steps) for c in chans], axis=1)
        return sched[k]

    # x = [z; buf] with buf the last K packets sent, slot (i mod K) holding
    # packet i; one run (m + K m,) or R runs as columns (m + K m, R).
    def updfcn(t, x, u, params):
        k = int(round(t / dt))
        pk = applied(k + 1)
        if x.ndim == 1:
            z = x[:m]
            buf = x[m:].reshape(K, m)
            if k % N == 0:
                buf = buf.copy()
                buf[(k // N) % K] = u
            if pk[0] >= 0:
                z = buf[pk[0] % K]
            return np.concatenate([z, buf.ravel()])
        # A batch is updated in place (the evaluator's batch step allows
        # it): only one slot of the K m R buffer changes per packet.
        buf = x[m:].view()
        buf.shape = (K, m, R)         # raises rather than copy: writes must land in x
        if k % N == 0:
            buf[(k // N) % K] = u
        if np.any(pk >= 0):
            x[:m] = np.where(pk >= 0, buf[pk % K, :, cols].T, x[:m])
        return x

    def outfcn(t, x, u, params):
        return np.array(x[:m], dtype=float)

    def packets(times):
        # the packet applied at step k + 1 of every run (-1: hold), as updfcn reads it
        k = np.rint(np.asarray(times) / dt).astype(np.int64)
        applied(int(k.max()) + 1)          # the schedule reaches the last step
        return sched[k + 1]                # (n, R)

    def emit(cx, params):
        # the compiled form of updfcn: the same schedule, buffer and rule
        z = [cx.state(c) for c in range(m)]
        cx.set_outputs(z)

        def update():
            u = cx.u
            k = cx.let(f'int(round(t / {lit(dt)}))', step=True)
            send = cx.let(f'{k} % {N} == 0', step=True)
            slot = cx.let(f'({k} // {N}) % {K}', step=True)
            pk = cx.let(f'{cx.feed(packets)}[kk, r]')
            for c in range(m):
                cx.line(f'if {send}: {cx.row(f"{m} + {slot}*{m} + {c}")} = {u[c]}')
            cx.set_next([cx.let(f'({cx.row(f"{m} + ({pk} % {K})*{m} + {c}")} '
                                f'if {pk} >= 0 else {z[c]})', ordered=True)
                         for c in range(m)]
                        + [None] * (K * m))       # the buffer: written in place
        return update

    if states is None:
        states = ([f'z[{k}]' for k in range(m)]
                  + [f'buf[{j}]' for j in range(K * m)])
    sys = nlsys(updfcn, outfcn,
                inputs=inputs or [f'u[{k}]' for k in range(m)],
                outputs=outputs or [f'z[{k}]' for k in range(m)],
                states=states, name=name, dt=dt, params=dict(params or {}))
    set_mark(sys, 'param_schema', {})    # reads no run-time parameters
    sys.channel = chans if batch else chan
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=(), runs=R if batch else None)
