"""Every wait on a dask cluster has a deadline: a silent peer, a refused port,
no worker, a worker killed mid-study.

The peers are real: a plain ``socket`` listener that accepts and never
speaks, a port nobody listens on, an in-process dask scheduler with a
worker started as a separate process (``--no-nanny``: nothing restarts it)
and killed with SIGKILL.  The elapsed times are checked against the
timeout given, with generous slack (a functional deadline, not a speed
measurement).
"""

import json
import os
import signal
import socket
import subprocess
import sys
import threading
import time

import numpy as np
import pytest

from ncsftc_control.cli import main
from ncsftc_control.loop import montecarlo
from ncsftc_control.loop.tasks import connect_scheduler, run_tasks

distributed = pytest.importorskip('distributed')

#: Slack (s) over a deadline: start-up of the client's event loop, a loaded machine.
SLACK = 6.0


@pytest.fixture
def silent_peer():
    """A TCP listener that accepts every connection and never sends a byte."""
    server = socket.socket()
    server.bind(('127.0.0.1', 0))
    server.listen(8)
    accepted, stop = [], threading.Event()

    def serve():
        server.settimeout(0.1)
        while not stop.is_set():
            try:
                accepted.append(server.accept()[0])
            except OSError:
                continue

    thread = threading.Thread(target=serve, daemon=True)
    thread.start()
    yield f"tcp://127.0.0.1:{server.getsockname()[1]}", accepted
    stop.set()
    thread.join()
    for conn in accepted:
        conn.close()
    server.close()


def _refused_port():
    sock = socket.socket()
    sock.bind(('127.0.0.1', 0))
    port = sock.getsockname()[1]
    sock.close()                    # nobody listens there now
    return port


def test_silent_peer_fails_within_the_timeout(silent_peer):
    address, accepted = silent_peer
    start = time.monotonic()
    with pytest.raises(ConnectionError, match=r"sent no dask handshake in 2 s"):
        connect_scheduler(address, timeout=2)
    assert time.monotonic() - start < 2 + SLACK
    assert accepted                 # it did accept: the deadline is the handshake's


def test_refused_port_fails_at_once():
    # a 60-s timeout is not waited for: a refused connection is final
    address = f"tcp://127.0.0.1:{_refused_port()}"
    start = time.monotonic()
    with pytest.raises(ConnectionError, match=r"ConnectionRefusedError"):
        connect_scheduler(address, timeout=60)
    assert time.monotonic() - start < SLACK


@pytest.mark.parametrize('bad', [0, -1, float('nan'), float('inf'), 'soon', True])
def test_timeout_must_be_positive(bad):
    with pytest.raises(ValueError, match=r"timeout must be a positive, finite"):
        connect_scheduler('tcp://127.0.0.1:1', timeout=bad)


def test_cli_silent_scheduler_is_one_line(silent_peer, tmp_path, capsys):
    address, _ = silent_peer
    out = tmp_path / 'mc.json'
    start = time.monotonic()
    code = main(['montecarlo', '--runs', '2', '--duration', '2', '--network', 'mean',
                 '--scheduler', address, '--json', str(out), '--no-progress'])
    assert time.monotonic() - start < 5 + SLACK       # the command's 5-s timeout
    assert code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('ncsftc montecarlo: error: argument '
                                               '--scheduler:')
    assert address in err[0] and not out.exists()


@pytest.fixture
def scheduler():
    """An in-process dask scheduler without workers."""
    with distributed.LocalCluster(n_workers=0, processes=False, protocol='tcp://',
                                  host='127.0.0.1', dashboard_address=None) as cluster:
        yield cluster.scheduler_address


def _start_worker(address):
    """A dask worker in a process of its own, with no nanny to restart it.

    Returns once the scheduler has it: the studies' own deadlines (2-5 s) are
    then about the fault under test, not about how long a loaded machine takes
    to start a worker process.
    """
    from distributed import Client

    proc = subprocess.Popen(
        [sys.executable, '-m', 'distributed.cli.dask_worker', address, '--nthreads', '1',
         '--no-nanny', '--no-dashboard'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    with Client(address, timeout=60) as client:
        client.wait_for_workers(1, timeout=120)
    return proc


def _stop(proc):
    if proc.poll() is None:
        proc.kill()
    proc.wait()


def test_no_worker_fails_within_the_timeout(scheduler):
    start = time.monotonic()
    with pytest.raises(TimeoutError, match=r"task 0: no worker joined the dask "
                                           r"scheduler .* timeout=1 s"):
        run_tasks(time.sleep, [(0.1,)], scheduler=scheduler, timeout=1)
    assert time.monotonic() - start < 1 + SLACK
    res = run_tasks(time.sleep, [(0.1,), (0.1,)], scheduler=scheduler, timeout=1,
                    on_error='collect')
    assert [f['task'] for f in res.failures] == [0, 1]
    assert res.failures[0]['error'].startswith('TimeoutError: no worker joined')


@pytest.mark.parametrize('on_error', ['collect', 'raise'])
def test_killed_worker_fails_the_unfinished_tasks(scheduler, on_error):
    worker = _start_worker(scheduler)
    killed = []

    def kill_after_first(i):
        # the first task is done: the only worker dies with two tasks left
        worker.send_signal(signal.SIGKILL)
        worker.wait()
        killed.append(time.monotonic())

    try:
        args = [(0.1,), (20,), (20,)]
        if on_error == 'raise':
            with pytest.raises(TimeoutError, match=r"task 1: no worker on the dask "
                                                   r"cluster .* timeout=2 s"):
                run_tasks(time.sleep, args, scheduler=scheduler, timeout=2,
                          retries=0, progress=kill_after_first)
        else:
            res = run_tasks(time.sleep, args, scheduler=scheduler, timeout=2,
                            retries=0, on_error='collect', progress=kill_after_first)
            assert [f['task'] for f in res.failures] == [1, 2]
            assert all(f['error'].startswith('TimeoutError: no worker on the dask')
                       for f in res.failures)
    finally:
        _stop(worker)
    assert len(killed) == 1
    assert time.monotonic() - killed[0] < 2 + SLACK


class _KillingBar:
    """A progress bar that kills the worker once the first chunk is in."""

    def __init__(self, worker):
        self.worker, self.done = worker, 0

    def update(self, n):
        self.done += n
        if self.worker.poll() is None:
            self.worker.send_signal(signal.SIGKILL)
            self.worker.wait()

    def close(self):
        pass


def test_monte_carlo_counts_the_completed_runs(scheduler, robot, pp_gains, monkeypatch):
    worker = _start_worker(scheduler)
    bar = _KillingBar(worker)
    monkeypatch.setattr(montecarlo, 'progress_bar', lambda *a: bar)
    case = montecarlo.Case('c', scenario='case1', gains=pp_gains, model=robot)
    kw = dict(seed=3, duration=40.0, chunk_size=2)
    try:
        res = montecarlo.run_monte_carlo([case], runs=6, scheduler=scheduler, timeout=2,
                                         retries=0, **kw)
    finally:
        _stop(worker)
    assert bar.done == 2                        # one chunk came back
    assert [f['runs'] for f in res.failed] == [[2, 3], [4, 5]]
    assert all('no worker on the dask cluster' in f['error'] for f in res.failed)
    summary = res.summary('c')
    assert summary['completed_runs'] == summary['runs'] == 2
    assert res.table()[0]['completed_runs'] == 2
    # the reference: the same chunk (runs 0 and 1, same width) in this process
    monkeypatch.undo()
    here = montecarlo.run_monte_carlo([case], runs=2, progress=False, workers=1, **kw)
    np.testing.assert_equal(res.per_run, here.per_run)      # NaN == NaN here
    assert summary['stable_fraction'] == here.summary('c')['stable_fraction']


def test_cli_reports_completed_runs(tmp_path):
    # the in-process run: every chunk completes, nothing failed
    out = tmp_path / 'mc.json'
    assert main(['montecarlo', '--runs', '3', '--duration', '2', '--network', 'mean',
                 '--chunk-size', '2', '--json', str(out), '--no-progress']) == 0
    report = json.loads(out.read_text())
    assert report['completed_runs'] == len(report['per_run']) == 3
    assert report['failed_runs'] == 0 and report['failed'] == []
    assert os.path.getsize(out) > 0


@pytest.fixture
def scheduler_process(tmp_path):
    """A dask scheduler in a process of its own: (address, process)."""
    info = tmp_path / 'scheduler.json'
    proc = subprocess.Popen(
        [sys.executable, '-m', 'distributed.cli.dask_scheduler', '--host', '127.0.0.1',
         '--port', '0', '--scheduler-file', str(info), '--no-dashboard'],
        stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    start = time.monotonic()
    while not info.exists() or not info.read_text().strip():
        assert time.monotonic() - start < 60, 'the scheduler did not start'
        time.sleep(0.1)
    time.sleep(0.2)                 # the file is written before the listener opens
    yield json.loads(info.read_text())['address'], proc
    _stop(proc)


def test_scheduler_killed_mid_study_fails_the_rest(scheduler_process):
    address, sched = scheduler_process
    worker = _start_worker(address)

    def kill_scheduler(i):
        if sched.poll() is None:
            sched.kill()
            sched.wait()

    try:
        start = time.monotonic()
        res = run_tasks(time.sleep, [(0.1,), (20,), (20,)], scheduler=address, timeout=2,
                        retries=0, on_error='collect', progress=kill_scheduler)
    finally:
        _stop(worker)
    assert [f['task'] for f in res.failures] == [1, 2]
    assert time.monotonic() - start < 20            # not the 20-s tasks' end


def test_cli_scheduler_killed_mid_study(scheduler_process, tmp_path, monkeypatch, capsys):
    address, sched = scheduler_process
    worker = _start_worker(address)

    class KillSchedulerBar:
        def update(self, n):
            if sched.poll() is None:
                sched.kill()
                sched.wait()

        def close(self):
            pass

    monkeypatch.setattr(montecarlo, 'progress_bar', lambda *a: KillSchedulerBar())
    out = tmp_path / 'mc.json'
    try:
        code = main(['montecarlo', '--runs', '6', '--chunk-size', '2', '--duration', '40',
                     '--network', 'mean', '--scheduler', address, '--json', str(out)])
    finally:
        _stop(worker)
    assert code == 1
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith('ncsftc montecarlo: 2 chunk(s) failed, '
                                               '4 of 6 runs missing')
    report = json.loads(out.read_text())
    assert report['runs'] == 6 and report['completed_runs'] == 2
    assert report['failed_runs'] == 4 and len(report['per_run']) == 2
    # the fraction is over the two completed runs (counted from their rows)
    stable = sum(not r['diverged'] for r in report['per_run'])
    assert report['stable_fraction'] == stable / 2
