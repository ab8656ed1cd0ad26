# cli.py - the ncsftc command line
"""The ``ncsftc`` command line: ``simulate``, ``design``, and the other jobs.

Each subcommand is one ``_cmd_*`` function registered in :func:`build_parser`.

Every command checks its arguments and output paths before any work and
answers a bad one with a one-line usage error and exit status 2 (no
traceback).  The folder of an output file must exist (it is not created);
a folder given with ``--out`` is created if missing (its parent must exist);
a path that is a folder where a file is expected is refused.  Outputs are
written to temporary files in their target folders and renamed into place
together at the end, so a failing command leaves none of them and never
truncates an existing file.
"""

import argparse
import json
import sys

import numpy as np

from ._outputs import StagedOutputs as _Outputs
from ._outputs import json_default as _json_default

__all__ = ['main', 'build_parser']


class _UsageError(Exception):
    """A usage error: printed as one line, exit status 2."""


def _usage_error(command, message):
    print(f"ncsftc {command}: error: {_one_line(message)}", file=sys.stderr)
    return 2


def _one_line(message):
    return ' '.join(str(message).split())


def _check_file(path, option, *, created=()):
    """Raise _UsageError unless `path` can be written as a file.

    Its folder must exist and be writable (it is not created), unless it is
    one of the folders in `created` (an --out folder the command creates).
    """
    import os
    if path is None:
        return
    if os.path.isdir(path):
        raise _UsageError(f"argument {option}: expected a file path; received the "
                     f"folder {path!r}")
    folder = os.path.dirname(os.path.abspath(path))
    if folder in [os.path.abspath(c) for c in created if c]:
        return
    if not os.path.isdir(folder):
        raise _UsageError(f"argument {option}: expected a file in an existing "
                     f"folder (folders of files are not created); received "
                     f"{path!r}")
    if not os.access(folder, os.W_OK):
        raise _UsageError(f"argument {option}: expected a file in a writable "
                     f"folder; received {path!r}")


def _check_folder(path, option):
    """Raise _UsageError unless `path` is a writable folder or can be created in one."""
    import os
    if path is None:
        return
    out = os.path.abspath(path)
    if os.path.exists(out) and not os.path.isdir(out):
        raise _UsageError(f"argument {option}: expected a folder; received the file "
                     f"{path!r}")
    target = out if os.path.isdir(out) else os.path.dirname(out)
    if not os.path.isdir(target) or not os.access(target, os.W_OK):
        raise _UsageError(f"argument {option}: expected a folder that exists or can "
                     f"be created in an existing, writable folder; received "
                     f"{path!r}")


def _json_path_problem(path, option='--json'):
    """None if `path` can be written as a file, else the one-line reason."""
    try:
        _check_file(path, option)
    except _UsageError as exc:
        return str(exc)
    return None


def _write_json(path, data):
    # Serialise first, then a temporary file renamed into place.
    with _Outputs() as out:
        out.json(path, data)


#: Schemes of dask.distributed addresses accepted by ``--scheduler``.
_SCHEMES = ('tcp', 'tls', 'ws', 'wss', 'ucx')


def _scheduler_address(text):
    """The argparse type of ``--scheduler``: ``[scheme://]host:port``."""
    import re
    m = re.fullmatch(r'(?:([a-z]+)://)?(\[[0-9A-Fa-f:.]+\]|[A-Za-z0-9._-]+)'
                     r':([0-9]{1,5})', text.strip())
    if not m or (m.group(1) and m.group(1) not in _SCHEMES) \
            or not 0 < int(m.group(3)) < 65536:
        raise argparse.ArgumentTypeError(
            "expected a dask scheduler address [scheme://]host:port with "
            f"scheme one of {', '.join(_SCHEMES)} and port 1-65535 (e.g. "
            f"tcp://127.0.0.1:8786); received {text!r}")
    return text.strip()


def _connect(command, address):
    """A client of the scheduler `address` (None: in-process), or _UsageError."""
    if address is None:
        return None
    from .loop.montecarlo import connect_scheduler
    try:
        return connect_scheduler(address, timeout=5.0)
    except (ConnectionError, OSError, TimeoutError) as exc:
        raise _UsageError(f"argument --scheduler: {exc}") from None


def _close(client):
    if client is not None:
        client.close(timeout=2)


def _check_timebase(dt, tau1, duration, network=None, *, step=0.01):
    """Raise _UsageError unless the loop can run: dt divides tau1, h and duration."""
    from ._validation import multiple_of
    if dt:
        try:
            multiple_of(tau1, dt, 'tau1', 'dt')
        except ValueError:
            raise _UsageError(f"argument --dt: expected a sample time that divides "
                         f"the learning period --tau1={tau1:g} (tau1/dt an "
                         f"integer); received {dt:g}") from None
        h = getattr(network, 'h', None)
        if h is not None:
            try:
                multiple_of(h, dt, 'h', 'dt')
            except ValueError:
                raise _UsageError(f"argument --dt: expected a sample time that "
                             f"divides the channel's period h={h:g}; received "
                             f"{dt:g}") from None
    base = dt if dt else step
    try:
        multiple_of(duration, base, 'duration', 'dt')
    except ValueError:
        raise _UsageError(f"argument --duration: expected a multiple of "
                     f"{'--dt' if dt else 'the output step'}={base:g}; "
                     f"received {duration:g}") from None


def _loop_gains(args, model, gains):
    """The gains of the run: --gains, or the default design for --tau1."""
    from .loop.closedloop import default_gains
    tau1 = getattr(args, 'tau1', None)
    if gains is not None:
        if tau1 is not None and not np.isclose(tau1, gains.tau1):
            raise _UsageError(f"argument --tau1: the design in --gains has "
                         f"tau1={gains.tau1:g}; received {tau1:g} (omit "
                         "--tau1 or design for it)")
        return gains
    return default_gains(model) if tau1 is None else default_gains(model, tau1)


def _model_and_gains(args):
    """The robot and the gains of ``--gains FILE`` (None: default), or a str error."""
    from .robot import single_link_robot
    model = single_link_robot()
    if not getattr(args, 'gains', None):
        return model, None
    loaded = _load_design(args.gains, model)
    if isinstance(loaded, str):
        return loaded
    gains, model = loaded
    return model, gains


def _load_design(path, model):
    """(gains, model) from a design JSON (``ncsftc design --json``), or a str error."""
    from .analysis.netdesign import design_from_dict
    try:
        with open(path, encoding='utf-8') as fh:
            data = json.load(fh)
    except (OSError, ValueError) as exc:
        return f"argument --gains: cannot read a design JSON from {path!r} ({exc})"
    try:
        return design_from_dict(data, model)
    except (ValueError, TypeError) as exc:
        return f"argument --gains: {path!r} is not a design for this model: {exc}"


def _positive_float(text):
    try:
        val = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive number; received {text!r}") from None
    if not np.isfinite(val) or val <= 0:
        raise argparse.ArgumentTypeError(
            f"expected a positive number; received {text!r}")
    return val


def _sample_time(text):
    try:
        val = float(text)
    except ValueError:
        val = None
    if val is None or not np.isfinite(val) or val < 0:
        raise argparse.ArgumentTypeError(
            "expected 0 (continuous time) or a positive sample time; "
            f"received {text!r}")
    return val


def _nonneg_int(text):
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer; received {text!r}") from None
    if val < 0:
        raise argparse.ArgumentTypeError(
            f"expected a non-negative integer; received {text!r}")
    return val


def _positive_int(text):
    try:
        val = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer; received {text!r}") from None
    if val <= 0:
        raise argparse.ArgumentTypeError(
            f"expected a positive integer; received {text!r}")
    return val


def _default_tau1():
    import inspect

    from .loop.closedloop import default_gains
    return inspect.signature(default_gains).parameters['tau1'].default


def _tau1_of(args, gains):
    if getattr(args, 'tau1', None) is not None:
        return args.tau1
    return gains.tau1 if gains is not None else _default_tau1()


def _cmd_simulate(args):
    _check_file(args.json, '--json')
    _check_file(args.npz, '--npz')
    loaded = _model_and_gains(args)
    if isinstance(loaded, str):
        raise _UsageError(loaded)
    args.model, args.gains_obj = loaded
    engine = (getattr(args, 'engine', 'interconnect') != 'interconnect'
              or getattr(args, 'network', 'mean') != 'mean')
    from .network.spec import network_spec
    net = network_spec(args.network) if engine else None
    dt = 0.01 if engine and args.dt == 0 else args.dt
    _check_timebase(dt, _tau1_of(args, args.gains_obj), args.duration, net)
    args.gains_obj = _loop_gains(args, args.model, args.gains_obj)
    if args.scenario in ('loe', 'stuck') or args.limits is not None:
        return _cmd_simulate_actuators(args)
    if engine:
        return _cmd_simulate_engine(args)
    from .blocks.faults import SCENARIOS  # noqa: F401 - validated by argparse
    from .loop.simulation import run_scenario
    from .studies.reproduce import PAPER_RMS_WINDOWS
    res = run_scenario(args.scenario, duration=args.duration, dt=args.dt,
                       seed=args.seed, model=args.model, gains=args.gains_obj,
                       windows=PAPER_RMS_WINDOWS)
    metrics = dict(res.metrics)
    metrics.update({'scenario': args.scenario, 'duration_s': args.duration,
                    'seed': args.seed, 'dt': args.dt,
                    'tau1': args.gains_obj.tau1,
                    'diverged_at': res.diverged_at})
    with _Outputs() as out:
        out.json(args.json, metrics)
        if args.npz:
            out.npz(args.npz, t=res.t, y=res.y, fhat=res.fhat, u=res.u,
                    f=res.f, yd=res.yd)
    print(json.dumps(metrics, indent=2, default=_json_default))
    return 1 if res.diverged else 0


def _cmd_simulate_actuators(args):
    # simulate --scenario loe|stuck and/or --limits UMAX: the plant with
    # actuator limits and faults, the observer fed the applied command ua
    from .studies.actuator_study import run_actuator_scenario
    if args.engine != 'interconnect' or args.network != 'mean':
        raise _UsageError("--scenario loe/stuck and --limits run the "
                          "interconnect engine on the mean-value filter; "
                          f"received --engine {args.engine} --network "
                          f"{args.network}")
    res = run_actuator_scenario(args.model, args.scenario, gains=args.gains_obj,
                                umax=args.limits, duration=args.duration,
                                dt=args.dt, seed=args.seed)
    metrics = dict(res['metrics'])
    metrics.update({'scenario': args.scenario, 'duration_s': args.duration,
                    'seed': args.seed, 'dt': args.dt, 'limits': args.limits})
    with _Outputs() as out:
        out.json(args.json, metrics)
        if args.npz:
            out.npz(args.npz, **{k: res[k] for k in ('t', 'y', 'yd', 'fhat', 'u',
                                                     'ua')})
    print(json.dumps(metrics, indent=2, default=_json_default))
    return 0


def _cmd_simulate_engine(args):
    # simulate --engine batch and/or --network NAME: one run of the sampled
    # loop, by the batched engine or through interconnect.
    from .blocks.faults import fault_change_times, scenario_exogenous
    from .loop.batch import simulate_batch, simulate_interconnect
    from .loop.simulation import compute_metrics
    from .network.spec import network_spec
    from .studies.reproduce import PAPER_RMS_WINDOWS
    model = args.model
    changes = fault_change_times(
        scenario_exogenous(model, args.scenario, args.seed)['fault'])
    gains = args.gains_obj
    dt, note = args.dt, None
    if dt == 0:
        dt = 0.01
        note = (f"--engine {args.engine} --network {args.network} runs the "
                "sampled loop: dt=0 was replaced by dt=0.01")
    net = network_spec(args.network)
    if args.engine == 'batch':
        res = simulate_batch(model, runs=[0], seed=args.seed,
                             scenario=args.scenario, gains=gains, network=net,
                             duration=args.duration, dt=dt,
                             store=('y', 'yd', 'f', 'fhat', 'u'), metrics=False)
        diverged = bool(res.diverged[0])
        nk = res.t.size if not diverged else max(2, int(
            np.sum(res.t < res.diverged_at[0])))
        out = {k: res.signals[k][0][:, :nk] for k in ('y', 'yd', 'f', 'fhat',
                                                    'u')}
        out['t'] = res.t[:nk]
        metrics = compute_metrics(out['t'], out['y'], out['yd'], out['f'],
                                  out['fhat'], out['u'], changes, diverged,
                                  windows=PAPER_RMS_WINDOWS,
                                  duration=args.duration)
        diverged_at = float(res.diverged_at[0]) if diverged else None
    else:
        out = simulate_interconnect(model, gains=gains, scenario=args.scenario,
                                    seed=args.seed, network=net,
                                    duration=args.duration, dt=dt)
        diverged, diverged_at = out['diverged'], out['diverged_at']
        metrics = compute_metrics(out['t'], out['y'], out['yd'], out['f'],
                                  out['fhat'], out['u'], changes, diverged,
                                  windows=PAPER_RMS_WINDOWS,
                                  duration=args.duration)
    metrics.update({'scenario': args.scenario, 'duration_s': args.duration,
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
    print(json.dumps(metrics, indent=2, default=_json_default))
    return 1 if diverged else 0


def _network_rho(model, gains, net):
    """Rho of the case's loop over its channel (None for the filter or 'last')."""
    from .analysis.agechain import ChainTooLargeError
    from .analysis.netanalysis import analyze_network
    from .network.spec import NetworkSpec
    if not isinstance(net, NetworkSpec):
        return None, 'the mean-value filter has no packets: no jump system'
    try:
        res = analyze_network(model, gains, net, certificate=False, cost=False,
                              lyapunov=False)
    except (ChainTooLargeError, ValueError) as exc:
        return None, str(exc)
    return res.rho, None


def _cmd_montecarlo(args):
    from ._validation import finite_or_none
    from .loop.montecarlo import Case, plot_bands, run_monte_carlo
    from .network.spec import network_spec
    from .studies.reproduce import PAPER_RMS_WINDOWS
    _check_folder(args.out, '--out')
    _check_file(args.json, '--json', created=[args.out])
    loaded = _model_and_gains(args)
    if isinstance(loaded, str):
        raise _UsageError(loaded)
    model, gains = loaded
    net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
    _check_timebase(args.dt, _tau1_of(args, gains), args.duration, net)
    if args.scenario in ('loe', 'stuck') or args.limits is not None:
        return _cmd_montecarlo_actuators(args, model, _loop_gains(args, model, gains),
                                         net)
    client = _connect('montecarlo', args.scheduler)
    try:
        gains = _loop_gains(args, model, gains)
        case = Case(name=f"{args.scenario}/{args.network}",
                    scenario=args.scenario, network=net, gains=gains,
                    model=model)
        res = run_monte_carlo([case], runs=args.runs, seed=args.seed,
                              duration=args.duration, dt=args.dt,
                              scheduler=client,
                              progress=not args.no_progress,
                              windows=PAPER_RMS_WINDOWS)
    finally:
        _close(client)
    summary = res.summary(case.name)
    metrics = {name: {k: s[k] for k in ('mean', 'p05', 'p50', 'p95')}
               for name, s in summary['metrics'].items()}
    per_run = [{k: v for k, v in row.items()
                if k not in ('case', 'scenario', 'network', 'gains')}
               for row in res.per_run]
    report = {'runs': args.runs, 'seed': args.seed, 'scenario': args.scenario,
              'network': args.network, 'mean_delay_s': args.mean_delay,
              'protocol': args.protocol if args.network != 'mean' else None,
              'duration_s': args.duration, 'dt': args.dt, 'tau1': gains.tau1,
              'engine': res.engine, 'wall_s': res.wall_s,
              'simulated_s': res.simulated_s,
              'stable_fraction': summary['stable_fraction'],
              'stable_runs': summary['stable_runs'],
              'diverged_runs': summary['diverged_runs'],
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
            import os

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
    print(json.dumps({k: report[k] for k in ('runs', 'seed', 'scenario',
                                             'network', 'wall_s',
                                             'stable_fraction', 'rho')},
                     indent=2))
    return 0 if not res.failed else 1


def _cmd_montecarlo_actuators(args, model, gains, net):
    # montecarlo --scenario loe|stuck and/or --limits UMAX: the batch engine
    # with the plant's actuator limits and faults and the observer on ua
    from ._validation import finite_or_none
    from .actuators.estimation import ActuatorLimits
    from .blocks.observers import create_learning_observer_iosystem
    from .blocks.plant import create_plant_iosystem
    from .loop.batch import simulate_batch
    from .loop.closedloop import default_gains
    from .studies.actuator_study import actuator_scenario_faults
    gains = default_gains(model) if gains is None else gains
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
                         dt=args.dt, plant=plant, observer=obs, store=())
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
        'runs': args.runs, 'seed': args.seed, 'scenario': args.scenario,
        'limits': args.limits, 'network': args.network,
        'mean_delay_s': args.mean_delay, 'duration_s': args.duration,
        'dt': args.dt, 'engine': 'batch', 'wall_s': res.wall_s,
        'stable_fraction': float(1.0 - np.mean(res.diverged)),
        'metrics': metrics,
        'per_run': [{k: row[k] for k in names} for row in res.metrics]})
    _write_json(args.json, report)
    print(json.dumps({k: report[k] for k in ('runs', 'seed', 'scenario', 'limits',
                                             'network', 'wall_s',
                                             'stable_fraction')}, indent=2))
    return 0


def _cmd_diagnose(args):
    # Checks the arguments and output paths first (one-line error, exit 2),
    # then calibrates, measures, and writes the JSON and plots together.
    import os

    from ._validation import finite_or_none
    if args.scenario == 'nofault':
        raise _UsageError("argument --scenario: expected a scenario with a fault "
                     "(case1, case2, case2-disturbed); received 'nofault'")
    _check_folder(args.out, '--out')
    _check_file(args.json, '--json', created=[args.out])
    for name in ('hold', 'isolation_delay'):
        val = getattr(args, name)
        if not np.isfinite(val) or val < 0:
            raise _UsageError(f"argument --{name.replace('_', '-')}: expected a "
                         f"number >= 0; received {val}")
    if args.duration <= args.window:
        raise _UsageError("argument --duration: expected a multiple of --dt longer "
                     f"than --window; received {args.duration}")
    from .diagnosis.residuals import FilterEvaluator
    from .diagnosis.study import Diagnoser, diagnosis_report
    from .network.spec import network_spec
    from .robot import single_link_robot
    model = single_link_robot()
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
            network_name=args.network)
    finally:
        _close(client)
    report['mean_delay_s'] = args.mean_delay
    report['protocol'] = args.protocol if args.network != 'mean' else None
    with _Outputs() as out:
        if args.out:
            import matplotlib
            matplotlib.use('Agg')
            import matplotlib.pyplot as plt

            from .diagnosis.study import plot_detection_time, plot_roc
            for name, plot in (('roc.png', plot_roc),
                               ('detection_time.png', plot_detection_time)):
                ax = plot(study)
                ax.set_title(f"{args.scenario}/{args.network}: {args.runs} runs")
                out.figure(ax.figure, os.path.join(args.out, name), dpi=120,
                           bbox_inches='tight')
                plt.close(ax.figure)
            report['plots'] = [os.path.join(args.out, n)
                               for n in ('roc.png', 'detection_time.png')]
        out.json(args.json, finite_or_none(report))
    print(json.dumps({k: report[k] for k in (
        'runs', 'threshold', 'false_alarm_rate_per_hour',
        'detection_probability', 'detection_time_s', 'wall_s')}, indent=2))
    return 0


def _cmd_design(args):
    _check_file(args.json, '--json')
    if args.network is None:
        from .studies.reproduce import design_report
        report = design_report()
    else:
        if args.network == 'mean':
            return _usage_error('design', "argument --network: a certified "
                                "design needs a packet channel; received 'mean'")
        if args.protocol != 'newest':
            return _usage_error('design', "argument --protocol: certified "
                                "designs support 'newest'; received "
                                f"{args.protocol!r}")
        from .analysis.netdesign import design_for_network, design_to_dict
        from .network.spec import network_spec
        from .robot import single_link_robot
        net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
        say = None if args.no_progress else (
            lambda msg: print(msg, file=sys.stderr, flush=True))
        try:
            des = design_for_network(single_link_robot(), net,
                                     scenario=args.scenario,
                                     rho_max=args.rho_max,
                                     maxfev=args.maxfev, progress=say)
        except Exception as exc:  # noqa: BLE001 - reported as one line
            print(f"ncsftc design: failed: {exc}", file=sys.stderr)
            return 1
        report = design_to_dict(des.gains, des.model.lam, des.analysis)
        report.update({'network': args.network, 'mean_delay_s': args.mean_delay,
                       'protocol': args.protocol, 'scenario': args.scenario,
                       'rho_max': args.rho_max, 'start': des.start,
                       'design_wall_s': des.wall_s})
    _write_json(args.json, report)
    print(json.dumps(report, indent=2, default=_json_default))
    return 0


def _cmd_analyze(args):
    _check_file(args.json, '--json')
    if args.network == 'mean':
        return _usage_error('analyze', "argument --network: the analysis needs "
                            "a packet channel; received 'mean'")
    from .analysis.agechain import ChainTooLargeError
    from .analysis.netanalysis import analyze_network
    from .loop.closedloop import default_gains
    from .network.spec import network_spec
    loaded = _model_and_gains(args)
    if isinstance(loaded, str):
        return _usage_error('analyze', loaded)
    model, gains = loaded
    net = network_spec(args.network, args.mean_delay, protocol=args.protocol)
    if gains is None:
        gains = default_gains(model)
    try:
        res = analyze_network(model, gains, net, scenario=args.scenario,
                              variant=args.variant)
        report = res.as_dict()
    except ChainTooLargeError as exc:
        # the exact chain is out of reach: say so and fall back to Monte Carlo
        from .loop.montecarlo import Case, run_monte_carlo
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
                                       'duration_s': args.fallback_duration,
                                       'stable_fraction': mc.stable_fraction()}})
    report.update({'network': args.network, 'mean_delay_s': args.mean_delay,
                   'protocol': args.protocol, 'scenario': args.scenario,
                   'gains': args.gains or 'default'})
    report.setdefault('exact', True)
    _write_json(args.json, report)
    print(json.dumps({k: report[k] for k in (
        'rho', 'ms_rate_per_s', 'mean_square_stable', 'certificate',
        'predicted_tracking_rms', 'lyapunov_exponent_per_s', 'wall_s')},
        indent=2, default=_json_default))
    return 0


def _cmd_reproduce(args):
    # The figures, tables and JSON are made in a temporary folder inside the
    # target folder and moved into place together at the end.
    import os
    import shutil
    import tempfile

    from .blocks.faults import SCENARIOS
    from .studies.reproduce import CONFIGS, reproduce
    _check_folder(args.out, '--out')
    _check_file(args.json, '--json', created=[args.out])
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


class _Parser(argparse.ArgumentParser):
    """An ArgumentParser with one-line usage errors (exit status 2)."""

    def error(self, message):
        self.exit(2, f"{self.prog}: error: {_one_line(message)} (see "
                     f"{self.prog} --help)\n")


def build_parser():
    """Build the ``ncsftc`` argument parser.

    Returns
    -------
    argparse.ArgumentParser
        The parser of every subcommand; its usage errors are one line with
        exit status 2.

    """
    from . import __version__
    from .blocks.faults import SCENARIOS
    from .network.spec import NETWORKS, PROTOCOLS
    parser = _Parser(
        prog='ncsftc',
        description='Integrated fault diagnosis and fault-tolerant control '
                    'of a networked single-link robot (python-control).')
    parser.add_argument('--version', action='version',
                        version=f'ncsftc_control {__version__}')
    sub = parser.add_subparsers(dest='command', required=True)

    sim = sub.add_parser('simulate', help="run the robot's loop on a scenario")
    sim.add_argument('--scenario', choices=SCENARIOS + ('loe', 'stuck'),
                     default='case1',
                     help="loe: 60 %% loss of effectiveness from 20 s; stuck: "
                          "the actuator locked in place from 50 s")
    sim.add_argument('--limits', type=_positive_float, default=None,
                     metavar='UMAX',
                     help='actuator magnitude limit |ua| <= UMAX (the observer '
                          'then uses the applied command ua)')
    sim.add_argument('--duration', type=_positive_float, default=100.0,
                     help='length of the run in seconds (default 100)')
    sim.add_argument('--seed', type=_nonneg_int, default=0,
                     help='seed of the disturbance and noise (default 0)')
    sim.add_argument('--dt', type=_sample_time, default=0.0,
                     help='0 for continuous time (default) or a sample time '
                          'that divides --tau1')
    sim.add_argument('--tau1', type=_positive_float, default=None,
                     metavar='S', help='learning period of the observer (s); '
                                       'default that of the design (0.01)')
    sim.add_argument('--json', metavar='F', help='write the metrics to F')
    sim.add_argument('--npz', metavar='F',
                     help='write t, y, fhat, u (shape (signals, samples)) to F')
    sim.add_argument('--engine', choices=('interconnect', 'batch'),
                     default='interconnect',
                     help='interconnect (default) or the batched engine '
                          '(sampled: dt 0 becomes 0.01)')
    sim.add_argument('--network', choices=NETWORKS, default='mean',
                     help="mean: the mean-value filter (default); else a "
                          "packet channel with that delay (mean 1 s)")
    sim.add_argument('--gains', metavar='FILE',
                     help='gains from a design JSON (ncsftc design --json)')
    sim.set_defaults(func=_cmd_simulate)

    des = sub.add_parser('design', help='design the gains for the robot by LMIs, '
                                        'or certified for a packet channel')
    des.add_argument('--json', metavar='F', help='write the design to F')
    des.add_argument('--network', choices=NETWORKS, default=None,
                     help='design certified for this packet channel (mean '
                          'square, exact analysis); default: the LMI design '
                          'on the mean-value filter')
    des.add_argument('--mean-delay', type=_positive_float, default=1.0,
                     metavar='S', help='mean packet delay (s), default 1')
    des.add_argument('--protocol', choices=PROTOCOLS, default='newest')
    des.add_argument('--scenario', choices=SCENARIOS, default='case2-disturbed',
                     help='signals of the tracking cost')
    des.add_argument('--rho-max', type=_positive_float, default=0.99,
                     help='certified bound on the spectral radius (default 0.99)')
    des.add_argument('--maxfev', type=_nonneg_int, default=40,
                     help='cost evaluations of the gain optimisation (default 40)')
    des.add_argument('--no-progress', action='store_true')
    des.set_defaults(func=_cmd_design)

    ana = sub.add_parser('analyze', help='exact mean-square analysis of the '
                                         'loop over a packet channel')
    ana.add_argument('--network', choices=NETWORKS, required=True)
    ana.add_argument('--mean-delay', type=_positive_float, default=1.0,
                     metavar='S', help='mean packet delay (s), default 1')
    ana.add_argument('--protocol', choices=PROTOCOLS, default='newest')
    ana.add_argument('--gains', metavar='FILE',
                     help='gains from a design JSON (default: the LMI design)')
    ana.add_argument('--scenario', choices=SCENARIOS, default='case2-disturbed',
                     help='signals of the predicted tracking cost')
    ana.add_argument('--variant', choices=('small-signal', 'large-signal'),
                     default='small-signal')
    ana.add_argument('--fallback-runs', type=_positive_int, default=100,
                     help="Monte Carlo runs when the exact chain is out of reach")
    ana.add_argument('--fallback-duration', type=_positive_float, default=30.0)
    ana.add_argument('--json', metavar='F', required=True)
    ana.set_defaults(func=_cmd_analyze)

    from .studies.reproduce import CONFIGS
    rep = sub.add_parser(
        'reproduce', help="run the paper's Section 5: figures 1-11, table, JSON")
    rep.add_argument('--out', metavar='DIR', default='reproduction',
                     help='directory for fig01.png ... and results.md '
                          '(default ./reproduction)')
    rep.add_argument('--json', metavar='F',
                     help='write {"runs": [...]} to F (default DIR/results.json)')
    rep.add_argument('--duration', type=_positive_float, default=100.0,
                     help='length of each run in seconds (default 100)')
    rep.add_argument('--seed', type=_nonneg_int, default=0,
                     help='seed of the disturbance and noise (default 0)')
    rep.add_argument('--scenarios', nargs='+', choices=SCENARIOS,
                     help='subset of scenarios (default all)')
    rep.add_argument('--configs', nargs='+', choices=CONFIGS,
                     help='subset of configurations (default all)')
    rep.add_argument('--design', choices=('lmi', 'pole-placement'),
                     default='lmi',
                     help='designed gains of ftc/noftc (default lmi)')
    rep.add_argument('--jobs', type=_positive_int, default=None,
                     help='worker processes (default min(2, CPUs))')
    rep.add_argument('--no-progress', action='store_true',
                     help='hide the progress bar')
    rep.set_defaults(func=_cmd_reproduce)
    mc = sub.add_parser('montecarlo',
                        help='Monte Carlo runs of the loop over seeds')
    mc.add_argument('--scenario', choices=SCENARIOS + ('loe', 'stuck'),
                    default='case2-disturbed',
                    help="loe: 60 %% loss of effectiveness from 20 s; stuck: "
                         "the actuator locked in place from 50 s")
    mc.add_argument('--limits', type=_positive_float, default=None,
                    metavar='UMAX',
                    help='actuator magnitude limit |ua| <= UMAX (the observer '
                         'then uses the applied command ua)')
    mc.add_argument('--runs', type=_positive_int, default=100)
    mc.add_argument('--seed', type=_nonneg_int, default=0,
                    help='base seed: run r uses seed + r (default 0)')
    mc.add_argument('--network', choices=NETWORKS, default='exp')
    mc.add_argument('--mean-delay', type=_positive_float, default=1.0,
                    metavar='SECONDS',
                    help='mean packet delay (for mean: 1/lambda of the filter)')
    mc.add_argument('--protocol', choices=PROTOCOLS, default='newest')
    mc.add_argument('--scheduler', metavar='ADDRESS', type=_scheduler_address,
                    help='dask.distributed scheduler [scheme://]host:port '
                         '(default: in-process)')
    mc.add_argument('--duration', type=_positive_float, default=100.0)
    mc.add_argument('--dt', type=_positive_float, default=0.01,
                    help='sample time, a divisor of --tau1 (default 0.01)')
    mc.add_argument('--tau1', type=_positive_float, default=None, metavar='S',
                    help='learning period (s); default that of the design')
    mc.add_argument('--gains', metavar='FILE',
                    help='gains from a design JSON (ncsftc design --json)')
    mc.add_argument('--json', metavar='F', required=True)
    mc.add_argument('--out', metavar='DIR', help='write band plots to DIR')
    mc.add_argument('--no-progress', action='store_true')
    mc.set_defaults(func=_cmd_montecarlo)
    dg = sub.add_parser('diagnose',
                        help='thresholds, false-alarm and detection rates of '
                             'the fault diagnoser, by Monte Carlo')
    dg.add_argument('--scenario', choices=SCENARIOS, default='case2-disturbed')
    dg.add_argument('--runs', type=_positive_int, default=1000,
                    help='runs per set: calibration, fault-free, faulty')
    dg.add_argument('--seed', type=_nonneg_int, default=0)
    dg.add_argument('--network', choices=NETWORKS, default='mean')
    dg.add_argument('--mean-delay', type=_positive_float, default=1.0,
                    metavar='SECONDS')
    dg.add_argument('--protocol', choices=PROTOCOLS, default='newest')
    dg.add_argument('--far-per-hour', type=_positive_float, default=0.01,
                    metavar='X', help='target false alarms per hour '
                                      '(default 0.01: one per 100 h)')
    dg.add_argument('--hold', type=float, default=0.0, metavar='SECONDS')
    dg.add_argument('--isolation-delay', type=float, default=1.0,
                    metavar='SECONDS')
    dg.add_argument('--window', type=_positive_float, default=10.0,
                    metavar='SECONDS', help='detection window after the onset')
    dg.add_argument('--scheduler', metavar='ADDRESS', type=_scheduler_address,
                    help='dask.distributed scheduler [scheme://]host:port '
                         '(default: in-process)')
    dg.add_argument('--duration', type=_positive_float, default=100.0)
    dg.add_argument('--dt', type=_positive_float, default=0.01,
                    help='sample time, a divisor of --tau1 (default 0.01)')
    dg.add_argument('--tau1', type=_positive_float, default=None, metavar='S',
                    help='learning period (s); default that of the design')
    dg.add_argument('--json', metavar='F', required=True)
    dg.add_argument('--out', metavar='DIR',
                    help='write roc.png and detection_time.png to DIR')
    dg.set_defaults(func=_cmd_diagnose)
    return parser


def main(argv=None):
    """Run the ``ncsftc`` command line.

    Parameters
    ----------
    argv : list of str, optional
        Arguments (default ``sys.argv[1:]``).

    Returns
    -------
    int
        Exit status.

    """
    parser = build_parser()
    args = parser.parse_args(argv)
    try:
        return args.func(args)
    except _UsageError as exc:
        return _usage_error(args.command, exc)
    except (ValueError, TypeError) as exc:
        # an argument the library refused: one line, no traceback
        return _usage_error(args.command, exc)


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
