"""The age chain against closed forms and against the channel's own schedules.

Statistical bounds (part b, c).  Each network runs ``RUNS`` independent
channel realisations of ``DURATION`` s, the first ``WARM`` s (and anything
before the first arrival) dropped; the channel state at each step is mapped to
a chain state (age, lumped beyond ``K`` as the chain does; the applied
packet's Gilbert-Elliott state; for 'last' the set of packets in flight that
will arrive and the newest packet's Gilbert-Elliott state).

* Stationary pmf of the age: the time average of an indicator over ``n``
  steps of the chain has asymptotic variance
  ``sigma^2 = 2 pi(f~ Z f~) - pi(f~^2)``, ``Z = (I - P + 1 pi)^-1`` (Markov
  chain CLT, computed from the chain itself, i.e. under the null hypothesis);
  every age with an expected count >= 50 must be within 5 ``sigma/sqrt(n)``.
* Transition frequencies: given ``n_i`` visits to state ``i`` the next states
  are iid draws from row ``i`` (strong Markov property), so the count of
  ``i -> j`` is Binomial(n_i, P_ij); cells with ``n_i P_ij >= 20`` and
  ``n_i (1 - P_ij) >= 20`` must be within 5 binomial standard errors.
* Structure: every visited state is a chain state and no transition with
  ``P_ij = 0`` is ever observed.
"""

import math

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis.agechain import AgeChain, ChainTooLargeError, age_chain
from ncsftc_control.network import (
    ConstantDelay,
    DelayDistribution,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    GilbertElliottLoss,
    LogNormal,
    NetworkSpec,
    Uniform,
    network_spec,
)

RUNS, DURATION, WARM, SEED = 20, 200.0, 10.0, 7
Z_BOUND = 5.0


# ---------------------------------------------------------------- helpers

def lump(age, chain):
    """Ages beyond K folded into the lumped states (same phase), as the chain does."""
    K, N = chain.K, chain.N
    return np.where(age > K, age - N * ((age - K + N - 1) // N), age)


def _codes(age, bits, c):
    return (age.astype(np.int64) << 40) | (bits.astype(np.int64) << 1) | c


def chain_codes(chain):
    bits = np.zeros(chain.nstates, dtype=np.int64)
    if chain.inflight is not None:
        bits = np.array([sum(1 << x for x in s) for s in chain.inflight])
    c = (np.zeros(chain.nstates, dtype=np.int64) if chain.loss_state is None
         else chain.loss_state)
    return _codes(chain.age, bits, c)


def channel_states(spec, chain, run):
    """Chain-state index of the channel at each step of run `run` (-1: none)."""
    dt, N = chain.dt, chain.N
    ch = spec.channel(None, SEED, run, dt)
    nsteps = int(round(DURATION / dt))
    age_s = ch.age(nsteps)
    k0 = max(int(np.flatnonzero(~np.isnan(age_s))[0]), int(round(WARM / dt)))
    k = np.arange(k0, nsteps)
    age = lump(np.rint(age_s[k0:] / dt).astype(np.int64), chain)
    npk = (nsteps - 1) // N + 1
    c = np.zeros(k.size, dtype=np.int64)
    bits = np.zeros(k.size, dtype=np.int64)
    bad = (ch.loss.bad_states(SEED, run, npk) if chain.loss_state is not None
           else None)
    if chain.protocol == 'newest':
        if bad is not None:       # Gilbert-Elliott state of the applied packet
            sched = ch.schedule(nsteps)
            held = np.maximum.accumulate(np.where(sched >= 0, np.arange(nsteps), -1))
            c = bad[sched[held[k0:]]].astype(np.int64)
    else:
        L = chain.horizon
        tau = ch.delays(npk)
        lost = ch.loss.lost(SEED, run, npk)
        lag = np.maximum(1, np.ceil(tau / dt - 1e-9)).astype(np.int64)
        for x in range(L):        # packets of age x in flight that will arrive
            s = k - x
            sent = (s >= 0) & (s % N == 0)
            j = np.where(sent, s // N, 0)
            fly = sent & ~lost[j] & (lag[j] > x) & (lag[j] <= L)
            bits |= np.where(fly, 1 << x, 0)
        if bad is not None:       # Gilbert-Elliott state of the newest packet
            c = bad[k // N].astype(np.int64)
    codes = chain_codes(chain)
    order = np.argsort(codes)
    obs = _codes(age, bits, c)
    pos = np.clip(np.searchsorted(codes[order], obs), 0, codes.size - 1)
    return np.where(codes[order][pos] == obs, order[pos], -1)


def compare_with_channel(spec, dt=None):
    """Check the chain against RUNS channel realisations; return the measurements."""
    chain = age_chain(spec, dt=dt)
    S, P, pi = chain.nstates, chain.P, chain.pi
    counts = np.zeros((S, S))
    occ = np.zeros(S)
    for run in range(RUNS):
        st = channel_states(spec, chain, run)
        assert np.all(st >= 0), "the channel visited a state the chain lacks"
        np.add.at(counts, (st[:-1], st[1:]), 1.0)
        occ += np.bincount(st, minlength=S)
    n = occ.sum()
    assert counts[P == 0].sum() == 0, "a transition of probability 0 happened"
    # stationary pmf of the age, Markov-chain CLT standard errors
    F = np.zeros((S, chain.K))
    F[np.arange(S), chain.age - 1] = 1.0
    pmf, emp = pi @ F, occ @ F / n
    Ft = F - pmf
    Z = np.linalg.inv(np.eye(S) - P + np.outer(np.ones(S), pi))
    var = (2 * np.einsum('s,sa,sa->a', pi, Ft, Z @ Ft)
           - np.einsum('s,sa->a', pi, Ft ** 2))
    se = np.sqrt(np.maximum(var, 0.0) / n)
    cells = pmf * n >= 50
    z_pmf = np.abs(emp - pmf)[cells] / se[cells]
    assert z_pmf.max() < Z_BOUND, (z_pmf.max(), np.abs(emp - pmf).max())
    # transitions, binomial standard errors
    n_i = counts.sum(axis=1)[:, None]
    freq = counts / np.maximum(n_i, 1.0)
    ok = (n_i * P >= 20) & (n_i * (1 - P) >= 20)
    z_tr = np.abs(freq - P)[ok] / np.sqrt(P * (1 - P) / np.maximum(n_i, 1.0))[ok]
    assert z_tr.max() < Z_BOUND, z_tr.max()
    return dict(chain=chain, pmf_dev=np.abs(emp - pmf).max(), z_pmf=z_pmf.max(),
                n_pmf=int(cells.sum()), z_tr=z_tr.max(), n_tr=int(ok.sum()))


def closed_form_pmf(delay, p_loss, h, N, amax):
    """pmf of the 'newest' age from P(d > a) = prod_{q <= a, q = a mod N} (1 - G(q))."""
    dt = h / N
    q = np.arange(1, amax + 1)
    G = (1 - p_loss) * delay.cdf((q + 1e-9) * dt)
    tail = np.ones(amax + 1)                         # tail[a] = P(d > a)
    for a in range(1, amax + 1):
        tail[a] = (1 - G[a - 1]) * (tail[a - N] if a - N >= 1 else 1.0)
    pmf = np.array([(tail[a - N] if a - N >= 1 else 1.0) - tail[a]
                    for a in range(1, amax + 1)]) / N
    return pmf, tail


# ---------------------------------------------------------------- (a) analytic

def test_exponential_tail_mean_age_and_K():
    # Expected values: P(d > a) = exp(-lam h a(a+1)/2) (module docstring,
    # G(q) = 1 - exp(-lam q h)); mean age h * sum_{a>=0} P(d > a) summed here
    # to a = 10^4; K = min{a : P(d > a) < 1e-9} = 64 since 64*65 > 200 ln 1e9.
    lam, h = 1.0, 0.01
    chain = age_chain(NetworkSpec(Exponential(lam), h=h))
    a = np.arange(0, 10_000)
    tail = np.exp(-lam * h * a * (a + 1) / 2)
    assert chain.K == 64 == int(np.argmax(tail < 1e-9))
    mean_age = h * tail.sum()
    assert round(mean_age, 4) == 0.1255
    assert chain.mean_age_s == pytest.approx(mean_age, abs=1e-9)
    chain_tail = 1 - np.concatenate([[0.0], np.cumsum(chain.age_pmf())])
    np.testing.assert_allclose(chain_tail[:64], tail[:64], rtol=1e-7, atol=1e-13)
    assert chain.tail_mass == pytest.approx(tail[64], rel=1e-6)
    assert chain.N == 1 and np.all(chain.phase == 0) and chain.loss_state is None


@pytest.mark.parametrize('delay, p_loss, N', [
    (Exponential(1.0), 0.2, 1),
    (Exponential(1.0), 0.0, 2),
    (Erlang(2, mean=1.0), 0.1, 3),
    (LogNormal(mean=0.5, cv=1.0), 0.0, 1),
])
def test_newest_matches_closed_form(delay, p_loss, N):
    # Expected: the product formula of closed_form_pmf (module docstring),
    # exact for one loss state; the top N (lumped) ages are left out.
    h = 0.01
    chain = age_chain(NetworkSpec(delay, loss=p_loss, h=h), dt=h / N)
    pmf, tail = closed_form_pmf(delay, p_loss, h, N, chain.K)
    np.testing.assert_allclose(chain.age_pmf()[:-N], pmf[:-N], rtol=1e-6,
                               atol=1e-13)
    assert np.all(chain.phase == chain.age % N)
    beyond = np.mean(tail[chain.K - N + 1:chain.K + 1])
    assert chain.tail_mass == pytest.approx(beyond, rel=1e-6) and beyond < 1e-9


def test_bounded_delays_with_hazards_of_one():
    # Uniform(0, 0.03), h = dt = 0.01: G = 1/3, 2/3, 1, so P(d > a) = 1, 2/3,
    # 2/9, 0 and the pmf is (1/3, 4/9, 2/9); a constant delay of 5 steps
    # gives age 5 always (ages 1..4 are transient and dropped).
    chain = age_chain(NetworkSpec(Uniform(0.0, 0.03), h=0.01))
    np.testing.assert_allclose(chain.age_pmf(), [1 / 3, 4 / 9, 2 / 9], atol=1e-12)
    assert chain.tail_mass == 0.0
    const = age_chain(NetworkSpec(ConstantDelay(0.05), h=0.01))
    assert const.nstates == 1 and const.K == 5
    np.testing.assert_array_equal(const.P, [[1.0]])


def test_gilbert_elliott_with_equal_losses_is_bernoulli():
    # Expected: with loss_good = loss_bad = p the loss state carries no
    # information, so the age pmf must equal the Bernoulli(p) chain's.
    h = 0.01
    ge = age_chain(NetworkSpec(Exponential(1.0), loss=GilbertElliottLoss(
        0.1, 0.3, loss_good=0.2, loss_bad=0.2), h=h))
    be = age_chain(NetworkSpec(Exponential(1.0), loss=0.2, h=h))
    assert ge.K == be.K and ge.nstates == 2 * be.nstates
    np.testing.assert_allclose(ge.age_pmf(), be.age_pmf(), atol=1e-12)
    # stationary share of the bad state: p_gb / (p_gb + p_bg) = 0.25
    assert ge.pi[ge.loss_state == 1].sum() == pytest.approx(0.25, abs=1e-12)


@pytest.mark.parametrize('delay, N', [(ConstantDelay(0.03), 1),
                                      (Uniform(0.0, 0.01), 2)])
def test_last_equals_newest_without_overtaking(delay, N):
    # Expected: when a packet always arrives before the next is sent (or all
    # delays are equal) no packet overtakes another and both rules agree.
    h = 0.01
    new = age_chain(NetworkSpec(delay, protocol='newest', h=h), dt=h / N)
    last = age_chain(NetworkSpec(delay, protocol='last', h=h), dt=h / N)
    pn, pl = new.age_pmf(), last.age_pmf()
    k = min(pn.size, pl.size)
    np.testing.assert_allclose(pl[:k], pn[:k], atol=1e-9)
    assert pl[k:].sum() < 1e-9 and pn[k:].sum() < 1e-9


def test_chain_structure_and_sample_path():
    # Expected: P row-stochastic, pi P = pi, read-only arrays; a stationary
    # sample path of 2e5 steps has age pmf within 5 CLT standard errors.
    chain = age_chain(NetworkSpec(Exponential(mean=0.3), loss=0.1, h=0.01))
    assert isinstance(chain, AgeChain)
    np.testing.assert_allclose(chain.P.sum(axis=1), 1.0, atol=1e-12)
    np.testing.assert_allclose(chain.pi @ chain.P, chain.pi, atol=1e-14)
    assert chain.pi.sum() == pytest.approx(1.0) and np.all(chain.age >= 1)
    with pytest.raises(ValueError):
        chain.P[0, 0] = 0.5
    with pytest.raises(AttributeError):
        chain.K = 3
    path = chain.sample_path(200_000, np.random.default_rng(5))
    assert path.dtype == np.int64 and path.min() >= 0
    emp = np.bincount(chain.age[path] - 1, minlength=chain.K) / path.size
    pmf = chain.age_pmf()
    S = chain.nstates
    F = np.zeros((S, chain.K))
    F[np.arange(S), chain.age - 1] = 1.0
    Ft = F - pmf
    Z = np.linalg.inv(np.eye(S) - chain.P + np.outer(np.ones(S), chain.pi))
    var = (2 * np.einsum('s,sa,sa->a', chain.pi, Ft, Z @ Ft)
           - np.einsum('s,sa->a', chain.pi, Ft ** 2))
    big = pmf * path.size >= 50
    assert np.all(np.abs(emp - pmf)[big] < Z_BOUND * np.sqrt(var[big] / path.size))
    np.testing.assert_array_equal(chain.sample_path(50, 9), chain.sample_path(50, 9))


def test_delay_cdfs():
    # Expected: cdf inverts quantile; the constant delay's step is
    # right-continuous; the empirical CDF counts samples <= t.
    for d in (Exponential(2.0), Erlang(3, mean=1.0), Gamma(1.5, 2.0),
              Uniform(0.1, 0.4), LogNormal(mean=0.5, cv=0.7)):
        q = np.array([0.01, 0.3, 0.9])
        np.testing.assert_allclose(d.cdf([d.quantile(x) for x in q]), q, rtol=1e-9)
        assert d.cdf(-1.0) == 0.0
    assert Exponential(2.0).cdf(0.5) == pytest.approx(1 - math.exp(-1.0))
    np.testing.assert_array_equal(ConstantDelay(0.2).cdf([0.1999, 0.2, 0.3]),
                                  [0.0, 1.0, 1.0])
    np.testing.assert_allclose(Empirical([0.1, 0.2, 0.2, 0.5]).cdf([0.1, 0.2, 0.49, 1]),
                               [0.25, 0.75, 0.75, 1.0])
    with pytest.raises(NotImplementedError, match='cdf'):
        DelayDistribution().cdf(0.1)


# ------------------------------------------------- (b) 'newest' vs the channel

NEWEST_NETWORKS = {
    'exp-0.3': (NetworkSpec(Exponential(mean=0.3)), None),
    'exp-1': (NetworkSpec(Exponential(mean=1.0)), None),
    'exp-2': (NetworkSpec(Exponential(mean=2.0)), None),
    'erlang2-1': (NetworkSpec(Erlang(2, mean=1.0)), None),
    'uniform-0-2': (NetworkSpec(Uniform(0.0, 2.0)), None),
    'exp-1-bernoulli-0.2': (NetworkSpec(Exponential(1.0), loss=0.2), None),
    'exp-1-gilbert-elliott': (NetworkSpec(Exponential(1.0), loss=GilbertElliottLoss(
        0.05, 0.2, loss_good=0.05, loss_bad=0.7)), None),
    'exp-1-dt-h/2': (NetworkSpec(Exponential(1.0)), 0.005),
}


@pytest.mark.parametrize('name', list(NEWEST_NETWORKS))
def test_newest_chain_matches_channel_schedules(name):
    # Expected: the channel's own schedules (NetworkChannel.age), bounds in
    # the module docstring.
    spec, dt = NEWEST_NETWORKS[name]
    res = compare_with_channel(spec, dt)
    assert res['n_pmf'] >= 10 and res['n_tr'] >= 100


# ---------------------------------------------------- (c) 'last' vs the channel

LAST_NETWORKS = {
    # strong within-step ordering: a lag-1 packet always lands after a lag-3 one
    'uniform-0.005-0.025': (NetworkSpec(Uniform(0.005, 0.025), protocol='last'), None),
    'uniform-0-0.03-dt-h/2': (NetworkSpec(Uniform(0.0, 0.03), protocol='last'), 0.005),
    # atoms, none differing by a multiple of dt (exact ties are float noise in
    # the channel)
    'empirical': (NetworkSpec(Empirical([0.003, 0.0085, 0.0131, 0.0167, 0.0272]),
                              protocol='last'), None),
    'uniform-gilbert-elliott': (NetworkSpec(Uniform(0.0, 0.03), protocol='last',
                                            loss=GilbertElliottLoss(0.1, 0.3, 0.05, 0.7)),
                                None),
    # exponential, mean 0.4 h (Exp mean 0.02 s needs h >= 0.05 s to fit)
    'exp-0.004': (NetworkSpec(Exponential(mean=0.004), protocol='last'), None),
}


@pytest.mark.parametrize('name', list(LAST_NETWORKS))
def test_last_chain_matches_channel_schedules(name):
    # Expected: the channel's own schedules, mapped to (age, in-flight set,
    # newest packet's loss state); bounds in the module docstring.
    spec, dt = LAST_NETWORKS[name]
    res = compare_with_channel(spec, dt)
    assert res['n_tr'] >= 20


@pytest.mark.parametrize('delay', [Exponential(1.0), Exponential(mean=0.02)])
def test_last_on_a_slow_network_raises_a_clear_error(delay):
    # Expected: 2^(lag horizon) in-flight sets, far above max_states=4096.
    with pytest.raises(ChainTooLargeError) as err:
        age_chain(NetworkSpec(delay, protocol='last', h=0.01))
    msg = str(err.value)
    assert isinstance(err.value, ValueError)
    for part in ("'last'", "states", "max_states=4096", "Monte Carlo",
                 "ncsftc montecarlo", "run_monte_carlo"):
        assert part in msg


# ---------------------------------------------------------------- (d) inputs

class NoCdf(DelayDistribution):
    def sample(self, rng, size):
        return rng.exponential(1.0, size)

    def quantile(self, q):
        return -math.log1p(-q)


@pytest.mark.parametrize('kwargs, exc, word', [
    (dict(network=network_spec('mean')), TypeError, 'network'),
    (dict(network='exp'), TypeError, 'network'),
    (dict(network=NetworkSpec()), ValueError, 'model'),
    (dict(network=NetworkSpec(), model='robot'), TypeError, 'model'),
    (dict(network=NetworkSpec(Exponential(1.0)), dt=0.003), ValueError, 'dt'),
    (dict(network=NetworkSpec(Exponential(1.0)), dt=-0.01), ValueError, 'dt'),
    (dict(network=NetworkSpec(Exponential(1.0)), tail=0.0), ValueError, 'tail'),
    (dict(network=NetworkSpec(Exponential(1.0)), tail=1.5), ValueError, 'tail'),
    (dict(network=NetworkSpec(Exponential(1.0)), max_states=0), ValueError, 'max_states'),
    (dict(network=NetworkSpec(Exponential(1.0)), max_states=2.5), ValueError, 'max_states'),
    (dict(network=NetworkSpec(Exponential(1.0), loss=1.0)), ValueError, 'loss'),
    (dict(network=NetworkSpec(NoCdf())), TypeError, 'network.delay'),
    (dict(network=NetworkSpec(Exponential(1.0)), max_states=10), ChainTooLargeError,
     'max_states'),
])
def test_bad_inputs_name_the_argument(kwargs, exc, word):
    with pytest.raises(exc, match=word):
        age_chain(**kwargs)


def test_default_delay_from_model():
    # Expected: network.delay None means Exponential(model.lam) (lam = 1 here).
    model = nc.single_link_robot()
    a = age_chain(NetworkSpec(h=0.01), model=model)
    b = age_chain(NetworkSpec(Exponential(model.lam), h=0.01))
    np.testing.assert_array_equal(a.P, b.P)


def test_sample_path_bad_inputs():
    chain = age_chain(NetworkSpec(Exponential(1.0)))
    with pytest.raises(TypeError, match='rng'):
        chain.sample_path(10, 'seed')
    with pytest.raises(ValueError, match='nsteps'):
        chain.sample_path(-1, 0)
