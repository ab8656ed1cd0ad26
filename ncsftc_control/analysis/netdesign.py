# netdesign.py - loop gains certified for the packet channel itself
r"""Loop gains certified for the packet channel, not only for its expectation.

A loop designed on the mean-value filter :math:`\lambda/(s+\lambda)` may be
mean-square unstable on the channel it models (:mod:`~ncsftc_control.analysis.netanalysis`).
:func:`design_for_network` designs for the channel itself:

1. **Network model.** Under ``'newest'`` the input the actuator applies is
   much younger than a packet delay (a fresh packet overtakes older ones):
   the observer's network model uses the rate
   :math:`\lambda_{eff} = 1 / E[\text{age}]` of the exact age chain.  The
   channel's DC gain is 1 whatever the rate, so the unbiased learning law
   (:math:`K_1 = I`) and the DC-matched :math:`L_3` stay exact: a constant
   fault is estimated without bias and leaves no tracking offset.
2. **Start.** The LMI design (:func:`~ncsftc_control.design.lmi.design_lmi`) on
   that model for a few settings of its knobs (decay rates); each is
   analysed exactly on the channel (spectral radius :math:`\rho` and the
   stationary tracking cost) and the cheapest one with
   :math:`\rho \le` `rho_max` is kept.
3. **Improve.** The state-feedback gain :math:`L_2` is optimised
   (Nelder-Mead) on the analytic cost, :math:`L_3` recomputed by DC
   matching and the feedforward by the regulator equations at each step,
   with a penalty when :math:`\rho` exceeds the target.
4. **Certify.** The result is analysed on the full chain (tail 1e-9) with
   its coupled-Lyapunov certificate; if it misses `rho_max`, the best
   certified candidate is returned instead.

A full mode-dependent LMI synthesis (one Lyapunov matrix per age) is out of
reach for 60-130 ages of 70-140 states; the search above optimises the
exact cost instead.
"""

import time
from dataclasses import dataclass, field

import numpy as np
from scipy.optimize import minimize

from .._frames import SummaryDisplay, describe_value, frame
from .._validation import as_scalar, reject_kwargs
from ..design.checks import fault_dc_gain
from ..design.gains import LoopGains
from ..design.lmi_loop import design_lmi
from ..design.placement import fault_matching_gain, regulator_feedforward
from ..errors import LMIInfeasibleError
from ..model import NCSModel, check_model
from ..network.spec import NetworkSpec
from .agechain import age_chain
from .jumpsystem import _check_linearization, loop_jump_system
from .msanalysis import MomentOperator, spectral_radius, stationary_moments
from .netanalysis import NetworkAnalysis, analyze_network, stationary_inputs

__all__ = ['design_for_network', 'NetworkDesign', 'effective_rate_model',
           'DEFAULT_KNOBS', 'RHO_MAX', 'design_to_dict', 'design_from_dict']

#: Default bound on the spectral radius of a certified design (per step).
RHO_MAX = 0.99

#: Knob settings of :func:`~ncsftc_control.design.lmi.design_lmi` tried as starts.
DEFAULT_KNOBS = ({}, {'controller_alpha': 1.0}, {'controller_alpha': 0.75},
                 {'controller_alpha': 0.5},
                 {'controller_alpha': 0.75, 'observer_alpha': 0.75})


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
        The same plant (``A``, ``B``, ``C``, ``E``, ``g``, ``gamma``) with
        ``lam = rate``.

    """
    check_model(model)
    rate = as_scalar(rate, 'rate', positive=True)
    out = NCSModel(model.A, model.B, model.C, model.E, g=model._g,
                   gamma=model.gamma, lam=rate,
                   g_jacobian=model._g_jacobian, name=model.name)
    out.sensor_noise_std = getattr(model, 'sensor_noise_std', None)
    return out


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
        The LMI knobs of the start and its analysed rho and cost.
    history : list of dict
        Every evaluated design (knobs or optimiser step, rho, cost).
    wall_s : float
        Wall time of the design.

    """

    gains: LoopGains
    model: NCSModel
    analysis: NetworkAnalysis
    start: dict
    history: list = field(default_factory=list, repr=False)
    wall_s: float = 0.0

    def rows(self):
        """One record per evaluated design of the search (:attr:`history`).

        Returns
        -------
        list of dict
            ``evaluation`` (0, 1, ...), ``kind`` (``'start'`` or
            ``'step'``), ``knobs`` (the start's LMI knobs as text, None for a
            step), ``rho``, ``cost`` and ``error`` (an infeasible start's
            message, else None).
        """
        out = []
        for i, rec in enumerate(self.history):
            start = 'knobs' in rec
            out.append({'evaluation': i, 'kind': 'start' if start else 'step',
                        'knobs': repr(rec['knobs']) if start else None,
                        'rho': rec.get('rho'), 'cost': rec.get('cost'),
                        'error': rec.get('error')})
        return out

    def to_dataframe(self):
        """The search history as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`.
        """
        return frame(self.rows(), columns=['evaluation', 'kind', 'knobs', 'rho', 'cost',
                                           'error'])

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
        self.vec = None
        self.Q = None

    def __call__(self, gains, *, warm=True, rho_only=False):
        jls = loop_jump_system(self.model, gains, self.chain.K,
                               h=self.network.h, variant=self.variant)
        op = MomentOperator(jls, self.chain.P, self.chain.age)
        pi = np.asarray(self.chain.pi)
        v0 = self.vec if warm else None
        rho, info = spectral_radius(op, pi=pi, v0=v0, warm=40 if v0 is not None
                                    else 150, tol=1e-6, ncv=8)
        self.vec = info['eigvec']
        if rho >= 1 or rho_only:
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
    return LoopGains(L=base.L, K1=base.K1, K2=base.K2, tau1=base.tau1, L2=L2,
                     L3=L3, D=base.D, feedforward=N, S=base.S, Q=base.Q,
                     method='network', info=None)


def design_for_network(model, network, *, scenario='case2-disturbed',
                       rho_max=RHO_MAX, weights=None, knobs=DEFAULT_KNOBS,
                       optimize=True, maxfev=40, tau1=None, outputs=None,
                       design_tail=1e-4, tail=1e-9, variant='small-signal',
                       solver=None, progress=None, **kwargs):
    r"""Loop gains certified for a packet channel, with the lowest cost found.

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
        cannot confirm the predicted cost.
    weights : array_like, shape (p,), optional
        Weights of the outputs' mean-square tracking errors in the cost
        (default 1 each).
    knobs : sequence of dict, optional
        Settings of :func:`~ncsftc_control.design.lmi.design_lmi` tried as starts.
    optimize : bool, optional
        Optimise :math:`L_2` after the start (default True).
    maxfev : int, optional
        Cost evaluations of the optimiser.
    tau1 : float, optional
        Learning period; default (and required) ``network.h``.
    outputs : sequence of int, optional
        Outputs tracked by the feedforward (as for ``design_lmi``).
    design_tail : float, optional
        Tail of the age chain used while searching (the result is certified
        on `tail`).
    tail : float, optional
        Tail of the age chain of the final analysis.
    variant : {'small-signal', 'large-signal'}, optional
        Linearisation used by the analysis.
    solver : str, optional
        LMI solver (as for ``design_lmi``).
    progress : callable, optional
        Called with a one-line message after each evaluation.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    NetworkDesign
        The certified gains, the model to build the loop with and the exact
        analysis of the design on the channel.

    Raises
    ------
    LMIInfeasibleError
        If no start is feasible or no design reaches `rho_max`.

    """
    reject_kwargs(kwargs)
    t0 = time.perf_counter()
    rho_max, tau1, weights, maxfev = _check_design_args(
        model, network, rho_max, tau1, weights, maxfev, variant)

    def say(msg):
        if progress is not None:
            progress(msg)

    chain = age_chain(network, model=model, tail=design_tail)
    dmodel = effective_rate_model(model, 1.0 / chain.mean_age_s)
    target = rho_max - 0.002          # search target: the final chain differs
    ev = _Evaluator(dmodel, network, chain, scenario, weights, variant)
    history = []
    cands = _lmi_starts(ev, dmodel, knobs, target, history, say, tau1=tau1,
                        outputs=outputs, solver=solver)
    J0, rho0, kn0, g0 = cands[0]
    start = {'knobs': dict(kn0), 'rho': rho0, 'cost': J0}
    best = (J0, rho0, g0)
    if optimize and maxfev > 0:
        best = _improve_L2(ev, dmodel, g0, best, target, maxfev, outputs, history, say)
    g, res = _certify(dmodel, network, [best[2]] + [c[3] for c in cands], cands,
                      scenario=scenario, tail=tail, variant=variant, rho_max=rho_max)
    info = {'network': repr(network), 'effective_rate': dmodel.lam,
            'start': start, 'analysis': res.as_dict(),
            'fault_dc_gain': fault_dc_gain(dmodel, g.L, g.K1, g.K2,
                                           g.tau1).tolist(),
            'lmi_info': getattr(g, 'info', None)}
    gains = LoopGains(L=g.L, K1=g.K1, K2=g.K2, tau1=g.tau1, L2=g.L2, L3=g.L3,
                      D=g.D, feedforward=g.feedforward, S=g.S, Q=g.Q,
                      method='network', info=info)
    return NetworkDesign(gains=gains, model=dmodel, analysis=res, start=start,
                         history=history, wall_s=time.perf_counter() - t0)


def _check_design_args(model, network, rho_max, tau1, weights, maxfev, variant):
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
    return rho_max, tau1, weights, maxfev


def _lmi_starts(ev, dmodel, knobs, target, history, say, **design):
    """Step 2: the LMI design for each knob setting, analysed; sorted candidates.

    Returns ``[(cost or inf above target, rho, knobs, gains)]``, cheapest
    first; every start is appended to `history`.
    """
    cands = []
    for kn in knobs:
        try:
            g = design_lmi(dmodel, **design, **kn)
        except LMIInfeasibleError as exc:
            history.append({'knobs': dict(kn), 'error': str(exc)})
            say(f"start {kn}: infeasible")
            continue
        rho, J, rms = ev(g, warm=bool(cands))
        history.append({'knobs': dict(kn), 'rho': rho, 'cost': J,
                        'rms': None if rms is None else rms.tolist()})
        cands.append((J if rho <= target else np.inf, rho, kn, g))
        say(f"start {kn}: rho {rho:.5f}, cost {J:.4g}")
    if not cands:
        raise LMIInfeasibleError("design_for_network: design_lmi is infeasible "
                                 "for every start; pass other knobs",
                                 lmi='start')
    cands.sort(key=lambda c: (c[0], c[1]))
    return cands


def _improve_L2(ev, dmodel, g0, best, target, maxfev, outputs, history, say):
    """Step 3: Nelder-Mead on L2 from the start `g0`; return the best ``(J, rho, gains)``."""
    J0 = best[0]
    L20 = np.asarray(g0.L2, dtype=float)
    scale = np.maximum(np.abs(L20), 0.1 * np.abs(L20).max())
    ref = J0 if np.isfinite(J0) else 1.0
    ev(g0)

    def objective(theta):
        nonlocal best
        L2 = L20 + theta.reshape(L20.shape) * scale
        try:
            g = _gains_with_L2(dmodel, g0, L2, outputs)
        except ValueError:
            return 1e6 * ref
        rho, J, rms = ev(g)
        history.append({'step': len(history), 'rho': rho, 'cost': J})
        if rho > target:
            return ref * (1e3 + 1e4 * (rho - target)) if not np.isfinite(J) \
                else J + ref * 1e3 * (rho - target)
        if J < best[0]:
            best = (J, rho, g)
        say(f"step {len(history)}: rho {rho:.5f}, cost {J:.4g}")
        return J

    minimize(objective, np.zeros(L20.size), method='Nelder-Mead',
             options={'maxfev': maxfev, 'xatol': 1e-3, 'fatol': 1e-4 * ref,
                      'initial_simplex': _simplex(L20.size, 0.15)})
    return best


def _certify(dmodel, network, order, cands, *, scenario, tail, variant, rho_max):
    """Step 4: the first of `order` certified on the full chain, and its analysis."""
    for g in order:
        res = analyze_network(dmodel, g, network, scenario=scenario, tail=tail,
                              variant=variant)
        if res.rho <= rho_max and res.certificate['ok']:
            return g, res
    raise LMIInfeasibleError(
        f"design_for_network: no design reached rho <= {rho_max} on the "
        f"channel (best {min(c[1] for c in cands):.4f}); try slower knobs "
        "(controller_alpha, observer_alpha) or a faster network",
        lmi='network')


def _simplex(n, step):
    sim = np.zeros((n + 1, n))
    sim[1:] = step * np.eye(n)
    return sim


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
        With key ``gains`` (L, K1, K2, tau1, L2, L3, D, feedforward, S, Q),
        optionally ``model_lam``.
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
