# netanalysis.py - exact mean-square analysis of the sampled loop over a packet channel
r"""Exact mean-square analysis of the sampled loop over the packet channel.

:func:`analyze_network` answers, without a Monte Carlo, whether a design
survives the real network and how well it then tracks:

1. the age of the applied packet as a Markov chain
   (:func:`~ncsftc_control.analysis.agechain.age_chain`);
2. the loop as a Markov jump linear system built from the blocks
   (:func:`~ncsftc_control.analysis.jumpsystem.loop_jump_system`);
3. the spectral radius :math:`\rho` of its second-moment operator
   (mean-square stable iff :math:`\rho < 1`; per second the second moment
   grows or decays at :math:`\ln\rho / (2h)`), a numerical certificate
   (coupled Lyapunov inequalities), the predicted stationary tracking RMS
   per output, and the top Lyapunov exponent (almost-sure stability)
   (:mod:`~ncsftc_control.analysis.msanalysis`).

Three boundaries, met in this order as gains or delays grow: :math:`\rho =
1` (the state's variance becomes infinite), the top Lyapunov exponent 0
(almost every trajectory diverges), and the finite-horizon Monte Carlo
stable fraction dropping below 1.  Between the first two a Monte Carlo reads
"1.00 stable" for a loop whose variance is infinite.

The analysis is exact for a linear plant; for a nonlinear one it is the
small-signal linearisation (or, ``variant='large-signal'``, the loop with
the Jacobian of :math:`g` left out).
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .._frames import SummaryDisplay, describe_value, frame, summary_items
from .._validation import as_scalar
from ..blocks.faults import GaussianNoise, SinusoidalDisturbance
from ..blocks.scenarios import check_scenario, scenario_exogenous
from ..design.gains import LoopGains
from ..loop.closedloop import loop_blocks
from ..model import check_model
from ..network.spec import NetworkSpec
from .agechain import age_chain
from .jumpsystem import _check_linearization, loop_jump_system
from .msanalysis import (
    MomentOperator,
    _single_blas_thread,
    lyapunov_certificate,
    spectral_radius,
    stationary_moments,
    top_lyapunov_exponent,
)

__all__ = ['analyze_network', 'NetworkAnalysis', 'stationary_inputs']


@dataclass(repr=False)
class NetworkAnalysis(SummaryDisplay):
    r"""Result of :func:`analyze_network`.

    Attributes
    ----------
    rho : float
        Spectral radius of the second-moment operator (per step).
    ms_rate_per_s : float
        :math:`\\ln\\rho / (2h)`: growth (> 0) or decay rate of the state's
        RMS (1/s).
    mean_square_stable : bool
        ``rho < 1``.
    certificate : dict
        ``ok``, ``reason`` (how it was obtained, or why there is none),
        ``method``, ``min_margin``, ``min_eig_V``, ``iterations``.
    K : int
        Buffer length (largest age, steps).
    tail_mass : float
        Stationary probability of the ages lumped into K.
    mean_age_s : float
        Mean age of the applied input (s).
    predicted_tracking_rms : list of float or None
        Stationary RMS of ``y[i] - yd[i]`` per output (None if not
        mean-square stable).
    lyapunov_exponent_per_s : float
        Top Lyapunov exponent (1/s), from a simulation of the jump system.
    lyapunov_stderr_per_s : float
        Its standard error over the simulated paths.
    wall_s : float
        Wall time of the analysis.
    variant : str
        Linearisation used.
    protocol : str
        The channel's protocol, 'newest' or 'last'.
    h : float
        Sampling period (s).
    info : dict
        Solver details (eigenvalue method, operator applications, the chain
        and the jump system, the moment solver and its residual).
    cost_ok : bool
        The predicted RMS values were computed and the stationary equation
        solved to its tolerance.
    cost_reason : str or None
        Why not (or None when `cost_ok`).

    """

    rho: float
    ms_rate_per_s: float
    mean_square_stable: bool
    certificate: dict
    K: int
    tail_mass: float
    mean_age_s: float
    predicted_tracking_rms: list | None
    lyapunov_exponent_per_s: float | None
    lyapunov_stderr_per_s: float | None
    wall_s: float
    variant: str
    protocol: str
    h: float
    info: dict = field(default_factory=dict, repr=False)
    cost_ok: bool = False
    cost_reason: str | None = None

    def as_dict(self):
        """The analysis as a JSON-friendly dict (the keys of ``ncsftc analyze``).

        Returns
        -------
        dict
            The attributes (``h`` as ``h_s``, the certificate's ``ok``,
            ``reason``, ``method``, ``min_margin``, ``min_eig_V`` and
            ``iterations``), with the predicted fault-estimate RMS, the
            eigenvalue method, the number of operator applications and the
            moment solver (``cost_method``, ``cost_residual``) from ``info``.


        """
        return {
            'rho': self.rho, 'ms_rate_per_s': self.ms_rate_per_s,
            'mean_square_stable': self.mean_square_stable,
            'certificate': {k: self.certificate.get(k) for k in
                            ('ok', 'reason', 'method', 'min_margin', 'min_eig_V',
                             'iterations')},
            'K': self.K, 'tail_mass': self.tail_mass,
            'mean_age_s': self.mean_age_s,
            'predicted_tracking_rms': self.predicted_tracking_rms,
            'lyapunov_exponent_per_s': self.lyapunov_exponent_per_s,
            'lyapunov_stderr_per_s': self.lyapunov_stderr_per_s,
            'wall_s': self.wall_s, 'variant': self.variant,
            'protocol': self.protocol, 'h_s': self.h,
            'predicted_fault_estimate_rms': self.info.get('predicted_fault_rms'),
            'eigen_method': self.info.get('eigen_method'),
            'operator_applications': self.info.get('applications'),
            'cost_ok': self.cost_ok, 'cost_reason': self.cost_reason,
            'cost_method': self.info.get('cost_method'),
            'cost_residual': self.info.get('cost_residual'),
        }

    def rows(self):
        """One record per output: its predicted stationary tracking RMS.

        Returns
        -------
        list of dict
            ``output`` (index) and ``predicted_tracking_rms`` (None when the
            loop is not mean-square stable, then there are no rows).
        """
        rms = self.predicted_tracking_rms or []
        return [{'output': i, 'predicted_tracking_rms': float(v)} for i, v in enumerate(rms)]

    def to_dataframe(self):
        """The predicted tracking RMS per output as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`, columns ``output`` and
            ``predicted_tracking_rms``.
        """
        return frame(self.rows(), columns=['output', 'predicted_tracking_rms'])

    def _summary(self):
        items = summary_items(self, ('rho', 'mean_square_stable', 'ms_rate_per_s'))
        items.append(('certified', describe_value(self.certificate.get('ok'))))
        items.append(('cost_ok', describe_value(self.cost_ok)))
        items += summary_items(self, ('K', 'tail_mass', 'mean_age_s',
                                      'lyapunov_exponent_per_s', 'variant',
                                      'protocol', 'h', 'wall_s'))
        return items

    def _summary_title(self):
        return 'NetworkAnalysis: exact mean-square analysis'


def _reference_phasors(model, gains, jls):
    """Phasors of the reference block's outputs (yd, w), grouped by frequency.

    The block (:func:`~ncsftc_control.loop.closedloop.loop_blocks`) gives
    the initial state :math:`w_0` (``gains.loop_w0``) at ``t = 0``.
    """
    ref = loop_blocks(model, gains, dt=jls.dt)['reference']
    nout = ref.noutputs
    p = model.p
    q = nout - p
    y0 = np.asarray(ref.output(0.0, [], []), dtype=float)
    w0 = y0[p:]
    S = np.asarray(gains.S, dtype=float)
    Q = np.asarray(gains.Q, dtype=float)
    if q == 0 or S.size == 0:
        return [(0.0, y0)] if np.any(y0) else []
    evals, evecs = np.linalg.eig(S)
    if np.any(np.abs(evals.real) > 1e-9):
        raise ValueError(
            "the stationary tracking cost needs a persistent reference (an "
            f"exosystem S with imaginary eigenvalues); received eigenvalues "
            f"{evals}")
    coef = np.linalg.solve(evecs, w0.astype(complex))
    groups = {}
    for lam_k, vec, c in zip(evals, evecs.T, coef, strict=True):
        om = float(lam_k.imag)
        if om < -1e-12:
            continue
        term = vec * c * (1.0 if abs(om) <= 1e-12 else 2.0)
        key = round(max(om, 0.0), 12)
        groups[key] = groups.get(key, 0) + term
    out = []
    for om, what in groups.items():
        ph = np.concatenate([Q @ what, what])
        if np.any(np.abs(ph) > 0):
            out.append((om, ph.real.astype(complex) if om == 0 else ph))
    # check against the block itself at a few times
    for t in (0.37, 1.91):
        val = sum(np.real(ph * np.exp(1j * om * t)) for om, ph in out)
        got = np.asarray(ref.output(t, [], []), dtype=float)
        if not np.allclose(val, got, atol=1e-9 * max(1.0, np.abs(got).max())):
            raise ValueError("the reference block is not a sum of sinusoids of "
                             "its exosystem; the stationary cost cannot be "
                             "computed for it")
    return out


def stationary_inputs(model, gains, jls, scenario='case2-disturbed', *,
                      fault=True):
    r"""The persistent exogenous inputs of a scenario, for the stationary cost.

    * the reference: the reference block's sinusoids (its exosystem's
      imaginary eigenvalues), from the block's own initial state
      ``gains.loop_w0`` (``gains.w0`` when set: a set-point ``S = 0``
      with ``w0 = [0.5]`` is the constant 0.5);
    * the disturbance of the scenario: each sinusoid of a
      :class:`~ncsftc_control.blocks.faults.SinusoidalDisturbance` (its random
      phase does not change the stationary power);
    * the measurement noise: a :class:`~ncsftc_control.blocks.faults.GaussianNoise`
      with period equal to the step is white;
    * the fault, if `fault`: its final value, as a constant (through a
      channel of DC gain 1 it leaves no stationary error; this is checked,
      not assumed).

    Parameters
    ----------
    model : NCSModel
        The model the loop is built with.
    gains : LoopGains
        Loop gains (the reference exosystem ``S``, ``Q`` and its initial
        state ``w0``).
    jls : JumpLinearSystem
        The loop as a jump system (from
        :func:`~ncsftc_control.analysis.jumpsystem.loop_jump_system`), whose
        ``inputs`` order the result.
    scenario : str, optional
        One of :data:`~ncsftc_control.SCENARIOS`.
    fault : bool, optional
        Include the fault's final value.

    Returns
    -------
    sinusoids : list of (omega, What)
        In the order of ``jls.inputs``.
    noise_cov : ndarray, shape (nw, nw)
        Covariance of the white inputs per step (the measurement noise).

    """
    check_scenario(scenario)
    labels = list(jls.inputs)
    nw = len(labels)
    idx = {lab: i for i, lab in enumerate(labels)}
    sins = []
    ref_labels = ([f'yd[{i}]' for i in range(model.p)]
                  + [lab for lab in labels if lab.startswith('w[')])
    for om, ph in _reference_phasors(model, gains, jls):
        W = np.zeros(nw, dtype=complex)
        for lab, val in zip(ref_labels, ph, strict=False):
            W[idx[lab]] = val
        sins.append((om, W))
    exo = scenario_exogenous(model, scenario, 0)
    if fault:
        changes = [c for prof in exo['fault'] for c in prof.change_times]
        t_end = (max(changes) if changes else 0.0) + 1e3
        fval = np.array([float(prof(t_end)) for prof in exo['fault']])
        if np.any(fval != 0):
            W = np.zeros(nw, dtype=complex)
            for j, val in enumerate(fval):
                W[idx[f'f[{j}]']] = val
            sins.append((0.0, W))
    dist = exo['disturbance']
    if dist is not None:
        if not isinstance(dist, SinusoidalDisturbance):
            raise TypeError("the stationary cost needs a SinusoidalDisturbance; "
                            f"received {type(dist).__name__}")
        for ch in range(dist.Ed.shape[1]):
            for a, om in zip(dist.amplitudes, dist.omegas, strict=True):
                W = np.zeros(nw, dtype=complex)
                for i in range(model.n):
                    W[idx[f'd[{i}]']] = -1j * a * dist.Ed[i, ch]
                sins.append((float(om), W))
    cov = np.zeros((nw, nw))
    noise = exo['noise']
    if noise is not None:
        if not isinstance(noise, GaussianNoise):
            raise TypeError("the stationary cost needs a GaussianNoise; "
                            f"received {type(noise).__name__}")
        if not np.isclose(noise.period, jls.dt, rtol=1e-9):
            raise ValueError(
                f"the stationary cost needs white noise: a noise period equal "
                f"to the step h={jls.dt:g}; received period {noise.period:g}")
        for i, s in enumerate(noise.std):
            cov[idx[f'v[{i}]'], idx[f'v[{i}]']] = s ** 2
    return sins, cov


@_single_blas_thread
def analyze_network(model, gains, network, *, scenario='case2-disturbed',
                    variant='small-signal', compensation=True, tail=1e-9,
                    certificate=True, cost=True, lyapunov=True,
                    lyapunov_steps=20000, lyapunov_paths=16, seed=0,
                    max_states=4096):
    r"""Exact mean-square analysis of the standard sampled loop over a packet channel.

    Parameters
    ----------
    model : NCSModel
        The model the loop is built with (its ``lam`` is the rate of the
        observer's network model).
    gains : LoopGains
        Loop gains; ``gains.tau1`` must equal ``network.h``.
    network : NetworkSpec
        The packet channel (delay ``None`` means ``Exponential(model.lam)``).
    scenario : str, optional
        Whose disturbance, noise and fault drive the stationary cost.
    variant : {'small-signal', 'large-signal'}, optional
        Linearisation of :math:`g`.
    compensation : bool, optional
        If False, ``L3 = 0``.
    tail : float, optional
        Stationary tail probability at which the age chain is truncated.
    certificate, cost, lyapunov : bool, optional
        Compute the certificate, the stationary cost, the Lyapunov exponent.
    lyapunov_steps, lyapunov_paths, seed : int, optional
        Size and seed of the Lyapunov-exponent simulation.
    max_states : int, optional
        Largest age chain accepted (``protocol='last'``).

    Returns
    -------
    NetworkAnalysis
        Spectral radius, certificate, predicted tracking RMS and Lyapunov
        exponent.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.network import NetworkSpec, Exponential
    >>> from ncsftc_control.analysis.netanalysis import analyze_network
    >>> robot = nc.single_link_robot()
    >>> res = analyze_network(robot, nc.design_pole_placement(robot),
    ...                       NetworkSpec(Exponential(20.0)), cost=False,
    ...                       certificate=False, lyapunov=False)
    >>> res.K, res.mean_square_stable
    (14, False)

    """
    t0 = time.perf_counter()
    check_model(model)
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    if not isinstance(network, NetworkSpec):
        raise TypeError("network must be a NetworkSpec (a packet channel); "
                        f"received {type(network).__name__}")
    _check_linearization(variant)
    check_scenario(scenario)
    tail = as_scalar(tail, 'tail', positive=True)
    chain = age_chain(network, model=model, tail=tail, max_states=max_states)
    if chain.N != 1:
        raise ValueError("the analysis needs dt = h (arrivals resolved on the "
                         f"controller's grid); received N = h/dt = {chain.N}")
    jls = loop_jump_system(model, gains, chain.K, h=network.h, variant=variant,
                           compensation=compensation)
    op = MomentOperator(jls, chain.P, chain.age)
    pi = np.asarray(chain.pi)
    rho, einfo = spectral_radius(op, pi=pi)
    h = network.h
    out = {'rho': rho, 'ms_rate_per_s': float(np.log(rho) / (2 * h)),
           'mean_square_stable': bool(rho < 1)}
    cert = _certificate(op, rho, certificate)
    rms, cost_ok, cost_reason, cost_info = None, False, None, {}
    if not cost:
        cost_reason = 'not computed (cost=False)'
    elif rho >= 1:
        cost_reason = (f'not mean-square stable (rho = {rho:.6g} >= 1): the '
                       'stationary second moment is infinite')
    else:
        try:
            rms, cost_info = _stationary_cost(model, gains, jls, op, pi, rho,
                                              scenario)
            cost_ok = True
        except (ArithmeticError, ValueError, TypeError, np.linalg.LinAlgError) as exc:
            cost_reason = f'{type(exc).__name__}: {exc}'
    lyap = (None, None)
    if lyapunov:
        le, se = top_lyapunov_exponent(jls, np.asarray(chain.P),
                                       np.asarray(chain.age), pi,
                                       steps=lyapunov_steps,
                                       paths=lyapunov_paths, seed=seed)
        lyap = (le / h, se / h)
    info = {'eigen_method': einfo['method'], 'applications': op.applications,
            'chain': chain, 'jump_system': jls, **cost_info}
    return NetworkAnalysis(
        rho=rho, ms_rate_per_s=out['ms_rate_per_s'],
        mean_square_stable=out['mean_square_stable'], certificate=cert,
        K=int(chain.K), tail_mass=float(chain.tail_mass),
        mean_age_s=float(chain.mean_age_s), predicted_tracking_rms=rms,
        lyapunov_exponent_per_s=lyap[0], lyapunov_stderr_per_s=lyap[1],
        wall_s=time.perf_counter() - t0, variant=variant,
        protocol=network.protocol, h=h, info=info, cost_ok=cost_ok,
        cost_reason=cost_reason)


def _certificate(op, rho, wanted):
    """The coupled-Lyapunov certificate (without V), or why there is none."""
    none = {'ok': False, 'method': None, 'min_margin': None, 'min_eig_V': None,
            'iterations': 0}
    if not wanted:
        return {**none, 'reason': 'not computed (certificate=False)'}
    if rho >= 1:
        return {**none, 'reason': f'rho = {rho:.6g} >= 1: no certificate exists'}
    steps = int(min(1e6, max(20000, 2 * np.log(1e-12) / np.log(rho))))
    cert = lyapunov_certificate(op, maxiter=steps, rho=rho, tol=1e-8)
    return {k: v for k, v in cert.items() if k != 'V'}


def _stationary_cost(model, gains, jls, op, pi, rho, scenario):
    """Predicted tracking RMS per output and the cost's details."""
    sins, cov = stationary_inputs(model, gains, jls, scenario)
    # fault-estimation error fhat - f = Cf x - f
    Cfx = np.zeros((model.l, jls.nx))
    Cfx[:, :jls.nl] = jls.Cf
    Df = np.zeros((model.l, jls.nw))
    for j in range(model.l):
        Df[j, jls.inputs.index(f'f[{j}]')] = -1.0
    # enough fixed-point steps for rho**k to fall by 1e-12, whatever rho < 1
    steps = int(min(1e6, max(20000, 2 * np.log(1e-12) / np.log(rho))))
    mom = stationary_moments(op, jls, pi, sinusoids=sins, noise_cov=cov,
                             outputs={'fault': (Cfx, Df)}, maxiter=steps, rho=rho)
    rms = [float(v) for v in np.sqrt(np.maximum(np.diag(mom['error_cov']), 0))]
    frms = [float(v) for v in
            np.sqrt(np.maximum(np.diag(mom['output_covs']['fault']), 0))]
    return rms, {'cost_iterations': mom['iterations'],
                 'cost_applications': mom['applications'],
                 'cost_method': mom['method'], 'cost_residual': mom['residual'],
                 'error_mean_phasors': mom['error_mean_phasors'],
                 'predicted_fault_rms': frms}
