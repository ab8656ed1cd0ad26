"""The sampled peak-to-peak gain sums the absolute impulse response.

:math:`\\|h_{ik}\\|_1 = \\sum_k |h_{ik}(k)|` with :math:`h(0) = D`,
:math:`h(k) = C A^{k-1} B`.  References: python-control's
``impulse_response`` of the system (summed with numpy over a horizon long
enough for the tail to be below 1e-13 relative), and the analytic value
:math:`|d| + |c b| / (1 - |a|)` of a first-order system with a negative pole
(an impulse response that alternates in sign, so that a sum without the
absolute value is visibly smaller).  Systems: seeded random stable ``drss``
of several sizes, several inputs and outputs.
"""

import control as ct
import numpy as np
import pytest

from ncsftc_control.diagnosis.thresholds import peak_to_peak_gain


@pytest.mark.parametrize('a', [-0.5, -0.9, 0.7])
def test_first_order_analytic(a):
    b, c, d = 2.0, -1.5, 0.25
    sys = ct.ss([[a]], [[b]], [[c]], [[d]], 1.0)
    np.testing.assert_allclose(peak_to_peak_gain(sys), [[abs(d) + abs(c * b) / (1 - abs(a))]],
                               rtol=1e-9)


@pytest.mark.parametrize('n,p,m,seed', [(2, 1, 1, 0), (4, 2, 3, 1), (6, 3, 2, 2)])
def test_random_sampled_systems_against_impulse_response(n, p, m, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n))
    A *= 0.8 / max(abs(np.linalg.eigvals(A)))           # spectral radius 0.8
    B, C, D = rng.standard_normal((n, m)), rng.standard_normal((p, n)), rng.standard_normal((p, m))
    sys = ct.ss(A, B, C, D, 0.1)
    N = 400                                            # 0.8**400 ~ 1e-39
    T = np.arange(N) * 0.1
    ref = np.zeros((p, m))
    for k in range(m):
        y = np.asarray(ct.impulse_response(sys, T, input=k).outputs).reshape(p, N)
        # python-control scales a discrete impulse by 1/dt (an impulse of unit area)
        ref[:, k] = np.abs(y * 0.1).sum(axis=1)
    np.testing.assert_allclose(peak_to_peak_gain(sys), ref, rtol=1e-9)
