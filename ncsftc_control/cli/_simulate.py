# _simulate.py - ncsftc simulate: one run of the loop
"""The ``simulate`` command: one run through ``interconnect``, the batched
engine, a packet channel, or the plant with actuator limits and faults.
"""

import numpy as np

from .._outputs import StagedOutputs as _Outputs
from .._outputs import dumps as _dumps
from ..blocks.faults import fault_change_times
from ..blocks.scenarios import scenario_exogenous
from ..loop.batch import simulate_batch, simulate_interconnect
from ..loop.simulation import compute_metrics, run_scenario
from ..network.spec import network_spec
from ..studies.actuator_study import run_actuator_scenario
from ._common import (
    _check_distinct,
    _check_file,
    _check_timebase,
    _loop_gains,
    _model_and_gains,
    _model_label,
    _rms_windows,
    _tau1_of,
    _UsageError,
)
from ._montecarlo import _check_engine

__all__ = []


def _cmd_simulate(args):
    _check_file(args.json, '--json')
    _check_file(args.npz, '--npz')
    _check_distinct(('--gains', args.gains), ('--json', args.json),
                    ('--npz', args.npz))
    loaded = _model_and_gains(args)
    if isinstance(loaded, str):
        raise _UsageError(loaded)
    args.plant, args.gains_obj = loaded
    engine = (getattr(args, 'engine', 'interconnect') != 'interconnect'
              or getattr(args, 'network', 'mean') != 'mean')
    net = network_spec(args.network) if engine else None
    dt = 0.01 if engine and args.dt == 0 else args.dt
    _check_timebase(dt, _tau1_of(args, args.gains_obj), args.duration, net)
    args.gains_obj = _loop_gains(args, args.plant, args.gains_obj)
    if args.scenario in ('loe', 'stuck') or args.limits is not None:
        return _cmd_simulate_actuators(args)
    if engine:
        return _cmd_simulate_engine(args)
    res = run_scenario(args.scenario, duration=args.duration, dt=args.dt,
                       seed=args.seed, model=args.plant, gains=args.gains_obj,
                       windows=_rms_windows(args))
    metrics = dict(res.metrics)
    metrics.update({'model': _model_label(args),
                    'scenario': args.scenario, 'duration_s': args.duration,
                    'seed': args.seed, 'dt': args.dt,
                    'tau1': args.gains_obj.tau1,
                    'diverged_at': res.diverged_at})
    with _Outputs() as out:
        out.json(args.json, metrics)
        if args.npz:
            out.npz(args.npz, t=res.t, y=res.y, fhat=res.fhat, u=res.u,
                    f=res.f, yd=res.yd)
    print(_dumps(metrics))
    return 1 if res.diverged else 0


def _cmd_simulate_actuators(args):
    # simulate --scenario loe|stuck and/or --limits UMAX: the plant with
    # actuator limits and faults, the observer fed the applied command ua
    if args.engine != 'interconnect' or args.network != 'mean':
        raise _UsageError("--scenario loe/stuck and --limits run the "
                          "interconnect engine on the mean-value filter; "
                          f"received --engine {args.engine} --network "
                          f"{args.network}")
    res = run_actuator_scenario(args.plant, args.scenario, gains=args.gains_obj,
                                umax=args.limits, duration=args.duration,
                                dt=args.dt, seed=args.seed)
    metrics = dict(res['metrics'])
    metrics.update({'model': _model_label(args),
                    'scenario': args.scenario, 'duration_s': args.duration,
                    'seed': args.seed, 'dt': args.dt, 'limits': args.limits})
    with _Outputs() as out:
        out.json(args.json, metrics)
        if args.npz:
            out.npz(args.npz, **{k: res[k] for k in ('t', 'y', 'yd', 'fhat', 'u',
                                                     'ua')})
    print(_dumps(metrics))
    return 0


def _cmd_simulate_engine(args):
    # simulate --engine batch and/or --network NAME: one run of the sampled
    # loop, by the batched engine or through interconnect.
    model = args.plant
    changes = fault_change_times(
        scenario_exogenous(model, args.scenario, args.seed)['fault'])
    gains = args.gains_obj
    dt, note = args.dt, None
    if dt == 0:
        dt = 0.01
        note = (f"--engine {args.engine} --network {args.network} runs the "
                "sampled loop: dt=0 was replaced by dt=0.01")
    net = network_spec(args.network)
    if args.engine in ('batch', 'compiled'):
        res = simulate_batch(model, runs=[0], seed=args.seed,
                             scenario=args.scenario, gains=gains, network=net,
                             duration=args.duration, dt=dt,
                             store=('y', 'yd', 'f', 'fhat', 'u'), metrics=False,
                             engine=_check_engine(
                                 'numpy' if args.engine == 'batch' else 'compiled'))
        diverged = bool(res.diverged[0])
        nk = res.t.size if not diverged else max(2, int(
            np.sum(res.t < res.diverged_at[0])))
        out = {k: res.signals[k][0][:, :nk] for k in ('y', 'yd', 'f', 'fhat',
                                                    'u')}
        out['t'] = res.t[:nk]
        metrics = compute_metrics(out['t'], out['y'], out['yd'], out['f'],
                                  out['fhat'], out['u'], changes, diverged,
                                  windows=_rms_windows(args),
                                  duration=args.duration)
        diverged_at = float(res.diverged_at[0]) if diverged else None
    else:
        out = simulate_interconnect(model, gains=gains, scenario=args.scenario,
                                    seed=args.seed, network=net,
                                    duration=args.duration, dt=dt)
        diverged, diverged_at = out['diverged'], out['diverged_at']
        metrics = compute_metrics(out['t'], out['y'], out['yd'], out['f'],
                                  out['fhat'], out['u'], changes, diverged,
                                  windows=_rms_windows(args),
                                  duration=args.duration)
    metrics.update({'model': _model_label(args),
                    'scenario': args.scenario, 'duration_s': args.duration,
                    'seed': args.seed, 'dt': dt, 'tau1': gains.tau1,
                    'engine': args.engine, 'network': args.network,
                    'diverged_at': diverged_at})
    if note:
        metrics['note'] = note
    with _Outputs() as staged:
        staged.json(args.json, metrics)
        if args.npz:
            staged.npz(args.npz, t=out['t'], y=out['y'], fhat=out['fhat'],
                       u=out['u'], f=out['f'], yd=out['yd'])
    print(_dumps(metrics))
    return 1 if diverged else 0

