# cli.py - the ncsftc command line
"""The ``ncsftc`` command line: ``simulate``, ``design``, and the other jobs.

Each subcommand is one ``_cmd_*`` function registered in :func:`build_parser`.
"""

import argparse
import json
import sys

import numpy as np

__all__ = ['main', 'build_parser']


def _write_json(path, data):
    with open(path, 'w', encoding='utf-8') as fh:
        json.dump(data, fh, indent=2, default=_json_default)
        fh.write('\n')


def _json_default(obj):
    if isinstance(obj, np.ndarray):
        return obj.tolist()
    if isinstance(obj, np.generic):
        return obj.item()
    raise TypeError(f"not JSON serialisable: {type(obj).__name__}")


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


def _cmd_simulate(args):
    from .faults import SCENARIOS  # noqa: F401 - validated by argparse
    from .simulation import run_scenario
    res = run_scenario(args.scenario, duration=args.duration, dt=args.dt,
                       seed=args.seed)
    metrics = dict(res.metrics)
    metrics.update({'scenario': args.scenario, 'duration_s': args.duration,
                    'seed': args.seed, 'dt': args.dt,
                    'diverged_at': res.diverged_at})
    if args.json:
        _write_json(args.json, metrics)
    if args.npz:
        np.savez(args.npz, t=res.t, y=res.y, fhat=res.fhat, u=res.u,
                 f=res.f, yd=res.yd)
    print(json.dumps(metrics, indent=2, default=_json_default))
    return 1 if res.diverged else 0


def _cmd_design(args):
    from .lmi import design_report
    report = design_report()
    if args.json:
        _write_json(args.json, report)
    print(json.dumps(report, indent=2, default=_json_default))
    return 0


def _cmd_reproduce(args):
    from .faults import SCENARIOS
    from .reproduce import CONFIGS, reproduce
    out = reproduce(args.out, args.json, duration=args.duration,
                    scenarios=args.scenarios or SCENARIOS,
                    configs=args.configs or CONFIGS, seed=args.seed,
                    design=args.design.replace('-', ' '), jobs=args.jobs,
                    progress=not args.no_progress)
    print(out['table'])
    print(out['targets_table'])
    print(f"{len(out['figures'])} figures in {args.out}; "
          f"{len(out['runs'])} runs in {out['elapsed_s']:.1f} s")
    return 1 if any(run['diverged'] for run in out['runs']
                    if run['config'] != 'paper-gains') else 0


def build_parser():
    """Build the ``ncsftc`` argument parser.

    Returns
    -------
    argparse.ArgumentParser

    """
    from . import __version__
    from .faults import SCENARIOS
    parser = argparse.ArgumentParser(
        prog='ncsftc',
        description='Integrated fault diagnosis and fault-tolerant control '
                    'of a networked single-link robot (python-control).')
    parser.add_argument('--version', action='version',
                        version=f'ncsftc_control {__version__}')
    sub = parser.add_subparsers(dest='command', required=True)

    sim = sub.add_parser('simulate', help="run the robot's loop on a scenario")
    sim.add_argument('--scenario', choices=SCENARIOS, default='case1')
    sim.add_argument('--duration', type=_positive_float, default=100.0,
                     help='length of the run in seconds (default 100)')
    sim.add_argument('--seed', type=_nonneg_int, default=0,
                     help='seed of the disturbance and noise (default 0)')
    sim.add_argument('--dt', type=float, default=0.0,
                     help='0 for continuous time (default) or a sample time')
    sim.add_argument('--json', metavar='F', help='write the metrics to F')
    sim.add_argument('--npz', metavar='F',
                     help='write t, y, fhat, u (shape (signals, samples)) to F')
    sim.set_defaults(func=_cmd_simulate)

    des = sub.add_parser('design', help='design the gains for the robot by LMIs')
    des.add_argument('--json', metavar='F', help='write the design to F')
    des.set_defaults(func=_cmd_design)

    from .reproduce import CONFIGS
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
    rep.add_argument('--jobs', type=_nonneg_int, default=None,
                     help='worker processes (default min(2, CPUs))')
    rep.add_argument('--no-progress', action='store_true',
                     help='hide the progress bar')
    rep.set_defaults(func=_cmd_reproduce)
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
    if getattr(args, 'dt', 0) is not None and getattr(args, 'dt', 0) < 0:
        parser.error(f"argument --dt: expected 0 or a positive number; "
                     f"received {args.dt}")
    return args.func(args)


if __name__ == '__main__':  # pragma: no cover
    sys.exit(main())
