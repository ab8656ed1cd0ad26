"""The one task runner: results in task order, errors raised or collected.

The expected values are the tasks' own results computed directly here
(``fn(*args)`` in a list comprehension), on every engine.
"""

import operator

import pytest

from ncsftc_control.loop import montecarlo
from ncsftc_control.loop.tasks import TaskResults, connect_scheduler, run_tasks

ARGS = [(7, 2), (9, 3), (1, 4), (8, 0), (5, 5)]


def _expected(args):
    out = []
    for a, b in args:
        try:
            out.append(operator.floordiv(a, b))
        except ZeroDivisionError:
            out.append(None)
    return out


def test_in_process_order_and_progress():
    seen = []
    good = [a for a in ARGS if a[1]]
    res = run_tasks(operator.floordiv, good, progress=seen.append)
    assert isinstance(res, TaskResults)
    assert res.results == [a // b for a, b in good]
    assert res.failures == [] and res.engine == 'local'
    assert seen == list(range(len(good)))


def test_in_process_errors_raise_or_collect():
    with pytest.raises(ZeroDivisionError):
        run_tasks(operator.floordiv, ARGS)
    res = run_tasks(operator.floordiv, ARGS, on_error='collect')
    assert res.results == _expected(ARGS)
    assert res.failures == [{'task': 3, 'error': 'ZeroDivisionError: '
                             'integer division or modulo by zero'}]


@pytest.mark.parametrize('jobs', [None, 2])
def test_several_failures_listed_in_task_order(jobs):
    # three failing tasks (indices 1, 2, 4 by construction), whatever the
    # order in which the pool finishes them
    args = [(4, 2), (1, 0), (2, 0), (9, 3), (3, 0)]
    res = run_tasks(operator.floordiv, args, jobs=jobs, on_error='collect')
    assert res.results == _expected(args)
    assert [f['task'] for f in res.failures] == [1, 2, 4]


def test_process_pool_gives_the_same_results():
    seen = []
    res = run_tasks(operator.floordiv, ARGS, jobs=2, on_error='collect',
                    progress=seen.append)
    assert res.results == _expected(ARGS)
    assert [f['task'] for f in res.failures] == [3]
    assert sorted(seen) == list(range(len(ARGS)))
    with pytest.raises(ZeroDivisionError):
        run_tasks(operator.floordiv, ARGS, jobs=2)


def test_bad_arguments():
    with pytest.raises(ValueError, match="on_error must be 'raise' or 'collect'"):
        run_tasks(operator.add, [(1, 2)], on_error='ignore')
    with pytest.raises(ValueError, match='jobs must be a positive integer'):
        run_tasks(operator.add, [(1, 2)], jobs=0)
    with pytest.raises(ValueError, match='either scheduler'):
        run_tasks(operator.add, [(1, 2)], scheduler='tcp://127.0.0.1:9', jobs=2)
    with pytest.raises(TypeError, match='scheduler must be an address string'):
        connect_scheduler(5)


def test_connect_scheduler_keeps_its_old_path():
    assert montecarlo.connect_scheduler is connect_scheduler


def test_dask_results_in_task_order():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1,
                                  processes=False, protocol='tcp://', host='127.0.0.1',
                                  dashboard_address=None) as cluster:
        res = run_tasks(operator.floordiv, ARGS, on_error='collect', retries=0,
                        scheduler=cluster.scheduler_address, key='ncsftc-test')
        assert res.results == _expected(ARGS)
        assert [f['task'] for f in res.failures] == [3]
        assert res.failures[0]['error'].startswith('ZeroDivisionError')
        assert res.engine == cluster.scheduler_address
        with distributed.Client(cluster.scheduler_address) as client:
            with pytest.raises(ZeroDivisionError):
                run_tasks(operator.floordiv, ARGS, scheduler=client, retries=0)
            good = [a for a in ARGS if a[1]]
            res = run_tasks(operator.floordiv, good, scheduler=client)
            assert res.results == [a // b for a, b in good]
            assert client.status == 'running'     # a client passed in stays open
