"""Every allocated input lies within the actuator bounds, whichever path computes it.

Paths: the QP (OSQP), its fallback when OSQP stops before its tolerance
(``max_iter=1``), the ``'pinv'`` method, and :func:`pinv_allocation` on one
sample and on many runs at once.  Reference: numpy's ``pinv`` of
:math:`B\\,\\mathrm{diag}(1 - \\hat k)` applied to the virtual control and
clipped to ``[lo, hi]`` with ``np.clip`` (the saturated pseudo-inverse, from
its definition), with magnitude bounds that are asymmetric and different per
actuator, and (sampled, with a rate limit) ``lo = max(umin, uprev - rate dt)``,
``hi = min(umax, uprev + rate dt)``.  Effectiveness matrices: seeded random
of several sizes (nv < m, over-actuated), demands large enough to saturate.
"""

import warnings

import numpy as np
import pytest

from ncsftc_control.actuators import ActuatorLimits
from ncsftc_control.actuators.allocation import create_allocation_iosystem, pinv_allocation

SIZES = [(2, 3), (3, 4), (3, 6)]


def problem(nv, m, seed):
    rng = np.random.default_rng(seed)
    B = rng.standard_normal((nv, m))
    umin = -rng.uniform(0.2, 0.6, m)
    umax = rng.uniform(0.3, 0.9, m)
    khat = rng.uniform(0.0, 0.5, m)
    unom = 3.0 * rng.standard_normal(m)
    return rng, B, umin, umax, khat, unom


def saturated_pinv(B, v, khat, lo, hi):
    return np.clip(np.linalg.pinv(B @ np.diag(1.0 - khat)) @ v, lo, hi)


@pytest.mark.parametrize('nv,m', SIZES)
def test_pinv_allocation_is_clipped(nv, m):
    rng, B, umin, umax, khat, unom = problem(nv, m, nv * 10 + m)
    v = B @ unom
    u = pinv_allocation(B, v, khat, umin, umax)
    np.testing.assert_allclose(u, saturated_pinv(B, v, khat, umin, umax), atol=1e-12)
    assert np.all(u >= umin) and np.all(u <= umax)
    assert np.any(u == umin) or np.any(u == umax)          # the demand saturates
    # many runs at once: column r is run r
    R = 5
    V = B @ (3.0 * rng.standard_normal((m, R)))
    K = rng.uniform(0, 0.5, (m, R))
    lo, hi = np.repeat(umin[:, None], R, 1), np.repeat(umax[:, None], R, 1)
    U = pinv_allocation(B, V, K, lo, hi)
    for r in range(R):
        np.testing.assert_allclose(U[:, r], saturated_pinv(B, V[:, r], K[:, r], umin, umax),
                                   atol=1e-12)


@pytest.mark.parametrize('nv,m', SIZES)
@pytest.mark.parametrize('dt', [None, 0.01])
def test_osqp_fallback_is_clipped(nv, m, dt):
    _, B, umin, umax, khat, unom = problem(nv, m, nv * 10 + m + 1)
    rate = 20.0
    lim = ActuatorLimits(m, umin=umin, umax=umax, rate=rate if dt else None)
    alloc = create_allocation_iosystem(
        B, limits=lim, eps=1e-2, dt=dt, params={'alloc_khat': khat},
        solver_options={'max_iter': 1, 'polish': False, 'eps_abs': 1e-12,
                        'eps_rel': 1e-12})
    uprev = np.clip(0.1 * unom, umin, umax) if dt else np.zeros(0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', RuntimeWarning)
        u = alloc.outfcn(0.0, uprev, unom, alloc.params)
    assert alloc.allocation_stats.fallbacks == 1
    lo, hi = (np.maximum(umin, uprev - rate * dt), np.minimum(umax, uprev + rate * dt)) \
        if dt else (umin, umax)
    np.testing.assert_allclose(u, saturated_pinv(B, B @ unom, khat, lo, hi), atol=1e-12)
    assert np.all(u >= lo) and np.all(u <= hi)


@pytest.mark.parametrize('nv,m', SIZES)
@pytest.mark.parametrize('method', ['qp', 'pinv'])
def test_allocated_input_within_bounds(nv, m, method):
    rng, B, umin, umax, khat, _ = problem(nv, m, nv * 10 + m + 2)
    lim = ActuatorLimits(m, umin=umin, umax=umax)
    alloc = create_allocation_iosystem(B, limits=lim, eps=1e-3, method=method,
                                       params={'alloc_khat': khat})
    for _ in range(5):
        unom = 3.0 * rng.standard_normal(m)
        u = alloc.outfcn(0.0, np.zeros(0), unom, alloc.params)
        assert np.all(u >= umin) and np.all(u <= umax)
        if method == 'pinv':
            np.testing.assert_allclose(u, saturated_pinv(B, B @ unom, khat, umin, umax),
                                       atol=1e-12)
