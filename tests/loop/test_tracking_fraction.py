"""The tracking fraction of Monte Carlo studies and batches.

Reference of every decision: a hand computation from the stored trajectories,
written here and independent of the metric code:
``rms_i = np.sqrt(np.mean((y_i - yd_i) ** 2))`` over the steady window,
``tol_i = max(0.1 * max|yd_i|, 0.01 * sum_k |C[i, k]|)`` over the same window
(the documented default, docs/metrics.md "Monte Carlo summaries"), and a run
tracks iff it did not diverge and ``rms_i <= tol_i`` for every output.
"""

import dataclasses

import numpy as np
import pytest
from test_batch_general import random_gains, random_model

import ncsftc_control as nc
from ncsftc_control.actuators import ActuatorLimits
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.metrics import (
    default_tracking_tol,
    reference_amplitudes,
    steady_rms_key,
    tracks,
)
from ncsftc_control.loop.montecarlo import Case, run_monte_carlo
from ncsftc_control.network import NetworkSpec

SEED, RUNS, DURATION = 5, 3, 4.0
WINDOW = (2.0, 4.0)      # default window of a 4-s run without faults: its second half


@pytest.fixture(scope='module')
def robot():
    return nc.single_link_robot()


@pytest.fixture(scope='module')
def gains(robot):
    return nc.default_gains(robot)


@pytest.fixture(scope='module')
def wrong_ff(gains):
    # the feedforward zeroed: the loop stays stable but cannot follow sin t
    return dataclasses.replace(gains, feedforward=np.zeros_like(gains.feedforward))


@pytest.fixture(scope='module')
def study(robot, gains, wrong_ff):
    cases = [Case('ok', model=robot, gains=gains),
             Case('wrong-ff', model=robot, gains=wrong_ff),
             Case('exp', model=robot, gains=gains, network=NetworkSpec())]
    return run_monte_carlo(cases, runs=RUNS, seed=SEED, duration=DURATION,
                           chunk_size=2, progress=False)


def hand_rms(t, y, yd, window):
    sel = (t >= window[0]) & (t <= window[1])
    return np.array([np.sqrt(np.mean((y[i, sel] - yd[i, sel]) ** 2))
                     for i in range(y.shape[0])])


def hand_tol(t, yd, window, C):
    sel = (t >= window[0]) & (t <= window[1])
    amp = np.array([np.max(np.abs(yd[i, sel])) for i in range(yd.shape[0])])
    return np.maximum(0.1 * amp, 0.01 * np.abs(np.asarray(C)).sum(axis=1))


def by_run(rows):
    return sorted(rows, key=lambda r: r['run'])


def test_tracking_loop_against_a_stable_loop_that_does_not_track(study):
    ok, bad, exp = (study.summary(c) for c in ('ok', 'wrong-ff', 'exp'))
    # the robot's default loop tracks (RMS about 0.02 against 0.1: see below)
    assert (ok['stable_fraction'], ok['tracking_fraction']) == (1.0, 1.0)
    assert ok['tracking_runs'] == RUNS
    # zeroed feedforward: every run stable, none tracks
    assert (bad['stable_fraction'], bad['tracking_fraction']) == (1.0, 0.0)
    assert bad['tracking_runs'] == 0
    # the packet channel: every run diverges, so none tracks
    assert (exp['stable_fraction'], exp['tracking_fraction']) == (0.0, 0.0)
    assert exp['tracking_tol'] is None        # no stable run, no tolerance given
    everything = study.summary()
    assert everything['tracking_runs'] == RUNS
    assert everything['tracking_fraction'] == pytest.approx(1 / 3, rel=1e-15)
    assert ok['tracking_window'] == list(WINDOW)
    # the existing keys are kept
    for key in ('runs', 'stable_fraction', 'stable_runs', 'diverged_runs',
                'diverged_fraction', 'diverged_at_s', 'metrics'):
        assert key in ok
    assert 'tracking' not in ok['metrics'] and 'tracking_tol[0]' not in ok['metrics']
    # display: per-run column, table, repr
    df = study.to_dataframe()
    assert df['tracking'].tolist() == [r['tracking'] for r in study.rows()]
    table = {row['case']: row for row in study.table()}
    assert table['wrong-ff']['tracking_fraction'] == 0.0
    assert table['ok']['tracking_runs'] == RUNS
    assert 'tracking_fraction=0.333333' in repr(study)
    assert study.tracking_fraction('ok') == 1.0


@pytest.mark.parametrize('name', ['ok', 'wrong-ff'])
def test_decisions_against_hand_rms(study, robot, gains, wrong_ff, name):
    # the same runs through the batch engine (run r: scenario seed SEED + r),
    # the decisions and tolerances recomputed by hand from the trajectories
    g = gains if name == 'ok' else wrong_ff
    direct = simulate_batch(robot, runs=RUNS, seed=SEED, gains=g, duration=DURATION,
                            store=('y', 'yd'), metrics=False)
    rows = by_run(study.rows(name))
    rms = np.array([hand_rms(direct.t, direct.y[j], direct.yd[j], WINDOW)
                    for j in range(RUNS)])
    tol = np.array([hand_tol(direct.t, direct.yd[j], WINDOW, robot.C)
                    for j in range(RUNS)])
    for j, row in enumerate(rows):
        np.testing.assert_allclose([row['track_rms_2_4[0]'], row['track_rms_2_4[1]']],
                                   rms[j], rtol=1e-12)
        np.testing.assert_allclose([row['tracking_tol[0]'], row['tracking_tol[1]']],
                                   tol[j], rtol=1e-14)
        assert row['tracking'] == bool(np.all(rms[j] <= tol[j]))
    # a tolerance of your own, halfway between the two smallest RMS of output 0
    # (away from any run's RMS): re-judged by hand
    r0 = np.sort(rms[:, 0])
    tol0 = float(0.5 * (r0[0] + r0[1]))
    user = [tol0, 10.0]
    expected = [bool(rms[j, 0] <= tol0) for j in range(RUNS)]
    decisions, tols = study.tracking(name, tracking_tol=user)
    order = np.argsort([r['run'] for r in study.rows(name)])
    assert [decisions[k] for k in order] == expected
    assert tols[0] == user
    s = study.summary(name, tracking_tol=user)
    assert s['tracking_fraction'] == pytest.approx(np.mean(expected), rel=1e-15)
    assert s['tracking_tol'] == user


def test_tolerance_boundary_and_every_output(study):
    row = by_run(study.rows('ok'))[0]
    rms = np.array([row['track_rms_2_4[0]'], row['track_rms_2_4[1]']])
    k = [r['run'] for r in study.rows('ok')].index(row['run'])

    def judged(tol):
        return study.tracking('ok', tracking_tol=tol)[0][k]
    below = np.nextafter(rms, 0.0)
    assert judged(rms)                           # exactly at the tolerance: tracks
    assert not judged([below[0], rms[1]])        # just above on output 0
    assert not judged([rms[0], below[1]])        # just above on output 1 only
    assert judged(float(rms.max()))              # scalar: the worst output decides
    assert not judged(float(np.nextafter(rms.max(), 0.0)))
    # the rule itself: ties track, NaN never does, diverged never does
    assert tracks([0.1, 0.2], [0.1, 0.2])
    assert not tracks([0.1, np.nan], [0.1, 0.2])
    assert not tracks([0.1, None], [0.1, 0.2])
    assert not tracks([0.0, 0.0], [1.0, 1.0], diverged=True)
    assert not tracks([0.0, 0.0], [1.0, np.nan])


def test_diverged_runs_never_track(robot, gains):
    # a window that ends before the divergence: the RMS is finite, and the run
    # still does not track, whatever the tolerance
    res = run_monte_carlo([Case('exp', model=robot, gains=gains, network=NetworkSpec())],
                          runs=2, seed=0, duration=2.0, windows=[(0.0, 1.0)],
                          progress=False)
    rows = res.rows('exp')
    assert all(r['diverged'] and r['diverged_at'] > 1.0 for r in rows)
    assert all(np.isfinite(r['track_rms_0_1[0]']) for r in rows)
    assert all(np.isnan(r['tracking_tol[0]']) for r in rows)     # not judged
    assert res.summary('exp', tracking_tol=1e12)['tracking_fraction'] == 0.0
    assert res.summary('exp', tracking_tol=1e12)['tracking_tol'] is None


def test_bad_tolerances(study, robot, gains):
    with pytest.raises(ValueError, match=r'tracking_tol must be > 0; received -0.1'):
        study.summary('ok', tracking_tol=-0.1)
    with pytest.raises(ValueError, match='tracking_tol must be finite'):
        study.summary('ok', tracking_tol=float('nan'))
    with pytest.raises(ValueError, match='tracking_tol must have finite entries'):
        study.summary('ok', tracking_tol=[0.1, float('nan')])
    with pytest.raises(ValueError, match=r'tracking_tol must be > 0; received \[0.1, 0.0\]'):
        study.summary('ok', tracking_tol=[0.1, 0.0])
    with pytest.raises(ValueError, match='tracking_tol must be a scalar or give 2 values '
                                         r'\(one per output\); received 3'):
        study.summary('ok', tracking_tol=[0.1, 0.1, 0.1])
    with pytest.raises(ValueError, match=r'tracking_tol must be a scalar or a 1-D.*\(1, 2\)'):
        study.summary(tracking_tol=[[0.1, 0.1]])
    with pytest.raises(TypeError, match='tracking_tol must be a real number'):
        study.tracking_fraction('ok', tracking_tol='0.1')
    with pytest.raises(TypeError, match='tracking_tol must be a real number'):
        study.summary('ok', tracking_tol=True)
    # checked before anything is simulated
    with pytest.raises(ValueError, match='tracking_tol must be a scalar or give 2'):
        run_monte_carlo([Case('a', model=robot, gains=gains)], runs=1,
                        tracking_tol=[1.0, 2.0, 3.0], progress=False)
    with pytest.raises(ValueError, match='tracking_tol must be > 0'):
        simulate_batch(robot, runs=1, gains=gains, duration=1.0, tracking_tol=0.0)
    # no RMS window, no steady window to judge
    with pytest.raises(ValueError, match=r'windows must hold at least one \(t0, t1\)'):
        simulate_batch(robot, runs=1, gains=gains, duration=1.0, windows=[])
    with pytest.raises(ValueError, match=r'windows must hold at least one \(t0, t1\)'):
        run_monte_carlo([Case('a', model=robot, gains=gains)], runs=1, windows=[],
                        progress=False)
    res = simulate_batch(robot, runs=1, gains=gains, duration=0.5, metrics=False)
    with pytest.raises(ValueError, match=r'tracking needs the runs\' metrics'):
        _ = res.tracking_fraction


def test_batch_saturated_actuators_stable_but_not_tracking(robot, gains):
    # magnitude limit 0.05 on the torque: the loop stays bounded but cannot
    # follow sin t; without the limit the same loop tracks
    dt = 0.01
    plant = nc.create_plant_iosystem(robot, dt=dt, limits=ActuatorLimits(1, umax=0.05))
    obs = nc.create_learning_observer_iosystem(robot, gains.L, gains.K1, gains.K2,
                                               gains.tau1, dt=dt, applied_input=True)
    # user windows given latest-first: the steady window is still 3-4 s
    windows = [(3.0, 4.0), (1.0, 2.0)]
    sat = simulate_batch(robot, runs=2, gains=gains, duration=DURATION, scenario='nofault',
                         plant=plant, observer=obs, store=('y', 'yd'), windows=windows)
    free = simulate_batch(robot, runs=2, gains=gains, duration=DURATION, scenario='nofault',
                          store=('y', 'yd'), windows=windows)
    assert sat.stable_fraction == 1.0 and free.stable_fraction == 1.0
    assert sat.tracking_fraction == 0.0 and free.tracking_fraction == 1.0
    for res in (sat, free):
        for j in range(2):
            rms = hand_rms(res.t, res.y[j], res.yd[j], (3.0, 4.0))
            tol = hand_tol(res.t, res.yd[j], (3.0, 4.0), robot.C)
            np.testing.assert_allclose(res.tracking_tol[j], tol, rtol=1e-14)
            assert res.tracking[j] == bool(np.all(rms <= tol))
            # a tolerance of your own: a generous one makes the saturated loop track
            assert res.tracks(2.0 * rms.max())[j]
            assert not res.tracks(0.5 * rms.max())[j]
    df = sat.to_dataframe()
    assert df['tracking'].tolist() == [False, False]
    np.testing.assert_allclose(df['tracking_tol[1]'], sat.tracking_tol[:, 1], rtol=0)


@pytest.mark.parametrize('size', [(2, 1, 1, 1), (4, 2, 2, 1), (5, 2, 3, 2)])
def test_random_models_against_hand(size):
    # seeded random plants and gains (tests/loop/test_batch_general.py); the
    # reference of output 0 zeroed (Q[0] = 0) so its tolerance is the floor
    model = random_model(*size, seed=3 * sum(size))
    g = random_gains(model, sum(size))
    Q = np.array(g.Q)
    Q[0] = 0.0
    g = dataclasses.replace(g, Q=Q)
    res = simulate_batch(model, runs=[0, 1], seed=2, gains=g, duration=2.0,
                         scenario='case1', store=('y', 'yd'))
    window = (1.0, 2.0)
    assert steady_rms_key(res.metrics[0]) == 'track_rms_1_2'
    for j in range(2):
        assert not res.diverged[j]
        np.testing.assert_array_equal(res.yd[j][0], 0.0)
        rms = hand_rms(res.t, res.y[j], res.yd[j], window)
        tol = hand_tol(res.t, res.yd[j], window, model.C)
        np.testing.assert_allclose(tol[0], 0.01 * np.abs(model.C[0]).sum(), rtol=1e-15)
        np.testing.assert_allclose(res.tracking_tol[j], tol, rtol=1e-14)
        assert res.tracking[j] == bool(np.all(rms <= tol))
        # per output, at and just below the run's own RMS (hand-computed)
        assert res.tracks(rms * (1 + 1e-9))[j]
        assert not res.tracks(rms * (1 - 1e-9))[j]


def test_default_tolerance_helpers_by_hand():
    t = np.linspace(0.0, 4.0, 401)
    yd = np.vstack([2.0 * np.sin(t), np.full_like(t, -0.3), np.zeros_like(t)])
    amp = reference_amplitudes(t, yd, (3.0, 4.0))
    sel = (t >= 3.0) & (t <= 4.0)
    np.testing.assert_allclose(amp, [np.max(np.abs(2.0 * np.sin(t[sel]))), 0.3, 0.0],
                               rtol=1e-15)
    # 0.1 of the amplitude, at least 0.01 of the output's range
    np.testing.assert_allclose(default_tracking_tol(amp, [1.0, 1.0, 5.0]),
                               [0.1 * amp[0], 0.03, 0.05], rtol=1e-15)
    assert reference_amplitudes(t, yd, (5.0, 6.0)) == [None] * 3
    assert np.isnan(default_tracking_tol([None], [1.0])[0])
    assert steady_rms_key(['track_rms_2_4[0]', 'track_rms_3_4[0]', 'track_rms_1_3']) \
        == 'track_rms_3_4'
    assert steady_rms_key(['peak_u']) is None
