import control as ct
import numpy as np
import pytest
from scipy import integrate, stats

import ncsftc_control as nc
from ncsftc_control.network import (
    ConstantDelay,
    Empirical,
    Erlang,
    Exponential,
    Gamma,
    LogNormal,
    NetworkChannel,
    NetworkSpec,
    Uniform,
)
from ncsftc_control.network.delaymodels import (
    augmented_matrices,
    create_delay_model_iosystem,
    effective_delay_samples,
    fit_delay,
    fit_effective_delay,
    rational_approximation,
)

W = np.array([0.0, 0.2, 0.5, 1.0, 2.0])


def laplace_quad(pdf, s, upper):
    re = integrate.quad(lambda t: pdf(t) * np.exp(-s.real * t) * np.cos(s.imag * t),
                        0, upper, limit=400)[0]
    im = integrate.quad(lambda t: -pdf(t) * np.exp(-s.real * t) * np.sin(s.imag * t),
                        0, upper, limit=400)[0]
    return re + 1j * im


@pytest.mark.parametrize('k, beta', [(1, 1.0), (2, 4.0), (4, 8.0)])
def test_erlang_is_exact(k, beta):
    F = rational_approximation(Erlang(k, rate=beta))
    for w in W:
        np.testing.assert_allclose(complex(F(1j * w)), (beta / (1j * w + beta)) ** k,
                                   rtol=1e-12)
    from math import comb
    np.testing.assert_allclose(F.den[0][0], [comb(k, j) * beta ** j
                                             for j in range(k + 1)], rtol=1e-12)


def test_integer_gamma_is_exact_and_exponential_is_paper_filter():
    F = rational_approximation(Gamma(3.0, rate=2.0))
    np.testing.assert_allclose(complex(F(0.7j)), (2 / (0.7j + 2)) ** 3, rtol=1e-12)
    F1 = rational_approximation(Exponential(1.0))
    np.testing.assert_allclose(complex(F1(2j)), 1 / (2j + 1), rtol=1e-12)


def test_constant_delay_pade_matches_exponential_at_low_frequency():
    F = rational_approximation(ConstantDelay(0.5), order=4)
    for w in (0.1, 0.5, 1.0, 2.0):
        assert abs(complex(F(1j * w)) - np.exp(-0.5j * w)) < 1e-4
    np.testing.assert_allclose(abs(complex(F(3j))), 1.0, rtol=1e-9)


@pytest.mark.parametrize('dist, pdf, upper, tol', [
    (Gamma(2.5, rate=2.5), lambda t: stats.gamma.pdf(t, 2.5, scale=0.4), 40, 2e-3),
    (Uniform(0.0, 1.0), lambda t: stats.uniform.pdf(t, 0, 1.0), 1.0, 2e-2),
    (LogNormal(mean=0.3, cv=0.3),
     lambda t: stats.lognorm.pdf(t, np.sqrt(np.log(1.09)),
                                 scale=0.3 / np.sqrt(1.09)), 5, 2e-2),
])
def test_moment_matching_against_quadrature(dist, pdf, upper, tol):
    F = rational_approximation(dist, order=3)
    assert np.all(F.poles().real < 0)
    np.testing.assert_allclose(complex(F(0)), 1.0, rtol=1e-9)
    for w in (0.2, 0.5, 1.0):
        assert abs(complex(F(1j * w)) - laplace_quad(pdf, 1j * w, upper)) < tol


def test_moment_matching_matches_moments():
    dist = Gamma(1.7, rate=1.3)
    F = rational_approximation(dist, order=2)
    # -F'(0) = E[T] and F''(0) = E[T^2], by finite differences.
    eps = 1e-3
    f = lambda s: complex(F(s)).real  # noqa: E731
    d1 = (f(eps) - f(-eps)) / (2 * eps)
    d2 = (f(eps) - 2 * f(0) + f(-eps)) / eps ** 2
    np.testing.assert_allclose(-d1, 1.7 / 1.3, rtol=1e-5)
    np.testing.assert_allclose(d2, 1.7 * 2.7 / 1.3 ** 2, rtol=1e-4)


def test_filter_block_exponential_matches_delay_block():
    robot = nc.single_link_robot(lam=2.0)
    T = np.arange(0, 3.0 + 1e-9, 0.01)
    u = np.sin(2 * T) + 1
    blk = create_delay_model_iosystem(robot, dt=0.01)
    ref = nc.create_delay_iosystem(robot, dt=0.01)
    z1 = ct.input_output_response(blk, T, u).outputs
    z2 = ct.input_output_response(ref, T, u).outputs
    np.testing.assert_allclose(z1, z2, rtol=1e-10, atol=1e-12)
    assert blk.input_labels == ['u[0]'] and blk.output_labels == ['z[0]']


def test_filter_block_plugs_into_the_loop():
    robot = nc.single_link_robot()
    gains = nc.default_gains(robot)
    blk = create_delay_model_iosystem(robot, Erlang(2, mean=1.0), dt=0.01)
    clsys = nc.create_ncs_iosystem(robot, gains=gains, delay=blk, dt=0.01,
                                   scenario='nofault')
    resp = ct.input_output_response(clsys, np.arange(0, 0.5 + 1e-9, 0.01))
    assert np.all(np.isfinite(resp.outputs))


def test_augmented_matrices_exponential_match_paper_augmented_model():
    robot = nc.single_link_robot()
    aug = augmented_matrices(robot)
    ref = robot.augmented()
    for s in (0.3j, 1.0 + 2j, 5j):
        G1 = aug['C'] @ np.linalg.solve(s * np.eye(5) - aug['A'], aug['B'])
        G2 = ref.C @ np.linalg.solve(s * np.eye(5) - ref.A, ref.B)
        np.testing.assert_allclose(G1, G2, rtol=1e-10)
    np.testing.assert_allclose(np.sort_complex(np.linalg.eigvals(aug['A'])),
                               np.sort_complex(np.linalg.eigvals(ref.A)),
                               rtol=1e-9, atol=1e-9)


@pytest.mark.parametrize('family, dist, check', [
    ('exponential', Exponential(2.0), lambda d: abs(d.rate - 2.0) < 0.05),
    ('gamma', Gamma(3.0, rate=2.0), lambda d: abs(d.shape - 3.0) < 0.1),
    ('erlang', Erlang(4, rate=8.0), lambda d: d.shape == 4),
    ('lognormal', LogNormal(-1.0, 0.5),
     lambda d: abs(d.mu + 1.0) < 0.02 and abs(d.sigma - 0.5) < 0.02),
    ('uniform', Uniform(0.1, 0.6), lambda d: abs(d.low - 0.1) < 0.01),
    ('constant', ConstantDelay(0.2), lambda d: abs(d.value - 0.2) < 1e-12),
])
def test_fit_delay_recovers_parameters(family, dist, check):
    x = dist.sample(np.random.default_rng(3), 20000)
    assert check(fit_delay(x, family))


def test_fit_empirical_keeps_samples():
    d = fit_delay([0.1, 0.3], 'empirical')
    assert isinstance(d, Empirical)


def test_effective_delay_newest_differs_from_packet_delay():
    spec = NetworkSpec(Exponential(1.0), protocol='newest', h=0.01)
    ages = effective_delay_samples(spec, duration=50.0, runs=2)
    assert np.all(ages >= 0)
    theory = np.sqrt(np.pi * 0.01 / 2)  # overtaking: much less than 1 s
    fit = fit_effective_delay(spec, duration=50.0, runs=2)
    assert abs(fit.mean - theory) / theory < 0.1
    last = fit_effective_delay(NetworkSpec(Exponential(1.0), protocol='last'),
                               duration=100.0, runs=2)
    assert abs(last.mean - 1.0) < 0.15
    ch = NetworkChannel(Exponential(1.0), None, 'newest', 0.01, 0.01, 0, 0)
    assert effective_delay_samples(ch, duration=10.0).size > 900


def test_bad_input_errors():
    robot = nc.single_link_robot()
    with pytest.raises(ValueError, match='samples must be non-negative'):
        fit_delay([0.1, -1.0])
    with pytest.raises(ValueError, match='samples must be finite'):
        fit_delay([0.1, np.inf])
    with pytest.raises(ValueError, match='family must be one of'):
        fit_delay([0.1], 'weibull')
    with pytest.raises(ValueError, match='samples must be > 0 to fit a gamma'):
        fit_delay([0.0, 0.2], 'gamma')
    with pytest.raises(ValueError, match="method='exact' needs"):
        rational_approximation(Uniform(0, 1), method='exact')
    with pytest.raises(ValueError, match="method='pade' needs"):
        rational_approximation(Uniform(0, 1), method='pade')
    with pytest.raises(ValueError, match='method must be'):
        rational_approximation(Uniform(0, 1), method='taylor')
    with pytest.raises(TypeError, match='dist must be a DelayDistribution'):
        rational_approximation(0.5)
    with pytest.raises(ValueError, match='order must be > 0'):
        rational_approximation(Uniform(0, 1), order=0)
    with pytest.raises(ValueError, match='model must be given'):
        effective_delay_samples(NetworkSpec())
    with pytest.raises(TypeError, match='unrecognized keywords: bogus'):
        create_delay_model_iosystem(robot, bogus=1)
