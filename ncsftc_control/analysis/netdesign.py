# netdesign.py - loop gains certified for the packet channel itself
r"""Loop gains certified for the packet channel, not only for its expectation.

A loop designed on the mean-value filter :math:`\lambda/(s+\lambda)` may be
mean-square unstable on the channel it models (:mod:`~ncsftc_control.analysis.netanalysis`).
:func:`design_for_network` designs for the channel itself:

1. **Network model.** Under ``'newest'`` the applied input is much younger
   than a packet delay: the observer's network model uses the rate
   :math:`\lambda_{eff} = 1 / E[\text{age}]` of the exact age chain
   (:func:`effective_rate_model`).  The channel's DC gain is 1 whatever the
   rate, so the unbiased learning law (:math:`K_1 = I`) and the DC-matched
   :math:`L_3` stay exact.
2. **Starts.** The LMI design (:func:`~ncsftc_control.design.lmi.design_lmi`)
   on that model for each setting of its knobs, analysed exactly on the
   channel (spectral radius :math:`\rho`, stationary tracking cost).
3. **Improve.** Nelder-Mead on the state-feedback gain :math:`L_2`
   (:math:`L_3` by DC matching, the feedforward by the regulator equations
   at each step), first on the constraint violation when no start is
   feasible, then on the cost with a penalty on infeasible candidates.
4. **Certify.** The best feasible candidates, cheapest first, on the full
   chain (tail 1e-9) with the coupled-Lyapunov certificate; the first
   certified one is returned.

A candidate whose design or analysis fails, that is not mean-square stable,
misses the target :math:`\rho` or (with `umax`) the input bound is
infeasible: it is recorded with its reason, never raised, so a failure late
in the search loses nothing found before.

A mode-dependent LMI synthesis (one Lyapunov matrix per age, 60-130 ages of
70-140 states) is out of reach; the search optimises the exact cost instead.
"""

import functools
import inspect
import time
from dataclasses import dataclass, field, replace

import numpy as np
from scipy.optimize import minimize
from scipy.sparse.linalg import ArpackError
from tqdm.auto import tqdm

from .._frames import SummaryDisplay, describe_value, frame
from .._validation import as_matrix, as_scalar, as_vector
from ..design.checks import fault_dc_gain, peak_input_bound
from ..design.gains import LoopGains
from ..design.lmi_controller import check_umax
from ..design.lmi_loop import _check_design_w0, design_lmi
from ..design.placement import fault_matching_gain, regulator_feedforward
from ..errors import LMIInfeasibleError, NetworkDesignError
from ..model import check_model
from ..network.spec import NetworkSpec
from .agechain import age_chain
from .jumpsystem import _check_linearization, loop_jump_system
from .msanalysis import MomentOperator, spectral_radius, stationary_moments
from .netanalysis import NetworkAnalysis, analyze_network, stationary_inputs

__all__ = ['design_for_network', 'NetworkDesign', 'NetworkDesignError',
           'effective_rate_model', 'DEFAULT_KNOBS', 'RHO_MAX', 'design_to_dict',
           'design_from_dict']

#: Default bound on the spectral radius of a certified design (per step).
RHO_MAX = 0.99

#: Knob settings of :func:`~ncsftc_control.design.lmi.design_lmi` tried as starts.
DEFAULT_KNOBS = ({}, {'controller_alpha': 1.0}, {'controller_alpha': 0.75},
                 {'controller_alpha': 0.5},
                 {'controller_alpha': 0.75, 'observer_alpha': 0.75})

#: The keywords of design_lmi a start accepts (its knobs).
_LMI_KNOBS = frozenset(name for name, par in inspect.signature(design_lmi).parameters.items()
                       if par.kind is par.KEYWORD_ONLY)
#: Knobs design_for_network sets itself (arguments of its own).
_OWN_KNOBS = frozenset({'tau1', 'S', 'Q', 'w0', 'umax', 'x0'})
#: Keywords of analyze_network a caller may set for the certifying analyses.
_ANALYSIS_KW = frozenset(inspect.signature(analyze_network).parameters) - {
    'model', 'gains', 'network', 'scenario', 'tail', 'variant', 'certificate'}
#: Failures of one candidate's analysis: recorded, never raised.
_ANALYSIS_ERRORS = (ArithmeticError, np.linalg.LinAlgError, ValueError, ArpackError)
#: Failures of one start's LMI design: recorded, never raised.
_START_ERRORS = (LMIInfeasibleError, ValueError, np.linalg.LinAlgError)
#: The search target is this much below rho_max (the final chain differs).
_TARGET_MARGIN = 0.002
#: Largest number of full analyses spent on certifying candidates.
_MAX_CERTIFY = 5
#: Eigen-residual of the search's rho (right and left Perron vectors): the
#: two-sided quotient errs by about the product of the two residuals times
#: the eigenvalue's condition number (1e-10 * 3500 on a random loop), far
#: below the search's margin; the certifying analysis recomputes rho fully.
_SEARCH_TOL = 1e-5


def effective_rate_model(model, rate):
    """A copy of `model` whose network model has rate `rate`.

    Parameters
    ----------
    model : NCSModel
        The plant model.
    rate : float
        Rate of the observer's network model (1/s).

    Returns
    -------
    NCSModel
        The same model, every attribute kept (``A``, ``B``, ``C``, ``E``,
        ``g`` and its Jacobian, ``gamma``, ``name``, a fitted plant's
        ``truth``, ...), with ``lam = rate`` (:meth:`NCSModel.with_lam`).
    """
    check_model(model)
    rate = as_scalar(rate, 'rate', positive=True)
    return model.with_lam(rate)


@dataclass(repr=False)
class NetworkDesign(SummaryDisplay):
    """Result of :func:`design_for_network`.

    Attributes
    ----------
    gains : LoopGains
        The certified gains (``method='network'``).
    model : NCSModel
        The model to build the loop with: the plant with the observer's
        network model at the effective rate.
    analysis : NetworkAnalysis
        Exact analysis of the returned design on the channel.
    start : dict
        The knobs of the start the design comes from, its rho and cost.
    history : list of dict
        Every design tried, in order: the records passed to the callback
        (:func:`design_for_network`, "Records").
    wall_s : float
        Wall time of the design.

    """

    gains: LoopGains
    model: object
    analysis: NetworkAnalysis
    start: dict
    history: list = field(default_factory=list, repr=False)
    wall_s: float = 0.0

    def rows(self):
        """One record per evaluated design of the search (:attr:`history`).

        Returns
        -------
        list of dict
            ``evaluation`` (0, 1, ...), ``kind`` (``'start'``, ``'step'``
            or ``'certify'``), ``knobs`` (a start's LMI knobs as text, None
            otherwise), ``rho``, ``cost``, ``feasible`` and ``error`` (why
            the candidate is infeasible or failed, else None).
        """
        out = []
        for i, rec in enumerate(self.history):
            kind = rec.get('kind', 'start' if 'knobs' in rec else 'step')
            out.append({'evaluation': i, 'kind': kind,
                        'knobs': repr(rec['knobs']) if kind == 'start' else None,
                        'rho': rec.get('rho'), 'cost': rec.get('cost'),
                        'feasible': rec.get('feasible'),
                        'error': rec.get('error', rec.get('reason'))})
        return out

    def to_dataframe(self):
        """The search history as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`.
        """
        return frame(self.rows(), columns=['evaluation', 'kind', 'knobs', 'rho', 'cost',
                                           'feasible', 'error'])

    def _summary(self):
        return [('method', describe_value(self.gains.method)),
                ('rho', describe_value(self.analysis.rho)),
                ('certified', describe_value(self.analysis.certificate.get('ok'))),
                ('effective_rate', describe_value(self.model.lam)),
                ('start_knobs', repr(self.start.get('knobs'))),
                ('start_cost', describe_value(self.start.get('cost'))),
                ('evaluations', describe_value(len(self.history))),
                ('wall_s', describe_value(self.wall_s))]

    def _summary_title(self):
        return 'NetworkDesign: gains certified for the channel'


class _Evaluator:
    """Exact rho and stationary cost of candidate gains on one chain."""

    def __init__(self, model, network, chain, scenario, weights, variant):
        self.model, self.network, self.chain = model, network, chain
        self.scenario, self.variant = scenario, variant
        self.weights = weights
        self.vec = self.left = None
        self.Q = None

    def forget(self):
        """Drop the warm starts (after a failed evaluation)."""
        self.vec = self.left = self.Q = None

    def __call__(self, gains, *, warm=True, rho_only=False, rho_limit=1.0):
        """``(rho, cost, rms)``; the cost only when ``rho <= rho_limit < 1``."""
        jls = loop_jump_system(self.model, gains, self.chain.K,
                               h=self.network.h, variant=self.variant)
        op = MomentOperator(jls, self.chain.P, self.chain.age)
        pi = np.asarray(self.chain.pi)
        v0, w0 = (self.vec, self.left) if warm else (None, None)
        # the previous candidate's right and left Perron vectors start both
        # iterations; a search needs a few digits of rho (the certifying
        # analysis recomputes it to full accuracy)
        rho, info = spectral_radius(op, pi=pi, v0=v0, w0=w0, warm=40 if v0 is not None
                                    else 150, tol=_SEARCH_TOL, ncv=8)
        self.vec, self.left = info['eigvec'], info.get('left_eigvec')
        if not (rho < 1 and rho <= rho_limit) or rho_only:
            return rho, np.inf, None
        sins, cov = stationary_inputs(self.model, gains, jls, self.scenario)
        mom = stationary_moments(op, jls, pi, sinusoids=sins, noise_cov=cov,
                                 tol=1e-4, Q0=self.Q if warm else None,
                                 rho=rho)
        self.Q = mom['moments']
        ms = np.maximum(np.diag(mom['error_cov']), 0)
        w = np.ones(ms.size) if self.weights is None else self.weights
        return rho, float(w @ ms), np.sqrt(ms)


def _gains_with_L2(model, base, L2, outputs):
    L3 = fault_matching_gain(model, L2)
    N, _ = regulator_feedforward(model, L2, base.S, base.Q, outputs=outputs)
    # every other field (observer, learning law, reference and its w0) is the base's
    return replace(base, L2=L2, L3=L3, feedforward=N, method='network', info=None)


class _Search:
    """The search's state: every record, the best feasible one, the reports."""

    def __init__(self, ev, dmodel, target, *, umax, x0, w0, callback, progress):
        self.ev, self.dmodel, self.target = ev, dmodel, target
        self.umax, self.x0, self.w0 = umax, x0, w0
        self.callback, self.progress = callback, progress
        self.history = []
        self.best = None
        self.t0 = time.perf_counter()

    def record(self, kind, knobs, gains, **values):
        """Append one record (one design tried) and report it."""
        rec = {'step': len(self.history), 'kind': kind, 'knobs': dict(knobs),
               'rho': np.nan, 'cost': np.inf, 'rms': None, 'peak_u': None,
               'feasible': False, 'reason': None, 'violation': np.inf,
               'gains': gains, **values}
        rec['wall_s'] = time.perf_counter() - self.t0
        self.history.append(rec)
        if rec['feasible'] and (self.best is None or rec['cost'] < self.best['cost']):
            self.best = rec
        self.progress.update(rec, self.best)
        if self.callback is not None:
            self.callback(dict(rec))
        return rec

    def evaluate(self, gains, kind, knobs, *, warm=True, **extra):
        """Analyse `gains` on the search chain; a failure is an infeasible record."""
        record = functools.partial(self.record, **extra)
        try:
            rho, J, rms = self.ev(gains, warm=warm, rho_limit=self.target)
        except _ANALYSIS_ERRORS as exc:
            self.ev.forget()
            return record(kind, knobs, gains,
                               reason=f'analysis failed: {type(exc).__name__}: {exc}')
        vals = {'rho': float(rho), 'cost': float(J),
                'rms': None if rms is None else rms.tolist()}
        if not np.isfinite(rho):
            self.ev.forget()
            return record(kind, knobs, gains, **vals,
                               reason=f'analysis failed: rho = {rho}')
        viol = max(rho - self.target, 0.0)
        if rho > self.target:
            why = ('not mean-square stable' if rho >= 1 else
                   f'above the search target {self.target:.4g}')
            return record(kind, knobs, gains, **vals, violation=viol,
                               reason=f'rho = {rho:.5f}: {why}')
        if not np.isfinite(J):
            return record(kind, knobs, gains, **vals, violation=1.0,
                               reason='the stationary cost is not finite')
        peak, why = self._peak(gains)
        vals['peak_u'] = None if peak is None else peak.tolist()
        if why is not None:
            excess = 1.0 if peak is None else float(np.max(peak / self.umax) - 1)
            return record(kind, knobs, gains, **vals, violation=excess, reason=why)
        return record(kind, knobs, gains, **vals, violation=0.0, feasible=True)

    def _peak(self, gains):
        """``(peak |u_j|, why infeasible or None)`` when `umax` is given."""
        if self.umax is None:
            return None, None
        lmi_peak = getattr(gains.info, 'peak_u', None)    # an LMI start's own bound
        try:
            peak = np.asarray(peak_input_bound(self.dmodel, gains, x0=self.x0, w0=self.w0)
                              if lmi_peak is None else lmi_peak, dtype=float)
        except _ANALYSIS_ERRORS as exc:
            return None, f'peak input bound failed: {type(exc).__name__}: {exc}'
        if np.all(peak <= self.umax * (1 + 1e-9)):
            return peak, None
        return peak, (f'guaranteed peak |u| {np.round(peak, 4).tolist()} exceeds '
                      f'umax {self.umax.tolist()}')


class _Progress:
    """Reports of the search: a callable's one-line messages or a tqdm bar."""

    def __init__(self, progress, total):
        self.say = progress if callable(progress) else None
        self.bar = (tqdm(total=total, desc='design_for_network', unit='eval', leave=False)
                    if progress is True else None)

    def update(self, rec, best):
        if self.bar is not None:
            self.bar.total = max(self.bar.total, rec['step'] + 1)
            self.bar.update(1)
            self.bar.set_postfix(rho=f"{rec['rho']:.5f}", best_cost=(
                'none' if best is None else f"{best['cost']:.4g}"), refresh=False)
        if self.say is not None:
            self.say(_message(rec))

    def close(self):
        if self.bar is not None:
            self.bar.close()


def _message(rec):
    what = {'start': f"start {rec['knobs']}", 'step': f"step {rec['step']}",
            'certify': f"certify step {rec.get('of')}"}[rec['kind']]
    if rec['kind'] == 'certify':
        state = 'certified' if rec['feasible'] else f"not certified ({rec['reason']})"
        return f"{what}: rho {rec['rho']:.5f}, {state}"
    if rec['feasible']:
        return f"{what}: rho {rec['rho']:.5f}, cost {rec['cost']:.4g}"
    return f"{what}: infeasible ({rec['reason']})"


def design_for_network(model, network, *, scenario='case2-disturbed',
                       rho_max=RHO_MAX, weights=None, knobs=DEFAULT_KNOBS,
                       optimize=True, maxfev=40, tau1=None, outputs=None,
                       design_tail=1e-4, tail=1e-9, variant='small-signal',
                       solver=None, progress=None, callback=None, S=None, Q=None,
                       w0=None, umax=None, x0=None, analysis=None, **lmi_options):
    r"""Loop gains certified for a packet channel, with the lowest cost found.

    Every candidate (an LMI start, an optimiser step) is analysed on the
    channel's age chain; one whose analysis fails, is not mean-square
    stable, misses the search target or (with `umax`) the input bound is
    *infeasible*: it is recorded with its reason and penalised, never
    raised.  The best feasible candidates are then certified on the full
    chain, cheapest first, and the first certified one is returned; when
    none is, :class:`~ncsftc_control.errors.NetworkDesignError` carries
    every design tried.

    Parameters
    ----------
    model : NCSModel
        The plant (its ``lam`` is unused: the network model's rate comes
        from the channel).
    network : NetworkSpec
        The channel (``protocol='newest'``); its `h` is the sampling and
        learning period.
    scenario : str, optional
        Whose disturbance, noise and fault define the tracking cost.
    rho_max : float, optional
        Certified bound on the spectral radius (default :data:`RHO_MAX`),
        a margin below 1: near :math:`\rho = 1` a finite Monte Carlo
        cannot confirm the predicted cost.  The search aims at
        ``rho_max - 0.002`` (its chain is truncated at `design_tail`).
    weights : array_like, shape (p,), optional
        Weights of the outputs' mean-square tracking errors in the cost
        (default 1 each).
    knobs : sequence of dict, optional
        Settings of :func:`~ncsftc_control.design.lmi.design_lmi` tried as
        starts, one start each (on top of `lmi_options`).
    optimize : bool, optional
        Optimise :math:`L_2` after the starts (default True).
    maxfev : int, optional
        Candidate evaluations of the optimiser.
    tau1 : float, optional
        Learning period; default (and required) ``network.h``.
    outputs : sequence of int, optional
        Outputs tracked by the feedforward (as for ``design_lmi``; a plant
        with fewer inputs than outputs tracks at most ``m`` of them).
    design_tail : float, optional
        Tail of the age chain used while searching (the result is certified
        on `tail`).
    tail : float, optional
        Tail of the age chain of the final analysis.
    variant : {'small-signal', 'large-signal'}, optional
        Linearisation used by the analysis.
    solver : str, optional
        LMI solver (as for ``design_lmi``).
    progress : None, bool or callable, optional
        ``True``: a tqdm progress bar (on stderr); a callable: called with
        a one-line message after each evaluation; ``None`` or ``False``
        (default): silent.
    callback : callable, optional
        Called after each evaluation with a copy of its record (below).
    S, Q : array_like, optional
        The reference exosystem :math:`\dot w = S w`, :math:`Y_d = Q w`
        of every start (default that of ``design_lmi``).  The reference is
        the design's: a knob that sets ``S`` or ``Q`` as well raises
        ``ValueError`` (without the arguments, a knob's own ``S``/``Q``
        are used for its start, as before).
    w0 : array_like, shape (q,), optional
        Initial exosystem state, set as ``w0`` on every candidate's gains
        (the loop's reference and the exact analysis start there, e.g. the
        set-point of ``S = 0``) and used by the input bound; default None:
        :func:`~ncsftc_control.design.gains.loop_exosystem_state`.
    umax : float or array_like, shape (m,), optional
        Input magnitudes the actuators deliver: passed to every start
        (``design_lmi(umax=...)``, the input-magnitude LMI), and every
        optimiser step whose guaranteed peak
        (:func:`~ncsftc_control.design.checks.peak_input_bound`) exceeds
        it is infeasible.
    x0 : array_like, shape (n,) or (n+m,), optional
        Initial plant state of the input bound (default zero).
    analysis : dict, optional
        Keywords of :func:`~ncsftc_control.analysis.netanalysis.analyze_network`
        for the certifying analyses (e.g. ``{'lyapunov': False, 'cost':
        False}`` for speed); the certificate is always computed.
    **lmi_options
        Any other keyword of ``design_lmi`` (``observer``, ``hinf_bound``,
        ``gain_bound``, ``D``, ``dt``, ``solver_options``, ...), used by
        every start; a knob's own setting wins.  Other keywords raise
        ``TypeError``.

    Returns
    -------
    NetworkDesign
        The certified gains, the model to build the loop with, the exact
        analysis of the design on the channel and every design tried.

    Raises
    ------
    NetworkDesignError
        If no candidate is certified (a subclass of
        :class:`~ncsftc_control.errors.LMIInfeasibleError`); it carries
        ``best_rho``, ``best`` and ``tried`` (every record).
    TypeError, ValueError
        For bad arguments (named in the message).

    Notes
    -----
    Records (``history``, the callback's argument) are dicts with
    ``step`` (0, 1, ...), ``kind`` (``'start'``, ``'step'``, ``'certify'``),
    ``knobs`` (the LMI knobs of the start a candidate comes from), ``rho``,
    ``cost``, ``rms`` (per output), ``peak_u``, ``feasible``, ``reason``
    (why not, or None), ``violation`` (by how much), ``gains`` (the
    candidate, None for an LMI failure), ``wall_s`` (since the call); a
    ``'certify'`` record has ``of`` (the step it certifies) and
    ``certified``.

    """
    t0 = time.perf_counter()
    args = _check_design_args(model, network, rho_max, tau1, weights, maxfev,
                              variant, knobs, lmi_options, S=S, Q=Q, w0=w0,
                              umax=umax, x0=x0)
    rho_max, tau1, maxfev = args['rho_max'], args['tau1'], args['maxfev']
    analysis = _check_analysis(analysis)
    if not (progress in (None, True, False) or callable(progress)):
        raise TypeError("progress must be None, True, False or a callable taking a "
                        f"message; received {progress!r}")
    if callback is not None and not callable(callback):
        raise TypeError(f"callback must be callable or None; received {callback!r}")
    chain = age_chain(network, model=model, tail=design_tail)
    dmodel = effective_rate_model(model, 1.0 / chain.mean_age_s)
    ev = _Evaluator(dmodel, network, chain, scenario, args['weights'], variant)
    bar = _Progress(progress, len(args['knobs']) + (maxfev if optimize else 0) + 1)
    search = _Search(ev, dmodel, rho_max - _TARGET_MARGIN, umax=args['umax'],
                     x0=args['x0'], w0=args['w0'], callback=callback, progress=bar)
    try:
        _lmi_starts(search, args['knobs'], tau1=tau1, outputs=outputs, solver=solver,
                    **args['shared'])
        if optimize and maxfev > 0:
            _improve_L2(search, maxfev, outputs)
        rec, res = _certify(search, network, rho_max, dict(
            analysis, scenario=scenario, tail=tail, variant=variant))
    finally:
        bar.close()
    return _package(search, rec, res, network, t0)


def _package(search, rec, res, network, t0):
    """The certified record `rec` and its analysis `res` as a NetworkDesign."""
    dmodel, g = search.dmodel, rec['gains']
    start = _start_of(search.history, rec)
    info = {'network': repr(network), 'effective_rate': dmodel.lam,
            'start': start, 'analysis': res.as_dict(),
            'fault_dc_gain': fault_dc_gain(dmodel, g.L, g.K1, g.K2, g.tau1).tolist(),
            'lmi_info': getattr(g, 'info', None), 'step': rec['of'],
            'umax': None if search.umax is None else search.umax.tolist(),
            'peak_u': rec['peak_u'],
            'w0': None if search.w0 is None else search.w0.tolist()}
    gains = replace(g, method='network', info=info)
    return NetworkDesign(gains=gains, model=dmodel, analysis=res, start=start,
                         history=search.history, wall_s=time.perf_counter() - t0)


def _start_of(history, rec):
    """The start (knobs, rho, cost) the candidate `rec` comes from."""
    for cand in history:
        if cand['kind'] == 'start' and cand['knobs'] == rec['knobs'] \
                and cand['gains'] is not None:
            return {'knobs': dict(cand['knobs']), 'rho': cand['rho'],
                    'cost': cand['cost']}
    return {'knobs': dict(rec['knobs']), 'rho': rec['rho'], 'cost': rec['cost']}


def _check_design_args(model, network, rho_max, tau1, weights, maxfev, variant,
                       knobs, lmi_options, *, S, Q, w0, umax, x0):
    """Check the arguments of :func:`design_for_network`; return them converted."""
    check_model(model)
    if not isinstance(network, NetworkSpec):
        raise TypeError("network must be a NetworkSpec (a packet channel); "
                        f"received {type(network).__name__}")
    if network.protocol != 'newest':
        raise ValueError("design_for_network supports protocol 'newest' (the "
                         "exact age chain of 'last' is out of reach for slow "
                         f"networks); received {network.protocol!r}")
    _check_linearization(variant)
    rho_max = as_scalar(rho_max, 'rho_max', positive=True)
    if not rho_max < 1:
        raise ValueError(f"rho_max must be < 1; received {rho_max}")
    tau1 = network.h if tau1 is None else as_scalar(tau1, 'tau1', positive=True)
    if not np.isclose(tau1, network.h, rtol=1e-9):
        raise ValueError(f"tau1 must equal the network's h={network.h:g} (the "
                         f"analysis runs at one rate); received {tau1!r}")
    if weights is not None:
        weights = np.asarray(weights, dtype=float)
        if weights.shape != (model.p,) or np.any(weights < 0) \
                or not np.all(np.isfinite(weights)):
            raise ValueError(f"weights must be {model.p} finite weights >= 0; "
                             f"received {weights!r}")
    maxfev = as_scalar(maxfev, 'maxfev', integer=True, nonnegative=True)
    _check_knob_names(lmi_options, 'design_for_network', own=True)
    knobs = _check_knobs(knobs, reference=S is not None or Q is not None)
    shared = dict(lmi_options)
    if S is not None or Q is not None:
        if S is None:
            raise ValueError("S must be given together with Q (dw/dt = S w, Yd = Q w)")
        S, Q = _reference(model, S, Q)
        shared.update(S=S, Q=Q)
    umax = check_umax(umax, model.m)
    if umax is not None:
        shared['umax'] = umax
    if x0 is not None:
        shared['x0'] = x0 = as_vector(x0, 'x0')
    w0 = _check_w0(w0, S, knobs)
    if w0 is not None:
        shared['w0'] = w0
    return {'rho_max': rho_max, 'tau1': tau1, 'weights': weights, 'maxfev': maxfev,
            'knobs': knobs, 'shared': shared, 'umax': umax, 'x0': x0, 'w0': w0}


def _check_knob_names(kn, where, own=False):
    unknown = sorted(set(kn) - _LMI_KNOBS - ({'S', 'Q'} if not own else set()))
    taken = sorted(set(kn) & (_OWN_KNOBS if own else {'tau1', 'w0'}))
    if unknown:
        raise TypeError(f"{where}: unrecognized keywords: {unknown} (design_lmi "
                        f"takes {sorted(_LMI_KNOBS)})")
    if taken:
        raise TypeError(f"{where}: {taken} are arguments of design_for_network, "
                        "not knobs")


def _check_knobs(knobs, reference):
    """`knobs` as a tuple of dicts with keywords of design_lmi."""
    if isinstance(knobs, dict) or not hasattr(knobs, '__iter__') or not knobs:
        raise TypeError("knobs must be a non-empty sequence of dicts ({} for the "
                        f"defaults of design_lmi); received {knobs!r}")
    knobs = tuple(knobs)
    for i, kn in enumerate(knobs):
        if not isinstance(kn, dict):
            raise TypeError(f"knobs[{i}] must be a dict of design_lmi keywords; "
                            f"received {kn!r}")
        _check_knob_names(kn, f"knobs[{i}]")
        if reference and ({'S', 'Q'} & set(kn)):
            raise ValueError(f"knobs[{i}] sets {sorted({'S', 'Q'} & set(kn))} while "
                             "S and Q are given: a design has one reference")
    return knobs


def _reference(model, S, Q):
    S = as_matrix(S, 'S')
    if S.shape[0] != S.shape[1]:
        raise ValueError(f"S must be a square (q, q) array; received shape {S.shape}")
    return S, as_matrix(Q, 'Q', (model.p, S.shape[0]))


def _check_w0(w0, S, knobs):
    """`w0` as a vector of the design's exosystem order (design_lmi's check)."""
    if w0 is not None and S is None and any('S' in kn for kn in knobs):
        raise ValueError("w0 needs the argument S (the knobs set their own S)")
    return _check_design_w0(w0, S)


def _lmi_starts(search, knobs, **design):
    """Step 2: the LMI design for each knob setting, analysed and recorded."""
    for kn in knobs:
        try:
            g = design_lmi(search.dmodel, **{**design, **kn})
        except _START_ERRORS as exc:
            search.record('start', kn, None,
                          reason=f'design_lmi: {type(exc).__name__}: {exc}')
            continue
        search.evaluate(g, 'start', kn, warm=any(
            r['gains'] is not None for r in search.history))


class _FeasibleReached(Exception):  # noqa: N818 - a signal, not an error
    """Raised inside the objective to end a phase of the optimiser."""


def _improve_L2(search, maxfev, outputs):
    """Step 3: Nelder-Mead on L2 from the best start.

    Without a feasible start, a first phase lowers the constraint violation
    (rho above target, input peak above `umax`) from the least violating
    start until a candidate is feasible; then the cost is minimised with a
    penalty on infeasible candidates.  Both phases share `maxfev`.
    """
    starts = [r for r in search.history if r['kind'] == 'start' and r['gains'] is not None]
    used = 0
    if search.best is None and starts:
        base = min(starts, key=lambda r: r['violation'])
        used, _ = _phase(search, base, maxfev, outputs, feasibility=True)
    if search.best is None:
        return
    best = search.best
    base = best if best['kind'] == 'start' else search.history[best['base']]
    if maxfev > used:
        _phase(search, base, maxfev - used, outputs, feasibility=False,
               theta0=_theta_of(base, best), ref=best['cost'])


def _theta_of(base, rec):
    L20 = np.asarray(base['gains'].L2, dtype=float)
    return ((np.asarray(rec['gains'].L2) - L20) / _scale(L20)).ravel()


def _scale(L20):
    return np.maximum(np.abs(L20), 0.1 * np.abs(L20).max())


def _phase(search, base, maxfev, outputs, *, feasibility, theta0=None, ref=1.0):
    """One Nelder-Mead run on L2 about the start `base`; ``(evaluations, theta)``.

    `ref` scales the penalty of infeasible candidates (the cost to beat).
    """
    g0 = base['gains']
    L20 = np.asarray(g0.L2, dtype=float)
    scale = _scale(L20)
    count = [0]

    def objective(theta):
        count[0] += 1
        L2 = L20 + theta.reshape(L20.shape) * scale
        try:
            g = _gains_with_L2(search.dmodel, g0, L2, outputs)
        except _START_ERRORS as exc:
            search.record('step', base['knobs'], None, base=base['step'],
                          reason=f'gains: {type(exc).__name__}: {exc}')
            return 1e6 * ref
        rec = search.evaluate(g, 'step', base['knobs'], base=base['step'])
        if feasibility:
            if rec['feasible']:
                raise _FeasibleReached(theta)
            return rec['violation'] if np.isfinite(rec['violation']) else 10.0
        if rec['feasible']:
            return rec['cost']
        viol = rec['violation'] if np.isfinite(rec['violation']) else 10.0
        return ref * (10.0 + 1e3 * viol)

    x0 = np.zeros(L20.size) if theta0 is None else np.asarray(theta0, dtype=float)
    try:
        minimize(objective, x0, method='Nelder-Mead',
                 options={'maxfev': maxfev, 'xatol': 1e-3, 'fatol': 1e-4 * ref,
                          'initial_simplex': x0 + np.vstack([np.zeros(L20.size),
                                                             0.15 * np.eye(L20.size)])})
    except _FeasibleReached as hit:
        return count[0], hit.args[0]
    return count[0], None


def _check_analysis(analysis):
    if analysis is None or (isinstance(analysis, dict) and set(analysis) <= _ANALYSIS_KW):
        return dict(analysis or {})
    raise TypeError(f"analysis must be a dict of analyze_network keywords among "
                    f"{sorted(_ANALYSIS_KW)}; received {analysis!r}")


def _certify(search, network, rho_max, options):
    """Step 4: the cheapest candidate certified on the full chain, and its analysis.

    Tried in order (at most ``_MAX_CERTIFY``): the feasible candidates by
    cost, then those with rho near `rho_max`; a failed analysis is recorded.
    """
    cands = sorted((r for r in search.history if r['feasible']), key=lambda r: r['cost'])
    rest = sorted((r for r in search.history if not r['feasible'] and r['gains'] is not None
                   and r['kind'] != 'certify' and r['rho'] <= rho_max + _TARGET_MARGIN),
                  key=lambda r: r['rho'])
    order = cands[:3] + sorted(cands, key=lambda r: r['rho'])[:2] + rest[:2]
    order = list({r['step']: r for r in order}.values())     # each once, in order
    for cand in order[:_MAX_CERTIFY]:
        try:
            res = analyze_network(search.dmodel, cand['gains'], network, **options)
        except _ANALYSIS_ERRORS as exc:
            search.record('certify', cand['knobs'], cand['gains'], of=cand['step'],
                          certified=False, peak_u=cand['peak_u'],
                          reason=f'analysis failed: {type(exc).__name__}: {exc}')
            continue
        ok = bool(res.rho <= rho_max and res.certificate.get('ok'))
        why = None if ok else (
            f'rho = {res.rho:.5f} above rho_max {rho_max}' if res.rho > rho_max
            else f"no certificate ({res.certificate.get('reason', 'check failed')})")
        rec = search.record('certify', cand['knobs'], cand['gains'], of=cand['step'],
                            rho=float(res.rho), cost=cand['cost'], rms=res.predicted_tracking_rms,
                            peak_u=cand['peak_u'], certified=ok, feasible=ok, reason=why,
                            violation=0.0 if ok else max(res.rho - rho_max, 0.0))
        if ok:
            return rec, res
    _fail(search, rho_max)


def _fail(search, rho_max):
    """Raise NetworkDesignError with every record and the best rho found."""
    hist = search.history
    finite = [r for r in hist if np.isfinite(r['rho'])]
    best = min(finite, key=lambda r: r['rho']) if finite else None
    best_rho = best['rho'] if best else np.inf
    reasons = list(dict.fromkeys(r['reason'] for r in hist if r['reason']))[:3]
    raise NetworkDesignError(
        f"design_for_network: no design certified with rho <= {rho_max} on the "
        f"channel after {len(hist)} evaluations (best rho {best_rho:.5f}); "
        f"reasons: {'; '.join(reasons) or 'none'}. Try other knobs "
        "(controller_alpha, observer_alpha), a larger maxfev or rho_max, or a "
        "faster network", best_rho=best_rho, tried=hist, best=best)


def design_to_dict(gains, model_lam=None, analysis=None):
    """A design as a JSON-friendly dict (the file ``--gains`` reads).

    Parameters
    ----------
    gains : LoopGains
        The gains.
    model_lam : float, optional
        Rate of the observer's network model the gains were designed with.
    analysis : NetworkAnalysis or dict, optional
        The design's analysis on the channel, written under ``analysis``.

    Returns
    -------
    dict
        ``gains`` (see :meth:`LoopGains.as_dict`), ``model_lam`` and
        ``analysis``.

    """
    out = {'gains': gains.as_dict(), 'model_lam': model_lam}
    if analysis is not None:
        out['analysis'] = (analysis.as_dict() if isinstance(analysis, NetworkAnalysis)
                           else dict(analysis))
    return out


def design_from_dict(data, model):
    """Read gains and the loop's model from a dict written by :func:`design_to_dict`.

    Parameters
    ----------
    data : dict
        With key ``gains`` (L, K1, K2, tau1, L2, L3, D, feedforward, S, Q,
        optionally w0), optionally ``model_lam``.
    model : NCSModel
        The plant.

    Returns
    -------
    gains : LoopGains
        The gains, their shapes checked against `model`.
    model : NCSModel
        `model` with ``lam = model_lam`` when given.

    """
    if not isinstance(data, dict) or 'gains' not in data:
        got = sorted(data) if isinstance(data, dict) else type(data).__name__
        raise ValueError("a design file must hold a JSON object with key "
                         f"'gains'; received {got}")
    gains = LoopGains.from_dict(data['gains'], model=model)
    lam = data.get('model_lam')
    return gains, (model if lam is None else effective_rate_model(model, lam))
