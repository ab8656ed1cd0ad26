# _commands.py - ncsftc design, analyze, diagnose and reproduce
"""The ``design``, ``analyze``, ``diagnose`` and ``reproduce`` commands."""

import os
import shutil
import sys
import tempfile

import numpy as np

from .._outputs import StagedOutputs as _Outputs
from .._outputs import dumps as _dumps
from .._validation import finite_or_none
from ..analysis.agechain import ChainTooLargeError
from ..analysis.netanalysis import analyze_network
from ..analysis.netdesign import design_for_network, design_to_dict
from ..blocks.scenarios import SCENARIOS
from ..diagnosis.evaluation import FilterEvaluator
from ..diagnosis.report import diagnosis_report, plot_detection_time, plot_roc
from ..diagnosis.runs import Diagnoser
from ..loop.montecarlo import Case, run_monte_carlo
from ..network.spec import network_spec
from ..studies.reproduce import CONFIGS, FIGURES, design_report, reproduce
from ._common import (
    _base_model,
    _check_distinct,
    _check_file,
    _check_folder,
    _check_timebase,
    _close,
    _connect,
    _default_gains,
    _loop_gains,
    _model_and_gains,
    _model_label,
    _out_files,
    _tau1_of,
    _tracked_outputs,
    _usage_error,
    _UsageError,
    _write_json,
)
from ._montecarlo import _check_engine

__all__ = []

#: The plots ``diagnose --out DIR`` writes.
DIAGNOSIS_PLOTS = ('roc.png', 'detection_time.png')


def _cmd_diagnose(args):
    # Checks the arguments and output paths first (one-line error, exit 2),
    # then calibrates, measures, and writes the JSON and plots together.

    if args.scenario == 'nofault':
        raise _UsageError("argument --scenario: expected a scenario with a fault "
                     "(case1, case2, case2-disturbed); received 'nofault'")
    _check_folder(args.out, '--out')
    _check_file(args.json, '--json', created=[args.out])
    _check_distinct(('--json', args.json),
                    *_out_files(args.out, DIAGNOSIS_PLOTS))
    for name in ('hold', 'isolation_delay'):
        val = getattr(args, name)
        if not np.isfinite(val) or val < 0:
            raise _UsageError(f"argument --{name.replace('_', '-')}: expected a "
                         f"number >= 0; received {val}")
    if args.duration <= args.window:
        raise _UsageError("argument --duration: expected a multiple of --dt longer "
                     f"than --window; received {args.duration}")
    engine = _check_engine(args.engine)
    model = _base_model(args)
    net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
    _check_timebase(args.dt, _tau1_of(args, None), args.duration, net)
    dg = Diagnoser(FilterEvaluator(), hold=args.hold,
                   isolation_delay=args.isolation_delay)
    client = _connect('diagnose', args.scheduler)
    try:
        report, study, _ = diagnosis_report(
            model, scenario=args.scenario, runs=args.runs, seed=args.seed,
            network=net, far_per_hour=args.far_per_hour,
            gains=_loop_gains(args, model, None), duration=args.duration,
            dt=args.dt, diagnoser=dg, window=args.window, scheduler=client,
            network_name=args.network, engine=engine)
    finally:
        _close(client)
    report['mean_delay_s'] = args.mean_delay
    report['protocol'] = args.protocol if args.network != 'mean' else None
    report['model'] = _model_label(args)
    with _Outputs() as out:
        if args.out:
            import matplotlib
            matplotlib.use('Agg')
            import matplotlib.pyplot as plt

            for name, plot in zip(DIAGNOSIS_PLOTS, (plot_roc, plot_detection_time),
                                  strict=True):
                ax = plot(study)
                ax.set_title(f"{args.scenario}/{args.network}: {args.runs} runs")
                out.figure(ax.figure, os.path.join(args.out, name), dpi=120,
                           bbox_inches='tight')
                plt.close(ax.figure)
            report['plots'] = [os.path.join(args.out, n)
                               for n in DIAGNOSIS_PLOTS]
        out.json(args.json, finite_or_none(report))
    print(_dumps({k: report[k] for k in (
        'runs', 'threshold', 'false_alarm_rate_per_hour',
        'detection_probability', 'detection_time_s', 'wall_s')}))
    return 0


def _cmd_design(args):
    _check_file(args.json, '--json')
    model = _base_model(args)
    outputs = _tracked_outputs(args, model)
    kw = {} if outputs is None else {'outputs': outputs}
    if args.network is None:
        report = (design_report() if args.model is None
                  else design_report(model, **kw))
    else:
        if args.network == 'mean':
            return _usage_error('design', "argument --network: a certified "
                                "design needs a packet channel; received 'mean'")
        if args.protocol != 'newest':
            return _usage_error('design', "argument --protocol: certified "
                                "designs support 'newest'; received "
                                f"{args.protocol!r}")
        net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
        say = None if args.no_progress else (
            lambda msg: print(msg, file=sys.stderr, flush=True))
        try:
            des = design_for_network(model, net, scenario=args.scenario,
                                     rho_max=args.rho_max, maxfev=args.maxfev,
                                     progress=say, **kw)
        except Exception as exc:  # noqa: BLE001 - reported as one line
            print(f"ncsftc design: failed: {exc}", file=sys.stderr)
            return 1
        report = design_to_dict(des.gains, des.model.lam, des.analysis)
        report.update({'network': args.network, 'mean_delay_s': args.mean_delay,
                       'protocol': args.protocol, 'scenario': args.scenario,
                       'rho_max': args.rho_max, 'start': des.start,
                       'design_wall_s': des.wall_s})
    report['model'] = _model_label(args)
    _write_json(args.json, report)
    print(_dumps(report))
    return 0


def _cmd_analyze(args):
    _check_file(args.json, '--json')
    _check_distinct(('--gains', args.gains), ('--json', args.json))
    if args.network == 'mean':
        return _usage_error('analyze', "argument --network: the analysis needs "
                            "a packet channel; received 'mean'")
    loaded = _model_and_gains(args)
    if isinstance(loaded, str):
        return _usage_error('analyze', loaded)
    model, gains = loaded
    net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
    if gains is None:
        gains = _default_gains(args, model)
    try:
        res = analyze_network(model, gains, net, scenario=args.scenario,
                              variant=args.variant)
        report = res.as_dict()
    except ChainTooLargeError as exc:
        # the exact chain is out of reach: say so and fall back to Monte Carlo
        print(f"ncsftc analyze: {exc}; falling back to {args.fallback_runs} "
              f"Monte Carlo runs of {args.fallback_duration:g} s",
              file=sys.stderr)
        mc = run_monte_carlo([Case('fallback', scenario=args.scenario,
                                   network=net, gains=gains, model=model)],
                             runs=args.fallback_runs,
                             duration=args.fallback_duration, progress=False)
        report = {k: None for k in (
            'rho', 'ms_rate_per_s', 'mean_square_stable', 'K', 'tail_mass',
            'mean_age_s', 'predicted_tracking_rms', 'lyapunov_exponent_per_s')}
        report.update({'certificate': {'ok': False, 'min_margin': None},
                       'wall_s': mc.wall_s, 'exact': False, 'note': str(exc),
                       'monte_carlo': {'runs': args.fallback_runs,
                                       'completed_runs': len(mc.per_run),
                                       'duration_s': args.fallback_duration,
                                       'stable_fraction': mc.stable_fraction()}})
    report.update({'network': args.network, 'mean_delay_s': args.mean_delay,
                   'protocol': args.protocol, 'scenario': args.scenario,
                   'gains': args.gains or 'default',
                   'model': _model_label(args)})
    report.setdefault('exact', True)
    _write_json(args.json, report)
    print(_dumps({k: report[k] for k in (
        'rho', 'ms_rate_per_s', 'mean_square_stable', 'certificate',
        'predicted_tracking_rms', 'lyapunov_exponent_per_s', 'wall_s')}))
    return 0


def _cmd_reproduce(args):
    # The figures, tables and JSON are made in a temporary folder inside the
    # target folder and moved into place together at the end.

    _check_folder(args.out, '--out')
    _check_file(args.json, '--json', created=[args.out])
    _check_distinct(('--json', args.json),
                    *_out_files(args.out, (*FIGURES, 'results.md')))
    with _Outputs() as staged:
        root = os.path.abspath(args.out)
        if not os.path.isdir(root):
            os.makedirs(root)
            staged._made.append(root)
        work = tempfile.mkdtemp(prefix='.ncsftc-', dir=root)
        try:
            json_tmp = os.path.join(work, '.results-json') if args.json else None
            out = reproduce(work, json_tmp, duration=args.duration,
                            scenarios=args.scenarios or SCENARIOS,
                            configs=args.configs or CONFIGS, seed=args.seed,
                            design=args.design.replace('-', ' '),
                            jobs=args.jobs, progress=not args.no_progress)
            if json_tmp:
                staged.file(json_tmp, args.json)
            for folder, _, files in os.walk(work):
                for name in files:
                    src = os.path.join(folder, name)
                    staged.file(src, os.path.join(
                        root, os.path.relpath(src, work)))
        finally:
            shutil.rmtree(work, ignore_errors=True)
    print(out['table'])
    print(out['targets_table'])
    print(f"{len(out['figures'])} figures in {args.out}; "
          f"{len(out['runs'])} runs in {out['elapsed_s']:.1f} s")
    return 1 if any(run['diverged'] for run in out['runs']
                    if run['config'] != 'paper-gains') else 0

