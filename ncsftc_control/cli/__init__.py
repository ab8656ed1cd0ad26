# cli - the ncsftc command line
"""The ``ncsftc`` command line: ``simulate``, ``design``, and the other jobs.

Each subcommand is one ``_cmd_*`` function, registered with its options by
:func:`build_parser` (:mod:`~ncsftc_control.cli._parser`, one small function
per command): ``simulate`` in :mod:`~ncsftc_control.cli._simulate`,
``montecarlo`` in :mod:`~ncsftc_control.cli._montecarlo`, ``design``,
``analyze``, ``diagnose`` and ``reproduce`` in
:mod:`~ncsftc_control.cli._commands`; what they share (argument types, path
checks, usage errors) in :mod:`~ncsftc_control.cli._common`.

Every command checks its arguments and output paths before any work and
answers a bad one with a one-line usage error and exit status 2 (no
traceback).  The folder of an output file must exist (it is not created);
a folder given with ``--out`` is created if missing (its parent must exist);
a path that is a folder where a file is expected is refused.  Outputs are
written to temporary files in their target folders and renamed into place
together at the end, so a failing command leaves none of them and never
truncates an existing file.

``SIGINT`` (Ctrl-C) and ``SIGTERM`` stop any command within seconds: the
worker processes of a local pool are terminated, the tasks of a cluster
cancelled, staged outputs removed and existing outputs left as they were;
the command prints one line and exits with status 130 (``SIGINT``) or 143
(``SIGTERM``).  A file-system failure while reading or writing (a full
disk, a permission denied) is one line with status 1, an unreachable
scheduler or a cluster without workers also.
"""

import contextlib
import signal
import sys
import threading

from .._integrate import SolverFailureError, StepBudgetError
from .._outputs import StagedOutputs as _Outputs  # noqa: F401 - the old path
from ..errors import LMIInfeasibleError, SimulationDivergedError
from ._common import _one_line, _usage_error, _UsageError, _write_json  # noqa: F401
from ._parser import build_parser

#: The package's own run-time failures: one line and status 1 on the command line.
_RUN_FAILURES = (SimulationDivergedError, LMIInfeasibleError, StepBudgetError,
                 SolverFailureError)

__all__ = ['main', 'build_parser']


def main(argv=None):
    """Run the ``ncsftc`` command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.

    """
    received, command = [], 'command'
    try:
        with _stop_on_signals(received):
            parser = build_parser()
            args = parser.parse_args(argv)
            command = args.command
            return _run(args)
    except KeyboardInterrupt:
        signum = received[0] if received else signal.SIGINT
    print(f"ncsftc {command}: interrupted by {signal.Signals(signum).name}; "
          "stopped, partial outputs removed", file=sys.stderr)
    return 128 + int(signum)


def _run(args):
    """Run the command of `args`; its errors as one line (status 2 or 1)."""
    try:
        return args.func(args)
    except _UsageError as exc:
        return _usage_error(args.command, exc)
    except (ValueError, TypeError) as exc:
        # an argument the library refused: one line, no traceback
        return _usage_error(args.command, exc)
    except (OSError, *_RUN_FAILURES) as exc:
        # a full disk, an unreachable scheduler, a diverged or stalled run:
        # one line, outputs discarded
        print(f"ncsftc {args.command}: failed: {_one_line(exc)}",
              file=sys.stderr)
        return 1


#: The signals that stop a command.
_STOP_SIGNALS = (signal.SIGINT, signal.SIGTERM)


@contextlib.contextmanager
def _stop_on_signals(received):
    """SIGINT and SIGTERM raise KeyboardInterrupt (the signal put in `received`).

    A second signal during the clean-up is ignored, so the clean-up (pool
    workers terminated, staging removed) completes.  The previous handlers
    come back at the exit.  Outside the main thread, and for a signal
    already ignored, nothing is changed.
    """
    if threading.current_thread() is not threading.main_thread():
        yield
        return

    def stop(signum, frame):
        for sig in _STOP_SIGNALS:
            signal.signal(sig, signal.SIG_IGN)
        received.append(signum)
        raise KeyboardInterrupt

    # a signal the process was started ignoring (nohup, a background job
    # of a script) stays ignored, as Python itself does for SIGINT
    old = {sig: signal.signal(sig, stop) for sig in _STOP_SIGNALS
           if signal.getsignal(sig) is not signal.SIG_IGN}
    try:
        yield
    finally:
        for sig, handler in old.items():
            # None: a handler not set from Python; the default is the closest
            signal.signal(sig, signal.SIG_DFL if handler is None else handler)


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
