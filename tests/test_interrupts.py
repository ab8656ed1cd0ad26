"""SIGINT and SIGTERM stop every command: workers gone, staging removed, outputs intact.

Each case starts a real ``ncsftc`` process in a session of its own, waits
until it is working (a ``--model`` file writes a marker when the command
calls it; ``reproduce`` shows its staging folder and its two pool
workers), sends the signal to the whole process group (as Ctrl-C does) and
checks what the command line promises (:mod:`ncsftc_control.cli`): exit
status 128 + the signal number (130, 143), one line on stderr, no
traceback, no process of the group left, no ``.ncsftc-*`` staging file or
folder, and an output file that existed before byte-identical.

The API's pool is checked in this process: a ``KeyboardInterrupt`` raised
while :func:`~ncsftc_control.loop.montecarlo.run_monte_carlo` waits for its
chunks terminates the pool's workers before it goes on.
"""

import operator
import os
import signal
import subprocess
import sys
import time

import pytest

from ncsftc_control.loop import montecarlo
from ncsftc_control.loop.tasks import run_tasks

NCSFTC = os.path.join(os.path.dirname(sys.executable), 'ncsftc')

MODEL_FILE = '''
import pathlib
import ncsftc_control as nc


def robot():
    pathlib.Path({marker!r}).write_text('working')
    return nc.single_link_robot()
'''

#: Bytes of the output file that exists before the command starts.
OLD = b'{"an": "earlier output"}\n'


def _command():
    if os.path.exists(NCSFTC):
        return [NCSFTC]
    return [sys.executable, '-c', 'import sys; from ncsftc_control.cli import main; '
            'sys.exit(main())']


def _children(pid):
    """Every descendant of process `pid` (psutil if installed, else /proc)."""
    try:
        import psutil
    except ImportError:
        psutil = None
    if psutil is not None:
        try:
            return [p.pid for p in psutil.Process(pid).children(recursive=True)]
        except psutil.NoSuchProcess:
            return []
    parent = {}
    for entry in os.listdir('/proc'):
        if entry.isdigit():
            try:
                with open(f'/proc/{entry}/stat') as fh:
                    fields = fh.read().rsplit(')', 1)[1].split()
            except OSError:
                continue
            parent[int(entry)] = int(fields[1])
    out, frontier = [], [pid]
    while frontier:
        kids = [c for c, p in parent.items() if p in frontier]
        out += kids
        frontier = kids
    return out


def _alive(pid):
    """True if `pid` runs (a zombie waiting for its reaper is not running)."""
    try:
        with open(f'/proc/{pid}/stat') as fh:
            state = fh.read().rsplit(')', 1)[1].split()[0]
    except OSError:
        return False
    return state not in ('Z', 'X')


def _wait_for(condition, proc, what, limit=60.0):
    start = time.monotonic()
    while not condition():
        if proc.poll() is not None:
            pytest.fail(f"the command ended before {what}: status "
                        f"{proc.returncode}, stderr {proc.stderr.read()!r}")
        if time.monotonic() - start > limit:
            proc.kill()
            pytest.fail(f"no sign of {what} in {limit:g} s")
        time.sleep(0.05)


def _interrupt(argv, sig, tmp_path, ready, *, children=0):
    """Run ``ncsftc argv``, signal its group once `ready()`; (status, stderr, pids)."""
    # the robot's design warns (Assumption 4.1): not what is checked here
    env = dict(os.environ, PYTHONWARNINGS='ignore::UserWarning')
    proc = subprocess.Popen(_command() + argv, cwd=tmp_path, start_new_session=True,
                            stdout=subprocess.DEVNULL, stderr=subprocess.PIPE, env=env)
    try:
        _wait_for(ready, proc, 'work')
        if children:
            _wait_for(lambda: len(_children(proc.pid)) >= children, proc,
                      f'{children} worker processes')
        else:
            time.sleep(0.5)             # inside the command's work
        kids = _children(proc.pid)
        os.killpg(proc.pid, sig)
        # a functional bound, far above the few seconds the command takes
        _, err = proc.communicate(timeout=20)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
            proc.wait()
    return proc.returncode, err.decode(), kids


def _check_stopped(status, err, kids, sig, tmp_path, command):
    assert status == 128 + sig, err
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f'ncsftc {command}: interrupted by {sig.name}')
    assert 'Traceback' not in err
    time.sleep(0.2)                 # reparented workers: let init reap them
    assert [p for p in kids if _alive(p)] == []
    staged = [os.path.join(d, n) for d, dirs, files in os.walk(tmp_path)
              for n in dirs + files if n.startswith('.ncsftc-')]
    assert staged == []
    assert (tmp_path / 'old.json').read_bytes() == OLD


def _model(tmp_path):
    marker = tmp_path / 'working'
    (tmp_path / 'marked.py').write_text(MODEL_FILE.format(marker=str(marker)))
    (tmp_path / 'old.json').write_bytes(OLD)
    return ['--model', 'marked.py:robot'], marker.exists


# (command, its arguments: long enough to be running when the signal comes)
COMMANDS = [
    ('simulate', ['--duration', '5000', '--json', 'old.json'], signal.SIGINT),
    ('montecarlo', ['--runs', '64', '--chunk-size', '4', '--workers', '2',
                    '--duration', '400', '--network', 'mean', '--no-progress',
                    '--json', 'old.json', '--out', 'bands'], signal.SIGTERM),
    ('design', ['--network', 'exp', '--maxfev', '400', '--no-progress',
                '--json', 'old.json'], signal.SIGINT),
    ('diagnose', ['--runs', '5000', '--duration', '50', '--json', 'old.json'],
     signal.SIGTERM),
    ('analyze', ['--network', 'exp', '--json', 'old.json'], signal.SIGINT),
]


@pytest.mark.parametrize('command, argv, sig', COMMANDS,
                         ids=[c[0] for c in COMMANDS])
def test_signal_stops_command(command, argv, sig, tmp_path):
    model, ready = _model(tmp_path)
    workers = 2 if '--workers' in argv else 0
    status, err, kids = _interrupt([command, *argv, *model], sig, tmp_path,
                                   ready, children=workers)
    assert len(kids) >= workers
    _check_stopped(status, err, kids, sig, tmp_path, command)


@pytest.mark.parametrize('sig, existing', [(signal.SIGTERM, True), (signal.SIGINT, False)],
                         ids=['SIGTERM-existing-out', 'SIGINT-new-out'])
def test_signal_stops_reproduce_and_its_pool(sig, existing, tmp_path):
    out = tmp_path / 'out'
    (tmp_path / 'old.json').write_bytes(OLD)
    if existing:
        out.mkdir()
        (out / 'results.md').write_bytes(OLD)

    def staging():
        return out.is_dir() and any(n.startswith('.ncsftc-') for n in os.listdir(out))

    status, err, kids = _interrupt(
        ['reproduce', '--out', 'out', '--json', 'old.json', '--duration', '60',
         '--jobs', '2', '--no-progress'], sig, tmp_path, staging, children=2)
    assert len(kids) >= 2
    _check_stopped(status, err, kids, sig, tmp_path, 'reproduce')
    if existing:
        assert sorted(os.listdir(out)) == ['results.md']
        assert (out / 'results.md').read_bytes() == OLD
    else:
        assert not out.exists()             # the folder it made is removed


class _InterruptingBar:
    """A progress bar whose first update is a Ctrl-C."""

    def update(self, n):
        raise KeyboardInterrupt

    def close(self):
        pass


def _my_children():
    return [p for p in _children(os.getpid()) if _alive(p)]


def test_keyboard_interrupt_in_run_monte_carlo_terminates_the_pool(
        robot, pp_gains, monkeypatch):
    before = set(_my_children())
    monkeypatch.setattr(montecarlo, 'progress_bar', lambda *a: _InterruptingBar())
    case = montecarlo.Case('c', scenario='case1', gains=pp_gains, model=robot)
    with pytest.raises(KeyboardInterrupt):
        montecarlo.run_monte_carlo([case], runs=16, chunk_size=2, workers=2,
                                   duration=2.0)
    assert set(_my_children()) - before == set()


def _interrupt_at_first(i):
    raise KeyboardInterrupt


def test_keyboard_interrupt_in_a_pool_task_loop_cancels_the_queue():
    # 40 queued tasks of 0.2 s on 2 workers: waiting for them all would take
    # 4 s; the interrupt at the first result leaves no worker and no task
    before = set(_my_children())
    with pytest.raises(KeyboardInterrupt):
        run_tasks(time.sleep, [(0.2,)] * 40, jobs=2, progress=_interrupt_at_first)
    assert set(_my_children()) - before == set()
    # the runner still works afterwards
    assert run_tasks(operator.add, [(1, 2), (3, 4)], jobs=2).results == [3, 7]


def test_keyboard_interrupt_cancels_the_cluster_futures():
    distributed = pytest.importorskip('distributed')
    with distributed.LocalCluster(n_workers=1, threads_per_worker=1,
                                  processes=False, protocol='tcp://',
                                  host='127.0.0.1', dashboard_address=None) as cluster:
        with distributed.Client(cluster.scheduler_address,
                                set_as_default=False) as client:
            with pytest.raises(KeyboardInterrupt):
                run_tasks(time.sleep, [(0.05,)] + [(3,)] * 3, scheduler=client,
                          progress=_interrupt_at_first, key='ncsftc-int')
            start = time.monotonic()
            while cluster.scheduler.tasks and time.monotonic() - start < 2:
                time.sleep(0.05)
            # cancelled: the scheduler forgets the tasks (one worker thread
            # would hold the three 3-s sleeps for 9 s otherwise)
            assert dict(cluster.scheduler.tasks) == {}
