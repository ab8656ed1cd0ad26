"""The FTC and PI laws, sampled and continuous, on random plants of several sizes.

Reference: the laws written out here with numpy from their equations,

* FTC law (28): :math:`u = -L_2 \\hat x - L_3 \\hat f + D y_m - D y_d + N w`;
* PI law, sampled: :math:`q_{k+1} = q_k + dt\\,(y_{m,r} - y_{d,r})`,
  continuous: :math:`\\dot q = y_{m,r} - y_{d,r}` (with constant inputs
  :math:`q(t) = t\\,(y_{m,r} - y_{d,r})`), and
  :math:`u = -K_p \\hat x - K_i q - L_3 \\hat f + N w`,

driven through python-control's ``input_output_response`` with random
inputs; the tracked outputs are several and out of order, the gains are
random and not symmetric.
"""

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.blocks.controllers import create_ftc_iosystem, create_pi_ftc_iosystem

SIZES = [(2, 1, 2, 1), (4, 2, 3, 2), (5, 3, 3, 2)]


def model_of(n, m, p, l, seed):
    rng = np.random.default_rng(seed)
    return nc.NCSModel(rng.standard_normal((n, n)), rng.standard_normal((n, m)),
                       rng.standard_normal((p, n)), rng.standard_normal((n, l)),
                       name=f'm{n}{m}{p}{l}')


def split(U, nb, l, p):
    """Rows of the block's input: xhat, fhat, ym, yd, w."""
    return (U[:nb], U[nb:nb + l], U[nb + l:nb + l + p], U[nb + l + p:nb + l + 2 * p],
            U[nb + l + 2 * p:])


@pytest.mark.parametrize('size', SIZES)
def test_ftc_law_matches_its_equation(size):
    n, m, p, l = size
    model = model_of(*size, seed=sum(size))
    rng = np.random.default_rng(1)
    nb, q = n + m, 2
    L2, L3 = rng.standard_normal((m, nb)), rng.standard_normal((m, l))
    D, N = rng.standard_normal((m, p)), rng.standard_normal((m, q))
    blk = create_ftc_iosystem(model, L2, L3, D=D, feedforward=N, dt=0.1)
    T = np.arange(6) * 0.1
    U = rng.standard_normal((blk.ninputs, T.size))
    xh, fh, ym, yd, w = split(U, nb, l, p)
    ref = -L2 @ xh - L3 @ fh + D @ ym - D @ yd + N @ w
    out = ct.input_output_response(blk, T, U).outputs.reshape(m, -1)
    np.testing.assert_allclose(out, ref, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('dt', [0.05, 0.2])
@pytest.mark.parametrize('size', SIZES)
def test_sampled_pi_law_integrates_with_dt(size, dt):
    n, m, p, l = size
    model = model_of(*size, seed=sum(size))
    rng = np.random.default_rng(2)
    nb, q = n + m, 2
    tracked = tuple(range(p))[::-1][:max(1, p - 1)]       # several, out of order
    r = len(tracked)
    Kp, Ki = rng.standard_normal((m, nb)), rng.standard_normal((m, r))
    L3, N = rng.standard_normal((m, l)), rng.standard_normal((m, q))
    blk = create_pi_ftc_iosystem(model, Kp, Ki, L3, feedforward=N, tracked=tracked,
                                 dt=dt)
    T = np.arange(12) * dt
    U = rng.standard_normal((blk.ninputs, T.size))
    q0 = rng.standard_normal(r)
    resp = ct.input_output_response(blk, T, U, X0=q0)
    xh, fh, ym, yd, w = split(U, nb, l, p)
    rows = list(tracked)
    Q = np.empty((r, T.size))
    Q[:, 0] = q0
    for k in range(T.size - 1):
        Q[:, k + 1] = Q[:, k] + dt * (ym[rows, k] - yd[rows, k])
    np.testing.assert_allclose(np.asarray(resp.states).reshape(r, -1), Q, rtol=1e-12,
                               atol=1e-12)
    ref = -Kp @ xh - Ki @ Q - L3 @ fh + N @ w
    np.testing.assert_allclose(np.asarray(resp.outputs).reshape(m, -1), ref,
                               rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize('size', SIZES)
def test_continuous_pi_law_integrates_the_error(size):
    n, m, p, l = size
    model = model_of(*size, seed=sum(size))
    rng = np.random.default_rng(3)
    nb = n + m
    tracked = tuple(range(p))[::-1]
    r = len(tracked)
    Kp, Ki, L3 = (rng.standard_normal((m, nb)), rng.standard_normal((m, r)),
                  rng.standard_normal((m, l)))
    blk = create_pi_ftc_iosystem(model, Kp, Ki, L3, tracked=tracked, dt=0)
    T = np.linspace(0, 2.0, 21)
    u0 = rng.standard_normal(blk.ninputs)
    U = np.repeat(u0[:, None], T.size, axis=1)
    resp = ct.input_output_response(blk, T, U, solve_ivp_kwargs={'rtol': 1e-10, 'atol': 1e-12})
    xh, fh, ym, yd, _ = split(u0, nb, l, p)
    # constant inputs: q(t) = t (ym_r - yd_r) exactly
    Q = np.outer(ym[list(tracked)] - yd[list(tracked)], T)
    np.testing.assert_allclose(np.asarray(resp.states).reshape(r, -1), Q, rtol=1e-8,
                               atol=1e-10)
    ref = (-Kp @ xh - L3 @ fh)[:, None] - Ki @ Q
    np.testing.assert_allclose(np.asarray(resp.outputs).reshape(m, -1), ref,
                               rtol=1e-8, atol=1e-10)
