import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.loop.batch import run_seeds, simulate_batch, simulate_interconnect
from ncsftc_control.loop.simulation import run_scenario
from ncsftc_control.network import (
    BernoulliLoss,
    Exponential,
    FilterSpec,
    GilbertElliottLoss,
    NetworkSpec,
)

SIG = ('y', 'fhat', 'u', 'z')


@pytest.fixture(scope='module')
def robot():
    return nc.single_link_robot()


@pytest.fixture(scope='module')
def gains(robot):
    return nc.default_gains(robot)


def rel_diff(a, b):
    return np.max(np.abs(a - b)) / max(np.max(np.abs(b)), 1e-300)


def compare(robot, gains, network, runs, duration, seed=3, model=None):
    model = robot if model is None else model
    b = simulate_batch(model, runs=runs, seed=seed, gains=gains,
                       network=network, duration=duration, store=SIG)
    for j, r in enumerate(runs):
        ref = simulate_interconnect(model, gains=gains, seed=seed, run=r,
                                    network=network, duration=duration)
        assert b.diverged[j] == ref['diverged']
        if ref['diverged']:
            assert b.diverged_at[j] == ref['diverged_at']
        else:
            assert np.isnan(b.diverged_at[j])
        nk = ref['t'].size
        for s in SIG:
            assert rel_diff(b.signals[s][j][:, :nk], ref[s]) <= 1e-8, s
        assert np.all(np.isnan(b.signals['y'][j][:, nk + 1:]))
    return b


def test_mean_filter_matches_interconnect(robot, gains):
    b = compare(robot, gains, None, [0, 1], 22.0)
    assert not b.diverged.any()


def test_pole_placement_gains_match_interconnect(robot):
    g = nc.design_pole_placement(robot)
    b = compare(robot, g, None, [0], 12.0)
    assert not b.diverged.any()
    b = compare(robot, g, NetworkSpec(protocol='newest'), [0, 1], 3.0)
    assert b.diverged.all()


def test_random_channel_matches_interconnect_and_divergence(robot, gains):
    # The default design on the paper's mean-value model, run over the
    # exponential channel: each run diverges, at its own time; the others go on.
    for protocol, runs, duration in (('newest', [0, 1, 2], 3.0),
                                     ('last', [0, 1], 9.0)):
        b = compare(robot, gains, NetworkSpec(protocol=protocol), runs,
                    duration)
        assert b.diverged.all()
        assert len(set(b.diverged_at)) > 1


def test_lossy_channel_on_a_stable_loop_matches_interconnect():
    model = nc.single_link_robot(lam=8.0)
    g = nc.design_pole_placement(model)
    for loss in (BernoulliLoss(0.2), GilbertElliottLoss(0.05, 0.3)):
        spec = NetworkSpec(Exponential(1.0), loss=loss, h=0.02)
        b = compare(None, g, spec, [0, 4], 6.0, model=model)
        assert not b.diverged.any()


def test_divergence_reported_like_the_plant_block(robot, gains):
    spec = NetworkSpec()
    with pytest.raises(nc.SimulationDivergedError, match='exceeds the divergence bound') as exc:
        clsys = nc.create_ncs_iosystem(robot, gains=gains,
                                       scenario='case2-disturbed', seed=5,
                                       dt=0.01, delay=spec.iosystem(robot, 5, 0, 0.01))
        nc.loop.simulation.simulate(clsys, nc.loop.simulation.time_vector(3.0, 0.01))
    b = simulate_batch(robot, runs=[0], seed=5, gains=gains, network=spec,
                       duration=3.0)
    assert b.diverged[0] and b.diverged_at[0] == exc.value.time
    assert b.simulated_s[0] == exc.value.time


def test_metrics_equal_run_scenario(robot, gains):
    res = run_scenario('case2-disturbed', model=robot, duration=25.0, dt=0.01,
                       seed=7, gains=gains)
    b = simulate_batch(robot, runs=[2], seed=5, gains=gains, duration=25.0)
    m1, m2 = res.metrics, b.metrics[0]
    assert m1.keys() == m2.keys()
    for key in m1:
        v1, v2 = m1[key], m2[key]
        if isinstance(v1, list):
            for a, c in zip(v1, v2, strict=True):
                assert (a is None and c is None) or abs(a - c) <= 1e-8 * max(1, abs(a))
        elif isinstance(v1, bool) or v1 is None:
            assert v1 == v2
        else:
            assert abs(v1 - v2) <= 1e-8 * max(1, abs(v1))


def test_filter_spec_rate_and_seeds(robot, gains):
    assert run_seeds(10, 3) == (13, (10, 3))
    b1 = simulate_batch(robot, runs=[0], gains=gains, duration=2.0,
                        network=FilterSpec(3.0), store=('z', 'u'))
    ref = simulate_interconnect(robot, gains=gains, network=FilterSpec(3.0),
                                duration=2.0)
    assert rel_diff(b1.z[0], ref['z']) <= 1e-8


def test_bad_input_errors(robot, gains):
    with pytest.raises(ValueError, match='store must list names of'):
        simulate_batch(robot, gains=gains, store=('x',), duration=1.0)
    with pytest.raises(ValueError, match='runs must be a positive count'):
        simulate_batch(robot, gains=gains, runs=[-1], duration=1.0)
    with pytest.raises(ValueError, match='runs must be > 0'):
        simulate_batch(robot, gains=gains, runs=0, duration=1.0)
    with pytest.raises(TypeError, match='network must be None'):
        simulate_batch(robot, gains=gains, network='exp', duration=1.0)
    with pytest.raises(ValueError, match='h must be a positive integer multiple of dt'):
        simulate_batch(robot, gains=gains, network=NetworkSpec(h=0.015),
                       duration=1.0)
    with pytest.raises(ValueError, match='dt must be > 0'):
        simulate_batch(robot, gains=gains, dt=0, duration=1.0)
    with pytest.raises(ValueError, match='scenario must be one of'):
        simulate_batch(robot, gains=gains, scenario='case3', duration=1.0)
    with pytest.raises(TypeError, match='gains must be a LoopGains'):
        simulate_batch(robot, gains='lmi', duration=1.0)
    with pytest.raises(TypeError, match='unrecognized keywords: foo'):
        simulate_batch(robot, gains=gains, foo=1)


def test_cli_simulate_engines_agree(tmp_path):
    from ncsftc_control.cli import main
    out = {}
    for engine in ('batch', 'interconnect'):
        npz = tmp_path / f'{engine}.npz'
        js = tmp_path / f'{engine}.json'
        rc = main(['simulate', '--scenario', 'case2-disturbed', '--duration',
                   '2', '--dt', '0.01', '--engine', engine, '--network', 'exp',
                   '--npz', str(npz), '--json', str(js)])
        assert rc == 1  # the designed loop diverges on the real channel
        out[engine] = np.load(npz)
    for key in ('t', 'y', 'fhat', 'u'):
        assert out['batch'][key].shape == out['interconnect'][key].shape
        np.testing.assert_allclose(out['batch'][key], out['interconnect'][key],
                                   rtol=1e-8, atol=1e-12)
    assert out['batch']['y'].shape[0] == 2


def test_cli_batch_engine_replaces_dt0(tmp_path):
    import json

    from ncsftc_control.cli import main
    js = tmp_path / 'm.json'
    main(['simulate', '--duration', '1', '--engine', 'batch', '--json', str(js)])
    data = json.loads(js.read_text())
    assert data['dt'] == 0.01 and 'dt=0.01' in data['note']
