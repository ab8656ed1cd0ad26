# _validation.py - argument checking shared by every module
"""Argument checking helpers.

Every public function of the package validates its arguments with these
helpers so that a bad input raises an exception that names the argument, says
what was expected and what was received.
"""

import numbers

import numpy as np
from control.exception import ControlArgument

from ._compat import get_mark, set_mark

__all__ = []


def as_matrix(value, name, shape=None, *, allow_empty=False):
    """Return `value` as a finite 2-D float array, checking its shape.

    `shape` is a tuple whose entries are ints or None (any size).  A 1-D
    input is accepted only when `shape` fixes one of the two sizes to 1.
    """
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ControlArgument(
            f"{name} must be a real matrix; received {type(value).__name__} "
            f"({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1, 1)
    elif arr.ndim == 1:
        if shape is not None and shape[0] == 1:
            arr = arr.reshape(1, -1)
        elif shape is not None and shape[1] == 1:
            arr = arr.reshape(-1, 1)
        else:
            raise ValueError(
                f"{name} must be a 2-D matrix of shape {_fmt(shape)}; "
                f"received a 1-D array of shape {arr.shape}")
    if arr.ndim != 2:
        raise ValueError(
            f"{name} must be a 2-D matrix of shape {_fmt(shape)}; received "
            f"an array with {arr.ndim} dimensions, shape {arr.shape}")
    if shape is not None:
        for k, want in enumerate(shape):
            if want is not None and arr.shape[k] != want:
                raise ValueError(
                    f"{name} must have shape {_fmt(shape)}; received shape "
                    f"{arr.shape}")
    if not allow_empty and arr.size == 0:
        raise ValueError(f"{name} must not be empty; received shape {arr.shape}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must have finite entries; received {arr!r}")
    return arr


def as_vector(value, name, size=None):
    """Return `value` as a finite 1-D float array of length `size`."""
    try:
        arr = np.array(value, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ControlArgument(
            f"{name} must be a real vector; received {type(value).__name__} "
            f"({exc})") from None
    if arr.ndim == 0:
        arr = arr.reshape(1)
    if arr.ndim != 1:
        raise ValueError(
            f"{name} must be a 1-D vector of length {size}; received shape "
            f"{arr.shape}")
    if size is not None and arr.shape[0] != size:
        raise ValueError(
            f"{name} must have length {size}; received length {arr.shape[0]}")
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must have finite entries; received {arr!r}")
    return arr


def as_scalar(value, name, *, positive=False, nonnegative=False,
              integer=False, allow_none=False):
    """Return `value` as a finite float (or int), checking its sign."""
    if value is None and allow_none:
        return None
    if isinstance(value, bool) or not isinstance(value, numbers.Real):
        raise ControlArgument(
            f"{name} must be a real number; received {value!r} "
            f"({type(value).__name__})")
    if not np.isfinite(value):
        raise ValueError(f"{name} must be finite; received {value!r}")
    if positive and not value > 0:
        raise ValueError(f"{name} must be > 0; received {value!r}")
    if nonnegative and not value >= 0:
        raise ValueError(f"{name} must be >= 0; received {value!r}")
    if integer:
        if float(value) != int(value):
            raise ValueError(f"{name} must be an integer; received {value!r}")
        return int(value)
    return float(value)


def as_indices(value, name, size, *, what='output'):
    """Return `value` as a non-empty list of distinct integer indices in ``[0, size)``.

    Floats are refused, also integral ones (``(0.7,)`` would silently be
    output 0); so are bools, strings and a bare integer (a sequence is due).

    Parameters
    ----------
    value : sequence of int
        The indices.
    name : str
        Argument name for the error message.
    size : int
        Number of items indexed (``p`` for outputs).
    what : str, optional
        What is indexed, for the message (default ``'output'``).

    Returns
    -------
    list of int
    """
    expected = f"{name} must list {what} indices in [0, {size})"
    kind = "a non-empty sequence of distinct integers"
    if isinstance(value, (str, bytes, numbers.Number)) or not hasattr(value, '__iter__'):
        raise ControlArgument(f"{expected}; received {value!r} "
                              f"({type(value).__name__}; expected {kind})")
    items = list(value)
    bad = [v for v in items if isinstance(v, (bool, np.bool_))
           or not isinstance(v, numbers.Integral)]
    if bad:
        raise ControlArgument(f"{expected}; received {items!r} ({bad[0]!r} is "
                              f"{type(bad[0]).__name__}; expected {kind})")
    rows = [int(v) for v in items]
    if not rows or any(i < 0 or i >= size for i in rows) or len(set(rows)) < len(rows):
        raise ValueError(f"{expected}; received {value!r} (expected {kind})")
    return rows


def as_later(value, earlier, name, earlier_name):
    """Return `value` (None allowed) as a finite float after `earlier`.

    Parameters
    ----------
    value : float or None
        An end time, such as a fault's ``stop``.
    earlier : float
        The time it must come after.
    name, earlier_name : str
        Argument names for the error message.

    Returns
    -------
    float or None
    """
    value = as_scalar(value, name, allow_none=True)
    if value is not None and not value > earlier:
        raise ValueError(f"{name} must be > {earlier_name}={earlier!r}; "
                         f"received {value!r}")
    return value


def as_reals(value, name):
    """Return `value` as a float array of any shape; strings and other objects are refused.

    Parameters
    ----------
    value : array_like
        Real numbers.
    name : str
        Argument name for the error message.

    Returns
    -------
    ndarray of float
    """
    raw = None if isinstance(value, (str, bytes)) else np.asarray(value)
    if raw is None or raw.dtype.kind not in 'biuf':
        raise ControlArgument(f"{name} must be real numbers; received {value!r} "
                              f"({type(value).__name__})")
    return raw.astype(float)


def as_poles(value, name, size, *, stable=True):
    """Return `value` as `size` finite poles in the open left half-plane (complex array).

    Parameters
    ----------
    value : array_like
        The poles: numbers (real or complex), not strings.
    name : str
        Argument name for the error message.
    size : int or None
        Number of poles due (None: any number, a 1-D list).
    stable : bool, optional
        Require the open left half-plane (default True).

    Returns
    -------
    ndarray of complex, shape (size,)
    """
    raw = np.asarray(value) if not isinstance(value, str) else None
    if raw is None or raw.dtype.kind not in 'biufc':
        raise ControlArgument(f"{name} must be {size or 'a list of'} numbers (real or "
                              f"complex poles); received {value!r} ({type(value).__name__})")
    arr = np.atleast_1d(raw.astype(complex))
    if size is not None and arr.shape != (size,):
        raise ValueError(f"{name} must list {size} poles; received {arr.size}"
                         + ('' if raw.ndim <= 1 else f" (shape {raw.shape})"))
    if not np.all(np.isfinite(arr)):
        raise ValueError(f"{name} must be finite; received {arr}")
    if stable and np.any(arr.real >= 0):
        raise ValueError(f"{name} must lie in the open left half plane; "
                         f"received {arr}")
    return arr


#: Blocks of the package that may take ``dt=None`` (no state: they fit
#: either timebase).  Every block with a state needs ``dt=0`` or ``dt > 0``.
STATIC_BLOCKS = ('ftc', 'fault', 'reference', 'residual')


def check_dt(dt, name="dt", *, block=None):
    """Validate a timebase: 0 (continuous), a sample time > 0, or None.

    Booleans are rejected (python-control reads ``dt=True`` as "sampled,
    unspecified step", which the blocks would have to guess).  ``None``
    (either timebase) is accepted only for a static block: give the name of
    a block with a state as `block` and ``None`` is rejected too.
    """
    if isinstance(dt, (bool, np.bool_)):
        raise ControlArgument(
            f"{name} must be 0 (continuous time) or a sample time > 0; "
            f"received the boolean {dt!r}")
    if dt is None:
        if block is not None:
            raise ValueError(
                f"{name} must be 0 (continuous time) or a sample time > 0 for "
                f"the {block} block, which has a state; dt=None (either "
                "timebase) is accepted only by the static blocks "
                f"({', '.join(STATIC_BLOCKS)}); received dt=None")
        return None
    return as_scalar(dt, name, nonnegative=True)


def check_time_vector(T, name="T", *, dt=None):
    """Return `T` as a float array after checking it is a usable time vector.

    The one check of every simulation entry point: a finite, strictly
    increasing 1-D array with at least two samples; with a sampled system
    (`dt` > 0) evenly spaced with step `dt`, as python-control steps a
    sampled system once per sample.
    """
    try:
        arr = np.asarray(T, dtype=float)
    except (TypeError, ValueError) as exc:
        raise ControlArgument(
            f"{name} must be a 1-D array of times; received "
            f"{type(T).__name__} ({exc})") from None
    if arr.ndim != 1:
        raise ValueError(
            f"{name} must be a 1-D array of times; received shape {arr.shape}")
    if arr.size < 2:
        raise ValueError(
            f"{name} must have at least 2 samples (a start and an end time); "
            f"received {arr.size}")
    if not np.all(np.isfinite(arr)):
        k = int(np.flatnonzero(~np.isfinite(arr))[0])
        raise ValueError(
            f"{name} must have finite entries; received {float(arr[k])!r} at "
            f"index {k}")
    steps = np.diff(arr)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise ValueError(
            f"{name} must be strictly increasing; received {name}[{k}]="
            f"{float(arr[k])!r} followed by {name}[{k + 1}]="
            f"{float(arr[k + 1])!r}")
    if dt is not None and dt is not True and dt > 0:
        tol = 1e-9 * max(1.0, float(np.max(np.abs(arr))))
        bad = np.abs(steps - dt) > tol
        if np.any(bad):
            k = int(np.flatnonzero(bad)[0])
            raise ValueError(
                f"{name} must be evenly spaced with the sampled system's step "
                f"dt={dt!r} (a sampled system advances one sample per step); "
                f"received the step {float(steps[k])!r} between {name}[{k}] and "
                f"{name}[{k + 1}]")
    return arr


def multiple_of(value, base, value_name, base_name, rtol=1e-9):
    """Return the integer ratio value/base, or raise if it is not one."""
    ratio = value / base
    k = int(round(ratio))
    if k < 1 or abs(ratio - k) > rtol * max(1.0, abs(ratio)):
        raise ValueError(
            f"{value_name} must be a positive integer multiple of "
            f"{base_name}={base!r}; received {value_name}={value!r} "
            f"(ratio {ratio:.6g})")
    return k


def signal_labels(value, name, default):
    """Signal labels the python-control way: None, a format string or a list.

    `default` is the list of default labels (its length is the signal
    count).  A string is a format string expanded with ``i = 0, 1, ...``
    (``'y[{i}]'``); a string without a field names a single signal.  A list
    must have one label per signal.
    """
    count = len(default)
    if value is None:
        return list(default)
    if isinstance(value, str):
        if '{' in value:
            try:
                return [value.format(i=i) for i in range(count)]
            except (KeyError, IndexError, ValueError) as exc:
                raise ValueError(
                    f"{name} must be a format string with the field {{i}} "
                    f"(e.g. 'y[{{i}}]'); received {value!r} ({exc!r})") from None
        value = [value]
    if not isinstance(value, (list, tuple)) or not all(
            isinstance(lab, str) for lab in value):
        raise ValueError(
            f"{name} must be a format string such as 'y[{{i}}]' or a list of "
            f"{count} str; received {value!r}")
    if len(value) != count:
        raise ValueError(
            f"{name} must list {count} labels ({', '.join(default)}); "
            f"received {len(value)}: {list(value)}")
    return list(value)


# --- run-time parameters -------------------------------------------------
#
# A block declares the run-time parameters it reads as a schema, key ->
# validator, with ``declare_params``; ``check_params`` validates a parameter
# dict against every block of a system before a simulation starts, with the
# same checks as the construction arguments.  A key no block declares is an
# error when every block of the system declares its parameters (a typo such as
# ``'delay_lamda'`` would otherwise be ignored); a system with a block that
# declares nothing (a user's own ``nlsys``, which may read any key) passes
# such keys through, as python-control does.

def param_scalar(*, positive=False, nonnegative=False):
    """Validator of a real run-time parameter (see :func:`declare_params`)."""
    def check(value, name):
        return as_scalar(value, name, positive=positive,
                         nonnegative=nonnegative)
    return check


def param_matrix(shape):
    """Validator of a matrix run-time parameter of the given shape."""
    def check(value, name):
        return as_matrix(value, name, shape, allow_empty=True)
    return check


def declare_params(sys, schema):
    """Attach the schema (key -> validator) of `sys`'s run-time parameters.

    The block's own default parameters (``sys.params``) are validated now.
    Returns `sys`.
    """
    set_mark(sys, 'param_schema', dict(schema))
    for key, value in sys.params.items():
        if key in schema:
            sys.params[key] = schema[key](value, f"params[{key!r}]")
    return sys


def block_params(schema, defaults, params, block):
    """Defaults updated with a factory's `params`, validated by `schema`.

    Raises for a key the block does not read (naming the keys it reads).
    """
    out = dict(defaults)
    if params is None:
        return out
    if not isinstance(params, dict):
        raise ControlArgument(
            f"params must be a dict of run-time parameters; received "
            f"{type(params).__name__}")
    for key, value in params.items():
        if key not in schema:
            raise ValueError(
                f"params: the {block} block has no run-time parameter "
                f"{key!r}{_suggest(key, schema)}; its parameters are "
                f"{sorted(schema)}")
        out[key] = schema[key](value, f"params[{key!r}]")
    return out


def _leaves(sys, passed):
    # (leaf block, the parameters python-control hands it) for every block,
    # following InterconnectedSystem._update_params.
    syslist = getattr(sys, 'syslist', None)
    if syslist is None:
        yield sys, {**sys.params, **passed}
        return
    for sub in syslist:
        yield from _leaves(sub, {**sub.params, **sys.params, **passed})


def check_params(sys, params, name="params"):
    """Validate run-time `params` for every block of `sys` before a run.

    Each block that declares its parameters (:func:`declare_params`) has the
    values it will read checked by its validators: those given in `params`
    and those it takes from the system's own parameter dicts.  Returns the
    dict (empty for None).
    """
    from control import StateSpace
    if params is None:
        params = {}
    if not isinstance(params, dict):
        raise ControlArgument(
            f"{name} must be a dict of run-time parameters (key -> value); "
            f"received {type(params).__name__}")
    for key in params:
        if not isinstance(key, str):
            raise ControlArgument(
                f"{name} keys must be str; received the key {key!r}")
    known, open_ended = set(), False
    for blk, local in _leaves(sys, params):
        schema = get_mark(blk, 'param_schema')
        if schema is None:
            if isinstance(blk, StateSpace):
                continue
            open_ended = True
            known |= set(blk.params)
            continue
        known |= set(schema)
        for key, check in schema.items():
            if key in local:
                where = (f"{name}[{key!r}]" if key in params
                         else f"the parameter {key!r}")
                check(local[key], f"{where} (block {blk.name!r})")
    unknown = [key for key in params if key not in known]
    if unknown and not open_ended:
        key = unknown[0]
        raise ValueError(
            f"{name} has the key {key!r}, which no block of "
            f"{getattr(sys, 'name', 'the system')!r} reads"
            f"{_suggest(key, known)}; the run-time parameters are "
            f"{sorted(known)}")
    return params


def _suggest(key, choices):
    import difflib
    near = difflib.get_close_matches(key, sorted(choices), n=1)
    return f" (did you mean {near[0]!r}?)" if near else ""


def bind_params(build):
    """Return ``get(params)``: ``build(params)``, recomputed only for a new dict.

    python-control passes a block the same parameter dict on every call of a
    simulation (a fresh one per simulation), so run-time parameters are
    looked up once per simulation instead of once per call.
    """
    cache = [None, None]

    def get(params):
        if params is not cache[0]:
            cache[1] = build(params)
            cache[0] = params
        return cache[1]
    return get


def no_inputs(inputs, block):
    """Raise unless `inputs` is None, 0 or empty (a block without inputs)."""
    empty = inputs is None or (isinstance(inputs, (list, tuple)) and not inputs) \
        or (isinstance(inputs, numbers.Integral) and not isinstance(inputs, bool)
            and inputs == 0)
    if not empty:
        raise ValueError(
            f"inputs must be None or 0: the {block} block has no inputs (its "
            "signals are functions of time); to drive the loop with signals "
            f"of your own use create_ncs_iosystem(..., inputs='{block}'); "
            f"received inputs={inputs!r}")


def reject_kwargs(kwargs):
    """Raise the python-control error for leftover keyword arguments."""
    if kwargs:
        raise TypeError("unrecognized keywords: " + ", ".join(sorted(kwargs)))


def finite_or_none(value):
    """`value` made JSON-safe: non-finite floats become None, containers recursively.

    Dicts keep their keys, lists, tuples and arrays become lists, numpy
    scalars become Python numbers; None, bools, ints and strings are kept.

    Parameters
    ----------
    value : object

    Returns
    -------
    object
    """
    if isinstance(value, dict):
        return {k: finite_or_none(v) for k, v in value.items()}
    if isinstance(value, (list, tuple, np.ndarray)):
        return [finite_or_none(v) for v in value]
    if value is None or isinstance(value, (bool, np.bool_)):
        return None if value is None else bool(value)
    if isinstance(value, numbers.Integral):
        return int(value)
    if isinstance(value, numbers.Real):
        value = float(value)
        return value if np.isfinite(value) else None
    return value


def _fmt(shape):
    if shape is None:
        return "(any, any)"
    return "(" + ", ".join("any" if s is None else str(s) for s in shape) + ")"
