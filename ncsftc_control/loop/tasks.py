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

The results come back in task order whatever the order of completion, so a
study gives the same numbers wherever it runs.  A task that raises either
stops the run (``on_error='raise'``: its exception propagates) or is listed
with its error text (``on_error='collect'``: its result is None).
"""

import contextlib
import numbers
import os
import time
from concurrent.futures import ProcessPoolExecutor, as_completed
from dataclasses import dataclass, field

from .._threads import one_blas_thread

__all__ = ['TaskResults', 'run_tasks', 'connect_scheduler', 'local_jobs', 'blas_threads',
           'progress_bar', 'default_chunk_size']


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
        Seconds to wait for the scheduler.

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
        If the scheduler cannot be reached; the message names `scheduler`.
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
    try:
        return Client(scheduler, timeout=f"{float(timeout)}s",
                      set_as_default=False)
    except (OSError, TimeoutError) as exc:
        raise ConnectionError(
            f"scheduler: cannot reach the dask scheduler at {scheduler!r} "
            f"within {timeout:g} s ({type(exc).__name__}: {exc})") from None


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


def _one_blas_thread():
    """Limit a worker process to one BLAS thread (the workers share the cores)."""
    _WORKER_LIMITS.append(one_blas_thread())


def _run_pool(fn, arglists, jobs, collect, progress):
    """Every task in a pool of `jobs` local processes."""
    results, failures = [None] * len(arglists), []
    with ProcessPoolExecutor(max_workers=jobs, initializer=_one_blas_thread) as pool:
        futs = {pool.submit(fn, *args): i for i, args in enumerate(arglists)}
        for fut in as_completed(futs):
            i = futs[fut]
            _settle(results, failures, i, fut.result, collect)
            if progress is not None:
                progress(i)
    return results, failures


def _run_dask(client, fn, arglists, retries, collect, progress, key):
    """Every task on the cluster of `client`, each submitted with `retries`."""
    from distributed import as_completed as dask_completed
    futs = [client.submit(fn, *args, retries=retries, pure=False,
                          key=f"{key}-{i}-{time.time_ns()}")
            for i, args in enumerate(arglists)]
    index = {fut.key: i for i, fut in enumerate(futs)}
    results, failures = [None] * len(futs), []
    for fut in dask_completed(futs, loop=client.loop):
        i = index[fut.key]
        if collect:
            _settle(results, failures, i, fut.result, collect)
        elif fut.status == 'error':
            break
        if progress is not None:
            progress(i)
    if not collect:
        # the first error of the tasks in order propagates, as from gather
        results = client.gather(futs)
    return results, failures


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
        Seconds to wait for the scheduler (default 10).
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
        If the scheduler cannot be reached.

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
        jobs = int(jobs)
        if jobs < 1:
            raise ValueError(f"jobs must be a positive integer; received {jobs}")
    if scheduler is None:
        if jobs is None or jobs == 1:
            results, failures = _run_here(fn, arglists, collect, progress)
        else:
            results, failures = _run_pool(fn, arglists, jobs, collect, progress)
        return TaskResults(results, _in_order(failures), 'local')
    if jobs is not None and jobs > 1:
        raise ValueError("give either scheduler (a dask cluster) or jobs > 1 "
                         f"(local processes); received both (jobs={jobs})")
    client = connect_scheduler(scheduler, timeout)
    engine = str(getattr(client.scheduler, 'address', scheduler))
    try:
        results, failures = _run_dask(client, fn, arglists, retries, collect,
                                      progress, key)
    finally:
        if isinstance(scheduler, str):
            client.close()
    return TaskResults(list(results), _in_order(failures), engine)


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
