# report.py - the ``ncsftc diagnose`` report, its plots and its files
r"""The diagnosis report of the command line, its plots and its files.

* :func:`diagnosis_report`: calibrate the thresholds
  (:func:`~ncsftc_control.diagnosis.calibration.calibrate_threshold`) and
  measure the diagnoser
  (:func:`~ncsftc_control.diagnosis.study.diagnosis_study`) for a named
  scenario; the JSON-ready report of ``ncsftc diagnose``.
* :func:`plot_roc`, :func:`plot_detection_time`: the figures of a
  :class:`~ncsftc_control.diagnosis.study.DiagnosisStudy`.
* :func:`write_json_atomic`, :func:`savefig_atomic`: write a report or a
  figure atomically (temporary file + rename).
"""

import os
import time

import numpy as np

from .._outputs import StagedOutputs
from .._validation import as_scalar, reject_kwargs
from .._validation import finite_or_none as _clean
from ..blocks.faults import fault_change_times
from ..blocks.scenarios import SCENARIOS, scenario_exogenous
from .calibration import calibrate_threshold
from .runs import _check_setup
from .statistics import _percentiles, wilson_interval
from .study import DiagnosisStudy, diagnosis_study

__all__ = ['diagnosis_report', 'plot_roc', 'plot_detection_time',
           'write_json_atomic', 'savefig_atomic']


def plot_roc(study, ax=None):
    """Plot the ROC curve: detection probability against false-alarm rate per hour.

    Parameters
    ----------
    study : DiagnosisStudy
        The study (from
        :func:`~ncsftc_control.diagnosis.study.diagnosis_study`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: new ``pyplot`` axes).

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.
    """
    import matplotlib.pyplot as plt
    if not isinstance(study, DiagnosisStudy):
        raise TypeError(f"study must be a DiagnosisStudy; received "
                        f"{type(study).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    far = np.asarray(study.roc['false_alarm_rate_per_hour'])
    pd = np.asarray(study.roc['detection_probability'])
    ax.plot(far, pd, 'o-', ms=3)
    i1 = int(np.argmin(np.abs(np.asarray(study.roc['scale']) - 1.0)))
    ax.plot(far[i1], pd[i1], 'rs', label='chosen threshold')
    ax.set_xscale('symlog', linthresh=max(1e-3, 3600 / study.duration
                                          / max(study.fault_free_runs, 1)))
    ax.set_xlabel('false alarms per hour')
    ax.set_ylabel('detection probability')
    ax.set_ylim(-0.02, 1.02)
    ax.legend(fontsize='small')
    return ax


def plot_detection_time(study, ax=None):
    """Plot the detection time (median and 5-95 %) against fault size, per channel.

    Parameters
    ----------
    study : DiagnosisStudy
        The study (from
        :func:`~ncsftc_control.diagnosis.study.diagnosis_study`).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: new ``pyplot`` axes).

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.
    """
    import matplotlib.pyplot as plt
    if not isinstance(study, DiagnosisStudy):
        raise TypeError(f"study must be a DiagnosisStudy; received "
                        f"{type(study).__name__}")
    if ax is None:
        _, ax = plt.subplots(figsize=(5, 4))
    for c in sorted({f['channel'] for f in study.faults}):
        rows = [f for f in study.faults if f['channel'] == c
                and f['detection_time_s']['count']]
        if not rows:
            continue
        s = np.array([f['size'] for f in rows])
        med = np.array([f['detection_time_s']['p50'] for f in rows])
        lo = np.array([f['detection_time_s']['p05'] for f in rows])
        hi = np.array([f['detection_time_s']['p95'] for f in rows])
        ax.errorbar(s, med, yerr=[med - lo, hi - med], fmt='o-', capsize=3,
                    label=f'fault f[{c}] (median, 5-95 %)')
    ax.set_xlabel('fault size')
    ax.set_ylabel('detection time after onset (s)')
    ax.legend(fontsize='small')
    return ax


# ---------------------------------------------------------------- report
def diagnosis_report(model, *, scenario='case2-disturbed', runs=1000,
                     seed=0, network=None, far_per_hour=0.01, gains=None,
                     duration=100.0, dt=0.01, diagnoser=None,
                     fault_sizes=None, window=10.0, scheduler=None,
                     network_name=None, engine='numpy', **kwargs):
    """Calibrate thresholds and measure the diagnoser: the ``ncsftc diagnose`` report.

    Three sets of `runs` runs: fault-free runs with seeds from `seed`
    calibrate the thresholds
    (:func:`~ncsftc_control.diagnosis.calibration.calibrate_threshold`);
    fault-free runs from ``seed + runs`` give the false-alarm rate and
    faulty runs from ``seed + 2 runs`` the detection and isolation
    (:func:`~ncsftc_control.diagnosis.study.diagnosis_study`).  The faulty
    runs have a step at the first change of the scenario's fault, on each
    channel the scenario's fault uses, of the size the fault jumps
    to there (or of each of `fault_sizes`).

    Parameters
    ----------
    model : NCSModel
        The plant.
    scenario : str, optional
        A scenario with a fault (not ``'nofault'``).
    runs, seed : int, optional
        Runs of each set (default 1000) and the base seed (default 0).
    network : None, FilterSpec or NetworkSpec, optional
        The mean-value filter (default) or a packet channel.
    far_per_hour : float, optional
        Target false-alarm rate.
    gains : LoopGains, optional
        Default :func:`~ncsftc_control.design.lmi_loop.default_gains`.
    duration, dt : float, optional
        Run length and sample time (s).
    diagnoser : Diagnoser, optional
        Evaluation and decision (default ``Diagnoser()``).
    fault_sizes : sequence of float, optional
        Step sizes of the faulty runs (default: the size the scenario's
        fault jumps to).
    window : float, optional
        Detection window (s).
    scheduler : str or distributed.Client, optional
        Dask scheduler address or client; None (default) runs in-process.
    network_name : str, optional
        Label stored in the report.
    engine : {'numpy', 'compiled'}, optional
        The batch engine of every run
        (:func:`~ncsftc_control.loop.batch.simulate_batch`).
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    report : dict
        JSON-ready: ``threshold``, ``false_alarm_rate_per_hour`` (``value``,
        ``ci95``), ``detection_probability``, ``detection_time_s``
        (``p05``, ``p50``, ``p95``), ``confusion`` and more.
    study : DiagnosisStudy
        The false-alarm, detection and isolation study.
    calibration : ThresholdResult
        The calibration of the thresholds.
    """
    reject_kwargs(kwargs)
    t0 = time.perf_counter()
    setup = _check_setup(model, gains, scenario, network, dt, diagnoser, engine)
    runs = as_scalar(runs, 'runs', integer=True, positive=True)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    onset, channels, sizes = _scenario_steps(setup.model, scenario)
    if fault_sizes is None:
        fault_sizes = sizes
    common = dict(gains=setup.gains, scenario=scenario, network=setup.network,
                  duration=duration, dt=dt, diagnoser=setup.diagnoser,
                  scheduler=scheduler, engine=setup.engine)
    cal = calibrate_threshold(setup.model, far_per_hour=far_per_hour,
                              runs=runs, seed=seed, **common)
    st = diagnosis_study(setup.model, threshold=cal, runs=runs,
                         seed=seed + runs, fault_sizes=fault_sizes,
                         channels=channels, onset=onset, window=window,
                         **common)
    k = sum(f['detection_probability'] * f['runs'] for f in st.faults)
    n = sum(f['runs'] for f in st.faults)
    k = int(round(k))
    hits = []
    for key, d in st.runs.items():
        if key == 'fault_free':
            continue
        fa = d['first_alarm_s'][~d['diverged']]
        hits.append(fa[(fa >= onset) & (fa < onset + window)] - onset)
    hits = np.concatenate(hits) if hits else np.zeros(0)
    dg = setup.diagnoser
    report = {
        'scenario': scenario, 'runs': runs, 'seed': seed,
        'network': network_name if network_name is not None else (
            'mean' if setup.network is None else repr(setup.network)),
        'duration_s': duration, 'dt': dt,
        'seeds': {'calibration': [seed, seed + runs - 1],
                  'fault_free': [seed + runs, seed + 2 * runs - 1],
                  'faulty': [seed + 2 * runs, seed + 3 * runs - 1]},
        'far_target_per_hour': cal.far_per_hour,
        'threshold': cal.threshold.tolist(),
        'threshold_ci95': cal.ci95.tolist(),
        'threshold_method': cal.method,
        'evaluator': repr(dg.evaluator), 'hold_s': dg.hold,
        'isolation_delay_s': dg.isolation_delay,
        'false_alarm_rate_per_hour': {
            'value': st.false_alarm_rate_per_hour,
            'ci95': list(st.false_alarm_ci95),
            'alarms': st.false_alarm_runs, 'runs': st.fault_free_runs,
            'hours': st.fault_free_runs * duration / 3600.0},
        'detection_probability': k / n if n else None,
        'detection_probability_ci95': list(wilson_interval(k, n)) if n else None,
        'missed_detection_rate': 1 - k / n if n else None,
        'detection_time_s': _percentiles(hits),
        'fault_onset_s': onset, 'detection_window_s': window,
        'faults': st.faults,
        'confusion': st.confusion,
        'roc': {key: np.asarray(v).tolist() for key, v in st.roc.items()},
        'diverged': st.diverged,
        'engine': st.engine,
        'wall_s': time.perf_counter() - t0,
    }
    return _clean(report), st, cal


def _scenario_steps(model, scenario):
    """Onset, channels and sizes of the first change of the scenario's fault."""
    profiles = scenario_exogenous(model, scenario, 0)['fault']
    changes = fault_change_times(profiles)
    if not changes:
        raise ValueError(f"scenario {scenario!r} has no fault to detect; "
                         f"choose one of {[s for s in SCENARIOS if s != 'nofault']}")
    onset = float(changes[0])
    channels = [j for j, prof in enumerate(profiles)
                if abs(float(prof(onset))) > 0]
    sizes = sorted({abs(float(profiles[j](onset))) for j in channels})
    return onset, channels, sizes


# ---------------------------------------------------------------- output
def write_json_atomic(path, data):
    """Write `data` as JSON to `path` atomically (temporary file + rename).

    Non-finite floats are written as null.

    Parameters
    ----------
    path : str or os.PathLike
        Output file.
    data : dict
        JSON-serialisable data.
    """
    with StagedOutputs(create_folders=False) as out:
        out.json(path, _clean(data))


def savefig_atomic(fig, path, **kwargs):
    """Save a matplotlib figure to `path` atomically (temporary file + rename).

    Parameters
    ----------
    fig : matplotlib.figure.Figure
        The figure.
    path : str or os.PathLike
        Output file; its suffix gives the format (default PNG).
    **kwargs
        Passed to ``fig.savefig``.
    """
    with StagedOutputs(create_folders=False) as out:
        out.figure(fig, os.fspath(path), **kwargs)
