# agechain.py - the age of the applied packet as a finite Markov chain
r"""The age of the packet the actuator applies, as a finite Markov chain.

:class:`~ncsftc_control.network.NetworkChannel` sends packet :math:`j` at
grid step :math:`jN` (:math:`N = h/dt`) with an iid delay :math:`\tau_j`;
it arrives after :math:`\ell_j = \max(1, \lceil \tau_j/dt - 10^{-9}\rceil)`
steps unless it is lost or :math:`\ell_j > K_{buf} N` (the buffer horizon
``max_age``).  The age of the applied packet at step :math:`k`,
:math:`d_k = k - N j^*(k) \ge 1`, selects which delayed input the plant
receives.  :func:`age_chain` builds the exact finite chain behind
:math:`d_k` (truncated at a stationary tail probability `tail`).

Arrival probabilities
---------------------
With loss state :math:`c` (one state for :class:`NoLoss` and
:class:`BernoulliLoss`, two for :class:`GilbertElliottLoss`, the loss
probability of a packet being :math:`l_c`) and the lag CDF
:math:`F(q) = P(\ell \le \min(q, K_{buf} N))`, a packet of age :math:`q`
steps

.. math::

    n_q(c) &= l_c + (1 - l_c)(1 - F(q))
        \quad \text{(has not arrived by age } q\text{)}, \\
    r_q(c) &= (1 - l_c)(F(q) - F(q - 1))
        \quad \text{(arrives exactly at age } q\text{)},

with :math:`n_0 = 1` (no packet arrives in the step it is sent).

Protocol 'newest'
-----------------
Let the applied packet have age :math:`a` and loss state :math:`c`.  The
packets in flight are exactly those newer than it: ages
:math:`a - N, a - 2N, \dots \ge 0`, and none of them has arrived (else a
newer packet would be applied).  Older packets no longer matter, and given
:math:`c` the newer packets' loss states (a Markov chain along the packet
index, transition matrix :math:`T`) and delays are independent of
everything older.  So :math:`(a, c)` is a Markov state; the phase
:math:`k \bmod N = a \bmod N` comes with it.  One step later the candidates
have ages :math:`q_i = a + 1 - iN \ge 1`; the next applied packet is the
youngest that arrives now.  With the backward likelihoods

.. math::

    \gamma_q = T w_{q-N} \ (q > N), \quad \gamma_q = 1 \ (q \le N), \qquad
    w_q = n_q \circ \gamma_q

(:math:`\gamma_q(c)`: the probability that the packets younger than a
packet of age :math:`q` and state :math:`c`, at ages
:math:`q - N, q - 2N, \dots \ge 1`, have not arrived) and the forward
vectors :math:`M_1 = e_c^T T`,
:math:`M_{i+1} = (M_i \circ n_{q_i - 1}) T` (the older candidates have only
not arrived before), the transitions are

.. math::

    P\big((a, c) \to (q_i, c')\big)
        = \frac{M_i(c')\, r_{q_i}(c')\, \gamma_{q_i}(c')}{\gamma_a(c)}, \qquad
    P\big((a, c) \to (a + 1, c)\big) = \frac{\gamma_{a+1}(c)}{\gamma_a(c)}.

For one loss state (:math:`G(q) = (1 - p) F(q)`) this is the hazard form:
with :math:`\eta_q = (G(q) - G(q-1)) / (1 - G(q-1))`, from age :math:`i`
(:math:`N = 1`) the next age is :math:`j \le i` with probability
:math:`\eta_j \prod_{m<j} (1 - \eta_m)` and :math:`i + 1` with probability
:math:`\prod_{m \le i} (1 - \eta_m)`.  The stationary tail at phase
:math:`a \bmod N` is exact and explicit,

.. math::

    P(d > a) = \pi_c^T w_a
        \ \big(= \textstyle\prod_{q \le a,\ q \equiv a\ (N)} (1 - G(q))
        \text{ for one loss state}\big),

e.g. :math:`e^{-\lambda h a (a+1)/2}` for :math:`\mathrm{Exp}(\lambda)`
without loss and :math:`dt = h`.  The chain keeps the ages
:math:`1 \dots K`, with :math:`K \ge N` the smallest age whose tail
:math:`\frac1N \sum_{b = K-N+1}^{K} P(d > b)` is below `tail`; each of the
top :math:`N` ages :math:`b` stands for :math:`b, b + N, b + 2N, \dots`
(same phase).  For one loss state this lumping is exact (the rows of all
the ages a lumped state stands for agree after lumping); for
Gilbert-Elliott the lumped state uses the transitions of its own age
(error of the order of `tail_mass`).  States of probability zero
(:math:`\gamma_a(c) = 0`, e.g. beyond a bounded delay) are dropped, and so
are transient states: the chain is the closed class.

Protocol 'last'
---------------
The last packet to arrive wins, so packets older than the applied one
still matter and the age alone is not Markov.  The chain's state is
:math:`(a, S, c)`: the applied packet's age, the set :math:`S` of the ages
of the packets that are in flight and will arrive (not lost, lag
:math:`\le L`), and the loss state of the newest packet sent.  A packet of
:math:`S` of age :math:`x` arrives in the next step with probability
:math:`(F(x+1) - F(x)) / (F(L) - F(x))`; a new packet joins :math:`S` with
probability :math:`(1 - l_{c'}) F(L)`, :math:`c' \sim T(c, \cdot)`.  If
several arrive in one step the one with the latest exact arrival time
wins: its offset :math:`v = \tau - (\ell - 1) dt` in the step has CDF
:math:`G_\ell(v) = (F_\tau((\ell - 1) dt + v) - F(\ell - 1)) / (F(\ell) -
F(\ell - 1))`, and packet :math:`i` is last with probability
:math:`\int \prod_{j \ne i} G_{\ell_j}\, dG_{\ell_i}`, integrated exactly
for the piecewise-linear interpolant of the :math:`G` on 256 cells per
step (exact when all the :math:`G` are equal, e.g. exponential delays;
:class:`Empirical` and :class:`ConstantDelay` use their atoms exactly,
ties going to the newer packet as in the channel).

Truncation: :math:`L` is the smallest lag with :math:`P(\ell > L) \le`
`tail` (or the buffer horizon, then exact); packets slower than that are
treated as lost.  Ages :math:`a \ge b` are lumped per phase into
:math:`b \dots b + N - 1` (exact, since all packets in flight are then
younger than :math:`L \le b`), with :math:`b = L + m` and :math:`m` the
shortest stretch of steps without an arrival whose probability is below
`tail` (an age :math:`\ge b` needs such a stretch).  The state space grows
like :math:`2^{L/N}`, so the exact chain stops at fast networks: above
`max_states` states :func:`age_chain` raises :class:`ChainTooLargeError`
and Monte Carlo (``ncsftc montecarlo``,
:func:`~ncsftc_control.loop.montecarlo.run_monte_carlo`) is the tool.
"""

import itertools
import math
from dataclasses import dataclass

import numpy as np
from scipy.sparse import coo_matrix
from scipy.sparse.csgraph import connected_components

from .._frames import SummaryDisplay, describe_value, frame, summary_items
from .._validation import as_scalar, multiple_of
from ..model import check_model
from ..network.channel import PROTOCOLS
from ..network.distributions import DelayDistribution, Exponential
from ..network.loss import BernoulliLoss, GilbertElliottLoss, NoLoss
from ..network.spec import NetworkSpec
from ._lags import _LAG_EPS, _LagCDF, _Order

__all__ = ['AgeChain', 'age_chain', 'ChainTooLargeError']


class ChainTooLargeError(ValueError):
    """The exact age chain of this network has more states than allowed."""


@dataclass(frozen=True, eq=False)
class AgeChain(SummaryDisplay):
    r"""The age of the applied packet as a finite Markov chain.

    State :math:`s_k` evolves with ``P``; the actuator applies the packet
    sent ``age[s_k]`` grid steps ago, i.e. the plant receives
    :math:`u_{k - \mathrm{age}[s_k]}` (zero-order hold of the controller
    output sampled every `h`).

    Attributes
    ----------
    P : ndarray, shape (S, S)
        Row-stochastic transition matrix (read-only).
    pi : ndarray, shape (S,)
        Stationary distribution (a time average over the phases when
        ``N > 1``).
    age : ndarray of int, shape (S,)
        Age of the applied packet in grid steps (>= 1); a lumped state
        reports the smallest age it stands for.
    phase : ndarray of int, shape (S,)
        Step within the sampling period, ``k mod N`` (all zero for N = 1).
    loss_state : ndarray of int, shape (S,), or None
        Gilbert-Elliott only, 0 good / 1 bad: the state of the applied
        packet ('newest') or of the newest packet sent ('last').
    inflight : tuple of tuple of int, or None
        'last' only: the ages (steps) of the packets in flight that will
        arrive, per state.
    horizon : int or None
        'last' only: the lag horizon :math:`L` (steps); slower packets are
        treated as lost.
    K : int
        Largest age in the chain (steps): the input buffer a jump system
        needs.
    N : int
        Grid steps per sampling period, ``h / dt``.
    tail_mass : float
        Stationary probability lumped into the truncation: 'newest', the
        exact probability of the ages beyond those represented; 'last', the
        stationary mass of the lumped states (an upper bound).
    mean_age_s : float
        Stationary mean age (s) of the chain, ``dt * pi @ age``.
    h, dt : float
        Sampling period and grid step (s).
    protocol : str
        'newest' or 'last'.

    """

    P: np.ndarray
    pi: np.ndarray
    age: np.ndarray
    phase: np.ndarray
    loss_state: np.ndarray | None
    inflight: tuple | None
    horizon: int | None
    K: int
    N: int
    tail_mass: float
    mean_age_s: float
    h: float
    dt: float
    protocol: str

    def __post_init__(self):
        for name, dtype in (('P', float), ('pi', float), ('age', np.int64),
                            ('phase', np.int64), ('loss_state', np.int64)):
            value = getattr(self, name)
            if value is None:
                continue
            arr = np.array(value, dtype=dtype)
            arr.setflags(write=False)
            object.__setattr__(self, name, arr)

    @property
    def nstates(self):
        """Number of chain states ``S``."""
        return self.pi.size

    def age_pmf(self):
        """Stationary probability mass function of the age.

        Returns
        -------
        ndarray, shape (K,)
            Entry ``a - 1`` is the stationary probability of age ``a``
            steps, ``a = 1 .. K`` (lumped states count at their own age).

        """
        return np.bincount(self.age - 1, weights=self.pi, minlength=self.K)

    def rows(self):
        """One record per age: its stationary probability (:meth:`age_pmf`).

        Returns
        -------
        list of dict
            ``age_steps`` (1 .. K), ``age_s`` (``age_steps * dt``) and
            ``probability``.
        """
        return [{'age_steps': a, 'age_s': a * self.dt, 'probability': float(p)}
                for a, p in enumerate(self.age_pmf(), start=1)]

    def to_dataframe(self):
        """The stationary age distribution as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`.
        """
        return frame(self.rows(), columns=['age_steps', 'age_s', 'probability'])

    def _summary(self):
        return ([('protocol', self.protocol), ('states', describe_value(self.nstates))]
                + summary_items(self, ('K', 'N', 'h', 'dt', 'mean_age_s', 'tail_mass')))

    def _summary_title(self):
        return 'AgeChain: age of the applied packet'

    def sample_path(self, nsteps, rng):
        """Simulate the chain from its stationary distribution.

        Parameters
        ----------
        nsteps : int
            Number of steps, >= 0.
        rng : numpy.random.Generator or int
            Random generator (an int seeds ``numpy.random.default_rng``).

        Returns
        -------
        ndarray of int64, shape (nsteps,)
            Chain-state indices (use ``age[path]`` for the ages).

        """
        nsteps = as_scalar(nsteps, 'nsteps', integer=True, nonnegative=True)
        if isinstance(rng, np.random.Generator):
            gen = rng
        elif isinstance(rng, (int, np.integer)) and not isinstance(rng, bool):
            gen = np.random.default_rng(int(rng))
        else:
            raise TypeError("rng must be a numpy.random.Generator or an int "
                            f"seed; received {type(rng).__name__}")
        path = np.empty(nsteps, dtype=np.int64)
        if nsteps == 0:
            return path
        cum = np.cumsum(self.P, axis=1)
        last = self.nstates - 1
        u = gen.random(nsteps)
        s = min(int(np.searchsorted(np.cumsum(self.pi), u[0], side='right')),
                last)
        path[0] = s
        for k in range(1, nsteps):
            s = min(int(np.searchsorted(cum[s], u[k], side='right')), last)
            path[k] = s
        return path

    def __repr__(self):
        return (f"AgeChain(protocol={self.protocol!r}, S={self.nstates}, "
                f"K={self.K}, N={self.N}, mean_age_s={self.mean_age_s:.6g}, "
                f"tail_mass={self.tail_mass:.3g})")


def age_chain(network, *, model=None, dt=None, tail=1e-9, max_states=4096):
    r"""The age of the applied packet of a packet channel as a Markov chain.

    The derivation is in the module docstring (:mod:`~ncsftc_control.analysis.agechain`).

    Parameters
    ----------
    network : NetworkSpec
        The channel (delay, loss, protocol, h, max_age).
    model : NCSModel, optional
        Required when ``network.delay`` is None (the delay is then
        ``Exponential(model.lam)``).
    dt : float, optional
        Grid step (s); must divide ``network.h``.  Default ``network.h``.
    tail : float, optional
        Truncation: stationary probability (and per-packet lag
        probability, for 'last') allowed beyond the chain, in (0, 1).
    max_states : int, optional
        Largest number of states to build (default 4096).

    Returns
    -------
    AgeChain
        The chain: transition matrix, stationary distribution and the age
        of the applied packet in each state.

    Raises
    ------
    ChainTooLargeError
        If the chain would have more than `max_states` states (typically
        'last' over a network whose delays span many sampling periods).

    Examples
    --------
    >>> from ncsftc_control.analysis.agechain import age_chain
    >>> from ncsftc_control.network import Exponential, NetworkSpec
    >>> chain = age_chain(NetworkSpec(Exponential(1.0), h=0.01))
    >>> chain.K, round(chain.mean_age_s, 4)
    (64, 0.1255)

    """
    if not isinstance(network, NetworkSpec):
        raise TypeError("network must be a NetworkSpec (a packet channel, e.g. "
                        "network_spec('exp')); received "
                        f"{type(network).__name__}")
    if model is not None:
        check_model(model)
    if network.delay is None:
        if model is None:
            raise ValueError("model is required when network.delay is None "
                             "(the delay is then Exponential(model.lam)); "
                             "received model=None")
        delay = Exponential(model.lam)
    else:
        delay = network.delay
    if not isinstance(delay, DelayDistribution):
        raise TypeError("network.delay must be a DelayDistribution; received "
                        f"{type(delay).__name__}")
    h = network.h
    dt = h if dt is None else as_scalar(dt, 'dt', positive=True)
    N = multiple_of(h, dt, 'network.h', 'dt')
    tail = as_scalar(tail, 'tail')
    if not 0.0 < tail < 1.0:
        raise ValueError(f"tail must be a probability in (0, 1); received "
                         f"{tail!r}")
    max_states = as_scalar(max_states, 'max_states', integer=True,
                           positive=True)
    if network.protocol not in PROTOCOLS:
        raise ValueError(f"network.protocol must be one of {list(PROTOCOLS)}; "
                         f"received {network.protocol!r}")
    loss = _loss_chain(network.loss)
    lagcdf = _LagCDF(delay, dt, N, h, network.max_age)
    recurrent = loss[2] > 0
    if np.all((1.0 - loss[1][recurrent]) * lagcdf(lagcdf.maxlag) <= 0.0):
        raise ValueError("no packet ever arrives over this network (every "
                         "packet is lost or slower than the buffer horizon); "
                         f"received loss={network.loss!r}, delay={delay!r}")
    if network.protocol == 'newest':
        parts = _newest(lagcdf, loss, N, tail, max_states)
    else:
        parts = _last(lagcdf, loss, N, tail, max_states, delay, dt)
    P, age, loss_state, inflight = (parts['P'], parts['age'],
                                    parts['loss_state'], parts['inflight'])
    P, keep = _closed_class(P)
    age = age[keep]
    loss_state = None if loss_state is None else loss_state[keep]
    inflight = None if inflight is None else tuple(inflight[i] for i in keep)
    if P.shape[0] > max_states:
        raise ChainTooLargeError(
            f"the exact {network.protocol!r} age chain has {P.shape[0]} states "
            f"for this network, more than max_states={max_states}; raise "
            "max_states or use Monte Carlo (`ncsftc montecarlo` / "
            "`run_monte_carlo`) instead")
    pi = _stationary(P)
    if network.protocol == 'last':    # the lumped states' mass (a bound)
        tail_mass = float(pi[age >= parts['lumped_from']].sum())
    else:
        tail_mass = parts['tail_mass']
    return AgeChain(P=P, pi=pi, age=age, phase=age % N, loss_state=loss_state,
                    inflight=inflight, horizon=parts['horizon'],
                    K=int(age.max()), N=N, tail_mass=float(tail_mass),
                    mean_age_s=float(dt * (pi @ age)), h=h, dt=dt,
                    protocol=network.protocol)


def _loss_chain(loss):
    """Loss model as a hidden chain along the packet index: (T, l, pi_c)."""
    if isinstance(loss, GilbertElliottLoss):
        T = np.array([[1.0 - loss.p_gb, loss.p_gb],
                      [loss.p_bg, 1.0 - loss.p_bg]])
        lc = np.array([loss.loss_good, loss.loss_bad])
        pic = np.array([loss.p_bg, loss.p_gb]) / (loss.p_gb + loss.p_bg)
        return T, lc, pic
    if isinstance(loss, BernoulliLoss):
        return np.ones((1, 1)), np.array([loss.p]), np.ones(1)
    if isinstance(loss, NoLoss):
        return np.ones((1, 1)), np.zeros(1), np.ones(1)
    raise TypeError("network.loss must be NoLoss, BernoulliLoss or "
                    f"GilbertElliottLoss; received {type(loss).__name__}")


def _newest(F, loss, N, tail, max_states):
    """Transition matrix over (age, loss state) for protocol 'newest'."""
    T, lc, pic = loss
    C = lc.size
    Q = max_states // C + N + 2
    Fq = F(np.arange(Q))
    n = lc + (1.0 - lc) * (1.0 - Fq[:, None])            # (Q, C), n[0] = 1
    r = np.zeros_like(n)
    r[1:] = (1.0 - lc) * np.diff(Fq)[:, None]
    gam = np.ones((Q, C))
    w = np.zeros((Q, C))
    K = None
    for b in range(1, Q):
        if b > N:
            gam[b] = T @ w[b - N]
        w[b] = n[b] * gam[b]
        if K is None and b >= N:
            beyond = float(np.mean(w[b - N + 1:b + 1] @ pic))
            if beyond < tail:
                K, tail_mass = b, beyond
        if K is not None and b >= K + 1:
            break
    if K is None or K * C > max_states:
        raise ChainTooLargeError(
            f"the exact 'newest' age chain needs more than {max_states} states "
            f"for this network (the age still exceeds {(Q - N - 2) * F.dt:g} s "
            f"with probability >= tail={tail:g}); raise max_states or tail, "
            "or use Monte Carlo (`ncsftc montecarlo` / `run_monte_carlo`) "
            "instead")
    S = K * C
    ages = np.arange(1, K + 1)
    cs = np.arange(C)
    P = np.zeros((S, S))
    g_a = gam[1:K + 1]                                      # (K, C)
    with np.errstate(divide='ignore', invalid='ignore'):
        inv = np.where(g_a > 0, 1.0 / g_a, 0.0)
    # no arrival: the age grows (lumped per phase beyond K)
    nxt = np.where(ages + 1 > K, ages + 1 - N, ages + 1)
    rows = (ages[:, None] - 1) * C + cs
    P[rows, (nxt[:, None] - 1) * C + cs] += gam[ages + 1] * inv
    # arrivals: the youngest arriving candidate q_i = a + 1 - i N
    M = np.broadcast_to(T, (K, C, C)).copy()                # M[a, c, c']
    for i in range(1, K // N + 1):
        act = ages >= i * N
        a = ages[act]
        q = a + 1 - i * N
        contrib = M[act] * (r[q] * gam[q])[:, None, :] * inv[a - 1][:, :, None]
        rr = (a[:, None, None] - 1) * C + cs[None, :, None]
        cc = (q[:, None, None] - 1) * C + cs[None, None, :]
        P[rr, cc] += contrib
        M[act] = (M[act] * n[q - 1][:, None, :]) @ T
    valid = (g_a > 0).ravel()
    age = np.repeat(ages, C)
    loss_state = np.tile(cs, K) if C > 1 else None
    P = _restrict(P, valid)
    return dict(P=P, age=age[valid], inflight=None, horizon=None,
                loss_state=None if loss_state is None else loss_state[valid],
                tail_mass=tail_mass)


def _restrict(P, keep):
    """P restricted to the states `keep` (mask or indices), rows renormalised."""
    P = P[keep][:, keep]
    tot = P.sum(axis=1)
    if np.any(np.abs(tot - 1.0) > 1e-6):
        raise RuntimeError(f"internal error: age-chain rows sum to "
                           f"{tot.min():.9g} .. {tot.max():.9g}, not 1")
    return P / tot[:, None]


def _closed_class(P):
    """The unique closed communicating class of P: (P restricted, indices)."""
    S = P.shape[0]
    i, j = np.nonzero(P > 0)
    graph = coo_matrix((np.ones(i.size), (i, j)), shape=(S, S)).tocsr()
    ncomp, label = connected_components(graph, directed=True,
                                        connection='strong')
    leaks = np.zeros(ncomp, dtype=bool)
    leaks[label[i[label[i] != label[j]]]] = True
    closed = np.flatnonzero(~leaks)
    if closed.size != 1:
        raise RuntimeError(f"internal error: the age chain has {closed.size} "
                           "closed classes, expected one")
    keep = np.flatnonzero(label == closed[0])
    return _restrict(P, keep), keep


def _stationary(P):
    """Stationary distribution of an irreducible row-stochastic P."""
    S = P.shape[0]
    A = P.T - np.eye(S)
    A[-1, :] = 1.0
    b = np.zeros(S)
    b[-1] = 1.0
    pi = np.linalg.solve(A, b)
    pi = np.clip(pi, 0.0, None)
    return pi / pi.sum()


def _hmm_prob(prior, T, liks):
    """P(all evidence) for a loss chain: prior diag(l_1) T diag(l_2) ... 1."""
    v = prior.copy()
    for k, lik in enumerate(liks):
        if k:
            v = v @ T
        v = v * lik
    return float(v.sum())


def _fmt_count(log10x):
    if log10x < 6:
        return f"{round(10 ** log10x):,}"
    e = math.floor(log10x)
    return f"{10 ** (log10x - e):.1f}e+{e}"


def _last(F, loss, N, tail, max_states, delay, dt):
    """Transition matrix over (age, in-flight set, loss state) for 'last'."""
    T, lc, pic = loss
    C = lc.size
    L = _last_lag_horizon(F, delay, tail, dt)
    Fx = F(np.arange(L + 1))
    sizes = (L, N, C, max_states)
    est = _last_state_count(L + N, *sizes[:3])
    if est > math.log10(16 * max_states):
        raise _last_too_large(est, L, N, max_states)
    block = _last_lump_boundary(Fx, loss, sizes, tail)
    acap = block + N - 1
    est = _last_state_count(acap, *sizes[:3])
    if est > math.log10(16 * max_states):
        raise _last_too_large(est, L, N, max_states)
    moves = _LastMoves(F, loss, N, L, Fx, _Order(F, delay, dt))
    start_age = next(a for a in range(block, acap + 1) if a % N == 0)
    start = (start_age, 1 if moves.entry[0] > 0 else 0, int(np.argmax(pic)))
    states, (rows, cols, vals) = _last_reachable(start, moves, acap, N, est, sizes)
    nS = len(states)
    P = coo_matrix((vals, (rows, cols)), shape=(nS, nS)).toarray()
    age = np.array([s[0] for s in states], dtype=np.int64)
    inflight = [tuple(x for x in range(L) if s[1] >> x & 1) for s in states]
    loss_state = np.array([s[2] for s in states]) if C > 1 else None
    return dict(P=P, age=age, loss_state=loss_state, inflight=inflight,
                horizon=L, lumped_from=block)


def _last_lag_horizon(F, delay, tail, dt):
    """Lag horizon L of 'last': P(lag > L) <= tail (or the buffer horizon)."""
    if F.atoms is not None:
        return int(min(F.atom_lags.max(), F.maxlag))
    q = delay.quantile(1.0 - tail)
    L = max(1, int(math.ceil(q / dt - _LAG_EPS)))
    while L < F.maxlag and 1.0 - F(L) > tail:
        L += 1
    return int(min(L, F.maxlag))


def _last_state_count(acap, L, N, C):
    """log10 of a bound on the number of states with ages up to `acap`."""
    logs = []
    for a in range(1, acap + 1):
        cand = len(range(a % N, L, N)) - (1 if a < L else 0)
        logs.append(cand * math.log10(2.0))
    mx = max(logs)
    return mx + math.log10(sum(10 ** (v - mx) for v in logs)) + math.log10(C)


def _last_too_large(log10x, L, N, max_states):
    """The error of a 'last' chain with about ``10**log10x`` states."""
    return ChainTooLargeError(
        f"the exact 'last' age chain has ~{_fmt_count(log10x)} states for "
        f"this network (lag horizon {-(-L // N)} packets), more than "
        f"max_states={max_states}; use Monte Carlo (`ncsftc montecarlo` / "
        "`run_monte_carlo`) instead")


def _last_lump_boundary(Fx, loss, sizes, tail):
    """Lump boundary ``b = L + m``: P(no arrival during m steps) < tail."""
    T, lc, pic = loss
    L, N, C, max_states = sizes
    m = 1
    while True:
        worst = 0.0
        for ph in range(N):
            xs = np.arange(ph, m + L, N)[::-1]               # oldest first
            dF = Fx[np.minimum(xs, L)] - Fx[np.clip(xs - m, 0, L)]
            liks = 1.0 - np.outer(dF, 1.0 - lc)
            worst = max(worst, _hmm_prob(pic, T, liks))
        if worst < tail:
            return L + m
        m += 1
        if m > 16 * max_states:
            raise _last_too_large(_last_state_count(L + m, L, N, C), L, N, max_states)


class _LastMoves:
    """One step of 'last' from (in-flight set, phase, loss state), memoised."""

    def __init__(self, F, loss, N, L, Fx, order):
        self.T, lc, _ = loss
        self.C, self.N, self.L, self.order = lc.size, N, L, order
        FL = Fx[L]
        with np.errstate(divide='ignore', invalid='ignore'):
            den = FL - Fx[:-1]
            eta = np.where(den > 0, np.diff(Fx) / den, 1.0)   # eta[x-1]: age x
        self.eta = np.concatenate([[0.0], eta])
        self.entry = (1.0 - lc) * FL
        self.moves = {}

    def _new_packets(self, ph, c):
        """(probability, sent bit, next loss state) of the next step's send."""
        T, entry = self.T, self.entry
        if (ph + 1) % self.N == 0:
            new = []
            for c2 in range(self.C):
                if T[c, c2] > 0:
                    new += [(T[c, c2] * entry[c2], 1, c2),
                            (T[c, c2] * (1.0 - entry[c2]), 0, c2)]
        else:
            new = [(1.0, 0, c)]
        return [o for o in new if o[0] > 0]

    def __call__(self, S, ph, c):
        key = (S, ph, c)
        if key in self.moves:
            return self.moves[key]
        eta = self.eta
        shifted = [x + 1 for x in range(self.L) if S >> x & 1]
        new = self._new_packets(ph, c)
        out = {}
        for pick in itertools.product((0, 1), repeat=len(shifted)):
            pa = 1.0
            for x, arr in zip(shifted, pick, strict=True):
                pa *= eta[x] if arr else 1.0 - eta[x]
            if pa <= 0:
                continue
            arrived = tuple(x for x, arr in zip(shifted, pick, strict=True) if arr)
            rest = sum(1 << x for x, arr in zip(shifted, pick, strict=True)
                       if not arr)
            wins = (zip(arrived, self.order(arrived), strict=True) if arrived
                    else [(0, 1.0)])
            for x, po in wins:
                for pn, bit, c2 in new:
                    k2 = (x, rest | bit, c2)
                    out[k2] = out.get(k2, 0.0) + pa * po * pn
        self.moves[key] = list(out.items())
        return self.moves[key]


def _last_reachable(start, moves, acap, N, est, sizes):
    """The states reachable from `start` (breadth first) and the transitions."""
    L, _, _, max_states = sizes
    index = {start: 0}
    states = [start]
    rows, cols, vals = [], [], []
    limit = 4 * max_states
    for s_id, (a, S, c) in enumerate(states):   # grows while iterating (BFS)
        nxt_age = a + 1 if a + 1 <= acap else a + 1 - N
        for (x, S2, c2), p in moves(S, a % N, c):
            st = (x if x else nxt_age, S2, c2)
            j = index.get(st)
            if j is None:
                j = index[st] = len(states)
                states.append(st)
                if len(states) > limit:
                    raise _last_too_large(est, L, N, max_states)
            rows.append(s_id)
            cols.append(j)
            vals.append(p)
    if len(states) > limit:
        raise _last_too_large(est, L, N, max_states)
    return states, (rows, cols, vals)
