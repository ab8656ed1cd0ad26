import json

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.metrics import flatten_metrics
from ncsftc_control.loop.montecarlo import (
    Case,
    grid,
    plot_bands,
    run_monte_carlo,
    summarize,
)
from ncsftc_control.loop.tasks import connect_scheduler
from ncsftc_control.network import NetworkSpec


@pytest.fixture(scope='module')
def gains():
    return nc.default_gains(nc.single_link_robot())


@pytest.fixture(scope='module')
def cases(gains):
    return grid(networks={'mean': None, 'exp': NetworkSpec()},
                gains={'lmi': gains}, model=nc.single_link_robot())


@pytest.fixture(scope='module')
def local(cases):
    return run_monte_carlo(cases, runs=6, seed=11, duration=4.0,
                           chunk_size=4, progress=False)


def canonical(result):
    rows = sorted(result.per_run, key=lambda r: (r['case'], r['run']))
    return json.dumps(rows, sort_keys=True, default=str)


def test_summarize_against_numpy():
    x = np.array([3.0, 1.0, np.nan, 2.0, 10.0])
    s = summarize(x)
    fin = np.array([3.0, 1.0, 2.0, 10.0])
    assert s['count'] == 4
    np.testing.assert_allclose(s['mean'], 4.0)
    np.testing.assert_allclose([s['p05'], s['p50'], s['p95']],
                               np.percentile(fin, [5, 50, 95]))
    assert np.isnan(summarize([np.nan])['mean'])


def test_flatten_metrics():
    flat = flatten_metrics({'a': [1.0, None], 'b': 2, 'diverged': True})
    assert flat['a[0]'] == 1.0 and np.isnan(flat['a[1]']) and flat['b'] == 2.0
    assert 'diverged' not in flat


def test_local_study(local, cases, gains):
    assert local.stable_fraction(cases[0].name) == 1.0
    assert local.stable_fraction(cases[1].name) == 0.0
    assert len(local.per_run) == 12 and not local.failed
    # Per-run results equal a direct batch of the same runs.
    direct = simulate_batch(nc.single_link_robot(), runs=6, seed=11, gains=gains,
                            duration=4.0)
    rows = local.rows(cases[0].name)
    for j, row in enumerate(sorted(rows, key=lambda r: r['run'])):
        assert row['seed'] == 11 + j
        np.testing.assert_allclose(row['peak_u'], direct.metrics[j]['peak_u'],
                                   rtol=1e-12)
    s = local.summary(cases[1].name)
    assert s['metrics']['diverged_at']['count'] == 6
    assert 0 < s['metrics']['diverged_at']['p50'] < 4
    # every run of the packet-channel case diverged: the diverged runs are
    # reported apart and no metric statistic is computed from them
    assert (s['stable_runs'], s['diverged_runs']) == (0, 6)
    assert s['diverged_fraction'] == 1.0
    times = sorted(r['diverged_at'] for r in local.rows(cases[1].name))
    assert s['diverged_at_s'] == times
    for name, stat in s['metrics'].items():
        if name != 'diverged_at':
            assert stat['count'] == 0 and np.isnan(stat['mean']), name
    # the stable case: statistics over its 6 stable runs, equal to numpy's
    s0 = local.summary(cases[0].name)
    assert (s0['stable_runs'], s0['diverged_runs']) == (6, 0)
    peaks = [r['peak_u'] for r in local.rows(cases[0].name)]
    np.testing.assert_allclose(s0['metrics']['peak_u']['mean'], np.mean(peaks),
                               rtol=1e-12)
    assert local.simulated_s < 12 * 4.0
    b = local.bands[cases[0].name]
    assert b['track_err'].shape == (6, b['t'].size)
    assert len(local.table()) == 2


def test_plot_bands(local):
    import matplotlib
    matplotlib.use('Agg')
    ax = plot_bands(local, 'track_err')
    assert len(ax.lines) == 2
    with pytest.raises(ValueError, match="signal must be 'track_err' or 'fhat'"):
        plot_bands(local, 'u')
    with pytest.raises(ValueError, match='cases must list names of'):
        plot_bands(local, cases=['nope'])


def test_dask_cluster_gives_identical_per_run_results(local, cases):
    distributed = pytest.importorskip('distributed')
    try:
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=True,
            host='127.0.0.1', dashboard_address=None)
    except Exception:  # noqa: BLE001 - fall back to threads
        cluster = distributed.LocalCluster(
            n_workers=2, threads_per_worker=1, processes=False,
            host='127.0.0.1', dashboard_address=None)
    with cluster:
        remote = run_monte_carlo(cases, runs=6, seed=11, duration=4.0,
                                 chunk_size=4, progress=False,
                                 scheduler=cluster.scheduler_address)
        assert remote.engine.startswith('tcp://127.0.0.1')
        assert canonical(remote) == canonical(local)
        # A chunk that fails on the cluster is reported, not lost silently.
        bad = Case(name='bad', network=NetworkSpec(), gains=object(),
                   model=cases[0].model)
        res = run_monte_carlo([cases[0], bad], runs=2, duration=1.0,
                              progress=False, retries=0,
                              scheduler=cluster.scheduler_address)
        assert [f['case'] for f in res.failed] == ['bad']
        assert 'gains must be a LoopGains' in res.failed[0]['error']
        assert len(res.per_run) == 2
        if cluster.processes:
            check_lost_worker(cluster, cases[0])


def check_lost_worker(cluster, case):
    # Kill one worker process (started by this test) while its tasks run:
    # the tasks are re-run elsewhere and no run's result is lost.
    import os
    import signal
    import threading

    import distributed
    ref = run_monte_carlo([case], runs=8, duration=60.0, chunk_size=2,
                          progress=False)
    with distributed.Client(cluster.scheduler_address) as client:
        pid = sorted(client.run(os.getpid).values())[0]
        killer = threading.Timer(0.7, os.kill, (pid, signal.SIGKILL))
        killer.start()
        res = run_monte_carlo([case], runs=8, duration=60.0, chunk_size=2,
                              progress=False, scheduler=client)
        killer.join()
    assert not res.failed
    assert canonical(res) == canonical(ref)


def test_unreachable_scheduler():
    with pytest.raises(ConnectionError, match="scheduler: cannot reach the dask scheduler"):
        run_monte_carlo(grid(model=nc.single_link_robot()), runs=1,
                        duration=1.0, progress=False,
                        scheduler='tcp://127.0.0.1:9', timeout=1.0)
    with pytest.raises(TypeError, match='scheduler must be an address string'):
        connect_scheduler(5)


def test_cli_montecarlo(tmp_path):
    from ncsftc_control.cli import main
    js = tmp_path / 'mc.json'
    out = tmp_path / 'out'
    rc = main(['montecarlo', '--scenario', 'case2-disturbed', '--runs', '3',
               '--seed', '2', '--network', 'exp', '--mean-delay', '0.5',
               '--protocol', 'last', '--duration', '2', '--json', str(js),
               '--out', str(out), '--no-progress'])
    assert rc == 0
    data = json.loads(js.read_text())
    for key in ('runs', 'seed', 'scenario', 'network', 'wall_s',
                'stable_fraction', 'metrics', 'per_run'):
        assert key in data
    assert data['runs'] == 3 and data['network'] == 'exp'
    assert [r['seed'] for r in data['per_run']] == [2, 3, 4]
    assert {'run', 'seed', 'diverged'} <= set(data['per_run'][0])
    assert set(data['metrics']['peak_u']) == {'mean', 'p05', 'p50', 'p95'}
    # the robot's command line keeps the paper's windows
    assert 'track_rms_60_100[0]' in data['metrics']
    assert data['stable_runs'] + data['diverged_runs'] == 3
    assert (out / 'track_err_bands.png').exists()


def test_cli_montecarlo_all_runs_diverged(tmp_path):
    """Every run diverges (the filter design on an Exp(1) channel, see test_local_study).

    The JSON then has no metric statistics (null), not means over diverged runs.
    """
    from ncsftc_control.cli import main
    js = tmp_path / 'mc.json'
    rc = main(['montecarlo', '--runs', '3', '--network', 'exp', '--duration', '4',
               '--json', str(js), '--no-progress'])
    assert rc == 0
    data = json.loads(js.read_text())
    assert data['stable_fraction'] == 0.0
    assert (data['stable_runs'], data['diverged_runs']) == (0, 3)
    for name in ('fault_est_final_abs_err', 'peak_u', 'track_rms_5_20[0]'):
        assert data['metrics'][name] == {'mean': None, 'p05': None, 'p50': None,
                                         'p95': None}, name
    assert all(r['diverged'] for r in data['per_run'])
    assert data['metrics']['diverged_at']['mean'] is not None


def test_cli_montecarlo_bad_input(tmp_path, capsys):
    from ncsftc_control.cli import main
    js = str(tmp_path / 'x.json')
    with pytest.raises(SystemExit):
        main(['montecarlo', '--runs', '2', '--mean-delay', '-1', '--json', js])
    assert '--mean-delay' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['montecarlo', '--runs', '2', '--mean-delay', 'nan', '--json', js])
    rc = main(['montecarlo', '--runs', '1', '--duration', '1', '--json', js,
               '--scheduler', 'tcp://127.0.0.1:9', '--no-progress'])
    assert rc == 2
    assert 'scheduler' in capsys.readouterr().err


def test_bad_input_errors(gains):
    robot = nc.single_link_robot()
    with pytest.raises(TypeError, match=r'cases\[0\] must be a Case'):
        run_monte_carlo(['x'], runs=1)
    with pytest.raises(ValueError, match=r"scenarios\[0\] must be one of .*received 'case9'"):
        grid(scenarios=('case9',), model=robot)
    with pytest.raises(ValueError, match='runs must be > 0'):
        run_monte_carlo(grid(model=robot), runs=0)
    with pytest.raises(ValueError, match='cases must have distinct names'):
        run_monte_carlo([Case('a', model=robot), Case('a', model=robot)], runs=1)
    with pytest.raises(TypeError, match=r'cases\[0\].network must be None'):
        run_monte_carlo([Case('a', network='exp', model=robot)], runs=1)
    with pytest.raises(ValueError, match=r"cases\[0\].scenario must be one of .*'storm'"):
        run_monte_carlo([Case('a', scenario='storm', model=robot)], runs=1)
    with pytest.raises(ValueError, match=r'windows\[0\] must satisfy t0 < t1'):
        run_monte_carlo(grid(model=robot), runs=1, windows=[(5.0, 1.0)])


def test_model_is_required():
    # no default plant: a missing model is a clear TypeError
    with pytest.raises(TypeError, match='cases must be a list of Case.*received None'):
        run_monte_carlo(runs=1)
    with pytest.raises(TypeError, match=r'cases\[0\].model must be an NCSModel.*NoneType'):
        run_monte_carlo([Case('a')], runs=1)
    with pytest.raises(TypeError, match='model must be an NCSModel.*NoneType'):
        grid()


def test_two_fault_plant_metrics_per_channel():
    # a plant with two fault channels: every channel faulted, each channel's
    # settling measured after its own changes (20 s and 25 s for case1 here)
    import sys
    from pathlib import Path
    sys.path.insert(0, str(Path(__file__).parents[1]))  # tests/plants.py
    from plants import two_pendulums
    model = two_pendulums(lam=2.0)
    with __import__('warnings').catch_warnings():
        __import__('warnings').simplefilter('ignore')
        g = nc.design_pole_placement(model)
    res = run_monte_carlo([Case('p', scenario='case1', gains=g, model=model)],
                          runs=2, duration=30.0, progress=False)
    row = res.rows('p')[0]
    assert not row['diverged']
    # default windows of a 30-s run with changes at 20 s and 25 s
    assert {'track_rms_10_20[1]', 'track_rms_22.5_25[1]',
            'track_rms_27.5_30[1]'} <= set(row)
    assert np.isfinite(row['fault_est_settle_s_ch0[0]'])
    assert np.isfinite(row['fault_est_settle_s_ch1[0]'])
    assert np.isfinite(row['fault_est_final_abs_err_per_channel[1]'])
