# scenarios.py - the named scenarios: faults, disturbance and noise for any model
r"""The named scenarios (:data:`SCENARIOS`): fault, disturbance and noise of
``case1``, ``case2``, ``case2-disturbed`` and ``nofault`` for any model.

:func:`scenario_faults` gives one profile per fault channel (the paper's
case on channel 0, the same case staggered by
:data:`SCENARIO_CHANNEL_STAGGER` s on the others);
:func:`disturbance_direction`, :func:`output_ranges` and
:func:`scenario_noise_std` size the ``case2-disturbed`` load disturbance and
measurement noise from the model; :func:`scenario_exogenous` returns the
three together, ready for
:func:`~ncsftc_control.blocks.faults.create_fault_iosystem`.
:func:`check_scenario` and :func:`check_scenarios` are the one check of
scenario names.  The profiles, disturbance and noise themselves live in
:mod:`ncsftc_control.blocks.faults`.
"""

import numpy as np
from control.exception import ControlArgument

from .._batching import lit
from .._validation import as_scalar, as_vector
from ..defaults import DEFAULT_H
from .faults import (
    FaultProfile,
    GaussianNoise,
    SinusoidalDisturbance,
    case1,
    case2,
    no_fault,
)

__all__ = ['SCENARIOS', 'SCENARIO_CHANNEL_STAGGER', 'SCENARIO_DISTURBANCE',
           'SCENARIO_NOISE_RELATIVE_STD', 'check_scenario', 'check_scenarios',
           'scenario_faults', 'disturbance_direction', 'output_ranges',
           'scenario_noise_std', 'scenario_exogenous']

#: Scenario names accepted by the command line and :func:`scenario_exogenous`.
SCENARIOS = ('case1', 'case2', 'case2-disturbed', 'nofault')

#: Delay (s) between the fault onsets of consecutive channels in the named
#: scenarios: channel ``j`` changes ``j * SCENARIO_CHANNEL_STAGGER`` s after
#: channel 0, so every change belongs to one channel.
SCENARIO_CHANNEL_STAGGER = 5.0

#: Amplitudes and angular frequencies (rad/s) of the three sinusoids of the
#: ``case2-disturbed`` load disturbance.
SCENARIO_DISTURBANCE = {'amplitudes': (0.02, 0.01, 0.005),
                        'omegas': (0.7, 2.3, 6.1)}

#: Standard deviation of the ``case2-disturbed`` measurement noise relative
#: to each output's range (see :func:`output_ranges`).
SCENARIO_NOISE_RELATIVE_STD = 5e-4


def check_scenario(scenario, name='scenario'):
    """Return `scenario` if it names a scenario of :data:`SCENARIOS`.

    The one check of scenario names: every function taking a scenario name
    calls it, so the message is the same everywhere.

    Parameters
    ----------
    scenario : str
        The value to check.
    name : str, optional
        Argument name used in the message (e.g. ``'scenarios[2]'``).

    Returns
    -------
    str
        `scenario` itself.

    Raises
    ------
    TypeError
        If `scenario` is not a str.
    ValueError
        If it is not a scenario name.
    """
    if not isinstance(scenario, str):
        raise ControlArgument(
            f"{name} must be a scenario name, one of {list(SCENARIOS)}; "
            f"received {scenario!r} ({type(scenario).__name__})")
    if scenario not in SCENARIOS:
        raise ValueError(f"{name} must be one of {list(SCENARIOS)}; received "
                         f"{scenario!r}")
    return scenario


def check_scenarios(scenarios, name='scenarios'):
    """Return `scenarios` as a tuple after :func:`check_scenario` of each entry.

    Parameters
    ----------
    scenarios : sequence of str
        The values to check.
    name : str, optional
        Argument name; entries are reported as ``name[k]``.

    Returns
    -------
    tuple of str
        The scenario names, in order.
    """
    if isinstance(scenarios, str) or not hasattr(scenarios, '__iter__'):
        raise ControlArgument(
            f"{name} must be a sequence of scenario names; received "
            f"{scenarios!r} ({type(scenarios).__name__})")
    return tuple(check_scenario(sc, f"{name}[{k}]")
                 for k, sc in enumerate(scenarios))


class _Delayed(FaultProfile):
    """``profile(t - delay)``: a profile whose every change comes `delay` s later."""

    def __init__(self, profile, delay):
        self.profile = profile
        self.delay = as_scalar(delay, 'delay', nonnegative=True)
        self.change_times = tuple(c + self.delay for c in profile.change_times)

    def __call__(self, t):
        """See :meth:`FaultProfile.__call__`."""
        return self.profile(np.asarray(t, dtype=float) - self.delay)

    def at(self, t):
        """See :meth:`FaultProfile.at`."""
        return self.profile.at(t - self.delay)

    def _source(self, t):
        # the compiled form: the profile's, at the delayed time
        return self.profile._source(f'({t} - {lit(self.delay)})')

    def __repr__(self):
        return f"({self.profile!r}) delayed {self.delay:g} s"


def scenario_faults(model, scenario):
    """The fault profiles of a named scenario, one per fault channel.

    Channel ``j`` carries the scenario's profile (:func:`case1`,
    :func:`case2`, or :func:`no_fault`) with its onsets delayed by
    ``j *`` :data:`SCENARIO_CHANNEL_STAGGER` s: Case 1 on channel ``j`` is
    0.5 from ``20 + 5 j`` s and 1.5 from ``50 + 5 j`` s.  Channel 0 is the
    paper's case itself.

    Parameters
    ----------
    model : NCSModel
        The plant.
    scenario : str
        One of :data:`SCENARIOS`.

    Returns
    -------
    list of FaultProfile
        ``model.l`` profiles.
    """
    check_scenario(scenario)
    base = {'case1': case1, 'case2': case2, 'case2-disturbed': case2,
            'nofault': no_fault}[scenario]
    return [base() if j == 0 else _Delayed(base(), j * SCENARIO_CHANNEL_STAGGER)
            for j in range(model.l)]


def disturbance_direction(model):
    r"""Unit direction of the scenario's load disturbance, outside span(E).

    A disturbance along a direction of :math:`\operatorname{span}(E)` is
    indistinguishable from a fault.  The direction is chosen from the model:

    1. the last state equation that no fault enters (a zero row of ``E``):
       the unit vector :math:`e_k` of the largest such ``k`` (a load on
       that state's equation);
    2. otherwise the last unit vector :math:`e_k` not in span(E), projected
       onto the orthogonal complement of span(E) and normalised.

    Parameters
    ----------
    model : NCSModel
        The plant.

    Returns
    -------
    ndarray, shape (n,)
        Unit vector, orthogonal to span(E).

    Raises
    ------
    ValueError
        If span(E) is the whole state space (``rank E = n``): every
        disturbance is then a fault direction.
    """
    E = np.asarray(model.E, dtype=float)
    n = E.shape[0]
    scale = max(1.0, float(np.abs(E).max()))
    free = [k for k in range(n) if not np.any(E[k] != 0)]
    if free:
        d = np.zeros(n)
        d[free[-1]] = 1.0
        return d
    proj = np.eye(n) - E @ np.linalg.pinv(E)
    for k in range(n - 1, -1, -1):
        d = proj[:, k]
        if np.linalg.norm(d) > 1e-9 * scale:
            return d / np.linalg.norm(d)
    raise ValueError(
        f"model.E spans the whole state space (rank {n} = n): no disturbance "
        "direction lies outside span(E), so case2-disturbed has no "
        "disturbance that is not a fault; use case2 with a disturbance= of "
        "your own")


def output_ranges(model):
    r"""Range of each output over the unit box of states: ``sum_k |C[i, k]|``.

    The largest :math:`|y_i|` when every state ranges over ``[-1, 1]``; the
    scale of the named scenarios' measurement noise.

    Parameters
    ----------
    model : NCSModel
        The plant.

    Returns
    -------
    ndarray, shape (p,)
        One range per output.
    """
    return np.sum(np.abs(np.asarray(model.C, dtype=float)), axis=1)


def scenario_noise_std(model):
    """Standard deviation of the ``case2-disturbed`` measurement noise, per output.

    A model that knows its sensors declares it as the attribute
    ``sensor_noise_std`` (shape (p,)).  Otherwise
    :data:`SCENARIO_NOISE_RELATIVE_STD` times :func:`output_ranges`.

    Parameters
    ----------
    model : NCSModel
        The plant.

    Returns
    -------
    ndarray, shape (p,)
        One standard deviation per output.
    """
    declared = getattr(model, 'sensor_noise_std', None)
    if declared is not None:
        std = as_vector(declared, 'model.sensor_noise_std', model.p)
        if np.any(std < 0):
            raise ValueError(f"model.sensor_noise_std must be >= 0; received "
                             f"{std}")
        return std
    return SCENARIO_NOISE_RELATIVE_STD * output_ranges(model)


def scenario_exogenous(model, scenario, seed=0):
    r"""Fault, disturbance and noise of a named scenario, for any model.

    * ``case1``, ``case2``, ``nofault``: the faults of
      :func:`scenario_faults` on every channel (channel ``j`` staggered by
      ``5 j`` s), no disturbance, no noise.
    * ``case2-disturbed`` (the paper's Figure 3, which does not say which
      disturbance it used): Case 2 plus

      - a load disturbance along :func:`disturbance_direction` (outside
        span(E), so a disturbance and not a fault):
        :math:`0.02 (\sin(0.7 t + \phi_1) + 0.5 \sin(2.3 t + \phi_2) +
        0.25 \sin(6.1 t + \phi_3))` with seeded phases
        (:data:`SCENARIO_DISTURBANCE`); a model whose ``E`` has rank ``n``
        has no such direction and raises ``ValueError``;
      - measurement noise of standard deviation :func:`scenario_noise_std`
        (the model's ``sensor_noise_std`` if it declares one, otherwise
        5e-4 times each output's range), a new sample every
        :data:`~ncsftc_control.defaults.DEFAULT_H` s.

    Parameters
    ----------
    model : NCSModel
        The plant.
    scenario : str
        One of :data:`SCENARIOS`.
    seed : int, optional
        Seed of the disturbance phases and noise samples.

    Returns
    -------
    dict
        Keys ``fault`` (list of ``model.l`` profiles), ``disturbance`` and
        ``noise`` (None unless ``case2-disturbed``).

    """
    check_scenario(scenario)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    out = {'fault': scenario_faults(model, scenario), 'disturbance': None,
           'noise': None}
    if scenario == 'case2-disturbed':
        Ed = disturbance_direction(model).reshape(-1, 1)
        out['disturbance'] = SinusoidalDisturbance(
            Ed, SCENARIO_DISTURBANCE['amplitudes'],
            SCENARIO_DISTURBANCE['omegas'], seed=seed)
        out['noise'] = GaussianNoise(scenario_noise_std(model), DEFAULT_H,
                                     seed=seed)
    return out
