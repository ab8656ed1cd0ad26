# _runchecks.py - checks of a continuous run before it starts: size and stiffness
"""What :func:`~ncsftc_control.loop.simulation.simulate` checks before a run.

:func:`check_size` refuses a run whose outputs or exogenous jumps would not
fit in memory and announces a long one (:mod:`~ncsftc_control._resources`);
:func:`stiff` is the stiffness test that makes ``'Radau'`` the default
solver of a stiff loop; :func:`warn_gain_params` checks the gains given at
run time (``params``) as :func:`~ncsftc_control.design.checks.warn_extreme_gains`
checks those a loop is built with.
"""

import warnings

import numpy as np

from .. import _compat
from .._integrate import STIFF_RHO, spectral_radius
from .._resources import array_bytes, continuous_seconds, require_memory, warn_long
from ..blocks.faults import fault_change_times
from ..design.checks import GAIN_NORM_BOUND
from ..errors import ExtremeGainWarning, SimulationDivergedError

__all__ = []


def check_size(sys, T, breaks):
    """Refuse a run whose outputs or exogenous jumps do not fit in memory; warn if it is long.

    The jumps (fault changes, noise samples) are counted, not built.

    Parameters
    ----------
    sys : control.InputOutputSystem
        The loop.
    T : ndarray
        Its time vector.
    breaks : array_like or False
        As :func:`~ncsftc_control.loop.simulation.simulate` takes it.

    Raises
    ------
    ResourceLimitError
        If the run does not fit.
    """
    jumps = 0.0
    if sys.isctime() and breaks is not False:
        for blk in getattr(sys, 'syslist', [sys]):
            jumps += len(fault_change_times(getattr(blk, 'fault_profiles', [])
                                            or []))
            period = getattr(getattr(blk, 'noise', None), 'period', None)
            if period:
                jumps += (T[-1] - max(T[0], 0.0)) / period + 1
    rows = sys.noutputs + sys.nstates + sys.ninputs
    knobs = (f"T from {T[0]:g} to {T[-1]:g} s ({T.size} samples, {jumps:.3g} "
             "exogenous jumps to integrate between)")
    require_memory(array_bytes((3, rows, T.size), (4, int(jumps))), 'simulate',
                   knobs)
    warn_long(continuous_seconds(T.size, jumps + 1), 'simulate', knobs,
              stacklevel=6)


def stiff(sys, t0, X0, u0, params):
    """Whether the loop is stiff at its initial state (Jacobian radius over ``STIFF_RHO``).

    Parameters
    ----------
    sys : control.InputOutputSystem
        The loop (its parameters are set to `params`).
    t0 : float
        Start time.
    X0, u0 : ndarray
        Initial state and input.
    params : dict
        Run-time parameters.

    Returns
    -------
    bool
        False also when the initial state is already beyond the divergence
        bound (the run reports that).
    """
    _compat.update_params(sys, params)
    f = _compat.rhs(sys)
    try:
        return spectral_radius(lambda t, x: f(t, x, u0), t0, X0) > STIFF_RHO
    except SimulationDivergedError:
        return False                # the run reports it


#: The run-time parameters that are loop gains, with the gain they replace
#: (the norms :func:`~ncsftc_control.design.checks.extreme_gain_report` bounds).
GAIN_PARAMS = {'obs_L': 'L', 'aobs_L': 'L', 'ftc_L2': 'L2', 'ftc_L3': 'L3',
               'pi_Kp': 'L2', 'pi_L3': 'L3'}


def warn_gain_params(params, stacklevel=4):
    """Warn (:class:`~ncsftc_control.errors.ExtremeGainWarning`) for a run-time gain over the bound.

    Parameters
    ----------
    params : dict
        Checked run-time parameters.
    stacklevel : int, optional
        Passed to :func:`warnings.warn`.

    Returns
    -------
    list of str
        The findings (warned when not empty).
    """
    found = []
    for key, name in GAIN_PARAMS.items():
        if key in (params or {}):
            with np.errstate(all='ignore'):
                norm = float(np.linalg.norm(np.asarray(params[key], dtype=float), 2))
            if not norm <= GAIN_NORM_BOUND:
                found.append(f"params[{key!r}] ({name}): |{name}| = {norm:.3g} "
                             f"exceeds the gain bound {GAIN_NORM_BOUND:.3g}")
    if found:
        warnings.warn("extreme gains: " + "; ".join(found) + "; the loop may "
                      "diverge or amplify noise and model error as much",
                      ExtremeGainWarning, stacklevel=stacklevel)
    return found
