# tasks.py - one way to run a list of independent tasks: here, in processes or on dask
"""Run independent tasks in this process, in local processes or on a dask cluster.

The studies of the package (:func:`~ncsftc_control.loop.montecarlo.run_monte_carlo`,
the diagnosis study, :func:`~ncsftc_control.studies.reproduce.reproduce`)
split their work into tasks ``fn(*args)`` that do not depend on one another,
and run them with :func:`run_tasks`:

* in this process, one after the other (the default);
* in a pool of ``jobs`` local worker processes (``jobs > 1``), each with
  one BLAS thread;
* on a dask.distributed cluster (``scheduler=`` an address or a client):
  each task is submitted with ``retries`` (a task on a lost worker is
  re-run elsewhere).

Every wait has a deadline, ``timeout`` seconds: reaching the scheduler
(a refused port fails at once; a peer that accepts but does not answer as
a dask scheduler fails after ``timeout``), its first worker, and, while
the tasks run, a cluster left without a worker (or a scheduler that stopped
answering): after ``timeout`` seconds in that state the unfinished tasks
fail with a ``TimeoutError`` (listed in ``failures``, or raised).

An interruption (``KeyboardInterrupt``, or any exception raised while
waiting) cancels the tasks not yet done: the pool's worker processes are
terminated, the cluster's futures cancelled, before the exception goes on.
Pool workers ignore ``SIGINT`` (Ctrl-C reaches the whole process group;
the parent stops them) and exit when their parent process is gone.

The results come back in task order whatever the order of completion, so a
study gives the same numbers wherever it runs.  A task that raises either
stops the run (``on_error='raise'``: its exception propagates) or is listed
with its error text (``on_error='collect'``: its result is None).
"""

import contextlib
import logging
import numbers
import os
import queue
import signal
import socket
import threading
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

from .._threads import one_blas_thread

__all__ = ['TaskResults', 'run_tasks', 'connect_scheduler', 'close_client', 'local_jobs',
           'blas_threads', 'progress_bar', 'default_chunk_size']


@dataclass
class TaskResults:
    """Results of :func:`run_tasks`.

    Attributes
    ----------
    results : list
        ``fn(*args)`` of each task, in task order (None for a failed task
        when errors are collected).
    failures : list of dict
        The tasks that failed (only with ``on_error='collect'``), in task
        order: ``task`` (its index) and ``error`` (``'TypeName: message'``).
    engine : str
        ``'local'`` (this process or local processes) or the address of the
        dask scheduler.
    """

    results: list
    failures: list = field(default_factory=list)
    engine: str = 'local'


def connect_scheduler(scheduler, timeout=10.0):
    """Connect a dask.distributed client to `scheduler`.

    Parameters
    ----------
    scheduler : str or distributed.Client
        Address such as ``'tcp://127.0.0.1:8786'``, or a client.
    timeout : float, optional
        Seconds to wait for the scheduler.  A ``tcp://`` address (or one
        without a scheme) is probed first: a refused port fails at once, a
        peer that accepts the connection but does not send the scheduler's
        handshake within `timeout` fails then.

    Returns
    -------
    distributed.Client
        The connected client.

    Raises
    ------
    ImportError
        If dask.distributed is not installed (``pip install
        ncsftc_control[dask]``).
    ConnectionError
        If the scheduler cannot be reached within `timeout`; the message
        names `scheduler`.
    ValueError
        If `timeout` is not a positive number.
    """
    try:
        from distributed import Client
    except ImportError as exc:  # pragma: no cover - optional extra
        raise ImportError("scheduler needs dask.distributed: pip install "
                          "'ncsftc_control[dask]'") from exc
    if isinstance(scheduler, Client):
        return scheduler
    if not isinstance(scheduler, str) or not scheduler:
        raise TypeError("scheduler must be an address string such as "
                        "'tcp://127.0.0.1:8786' or a distributed.Client; "
                        f"received {scheduler!r}")
    timeout = _check_timeout(timeout)
    deadline = time.monotonic() + timeout
    try:
        _probe(scheduler, timeout)
        left = max(deadline - time.monotonic(), 0.1)
        return Client(scheduler, timeout=f"{left}s", set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ConnectionError(
            f"scheduler: cannot reach the dask scheduler at {scheduler!r} "
            f"(timeout={timeout:g} s; {type(exc).__name__}: {exc})") from None


def _check_timeout(timeout):
    try:
        value = float(timeout)
    except (TypeError, ValueError):
        value = float('nan')
    if isinstance(timeout, bool) or not value > 0 or value == float('inf'):
        raise ValueError("timeout must be a positive, finite number of "
                         f"seconds; received {timeout!r}")
    return value


def _probe(address, timeout):
    """Open a TCP connection to `address` and wait for its first byte.

    A dask scheduler sends its handshake as soon as it accepts; dask's own
    connect retries a refused port until its timeout and waits for ever on
    a peer that accepts and stays silent.  Other schemes are not probed.
    """
    scheme, _, rest = address.rpartition('://')
    host, _, port = rest.rpartition(':')
    if scheme not in ('', 'tcp') or not port.isdigit() or not host:
        return
    deadline = time.monotonic() + timeout
    with socket.create_connection((host.strip('[]'), int(port)),
                                  timeout=timeout) as sock:
        sock.settimeout(max(deadline - time.monotonic(), 0.01))
        try:
            first = sock.recv(1)
        except TimeoutError:
            raise TimeoutError(f"the peer accepted the connection but sent no "
                               f"dask handshake in {timeout:g} s") from None
    if not first:
        raise ConnectionError("the peer closed the connection without a dask "
                              "handshake")


def _error_text(exc):
    return f"{type(exc).__name__}: {exc}"


def _settle(results, failures, i, get, collect):
    """Store ``get()`` as task `i`'s result; with `collect`, list an error instead."""
    if not collect:
        results[i] = get()
        return
    try:
        results[i] = get()
    except Exception as exc:  # noqa: BLE001 - reported, not lost
        failures.append({'task': i, 'error': _error_text(exc)})


def _run_here(fn, arglists, collect, progress):
    """Every task in this process, in order."""
    results, failures = [None] * len(arglists), []
    for i, args in enumerate(arglists):
        _settle(results, failures, i, lambda args=args: fn(*args), collect)
        if progress is not None:
            progress(i)
    return results, failures


#: The limits of a pool worker (kept: the limit lasts as long as its limiter).
_WORKER_LIMITS = []


def _one_blas_thread(parent=None):
    """Set up a pool worker: one BLAS thread, SIGINT ignored, gone with its parent.

    The workers share the cores; Ctrl-C (sent to the whole process group)
    is the parent's to handle (it terminates the workers); a worker whose
    parent died (killed) exits within a second instead of waiting for ever.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)   # not a handler inherited by fork
    signal.pthread_sigmask(signal.SIG_UNBLOCK, _STOP_SIGNALS)   # blocked by the fork
    _WORKER_LIMITS.append(one_blas_thread())
    if parent is not None:
        threading.Thread(target=_exit_with_parent, args=(parent,),
                         daemon=True).start()


#: The signals that stop a run (blocked while the pool's workers are forked).
_STOP_SIGNALS = {signal.SIGINT, signal.SIGTERM}


@contextlib.contextmanager
def _blocked(signals):
    """Block `signals` in this thread (outside the main thread: nothing)."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    old = signal.pthread_sigmask(signal.SIG_BLOCK, signals)
    try:
        yield
    finally:
        signal.pthread_sigmask(signal.SIG_SETMASK, old)


def _exit_with_parent(parent):
    while os.getppid() == parent:
        time.sleep(0.5)
    os._exit(1)


def _stop_pool(pool):
    """Cancel the queued tasks of `pool` and terminate its worker processes."""
    # ProcessPoolExecutor has no public way to stop running tasks before
    # Python 3.14 (terminate_workers); its process table is the only handle.
    procs = list((getattr(pool, '_processes', None) or {}).values())
    pool.shutdown(wait=False, cancel_futures=True)
    for proc in procs:
        with contextlib.suppress(OSError, ValueError):
            proc.terminate()
    for proc in procs:
        with contextlib.suppress(OSError, ValueError, AssertionError):
            proc.join(2.0)
            if proc.is_alive():
                proc.kill()
                proc.join(1.0)


def _run_pool(fn, arglists, jobs, collect, progress):
    """Every task in a pool of `jobs` local processes (stopped on any exception)."""
    results, failures = [None] * len(arglists), []
    pool = ProcessPoolExecutor(max_workers=jobs, initializer=_one_blas_thread,
                               initargs=(os.getpid(),))
    try:
        # the workers are forked at the first submit: with the stop signals
        # blocked until their initializer has set their own handlers
        with _blocked(_STOP_SIGNALS):
            futs = {pool.submit(fn, *args): i for i, args in enumerate(arglists)}
        for fut in as_completed(futs):
            i = futs[fut]
            _settle(results, failures, i, fut.result, collect)
            if progress is not None:
                progress(i)
    except BaseException:
        _stop_pool(pool)
        raise
    pool.shutdown(wait=True)
    return results, failures


def _run_dask(client, fn, arglists, retries, collect, progress, key, timeout):
    """Every task on the cluster of `client`, each submitted with `retries`.

    A cluster without a worker (none joined yet, or all lost), or a
    scheduler that does not answer, for `timeout` s fails the unfinished
    tasks.  The tasks are submitted first, so an adaptive cluster scales up.
    """
    futs = [client.submit(fn, *args, retries=retries, pure=False,
                          key=f"{key}-{i}-{time.time_ns()}")
            for i, args in enumerate(arglists)]
    index = {fut.key: i for i, fut in enumerate(futs)}
    results, failures = [None] * len(futs), []
    finished = queue.Queue()
    for fut in futs:
        fut.add_done_callback(finished.put)
    pending, lost_since, first_error = set(index.values()), None, len(futs)
    seen = [False]                  # a worker was seen (or a task came back)
    try:
        # without collect: until every task before the first failed one is in
        while pending and min(pending) < first_error:
            try:
                fut = finished.get(timeout=min(0.5, timeout))
            except queue.Empty:
                now = time.monotonic()
                lost_since = (None if _has_workers(client, timeout, seen)
                              else lost_since or now)
                if lost_since is not None and now - lost_since >= timeout:
                    _lost(client, futs, pending, failures, timeout, collect, seen[0])
                    break
                continue
            lost_since, seen[0] = None, True
            i = index[fut.key]
            pending.discard(i)
            if collect:
                _settle(results, failures, i, fut.result, collect)
            elif fut.status != 'finished':
                first_error = min(first_error, i)
            if progress is not None:
                progress(i)
    except BaseException:
        client.cancel([futs[i] for i in pending])
        raise
    if not collect:
        if pending:
            client.cancel([futs[i] for i in pending])
        # the first error of the tasks in order propagates, as from gather
        results = client.gather(futs[:first_error + 1])
    return results, failures


def _address(client):
    return getattr(client.scheduler, 'address', None) or '?'


def _has_workers(client, timeout, seen):
    """True if the scheduler answers within `timeout` and has a worker (then `seen`)."""
    if client.status != 'running':
        return False
    try:
        info = client.sync(client.scheduler.identity, n_workers=1,
                           callback_timeout=timeout)
    except TypeError:       # older schedulers: identity() takes no n_workers
        info = client.sync(client.scheduler.identity, callback_timeout=timeout)
    except (OSError, TimeoutError):
        return False
    if info.get('n_workers', len(info.get('workers', ()))):
        seen[0] = True
        return True
    return False


def _lost(client, futs, pending, failures, timeout, collect, seen):
    """Fail the `pending` tasks: the cluster had no worker for `timeout` s."""
    text = (f"TimeoutError: no worker on the dask cluster at "
            f"{_address(client)} (or no answer from its scheduler) for "
            f"timeout={timeout:g} s; the task was not finished" if seen else
            f"TimeoutError: no worker joined the dask scheduler at "
            f"{_address(client)} within timeout={timeout:g} s; the task was not run")
    with contextlib.suppress(Exception):
        client.cancel([futs[i] for i in pending])
    if not collect:
        raise TimeoutError(f"task {min(pending)}: {text[len('TimeoutError: '):]}")
    failures.extend({'task': i, 'error': text} for i in sorted(pending))
    pending.clear()


def run_tasks(fn, arglists, *, scheduler=None, jobs=None, timeout=10.0,
              retries=2, on_error='raise', progress=None, key='ncsftc'):
    """Run the tasks ``fn(*args)``; return their results in task order.

    Parameters
    ----------
    fn : callable
        The task function (picklable, that is defined at module level, for
        processes and clusters).
    arglists : iterable of tuple
        The positional arguments of each task.
    scheduler : str or distributed.Client, optional
        None (default): no cluster.  Otherwise the address of a
        dask.distributed scheduler, or a client; a client made here from an
        address is closed at the end.
    jobs : int, optional
        Without a scheduler: None or 1 runs the tasks in this process, one
        after the other; ``jobs > 1`` in a pool of that many local processes.
    timeout : float, optional
        Deadline (s, default 10) of every wait on a cluster: reaching the
        scheduler, and, once the tasks are submitted, a cluster without a
        worker (none joined yet, or all lost) or a scheduler that does not
        answer: the unfinished tasks then fail with a ``TimeoutError``
        (listed in ``failures`` with ``on_error='collect'``, else raised).
    retries : int, optional
        Retries of a failed task on the cluster (default 2).
    on_error : {'raise', 'collect'}, optional
        ``'raise'`` (default): the exception of a failed task propagates.
        ``'collect'``: a failed task is listed in ``failures`` with its error
        text and its result is None; the others still run.
    progress : callable, optional
        ``progress(i)`` after task ``i`` is done (in order of completion).
    key : str, optional
        Prefix of the cluster's task keys (default ``'ncsftc'``).

    Returns
    -------
    TaskResults
        ``results`` in task order, ``failures`` and ``engine``.

    Raises
    ------
    ValueError
        If `on_error` is not one of its values, or both `scheduler` and
        ``jobs > 1`` are given.
    ConnectionError
        If the scheduler cannot be reached within `timeout`.
    TimeoutError
        With ``on_error='raise'``, if the cluster has no worker (none joined,
        or all lost) for `timeout` s before the tasks are done.
    KeyboardInterrupt
        Passed on after the unfinished tasks are cancelled (the pool's
        processes terminated, the cluster's futures cancelled).

    Examples
    --------
    >>> from operator import add
    >>> from ncsftc_control.loop.tasks import run_tasks
    >>> run_tasks(add, [(1, 2), (3, 4)]).results
    [3, 7]
    """
    if on_error not in ('raise', 'collect'):
        raise ValueError("on_error must be 'raise' or 'collect'; received "
                         f"{on_error!r}")
    arglists = [tuple(args) for args in arglists]
    collect = on_error == 'collect'
    if jobs is not None:
        if isinstance(jobs, bool) or not isinstance(jobs, numbers.Integral) or jobs < 1:
            raise ValueError("jobs must be a positive integer (local processes; a "
                             f"float is not truncated); received {jobs!r}")
        jobs = int(jobs)
    if scheduler is None:
        if jobs is None or jobs == 1:
            results, failures = _run_here(fn, arglists, collect, progress)
        else:
            results, failures = _run_pool(fn, arglists, jobs, collect, progress)
        return TaskResults(results, _in_order(failures), 'local')
    if jobs is not None and jobs > 1:
        raise ValueError("give either scheduler (a dask cluster) or jobs > 1 "
                         f"(local processes); received both (jobs={jobs})")
    timeout = _check_timeout(timeout)
    client = connect_scheduler(scheduler, timeout)
    engine = str(getattr(client.scheduler, 'address', scheduler))
    try:
        results, failures = _run_dask(client, fn, arglists, retries, collect,
                                      progress, key, timeout)
    finally:
        if isinstance(scheduler, str):
            close_client(client)
    return TaskResults(list(results), _in_order(failures), engine)


def close_client(client, timeout=2.0):
    """Close a dask client; a scheduler gone meanwhile is not logged as an error.

    Closing a client whose scheduler died cancels dask's reconnection
    attempt, which dask logs (``distributed.client``, ERROR) with a
    traceback; the failure itself is reported by the tasks (their
    ``failures``), so that log is silenced during the close.

    Parameters
    ----------
    client : distributed.Client
        The client.
    timeout : float, optional
        Seconds to wait for the close (default 2).
    """
    log = logging.getLogger('distributed.client')
    level = log.level
    log.setLevel(logging.CRITICAL)
    try:
        client.close(timeout=timeout)
    finally:
        log.setLevel(level)


def _in_order(failures):
    return sorted(failures, key=lambda f: f['task'])


def local_jobs(workers, scheduler, ntasks):
    """Local processes for `ntasks` tasks: `workers` (None: every core), at most one per task.

    Parameters
    ----------
    workers : int or None
        Local processes asked for (None: ``os.cpu_count()``).
    scheduler : object or None
        A dask scheduler (then no local processes: None is returned).
    ntasks : int
        Number of tasks.

    Returns
    -------
    int or None
        The pool size (1: in this process), or None with a scheduler.

    Raises
    ------
    ValueError
        If `workers` is not a positive integer or None, or is above 1
        together with a scheduler.
    """
    if workers is not None:
        if isinstance(workers, bool) or not isinstance(workers, (int, numbers.Integral)) \
                or workers < 1:
            raise ValueError("workers must be a positive integer (local "
                             f"processes) or None (every core); received {workers!r}")
        if scheduler is not None and workers > 1:
            raise ValueError("give either scheduler (a dask cluster) or "
                             "workers > 1 (local processes); received both "
                             f"(workers={workers})")
    if scheduler is not None:
        return None
    n = (os.cpu_count() or 1) if workers is None else int(workers)
    return max(1, min(n, ntasks))


def blas_threads(local):
    """Context manager: one BLAS thread in this process while a local study runs.

    The same limit as in the pool's workers, so a study's numbers and its CPU
    use do not depend on where its chunks run.

    Parameters
    ----------
    local : bool
        Apply the limit (False: do nothing).

    Returns
    -------
    contextlib.AbstractContextManager
        The limit, or a null context.
    """
    return one_blas_thread() if local else contextlib.nullcontext()


class _NoBar:
    def update(self, n):
        pass

    def close(self):
        pass


def progress_bar(progress, total, desc):
    """A tqdm bar counting `total` runs, or a silent stand-in.

    Parameters
    ----------
    progress : bool
        Show the bar (on stderr).
    total : int
        Runs in all.
    desc : str
        The bar's label.

    Returns
    -------
    object
        With ``update(n)`` and ``close()``.
    """
    if not progress:
        return _NoBar()
    from tqdm.auto import tqdm
    return tqdm(total=total, unit='run', desc=desc)


def default_chunk_size(runs):
    """Choose the runs per chunk of a study of `runs` runs per case (the default).

    One chunk below 256 runs; otherwise at least two chunks (two workers
    busy) of at most 512 runs, of equal width rounded up to a multiple of 4.

    Parameters
    ----------
    runs : int
        Runs per case, > 0.

    Returns
    -------
    int
        The chunk size.
    """
    if isinstance(runs, bool) or not isinstance(runs, numbers.Integral) or runs < 1:
        raise ValueError(f"runs must be a positive integer; received {runs!r}")
    chunks = 1 if runs < 256 else max(2, -(-runs // 512))
    width = -(-runs // chunks)                 # ceil(runs / chunks)
    return min(runs, 4 * -(-width // 4))
