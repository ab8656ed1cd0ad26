# _threads.py - one BLAS thread: the limit the analysis and the local studies apply
"""BLAS on one thread, where a second thread costs more than it saves.

The second-moment analysis (its Krylov basis steps were about 8x slower with
two threads) and the local Monte Carlo studies (two worker processes share
the two cores) both limit BLAS to one thread with :func:`one_blas_thread`.
"""

import contextlib

_CONTROLLER = []


def one_blas_thread():
    """Return a context manager limiting BLAS to one thread (a no-op without threadpoolctl).

    The limit applies when the manager is created and ends at its exit.

    Returns
    -------
    contextlib.AbstractContextManager
        The limit (threadpoolctl's limiter, or a null context).
    """
    try:
        from threadpoolctl import ThreadpoolController
    except ImportError:  # pragma: no cover - a declared dependency
        return contextlib.nullcontext()
    if not _CONTROLLER:
        _CONTROLLER.append(ThreadpoolController())
    return _CONTROLLER[0].limit(limits=1, user_api='blas')
