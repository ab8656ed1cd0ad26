# _resources.py - memory and time estimates of runs, batches and studies
r"""Memory and time estimates, checked before any run, batch or study.

Every function that allocates in proportion to its arguments
(:func:`~ncsftc_control.loop.simulation.simulate`,
:func:`~ncsftc_control.loop.batch.simulate_batch`,
:func:`~ncsftc_control.loop.montecarlo.run_monte_carlo`, the diagnosis study
and calibration) computes the bytes it will hold with :func:`array_bytes`
and passes them to :func:`require_memory` before it allocates: work that
does not fit in :data:`MEMORY_FRACTION` of :func:`available_memory` is
refused with a :class:`ResourceLimitError` naming the arguments that set
the size and both numbers.  The time estimates (:func:`batch_seconds`,
:func:`continuous_seconds`) are orders of magnitude from the cost constants
below (measured CPU times, listed in the documentation's simulation
page); an estimate over
:data:`LONG_RUN_SECONDS` is reported by :func:`warn_long` as a
:class:`LongRunWarning` before the work starts.
"""

import math
import os
import warnings

__all__ = []

#: Bytes of one stored number (float64).
VALUE_BYTES = 8

#: Share of the available memory a call may plan to use; the rest is left
#: to the interpreter, the other processes and numpy's temporaries.
MEMORY_FRACTION = 0.8

#: Bytes one run's metrics record takes in memory (a dict of about twenty
#: floats and lists: 5.4 kB measured with tracemalloc on a 2-output robot
#: batch of 512 runs), rounded up.
RUN_RECORD_BYTES = 6000

#: CPU seconds of one step of a batch chunk, whatever its width (the numpy
#: engine's per-step overhead: 2.7e-4 s measured for a 1-run chunk).
STEP_SECONDS = 2.5e-4

#: CPU seconds per run and step of a batch chunk (7.5e-7 s measured for
#: 256-run chunks of the robot's loop), rounded up.
RUN_STEP_SECONDS = 1e-6

#: CPU seconds of one continuous-time output sample (2.6e-4 s measured,
#: robot loop without noise) and of one integration piece between two
#: exogenous jumps (1.1e-2 s measured with a noise sample every 0.01 s).
SAMPLE_SECONDS = 2.5e-4
PIECE_SECONDS = 1e-2

#: Estimated seconds above which :func:`warn_long` warns.
LONG_RUN_SECONDS = 60.0


class ResourceLimitError(MemoryError, ValueError):
    """A call would need more memory than is available.

    A :class:`MemoryError` raised *before* any allocation, and a
    :class:`ValueError` (an argument sets the size): its message names the
    arguments, the estimate and the available memory.
    """


class LongRunWarning(UserWarning):
    """The estimated run time of a call exceeds :data:`LONG_RUN_SECONDS`."""


def available_memory():
    """Return the bytes of memory available to this process, or None if unknown.

    ``MemAvailable`` of ``/proc/meminfo`` (Linux), else the available
    physical pages of :func:`os.sysconf`; the smaller of that and the room
    left under a cgroup (v2) limit when there is one.

    Returns
    -------
    int or None
        Bytes.
    """
    avail = None
    try:
        with open('/proc/meminfo') as fh:
            for line in fh:
                if line.startswith('MemAvailable:'):
                    avail = int(line.split()[1]) * 1024
                    break
    except (OSError, ValueError, IndexError):
        avail = None
    if avail is None:
        try:
            avail = os.sysconf('SC_AVPHYS_PAGES') * os.sysconf('SC_PAGE_SIZE')
        except (AttributeError, OSError, ValueError):
            avail = None
    try:
        with open('/sys/fs/cgroup/memory.max') as fh:
            limit = fh.read().strip()
        with open('/sys/fs/cgroup/memory.current') as fh:
            used = int(fh.read().strip())
        if limit != 'max':
            room = max(int(limit) - used, 0)
            avail = room if avail is None else min(avail, room)
    except (OSError, ValueError):
        pass
    return avail


def format_bytes(n):
    """Return `n` bytes as a short text (``'1.5 GiB'``).

    Parameters
    ----------
    n : float
        Bytes, >= 0 (may be inf).

    Returns
    -------
    str
        With the binary unit that keeps the number under 1024.
    """
    if not math.isfinite(n):
        return f'{n} B'
    for unit in ('B', 'KiB', 'MiB', 'GiB', 'TiB', 'PiB'):
        if n < 1024 or unit == 'PiB':
            return f'{n:.0f} {unit}' if unit == 'B' else f'{n:.3g} {unit}'
        n /= 1024
    return f'{n:.3g} EiB'       # pragma: no cover - the loop returns


def array_bytes(*shapes):
    """Return the bytes of float64 arrays of the given shapes.

    Parameters
    ----------
    *shapes : tuple of int
        One shape per array; the sizes may exceed what numpy can allocate
        (the product is exact).

    Returns
    -------
    int
        Total bytes.
    """
    return sum(math.prod(int(s) for s in shape) for shape in shapes) * VALUE_BYTES


def batch_bytes(sizes, runs, steps, store, bands, chunk, block, final=None):
    """Bytes a sampled batch keeps, and bytes one of its chunks uses while it runs.

    Kept: the time vector, the stored signals (runs, rows, steps), the
    decimated bands, six per-run arrays and, with metrics,
    :data:`RUN_RECORD_BYTES` per run.  Working: two blocks of `block` samples
    of every signal of the chunk, one row of `steps` per run of the chunk
    (the per-run signals), and with metrics the final-window ring of the
    fault estimates and three index arrays of `steps`.

    Parameters
    ----------
    sizes : dict
        Rows of each signal name.
    runs, steps, chunk, block : int
        Runs, samples per run, runs per chunk, samples per block.
    store : tuple of str
        Names of the stored signals.
    bands : int or None
        Decimation of the stored bands (None: none).
    final : int, optional
        Samples of the final-error window; None: no metrics.

    Returns
    -------
    tuple of int
        ``(kept, working)``.
    """
    rows = sum(sizes[name] for name in store)
    kept = array_bytes((steps,), (runs, rows, steps), (6, runs))
    if bands is not None:
        nb = -(-steps // bands)
        kept += array_bytes((3, nb), (2, runs, nb))
    working = array_bytes((2, block, sum(sizes.values()), chunk), (steps, chunk))
    if final is not None:
        kept += runs * RUN_RECORD_BYTES
        working += array_bytes((final + block, sizes['f'], chunk), (3, steps))
    return kept, working


def require_memory(need, what, knobs):
    """Refuse work whose estimated memory exceeds the available memory.

    Parameters
    ----------
    need : float
        Estimated bytes.
    what : str
        The work (``'simulate_batch'``), the start of the message.
    knobs : str
        The arguments that set the size, as the message names them
        (``"runs=1000000, duration=100.0, store=('y', 'fhat', 'u')"``).

    Raises
    ------
    ResourceLimitError
        If `need` exceeds :data:`MEMORY_FRACTION` of
        :func:`available_memory` (nothing is checked when that is unknown).
    """
    avail = available_memory()
    if avail is None:
        return
    allowed = MEMORY_FRACTION * avail
    if need > allowed:
        raise ResourceLimitError(
            f"{what} would need about {format_bytes(need)} of memory with "
            f"{knobs}, but {format_bytes(allowed)} is available "
            f"({MEMORY_FRACTION:.0%} of {format_bytes(avail)} free): reduce "
            "these arguments or split the work")


def batch_seconds(runs, steps, chunk):
    """Estimated CPU seconds of `runs` sampled runs of `steps` steps in chunks of `chunk`.

    Parameters
    ----------
    runs, steps, chunk : int
        Runs, steps per run, runs per chunk.

    Returns
    -------
    float
        ``chunks * steps * STEP_SECONDS + runs * steps * RUN_STEP_SECONDS``.
    """
    chunks = -(-int(runs) // max(int(chunk), 1))
    return float(steps) * (chunks * STEP_SECONDS + runs * RUN_STEP_SECONDS)


def continuous_seconds(samples, pieces):
    """Estimated CPU seconds of a continuous-time run.

    Parameters
    ----------
    samples : int
        Output samples.
    pieces : int
        Integration pieces (one more than the exogenous jumps).

    Returns
    -------
    float
        ``samples * SAMPLE_SECONDS + pieces * PIECE_SECONDS``.
    """
    return float(samples) * SAMPLE_SECONDS + float(pieces) * PIECE_SECONDS


def warn_long(seconds, what, knobs, stacklevel=3):
    """Warn (:class:`LongRunWarning`) when an estimate exceeds :data:`LONG_RUN_SECONDS`.

    Parameters
    ----------
    seconds : float
        Estimated CPU seconds.
    what, knobs : str
        As in :func:`require_memory`.
    stacklevel : int, optional
        Passed to :func:`warnings.warn`.

    Returns
    -------
    float
        `seconds`.
    """
    if seconds > LONG_RUN_SECONDS:
        warnings.warn(f"{what} with {knobs} is estimated to take about "
                      f"{_duration(seconds)} of CPU time (an order of "
                      "magnitude, from the cost constants of "
                      "ncsftc_control._resources)", LongRunWarning,
                      stacklevel=stacklevel)
    return seconds


def _duration(seconds):
    """Return `seconds` as a short text in s, min, h or days."""
    for unit, size in (('days', 86400.0), ('h', 3600.0), ('min', 60.0)):
        if seconds >= size:
            return f'{seconds / size:.3g} {unit}'
    return f'{seconds:.3g} s'
