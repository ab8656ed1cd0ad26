# test_umax.py - gains the actuators can deliver: design_lmi(umax=...) and peak_input_bound
"""Gains the actuators can deliver: ``design_lmi(umax=...)`` and ``peak_input_bound``."""

import warnings

import numpy as np
import pytest
from plants import cart_pole
from test_lmi import _random_lipschitz

import ncsftc_control as nc
from ncsftc_control.blocks.actuator import ActuatorLimits
from ncsftc_control.blocks.plant import create_plant_iosystem
from ncsftc_control.design.checks import peak_input_bound
from ncsftc_control.design.gains import LazyInfo
from ncsftc_control.errors import LMIInfeasibleError


def _design(model, **kw):
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        return nc.design_lmi(model, **kw)


def _simulated_peak(model, gains, T=20.0):
    """Peak |u_j| and the final tracking error of the fault-free loop from 0."""
    outs = [f'u[{j}]' for j in range(model.m)] + ['y[0]', 'yd[0]']
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        sys = nc.create_ncs_iosystem(model, gains=gains, scenario='nofault', outputs=outs)
        resp = nc.simulate(sys, np.linspace(0, T, 2001))
    y = np.asarray(resp.outputs)
    u, err = y[:model.m], y[model.m] - y[model.m + 1]
    return np.abs(u).max(axis=1), np.abs(err[-200:]).max()


def _check_certificate(model, gains, umax):
    # independent re-check of the claim from the returned ellipsoid and L2 (numpy):
    # e0 = -Pi w0 (x0 = 0) in the ellipsoid {e' X_e^-1 e <= 1}, |L2_j e| <= umax_j - ff_j on it
    aug = model.augmented()
    extra = gains.info.controller.extra
    Xe = extra['ellipsoid_X']
    assert np.linalg.eigvalsh(Xe).min() > 0
    assert np.linalg.eigvals(aug.A - aug.B @ gains.L2).real.max() < 0
    e0 = extra['x0_offset']
    assert e0 @ np.linalg.solve(Xe, e0) <= 1.0
    ub = umax - extra['feedforward_peak']
    np.testing.assert_array_less(np.einsum('ij,jk,ik->i', gains.L2, Xe, gains.L2), ub ** 2)
    assert np.all(gains.info.peak_u <= umax)


# (name, model, design keywords, umax as a fraction of the unconstrained
# design's guaranteed peak).  Where the fractions come from: a scratch
# bisection of design_lmi(umax=frac * peak) found every fraction down to
# 0.05 (robot), 0.2 (random n=2, cart-pole) and 0.3 (random n=3) feasible
# on Clarabel 0.11; the fractions below sit 2.5x (or more) inside that.
CASES = [
    ('robot', lambda: nc.single_link_robot(), {}, 0.5),
    ('random-n2-linear', lambda: _random_lipschitz(0, 2, 1, 1, 1, 0.0), {'outputs': [0]}, 0.5),
    ('random-n3', lambda: _random_lipschitz(1, 3, 1, 2, 1, 0.05), {'outputs': [0]}, 0.7),
    ('cart-pole', lambda: cart_pole(), {'outputs': [0]}, 0.5),
]


@pytest.mark.parametrize('name,make,kw,frac', CASES, ids=[c[0] for c in CASES])
def test_umax_design_meets_its_bound_and_the_simulation_stays_under(name, make, kw, frac):
    model = make()
    free = _design(model, **kw)
    # a umax below the unconstrained design's guaranteed peak (its own
    # certificate, peak_input_bound)
    umax = frac * free.info.peak_u
    gains = _design(model, umax=umax, **kw)
    assert np.array_equal(gains.info.choices['umax'], umax)
    _check_certificate(model, gains, umax)
    # reference: the package's own simulation from the scenarios' start
    sim, err = _simulated_peak(model, gains)
    assert np.all(sim <= gains.info.peak_u)
    assert err < 0.2
    # a second, independent bound of the same gains (Lyapunov candidates)
    assert np.all(sim <= peak_input_bound(model, gains))


def test_default_design_unchanged_and_reports_peak():
    # the robot's default gains as printed in docs/lmi.md (measured numbers)
    gains = _design(nc.single_link_robot())
    np.testing.assert_allclose(gains.L2, [[9.106, 10.253, 15.409, 43.14, 25.24]], rtol=2e-4)
    assert gains.info.choices['umax'] is None
    sim, _ = _simulated_peak(nc.single_link_robot(), gains)
    assert np.all(sim <= gains.info.peak_u)


def test_pole_placement_peak_against_simulation():
    # a linear plant: the Lyapunov certificate exists, the bound is finite
    model = _random_lipschitz(0, 2, 1, 1, 1, 0.0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        gains = nc.design_pole_placement(model, outputs=[0])
    peak = gains.info['peak_u']
    assert np.all(np.isfinite(peak))
    sim, _ = _simulated_peak(model, gains)
    assert np.all(sim <= peak)
    # and not vacuous: within a factor 20 of the simulated peak
    assert np.all(peak <= 20 * sim)


def test_umax_keeps_the_default_disk_where_it_is_feasible():
    # reference: an independent feasibility solve (unnormalised X, objective
    # max lambda_min(X), margins 1e-7) of the same LMIs with the default disk
    # at alpha = 1.5 found the smallest feasible umax 11.80 for this model
    # (unconstrained guaranteed peak 19.53); 0.7 * 19.53 = 13.7 lies inside
    model = _random_lipschitz(0, 2, 1, 1, 1, 0.0)
    free = _design(model, outputs=[0])
    gains = _design(model, umax=0.7 * free.info.peak_u, outputs=[0])
    assert gains.info.choices['controller_how'] == 'default'
    assert gains.info.choices['controller_region'] == ('disk', -6.0, 5.0)
    # the eigenvalues of Abar - Bbar L2 lie in the disk (numpy)
    eig = np.linalg.eigvals(model.augmented().A - model.augmented().B @ gains.L2)
    assert np.all(np.abs(eig + 6.0) < 5.0)


def test_peak_u_is_lazy_and_equals_the_direct_bound():
    # reference: peak_input_bound called directly on the returned gains
    model = _random_lipschitz(0, 2, 1, 1, 1, 0.0)
    gains = _design(model, outputs=[0])
    assert gains.info._peak_u is None            # not computed by the design
    np.testing.assert_array_equal(gains.info.peak_u, peak_input_bound(model, gains))
    assert gains.info.peak_u is gains.info.peak_u        # cached
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        pp = nc.design_pole_placement(model, outputs=[0])
    assert isinstance(pp.info, LazyInfo) and 'peak_u' in pp.info
    assert sorted(pp.info) == ['controller_poles', 'gain_findings', 'observer_poles', 'peak_u']
    np.testing.assert_array_equal(pp.info['peak_u'], peak_input_bound(model, pp))
    np.testing.assert_array_equal(pp.info.get('peak_u'), pp.info['peak_u'])


def test_lazy_info_behaves_as_a_dict():
    calls = []
    info = LazyInfo(a=1)
    info.add_lazy('b', lambda: calls.append(1) or 2.0)
    assert len(info) == 2 and calls == []
    assert dict(info) == {'a': 1, 'b': 2.0} and info['b'] == 2.0 and calls == [1]
    info['b'] = 3
    del info['a']
    assert dict(info) == {'b': 3}
    with pytest.raises(TypeError, match='compute must be callable'):
        info.add_lazy('c', 1.0)


def _limited_run(model, gains, umax, T):
    """Peak |u|, peak delivered |ua| and final tracking error with the actuator
    limited at umax (the plant block's ActuatorLimits), fault-free from 0."""
    plant = create_plant_iosystem(model, limits=ActuatorLimits(model.m, umax=umax))
    with warnings.catch_warnings():
        warnings.simplefilter('ignore')
        sys = nc.create_ncs_iosystem(model, gains=gains, scenario='nofault', plant=plant,
                                     outputs=['u[0]', 'ua[0]', 'y[0]', 'yd[0]'])
        y = np.asarray(nc.simulate(sys, np.linspace(0, T, int(100 * T) + 1)).outputs)
    return np.abs(y[0]).max(), np.abs(y[1]).max(), np.abs(y[2] - y[3])[-100:].max()


def test_umax_design_tracks_with_the_actuator_limited_where_the_plain_one_fails():
    # cart-pole over a fast network (lam = 50, so z follows u): the plain
    # design's own simulated peak (3.72, package simulation without limits)
    # exceeds umax = 3, so the limit bites; limited at 3 the plain loop loses
    # the pole (scratch run: |u| 328, error 10 at 5 s), while the umax design
    # certified for 3 stays below it and tracks (error 0.006 at 12 s)
    model = cart_pole(lam=50.0)
    umax = 3.0
    free = _design(model, outputs=[0])
    free_peak, _ = _simulated_peak(model, free, T=5.0)
    assert free_peak[0] > umax
    _, _, free_err = _limited_run(model, free, umax, T=5.0)
    assert free_err > 1.0
    gains = _design(model, outputs=[0], umax=umax)
    assert gains.info.peak_u[0] <= umax
    u_peak, ua_peak, err = _limited_run(model, gains, umax, T=12.0)
    assert u_peak <= umax and ua_peak <= umax
    assert err < 0.05


@pytest.mark.parametrize('bad,match', [(-1.0, 'positive'), ([1.0, 2.0], 'shape'),
                                       (np.nan, 'positive'), ('a', 'umax')])
def test_bad_umax_raises_naming_it(bad, match):
    with pytest.raises((ValueError, TypeError), match='umax') as exc:
        nc.design_lmi(nc.single_link_robot(), umax=bad)
    assert match in str(exc.value)


def test_infeasible_umax_names_the_input_magnitude_lmi():
    with pytest.raises(LMIInfeasibleError, match='input_magnitude') as exc:
        _design(nc.single_link_robot(), umax=0.2, controller_alpha=1.5)
    assert exc.value.lmi == 'input_magnitude'
