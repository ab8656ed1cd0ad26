# _studyplan.py - the memory and time plan of a Monte Carlo study
"""Chunk size, memory check and time estimate of a Monte Carlo study.

What :func:`~ncsftc_control.loop.montecarlo.run_monte_carlo` plans before
any run.  The study keeps every run's metrics row and bands (and `store`'s signals)
in this process, and each running chunk holds its own batch
(:func:`~ncsftc_control.loop.batch.batch_memory`).  With the default chunk
size, a chunk whose working memory does not fit (times the local
processes running at once) is halved until it does; what the study keeps
must fit as it is, or it is refused
(:func:`~ncsftc_control._resources.require_memory`).
"""

from .._resources import (
    MEMORY_FRACTION,
    available_memory,
    batch_seconds,
    require_memory,
    warn_long,
)
from .._validation import as_scalar
from .batch import batch_memory
from .tasks import default_chunk_size, local_jobs

__all__ = []


def plan_study(cases, runs, duration, dt, store, keep_every, chunk_size,
               workers, scheduler):
    """Return the chunk size of a study after checking its memory and estimating its time.

    Parameters
    ----------
    cases : list of Case
        The study's cases (their models).
    runs : int
        Runs per case.
    duration, dt : float
        Run length and step (s).
    store : tuple of str or None
        Stored signals.
    keep_every : int
        Decimation of the bands.
    chunk_size : int or None
        Runs per chunk (None: the default, which may be halved to fit).
    workers, scheduler : optional
        As :func:`~ncsftc_control.loop.montecarlo.run_monte_carlo` takes them.

    Returns
    -------
    int
        The chunk size.

    Raises
    ------
    ValueError
        If `chunk_size` is not a positive integer or None.
    ResourceLimitError
        If the study does not fit in the available memory.
    """
    store = tuple(store or ())
    steps = int(round(duration / dt)) + 1
    auto = chunk_size is None
    chunk = default_chunk_size(runs) if auto else as_scalar(
        chunk_size, 'chunk_size', integer=True, positive=True)
    avail = available_memory()
    while True:
        ntasks = len(cases) * -(-runs // chunk)
        jobs = local_jobs(workers, scheduler, ntasks) or 1
        kept = sum(batch_memory(c.model, runs, steps, store, keep_every,
                                True, chunk)[0] for c in cases)
        working = jobs * max(sum(batch_memory(c.model, chunk, steps, store,
                                              keep_every, True, chunk))
                             for c in cases)
        # halving helps only when what the study keeps fits by itself
        if not (auto and chunk > 1 and avail is not None
                and kept < MEMORY_FRACTION * avail < kept + working):
            break
        chunk //= 2
    knobs = (f"runs={runs} per case ({len(cases)} cases), duration={duration!r}, "
             f"store={store!r}, keep_every={keep_every}, chunk_size={chunk}")
    require_memory(kept + working, 'run_monte_carlo', knobs)
    warn_long(batch_seconds(runs, steps, chunk) * len(cases), 'run_monte_carlo',
              knobs, stacklevel=4)
    return chunk
