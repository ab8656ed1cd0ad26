# _montecarlo.py - ncsftc montecarlo: the loop over many seeds
"""The ``montecarlo`` command: Monte Carlo runs of the loop, in-process or on
a dask cluster, with the exact mean-square rho of the case when it exists.
"""

import os
import sys

import numpy as np

from .._outputs import StagedOutputs as _Outputs
from .._outputs import dumps as _dumps
from .._validation import finite_or_none
from ..analysis.agechain import ChainTooLargeError
from ..analysis.netanalysis import analyze_network
from ..blocks.actuator import ActuatorLimits
from ..blocks.observers import create_learning_observer_iosystem
from ..blocks.plant import create_plant_iosystem
from ..loop.batch import simulate_batch
from ..loop.compiled import check_engine
from ..loop.montecarlo import Case, plot_bands, run_monte_carlo
from ..network.spec import NetworkSpec, network_spec
from ..studies.actuator_study import actuator_scenario_faults
from ._common import (
    _check_distinct,
    _check_file,
    _check_folder,
    _check_timebase,
    _close,
    _connect,
    _loop_gains,
    _model_and_gains,
    _model_label,
    _one_line,
    _out_files,
    _rms_windows,
    _tau1_of,
    _UsageError,
    _write_json,
)

__all__ = []

#: The files ``--out DIR`` receives.
BAND_FILES = ('track_err_bands.png', 'fhat_bands.png', 'bands.npz')


def _network_rho(model, gains, net):
    """Rho of the case's loop over its channel (None for the filter or 'last')."""
    if not isinstance(net, NetworkSpec):
        return None, 'the mean-value filter has no packets: no jump system'
    try:
        res = analyze_network(model, gains, net, certificate=False, cost=False,
                              lyapunov=False)
    except (ChainTooLargeError, ValueError) as exc:
        return None, str(exc)
    return res.rho, None


def _tracking_tol(args, model):
    """``--tracking-tol``: None, one value, or one per output of `model`."""
    tol = args.tracking_tol
    if tol is None:
        return None
    if args.scenario in ('loe', 'stuck') or args.limits is not None:
        raise _UsageError("argument --tracking-tol: the actuator runs (--scenario "
                          "loe/stuck, --limits) report no tracking_fraction; "
                          f"received {' '.join(f'{v:g}' for v in tol)}")
    if len(tol) not in (1, model.p):
        raise _UsageError(f"argument --tracking-tol: expected one value or "
                          f"{model.p} (one per output of the model); received "
                          f"{len(tol)}")
    return tol[0] if len(tol) == 1 else list(tol)


def _cmd_montecarlo(args):
    _check_folder(args.out, '--out')
    _check_file(args.json, '--json', created=[args.out])
    _check_distinct(('--gains', args.gains), ('--json', args.json),
                    *_out_files(args.out, BAND_FILES))
    loaded = _model_and_gains(args)
    if isinstance(loaded, str):
        raise _UsageError(loaded)
    model, gains = loaded
    net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
    _check_timebase(args.dt, _tau1_of(args, gains), args.duration, net)
    tol = _tracking_tol(args, model)
    if args.scenario in ('loe', 'stuck') or args.limits is not None:
        return _cmd_montecarlo_actuators(args, model, _loop_gains(args, model, gains),
                                         net)
    if args.scheduler is not None and args.workers not in (None, 1):
        raise _UsageError("argument --workers: local worker processes exclude "
                          f"--scheduler; received --workers {args.workers}")
    _check_engine(args.engine)
    client = _connect('montecarlo', args.scheduler)
    try:
        gains = _loop_gains(args, model, gains)
        case = Case(name=f"{args.scenario}/{args.network}",
                    scenario=args.scenario, network=net, gains=gains,
                    model=model)
        res = run_monte_carlo([case], runs=args.runs, seed=args.seed,
                              duration=args.duration, dt=args.dt,
                              scheduler=client,
                              workers=args.workers if client is None else None,
                              chunk_size=args.chunk_size,
                              progress=not args.no_progress,
                              windows=_rms_windows(args),
                              tracking_tol=tol, engine=args.engine)
    finally:
        _close(client)
    summary = res.summary(case.name)
    metrics = {name: {k: s[k] for k in ('mean', 'p05', 'p50', 'p95')}
               for name, s in summary['metrics'].items()}
    per_run = [{k: v for k, v in row.items()
                if k not in ('case', 'scenario', 'network', 'gains')}
               for row in res.per_run]
    report = {'model': _model_label(args),
              'runs': args.runs, 'seed': args.seed, 'scenario': args.scenario,
              'network': args.network, 'mean_delay_s': args.mean_delay,
              'protocol': args.protocol if args.network != 'mean' else None,
              'duration_s': args.duration, 'dt': args.dt, 'tau1': gains.tau1,
              'engine': res.engine, 'wall_s': res.wall_s,
              'simulated_s': res.simulated_s,
              # the fractions are over the completed runs (a failed chunk's
              # runs are listed in 'failed', not counted)
              'completed_runs': summary['completed_runs'],
              'failed_runs': sum(len(f['runs']) for f in res.failed),
              'stable_fraction': summary['stable_fraction'],
              'stable_runs': summary['stable_runs'],
              'diverged_runs': summary['diverged_runs'],
              **{k: summary[k] for k in ('tracking_fraction', 'tracking_runs',
                                         'tracking_tol', 'tracking_window')},
              'metrics': metrics, 'failed': res.failed, 'per_run': per_run}
    rho, why = _network_rho(model, gains, net)
    report['rho'] = rho
    report['mean_square_stable'] = None if rho is None else bool(rho < 1)
    if why:
        report['rho_note'] = why
    report = finite_or_none(report)
    with _Outputs() as out:
        out.json(args.json, report)
        if args.out:

            import matplotlib
            matplotlib.use('Agg')
            import matplotlib.pyplot as plt
            for signal in ('track_err', 'fhat'):
                ax = plot_bands(res, signal)
                ax.set_title(f"{case.name}: {args.runs} runs")
                out.figure(ax.figure, os.path.join(args.out,
                                                   f'{signal}_bands.png'),
                           dpi=120, bbox_inches='tight')
                plt.close(ax.figure)
            b = res.bands[case.name]
            out.npz(os.path.join(args.out, 'bands.npz'), t=b['t'],
                    track_err=b['track_err'], fhat=b['fhat'])
    print(_dumps({k: report[k] for k in ('runs', 'completed_runs', 'seed',
                                         'scenario', 'network', 'wall_s',
                                         'stable_fraction', 'tracking_fraction',
                                         'rho')}))
    if res.failed:
        print(f"ncsftc montecarlo: {len(res.failed)} chunk(s) failed, "
              f"{report['failed_runs']} of {args.runs} runs missing (listed "
              f"in 'failed'); first: {_one_line(res.failed[0]['error'])}",
              file=sys.stderr)
    return 0 if not res.failed else 1


def _check_engine(engine):
    # --engine compiled without numba: a usage error naming the extra
    try:
        return check_engine(engine)
    except ImportError as exc:
        raise _UsageError(f"argument --engine: {exc}") from None


def _cmd_montecarlo_actuators(args, model, gains, net):
    # montecarlo --scenario loe|stuck and/or --limits UMAX: the batch engine
    # with the plant's actuator limits and faults and the observer on ua
    faults = actuator_scenario_faults(model, args.scenario)
    limits = (None if args.limits is None
              else ActuatorLimits(model.m, umax=args.limits))
    base = 'nofault' if args.scenario in ('loe', 'stuck') else args.scenario
    plant = create_plant_iosystem(
        model, dt=args.dt, limits=limits, actuator_faults=faults or None,
        disturbance=base == 'case2-disturbed', noise=base == 'case2-disturbed')
    obs = create_learning_observer_iosystem(model, gains.L, gains.K1, gains.K2,
                                            gains.tau1, dt=args.dt,
                                            applied_input=True)
    res = simulate_batch(model, runs=args.runs, seed=args.seed, scenario=base,
                         gains=gains, network=net, duration=args.duration,
                         dt=args.dt, plant=plant, observer=obs, store=(),
                         engine=_check_engine(args.engine))
    names = [k for k in res.metrics[0] if k.startswith('track_rms')] + ['peak_u']
    metrics = {}
    for name in names:
        vals = np.array([np.nan if v is None else v for v in
                         (np.ravel(row[name])[0] for row in res.metrics)],
                        dtype=float)
        ok = vals[np.isfinite(vals)]
        metrics[name] = ({'mean': float(ok.mean()),
                          **{f'p{q:02d}': float(np.percentile(ok, q))
                             for q in (5, 50, 95)}} if ok.size else None)
    report = finite_or_none({
        'model': _model_label(args),
        'runs': args.runs, 'seed': args.seed, 'scenario': args.scenario,
        'limits': args.limits, 'network': args.network,
        'mean_delay_s': args.mean_delay, 'duration_s': args.duration,
        'dt': args.dt, 'engine': 'batch', 'wall_s': res.wall_s,
        'completed_runs': args.runs,
        'stable_fraction': float(1.0 - np.mean(res.diverged)),
        'metrics': metrics,
        'per_run': [{k: row[k] for k in names} for row in res.metrics]})
    _write_json(args.json, report)
    print(_dumps({k: report[k] for k in ('runs', 'seed', 'scenario', 'limits',
                                         'network', 'wall_s', 'stable_fraction')}))
    return 0

