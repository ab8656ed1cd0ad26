# reproduce.py - the paper's Section 5 experiments, Figures 1-11 and their metrics
r"""Reproduce the paper's Section 5: every scenario under every configuration.

Scenarios (:data:`~ncsftc_control.blocks.scenarios.SCENARIOS`): ``case1``, ``case2``,
``case2-disturbed`` (Figure 3) and ``nofault``.  Configurations
(:data:`CONFIGS`):

``ftc``
    The designed gains (:func:`~ncsftc_control.design.lmi_loop.default_gains`,
    the certified LMI design), continuous time.
``noftc``
    The same loop with the fault compensation off (:math:`L_3 = 0`): the
    paper's "without fault-tolerant control" figures.
``adaptive-pi``
    The baseline of [24]: the fast adaptive fault estimator and the PI
    tracking law (:mod:`~ncsftc_control.design.baseline`), continuous time.
``paper-gains``
    The printed :math:`\bar L = L_1`, :math:`K_1 = -0.48`,
    :math:`K_2 = [0.032, 0.035]`, :math:`L_2`, :math:`L_3 = 1.8`, with this
    interpretation (the paper does not give the rest):

    * :math:`K_1 \ne I` exists only in sampled time, so the whole loop is
      sampled with :data:`PAPER_DT` = 2 ms (the fast pair
      :math:`-33.3 \pm 784.2j` of :math:`\bar A - L_1 \bar C` needs
      ``dt < 3.5 ms`` with RK4) and the learning period is
      :data:`PAPER_TAU1` = 10 ms (5 samples; :math:`\tau_1` is not given);
      the observer integrates its (stiff) output injection inside each RK4
      step (``innovation='continuous'`` of
      :func:`~ncsftc_control.blocks.observers.create_learning_observer_iosystem`);
    * :math:`D = 0` (not given) and the reference feedforward :math:`N`
      from the regulator equations for the printed :math:`L_2` (no finite
      :math:`D` tracks :math:`\sin t`; without any feedforward the output
      would not follow the reference at all, and the comparison would be
      about tracking, not fault tolerance).

:func:`reproduce` runs them (in parallel processes, with a progress bar),
draws ``fig01.png`` ... ``fig11.png`` after the paper's Figures 1-11 plus
``fig12.png`` (fault estimates of all configurations) and ``fig13.png``
(tracking errors), writes the markdown table and the JSON
``{"runs": [...]}``, and checks the targets (:func:`check_targets`).
"""

import os
import time
import warnings

import numpy as np
from tqdm.auto import tqdm

from .._frames import frame
from .._outputs import dumps
from .._validation import as_scalar, finite_or_none, reject_kwargs
from ..blocks.controllers import create_pi_ftc_iosystem
from ..blocks.observers import create_adaptive_observer_iosystem, create_learning_observer_iosystem
from ..blocks.scenarios import SCENARIOS, check_scenario, check_scenarios
from ..defaults import DEFAULT_STEP
from ..design.baseline import design_adaptive_observer, design_pi_tracking
from ..design.checks import gains_diagnostics
from ..design.gains import LoopGains, sine_exosystem
from ..design.lmi_loop import default_gains, design_lmi
from ..design.placement import design_pole_placement, regulator_feedforward
from ..loop.simulation import run_scenario
from ..loop.tasks import run_tasks
from ..model import check_model
from ..robot import PAPER_GAINS, single_link_robot
from .plotting import (
    draw_fault_estimate,
    draw_output,
    draw_tracking_error,
    new_figure,
    save_figure,
)

__all__ = ['CONFIGS', 'PAPER_DT', 'PAPER_TAU1', 'PAPER_RMS_WINDOWS',
           'FIGURES', 'JSON_KEYS',
           'paper_loop_gains', 'baseline_blocks', 'run_config', 'reproduce',
           'runs_json', 'runs_frame', 'markdown_table', 'check_targets',
           'targets_table', 'targets_frame', 'draw_figures']

#: Loop configurations, in table order.
CONFIGS = ('ftc', 'noftc', 'adaptive-pi', 'paper-gains')

#: Axis labels of the robot's outputs y = (theta_m, omega_m), with units.
_ROBOT_OUTPUTS = ('theta_m [rad]', 'omega_m [rad/s]')

#: Sample time of the ``paper-gains`` loop (s).
PAPER_DT = 0.002

#: Learning period of the ``paper-gains`` loop (s), 5 samples.
PAPER_TAU1 = 0.01

#: Step of the stored trajectories (s); continuous runs are sampled at it.
STEP = DEFAULT_STEP

#: The paper's tracking windows (s): after the last fault change (60-100 s,
#: Figures 6-9) and before the first (5-20 s, Figures 4-5), in the order of
#: :data:`JSON_KEYS`; their metric keys are ``track_rms_60_100`` and
#: ``track_rms_5_20``.
PAPER_RMS_WINDOWS = ((60.0, 100.0), (5.0, 20.0))

#: Keys of each run in the JSON, in order.
JSON_KEYS = ('scenario', 'config', 'fault_est_settle_s',
             'fault_est_final_abs_err', 'track_rms_60_100', 'track_rms_5_20',
             'peak_u', 'diverged')

#: The figures: file name, the paper's caption, and what is drawn.
FIGURES = {
    'fig01.png': 'Figure 1: constant fault and fault estimation (case1, ftc)',
    'fig02.png': 'Figure 2: time-varying fault and fault estimation (case2, ftc)',
    'fig03.png': 'Figure 3: time-varying fault and fault estimation with '
                 'disturbance (case2-disturbed, ftc)',
    'fig04.png': 'Figure 4: Y1 and Yd1 without fault (nofault, ftc)',
    'fig05.png': 'Figure 5: Y2 and Yd2 without fault (nofault, ftc)',
    'fig06.png': 'Figure 6: Y1 and Yd1 with fault-tolerant control (case1, ftc)',
    'fig07.png': 'Figure 7: Y2 and Yd2 with fault-tolerant control (case1, ftc)',
    'fig08.png': 'Figure 8: Y1 and Yd1 without fault-tolerant control '
                 '(case1, noftc)',
    'fig09.png': 'Figure 9: Y2 and Yd2 without fault-tolerant control '
                 '(case1, noftc)',
    'fig10.png': 'Figure 10: fault and fault estimation of the [24]-style '
                 'baseline (case1, adaptive-pi)',
    'fig11.png': 'Figure 11: outputs and references with the [24]-style '
                 'baseline (case1, adaptive-pi)',
    'fig12.png': 'Extra: fault estimates of every configuration (case1)',
    'fig13.png': 'Extra: tracking error |Y1 - Yd1| of every configuration '
                 '(case1)',
}


def paper_loop_gains(model=None):
    """The printed gains as :class:`~ncsftc_control.design.LoopGains`.

    See the module docstring for the interpretation (``tau1``, ``D``, the
    feedforward).

    Parameters
    ----------
    model : NCSModel, optional
        Default :func:`single_link_robot` (the gains are for the robot).

    Returns
    -------
    LoopGains
        The printed gains in the loop's form.
    """
    model = single_link_robot() if model is None else model
    S, Q, _ = sine_exosystem()
    L2 = PAPER_GAINS['L2']['value']
    N, _ = regulator_feedforward(model, L2, S, Q)
    return LoopGains(L=PAPER_GAINS['L1']['value'], K1=PAPER_GAINS['K1']['value'],
                     K2=PAPER_GAINS['K2']['value'], tau1=PAPER_TAU1, L2=L2,
                     L3=PAPER_GAINS['L3']['value'], D=np.zeros((1, 2)),
                     feedforward=N, S=S, Q=Q, method='paper (printed)')


def paper_gains_diagnostics(tau1=PAPER_TAU1):
    r"""Diagnose the gains printed in Section 5.

    :func:`~ncsftc_control.design.checks.gains_diagnostics` of the printed
    :math:`L_1, K_1, K_2, L_2, P` on the robot.

    Parameters
    ----------
    tau1 : float, optional
        Learning period assumed for the sampled loop (not given in the
        paper).

    Returns
    -------
    dict
        ``fault_dc_gain`` (:math:`Z_{ss}/f`, about -7.6e-5),
        ``observer_eigs`` (:math:`\bar A - L_1 \bar C`),
        ``observer_eigs_linearized``, ``controller_eigs``
        (:math:`\bar A - \bar B L_2`), ``P_eigs`` and
        ``P_positive_definite`` (the printed P is indefinite),
        ``learning_decay_rate`` and ``fast_pair_damping``.

    """
    return gains_diagnostics(
        single_link_robot(), PAPER_GAINS['L1']['value'],
        PAPER_GAINS['K1']['value'], PAPER_GAINS['K2']['value'],
        PAPER_GAINS['L2']['value'], P=PAPER_GAINS['P']['value'], tau1=tau1)


def _eig_pairs(eigs):
    return [[float(np.real(z)), float(np.imag(z))] for z in np.asarray(eigs)]


def design_report(model=None, **kw):
    r"""Design for a model and summarise it as the JSON of ``ncsftc design``.

    Parameters
    ----------
    model : NCSModel, optional
        Default :func:`~ncsftc_control.robot.single_link_robot`.
    **kw
        Passed to :func:`~ncsftc_control.design.lmi_loop.design_lmi`.

    Returns
    -------
    dict
        ``{"lambda", "observer": {"L", "Gamma", "K1", "K2", "tau1"},
        "controller": {"L2", "L3", "feedforward"}, "solve_time_s":
        {"observer", "controller"}, "certificate": {...}, "choices",
        "paper_gains": {"fault_dc_gain", "observer_eigs",
        "controller_eigs"}, "gains"}``, ``gains`` the design as
        :func:`~ncsftc_control.analysis.netdesign.design_from_dict` (and so
        ``--gains``) reads it; matrices as nested lists, complex eigenvalues
        as ``[re, im]`` pairs.  The paper's gains are diagnosed only for the
        robot (``None`` otherwise).

    """
    is_robot = model is None
    if model is None:
        model = single_link_robot()
    check_model(model)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        gains = design_lmi(model, **kw)
    info = gains.info
    oi, ci = info.observer, info.controller

    def cert(i):
        return {'status': i.status, 'solver': i.solver,
                'alpha': float(i.alpha), 'decay_rate': float(i.decay_rate),
                'hinf_level': (None if i.hinf_level is None
                               else float(i.hinf_level)),
                'margin': float(i.margin),
                'lmi_max_eigs': {k: float(v) for k, v in i.margins.items()},
                'P_min_eig': float(np.linalg.eigvalsh(i.P).min()),
                'eigenvalues': _eig_pairs(i.eigenvalues),
                'eigenvalues_linearized': _eig_pairs(
                    i.eigenvalues_linearized)}

    paper = None
    if is_robot:
        pg = paper_gains_diagnostics(gains.tau1)
        paper = {'fault_dc_gain': np.asarray(pg['fault_dc_gain']).tolist(),
                 'observer_eigs': _eig_pairs(pg['observer_eigs']),
                 'controller_eigs': _eig_pairs(pg['controller_eigs'])}
    choices = {k: (list(v) if isinstance(v, tuple) else v)
               for k, v in info.choices.items()}
    return {
        'lambda': float(model.lam),
        'observer': {'L': gains.L.tolist(), 'Gamma': gains.Gamma.tolist(),
                     'K1': gains.K1.tolist(), 'K2': gains.K2.tolist(),
                     'tau1': float(gains.tau1)},
        'controller': {'L2': gains.L2.tolist(), 'L3': gains.L3.tolist(),
                       'feedforward': gains.feedforward.tolist()},
        'solve_time_s': {'observer': float(oi.solve_time),
                         'controller': float(ci.solve_time)},
        'certificate': {
            'observer': cert(oi), 'controller': cert(ci),
            'learning_decay_rate': float(info.learning_decay_rate),
            'fault_dc_gain': np.asarray(info.fault_dc_gain).tolist(),
            'assumption_41': info.assumption_41},
        'choices': choices,
        'paper_gains': paper,
        'gains': gains.as_dict(),       # what --gains reads (design_from_dict)
    }


__all__ += ['paper_gains_diagnostics', 'design_report']


def baseline_blocks(model=None, dt=0):
    """Observer and controller blocks of the ``adaptive-pi`` baseline.

    Parameters
    ----------
    model : NCSModel, optional
        Default :func:`single_link_robot`.
    dt : float, optional
        Timebase (default 0).

    Returns
    -------
    observer : control.NonlinearIOSystem
        Drop-in replacement for the learning observer.
    controller : control.NonlinearIOSystem
        Drop-in replacement for the FTC law.
    """
    model = single_link_robot() if model is None else model
    ag = design_adaptive_observer(model)
    pg = design_pi_tracking(model)
    obs = create_adaptive_observer_iosystem(model, ag.L, ag.Gamma, ag.F,
                                            ag.sigma, dt=dt)
    ctl = create_pi_ftc_iosystem(model, pg.Kp, pg.Ki, pg.L3,
                                 feedforward=pg.feedforward,
                                 tracked=pg.tracked, dt=dt)
    return obs, ctl


def run_config(scenario, config, *, duration=100.0, seed=0, design='lmi',
               **kwargs):
    """Run one scenario under one configuration.

    Parameters
    ----------
    scenario : str
        One of :data:`~ncsftc_control.blocks.scenarios.SCENARIOS`.
    config : str
        One of :data:`CONFIGS`.
    duration : float, optional
        Length of the run (s), default 100.
    seed : int, optional
        Seed of the disturbance and noise.
    design : str, optional
        ``'lmi'`` (default: :func:`~ncsftc_control.design.lmi_loop.default_gains`)
        or ``'pole placement'``: the designed gains of ``ftc`` and
        ``noftc``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    ScenarioResult
        Trajectories resampled to :data:`STEP`; metrics computed at the
        simulation's own resolution, over the paper's windows
        :data:`PAPER_RMS_WINDOWS`.
    """
    reject_kwargs(kwargs)
    check_scenario(scenario)
    if config not in CONFIGS:
        raise ValueError(f"config must be one of {list(CONFIGS)}; received "
                         f"{config!r}")
    if design not in ('lmi', 'pole placement'):
        raise ValueError("design must be 'lmi' or 'pole placement'; received "
                         f"{design!r}")
    duration = as_scalar(duration, 'duration', positive=True)
    model = single_link_robot()
    common = dict(model=model, duration=duration, seed=seed, config=config,
                  windows=PAPER_RMS_WINDOWS)
    if config in ('ftc', 'noftc'):
        gains = (default_gains(model) if design == 'lmi'
                 else design_pole_placement(model))
        res = run_scenario(scenario, gains=gains,
                           compensation=config == 'ftc', **common)
    elif config == 'adaptive-pi':
        obs, ctl = baseline_blocks(model)
        # the loop gains only set the reference exosystem here (the
        # observer and controller are replaced)
        res = run_scenario(scenario, gains=design_pole_placement(model),
                           observer=obs, controller=ctl, **common)
    else:
        pg = paper_loop_gains(model)
        # the printed L1 is stiff (784 rad/s): integrate its injection inside
        # the RK4 step (innovation='continuous'), stable for dt < 3.5 ms
        obs = create_learning_observer_iosystem(
            model, pg.L, pg.K1, pg.K2, pg.tau1, dt=PAPER_DT,
            innovation='continuous')
        res = run_scenario(scenario, gains=pg, dt=PAPER_DT, observer=obs,
                           **common)
    every = max(1, int(round(STEP / (res.t[1] - res.t[0])))) \
        if res.t.size > 1 else 1
    for key in ('y', 'yd', 'fhat', 'f', 'u'):
        # plain ndarrays (python-control's NamedSignal does not pickle)
        setattr(res, key, np.array(getattr(res, key), dtype=float)[:, ::every])
    res.t = np.array(res.t, dtype=float)[::every]
    return res


def runs_json(results):
    """The JSON document ``{"runs": [...]}`` of a list of results.

    Each run has exactly the keys :data:`JSON_KEYS`; non-finite numbers
    become ``null``.

    Parameters
    ----------
    results : list of ScenarioResult
        Results of the configurations.

    Returns
    -------
    dict
        A JSON-ready dict of the runs.
    """
    runs = []
    for res in results:
        run = {'scenario': res.scenario, 'config': res.config}
        for key in JSON_KEYS[2:]:
            val = res.metrics[key]
            run[key] = bool(val) if key == 'diverged' else finite_or_none(val)
        runs.append(run)
    return {'runs': runs}


def runs_frame(runs):
    """Return the runs (the ``runs`` list of :func:`runs_json`) as a DataFrame.

    Parameters
    ----------
    runs : list of dict or dict
        The runs, or the whole document ``{"runs": [...]}``.

    Returns
    -------
    pandas.DataFrame
        One row per run: ``scenario``, ``config``, then the numbers of
        :data:`JSON_KEYS` in order, a list entry ``name`` as the columns
        ``name[0]``, ``name[1]``, ... (``fault_est_settle_s[k]``: the settling
        time after the k-th fault change); ``null`` (None) becomes NaN.
    """
    if isinstance(runs, dict):
        runs = runs['runs']
    rows = []
    for run in runs:
        row = {}
        for key in JSON_KEYS:
            val = run[key]
            if isinstance(val, (list, tuple)):
                for i, v in enumerate(val):
                    row[f'{key}[{i}]'] = float('nan') if v is None else float(v)
            elif key in ('scenario', 'config', 'diverged'):
                row[key] = val
            else:
                row[key] = float('nan') if val is None else float(val)
        rows.append(row)
    return frame(rows)


def targets_frame(targets):
    """Return the targets of :func:`check_targets` as a DataFrame.

    Parameters
    ----------
    targets : list of dict
        Targets with their measured values.

    Returns
    -------
    pandas.DataFrame
        One row per target: ``target``, ``measured`` (text) and ``met``
        (True, False, or None when the runs it needs are missing).
    """
    return frame(targets, columns=('target', 'measured', 'met'))


def _fmt(val, spec='.3g', none='n/a'):
    if val is None:
        return none
    return format(val, spec)


def markdown_table(runs):
    """Markdown table of the runs (the ``runs`` list of :func:`runs_json`).

    Parameters
    ----------
    runs : list of dict
        Results of the configurations.

    Returns
    -------
    str
        The table, in markdown.
    """
    head = ('| scenario | config | settle after each change (s) | final abs '
            'err | RMS Y1 60-100 s | RMS Y2 60-100 s | RMS Y1 5-20 s | '
            'RMS Y2 5-20 s | peak u | diverged |')
    lines = [head, '|' + '---|' * 10]
    for run in runs:
        settle = ', '.join(_fmt(s, '.2f', 'never')
                           for s in run['fault_est_settle_s'])
        r60, r5 = run['track_rms_60_100'], run['track_rms_5_20']
        lines.append(
            f"| {run['scenario']} | {run['config']} | {settle or '-'} | "
            f"{_fmt(run['fault_est_final_abs_err'], '.2e')} | "
            f"{_fmt(r60[0])} | {_fmt(r60[1])} | {_fmt(r5[0])} | "
            f"{_fmt(r5[1])} | {_fmt(run['peak_u'])} | "
            f"{'yes' if run['diverged'] else 'no'} |")
    return '\n'.join(lines) + '\n'


def _find(runs, scenario, config):
    for run in runs:
        if run['scenario'] == scenario and run['config'] == config:
            return run
    return None


def check_targets(runs):
    """Check the targets of the designed gains (``ftc``).

    Parameters
    ----------
    runs : list of dict
        The ``runs`` of :func:`runs_json`.

    Returns
    -------
    list of dict
        One per target with keys ``target``, ``measured`` (str) and
        ``met`` (bool, or None when the runs it needs are missing).
    """
    out = []
    c1, c1n = _find(runs, 'case1', 'ftc'), _find(runs, 'case1', 'noftc')
    nf, c2 = _find(runs, 'nofault', 'ftc'), _find(runs, 'case2', 'ftc')

    def add(target, run_ok, fn):
        if not run_ok:
            out.append({'target': target, 'measured': 'not run', 'met': None})
            return
        measured, met = fn()
        out.append({'target': target, 'measured': measured, 'met': bool(met)})

    def settle():
        s = c1['fault_est_settle_s']
        ok = bool(s) and all(v is not None and v <= 3.0 for v in s)
        return ', '.join(_fmt(v, '.2f', 'never') for v in s) + ' s', ok

    add('case1: fault estimate settles within 3 s after each change', c1,
        settle)
    add('case1: final abs error of fhat < 1e-3', c1, lambda: (
        _fmt(c1['fault_est_final_abs_err'], '.2e'),
        c1['fault_est_final_abs_err'] is not None
        and c1['fault_est_final_abs_err'] < 1e-3))
    add('case1: RMS of Y1 - Yd1 over 60-100 s < 0.05', c1, lambda: (
        _fmt(c1['track_rms_60_100'][0]),
        c1['track_rms_60_100'][0] is not None
        and c1['track_rms_60_100'][0] < 0.05))

    def ratio():
        a, b = c1['track_rms_60_100'][0], c1n['track_rms_60_100'][0]
        if a is None or b is None:
            return 'n/a', False
        return f"noftc/ftc = {b / a:.3g}", b >= 10 * a

    add('case1: RMS of Y1 at least 10x smaller than noftc', c1 and c1n, ratio)
    add('nofault: RMS of Y1 - Yd1 over 5-20 s < 0.05', nf, lambda: (
        _fmt(nf['track_rms_5_20'][0]),
        nf['track_rms_5_20'][0] is not None and nf['track_rms_5_20'][0] < 0.05))
    add('case2: final abs error of fhat < 1e-2', c2, lambda: (
        _fmt(c2['fault_est_final_abs_err'], '.2e'),
        c2['fault_est_final_abs_err'] is not None
        and c2['fault_est_final_abs_err'] < 1e-2))
    return out


def targets_table(targets):
    """Markdown table of :func:`check_targets`.

    Parameters
    ----------
    targets : list of dict
        Targets with their measured values.

    Returns
    -------
    str
        The table, in markdown.
    """
    lines = ['| target (designed gains) | measured | met |', '|---|---|---|']
    for tg in targets:
        met = {True: 'yes', False: '**no**', None: 'not run'}[tg['met']]
        lines.append(f"| {tg['target']} | {tg['measured']} | {met} |")
    return '\n'.join(lines) + '\n'


def draw_figures(results, out):
    """Draw the figures of :data:`FIGURES` that the results allow.

    Parameters
    ----------
    results : list of ScenarioResult
        Results of the configurations.
    out : str or path-like
        Directory (created if missing).

    Returns
    -------
    list of str
        Paths written.
    """
    os.makedirs(out, exist_ok=True)
    by = {(r.scenario, r.config): r for r in results}
    written = []

    def save(fig, name):
        written.append(save_figure(fig, os.path.join(out, name),
                                   title=FIGURES[name]))

    for name, sc in (('fig01.png', 'case1'), ('fig02.png', 'case2'),
                     ('fig03.png', 'case2-disturbed')):
        if (sc, 'ftc') in by:
            fig, ax = new_figure()
            draw_fault_estimate(ax, by[sc, 'ftc'])
            save(fig, name)
    for names, key in ((('fig04.png', 'fig05.png'), ('nofault', 'ftc')),
                       (('fig06.png', 'fig07.png'), ('case1', 'ftc')),
                       (('fig08.png', 'fig09.png'), ('case1', 'noftc'))):
        if key in by:
            for i, name in enumerate(names):
                fig, ax = new_figure()
                draw_output(ax, by[key], i, ylabel=_ROBOT_OUTPUTS[i])
                save(fig, name)
    if ('case1', 'adaptive-pi') in by:
        res = by['case1', 'adaptive-pi']
        fig, ax = new_figure()
        draw_fault_estimate(ax, res)
        save(fig, 'fig10.png')
        fig, axes = new_figure(2, 1, figsize=(7.0, 5.0), sharex=True)
        draw_output(axes[0], res, 0, ylabel=_ROBOT_OUTPUTS[0])
        draw_output(axes[1], res, 1, ylabel=_ROBOT_OUTPUTS[1])
        save(fig, 'fig11.png')
    case1 = [by['case1', c] for c in CONFIGS if ('case1', c) in by]
    if case1:
        fig, ax = new_figure(figsize=(7.0, 3.6))
        for k, res in enumerate(case1):
            # L3 does not enter the estimator: noftc's estimate is ftc's, so it
            # is drawn dashed on top of it and says so
            extra = (dict(ls='--', lw=1.6,
                          label='fault estimate (noftc: identical to ftc)')
                     if res.config == 'noftc' else {})
            draw_fault_estimate(ax, res, true=k == 0, **extra)
        save(fig, 'fig12.png')
        fig, ax = new_figure(figsize=(7.0, 3.6))
        for res in case1:
            draw_tracking_error(ax, res, ylabel='|theta_m - sin t| [rad]')
        save(fig, 'fig13.png')
    return written


def _task(args):
    scenario, config, duration, seed, design = args
    t0 = time.perf_counter()
    with warnings.catch_warnings():
        # documented in docs/reproduction.md; once per worker is noise
        warnings.filterwarnings('ignore', message='Assumption 4.1')
        res = run_config(scenario, config, duration=duration, seed=seed,
                         design=design)
    return res, time.perf_counter() - t0


def reproduce(out, json_path=None, *, duration=100.0, scenarios=SCENARIOS,
              configs=CONFIGS, seed=0, design='lmi', jobs=None,
              progress=True, **kwargs):
    """Run every scenario under every configuration; write figures and tables.

    Parameters
    ----------
    out : str or path-like
        Output directory: figures, ``results.md`` and (unless `json_path`
        is given) ``results.json``.
    json_path : str or path-like, optional
        Where to write the JSON ``{"runs": [...]}``.
    duration : float, optional
        Length of each run (s), default 100 (the paper's).
    scenarios, configs : sequence of str, optional
        Subsets to run (default all).
    seed : int, optional
        Seed of the disturbance and noise of ``case2-disturbed``.
    design : str, optional
        ``'lmi'`` (default) or ``'pole placement'`` for ``ftc``/``noftc``.
    jobs : int, optional
        Worker processes (default ``min(2, os.cpu_count())``); 1 runs in
        this process.
    progress : bool, optional
        Show a tqdm progress bar (default True).
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    dict
        ``runs`` (the JSON runs), ``table`` and ``targets_table``
        (markdown), ``targets`` (:func:`check_targets`), ``figures``
        (paths), ``results`` (the :class:`ScenarioResult` objects),
        ``run_times_s`` and ``elapsed_s``.
    """
    reject_kwargs(kwargs)
    scenarios = check_scenarios(scenarios)
    for cf in configs:
        if cf not in CONFIGS:
            raise ValueError(f"configs must be a subset of {list(CONFIGS)}; "
                             f"received {cf!r}")
    duration = as_scalar(duration, 'duration', positive=True)
    if jobs is None:
        jobs = min(2, os.cpu_count() or 1)
    jobs = int(as_scalar(jobs, 'jobs', integer=True, positive=True))
    t0 = time.perf_counter()
    # Slowest (sampled paper-gains) first, for load balance.
    tasks = [(sc, cf, duration, seed, design)
             for cf in sorted(configs, key=lambda c: c != 'paper-gains')
             for sc in scenarios]
    bar = tqdm(total=len(tasks), desc='ncsftc reproduce', unit='run',
               disable=not progress)

    def advance(i):
        bar.set_postfix_str(f"{tasks[i][0]}/{tasks[i][1]}")
        bar.update()

    try:
        outs = run_tasks(_task, [(task,) for task in tasks], jobs=jobs,
                         progress=advance).results
    finally:
        bar.close()             # also on an interrupt: the bar's line ends
    done = {task[:2]: res for task, res in zip(tasks, outs, strict=True)}
    order = [(sc, cf) for sc in scenarios for cf in configs]
    results = [done[key][0] for key in order]
    doc = runs_json(results)
    targets = check_targets(doc['runs'])
    table = markdown_table(doc['runs'])
    ttable = targets_table(targets)
    figures = draw_figures(results, out)
    json_path = os.path.join(out, 'results.json') if json_path is None \
        else json_path
    with open(json_path, 'w', encoding='utf-8') as fh:
        fh.write(dumps(doc) + '\n')          # strict JSON: NaN as null
    elapsed = time.perf_counter() - t0
    with open(os.path.join(out, 'results.md'), 'w', encoding='utf-8') as fh:
        fh.write(f"# ncsftc reproduce: {len(results)} runs of {duration:g} s "
                 f"(design: {design})\n\n{table}\n## Targets\n\n{ttable}")
    return {'runs': doc['runs'], 'table': table, 'targets': targets,
            'targets_table': ttable, 'figures': figures, 'results': results,
            'run_times_s': {f"{k[0]}/{k[1]}": done[k][1] for k in order},
            'elapsed_s': elapsed}
