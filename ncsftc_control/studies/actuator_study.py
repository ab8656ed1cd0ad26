# actuator_study.py - actuator faults on the over-actuated hovercraft, with and without allocation
r"""Study: loss of effectiveness, then a stuck thruster, on the four-thruster hovercraft.

The loop (all blocks sampled at ``dt``)::

    reference [yd, w] ──────────────────────────────┐
    observer [xhat, fhat] ─> (fres) ─> ftc [tau] ─> allocation [u] ─> delay [z]
        ^                                                               │
        └── tauc = T u <── u        plant [y, ym] <── actuator [ua, za] ┘
    effectiveness [khat] <── fhat, ua

* the observer and the FTC law run on the generalised-force model
  (:func:`~ncsftc_control.actuators.vehicle.hovercraft_virtual`); the observer is fed
  the commanded generalised force :math:`T u`;
* the actuator block (:func:`~ncsftc_control.blocks.actuator.create_actuator_iosystem`)
  limits what the network delivers and applies the actuator faults;
* three ways from the law's :math:`\tau` to the thrusters (`variant`):

  ``'none'``
      no allocation: the fixed distribution :math:`u = T^+ \tau`; the
      additive fault estimate does all the fault-tolerant work and the limits
      are not known to the loop;
  ``'pinv'``
      the saturated pseudo-inverse of the estimated faulty matrix,
      :math:`\mathrm{sat}((T\,\mathrm{diag}(1 - \hat k))^+ \tau)`;
  ``'qp'``
      the QP allocation (:mod:`~ncsftc_control.actuators.allocation`) with the
      magnitude and rate limits and :math:`\hat k`.

  With :math:`\hat k` in the allocation the part of the fault estimate it
  explains is taken out of the law's compensation,
  :math:`f_{res} = \hat f + T\,\mathrm{diag}(\hat k) u_a` (otherwise the
  loss would be compensated twice: by the allocation and by
  :math:`-L_3 \hat f`).  :math:`\hat k` comes from the recursive
  effectiveness estimator
  (:func:`~ncsftc_control.actuators.estimation.create_effectiveness_estimator_iosystem`).

:func:`run_hovercraft_study` runs the variants and reports the tracking RMS
in each fault window, the peak thrust, the saturated fraction and the time
to recover; :func:`hovercraft_loop` builds one loop (one run or a batch of
runs through :class:`~ncsftc_control.loop.evaluator.LoopEvaluator`).
"""

import time as _time

import numpy as np
from control import interconnect, nlsys, ss

from .._batching import mark_batched
from .._validation import as_scalar
from ..actuators.allocation import create_allocation_iosystem
from ..actuators.estimation import (
    create_effectiveness_estimator_iosystem,
    create_isolating_estimator_iosystem,
    estimate_effectiveness,
)
from ..actuators.vehicle import hovercraft, hovercraft_limits, hovercraft_virtual
from ..blocks.actuator import (
    ActuatorFaultSet,
    ActuatorLimits,
    LockInPlace,
    LossOfEffectiveness,
    StuckAt,
    create_actuator_iosystem,
)
from ..blocks.controllers import create_ftc_iosystem
from ..blocks.delay import create_delay_iosystem
from ..blocks.faults import create_fault_iosystem, fault_change_times, no_fault
from ..blocks.observers import create_learning_observer_iosystem
from ..blocks.plant import create_plant_iosystem
from ..blocks.reference import create_reference_iosystem
from ..blocks.scenarios import SCENARIOS, scenario_exogenous
from ..design.gains import sine_exosystem
from ..design.lmi_loop import default_gains
from ..design.placement import design_pole_placement
from ..loop.closedloop import create_ncs_iosystem
from ..loop.evaluator import LoopEvaluator
from ..loop.simulation import compute_metrics, simulate
from ..robot import single_link_robot

__all__ = ['hovercraft_gains', 'hovercraft_faults', 'hovercraft_loop',
           'simulate_loop', 'run_hovercraft_study', 'robot_limit_study', 'VARIANTS',
           'FAULT_TIMES', 'ACTUATOR_SCENARIOS', 'actuator_scenario_faults',
           'run_actuator_scenario']

#: Ways from the law's generalised force to the thrusters.
VARIANTS = ('none', 'pinv', 'qp')

#: Onsets of the study's faults (s): 60 % loss on thruster 0, then thruster 2
#: stuck at 0.3 N.
FAULT_TIMES = (30.0, 60.0)


def hovercraft_gains(omega=0.2, radius=1.0, tau1=0.01):
    r"""Loop gains for the hovercraft tracking a circle of `radius` at `omega`.

    Pole placement on :func:`~ncsftc_control.actuators.vehicle.hovercraft_virtual`: the
    network filter's modes are kept near their own rate (-20 /s) so the
    gains stay moderate; the vehicle's closed-loop poles at -0.8 ... -1.8
    /s and the joint state/fault estimator's at -2 ... -4.5 /s.

    Parameters
    ----------
    omega : float, optional
        Angular rate of the circle (rad/s).
    radius : float, optional
        Radius (m); the reference is :math:`(r \sin\omega t, r\cos\omega t, 0)`.
    tau1 : float, optional
        Learning period (s).

    Returns
    -------
    LoopGains
        Gains designed on the generalised-force model.

    """
    model = hovercraft_virtual()
    S, _, _ = sine_exosystem(omega)
    Q = np.array([[radius, 0.0], [0.0, radius], [0.0, 0.0]])
    obs = [-2.0, -2.5, -3.0, -3.5, -4.0, -4.5, -2.2, -2.7, -3.2,
           -19.0, -20.0, -21.0]
    ctrl = [-0.8, -1.0, -1.2, -1.4, -1.6, -1.8, -19.0, -20.0, -21.0]
    return design_pole_placement(model, observer_poles=obs,
                                 controller_poles=ctrl, tau1=tau1, S=S, Q=Q)


def hovercraft_faults(faulty=True):
    """The study's actuator faults (:data:`FAULT_TIMES`).

    Parameters
    ----------
    faulty : bool, optional
        False gives the fault-free set.

    Returns
    -------
    ActuatorFaultSet
        The study's faults (loss of effectiveness, then a stuck thruster).

    """
    if not faulty:
        return ActuatorFaultSet(4)
    return ActuatorFaultSet(4, [LossOfEffectiveness(0, FAULT_TIMES[0], 0.6),
                                StuckAt(2, FAULT_TIMES[1], 0.3)])


def _static(fn, inputs, outputs, name, feedthrough):
    sys = nlsys(None, fn, inputs=inputs, outputs=outputs, name=name, dt=None)
    return mark_batched(sys, feedthrough=feedthrough)


def hovercraft_loop(variant='qp', *, faults=None, limits=None, gains=None,
                    dt=0.01, eps=1e-3, forgetting=0.998, effectiveness='estimated'):
    r"""Build the study's loop for one `variant` (see the module docstring).

    Parameters
    ----------
    variant : {'none', 'pinv', 'qp'}
        Allocation.
    faults : ActuatorFaultSet, optional
        Default :func:`hovercraft_faults`.
    limits : ActuatorLimits, optional
        Default :func:`~ncsftc_control.actuators.vehicle.hovercraft_limits`.
    gains : LoopGains, optional
        Default :func:`hovercraft_gains`.
    dt : float, optional
        Sample time (s).
    eps : float, optional
        Weight of the allocation's rate term.
    forgetting : float, optional
        Forgetting factor of the effectiveness estimator.
    effectiveness : {'estimated', 'isolated', 'true'}, optional
        Where :math:`\hat k` comes from: the recursive joint estimator
        (default,
        :func:`~ncsftc_control.actuators.estimation.create_effectiveness_estimator_iosystem`),
        the isolating estimator
        (:func:`~ncsftc_control.actuators.estimation.create_isolating_estimator_iosystem`),
        or the true faults (a stuck or floating actuator counts as a total
        loss; a perfect isolation, the best the allocation can do).

    Returns
    -------
    control.InterconnectedSystem
        Outputs ``y[i]``, ``yd[i]``, ``u[k]``, ``z[k]``, ``ua[k]``,
        ``fhat[j]``, ``khat[k]``.

    """
    if variant not in VARIANTS:
        raise ValueError(f"variant must be one of {list(VARIANTS)}; received "
                         f"{variant!r}")
    dt = as_scalar(dt, 'dt', positive=True)
    full, virt = hovercraft(), hovercraft_virtual()
    T = full.thrusters
    gains = hovercraft_gains() if gains is None else gains
    limits = hovercraft_limits() if limits is None else limits
    faults = hovercraft_faults() if faults is None else faults
    reference = create_reference_iosystem(gains.S, gains.Q, gains.loop_w0)
    exo = create_fault_iosystem(3, [no_fault()] * 3)
    plant = create_plant_iosystem(
        full, dt=dt, inputs=[f'za[{k}]' for k in range(4)]
        + [f'f[{j}]' for j in range(3)])
    delay = create_delay_iosystem(full, dt=dt)
    actuator = create_actuator_iosystem(4, limits=limits, faults=faults, dt=dt)
    observer = create_learning_observer_iosystem(
        virt, gains.L, gains.K1, gains.K2, gains.tau1, dt=dt,
        inputs=[f'ym[{i}]' for i in range(3)] + [f'tauc[{i}]' for i in range(3)])
    tauc = ss([], [], [], T, inputs=[f'u[{k}]' for k in range(4)],
              outputs=[f'tauc[{i}]' for i in range(3)], name='thrust', dt=None)
    if effectiveness == 'estimated':
        estimator = create_effectiveness_estimator_iosystem(
            full, forgetting=forgetting, dt=dt)
    elif effectiveness == 'isolated':
        estimator = create_isolating_estimator_iosystem(full, forgetting=forgetting,
                                                        dt=dt)
    elif effectiveness == 'true':
        estimator = _static(lambda t, x, u, params: _true_loss(faults, t, u),
                            [f'ua[{k}]' for k in range(4)],
                            [f'khat[{k}]' for k in range(4)], 'effectiveness', ())
    else:
        raise ValueError("effectiveness must be 'estimated', 'isolated' or 'true'; "
                         f"received {effectiveness!r}")
    with_khat = variant in ('pinv', 'qp')
    fin = 'fres' if with_khat else 'fhat'
    ftc = create_ftc_iosystem(
        virt, gains.L2, gains.L3, feedforward=gains.feedforward,
        inputs=[f'xhat[{i}]' for i in range(9)] + [f'{fin}[{j}]' for j in range(3)]
        + [f'ym[{i}]' for i in range(3)] + [f'yd[{i}]' for i in range(3)]
        + [f'w[{i}]' for i in range(2)],
        outputs='tau[{i}]')
    blocks = [reference, exo, plant, delay, actuator, observer, tauc, estimator, ftc]
    if variant == 'none':
        blocks.append(create_allocation_iosystem(
            T, method='pinv', virtual_input=True, dt=None,
            inputs=[f'tau[{i}]' for i in range(3)]))
    else:
        blocks.append(create_allocation_iosystem(
            T, limits=limits, eps=eps, method=variant, virtual_input=True,
            effectiveness='input', dt=dt,
            inputs=[f'tau[{i}]' for i in range(3)] + [f'khat[{k}]' for k in range(4)]))

        def fres(t, x, u, params):
            return u[:3] + T @ (u[3:7] * u[7:11])
        blocks.append(_static(
            fres, [f'fhat[{j}]' for j in range(3)] + [f'khat[{k}]' for k in range(4)]
            + [f'ua[{k}]' for k in range(4)], [f'fres[{j}]' for j in range(3)],
            'fres', range(11)))
    outputs = ([f'y[{i}]' for i in range(3)] + [f'yd[{i}]' for i in range(3)]
               + [f'u[{k}]' for k in range(4)] + [f'z[{k}]' for k in range(4)]
               + [f'ua[{k}]' for k in range(4)] + [f'fhat[{j}]' for j in range(3)]
               + [f'khat[{k}]' for k in range(4)])
    sys = interconnect(blocks, inplist=[], outlist=outputs, outputs=outputs,
                       name=f'hovercraft-{variant}', check_unused=False)
    sys.allocation = blocks[-2] if with_khat else blocks[-1]
    return sys


def _true_loss(faults, t, ua):
    k = np.zeros_like(ua)
    for flt in faults.faults:
        if flt.active(t):
            k[flt.actuator] = getattr(getattr(flt, 'k', None), 'at', lambda t: 1.0)(t)
    return k


def simulate_loop(sys, duration=100.0, runs=None):
    """Step a sampled loop with :class:`~ncsftc_control.loop.evaluator.LoopEvaluator`.

    Parameters
    ----------
    sys : control.InterconnectedSystem
        Sampled loop without external inputs.
    duration : float, optional
        Length (s).
    runs : int, optional
        R runs at once (states with a trailing runs axis); default one run.

    Returns
    -------
    T : ndarray, shape (N,)
        Times.
    Y : ndarray, shape (noutputs, N) or (noutputs, N, R)
        Outputs.

    """
    dt = sys.dt
    N = int(round(duration / dt)) + 1
    T = np.arange(N) * dt
    ev = LoopEvaluator(sys, runs=runs)
    tail = () if runs is None else (runs,)
    X = np.zeros((ev.nstates,) + tail)
    Y = np.empty((sys.noutputs, N) + tail)
    for k, t in enumerate(T):
        Y[:, k], X = ev.step(t, X)
    return T, Y


def _metrics(T, Y, limits, ref_rms=None):
    e = np.linalg.norm(Y[0:2] - Y[3:5], axis=0)       # position error (m)
    ua, z = Y[14:18], Y[10:14]
    windows = {'fault-free': (10.0, FAULT_TIMES[0]),
               'after LOE': FAULT_TIMES, 'after stuck': (FAULT_TIMES[1], T[-1] + 1)}
    out = {}
    for key, (a, b) in windows.items():
        sel = (T >= a) & (T < b)
        out[f'rms {key}'] = float(np.sqrt(np.mean(e[sel] ** 2)))
    base = out['rms fault-free'] if ref_rms is None else ref_rms
    for key, t0 in (('LOE', FAULT_TIMES[0]), ('stuck', FAULT_TIMES[1])):
        end = FAULT_TIMES[1] if key == 'LOE' else T[-1] + 1
        sel = (T >= t0) & (T < end)
        bad = np.flatnonzero(e[sel] > 3.0 * base)
        out[f'recover {key} (s)'] = (0.0 if bad.size == 0 else
                                     float(T[sel][bad[-1]] - t0 + (T[1] - T[0])))
        if bad.size and bad[-1] == sel.sum() - 1:
            out[f'recover {key} (s)'] = None            # not recovered
    out['peak |ua| (N)'] = float(np.max(np.abs(ua)))
    out['peak |u| (N)'] = float(np.max(np.abs(Y[6:10])))
    out['limit usage'] = float(np.max(limits.usage(ua)))
    out['saturated fraction'] = float(np.mean(np.any(np.abs(z - ua) > 1e-9, axis=0)))
    out['max |e| (m)'] = float(np.max(e[T >= 10.0]))
    out['khat final'] = Y[21:25, -1].round(3).tolist()
    return out


def run_hovercraft_study(duration=100.0, variants=VARIANTS, dt=0.01,
                         effectiveness=('estimated', 'isolated', 'true')):
    r"""Run the study: fault-free QP loop, then each variant with the faults.

    Parameters
    ----------
    duration : float, optional
        Length of each run (s), >= 70.
    variants : sequence of str, optional
        Subset of :data:`VARIANTS`.
    dt : float, optional
        Sample time (s).
    effectiveness : sequence of str, optional
        Sources of :math:`\hat k` for ``'pinv'`` and ``'qp'`` (see
        :func:`hovercraft_loop`).

    Returns
    -------
    dict
        ``'fault-free'`` and one entry per variant (``'pinv/true'`` ...): the metrics (tracking RMS
        of the position error in the windows 10-30 s, 30-60 s and 60-end,
        recovery times (the last time the error exceeds 3x the fault-free
        loop's RMS, after the onset; None if it never stays below), peak
        thrusts, limit usage, the fraction of samples where the actuator
        clipped the delivered signal, and the final :math:`\hat k`), plus
        ``'seconds'`` (wall time of each run).

    """
    limits = hovercraft_limits()
    gains = hovercraft_gains()
    res = {}
    t0 = _time.perf_counter()
    T, Y = simulate_loop(hovercraft_loop('qp', faults=hovercraft_faults(False),
                                         gains=gains, dt=dt), duration)
    res['fault-free'] = _metrics(T, Y, limits)
    res['fault-free']['seconds'] = _time.perf_counter() - t0
    base = res['fault-free']['rms fault-free']
    for variant in variants:
        for src in (('estimated',) if variant == 'none' else effectiveness):
            key = variant if variant == 'none' else f'{variant}/{src}'
            t0 = _time.perf_counter()
            T, Y = simulate_loop(hovercraft_loop(variant, gains=gains, dt=dt,
                                                 effectiveness=src), duration)
            res[key] = _metrics(T, Y, limits, ref_rms=base)
            res[key]['seconds'] = _time.perf_counter() - t0
    return res


def robot_limit_study(umax=1.0, duration=100.0, dt=0.01, gains=None):
    r"""The robot on Case 1 with a torque limit, with and without the limit-aware observer.

    Three sampled loops (:func:`~ncsftc_control.loop.closedloop.create_ncs_iosystem`
    with the plant's `limits` and the observer's `applied_input`): no limit;
    :math:`|u_a| \le` `umax` with the observer fed the commanded input; the
    same limit with the observer fed the applied input ``ua``.

    Parameters
    ----------
    umax : float, optional
        Torque limit (the plant's input units).
    duration : float, optional
        Length (s).
    dt : float, optional
        Sample time (s).
    gains : LoopGains, optional
        Default: pole placement (:func:`~ncsftc_control.design.design_pole_placement`).

    Returns
    -------
    dict
        Per loop (``'no limit'``, ``'limit, commanded u'``, ``'limit, applied ua'``):
        tracking RMS of :math:`y_0 - \sin t` over 60 s to the end, the mean
        fault-estimate error over the same window (the fault is 1.5), the
        fraction of samples where the actuator saturates, and the peak
        commanded :math:`|u|`.

    """
    robot = single_link_robot()
    gains = design_pole_placement(robot) if gains is None else gains
    out = {}
    for key, lim, applied in (('no limit', None, False),
                              ('limit, commanded u', umax, False),
                              ('limit, applied ua', umax, True)):
        limits = None if lim is None else ActuatorLimits(1, umax=lim)
        plant = (create_plant_iosystem(robot, dt=dt, limits=limits)
                 if limits else None)
        obs = (create_learning_observer_iosystem(
            robot, gains.L, gains.K1, gains.K2, gains.tau1, dt=dt,
            applied_input=True) if applied else None)
        sys = create_ncs_iosystem(robot, gains=gains, dt=dt, scenario='case1',
                                  plant=plant, observer=obs,
                                  outputs=['y[0]', 'fhat[0]', 'u[0]', 'z[0]'])
        T, Y = simulate_loop(sys, duration)
        sel = T >= 60.0
        out[key] = {
            'rms 60-end': float(np.sqrt(np.mean((Y[0, sel] - np.sin(T[sel])) ** 2))),
            'fhat error 60-end': float(np.mean(Y[1, sel]) - 1.5),
            'saturated fraction': (0.0 if lim is None else
                                   float(np.mean(np.abs(Y[3]) > lim))),
            'peak |u|': float(np.max(np.abs(Y[2]))),
        }
    return out


#: Actuator-fault scenarios of the command line: 60 % loss of effectiveness
#: on input 0 from 20 s; input 0 locked in place from 50 s.
ACTUATOR_SCENARIOS = ('loe', 'stuck')


def actuator_scenario_faults(model, scenario):
    """The actuator faults of a named scenario (:data:`ACTUATOR_SCENARIOS`), else none.

    Parameters
    ----------
    model : NCSModel
        The plant.
    scenario : str
        Scenario name.

    Returns
    -------
    list of ActuatorFault
        The faults of the scenario.

    """
    if scenario == 'loe':
        return [LossOfEffectiveness(0, 20.0, 0.6)]
    if scenario == 'stuck':
        return [LockInPlace(0, 50.0)]
    return []


def run_actuator_scenario(model, scenario, *, gains=None, umax=None, rate=None,
                          duration=100.0, dt=0.0, seed=0):
    r"""One run of the standard loop with actuator limits and/or actuator faults.

    The plant gets the limits (``|u_a| <= umax``, rate ``rate``) and the
    scenario's actuator faults (:func:`actuator_scenario_faults`); the
    learning observer is fed the applied command ``ua``.  For ``'loe'`` and
    ``'stuck'`` there is no additive fault; other scenario names keep their
    additive fault, disturbance and noise.  Lock-in-place and a rate limit
    need a sampled loop: ``dt = 0`` then becomes 0.01 (reported in
    ``note``).

    Parameters
    ----------
    model : NCSModel
        The plant.
    scenario : str
        :data:`ACTUATOR_SCENARIOS` or :data:`~ncsftc_control.blocks.scenarios.SCENARIOS`.
    gains : LoopGains, optional
        Default :func:`~ncsftc_control.design.lmi_loop.default_gains`.
    umax, rate : float, optional
        Magnitude and rate limit of every input (default none).
    duration : float, optional
        Length (s).
    dt : float, optional
        0 (continuous) or the sample time.
    seed : int, optional
        Seed of the scenario's disturbance and noise.

    Returns
    -------
    dict
        ``metrics`` (:func:`~ncsftc_control.loop.simulation.compute_metrics` plus
        ``saturated_fraction``, ``peak_ua`` and, for ``'loe'``/``'stuck'``,
        ``effectiveness_estimate``:
        :func:`~ncsftc_control.actuators.estimation.estimate_effectiveness`
        over the last 20 s) and the signals ``t``, ``y``, ``yd``, ``fhat``,
        ``u``, ``ua``.

    """
    if scenario not in ACTUATOR_SCENARIOS + tuple(SCENARIOS):
        raise ValueError(f"scenario must be one of "
                         f"{list(ACTUATOR_SCENARIOS) + list(SCENARIOS)}; received "
                         f"{scenario!r}")
    gains = default_gains(model) if gains is None else gains
    faults = actuator_scenario_faults(model, scenario)
    limits = (ActuatorLimits(model.m, umax=umax, rate=rate)
              if umax is not None or rate is not None else None)
    note = None
    if dt == 0 and (scenario == 'stuck' or rate is not None):
        dt, note = 0.01, ("a lock-in-place fault or a rate limit needs a sampled "
                          "loop: dt=0 was replaced by dt=0.01")
    base = 'nofault' if scenario in ACTUATOR_SCENARIOS else scenario
    exo = scenario_exogenous(model, base, seed)
    plant = create_plant_iosystem(model, dt=dt, limits=limits,
                                  actuator_faults=faults or None,
                                  disturbance=exo['disturbance'] is not None,
                                  noise=exo['noise'] is not None)
    tau1 = gains.tau1
    K2 = gains.K2
    obs = create_learning_observer_iosystem(model, gains.L, gains.K1, K2, tau1,
                                            dt=dt, applied_input=True)
    m, p, l = model.m, model.p, model.l
    outs = ([f'y[{i}]' for i in range(p)] + [f'yd[{i}]' for i in range(p)]
            + [f'f[{j}]' for j in range(l)] + [f'fhat[{j}]' for j in range(l)]
            + [f'u[{k}]' for k in range(m)] + [f'ua[{k}]' for k in range(m)]
            + [f'z[{k}]' for k in range(m)])
    sys = create_ncs_iosystem(model, gains=gains, scenario=base, seed=seed, dt=dt,
                              plant=plant, observer=obs, outputs=outs)
    T = (np.arange(int(round(duration / dt)) + 1) * dt if dt else
         np.linspace(0.0, duration, int(round(duration / 0.01)) + 1))
    resp = simulate(sys, T)
    Y = resp.outputs
    t = resp.time
    o = np.cumsum([0, p, p, l, l, m, m, m])
    sig = {k: Y[o[i]:o[i + 1]] for i, k in enumerate(
        ('y', 'yd', 'f', 'fhat', 'u', 'ua', 'z'))}
    changes = sorted(set(fault_change_times(exo['fault']))
                     | {f.time for f in faults})
    metrics = compute_metrics(t, sig['y'], sig['yd'], sig['f'], sig['fhat'],
                              sig['u'], changes, False)
    metrics['saturated_fraction'] = (
        0.0 if limits is None else
        float(np.mean(np.any(np.abs(sig['z'] - sig['ua']) > 1e-9, axis=0))))
    metrics['peak_ua'] = float(np.max(np.abs(sig['ua'])))
    if faults:
        sel = t >= t[-1] - 20.0
        est = estimate_effectiveness(sig['fhat'][:, sel].T, sig['ua'][:, sel].T,
                                     model.B, model.E)
        metrics['effectiveness_estimate'] = est['k'].tolist()
    if note:
        metrics['note'] = note
    sig['t'] = t
    return {'metrics': metrics, **sig}
