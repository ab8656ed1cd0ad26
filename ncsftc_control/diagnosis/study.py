# study.py - the measured performance of a diagnoser, by Monte Carlo
r"""False-alarm rate, detection, isolation and ROC of a diagnoser, by Monte Carlo.

:func:`diagnosis_study` runs fault-free runs (false-alarm rate per hour with
a Wilson 95 % interval) and faulty runs, a step of each size on each fault
channel (detection probability with its Wilson interval, missed-detection
rate, detection-time percentiles, the isolation confusion matrix), and
computes the ROC curve over a scaling of the thresholds; it returns a
:class:`DiagnosisStudy`, whose :meth:`DiagnosisStudy.to_dataframes` gives
these results as tables.  The runs are those of
:mod:`~ncsftc_control.diagnosis.runs`; the thresholds may come from
:func:`~ncsftc_control.diagnosis.calibration.calibrate_threshold`.

False alarms are counted per run: a run of length :math:`T` has a false
alarm when the (latching) diagnoser raises any alarm while no fault is
present.  With :math:`k` of :math:`n` runs, :math:`\hat p = k/n` and the
rate per hour is :math:`-\ln(1 - p) \cdot 3600/T`
(:func:`~ncsftc_control.diagnosis.statistics.rate_per_hour`), applied to
:math:`\hat p` and to the ends of its Wilson interval.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from .._frames import SummaryDisplay, frame, summary_items
from .._validation import as_scalar, reject_kwargs
from .calibration import ThresholdResult
from .runs import _check_setup, _simulate_set
from .statistics import _percentiles, rate_per_hour, wilson_interval

__all__ = ['DiagnosisStudy', 'diagnosis_study']

_SUMMARY = ('threshold', 'false_alarm_rate_per_hour', 'false_alarm_ci95',
            'false_alarm_runs', 'fault_free_runs', 'diverged', 'engine')

# columns of the table of the fault cases (DiagnosisStudy.to_dataframes)
_FAULT_COLUMNS = ('channel', 'size', 'runs', 'detection_probability',
                  'detection_ci95_low', 'detection_ci95_high',
                  'missed_detection_rate', 'early_alarms', 'detection_time_p05',
                  'detection_time_p50', 'detection_time_p95',
                  'detection_time_mean', 'detection_count', 'correct_isolation')


@dataclass(repr=False)
class DiagnosisStudy(SummaryDisplay):
    """Measured performance of a diagnoser (see :func:`diagnosis_study`).

    Attributes
    ----------
    threshold : ndarray, shape (l,)
        Threshold of each residual ``fhat[j]``.
    false_alarm_rate_per_hour : float
        Measured false-alarm rate (from the fraction of fault-free runs
        with an alarm).
    false_alarm_ci95 : (float, float)
        Wilson 95 % interval, as a rate per hour.
    false_alarm_runs : int
        Fault-free runs with an alarm.
    fault_free_runs : int
        Fault-free runs that did not diverge.
    faults : list of dict
        Per (channel, size): ``channel``, ``size``, ``runs``,
        ``detection_probability``, ``detection_ci95``,
        ``missed_detection_rate``, ``early_alarms`` (alarms before the
        onset), ``detection_time_s`` (``p05``, ``p50``, ``p95``, ``mean``;
        from the onset), ``correct_isolation``.
    confusion : dict
        ``labels`` (rows: ``'none'`` then ``'f[j]'``; columns: the same
        plus ``'ambiguous'``) and ``matrix`` (counts; row ``'none'``:
        fault-free runs, their decision at the first alarm; row
        ``'f[j]'``: faulty runs, the decision at the first alarm inside the
        detection window, ``'none'`` if there is none).
    roc : dict
        ``scale`` (thresholds ``scale * threshold``),
        ``false_alarm_rate_per_hour`` and ``detection_probability`` (all
        faulty runs) at each scale.
    runs : dict
        Per-run arrays (fault-free and per fault case).
    onset, window, duration, faulty_duration : float
        Fault onset, detection window, and the lengths of the fault-free
        and of the faulty runs (s).
    diverged : int
        Runs that diverged (excluded from the rates).
    wall_s : float
        Wall time of the study (s).
    engine : str
        ``'local'`` or the address of the dask scheduler the runs ran on.
    """

    threshold: np.ndarray
    false_alarm_rate_per_hour: float
    false_alarm_ci95: tuple
    false_alarm_runs: int
    fault_free_runs: int
    faults: list
    confusion: dict
    roc: dict
    runs: dict = field(repr=False, default_factory=dict)
    onset: float = 20.0
    window: float = 10.0
    duration: float = 100.0
    faulty_duration: float = 30.0
    diverged: int = 0
    wall_s: float = 0.0
    engine: str = 'local'

    def as_dict(self):
        """JSON-friendly summary (without the per-run arrays).

        Returns
        -------
        dict
            Every attribute but ``runs``, arrays as lists.
        """
        out = {k: v for k, v in self.__dict__.items() if k != 'runs'}
        for k, v in out.items():
            if isinstance(v, np.ndarray):
                out[k] = v.tolist()
        out['roc'] = {k: np.asarray(v).tolist() for k, v in self.roc.items()}
        out['false_alarm_ci95'] = list(self.false_alarm_ci95)
        return out

    def to_dataframes(self):
        """The study's results as four named tables.

        Returns
        -------
        dict of str to pandas.DataFrame
            ``'false_alarms'``: one row, the false-alarm rate per hour
            (``rate_per_hour``) with its Wilson 95 % interval
            (``ci95_low``, ``ci95_high``), the runs with an alarm
            (``alarm_runs``) of the fault-free runs (``runs``) of
            ``duration_s`` seconds.  ``'faults'``: one row per fault case
            (channel and size): its runs, the detection probability with
            its interval, the missed-detection rate, the early alarms, the
            detection-time percentiles ``detection_time_p05``, ``_p50``,
            ``_p95``, their mean and count, and the fraction correctly
            isolated (NaN where undefined).  ``'confusion'``: the
            confusion matrix, index the true case (``'none'``,
            ``'f[j]'``), columns the isolation decision (the same and
            ``'ambiguous'``).  ``'roc'``: one row per threshold scale
            (``scale``, ``false_alarm_rate_per_hour``,
            ``detection_probability``).
        """
        return {'false_alarms': self._false_alarm_frame(),
                'faults': self._fault_frame(),
                'confusion': self._confusion_frame(),
                'roc': self._roc_frame()}

    def _false_alarm_frame(self):
        lo, hi = self.false_alarm_ci95
        return frame([{'rate_per_hour': _number(self.false_alarm_rate_per_hour),
                       'ci95_low': _number(lo), 'ci95_high': _number(hi),
                       'alarm_runs': int(self.false_alarm_runs),
                       'runs': int(self.fault_free_runs),
                       'duration_s': float(self.duration)}])

    def _fault_frame(self):
        rows = []
        for case in self.faults:
            ci = case['detection_ci95'] or (None, None)
            times = case['detection_time_s']
            rows.append({
                'channel': int(case['channel']), 'size': float(case['size']),
                'runs': int(case['runs']),
                'detection_probability': _number(case['detection_probability']),
                'detection_ci95_low': _number(ci[0]),
                'detection_ci95_high': _number(ci[1]),
                'missed_detection_rate': _number(case['missed_detection_rate']),
                'early_alarms': int(case['early_alarms']),
                **{f'detection_time_{k}': _number(times[k])
                   for k in ('p05', 'p50', 'p95', 'mean')},
                'detection_count': int(times['count']),
                'correct_isolation': _number(case['correct_isolation'])})
        return frame(rows, _FAULT_COLUMNS)

    def _roc_frame(self):
        cols = ('scale', 'false_alarm_rate_per_hour', 'detection_probability')
        data = [np.asarray(self.roc[k], dtype=float) for k in cols]
        return frame([dict(zip(cols, map(float, row), strict=True))
                      for row in zip(*data, strict=True)], cols)

    def _confusion_frame(self):
        rows, cols = (self.confusion['labels'][k] for k in ('rows', 'columns'))
        table = frame([{'case': label, **dict(zip(cols, counts, strict=True))}
                       for label, counts in zip(rows, self.confusion['matrix'],
                                                strict=True)], ['case', *cols])
        table = table.set_index('case')
        table.columns.name = 'decision'
        return table

    def _summary(self):
        return summary_items(self, _SUMMARY) + [('cases', str(len(self.faults)))]

    def _summary_title(self):
        return (f'DiagnosisStudy: {self.fault_free_runs} fault-free runs, '
                f'{len(self.faults)} fault cases')

    def _summary_table(self):
        return self._fault_frame()


def _number(value):
    """`value` as a float, NaN for None."""
    return float('nan') if value is None else float(value)


def diagnosis_study(model, *, threshold, gains=None, runs=1000, seed=0,
                    faulty_runs=None, fault_sizes=(0.5,), channels=None,
                    onset=20.0, window=10.0, scenario='case2-disturbed',
                    network=None, duration=100.0, dt=0.01, diagnoser=None,
                    roc_scales=None, chunk_size=100, scheduler=None,
                    engine='numpy', **kwargs):
    r"""False-alarm rate, detection, isolation and ROC of a diagnoser, by Monte Carlo.

    Fault-free runs (``runs`` of ``duration`` s, seeds from `seed`) give the
    false-alarm rate.  For every fault channel in `channels` and size in
    `fault_sizes`, ``faulty_runs`` runs (seeds from ``seed + runs``, the
    same for every case) have a step of that size on that channel at
    `onset` and last ``onset + window`` s (plus the diagnoser's isolation
    delay); a fault is detected if the first alarm falls in
    ``[onset, onset + window)``; an alarm before the onset is an early
    (false) alarm and counts as not detected.  The isolation decision of a
    run is the decision block's (frozen) ``isolated`` output at its end.

    Parameters
    ----------
    model : NCSModel
        The plant.
    threshold : float, array_like of shape (l,) or ThresholdResult
        Thresholds of the residuals ``fhat[j]``.
    gains : LoopGains, optional
        Default :func:`~ncsftc_control.design.lmi_loop.default_gains`.
    runs : int, optional
        Fault-free runs.
    seed : int, optional
        Base seed of the runs (default 0).
    faulty_runs : int, optional
        Runs per fault case (default `runs`).
    fault_sizes : sequence of float, optional
        Step sizes (default ``(0.5,)``, the first step of Cases 1 and 2).
    channels : sequence of int, optional
        Fault channels (default all).
    onset, window : float, optional
        Fault onset (s) and detection window (s).
    scenario : str, optional
        Its disturbance and noise are used.
    network : None, 'mean', FilterSpec or NetworkSpec, optional
        The mean-value filter (default) or a packet channel.
    duration, dt : float, optional
        Length of the fault-free runs and sample time (s).
    diagnoser : Diagnoser, optional
        Evaluation and decision (default ``Diagnoser()``).
    roc_scales : array_like, optional
        Threshold scalings of the ROC curve (default 0.5-3).
    chunk_size : int, optional
        Runs per task.
    scheduler : str or distributed.Client, optional
        Dask scheduler address or client; None (default) runs in-process.
    engine : {'numpy', 'compiled'}, optional
        The batch engine of the runs
        (:func:`~ncsftc_control.loop.batch.simulate_batch`).
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    DiagnosisStudy
        Rates, intervals, detection times, the confusion matrix and the ROC
        curve.

    Raises
    ------
    MemoryError
        Before any run, if a set of runs (`runs` or `faulty_runs` of
        `duration`, in chunks of `chunk_size`) would not fit in memory
        (:mod:`~ncsftc_control._resources`; a set estimated to take over a
        minute warns first).
    """
    reject_kwargs(kwargs)
    t0 = time.perf_counter()
    setup = _check_setup(model, gains, scenario, network, dt, diagnoser, engine)
    l = setup.model.l
    tau = _check_threshold(threshold, l)
    runs = as_scalar(runs, 'runs', integer=True, positive=True)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    faulty_runs = runs if faulty_runs is None else as_scalar(
        faulty_runs, 'faulty_runs', integer=True, positive=True)
    sizes, channels = _check_cases(fault_sizes, channels, l)
    onset = as_scalar(onset, 'onset', positive=True)
    window = as_scalar(window, 'window', positive=True)
    duration = as_scalar(duration, 'duration', positive=True)
    scales = np.linspace(0.5, 3.0, 26) if roc_scales is None else \
        np.asarray(roc_scales, dtype=float)
    fd = onset + window
    # the faulty runs go on until an alarm at the end of the window is isolated
    fdur = fd + setup.diagnoser.isolation_delay
    ff, engine = _simulate_set(setup, runs, seed, duration, threshold=tau,
                               chunk_size=chunk_size, scheduler=scheduler)
    ok = ~ff['diverged']
    k_fa = int(np.sum(np.isfinite(ff['first_alarm_s'][ok])))
    n_ff = int(ok.sum())
    p_lo, p_hi = wilson_interval(k_fa, n_ff)
    labels = ['none'] + [f'f[{j}]' for j in range(l)]
    conf = np.zeros((l + 1, l + 2), dtype=int)
    for dec in ff['isolated'][ok]:
        conf[0, _column(dec, l)] += 1
    ratio_ff = np.max(ff['max_pre'][ok] / tau, axis=1)
    cases, per_run, det_all = [], {'fault_free': ff}, []
    for c in channels:
        for s in sizes:
            d, _ = _simulate_set(setup, faulty_runs, seed + runs, fdur,
                                 channel=c, size=s, onset=onset,
                                 window=window, threshold=tau,
                                 chunk_size=chunk_size, scheduler=scheduler)
            per_run[f'f[{c}]={s:g}'] = d
            case, ratios = _fault_case(d, c, s, onset, fd, tau, conf)
            cases.append(case)
            det_all.append(ratios)
    return DiagnosisStudy(
        threshold=tau,
        false_alarm_rate_per_hour=rate_per_hour(k_fa / n_ff, duration),
        false_alarm_ci95=(rate_per_hour(p_lo, duration),
                          rate_per_hour(p_hi, duration)),
        false_alarm_runs=k_fa, fault_free_runs=n_ff, faults=cases,
        confusion={'labels': {'rows': labels, 'columns': labels + ['ambiguous']},
                   'matrix': conf.tolist()},
        roc=_roc(scales, ratio_ff, det_all, duration), runs=per_run,
        onset=onset, window=window, duration=duration, faulty_duration=fdur,
        diverged=int((~ok).sum() + sum(int(v['diverged'].sum())
                                       for k, v in per_run.items()
                                       if k != 'fault_free')),
        wall_s=time.perf_counter() - t0, engine=engine)


def _check_threshold(threshold, l):
    """The thresholds as an array of shape (l,) (a scalar applies to all)."""
    if isinstance(threshold, ThresholdResult):
        threshold = threshold.threshold
    tau = np.atleast_1d(np.asarray(threshold, dtype=float))
    if tau.size == 1:
        tau = np.full(l, tau[0])
    if tau.shape != (l,) or not np.all(np.isfinite(tau)) or np.any(tau <= 0):
        raise ValueError(f"threshold must be a positive number or {l} "
                         f"positive numbers; received {threshold!r}")
    return tau


def _check_cases(fault_sizes, channels, l):
    """The fault sizes and the fault channels of the faulty runs."""
    sizes = [as_scalar(s, 'fault_sizes', positive=True) for s in fault_sizes]
    if not sizes:
        raise ValueError("fault_sizes must list at least one size; received "
                         "()")
    channels = list(range(l)) if channels is None else list(channels)
    for c in channels:
        if not isinstance(c, (int, np.integer)) or not 0 <= c < l:
            raise ValueError(f"channels must list fault channels in "
                             f"0..{l - 1}; received {channels!r}")
    return sizes, channels


def _fault_case(d, c, s, onset, fd, tau, conf):
    """Summary of the runs `d` of one fault case; count them in `conf`.

    Returns the case's record and the per-run ratios of the statistic to
    the threshold before the onset and in the detection window (for the
    ROC curve).
    """
    l = tau.size
    okd = ~d['diverged']
    fa = d['first_alarm_s'][okd]
    early = fa < onset
    hit = (fa >= onset) & (fa < fd)
    k, n = int(hit.sum()), int(okd.sum())
    iso = d['isolated'][okd]
    for h, dec in zip(hit, iso, strict=True):
        conf[c + 1, _column(dec, l) if h else 0] += 1
    ratios = (np.max(d['max_pre'][okd] / tau, axis=1),
              np.max(d['max_post'][okd] / tau, axis=1))
    case = {
        'channel': int(c), 'size': float(s), 'runs': n,
        'detection_probability': k / n if n else float('nan'),
        'detection_ci95': list(wilson_interval(k, n)) if n else None,
        'missed_detection_rate': 1 - k / n if n else float('nan'),
        'early_alarms': int(early.sum()),
        'detection_time_s': _percentiles(fa[hit] - onset),
        'correct_isolation': (float(np.mean(iso[hit] == c + 1))
                              if k else float('nan'))}
    return case, ratios


def _roc(scales, ratio_ff, det_all, duration):
    """False-alarm rate and detection probability at each threshold scale."""
    pre = np.concatenate([a for a, _ in det_all])
    post = np.concatenate([b for _, b in det_all])
    return {'scale': scales,
            'false_alarm_rate_per_hour': np.array(
                [rate_per_hour(np.mean(ratio_ff > sc), duration)
                 for sc in scales]),
            'detection_probability': np.array(
                [np.mean((pre <= sc) & (post > sc)) for sc in scales])}


def _column(decision, l):
    """Confusion-matrix column of an isolation decision (0, j + 1 or -1)."""
    return l + 1 if decision < 0 else int(decision)
