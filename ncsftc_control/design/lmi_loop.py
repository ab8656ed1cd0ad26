# lmi_loop.py - every loop gain by certified LMIs, with defaults chosen from the model
r"""Every loop gain by certified LMIs: :func:`design_lmi`.

Runs the observer design (:mod:`~ncsftc_control.design.lmi_observer`) and the
controller design (:mod:`~ncsftc_control.design.lmi_controller`), checks the
sampled learning loop and the gains
(:mod:`~ncsftc_control.design.checks`), and returns
:class:`~ncsftc_control.design.LoopGains`.

Defaults chosen from the model
------------------------------
Settings left at ``'auto'`` are chosen from the model, and
``info.choices`` reports what was chosen:

* ``observer_region='auto'``: the disk whose eigenvalues span
  :math:`[-f, -\alpha_o]`, :math:`f = \max(10.5, 1.2\lambda,
  1.2 \rho(\bar A_{lin}))` (the network filter's pole :math:`-\lambda` and
  the plant's own poles are in the error dynamics; 10.5 gives the robot's
  disk, center -6 and radius 4.5).
* ``observer_alpha='auto'`` and ``controller_alpha='auto'``: the default
  rates (:data:`OBSERVER_ALPHA`, :data:`CONTROLLER_ALPHA`) when they are
  feasible; otherwise the largest feasible rate, found by bisection on
  :math:`[0, \alpha]` (each trial a certified solve).
* When even the rate 0 is infeasible in the default region, the region is
  dropped (``None``) and the bisection repeated; for the observer, then
  the H-infinity bound is dropped as well (the level is minimised).

Settings given explicitly are used as given, with no fallback.
"""

import warnings
from dataclasses import dataclass, field

import numpy as np

from .._frames import SummaryDisplay, describe_value, frame, summary_items
from .._validation import as_matrix, as_scalar, as_vector, reject_kwargs
from ..errors import LMIInfeasibleError
from ..model import check_model
from .checks import (
    fault_dc_gain,
    learning_loop_decay_rate,
    peak_input_bound,
    warn_extreme_gains,
)
from .gains import LEARNING_PERIOD, LoopGains
from .lmi_controller import (
    CONTROLLER_ALPHA,
    CONTROLLER_GAIN_BOUND,
    CONTROLLER_REGION,
    check_umax,
    design_ftc_controller,
)
from .lmi_observer import OBSERVER_GAIN_BOUND, design_joint_observer, design_lipschitz_observer
from .lmi_solve import LMIInfo, _check_region, _trial_solves

__all__ = ['design_lmi', 'default_gains', 'LMIDesignInfo', 'observer_disk', 'OBSERVER_ALPHA',
           'OBSERVER_HINF_BOUND', 'FASTEST_OBSERVER_RATE', 'BISECTION_STEPS']

#: Observer decay rate (1/s) of :func:`design_lmi` by default.
OBSERVER_ALPHA = 1.5
#: H-infinity bound from :math:`\dot f` to the fault-estimation error of
#: :func:`design_lmi` by default (the gain norm is minimised under it).
OBSERVER_HINF_BOUND = 10.0
#: Smallest fastest rate (1/s) of the ``'auto'`` observer disk.
FASTEST_OBSERVER_RATE = 10.5
#: Bisection steps of an ``'auto'`` decay rate (resolution alpha / 2^6).
BISECTION_STEPS = 6


@dataclass(repr=False)
class LMIDesignInfo(SummaryDisplay):
    """Information of a complete :func:`design_lmi` run.

    Attributes
    ----------
    observer : LMIInfo
        Observer design information.
    controller : LMIInfo
        Controller design information.
    learning_decay_rate : float
        Decay rate of the sampled learning loop (1/s), see
        :func:`~ncsftc_control.design.checks.learning_loop_decay_rate`.
    fault_dc_gain : ndarray
        Steady-state fault-estimate gain :math:`Z_{ss}/f`.
    assumption_41 : bool
        Whether Assumption 4.1 holds for the augmented system.
    choices : dict
        The settings used: ``observer_alpha``, ``observer_region``,
        ``hinf_bound``, ``controller_alpha``, ``controller_region``, and
        ``observer_how`` / ``controller_how`` (``'given'``, ``'default'``,
        ``'bisection'``, ``'bisection, no region'``, ...), ``umax`` and
        ``x0`` (as given, None by default).
    gain_findings : list of str
        Extreme-gain findings (warned), empty when none.
    peak_u : ndarray, shape (m,)
        Guaranteed peak :math:`|u_j|` of the fault-free loop from ``x0``
        (docs/lmi.md): :func:`~ncsftc_control.design.checks.peak_input_bound`,
        and with ``umax`` the smaller of it and the input-magnitude LMI's
        own value (``controller.extra['peak_u']``).  Computed on first
        access and cached (about 0.3 s).

    """

    observer: LMIInfo
    controller: LMIInfo
    learning_decay_rate: float
    fault_dc_gain: np.ndarray
    assumption_41: bool
    choices: dict = field(default_factory=dict)
    gain_findings: list = field(default_factory=list)
    #: The cached peak and the function that computes it on first access.
    _peak_u: object = field(default=None, init=False, repr=False, compare=False)
    _peak_source: object = field(default=None, init=False, repr=False,
                                 compare=False)

    @property
    def peak_u(self):
        """Guaranteed peak :math:`|u_j|` (see the class docstring), cached."""
        if self._peak_u is None and self._peak_source is not None:
            self._peak_u = np.asarray(self._peak_source(), dtype=float)
            self._peak_source = None
        return self._peak_u

    @peak_u.setter
    def peak_u(self, value):
        self._peak_u, self._peak_source = value, None

    def rows(self):
        """One record per part of the design: the observer and the controller.

        Returns
        -------
        list of dict
            ``part``, ``design``, ``how`` (how its rate was chosen, from
            :attr:`choices`), ``solver``, ``status``, ``alpha``,
            ``decay_rate``, ``hinf_level`` and ``solve_time`` of its
            :class:`~ncsftc_control.design.lmi_solve.LMIInfo`.
        """
        out = []
        for part, info in (('observer', self.observer), ('controller', self.controller)):
            out.append({'part': part, 'design': info.design,
                        'how': self.choices.get(f'{part}_how'), 'solver': info.solver,
                        'status': info.status, 'alpha': info.alpha,
                        'decay_rate': info.decay_rate, 'hinf_level': info.hinf_level,
                        'solve_time': info.solve_time})
        return out

    def to_dataframe(self):
        """The observer and controller designs as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`, one row per part.
        """
        return frame(self.rows())

    def _summary(self):
        items = summary_items(self, ('learning_decay_rate', 'fault_dc_gain', 'assumption_41'))
        items += [('observer_alpha', describe_value(self.observer.alpha)),
                  ('controller_alpha', describe_value(self.controller.alpha)),
                  ('gain_findings', describe_value(len(self.gain_findings)))]
        return items

    def _summary_title(self):
        return 'LMIDesignInfo: certified LMI design'


def observer_disk(model, alpha=OBSERVER_ALPHA):
    r"""The ``'auto'`` observer disk: eigenvalues in :math:`[-f, -\alpha]`.

    :math:`f = \max(10.5, 1.2\lambda, 1.2\rho(\bar A_{lin}))` with
    :math:`\rho` the spectral radius: the filter pole :math:`-\lambda` and
    the plant's poles are in the observer's error dynamics, so a fixed disk
    would force large gains (or be infeasible) for fast networks and fast
    plants.

    Parameters
    ----------
    model : NCSModel
        The plant.
    alpha : float, optional
        The disk's right edge is :math:`-\alpha`.

    Returns
    -------
    tuple
        ``('disk', center, radius)``.
    """
    aug = check_model(model).augmented()
    alpha = as_scalar(alpha, 'alpha', nonnegative=True)
    rho = float(np.max(np.abs(np.linalg.eigvals(aug.A_lin))))
    fastest = max(FASTEST_OBSERVER_RATE, 1.2 * model.lam, 1.2 * rho)
    return ('disk', -(fastest + alpha) / 2, (fastest - alpha) / 2)


def _largest_feasible(solve, alpha_max, explain=True, descend=False):
    """Solve at `alpha_max`, else bisect the largest feasible rate in [0, alpha_max].

    ``solve(alpha)`` returns a result or raises LMIInfeasibleError.  The
    trials use the first solver only, without diagnosis (a successful trial
    is exactly what a plain call returns); only when every trial fails is
    the lowest rate solved in full, for the fallback solver and the error
    that names the LMI to relax (with ``explain=False``, when another
    fallback follows, the trial's error is raised).  With `descend` (the
    input-magnitude design, whose invariance LMI with a residual needs a
    positive rate and is numerically fragile at tiny ones) the lowest
    trial is not 0: the rates ``alpha_max / 2^k``, ``k = 1..``
    :data:`BISECTION_STEPS`, are tried downwards and the bisection
    continues between the first feasible one and the rate above it.
    Returns ``(result, alpha, how)``.
    """
    with _trial_solves():
        try:
            return solve(alpha_max), alpha_max, 'default'
        except LMIInfeasibleError:
            pass
        best, lo, hi = None, 0.0, alpha_max
        lows = ([alpha_max / 2 ** k for k in range(1, BISECTION_STEPS + 1)]
                if descend else [0.0])
        for low in lows:
            try:
                best, lo = solve(low), low
                break
            except LMIInfeasibleError:
                if low == lows[-1] and not explain:
                    raise
                hi = low
        for _ in range(BISECTION_STEPS if best is not None else 0):
            mid = 0.5 * (lo + hi)
            try:
                best, lo = solve(mid), mid
            except LMIInfeasibleError:
                hi = mid
    if best is None:
        return solve(lows[-1]), lows[-1], 'bisection'
    return best, lo, 'bisection'


def _auto_or(value, name, default, allow_none=False):
    """``(value, is_auto)`` for a setting that may be ``'auto'``."""
    if isinstance(value, str):
        if value != 'auto':
            raise ValueError(f"{name} must be {'a region, None' if allow_none else 'a number'}"
                             f" or 'auto'; received {value!r}")
        return default, True
    return value, False


def _design_observer(model, observer, tau1, alpha, region, hinf_bound,
                     gain_bound, solver, solver_options):
    """Observer gains and the settings used (fallbacks for 'auto' settings)."""
    alpha0, auto_alpha = _auto_or(alpha, 'observer_alpha', OBSERVER_ALPHA)
    _, auto_region = _auto_or(region, 'observer_region', None, True)
    if observer not in ('joint', 'lipschitz'):
        raise ValueError(f"observer must be 'joint' or 'lipschitz'; "
                         f"received {observer!r}")

    def solve_with(region_of, hinf):
        def solve(a):
            reg = region_of(a)
            if observer == 'joint':
                return design_joint_observer(
                    model, tau1=tau1, alpha=a, region=reg, hinf_bound=hinf,
                    gain_bound=gain_bound, solver=solver,
                    solver_options=solver_options), reg
            return design_lipschitz_observer(
                model, alpha=a, region=reg, solver=solver,
                solver_options=solver_options), reg
        return solve

    region_of = ((lambda a: observer_disk(model, a)) if auto_region
                 else (lambda a: region))
    attempts = [(region_of, hinf_bound, '')]
    if auto_region:
        attempts += [(lambda a: None, hinf_bound, ', no region')]
        if hinf_bound is not None and observer == 'joint':
            attempts += [(lambda a: None, None, ', no region, no hinf_bound')]
    error = None
    for k, (reg_of, hinf, note) in enumerate(attempts):
        solve = solve_with(reg_of, hinf)
        try:
            if auto_alpha:
                (res, reg), used, how = _largest_feasible(
                    solve, alpha0, explain=k == len(attempts) - 1)
            else:
                (res, reg), used, how = solve(alpha0), alpha0, 'given'
        except LMIInfeasibleError as exc:
            error = exc
            continue
        return res, {'observer_alpha': float(used), 'observer_region': reg,
                     'hinf_bound': hinf, 'observer_how': how + note}
    raise error




def _check_design_w0(w0, S):
    """`w0` of design_lmi as a vector of the exosystem's order, or None."""
    if w0 is None:
        return None
    q = 2 if S is None else as_matrix(S, 'S').shape[0]
    return as_vector(w0, 'w0 (initial exosystem state)', q)


def _design_controller(model, alpha, region, gain_bound, S, Q, outputs,
                       solver, solver_options, umax=None, x0=None, w0=None):
    """Controller gains and the settings used (fallbacks for 'auto' settings)."""
    alpha0, auto_alpha = _auto_or(alpha, 'controller_alpha',
                                  CONTROLLER_ALPHA)
    region0, auto_region = _auto_or(region, 'controller_region',
                                    CONTROLLER_REGION, True)
    regions = [(region0, '')] + ([(None, ', no region')] if auto_region
                                 else [])
    error = None
    for k, (reg, note) in enumerate(regions):
        def solve(a, reg=reg):
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter('always')
                out = design_ftc_controller(
                    model, alpha=a, region=reg, gain_bound=gain_bound, S=S,
                    Q=Q, outputs=outputs, umax=umax, x0=x0, solver=solver,
                    solver_options=solver_options, w0=w0)
            return out, caught
        try:
            if auto_alpha:
                (res, caught), used, how = _largest_feasible(
                    solve, alpha0, explain=k == len(regions) - 1,
                    descend=umax is not None)
            else:
                (res, caught), used, how = solve(alpha0), alpha0, 'given'
        except LMIInfeasibleError as exc:
            error = exc
            continue
        for w in caught:        # the accepted solve's warnings, once
            warnings.warn(w.message, w.category, stacklevel=4)
        return res, {'controller_alpha': float(used),
                     'controller_region': reg, 'controller_how': how + note}
    raise error


def design_lmi(model, *, tau1=LEARNING_PERIOD, observer='joint',
               observer_alpha='auto', observer_region='auto',
               hinf_bound=OBSERVER_HINF_BOUND,
               observer_gain_bound=OBSERVER_GAIN_BOUND,
               controller_alpha='auto', controller_region='auto',
               gain_bound=CONTROLLER_GAIN_BOUND, S=None, Q=None, D=None,
               outputs=None, dt=None, umax=None, x0=None, w0=None,
               solver=None, solver_options=None, **kwargs):
    r"""Design every loop gain by certified LMIs.

    Runs :func:`~ncsftc_control.design.lmi_observer.design_joint_observer` (or,
    with ``observer='lipschitz'``, the biased
    :func:`~ncsftc_control.design.lmi_observer.design_lipschitz_observer`) and
    :func:`~ncsftc_control.design.lmi_controller.design_ftc_controller`, checks
    that the sampled learning loop is stable
    (:func:`~ncsftc_control.design.checks.learning_loop_decay_rate` > 0) and
    warns (:class:`~ncsftc_control.errors.ExtremeGainWarning`) when the
    gains are extreme for a sampled loop of step `dt`.  This is the default
    design of ``create_ncs_iosystem``.  Settings left at ``'auto'`` are
    chosen from the model (module docstring) and reported in
    ``info.choices``.

    Parameters
    ----------
    model : NCSModel
        The plant.
    tau1 : float, optional
        Learning period (s).
    observer : {'joint', 'lipschitz'}, optional
        Which observer design to use; ``'joint'`` (unbiased) by default.
    observer_alpha : float or 'auto', optional
        Observer decay rate (1/s); ``'auto'``: 1.5 when feasible, else the
        largest feasible rate.
    observer_region : tuple, dict, None or 'auto', optional
        Observer pole region.  ``'auto'`` (default):
        :func:`observer_disk` (center -6 and radius 4.5 for the robot),
        dropped when infeasible.
    hinf_bound : float, optional
        H-infinity bound from :math:`\dot f` to the fault-estimation error
        (joint observer); default 10, and the gain norm is minimised under
        it.  ``None`` minimises the H-infinity level instead, which gives a
        faster but fragile observer: for the robot an input delay margin of
        about 20 ms, against 0.22 s with the defaults
        (:func:`~ncsftc_control.design.loop_margins`), which matters for a
        loop closed over a network.
    observer_gain_bound : float, optional
        Bound on :math:`\|[\bar L; \Gamma]\|` (joint observer).
    controller_alpha : float or 'auto', optional
        Closed-loop decay rate (1/s); ``'auto'``: 1.5 when feasible, else
        the largest feasible rate.
    controller_region : tuple, dict, None or 'auto', optional
        Closed-loop pole region; ``'auto'``: the disk of center -6 and
        radius 5, dropped when infeasible.
    gain_bound : float, optional
        Bound on :math:`\|M\| = \|L_2 X\|` (controller).
    S, Q : array_like, optional
        Reference exosystem (default
        :func:`~ncsftc_control.design.placement.default_exosystem`).
    D : array_like, shape (m, p), optional
        Output-error gain of eq. (28); zero by default.
    outputs : sequence of int, optional
        Outputs tracked by the feedforward.
    dt : float, optional
        Step of the sampled loop the gains are checked for (default
        `tau1`); see :func:`~ncsftc_control.design.checks.sampled_loop_radii`.
    umax : float or array_like, shape (m,), optional
        Input magnitudes the actuators can deliver.  With it the controller
        LMI also keeps the loop's invariant ellipsoid through `x0` (relative
        to the reference's steady state) inside :math:`|u_j| \le`
        ``umax[j]``, the reference's feedforward taking its share
        (docs/lmi.md, "Gains the actuators can deliver"); the guaranteed
        peak is ``info.peak_u``.  ``None`` (default): the design is
        unchanged and ``info.peak_u`` is
        :func:`~ncsftc_control.design.checks.peak_input_bound`.
    x0 : array_like, shape (n,) or (n+m,), optional
        Initial plant state (or plant and delay-filter state) of the
        input-magnitude LMIs; default zero, where the package's scenarios
        start.
    w0 : array_like, shape (q,), optional
        Initial exosystem state of the reference, stored as ``gains.w0``
        (the loop's reference starts there, and ``info.peak_u`` uses it);
        default None: ``[0, 1]`` for ``q = 2``, zeros otherwise
        (:func:`~ncsftc_control.design.gains.loop_exosystem_state`).
    solver : str, optional
        ``'CLARABEL'`` (default, SCS fallback), ``'SCS'`` or another
        installed SDP solver.
    solver_options : dict, optional
        Passed straight to ``Problem.solve``.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    LoopGains
        With ``method='lmi'`` and ``info`` an :class:`LMIDesignInfo`.

    Raises
    ------
    LMIInfeasibleError
        If no setting within the fallbacks gives a certified design, or the
        sampled learning loop is unstable; ``lmi='input_magnitude'`` when
        `umax` cannot be met.
    ValueError
        If `umax` is not positive and finite of shape () or (m,), or `x0`
        or `w0` has the wrong size.

    Examples
    --------
    >>> import warnings
    >>> import ncsftc_control.robot as rb
    >>> from ncsftc_control.design.lmi import design_lmi
    >>> with warnings.catch_warnings():
    ...     warnings.simplefilter('ignore')
    ...     gains = design_lmi(rb.single_link_robot())
    >>> gains.method, gains.info.choices['controller_how']
    ('lmi', 'default')

    """
    reject_kwargs(kwargs)
    aug = check_model(model).augmented()
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    m, p = model.m, model.p
    D = np.zeros((m, p)) if D is None else as_matrix(D, 'D', (m, p))
    umax = check_umax(umax, m)
    if x0 is not None:
        x0 = as_vector(x0, 'x0')
        if x0.size not in (model.n, aug.nbar):
            raise ValueError(f"x0 must have n = {model.n} (plant) or n+m = "
                             f"{aug.nbar} (plant and delay filter) entries; "
                             f"received {x0.size}")
    w0 = _check_design_w0(w0, S)
    for name, alpha, region in (('observer', observer_alpha, observer_region),
                                ('controller', controller_alpha, controller_region)):
        # numbers and regions named by their argument here; the strings
        # ('auto' or a typo) are checked where they are chosen from
        if not isinstance(alpha, str):
            alpha = as_scalar(alpha, f'{name}_alpha', nonnegative=True)
        if not isinstance(region, str):
            _check_region(region, 0.0 if isinstance(alpha, str) else alpha,
                          f'{name}_region')
    (L, K1, K2, oinfo), ochoice = _design_observer(
        model, observer, tau1, observer_alpha, observer_region, hinf_bound,
        observer_gain_bound, solver, solver_options)
    (L2, L3, N, cinfo), cchoice = _design_controller(
        model, controller_alpha, controller_region, gain_bound, S, Q,
        outputs, solver, solver_options, umax, x0, w0)
    rate = learning_loop_decay_rate(model, L, K1, K2, tau1)
    if not rate > 0:
        raise LMIInfeasibleError(
            f"design_lmi: the sampled learning loop is unstable with tau1 = "
            f"{tau1:g} s (decay rate {rate:.3g} 1/s); lower tau1 or shrink "
            f"the observer disk", lmi='learning_loop')
    info = LMIDesignInfo(observer=oinfo, controller=cinfo,
                         learning_decay_rate=rate,
                         fault_dc_gain=fault_dc_gain(model, L, K1, K2, tau1),
                         assumption_41=bool(aug.assumption_41_holds()),
                         choices={**ochoice, **cchoice, 'umax': umax,
                                  'x0': x0, 'w0': w0})
    gains = LoopGains(L=L, K1=K1, K2=K2, tau1=tau1, L2=L2, L3=L3, D=D,
                      feedforward=N, S=cinfo.extra['S'], Q=cinfo.extra['Q'],
                      method='lmi', info=info, w0=w0)
    info.gain_findings = warn_extreme_gains(model, gains, dt)
    info._peak_source = _peak_source(model, gains, x0, cinfo.extra.get('peak_u'))
    return gains


def _peak_source(model, gains, x0, lmi_peak):
    """The function giving ``info.peak_u`` on first access."""
    def peak():
        bound = peak_input_bound(model, gains, x0=x0)
        return bound if lmi_peak is None else np.minimum(bound, lmi_peak)
    return peak


#: Gains of :func:`default_gains`: ``(id(model), tau1) -> (model, gains)``.
_GAIN_CACHE = {}


def default_gains(model, tau1=LEARNING_PERIOD):
    """Default loop gains: the certified LMI design, cached.

    The gains are those of :func:`design_lmi` with its defaults; results
    are cached per model object and `tau1` (a :class:`LoopGains` is
    read-only, so the cached set cannot be changed by a caller).

    Parameters
    ----------
    model : NCSModel
        The plant.
    tau1 : float, optional
        Learning period (s).

    Returns
    -------
    LoopGains
        The gains (cached per model and learning period).

    """
    key = (id(model), float(tau1))
    if key in _GAIN_CACHE and _GAIN_CACHE[key][0] is model:
        return _GAIN_CACHE[key][1]
    gains = design_lmi(model, tau1=tau1)
    _GAIN_CACHE[key] = (model, gains)
    return gains
