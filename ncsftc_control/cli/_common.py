# _common.py - what every command of the ncsftc command line shares
"""Shared parts of the commands: usage errors, argument types, path checks, gains.

A usage error is raised as :class:`_UsageError` anywhere in a command and
printed by :func:`~ncsftc_control.cli.main` as one line with exit status 2.
"""

import argparse
import importlib
import importlib.util
import inspect
import json
import os
import re
import stat
import sys
from dataclasses import dataclass

import numpy as np

from .._outputs import StagedOutputs as _Outputs
from .._outputs import target_path
from .._validation import multiple_of
from ..analysis.netdesign import design_from_dict
from ..design.lmi_loop import default_gains, design_lmi
from ..design.placement import default_exosystem, regulator_feedforward
from ..loop.tasks import close_client, connect_scheduler
from ..model import NCSModel
from ..robot import single_link_robot
from ..studies.reproduce import PAPER_RMS_WINDOWS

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
    folder = os.path.dirname(target_path(path))      # a link: its target's folder
    if folder in [target_path(c) for c in created if c]:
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


def _check_distinct(*paths):
    """Raise _UsageError if two of the ``(option, path)`` pairs name one file.

    Paths are compared after :func:`os.path.realpath` (symbolic links and
    ``..`` resolved); None paths are skipped.  An input listed with the
    outputs (``--gains``) may not be overwritten by them either.
    """
    seen = {}
    for option, path in paths:
        if path is None or path == '':
            continue
        real = target_path(path)
        if real in seen:
            why = ('the output would overwrite the input' if seen[real] == '--gains'
                   else 'outputs would overwrite each other')
            raise _UsageError(f"argument {option}: expected a path distinct "
                              f"from {seen[real]} ({why}); both name {real!r}")
        seen[real] = option


def _out_files(folder, names):
    """``('--out', FOLDER/name)`` pairs of the files a command writes in --out."""
    if folder is None:
        return []
    return [('--out', os.path.join(folder, name)) for name in names]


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
        close_client(client, timeout=2)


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
    return _default_gains(args, model, tau1)


def _default_gains(args, model, tau1=None):
    """The default LMI design of `model` for its tracked outputs (cached for all)."""
    outputs = _tracked_outputs(args, model)
    if outputs is None:
        return default_gains(model) if tau1 is None else default_gains(model, tau1)
    kw = {} if tau1 is None else {'tau1': tau1}
    return design_lmi(model, outputs=outputs, **kw)


def _model_and_gains(args):
    """The model and the gains of ``--gains FILE`` (None: default), or a str error."""
    model = _base_model(args)
    if getattr(args, 'gains', None) is None:
        return model, None
    loaded = _load_design(args.gains, model, _model_label(args))
    if isinstance(loaded, str):
        return loaded
    gains, model = loaded
    return model, gains


#: Largest JSON file an option reads (bytes); a design file is a few kB.
MAX_INPUT_BYTES = 16 * 2**20

#: Deepest nesting of arrays and objects in a JSON file an option reads (a
#: design file has 6 levels).
MAX_INPUT_DEPTH = 64


def _read_json(path, option):
    """The value of the JSON file `path`, or _UsageError (one line).

    Refused: an empty path, a file that cannot be opened, anything but a
    regular file (a folder, a FIFO, a device such as /dev/zero: opened
    without blocking, checked before reading), a file of more than
    :data:`MAX_INPUT_BYTES` bytes, nesting deeper than
    :data:`MAX_INPUT_DEPTH`, text that is not UTF-8 JSON.
    """
    if not path:
        raise _UsageError(f"argument {option}: expected the path of a JSON "
                          f"file; received {path!r}")
    try:
        fd = os.open(path, os.O_RDONLY | getattr(os, 'O_NONBLOCK', 0))
    except OSError as exc:
        raise _UsageError(f"argument {option}: cannot open {path!r} "
                          f"({exc.strerror or exc})") from None
    info = os.fstat(fd)
    mode = info.st_mode
    if stat.S_ISREG(mode) and info.st_size > MAX_INPUT_BYTES:
        os.close(fd)
        raise _UsageError(f"argument {option}: expected a JSON file of at most "
                          f"{MAX_INPUT_BYTES} bytes; {path!r} has {info.st_size}")
    if not stat.S_ISREG(mode):
        os.close(fd)
        kind = ('a folder' if stat.S_ISDIR(mode) else 'a FIFO'
                if stat.S_ISFIFO(mode) else 'a device or special file')
        raise _UsageError(f"argument {option}: expected a regular JSON "
                          f"file; received {path!r}, {kind}")
    with os.fdopen(fd, 'rb') as fh:
        try:
            raw = fh.read(MAX_INPUT_BYTES + 1)
        except OSError as exc:
            raise _UsageError(f"argument {option}: cannot read {path!r} "
                              f"({exc.strerror or exc})") from None
    if len(raw) > MAX_INPUT_BYTES:
        raise _UsageError(f"argument {option}: expected a JSON file of at most "
                          f"{MAX_INPUT_BYTES} bytes; {path!r} is larger")
    try:
        text = raw.decode('utf-8')
        depth = _json_depth(text)
        if depth > MAX_INPUT_DEPTH:
            raise _UsageError(f"argument {option}: expected JSON nested at most "
                              f"{MAX_INPUT_DEPTH} deep; {path!r} is nested "
                              f"{depth} deep")
        return json.loads(text)
    except ValueError as exc:
        raise _UsageError(f"argument {option}: {path!r} is not JSON "
                          f"({exc})") from None


def _json_depth(text):
    """Deepest nesting of ``[`` and ``{`` in JSON `text` (strings skipped)."""
    bare = re.sub(r'"(?:[^"\\]|\\.)*"', '""', text)
    codes = np.frombuffer(bare.encode('utf-8'), dtype=np.uint8)
    step = (np.isin(codes, (ord('['), ord('{'))).astype(np.int64)
            - np.isin(codes, (ord(']'), ord('}'))))
    return int(np.cumsum(step).max(initial=0))


def _load_design(path, model, label='robot'):
    """(gains, model) from a design JSON (``ncsftc design --json``), or a str error."""
    try:
        data = _read_json(path, '--gains')
    except _UsageError as exc:
        return str(exc)
    try:
        return design_from_dict(data, model)
    except (ValueError, TypeError) as exc:
        return (f"argument --gains: expected a design for the model {label} "
                f"(n={model.n}, m={model.m}, p={model.p}, l={model.l}); "
                f"{path!r} is not one: {exc}")


# ---------------------------------------------------------------------------
# --model MODULE:FUNCTION or FILE.py:FUNCTION

@dataclass(frozen=True)
class _ModelArg:
    """The value of ``--model``: its text and the model its callable returned."""

    spec: str
    model: NCSModel


_MODEL_FORMS = ("MODULE:FUNCTION (an importable module) or FILE.py:FUNCTION "
                "(a Python file)")


def _model_arg(text):
    """The argparse type of ``--model``: resolve, call and check the callable."""
    func = _model_callable(text)
    try:
        model = func()
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - one line, exit 2
        raise argparse.ArgumentTypeError(
            f"expected {text} to return an NCSModel; calling it raised "
            f"{type(exc).__name__}: {_one_line(exc)}") from None
    if not isinstance(model, NCSModel):
        shown = _one_line(repr(model))
        shown = shown if len(shown) <= 60 else shown[:57] + '...'
        raise argparse.ArgumentTypeError(
            f"expected {text} to return an NCSModel; received "
            f"{type(model).__name__} {shown}")
    return _ModelArg(text, model)


def _model_callable(text):
    # MODULE:FUNCTION or FILE.py:FUNCTION -> the callable, or ArgumentTypeError
    where, colon, name = text.strip().rpartition(':')
    if not (where and name):
        why = ('no colon' if not colon else
               'nothing after the colon' if where else 'nothing before the colon')
        raise argparse.ArgumentTypeError(
            f"expected {_MODEL_FORMS}; received {text!r} ({why})")
    is_file = where.endswith('.py') or '/' in where or os.sep in where
    module = _model_file(where, text) if is_file else _model_module(where, text)
    obj = module
    for part in name.split('.'):
        if not hasattr(obj, part):
            raise argparse.ArgumentTypeError(
                f"expected {text} to name a callable in {where}; {where} has "
                f"no attribute {name!r}")
        obj = getattr(obj, part)
    if not callable(obj):
        raise argparse.ArgumentTypeError(
            f"expected {text} to name a callable returning an NCSModel; "
            f"received {type(obj).__name__} {name}")
    return obj


def _model_module(where, text):
    # import MODULE with the current folder first on sys.path (as python -m)
    cwd = os.getcwd()
    added = cwd not in sys.path
    if added:
        sys.path.insert(0, cwd)
    try:
        return importlib.import_module(where)
    except ModuleNotFoundError as exc:
        if exc.name and (where == exc.name or where.startswith(exc.name + '.')):
            raise argparse.ArgumentTypeError(
                f"expected {_MODEL_FORMS}; received {text!r}: no module named "
                f"{exc.name!r} (looked in {cwd} and on sys.path)") from None
        raise _import_failed(text, exc) from None
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - one line, exit 2
        raise _import_failed(text, exc) from None
    finally:
        if added and cwd in sys.path:
            sys.path.remove(cwd)


def _model_file(where, text):
    # load FILE.py (relative to the current folder) as a module of its own
    path = os.path.abspath(where)
    if not os.path.isfile(path):
        raise argparse.ArgumentTypeError(
            f"expected {_MODEL_FORMS}; received {text!r}: no file {where!r}"
            f"{'' if os.path.isabs(where) else f' in {os.getcwd()}'}")
    stem = re.sub(r'\W', '_', os.path.splitext(os.path.basename(path))[0])
    name = f"_ncsftc_model_{stem}_{abs(hash(path)):x}"
    spec = importlib.util.spec_from_file_location(name, path)
    if spec is None or spec.loader is None:
        raise argparse.ArgumentTypeError(
            f"expected {_MODEL_FORMS}; received {text!r}: {where!r} cannot "
            "be loaded as Python source")
    module = importlib.util.module_from_spec(spec)
    sys.modules[name] = module
    try:
        spec.loader.exec_module(module)
    except (Exception, SystemExit) as exc:  # noqa: BLE001 - one line, exit 2
        del sys.modules[name]
        raise _import_failed(text, exc) from None
    return module


def _import_failed(text, exc):
    return argparse.ArgumentTypeError(
        f"expected {text} to be importable; importing it raised "
        f"{type(exc).__name__}: {_one_line(exc)}")


def _base_model(args):
    """The model of ``--model`` (default: the robot)."""
    choice = getattr(args, 'model', None)
    return single_link_robot() if choice is None else choice.model


def _model_label(args):
    """The text of ``--model``, or ``'robot'`` for the default."""
    choice = getattr(args, 'model', None)
    return 'robot' if choice is None else choice.spec


def _rms_windows(args):
    """Tracking-RMS windows: the paper's for the robot, else the model's own.

    A model may declare ``rms_windows`` (a sequence of ``(t0, t1)``); None
    derives them from each run (:func:`~ncsftc_control.loop.default_rms_windows`).
    """
    if getattr(args, 'model', None) is None:
        return PAPER_RMS_WINDOWS
    return getattr(args.model.model, 'rms_windows', None)


def _tracked_outputs(args, model):
    """Outputs the default design tracks: None (all) for the robot.

    A model may declare ``tracked_outputs``; otherwise all its outputs when
    the regulator equations of the default reference have a solution for
    them, else the longest leading set ``[0, ..., k-1]`` that has one (None
    if none has: the design then reports it).
    """
    if getattr(args, 'model', None) is None:
        return None
    declared = getattr(model, 'tracked_outputs', None)
    if declared is not None:
        return list(declared)
    S, Q = default_exosystem(model)
    L2 = np.zeros((model.m, model.n + model.m))
    for k in range(model.p, 0, -1):
        try:
            regulator_feedforward(model, L2, S, Q, outputs=list(range(k)))
        except ValueError:
            continue
        return None if k == model.p else list(range(k))
    return None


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

