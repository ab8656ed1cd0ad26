"""The gain set read back from its dict, and the names that moved in the design layer.

References: the round trip is checked against the gains themselves (every
array of ``LoopGains.from_dict(g.as_dict())`` equals the attribute of `g`
exactly: ``tolist`` of a float64 and ``json`` of a Python float are exact);
the deprecated aliases against the objects they stand for.
"""

import json
import warnings

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis import jumpsystem
from ncsftc_control.analysis.netdesign import design_from_dict
from ncsftc_control.design import checks, gains, lmi_loop
from ncsftc_control.design.gains import LoopGains
from ncsftc_control.loop import closedloop

ARRAYS = ('L', 'K1', 'K2', 'L2', 'L3', 'D', 'feedforward', 'S', 'Q')

#: (seed, n, m, p, l, q): plant and exosystem sizes, q = 0 included
SIZES = [(0, 2, 1, 1, 1, 2), (1, 3, 1, 2, 1, 2), (2, 4, 2, 2, 1, 0), (3, 5, 2, 3, 2, 3),
         (4, 6, 3, 3, 2, 1)]


def _random_model_and_gains(seed, n, m, p, l, q):
    """A seeded random plant and random gains of its sizes (no design)."""
    rng = np.random.default_rng(seed)
    model = nc.NCSModel(rng.standard_normal((n, n)), rng.standard_normal((n, m)),
                        rng.standard_normal((p, n)), rng.standard_normal((n, l)),
                        lam=float(rng.uniform(1.0, 5.0)))
    nb = n + m
    g = LoopGains(L=rng.standard_normal((nb, p)), K1=rng.standard_normal((l, l)),
                  K2=rng.standard_normal((l, p)), tau1=float(rng.uniform(0.005, 0.05)),
                  L2=rng.standard_normal((m, nb)), L3=rng.standard_normal((m, l)),
                  D=rng.standard_normal((m, p)), feedforward=rng.standard_normal((m, q)),
                  S=rng.standard_normal((q, q)), Q=rng.standard_normal((p, q)),
                  method='random')
    return model, g


@pytest.mark.parametrize('size', SIZES)
@pytest.mark.parametrize('with_model', [True, False])
def test_from_dict_inverts_as_dict(size, with_model):
    model, g = _random_model_and_gains(*size)
    data = json.loads(json.dumps(g.as_dict()))        # through the file format
    back = LoopGains.from_dict(data, model=model if with_model else None)
    for key in ARRAYS:
        want = getattr(g, key)
        assert getattr(back, key).shape == want.shape, key
        np.testing.assert_array_equal(getattr(back, key), want, err_msg=key)
    assert back.tau1 == g.tau1
    assert back.method == g.method
    np.testing.assert_array_equal(back.Gamma, g.Gamma)


def test_from_dict_of_a_design_and_design_from_dict_agree():
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    back = LoopGains.from_dict(g.as_dict(), model=robot)
    again, model = design_from_dict({'gains': g.as_dict(), 'model_lam': None}, robot)
    assert model is robot
    for key in ARRAYS:
        np.testing.assert_array_equal(getattr(back, key), getattr(g, key))
        np.testing.assert_array_equal(getattr(again, key), getattr(g, key))


def test_from_dict_method_defaults_to_file():
    model, g = _random_model_and_gains(*SIZES[1])
    data = g.as_dict()
    del data['method']
    assert LoopGains.from_dict(data, model=model).method == 'file'


@pytest.mark.parametrize('key', ['L', 'K1', 'K2', 'L2', 'L3', 'D'])
def test_from_dict_wrong_shape_names_the_key(key):
    model, g = _random_model_and_gains(*SIZES[3])
    data = g.as_dict()
    data[key] = np.zeros((7, 9)).tolist()
    with pytest.raises(ValueError, match=rf"gains\['{key}'\] must have shape .* for this "
                       r"model; received \(7, 9\)"):
        LoopGains.from_dict(data, model=model)
    # without a model the gain set's own consistency check names the field;
    # a wrong L sets the sizes the others are checked against, so the first
    # field that disagrees is named, with L's shape
    want = (r"LoopGains\.\w+ must have shape .*sizes from L \(7, 9\)" if key == 'L'
            else rf"LoopGains\.{key} must have shape")
    with pytest.raises(ValueError, match=want):
        LoopGains.from_dict(data)


@pytest.mark.parametrize('key', ['L', 'K1', 'K2', 'L2', 'L3', 'D'])
def test_from_dict_non_finite_names_the_key(key):
    model, g = _random_model_and_gains(*SIZES[3])
    data = g.as_dict()
    bad = np.array(data[key])
    bad[0, 0] = np.nan
    data[key] = bad.tolist()
    with pytest.raises(ValueError, match=rf"gains\['{key}'\] must be finite"):
        LoopGains.from_dict(data, model=model)
    with pytest.raises(ValueError, match=rf"LoopGains\.{key} must be finite"):
        LoopGains.from_dict(data)


@pytest.mark.parametrize('key', ['feedforward', 'S', 'Q'])
def test_from_dict_non_finite_exosystem_names_the_key(key):
    model, g = _random_model_and_gains(*SIZES[3])
    data = g.as_dict()
    bad = np.array(data[key])
    bad[0, 0] = np.inf
    data[key] = bad.tolist()
    with pytest.raises(ValueError, match=rf"LoopGains\.{key} must be finite"):
        LoopGains.from_dict(data, model=model)


def test_from_dict_missing_keys_are_listed():
    model, g = _random_model_and_gains(*SIZES[0])
    data = g.as_dict()
    del data['L3'], data['tau1']
    with pytest.raises(ValueError, match=r"lacks \['tau1', 'L3'\]"):
        LoopGains.from_dict(data, model=model)


def test_fault_estimate_dc_gain_is_a_deprecated_alias():
    # one implementation: the alias returns fault_dc_gain's value, and warns
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    want = checks.fault_dc_gain(robot, g.L, g.K1, g.K2, g.tau1)
    with pytest.warns(DeprecationWarning, match='fault_estimate_dc_gain is deprecated'):
        got = checks.fault_estimate_dc_gain(robot, g.L, g.K1, g.K2, g.tau1)
    np.testing.assert_array_equal(got, want)
    assert nc.fault_dc_gain is checks.fault_dc_gain
    assert nc.design.fault_dc_gain is checks.fault_dc_gain


def test_gains_diagnostics_does_not_warn():
    robot = nc.single_link_robot()
    g = nc.design_pole_placement(robot)
    with warnings.catch_warnings():
        warnings.simplefilter('error', DeprecationWarning)
        out = checks.gains_diagnostics(robot, g.L, g.K1, g.K2, g.L2, tau1=g.tau1)
    np.testing.assert_array_equal(out['fault_dc_gain'],
                                  checks.fault_dc_gain(robot, g.L, g.K1, g.K2, g.tau1))


def test_default_gains_lives_in_the_design_layer():
    assert closedloop.default_gains is lmi_loop.default_gains
    assert nc.default_gains is lmi_loop.default_gains
    assert nc.design.default_gains is lmi_loop.default_gains
    assert not hasattr(closedloop, '_GAIN_CACHE')
    assert gains.LEARNING_PERIOD == nc.defaults.DEFAULT_TAU1


def test_variants_is_a_deprecated_alias_of_linearizations():
    assert jumpsystem.LINEARIZATIONS == ('small-signal', 'large-signal')
    with pytest.warns(DeprecationWarning, match='LINEARIZATIONS'):
        old = jumpsystem.VARIANTS
    assert old is jumpsystem.LINEARIZATIONS
    with pytest.raises(AttributeError, match='nope'):
        jumpsystem.nope  # noqa: B018


def test_pbh_observable_old_lmi_path():
    with pytest.warns(DeprecationWarning):
        from ncsftc_control.lmi import pbh_observable
    assert pbh_observable is nc.model.pbh_observable
