# _compat.py - the one place that reaches into the private parts of python-control and scipy
"""Named access to the private internals of python-control and scipy.

The package's engines evaluate python-control systems outside
:func:`control.input_output_response` and step scipy's solvers themselves,
so they need a few things neither library exports.  They are reached only
here, each through a small named function, so that a change in either
library is fixed in one place:

* python-control: a system's right-hand side and output functions
  (``sys._rhs``, ``sys._out``), the parameters it was last given
  (``sys._current_params``), :meth:`sys._update_params`, and
  ``control.nlsys._process_vector_argument`` (its reading of ``X0``);
* scipy: the table of :func:`scipy.integrate.solve_ivp` method names
  (``scipy.integrate._ivp.ivp.METHODS``);
* the package's own marks on python-control systems (attributes named
  ``_ncs_*``: the batch convention of :mod:`~ncsftc_control._batching` and
  the parameter schema of :mod:`~ncsftc_control._validation`).
"""

from control.nlsys import _process_vector_argument
from scipy.integrate._ivp.ivp import METHODS as _IVP_METHODS

__all__ = []

#: Prefix of the attributes the package sets on python-control systems.
MARK_PREFIX = '_ncs_'


def rhs(sys):
    """Return the right-hand side ``f(t, x, u)`` of `sys` (``sys._rhs``).

    The state derivative in continuous time, the next state in sampled time,
    with the system's current parameters.
    """
    return sys._rhs


def out(sys):
    """Return the output function ``g(t, x, u)`` of `sys` (``sys._out``)."""
    return sys._out


def update_params(sys, params):
    """Give `sys` (and, for an interconnection, its blocks) the parameters `params`.

    As :func:`control.input_output_response` does before a run
    (``sys._update_params``).
    """
    sys._update_params(params)


def current_params(sys):
    """Return the parameters `sys` was last given, else its default ``params``."""
    return getattr(sys, '_current_params', sys.params)


def process_vector_argument(arg, name, size):
    """Read a vector argument as python-control does (``X0`` of a response).

    Returns ``(vector, size)`` of ``control.nlsys._process_vector_argument``.
    """
    return _process_vector_argument(arg, name, size)


def ivp_methods():
    """Return the methods of :func:`scipy.integrate.solve_ivp`: name -> solver class."""
    return _IVP_METHODS


def set_mark(sys, name, value):
    """Set the package's mark `name` (stored as ``_ncs_<name>``) on `sys`."""
    setattr(sys, MARK_PREFIX + name, value)


def get_mark(sys, name, default=None):
    """Return the package's mark `name` of `sys`, or `default` if unset."""
    return getattr(sys, MARK_PREFIX + name, default)


def copy_marks(src, dst):
    """Copy every mark of the package from system `src` to system `dst`."""
    for attr, value in vars(src).items():
        if attr.startswith(MARK_PREFIX):
            setattr(dst, attr, value)
    return dst
