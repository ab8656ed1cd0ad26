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
"""

import sys

from .._outputs import StagedOutputs as _Outputs  # noqa: F401 - the old path
from ._common import _usage_error, _UsageError, _write_json  # noqa: F401
from ._parser import build_parser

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
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except _UsageError as exc:
        return _usage_error(args.command, exc)
    except (ValueError, TypeError) as exc:
        # an argument the library refused: one line, no traceback
        return _usage_error(args.command, exc)


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
