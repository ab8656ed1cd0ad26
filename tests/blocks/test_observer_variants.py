"""The learning observer (10), continuous and sampled, with and without the applied input.

References, written here from the equations (docstring of
:func:`create_learning_observer_iosystem`), on the augmented model
:math:`(\\bar A, \\bar B, \\bar E, \\bar C, \\bar g)` of random plants of
several sizes with several outputs and faults:

* continuous time: :math:`\\dot{\\hat x} = \\bar A \\hat x + \\bar g(\\hat x) +
  \\bar B u + \\bar E Z + \\bar L (y_m - \\bar C \\hat x)`,
  :math:`\\dot Z = (K_2/\\tau_1)(y_m - \\bar C \\hat x)`; with the applied
  input the plant rows use :math:`B u_a` in place of :math:`B \\hat z`
  (the block :math:`\\bar A_{[:n, n:]}` of :math:`\\bar A`), once;
* sampled time, the learning law :math:`Z_{j+1} = K_1 Z_j + K_2
  \\varepsilon(t_j)` at the learning instants :math:`t_j = j\\tau_1`
  (checked on the block's own outputs, with :math:`K_1` of size >= 2 and
  not symmetric), and one RK4 step of the observer with the residual,
  :math:`\\hat z` (or :math:`u_a`) and :math:`Z` held over the step.
"""

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc

SIZES = [(2, 1, 2, 1), (3, 2, 3, 2), (4, 2, 3, 3)]


def model_of(n, m, p, l, seed, nonlinear=True):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - np.eye(n)
    B, C, E = (rng.standard_normal((n, m)), rng.standard_normal((p, n)),
               rng.standard_normal((n, l)))
    G = rng.standard_normal((n, n)) / n
    if not nonlinear:
        return nc.NCSModel(A, B, C, E, lam=3.0, name=f'lin{n}{m}{p}{l}')

    def g(t, x):
        return 0.2 * G @ np.sin(x)
    return nc.NCSModel(A, B, C, E, g=g, gamma=0.2 * np.linalg.norm(G, 2), lam=3.0,
                       name=f'nl{n}{m}{p}{l}')


def gains_of(model, seed):
    rng = np.random.default_rng(seed)
    nb, p, l = model.n + model.m, model.p, model.l
    K1 = np.eye(l) + 0.3 * rng.standard_normal((l, l))
    return 0.5 * rng.standard_normal((nb, p)), K1, 0.5 * rng.standard_normal((l, p))


def coupling(model, Ab):
    """The plant rows' B z block of Abar, alone (A_z) and the rest (A_0)."""
    n = model.n
    A_z = np.zeros_like(Ab)
    A_z[:n, n:] = Ab[:n, n:]
    return A_z, Ab - A_z


@pytest.mark.parametrize('applied', [False, True])
@pytest.mark.parametrize('size', SIZES)
def test_continuous_observer_matches_its_equation(size, applied):
    model = model_of(*size, seed=sum(size))
    n, m, p, l = size
    L, _, K2 = gains_of(model, 1)
    tau1 = 0.05
    obs = nc.create_learning_observer_iosystem(model, L, np.eye(l), K2, tau1, dt=0,
                                               applied_input=applied)
    aug = model.augmented()
    Ab, Bb, Eb, Cb = (np.asarray(aug.A), np.asarray(aug.B), np.asarray(aug.E),
                      np.asarray(aug.C))
    A_z, A_0 = coupling(model, Ab)
    rng = np.random.default_rng(5)
    nb = n + m
    for _ in range(3):
        x = rng.standard_normal(nb + l)
        u = rng.standard_normal(obs.ninputs)
        xh, Z = x[:nb], x[nb:]
        ym, uu = u[:p], u[p:p + m]
        eps = ym - Cb @ xh
        gb = np.concatenate([model.g(0.3, xh[:n]), np.zeros(m)])
        plant_rows = A_0 @ xh + (A_z[:, n:] @ u[p + m:] if applied else A_z @ xh)
        ref = np.concatenate([plant_rows + gb + Bb @ uu + Eb @ Z + L @ eps,
                              (K2 / tau1) @ eps])
        np.testing.assert_allclose(obs.dynamics(0.3, x, u), ref, rtol=1e-12,
                                   atol=1e-12)


def rk4(f, t, x, h):
    k1 = f(t, x)
    k2 = f(t + h / 2, x + h / 2 * k1)
    k3 = f(t + h / 2, x + h / 2 * k2)
    k4 = f(t + h, x + h * k3)
    return x + h / 6 * (k1 + 2 * k2 + 2 * k3 + k4)


@pytest.mark.parametrize('applied', [False, True])
@pytest.mark.parametrize('innovation', ['held', 'continuous'])
@pytest.mark.parametrize('size', SIZES)
def test_sampled_observer_learning_law_and_step(size, innovation, applied):
    model = model_of(*size, seed=sum(size) + 1)
    n, m, p, l = size
    L, K1, K2 = gains_of(model, 2)
    assert l < 2 or not np.allclose(K1, K1.T)      # K1 not symmetric when l >= 2
    dt, N = 0.02, 3
    obs = nc.create_learning_observer_iosystem(model, L, K1, K2, N * dt, dt=dt,
                                               innovation=innovation,
                                               applied_input=applied)
    aug = model.augmented()
    Ab, Bb, Eb, Cb = (np.asarray(aug.A), np.asarray(aug.B), np.asarray(aug.E),
                      np.asarray(aug.C))
    A_z, A_0 = coupling(model, Ab)
    nb = n + m
    rng = np.random.default_rng(6)
    T = np.arange(16) * dt
    U = 0.5 * rng.standard_normal((obs.ninputs, T.size))
    X0 = np.concatenate([0.1 * rng.standard_normal(nb), rng.standard_normal(l),
                         rng.standard_normal(l)])
    resp = ct.input_output_response(obs, T, U, X0=X0)
    X = np.asarray(resp.states)
    xh, Z = X[:nb], X[nb:nb + l]
    # learning law on the block's own trajectory: Z constant on [t_j, t_j+1),
    # Z(t_{j+1}) = K1 Z(t_j) + K2 (ym(t_j) - Cbar xhat(t_j))
    for j in range(1, T.size // N):
        k = j * N
        np.testing.assert_allclose(Z[:, k - N:k], np.repeat(Z[:, [k - N]], N, axis=1),
                                   rtol=0, atol=0)
        if j >= 2:
            eps = U[:p, k - N] - Cb @ xh[:, k - N]
            np.testing.assert_allclose(Z[:, k], K1 @ Z[:, k - N] + K2 @ eps, rtol=1e-12,
                                       atol=1e-12)
    # the RK4 step of the observer from each sample, inputs held
    for k in range(T.size - 1):
        ym, uu, ua = U[:p, k], U[p:p + m, k], U[p + m:, k]
        x = xh[:, k]
        Bz = A_z[:, n:] @ ua if applied else A_z @ x

        def gb(s, xs):
            return np.concatenate([model.g(s, xs[:n]), np.zeros(m)])
        if innovation == 'held':
            held = Bz + Bb @ uu + Eb @ Z[:, k] + L @ (ym - Cb @ x)

            def f(s, xs, held=held):
                return A_0 @ xs + gb(s, xs) + held
        elif applied:
            def f(s, xs, ym=ym, uu=uu, k=k, Bz=Bz):
                return (A_0 @ xs + Bz + gb(s, xs) + Bb @ uu + Eb @ Z[:, k]
                        + L @ (ym - Cb @ xs))
        else:
            def f(s, xs, ym=ym, uu=uu, k=k):
                return Ab @ xs + gb(s, xs) + Bb @ uu + Eb @ Z[:, k] + L @ (ym - Cb @ xs)
        np.testing.assert_allclose(xh[:, k + 1], rk4(f, T[k], x, dt), rtol=1e-11,
                                   atol=1e-12)
