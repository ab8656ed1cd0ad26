# _common.py - what every command of the ncsftc command line shares
"""Shared parts of the commands: usage errors, argument types, path checks, gains.

A usage error is raised as :class:`_UsageError` anywhere in a command and
printed by :func:`~ncsftc_control.cli.main` as one line with exit status 2.
"""

import argparse
import inspect
import json
import os
import re
import sys

import numpy as np

from .._outputs import StagedOutputs as _Outputs
from .._validation import multiple_of
from ..analysis.netdesign import design_from_dict
from ..design.lmi_loop import default_gains
from ..loop.tasks import connect_scheduler
from ..robot import single_link_robot

__all__ = []


class _UsageError(Exception):
    """A usage error: printed as one line, exit status 2."""


def _usage_error(command, message):
    print(f"ncsftc {command}: error: {_one_line(message)}", file=sys.stderr)
    return 2


def _one_line(message):
    return ' '.join(str(message).split())


def _check_file(path, option, *, created=()):
    """Raise _UsageError unless `path` can be written as a file.

    Its folder must exist and be writable (it is not created), unless it is
    one of the folders in `created` (an --out folder the command creates).
    """
    if path is None:
        return
    if os.path.isdir(path):
        raise _UsageError(f"argument {option}: expected a file path; received the "
                     f"folder {path!r}")
    folder = os.path.dirname(os.path.abspath(path))
    if folder in [os.path.abspath(c) for c in created if c]:
        return
    if not os.path.isdir(folder):
        raise _UsageError(f"argument {option}: expected a file in an existing "
                     f"folder (folders of files are not created); received "
                     f"{path!r}")
    if not os.access(folder, os.W_OK):
        raise _UsageError(f"argument {option}: expected a file in a writable "
                     f"folder; received {path!r}")


def _check_folder(path, option):
    """Raise _UsageError unless `path` is a writable folder or can be created in one."""
    if path is None:
        return
    out = os.path.abspath(path)
    if os.path.exists(out) and not os.path.isdir(out):
        raise _UsageError(f"argument {option}: expected a folder; received the file "
                     f"{path!r}")
    target = out if os.path.isdir(out) else os.path.dirname(out)
    if not os.path.isdir(target) or not os.access(target, os.W_OK):
        raise _UsageError(f"argument {option}: expected a folder that exists or can "
                     f"be created in an existing, writable folder; received "
                     f"{path!r}")


def _json_path_problem(path, option='--json'):
    """None if `path` can be written as a file, else the one-line reason."""
    try:
        _check_file(path, option)
    except _UsageError as exc:
        return str(exc)
    return None


def _write_json(path, data):
    # Serialise first, then a temporary file renamed into place.
    with _Outputs() as out:
        out.json(path, data)


#: Schemes of dask.distributed addresses accepted by ``--scheduler``.
_SCHEMES = ('tcp', 'tls', 'ws', 'wss', 'ucx')


def _scheduler_address(text):
    """The argparse type of ``--scheduler``: ``[scheme://]host:port``."""
    m = re.fullmatch(r'(?:([a-z]+)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+)'
                     r':([0-9]{1,5})', text.strip())
    if not m or (m.group(1) and m.group(1) not in _SCHEMES) \
            or not 0 < int(m.group(3)) < 65536:
        raise argparse.ArgumentTypeError(
            "expected a dask scheduler address [scheme://]host:port with "
            f"scheme one of {', '.join(_SCHEMES)} and port 1-65535 (e.g. "
            f"tcp://127.0.0.1:8786); received {text!r}")
    return text.strip()


def _connect(command, address):
    """A client of the scheduler `address` (None: in-process), or _UsageError."""
    if address is None:
        return None
    try:
        return connect_scheduler(address, timeout=5.0)
    except (ConnectionError, OSError, TimeoutError) as exc:
        raise _UsageError(f"argument --scheduler: {exc}") from None


def _close(client):
    if client is not None:
        client.close(timeout=2)


def _check_timebase(dt, tau1, duration, network=None, *, step=0.01):
    """Raise _UsageError unless the loop can run: dt divides tau1, h and duration."""
    if dt:
        try:
            multiple_of(tau1, dt, 'tau1', 'dt')
        except ValueError:
            raise _UsageError(f"argument --dt: expected a sample time that divides "
                         f"the learning period --tau1={tau1:g} (tau1/dt an "
                         f"integer); received {dt:g}") from None
        h = getattr(network, 'h', None)
        if h is not None:
            try:
                multiple_of(h, dt, 'h', 'dt')
            except ValueError:
                raise _UsageError(f"argument --dt: expected a sample time that "
                             f"divides the channel's period h={h:g}; received "
                             f"{dt:g}") from None
    base = dt if dt else step
    try:
        multiple_of(duration, base, 'duration', 'dt')
    except ValueError:
        raise _UsageError(f"argument --duration: expected a multiple of "
                     f"{'--dt' if dt else 'the output step'}={base:g}; "
                     f"received {duration:g}") from None


def _loop_gains(args, model, gains):
    """The gains of the run: --gains, or the default design for --tau1."""
    tau1 = getattr(args, 'tau1', None)
    if gains is not None:
        if tau1 is not None and not np.isclose(tau1, gains.tau1):
            raise _UsageError(f"argument --tau1: the design in --gains has "
                         f"tau1={gains.tau1:g}; received {tau1:g} (omit "
                         "--tau1 or design for it)")
        return gains
    return default_gains(model) if tau1 is None else default_gains(model, tau1)


def _model_and_gains(args):
    """The robot and the gains of ``--gains FILE`` (None: default), or a str error."""
    model = single_link_robot()
    if not getattr(args, 'gains', None):
        return model, None
    loaded = _load_design(args.gains, model)
    if isinstance(loaded, str):
        return loaded
    gains, model = loaded
    return model, gains


def _load_design(path, model):
    """(gains, model) from a design JSON (``ncsftc design --json``), or a str error."""
    try:
        with open(path, encoding='utf-8') as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        return f"argument --gains: cannot read a design JSON from {path!r} ({exc})"
    try:
        return design_from_dict(data, model)
    except (ValueError, TypeError) as exc:
        return f"argument --gains: {path!r} is not a design for this model: {exc}"


def _positive_float(text):
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive number; received {text!r}") from None
    if not np.isfinite(val) or val <= 0:
        raise argparse.ArgumentTypeError(
            f"expected a positive number; received {text!r}")
    return val


def _sample_time(text):
    try:
        val = float(text)
    except ValueError:
        val = None
    if val is None or not np.isfinite(val) or val < 0:
        raise argparse.ArgumentTypeError(
            "expected 0 (continuous time) or a positive sample time; "
            f"received {text!r}")
    return val


def _nonneg_int(text):
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer; received {text!r}") from None
    if val < 0:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer; received {text!r}")
    return val


def _positive_int(text):
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer; received {text!r}") from None
    if val <= 0:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer; received {text!r}")
    return val


def _default_tau1():
    return inspect.signature(default_gains).parameters['tau1'].default


def _tau1_of(args, gains):
    if getattr(args, 'tau1', None) is not None:
        return args.tau1
    return gains.tau1 if gains is not None else _default_tau1()


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser with one-line usage errors (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see "
                     f"{self.prog} --help)\n")

