import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.loop.simulation import time_vector
from ncsftc_control.network import (
    BernoulliLoss,
    ConstantDelay,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    GilbertElliottLoss,
    LogNormal,
    NetworkChannel,
    NetworkSpec,
    Uniform,
    create_network_iosystem,
    delay_distribution,
    network_spec,
)


def brute_force_applied(tau, lost, protocol, N, dt, nsteps, K):
    """Packet-by-packet actuator, written as a plain loop (reference)."""
    inflight = []
    for i in range(len(tau)):
        lag = max(1, int(np.ceil(tau[i] / dt - 1e-9)))
        if not lost[i] and lag <= K * N:
            inflight.append((i * N + lag, i * N * dt + tau[i], i))
    applied = np.full(nsteps, -1)
    current = -1
    for k in range(nsteps):
        arrivals = [p for p in inflight if p[0] == k]
        if not arrivals:
            continue
        if protocol == 'newest':
            best = max(p[2] for p in arrivals)
            if best > current:
                applied[k] = current = best
        else:
            best = max(arrivals, key=lambda p: (p[1], p[2]))
            applied[k] = current = best[2]
    return applied


@pytest.mark.parametrize('protocol', ['newest', 'last'])
@pytest.mark.parametrize('loss', [None, BernoulliLoss(0.3),
                                  GilbertElliottLoss(0.1, 0.3)])
def test_schedule_matches_packet_by_packet_reference(protocol, loss):
    ch = NetworkChannel(Exponential(5.0), loss, protocol, h=0.02, dt=0.01,
                        seed=4, run=2)
    nsteps = 600
    npk = (nsteps - 1) // ch.N + 1
    tau = ch.delays(npk)
    lost = ch.loss.lost(4, 2, npk)
    ref = brute_force_applied(tau, lost, protocol, ch.N, 0.01, nsteps, ch.K)
    np.testing.assert_array_equal(ch.schedule(nsteps), ref)


def test_block_applies_sent_values_with_constant_delay():
    robot = nc.single_link_robot()
    net = create_network_iosystem(robot, h=0.01, delay=ConstantDelay(0.05),
                                  dt=0.01)
    T = time_vector(1.0, 0.01)
    u = np.sin(3 * T) + 2.0
    resp = ct.input_output_response(net, T, u, 0)
    z = resp.outputs
    # z[k] = u[k - 5] once the first packet has arrived, 0 before.
    np.testing.assert_array_equal(z[5:], u[:-5])
    np.testing.assert_array_equal(z[:5], 0.0)


def test_block_zero_order_hold_between_packets():
    robot = nc.single_link_robot()
    net = create_network_iosystem(robot, h=0.05, delay=ConstantDelay(0.0),
                                  dt=0.01)
    T = time_vector(0.5, 0.01)
    u = T.copy()
    z = ct.input_output_response(net, T, u, 0).outputs
    k = np.arange(T.size)
    # Packet i (sent at step 5 i) applies from step 5 i + 1 and is held.
    expect = np.where(k >= 1, 0.05 * ((k - 1) // 5), 0.0)
    np.testing.assert_allclose(z, expect, rtol=0, atol=1e-12)


@pytest.mark.parametrize('protocol', ['newest', 'last'])
def test_block_output_is_value_of_scheduled_packet(protocol):
    robot = nc.single_link_robot()
    net = create_network_iosystem(robot, h=0.02, delay=Exponential(4.0),
                                  protocol=protocol, seed=1, run=3, dt=0.01)
    T = time_vector(3.0, 0.01)
    u = 1.0 + T ** 2
    z = ct.input_output_response(net, T, u, 0).outputs
    sched = net.channel.schedule(T.size)
    held = -1
    for k in range(T.size):
        if sched[k] >= 0:
            held = sched[k]
        want = 0.0 if held < 0 else u[held * 2]
        assert z[k] == want


def test_realisation_depends_on_seed_and_run_only():
    a = NetworkChannel(Exponential(1.0), 0.1, 'newest', 0.01, 0.01, 7, 3)
    b = NetworkChannel(Exponential(1.0), 0.1, 'newest', 0.01, 0.01, 7, 3)
    c = NetworkChannel(Exponential(1.0), 0.1, 'newest', 0.01, 0.01, 7, 4)
    np.testing.assert_array_equal(a.delays(10000)[:5000], b.delays(5000))
    np.testing.assert_array_equal(a.schedule(20000)[:3000], b.schedule(3000))
    assert not np.array_equal(a.delays(100), c.delays(100))


def test_newest_age_matches_overtaking_theory():
    # With h << 1/lam the applied age under 'newest' satisfies
    # P(age > a) ~ exp(-lam a^2 / (2 h)): mean sqrt(pi h / (2 lam)).
    h, lam = 0.01, 1.0
    ch = NetworkChannel(Exponential(lam), None, 'newest', h, h, 0, 0)
    age = ch.age(20001)[500:]
    theory = np.sqrt(np.pi * h / (2 * lam))
    assert abs(np.nanmean(age) - theory) / theory < 0.08


def test_last_age_is_about_the_delay():
    ch = NetworkChannel(Exponential(2.0), None, 'last', 0.01, 0.01, 0, 0)
    age = ch.age(40001)[1000:]
    assert abs(np.nanmean(age) - 0.5) < 0.05


@pytest.mark.parametrize('dist, ref_mean, ref_var', [
    (Exponential(2.0), 0.5, 0.25),
    (Erlang(3, rate=6.0), 0.5, 3 / 36),
    (Gamma(2.5, mean=1.0), 1.0, 2.5 / 2.5 ** 2),
    (Uniform(0.2, 1.0), 0.6, 0.8 ** 2 / 12),
    (ConstantDelay(0.3), 0.3, 0.0),
    (LogNormal(mean=1.0, cv=0.5), 1.0, 0.25),
])
def test_distribution_moments_and_samples(dist, ref_mean, ref_var):
    np.testing.assert_allclose(dist.mean, ref_mean, rtol=1e-12)
    np.testing.assert_allclose(dist.var, ref_var, rtol=1e-9, atol=1e-12)
    x = dist.sample(np.random.default_rng(0), 200000)
    assert x.shape == (200000,)
    assert abs(x.mean() - ref_mean) < 0.01 * max(ref_mean, 1e-3) + 4 * np.sqrt(ref_var / x.size)


@pytest.mark.parametrize('dist', [Exponential(2.0), Gamma(2.5, rate=3.0),
                                  Uniform(0.1, 0.9), ConstantDelay(0.4),
                                  LogNormal(mean=0.5, cv=0.8)])
def test_laplace_against_sample_average(dist):
    x = dist.sample(np.random.default_rng(1), 400000)
    for s in (0.5, 2.0 + 1.0j, 3.0j):
        mc = np.mean(np.exp(-s * x))
        assert abs(complex(dist.laplace(s)) - mc) < 5e-3


def test_empirical_distribution():
    samples = np.array([0.1, 0.2, 0.2, 0.5])
    d = Empirical(samples)
    np.testing.assert_allclose(d.mean, 0.25)
    x = d.sample(np.random.default_rng(0), 1000)
    assert set(np.unique(x)) <= set(samples)
    np.testing.assert_allclose(d.laplace(1.0), np.mean(np.exp(-samples)))


def test_loss_rates():
    bern = BernoulliLoss(0.25).lost(0, 0, 200000)
    assert abs(bern.mean() - 0.25) < 0.005
    ge = GilbertElliottLoss(0.05, 0.2, loss_good=0.0, loss_bad=1.0)
    lost = ge.lost(0, 0, 200000)
    assert abs(lost.mean() - ge.loss_rate) < 0.01
    # Bursty: consecutive losses far more likely than under independence.
    both = np.mean(lost[1:] & lost[:-1])
    assert both > 2 * lost.mean() ** 2
    np.testing.assert_array_equal(ge.lost(0, 0, 1000), lost[:1000])


def test_named_networks():
    assert isinstance(delay_distribution('exp', 0.5), Exponential)
    assert delay_distribution('erlang4', 2.0).shape == 4
    np.testing.assert_allclose(delay_distribution('lognormal', 0.3).mean, 0.3)
    np.testing.assert_allclose(delay_distribution('uniform', 0.3).mean, 0.3)
    spec = network_spec('exp', 0.2, protocol='last')
    assert isinstance(spec, NetworkSpec) and spec.protocol == 'last'
    assert network_spec('mean', 0.5).lam == 2.0


def test_bad_input_errors():
    robot = nc.single_link_robot()
    with pytest.raises(ValueError, match='samples must be non-negative'):
        Empirical([0.1, -0.2])
    with pytest.raises(ValueError, match='samples must be finite'):
        Empirical([0.1, np.nan])
    with pytest.raises(ValueError, match='value must be >= 0'):
        ConstantDelay(-1.0)
    with pytest.raises(ValueError, match='value must be finite'):
        ConstantDelay(np.inf)
    with pytest.raises(ValueError, match='high must be > low'):
        Uniform(1.0, 0.5)
    with pytest.raises(ValueError, match='rate must be > 0'):
        Exponential(-1.0)
    with pytest.raises(ValueError, match=r'p must be a probability in \[0, 1\]'):
        BernoulliLoss(1.5)
    with pytest.raises(ValueError, match=r'loss must be a probability'):
        create_network_iosystem(robot, loss=-0.1)
    with pytest.raises(ValueError, match=r'p_gb must be a probability'):
        GilbertElliottLoss(2.0, 0.5)
    with pytest.raises(ValueError, match='p_bg must be > 0'):
        GilbertElliottLoss(0.1, 0.0)
    with pytest.raises(ValueError, match='h must be a positive integer multiple of dt'):
        create_network_iosystem(robot, h=0.015, dt=0.01)
    with pytest.raises(ValueError, match='protocol must be one of'):
        create_network_iosystem(robot, protocol='fifo')
    with pytest.raises(TypeError, match='delay must be a DelayDistribution'):
        create_network_iosystem(robot, delay=1.0)
    with pytest.raises(TypeError, match='model must be an NCSModel'):
        create_network_iosystem('robot')
    with pytest.raises(TypeError, match='unrecognized keywords: foo'):
        create_network_iosystem(robot, foo=1)
    with pytest.raises(ValueError, match='network must be one of'):
        network_spec('wifi')
    with pytest.raises(ValueError, match='mean_delay must be > 0'):
        network_spec('exp', -1.0)
