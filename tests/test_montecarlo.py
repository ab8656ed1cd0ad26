import json

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.batch import simulate_batch
from ncsftc_control.montecarlo import (
    Case,
    connect_scheduler,
    flatten_metrics,
    grid,
    plot_bands,
    run_monte_carlo,
    summarize,
)
from ncsftc_control.network import NetworkSpec


@pytest.fixture(scope='module')
def gains():
    return nc.default_gains(nc.single_link_robot())


@pytest.fixture(scope='module')
def cases(gains):
    return grid(networks={'mean': None, 'exp': NetworkSpec()},
                gains={'lmi': gains})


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
        bad = Case(name='bad', network=NetworkSpec(), gains=object())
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
        run_monte_carlo(runs=1, duration=1.0, progress=False,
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
    assert (out / 'track_err_bands.png').exists()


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
    with pytest.raises(TypeError, match=r'cases\[0\] must be a Case'):
        run_monte_carlo(['x'], runs=1)
    with pytest.raises(ValueError, match='scenarios must list names of'):
        grid(scenarios=('case9',))
    with pytest.raises(ValueError, match='runs must be > 0'):
        run_monte_carlo(runs=0)
    with pytest.raises(ValueError, match='cases must have distinct names'):
        run_monte_carlo([Case('a'), Case('a')], runs=1)
    with pytest.raises(TypeError, match=r'cases\[0\].network must be None'):
        run_monte_carlo([Case('a', network='exp')], runs=1)
