"""The fault-matching gain L3 and the eigenvalue checks use the linearised plant.

Reference: python-control's ``dcgain`` of the linearised closed loop
:math:`(\\bar A_{lin} - \\bar B L_2, [\\bar B, \\bar E], \\bar C, 0)`, where
:math:`\\bar A_{lin} = \\bar A + \\partial \\bar g/\\partial \\bar x(0)` is built
here with a central finite-difference Jacobian of the model's ``g`` (step
1e-6, error O(1e-12)), independent of the model's own Jacobian.  The
least-squares solution of :math:`G_u L_3 = G_f` (:math:`G = -\\mathrm{dcgain}`,
same sign on both sides) satisfies the normal equations
:math:`G_u^T (G_u L_3 - G_f) = 0`; when the fault is DC-matchable the DC
offset :math:`G_u L_3 - G_f` is zero.  The eigenvalue checks with
``linearized=True`` (False) are numpy's eigenvalues of the matrices built
here on :math:`\\bar A_{lin}` (:math:`\\bar A`).  Plants: seeded random
plants of several sizes whose nonlinearity has a large Jacobian at the origin, so that
:math:`\\bar A` and :math:`\\bar A_{lin}` give different gains.
"""

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.design import fault_matching_gain
from ncsftc_control.design.checks import controller_eigenvalues, observer_error_eigenvalues

SIZES = [(2, 1, 1, 1), (3, 2, 2, 1), (4, 2, 2, 2), (5, 3, 3, 2)]


def model_of(n, m, p, l, seed):
    rng = np.random.default_rng(seed)
    A = rng.standard_normal((n, n)) - np.eye(n)
    B, C, E = (rng.standard_normal((n, m)), rng.standard_normal((p, n)),
               rng.standard_normal((n, l)))
    G, H = rng.standard_normal((n, n)), rng.standard_normal((n, n))
    G, H = G / np.linalg.norm(G, 2), H / np.linalg.norm(H, 2)
    gamma = 1.5

    def g(t, x):
        return gamma * G @ np.sin(H @ x)
    return nc.NCSModel(A, B, C, E, g=g, gamma=gamma, lam=4.0, name=f'r{n}{m}{p}{l}')


def fd_jacobian(model, h=1e-6):
    n = model.n
    J = np.empty((n, n))
    for i in range(n):
        e = np.zeros(n)
        e[i] = h
        J[:, i] = (model.g(0.0, e) - model.g(0.0, -e)) / (2 * h)
    return J


@pytest.mark.parametrize('size', SIZES)
def test_matching_gain_on_the_linearised_loop(size):
    n, m, p, l = size
    model = model_of(*size, seed=sum(size) + 40)
    aug = model.augmented()
    Abar, Bbar, Cbar, Ebar = (np.asarray(aug.A), np.asarray(aug.B), np.asarray(aug.C),
                              np.asarray(aug.E))
    A_lin = Abar.copy()
    A_lin[:n, :n] += fd_jacobian(model)
    assert np.linalg.norm(A_lin - Abar) > 0.5          # the two really differ
    poles = -1.0 - np.arange(n + m) * 0.7
    L2 = ct.place(A_lin, Bbar, poles)
    L3 = fault_matching_gain(model, L2)
    dc = ct.dcgain(ct.ss(A_lin - Bbar @ L2, np.hstack([Bbar, Ebar]), Cbar, 0))
    dc = np.asarray(dc).reshape(p, m + l)
    Gu, Gf = -dc[:, :m], -dc[:, m:]
    np.testing.assert_allclose(Gu.T @ (Gu @ L3 - Gf), 0, atol=1e-6 * np.abs(Gu.T @ Gf).max())
    if np.linalg.matrix_rank(Gu) == p:                   # matchable: no DC offset at all
        np.testing.assert_allclose(Gu @ L3, Gf, atol=1e-6 * np.abs(Gf).max())
    # and the plain-matrix gain is a different one (so the test can tell them apart)
    A_plain = Abar - Bbar @ L2
    if np.all(np.linalg.eigvals(A_plain).real < 0):
        dcp = np.asarray(ct.dcgain(ct.ss(A_plain, np.hstack([Bbar, Ebar]), Cbar, 0)))
        dcp = dcp.reshape(p, m + l)
        L3p = np.linalg.lstsq(dcp[:, :m], dcp[:, m:], rcond=None)[0]
        assert not np.allclose(L3p, L3, rtol=1e-3, atol=1e-6)


def sorted_eigs(M):
    """Eigenvalues of a matrix (or an array of eigenvalues), by real then imaginary part."""
    ev = np.linalg.eigvals(M) if np.ndim(M) == 2 else np.asarray(M)
    return ev[np.lexsort((np.round(ev.imag, 9), np.round(ev.real, 9)))]


@pytest.mark.parametrize('size', SIZES)
def test_linearised_eigenvalue_checks(size):
    # controller_eigenvalues / observer_error_eigenvalues with linearized=True
    # against numpy's eigenvalues of the matrices built here on A_lin (finite
    # differences) and, with linearized=False, on the plain Abar
    n, m, p, l = size
    model = model_of(*size, seed=sum(size) + 50)
    aug = model.augmented()
    Abar, Bbar, Cbar, Ebar = (np.asarray(aug.A), np.asarray(aug.B), np.asarray(aug.C),
                              np.asarray(aug.E))
    A_lin = Abar.copy()
    A_lin[:n, :n] += fd_jacobian(model)
    rng = np.random.default_rng(sum(size))
    L2 = rng.standard_normal((m, n + m))
    L = rng.standard_normal((n + m, p))
    Gam = rng.standard_normal((l, p))
    for lin, A in ((True, A_lin), (False, Abar)):
        np.testing.assert_allclose(sorted_eigs(controller_eigenvalues(model, L2, linearized=lin)),
                                   sorted_eigs(A - Bbar @ L2), rtol=1e-6, atol=1e-6)
        np.testing.assert_allclose(
            sorted_eigs(observer_error_eigenvalues(model, L, linearized=lin)),
            sorted_eigs(A - L @ Cbar), rtol=1e-6, atol=1e-6)
        Aa = np.block([[A - L @ Cbar, Ebar], [-Gam @ Cbar, np.zeros((l, l))]])
        np.testing.assert_allclose(
            sorted_eigs(observer_error_eigenvalues(model, L, Gam, linearized=lin)),
            sorted_eigs(Aa), rtol=1e-6, atol=1e-6)
