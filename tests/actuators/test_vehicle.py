import numpy as np

from ncsftc_control.actuators.vehicle import (
    HOVERCRAFT,
    hovercraft,
    hovercraft_limits,
    hovercraft_virtual,
    thruster_matrix,
)


def test_thruster_geometry_by_hand():
    # thruster 0 pushes +x at y = +d: moment -d; thruster 2 pushes +y at x = +a: +a
    T = thruster_matrix(d=0.1, a=0.2)
    np.testing.assert_array_equal(T[:, 0], [1, 0, -0.1])
    np.testing.assert_array_equal(T[:, 2], [0, 1, 0.2])
    assert np.linalg.matrix_rank(T) == 3          # one redundant thruster
    null = np.linalg.svd(T)[2][-1]
    np.testing.assert_allclose(T @ null, 0, atol=1e-12)


def test_model_structure_and_lipschitz():
    model = hovercraft()
    h = HOVERCRAFT
    assert (model.n, model.m, model.p, model.l) == (6, 4, 3, 3)
    # B = E T, E = [0; M^-1]
    np.testing.assert_allclose(model.B, model.E @ model.thrusters)
    np.testing.assert_allclose(model.E[3:], np.diag([1 / h['mass'], 1 / h['mass'],
                                                     1 / h['inertia']]))
    # drag: vdot = -c/M v
    np.testing.assert_allclose(model.A[3, 3], -h['drag'] / h['mass'])
    # gamma = mu g / v0 bounds |g(x1) - g(x2)| / |x1 - x2| on random pairs
    rng = np.random.default_rng(0)
    X1, X2 = rng.normal(0, 0.5, (2, 200, 6))
    ratios = [np.linalg.norm(model.g(0, a) - model.g(0, b)) / np.linalg.norm(a - b)
              for a, b in zip(X1, X2, strict=True)]
    assert max(ratios) <= model.gamma + 1e-12
    np.testing.assert_allclose(model.gamma, h['friction'] * h['gravity'] / h['friction_speed'])
    # the analytic Jacobian equals central differences
    x = rng.normal(0, 0.3, 6)
    jac = model.g_jacobian(0.0, x)
    num = np.column_stack([(model.g(0, x + 1e-6 * e) - model.g(0, x - 1e-6 * e)) / 2e-6
                           for e in np.eye(6)])
    np.testing.assert_allclose(jac, num, atol=1e-7)
    # g takes a runs axis
    Xr = rng.normal(0, 0.3, (6, 5))
    np.testing.assert_allclose(model.g(0, Xr)[:, 2], model.g(0, Xr[:, 2]))


def test_virtual_model_is_observable_and_full_model_is_not():
    # the filter state's component in null(T) never reaches the hull
    assert not hovercraft().augmented().joint_observable()
    virt = hovercraft_virtual()
    assert virt.augmented().joint_observable() and virt.m == 3
    lim = hovercraft_limits()
    np.testing.assert_array_equal(lim.umax, [HOVERCRAFT['thrust_max']] * 4)
    np.testing.assert_array_equal(lim.rate, [HOVERCRAFT['thrust_rate']] * 4)
