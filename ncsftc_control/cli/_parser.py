# _parser.py - the argument parser of the ncsftc command line
"""The ``ncsftc`` argument parser: one small function per command's options."""

from .. import __version__
from ..blocks.scenarios import SCENARIOS
from ..network.channel import PROTOCOLS
from ..network.spec import NETWORKS
from ..studies.reproduce import CONFIGS
from ._commands import _cmd_analyze, _cmd_design, _cmd_diagnose, _cmd_reproduce
from ._common import (
    _model_arg,
    _nonneg_int,
    _Parser,
    _positive_float,
    _positive_int,
    _sample_time,
    _scheduler_address,
)
from ._montecarlo import _cmd_montecarlo
from ._simulate import _cmd_simulate

__all__ = ['build_parser']


def build_parser():
    """Build the ``ncsftc`` argument parser.

    Returns
    -------
    argparse.ArgumentParser
        The parser of every subcommand; its usage errors are one line with
        exit status 2.

    """
    parser = _Parser(
        prog='ncsftc',
        description='Integrated fault diagnosis and fault-tolerant control '
                    'of a networked plant (default: the single-link robot; '
                    '--model for your own), with python-control.')
    parser.add_argument('--version', action='version',
                        version=f'ncsftc_control {__version__}')
    sub = parser.add_subparsers(dest='command', required=True)
    _add_simulate(sub)
    _add_design(sub)
    _add_analyze(sub)
    _add_reproduce(sub)
    _add_montecarlo(sub)
    _add_diagnose(sub)
    return parser


def _add_model(parser):
    """Add ``--model MODULE:FUNCTION`` to a command's `parser`."""
    parser.add_argument(
        '--model', type=_model_arg, default=None,
        metavar='MODULE:FUNCTION',
        help='the plant: a callable returning an NCSModel, MODULE:FUNCTION '
             '(imported with the current folder on the path) or '
             'FILE.py:FUNCTION (default: the single-link robot)')


def _add_simulate(sub):
    """Add the ``simulate`` command and its options to `sub`."""
    sim = sub.add_parser('simulate', help="run the loop (the robot, or --model) on a scenario")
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
    sim.add_argument('--engine', choices=('interconnect', 'batch', 'compiled'),
                     default='interconnect',
                     help='interconnect (default), the batched engine or the '
                          'compiled one (needs numba; sampled: dt 0 becomes 0.01)')
    sim.add_argument('--network', choices=NETWORKS, default='mean',
                     help="mean: the mean-value filter (default); else a "
                          "packet channel with that delay (mean 1 s)")
    sim.add_argument('--gains', metavar='FILE',
                     help='gains from a design JSON (ncsftc design --json)')
    _add_model(sim)
    sim.set_defaults(func=_cmd_simulate)


def _add_design(sub):
    """Add the ``design`` command and its options to `sub`."""
    des = sub.add_parser('design', help='design the gains (the robot, or --model) by '
                                        'LMIs, or certified for a packet channel')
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
    _add_model(des)
    des.set_defaults(func=_cmd_design)


def _add_analyze(sub):
    """Add the ``analyze`` command and its options to `sub`."""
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
    _add_model(ana)
    ana.set_defaults(func=_cmd_analyze)


def _add_reproduce(sub):
    """Add the ``reproduce`` command and its options to `sub`."""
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


def _add_montecarlo(sub):
    """Add the ``montecarlo`` command and its options to `sub`."""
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
    mc.add_argument('--workers', type=_positive_int, default=None, metavar='N',
                    help='local worker processes (default: every core; 1: '
                         'in-process); the results do not depend on it')
    mc.add_argument('--engine', choices=('numpy', 'compiled'), default='numpy',
                    help='the batched engine: numpy (default) or compiled '
                         '(a kernel compiled by numba, extra ncsftc_control[fast])')
    mc.add_argument('--chunk-size', type=_positive_int, default=None,
                    metavar='RUNS',
                    help='runs simulated together per task (default: chosen '
                         'from --runs, as run_monte_carlo)')
    mc.add_argument('--duration', type=_positive_float, default=100.0)
    mc.add_argument('--dt', type=_positive_float, default=0.01,
                    help='sample time, a divisor of --tau1 (default 0.01)')
    mc.add_argument('--tau1', type=_positive_float, default=None, metavar='S',
                    help='learning period (s); default that of the design')
    mc.add_argument('--gains', metavar='FILE',
                    help='gains from a design JSON (ncsftc design --json)')
    mc.add_argument('--tracking-tol', type=_positive_float, nargs='+',
                    default=None, metavar='TOL',
                    help='tolerance on the steady tracking RMS of a run that '
                         'tracks: one value (every output) or one per output '
                         "(default 10 %% of each reference's amplitude)")
    mc.add_argument('--json', metavar='F', required=True)
    mc.add_argument('--out', metavar='DIR', help='write band plots to DIR')
    mc.add_argument('--no-progress', action='store_true')
    _add_model(mc)
    mc.set_defaults(func=_cmd_montecarlo)


def _add_diagnose(sub):
    """Add the ``diagnose`` command and its options to `sub`."""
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
    dg.add_argument('--engine', choices=('numpy', 'compiled'), default='numpy',
                    help='the batched engine of every run: numpy (default) or '
                         'compiled (extra ncsftc_control[fast])')
    dg.add_argument('--duration', type=_positive_float, default=100.0)
    dg.add_argument('--dt', type=_positive_float, default=0.01,
                    help='sample time, a divisor of --tau1 (default 0.01)')
    dg.add_argument('--tau1', type=_positive_float, default=None, metavar='S',
                    help='learning period (s); default that of the design')
    dg.add_argument('--json', metavar='F', required=True)
    dg.add_argument('--out', metavar='DIR',
                    help='write roc.png and detection_time.png to DIR')
    _add_model(dg)
    dg.set_defaults(func=_cmd_diagnose)
