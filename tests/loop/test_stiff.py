"""Continuous simulate: the stiff default, the step budget, extreme gains and solver options."""

import dataclasses

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import ncsftc_control as nc
from ncsftc_control import _compat
from ncsftc_control._integrate import STIFF_RHO, StepBudgetError, spectral_radius
from ncsftc_control.errors import ExtremeGainWarning
from ncsftc_control.loop.simulation import exogenous_breaks

pytestmark = pytest.mark.filterwarnings('ignore:Assumption 4.1')


@pytest.fixture(scope='module')
def robot():
    return nc.single_link_robot()


@pytest.fixture(scope='module')
def clsys(robot):
    return nc.create_ncs_iosystem(robot)


def test_spectral_radius_of_a_linear_map():
    # reference: the eigenvalues of A, -1 +- 3j and -50 (|.| = 50)
    A = np.array([[-1.0, 3.0, 0.0], [-3.0, -1.0, 0.0], [0.0, 0.0, -50.0]])
    rho = spectral_radius(lambda t, x: A @ x, 0.0, np.ones(3))
    assert rho == pytest.approx(50.0, rel=1e-6)
    # an overflowing right-hand side is infinitely stiff
    assert spectral_radius(lambda t, x: 1e300 * x * 1e300, 0.0, np.ones(2)) == np.inf


def test_stiff_delay_filter_matches_radau_reference(clsys):
    # delay_lam = 1e6: the filter's eigenvalue -1e6 is far beyond STIFF_RHO;
    # the loop is stable (the filter only tracks its input faster), so the
    # run must end; reference: scipy's Radau at tight tolerances on the same
    # right-hand side, integrated between the same fault steps
    params = {'delay_lam': 1e6}
    T = np.linspace(0.0, 3.0, 301)
    resp = nc.simulate(clsys, T, params=params)
    _compat.update_params(clsys, params)
    f = _compat.rhs(clsys)
    edges = [T[0], *exogenous_breaks(clsys, T[0], T[-1]), T[-1]]
    x = np.zeros(clsys.nstates)
    for a, b in zip(edges[:-1], edges[1:], strict=True):
        sol = solve_ivp(lambda t, z: f(t, z, np.zeros(0)), (a, b), x,
                        method='Radau', rtol=1e-10, atol=1e-12)
        assert sol.success
        x = sol.y[:, -1]
    np.testing.assert_allclose(resp.states[:, -1], x, rtol=1e-5, atol=1e-7)
    # the default chose Radau: the same numbers as asking for it
    again = nc.simulate(clsys, T, params=params, method='Radau')
    np.testing.assert_array_equal(resp.states, again.states)


def test_non_stiff_loop_keeps_explicit_default(clsys):
    # the robot's loop (rho about 9 / s < STIFF_RHO): DOP853, as before
    _compat.update_params(clsys, {})
    f = _compat.rhs(clsys)
    assert spectral_radius(lambda t, x: f(t, x, np.zeros(0)), 0.0,
                           np.zeros(clsys.nstates)) < STIFF_RHO
    T = np.linspace(0.0, 2.0, 201)
    np.testing.assert_array_equal(nc.simulate(clsys, T).states,
                                  nc.simulate(clsys, T, method='DOP853').states)


def test_extreme_gains_warn_and_end_quickly(robot):
    gains = nc.default_gains(robot)
    huge = dataclasses.replace(gains, L2=gains.L2 * 1e200)
    with pytest.warns(ExtremeGainWarning, match=r"\|L2\| = .* exceeds the gain bound"):
        loop = nc.create_ncs_iosystem(robot, gains=huge)
    with pytest.raises(RuntimeError, match=r"the solver \(Radau\) failed at "
                       r"t = 0 s: .*overflows: extreme gains"):
        nc.simulate(loop, np.linspace(0.0, 30.0, 3001))


def test_run_time_gains_are_checked(robot, clsys):
    # a gain given in params is checked like one the loop is built with:
    # reference norm computed here with numpy
    L2 = nc.default_gains(robot).L2 * 1e6
    norm = np.linalg.norm(L2, 2)
    assert norm > 1e4
    with pytest.warns(ExtremeGainWarning, match=rf"params\['ftc_L2'\] \(L2\): "
                      rf"\|L2\| = {norm:.3g}".replace('+', r'\+')):
        nc.simulate(clsys, np.linspace(0.0, 0.2, 21), params={'ftc_L2': L2})


def test_every_loop_of_gains_is_checked(robot):
    # the sampled loop and the batch engine build their loops the same way
    gains = nc.default_gains(robot)
    huge = dataclasses.replace(gains, L=gains.L * 1e6)
    with pytest.warns(ExtremeGainWarning, match=r"\|L\| = "):
        nc.create_ncs_iosystem(robot, gains=huge, dt=0.01)
    with pytest.warns(ExtremeGainWarning, match=r"\|L\| = "):
        nc.simulate_batch(robot, gains=huge, runs=1, duration=0.05)


def test_step_budget_ends_a_run_that_cannot_finish(clsys):
    # T = [0, 1e12] s of a loop tracking sin(t): steps of ~0.05 s would need
    # ~2e13 of them; the explicit method given explicitly is kept, and the
    # run ends after BUDGET_GRACE steps with the projection
    with pytest.raises(StepBudgetError, match=r"the solver \(DOP853\) would "
                       r"need about .* steps .* over max_steps = 1000000") as info:
        nc.simulate(clsys, [0.0, 1e12], method='DOP853')
    err = info.value
    # the projection: steps x span / time reached
    assert err.projected == pytest.approx(err.steps * 1e12 / err.time, rel=1e-9)
    assert err.projected > 1e6


def test_stalled_explicit_default_switches_to_radau(clsys):
    # a budget too small for either method: the explicit default hands over
    # to Radau (the message names it), which then stops too
    with pytest.raises(StepBudgetError, match=r"the solver \(Radau\) would need"):
        nc.simulate(clsys, np.linspace(0.0, 60.0, 7), max_steps=1001)


def test_step_budget_argument_checked(clsys):
    with pytest.raises(ValueError, match='max_steps'):
        nc.simulate(clsys, [0.0, 1.0], max_steps=0)


def test_unknown_solver_options_refused(clsys):
    with pytest.raises(ValueError, match=r"solve_ivp_kwargs must hold solver "
                       r"options of .*received the unknown key\(s\) \['bogus'\]"):
        nc.simulate(clsys, [0.0, 1.0], solve_ivp_kwargs={'bogus': 1})
    with pytest.raises(ValueError, match=r"method must be one of .*received 'nope'"):
        nc.simulate(clsys, [0.0, 1.0], method='nope')
