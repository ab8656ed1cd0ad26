# test_lmi_loop.py - design_lmi's model-derived defaults and designs on plants other than the robot
"""Tests of ncsftc_control.design.lmi_loop and the general designs: the cart-pole,
the two pendulums and seeded random models, through the public API."""

import warnings

import numpy as np
import pytest
from plants import cart_pole, two_pendulums
from test_lmi import _random_lipschitz

import ncsftc_control as nc
from ncsftc_control.design.lmi import design_lmi
from ncsftc_control.design.lmi_controller import CONTROLLER_REGION
from ncsftc_control.design.lmi_loop import observer_disk
from ncsftc_control.design.lmi_solve import lipschitz_structure
from ncsftc_control.errors import LMIInfeasibleError


def _quiet(fun, *args, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return fun(*args, **kw)


# ---------------------------------------------------------------------------
# the cart-pole: sin(theta) in two rows, one state


def test_cart_pole_lipschitz_constant_and_structure():
    model = cart_pole()
    # the docstring's derivation: |c| (1 - cos 0.3), c = [0, -0.981, 0, 21.582]
    c = np.array([0, -0.1 * 9.81, 0, 1.1 * 9.81 / 0.5])
    assert model.gamma == pytest.approx(np.linalg.norm(c) * (1 - np.cos(0.3)))
    # the constant bounds |g(x) - g(y)| / |x - y| on sampled pairs in range
    rng = np.random.default_rng(0)
    worst = 0.0
    for _ in range(2000):
        x, y = rng.uniform(-0.3, 0.3, (2, 4))
        worst = max(worst, np.linalg.norm(model.g(0, x) - model.g(0, y))
                    / np.linalg.norm(x - y))
    assert worst <= model.gamma
    assert worst > 0.5 * model.gamma
    Bg, H = lipschitz_structure(model.augmented())
    np.testing.assert_array_equal(np.flatnonzero(Bg.any(axis=1)), [1, 3])
    np.testing.assert_array_equal(np.flatnonzero(H.any(axis=0)), [2])
    assert Bg.shape == (5, 2) and H.shape == (1, 5)


# references inside each plant's Lipschitz range: the cart tracks sin t (m),
# the pendulums 0.3 [sin t, cos t] (rad, |theta| <= 0.5)
@pytest.mark.parametrize('plant,kw', [
    (cart_pole, {'outputs': [0]}),
    (two_pendulums, {'S': [[0.0, 1.0], [-1.0, 0.0]], 'Q': 0.3 * np.eye(2)})])
def test_lmi_design_loop_bounded_and_fault_estimated(plant, kw):
    model = plant()
    gains = _quiet(design_lmi, model, **kw)
    assert gains.info.gain_findings == []
    # certified claims checked by eigenvalues, independent of the LMI code
    aug = model.augmented()
    Aa, Ca = aug.joint_matrices()
    ev = np.linalg.eigvals(Aa - np.vstack([gains.L, gains.Gamma]) @ Ca)
    assert ev.real.max() <= -gains.info.choices['observer_alpha'] + 1e-7
    ev = np.linalg.eigvals(aug.A - aug.B @ gains.L2)
    assert ev.real.max() <= -gains.info.choices['controller_alpha'] + 1e-7
    # a step on every fault channel (0.5 at 5 s on channel 0, -0.3 at 15 s
    # on the last), the loop simulated through the public API
    faults = [nc.Step(5.0, 0.5)] + [nc.Step(15.0, -0.3)] * (model.l - 1)
    clsys = nc.create_ncs_iosystem(model, gains=gains, fault=faults)
    T = np.linspace(0, 40, 4001)
    resp = nc.simulate(clsys, T)
    out = dict(zip(clsys.output_labels, resp.outputs, strict=True))
    assert np.abs(resp.states).max() < 20.0
    for j, f in enumerate(faults):
        fhat = out[f'fhat[{j}]']
        np.testing.assert_allclose(fhat[-1], f.value, atol=1e-3)
        assert abs(out[f'f[{j}]'][-1] - f.value) < 1e-12
    # tracking of yd[0] at the end of the run
    err = out['y[0]'][-1000:] - out['yd[0]'][-1000:]
    assert np.sqrt(np.mean(err ** 2)) < 0.05
    # stays where its Lipschitz constant holds
    assert np.abs(out['y[1]']).max() < (0.3 if plant is cart_pole else 0.5)


def test_cart_pole_gravity_in_g_designs_on_its_linearisation():
    # all of sin(theta) in g: (Abar, Bbar) is not stabilisable, the
    # linearisation Abar + dg/dx(0) is controllable (PBH, here by hand:
    # rank of the controllability matrix, a reference independent of pbh)
    model = cart_pole(linear_gravity=False)
    aug = model.augmented()
    nb = aug.nbar

    def ctrb_rank(A, B):
        blocks = [np.linalg.matrix_power(A, k) @ B for k in range(nb)]
        return np.linalg.matrix_rank(np.hstack(blocks))

    assert ctrb_rank(aug.A, aug.B) < nb
    assert ctrb_rank(aug.A_lin, aug.B) == nb
    poles = nc.design.default_poles(nb, 3.0, 6.0, nreal=1)
    L2 = nc.design.place_state_feedback(model, poles)
    # the specification: eigenvalues of Abar_lin - Bbar L2 are the poles
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(aug.A_lin - aug.B @ L2)),
        np.sort_complex(poles), atol=1e-6)
    gains = _quiet(nc.design_pole_placement, model, outputs=[0])
    Aa, Ca = aug.joint_matrices(linearized=True)
    np.testing.assert_allclose(
        np.sort_complex(np.linalg.eigvals(
            Aa - np.vstack([gains.L, gains.Gamma]) @ Ca)),
        np.sort_complex(gains.info['observer_poles']), atol=1e-6)
    # the LMI designs on Abar (all of g an uncertainty): a clear error
    with pytest.raises(LMIInfeasibleError, match=r"\(Abar, Bbar\) has an "
                       r"uncontrollable mode.*alpha = 0:.*Jacobian of g") as exc:
        _quiet(design_lmi, model, outputs=[0])
    assert exc.value.lmi == 'stabilizability'


# ---------------------------------------------------------------------------
# defaults chosen from the model


def test_auto_defaults_on_the_robot_are_the_documented_ones():
    robot = nc.single_link_robot()
    gains = _quiet(design_lmi, robot)
    ch = gains.info.choices
    assert ch['observer_region'] == ('disk', -6.0, 4.5)   # spans [-10.5, -1.5]
    assert ch['controller_region'] == CONTROLLER_REGION
    assert (ch['observer_alpha'], ch['controller_alpha']) == (1.5, 1.5)
    assert (ch['observer_how'], ch['controller_how']) == ('default', 'default')


def test_observer_disk_follows_the_network_and_plant_poles():
    # f = max(10.5, 1.2 lambda, 1.2 rho(Abar_lin)); disk spans [-f, -alpha]
    assert observer_disk(nc.single_link_robot(lam=50.0)) == (
        'disk', -(60.0 + 1.5) / 2, (60.0 - 1.5) / 2)
    fast = nc.NCSModel([[0.0, 1.0], [-400.0, 0.0]], [[0.0], [1.0]],
                       [[1.0, 0.0]], [[0.0], [1.0]])      # poles +-20j
    assert observer_disk(fast, 1.0) == ('disk', -(24.0 + 1.0) / 2,
                                        (24.0 - 1.0) / 2)


@pytest.mark.parametrize('seed,n,m,p,l,gamma,fixed', [
    # seed 1 with gamma = 1: the controller's rate 1.5 is infeasible by a
    # wide gap (bisection finds about 1.2); seed 2 with gamma = 0.2, used
    # before, is feasible at 1.5 once the solve is retried at a larger margin
    (1, 4, 2, 2, 1, 1.0, 'controller'),
    (4, 6, 3, 3, 2, 0.2, 'observer')])
def test_auto_defaults_succeed_where_fixed_defaults_fail(seed, n, m, p, l,
                                                         gamma, fixed):
    model = _random_lipschitz(seed, n, m, p, l, gamma)
    fixed_kw = {'observer_alpha': 1.5, 'controller_alpha': 1.5,
                'observer_region': observer_disk(model, 1.5),
                'controller_region': CONTROLLER_REGION}
    with pytest.raises(LMIInfeasibleError, match='infeasible'):
        _quiet(design_lmi, model, outputs=[0], solver='CLARABEL', **fixed_kw)
    # the part named by `fixed` fails on its own with the fixed default
    if fixed == 'controller':
        with pytest.raises(LMIInfeasibleError, match='design_ftc_controller'):
            _quiet(nc.design.lmi.design_ftc_controller, model, alpha=1.5,
                   region=CONTROLLER_REGION, outputs=[0], solver='CLARABEL')
    else:
        with pytest.raises(LMIInfeasibleError, match='design_joint_observer'):
            nc.design.lmi.design_joint_observer(model, alpha=1.5, hinf_bound=10.0,
                                         region=observer_disk(model, 1.5),
                                         solver='CLARABEL')
    gains = _quiet(design_lmi, model, outputs=[0])
    ch = gains.info.choices
    assert ch[f'{fixed}_how'].startswith('bisection')
    assert 0 < ch[f'{fixed}_alpha'] < 1.5
    # the chosen rate holds (eigenvalues, independent of the LMI)
    aug = model.augmented()
    if fixed == 'controller':
        ev = np.linalg.eigvals(aug.A - aug.B @ gains.L2)
    else:
        Aa, Ca = aug.joint_matrices()
        ev = np.linalg.eigvals(Aa - np.vstack([gains.L, gains.Gamma]) @ Ca)
    assert ev.real.max() <= -ch[f'{fixed}_alpha'] + 1e-7


def test_auto_strings_validated():
    robot = nc.single_link_robot()
    with pytest.raises(ValueError, match="controller_alpha must be a number "
                       "or 'auto'; received 'fast'"):
        design_lmi(robot, controller_alpha='fast')
    with pytest.raises(ValueError, match="observer_region must be a region, "
                       "None or 'auto'; received 'wide'"):
        design_lmi(robot, observer_region='wide')
