# diagnosis_study.py - thresholds and diagnosis performance by Monte Carlo
r"""Thresholds for a target false-alarm rate, and the diagnoser's measured performance.

A :class:`Diagnoser` is the residual evaluation and decision of
:mod:`~ncsftc_control.diagnosis` applied to the fault estimates
``fhat[j]`` of the standard sampled loop (one residual per fault channel).
Runs come from the batched engine
(:func:`~ncsftc_control.loop.batch.simulate_batch`), in chunks of
``chunk_size`` runs, in-process or on a dask.distributed cluster (the same
chunks either way, so the results are identical).  Run ``r`` of a set with
base seed ``S`` uses the scenario seed ``S + r`` and the channel
realisation ``(S, r)``.

* :func:`calibrate_threshold`: per residual, the threshold whose
  exceedance rate is the target false-alarm rate per hour (split equally
  between the residuals, so the union bound gives the total), from the
  maxima of the hold-filtered evaluated residual
  (:func:`~ncsftc_control.diagnosis.held_statistic`) over blocks of fault-free
  operation: the empirical quantile when the data reach it, otherwise the
  quantile of a Gumbel distribution fitted to the block maxima (maximum
  likelihood), with a bootstrap 95 % interval over runs.
* :func:`diagnosis_study`: fault-free runs (false-alarm rate per hour with a
  Wilson 95 % interval) and faulty runs, a step of each size on each fault
  channel (detection probability with its Wilson interval, missed-detection
  rate, detection-time percentiles, the isolation confusion matrix), and the
  ROC curve over a scaling of the thresholds.

False alarms are counted per run: a run of length :math:`T` has a false
alarm when the (latching) diagnoser raises any alarm while no fault is
present.  With :math:`k` of :math:`n` runs, :math:`\hat p = k/n` and the
rate per hour is :math:`-\ln(1 - p) \cdot 3600/T` (the rate of a Poisson
alarm process with that per-run probability), applied to :math:`\hat p`
and to the ends of its Wilson interval.
"""

import os
import time
from dataclasses import dataclass, field

import numpy as np

from .._outputs import StagedOutputs
from .._validation import as_scalar, check_scenario, reject_kwargs
from .._validation import finite_or_none as _clean
from ..blocks.faults import SCENARIOS, Step, no_fault
from ..design.placement import LoopGains
from ..loop.batch import simulate_batch
from ..loop.closedloop import default_gains
from ..model import check_model
from ..network.spec import FilterSpec, NetworkSpec
from .residuals import (
    Decision,
    FilterEvaluator,
    RMSEvaluator,
    decide,
    evaluate,
    held_statistic,
)

__all__ = ['Diagnoser', 'wilson_interval', 'rate_per_hour',
           'ThresholdResult', 'calibrate_threshold', 'DiagnosisStudy',
           'diagnosis_study', 'plot_roc', 'plot_detection_time',
           'diagnosis_report', 'write_json_atomic', 'savefig_atomic']

_Z95 = 1.959963984540054


def wilson_interval(k, n, z=_Z95):
    r"""Wilson score interval of a binomial proportion :math:`k/n`.

    .. math::

        \frac{\hat p + z^2/2n \pm z \sqrt{\hat p (1 - \hat p)/n + z^2/4n^2}}
             {1 + z^2/n}

    Parameters
    ----------
    k : int
        Successes, ``0 <= k <= n``.
    n : int
        Trials, > 0.
    z : float, optional
        Normal quantile (default 1.96: 95 %).

    Returns
    -------
    (float, float)
        Lower and upper bounds.
    """
    n = as_scalar(n, 'n', integer=True, positive=True)
    k = as_scalar(k, 'k', integer=True, nonnegative=True)
    if k > n:
        raise ValueError(f"k must be <= n={n}; received k={k}")
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half) if k else 0.0,
            min(1.0, mid + half) if k < n else 1.0)


def rate_per_hour(p, duration):
    r"""Alarm rate per hour of a per-run probability: :math:`-\ln(1-p)\,3600/T`.

    Parameters
    ----------
    p : float or ndarray
        Probability of at least one alarm in a run of length `duration`.
    duration : float
        Run length :math:`T` (s).

    Returns
    -------
    float or ndarray
        Alarms per hour.
    """
    p = np.asarray(p, dtype=float)
    with np.errstate(divide='ignore'):
        out = -np.log1p(-np.minimum(p, 1.0)) * 3600.0 / duration
    return out if out.ndim else float(out)


@dataclass(frozen=True)
class Diagnoser:
    r"""Residual evaluation and decision on the fault estimates ``fhat[j]``.

    Attributes
    ----------
    evaluator : FilterEvaluator or RMSEvaluator
        Default ``FilterEvaluator()`` (:math:`\theta = |\hat f_j|`).
    hold : float
        Hold time of the decision (s).
    latch : bool
        Latching alarms (the studies need it: one alarm ends a run's
        monitoring).
    isolation_delay : float
        Seconds from the first alarm to the isolation decision
        (:class:`~ncsftc_control.diagnosis.Decision`).
    """

    evaluator: object = field(default_factory=FilterEvaluator)
    hold: float = 0.0
    latch: bool = True
    isolation_delay: float = 0.0

    def __post_init__(self):
        if not isinstance(self.evaluator, (FilterEvaluator, RMSEvaluator)):
            raise TypeError("evaluator must be a FilterEvaluator or an "
                            "RMSEvaluator; received "
                            f"{type(self.evaluator).__name__}")
        as_scalar(self.hold, 'hold', nonnegative=True)
        as_scalar(self.isolation_delay, 'isolation_delay', nonnegative=True)

    def decision(self, threshold):
        """The :class:`Decision` with these thresholds.

        Parameters
        ----------
        threshold : float or array_like
            Threshold of each residual (a scalar applies to all).

        Returns
        -------
        Decision
            The decision with this diagnoser's hold time, latching and
            isolation delay.
        """
        return Decision(threshold, hold=self.hold, latch=self.latch,
                        isolation_delay=self.isolation_delay)

    def statistic(self, fhat, dt):
        """Hold-filtered evaluated residual (alarm iff it exceeds the threshold).

        Parameters
        ----------
        fhat : ndarray, shape (R, l, N)
            Fault estimates of `R` runs, sampled every `dt`.
        dt : float
            Sample time (s).

        Returns
        -------
        ndarray, shape (R, l, N)
            The smallest evaluated residual over each hold window
            (:func:`~ncsftc_control.diagnosis.held_statistic`).
        """
        return held_statistic(evaluate(fhat, self.evaluator, dt), self.hold, dt)


# ------------------------------------------------------------- the runs
@dataclass(frozen=True)
class _Setup:
    model: object
    gains: object
    scenario: str
    network: object
    dt: float
    diagnoser: Diagnoser


def _check_setup(model, gains, scenario, network, dt, diagnoser):
    if model is None:
        raise TypeError("model is required: pass the NCSModel to study; "
                        "received None")
    model = check_model(model)
    gains = default_gains(model) if gains is None else gains
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    check_scenario(scenario)
    if isinstance(network, str) and network == 'mean':
        network = None
    if network is not None and not isinstance(network, (FilterSpec,
                                                        NetworkSpec)):
        raise TypeError("network must be None, 'mean', a FilterSpec or a "
                        f"NetworkSpec; received {type(network).__name__}")
    dt = as_scalar(dt, 'dt', positive=True)
    diagnoser = Diagnoser() if diagnoser is None else diagnoser
    if not isinstance(diagnoser, Diagnoser):
        raise TypeError(f"diagnoser must be a Diagnoser; received "
                        f"{type(diagnoser).__name__}")
    return _Setup(model, gains, scenario, network, dt, diagnoser)


def _fault_profiles(l, channel, size, onset):
    prof = [no_fault() for _ in range(l)]
    if channel is not None:
        prof[channel] = Step(onset, size)
    return prof


def _chunk(setup, runs, seed, duration, channel, size, onset, window,
           block_s, threshold):
    """One chunk of runs (a picklable task): the per-run statistics."""
    model, dt = setup.model, setup.dt
    res = simulate_batch(model, runs=np.asarray(runs), seed=seed,
                         scenario=setup.scenario, gains=setup.gains,
                         network=setup.network, duration=duration, dt=dt,
                         store=('fhat',), metrics=False,
                         chunk_size=max(1, len(runs)),
                         fault=_fault_profiles(model.l, channel, size, onset))
    t = res.t
    theta = evaluate(res.fhat, setup.diagnoser.evaluator, dt)
    m = held_statistic(theta, setup.diagnoser.hold, dt)
    m = np.where(np.isnan(m), -np.inf, m)
    pre = t < onset if channel is not None else np.ones(t.size, dtype=bool)
    post = (t >= onset) & (t < onset + window) if channel is not None else \
        np.zeros(t.size, dtype=bool)
    out = {'runs': np.asarray(runs), 'diverged': res.diverged.copy(),
           'simulated_s': res.simulated_s.copy(),
           'max_pre': m[:, :, pre].max(axis=-1),
           'max_post': (m[:, :, post].max(axis=-1) if post.any()
                        else np.full(m.shape[:2], -np.inf))}
    if block_s is not None:
        nb = int(round(block_s / dt))
        npre = int(pre.sum()) // nb
        blocks = m[:, :, :npre * nb].reshape(m.shape[0], m.shape[1], npre, nb)
        out['block_max'] = blocks.max(axis=-1)
    if threshold is not None:
        dec = setup.diagnoser.decision(threshold)
        alarm, iso = decide(np.nan_to_num(theta, nan=0.0), dec, dt)
        anyal = alarm.any(axis=1)
        first = np.where(anyal.any(axis=-1), np.argmax(anyal, axis=-1), -1)
        out['first_alarm_s'] = np.where(first >= 0, t[np.maximum(first, 0)],
                                        np.nan)
        out['isolated'] = iso[:, -1]
    return out


def _run_tasks(tasks, scheduler, timeout=10.0, retries=2):
    """Run (function, args) tasks locally or on a cluster, in task order."""
    if scheduler is None:
        return [fn(*args) for fn, args in tasks], 'local'
    from ..loop.montecarlo import connect_scheduler
    client = connect_scheduler(scheduler, timeout)
    engine = str(getattr(client.scheduler, 'address', scheduler))
    try:
        futs = [client.submit(fn, *args, retries=retries, pure=False,
                              key=f"ncsftc-diag-{i}-{time.time_ns()}")
                for i, (fn, args) in enumerate(tasks)]
        out = client.gather(futs)
    finally:
        if isinstance(scheduler, str):
            client.close()
    return out, engine


def _collect(parts):
    keys = parts[0].keys()
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def _simulate_set(setup, runs, seed, duration, *, channel=None, size=0.0,
                  onset=0.0, window=0.0, block_s=None, threshold=None,
                  chunk_size=100, scheduler=None):
    idx = list(range(runs))
    tasks = [(_chunk, (setup, idx[s:s + chunk_size], seed, duration, channel,
                       size, onset, window, block_s, threshold))
             for s in range(0, runs, chunk_size)]
    parts, engine = _run_tasks(tasks, scheduler)
    return _collect(parts), engine


# ------------------------------------------------------------ calibration
@dataclass
class ThresholdResult:
    """Thresholds for a target false-alarm rate (see :func:`calibrate_threshold`).

    Attributes
    ----------
    threshold : ndarray, shape (l,)
        Threshold of each residual ``fhat[j]``.
    ci95 : ndarray, shape (l, 2)
        Bootstrap 95 % interval of each threshold (over runs).
    far_per_hour : float
        Target false-alarm rate of the diagnoser (all residuals).
    method : list of str
        Per residual: ``'empirical'`` (the quantile is inside the data),
        ``'gumbel'`` or ``'gev'`` (extrapolated by the fitted tail), or
        ``'sample-max'`` (fewer than 10 maxima, or all equal: the largest
        one, without extrapolation).
    tail_fit : list of list of float
        Per residual, the fitted parameters of the block maxima
        (``scipy.stats.gumbel_r``: location, scale;
        ``scipy.stats.genextreme``: shape, location, scale).
    block_s : float
        Block length (s).
    blocks : int
        Blocks per residual.
    runs, seed : int
        Fault-free runs and their base seed.
    duration : float
        Run length (s).
    wall_s : float
        Wall time of the calibration (s).
    engine : str
        ``'local'`` or the address of the dask scheduler the runs ran on.
    """

    threshold: np.ndarray
    ci95: np.ndarray
    far_per_hour: float
    method: list
    tail_fit: list
    block_s: float
    blocks: int
    runs: int
    seed: int
    duration: float
    wall_s: float = 0.0
    engine: str = 'local'


def _block_quantile(x, p_block, tail='gumbel', min_tail=10):
    """(threshold, method, params) for the exceedance probability p_block."""
    from scipy.stats import genextreme, gumbel_r
    x = np.sort(x[np.isfinite(x)])
    if x.size == 0:
        raise ValueError("the calibration runs gave no finite maxima (every "
                         "run diverged?); received 0 usable blocks")
    if x.size * p_block >= min_tail:
        return float(np.quantile(x, 1 - p_block)), 'empirical', ()
    if x.size < min_tail or np.ptp(x) <= 1e-12 * max(1.0, abs(x[-1])):
        # too few (or identical) maxima to fit a tail: the largest one
        return float(x[-1]), 'sample-max', ()
    if tail == 'gev':
        par = genextreme.fit(x)
        q = genextreme.ppf(1 - p_block, *par)
    else:
        par = gumbel_r.fit(x)
        q = gumbel_r.ppf(1 - p_block, *par)
    return float(q), tail, par


def calibrate_threshold(model, *, gains=None, far_per_hour=0.01,
                        runs=1000, seed=0, scenario='case2-disturbed',
                        network=None, duration=100.0, dt=0.01,
                        diagnoser=None, block_s=None, tail='gumbel',
                        bootstrap=200, chunk_size=100, scheduler=None,
                        **kwargs):
    r"""Calibrate thresholds for a target false-alarm rate per hour from fault-free runs.

    The fault-free runs have the scenario's disturbance and noise and no
    fault.  For residual :math:`j` the target is ``far_per_hour / l``; over
    a block of ``block_s`` seconds it is the exceedance probability
    :math:`p_b = 1 - \exp(-\mathrm{FAR}_j\, T_b/3600)` of the block maximum
    of the hold-filtered evaluated residual.  The threshold is its
    :math:`1 - p_b` quantile: empirical if at least 10 block maxima are
    expected above it, otherwise from the fitted tail: a Gumbel
    distribution (default; conservative when the block maxima are bounded,
    as they are when a bounded disturbance dominates the residual) or a
    generalised extreme-value distribution (``tail='gev'``, which can
    follow a bounded tail).  The 95 % interval is the 2.5-97.5 % range over
    `bootstrap` resamplings of the runs (whole runs, so the dependence of
    the blocks within a run is kept).

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains, optional
        Default :func:`~ncsftc_control.default_gains`.
    far_per_hour : float, optional
        Target false alarms per hour of operation (default 0.01: one per
        100 h).
    runs : int, optional
        Fault-free runs.
    seed : int, optional
        Base seed of the runs.
    scenario : str, optional
        Its disturbance and noise are used (default ``'case2-disturbed'``).
    network : None, 'mean', FilterSpec or NetworkSpec, optional
        The mean-value filter (default) or a packet channel.
    duration, dt : float, optional
        Run length and sample time (s).
    diagnoser : Diagnoser, optional
        Evaluation and decision (default ``Diagnoser()``).
    block_s : float, optional
        Block length (s), a multiple of `dt`; default `duration` (one block
        per run).  The false-alarm rate of :func:`diagnosis_study` counts
        runs with an alarm, so one block per run calibrates exactly that
        quantity.  Shorter blocks give more maxima, but they count
        exceedances that recur within a run as separate alarms; with the
        strong within-run dependence of a disturbance whose phases are fixed
        per run this is conservative (fewer runs with an alarm than the
        target).
    tail : {'gumbel', 'gev'}, optional
        Tail model used when the quantile lies beyond the data.
    bootstrap : int, optional
        Bootstrap resamplings (0: no interval).
    chunk_size : int, optional
        Runs per task.
    scheduler : str or distributed.Client, optional
        None: in-process.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    ThresholdResult
        The thresholds, their bootstrap intervals and the tail fits.
    """
    reject_kwargs(kwargs)
    t0 = time.perf_counter()
    setup = _check_setup(model, gains, scenario, network, dt, diagnoser)
    far = as_scalar(far_per_hour, 'far_per_hour', positive=True)
    runs = as_scalar(runs, 'runs', integer=True, positive=True)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    duration = as_scalar(duration, 'duration', positive=True)
    block_s = duration if block_s is None else as_scalar(block_s, 'block_s',
                                                         positive=True)
    if tail not in ('gumbel', 'gev'):
        raise ValueError(f"tail must be 'gumbel' or 'gev'; received {tail!r}")
    if block_s > duration:
        raise ValueError(f"block_s must be <= duration={duration}; received "
                         f"{block_s}")
    bootstrap = as_scalar(bootstrap, 'bootstrap', integer=True,
                          nonnegative=True)
    chunk_size = as_scalar(chunk_size, 'chunk_size', integer=True,
                           positive=True)
    data, engine = _simulate_set(setup, runs, seed, duration, block_s=block_s,
                                 chunk_size=chunk_size, scheduler=scheduler)
    bm = data['block_max']                     # (runs, l, blocks)
    l = bm.shape[1]
    p_block = -np.expm1(-(far / l) * block_s / 3600.0)
    thr, ci, meth, fits = np.zeros(l), np.zeros((l, 2)), [], []
    rng = np.random.default_rng([seed, 7])
    for j in range(l):
        thr[j], mth, par = _block_quantile(bm[:, j].ravel(), p_block, tail)
        meth.append(mth)
        fits.append([float(v) for v in par])
        if bootstrap:
            boot = [_block_quantile(bm[rng.integers(0, runs, runs), j].ravel(),
                                    p_block, tail)[0]
                    for _ in range(bootstrap)]
            ci[j] = np.percentile(boot, [2.5, 97.5])
        else:
            ci[j] = np.nan
    return ThresholdResult(threshold=thr, ci95=ci, far_per_hour=far,
                           method=meth, tail_fit=fits, block_s=block_s,
                           blocks=int(bm.shape[0] * bm.shape[2]), runs=runs,
                           seed=seed, duration=duration,
                           wall_s=time.perf_counter() - t0, engine=engine)


# ---------------------------------------------------------------- study
@dataclass
class DiagnosisStudy:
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


def _percentiles(x):
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {'p05': None, 'p50': None, 'p95': None, 'mean': None,
                'count': 0}
    p05, p50, p95 = np.percentile(x, [5, 50, 95])
    return {'p05': float(p05), 'p50': float(p50), 'p95': float(p95),
            'mean': float(np.mean(x)), 'count': int(x.size)}


def diagnosis_study(model, *, threshold, gains=None, runs=1000, seed=0,
                    faulty_runs=None, fault_sizes=(0.5,), channels=None,
                    onset=20.0, window=10.0, scenario='case2-disturbed',
                    network=None, duration=100.0, dt=0.01, diagnoser=None,
                    roc_scales=None, chunk_size=100, scheduler=None,
                    **kwargs):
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
        Default :func:`~ncsftc_control.default_gains`.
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
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    DiagnosisStudy
        Rates, intervals, detection times, the confusion matrix and the ROC
        curve.
    """
    reject_kwargs(kwargs)
    t0 = time.perf_counter()
    setup = _check_setup(model, gains, scenario, network, dt, diagnoser)
    l = setup.model.l
    if isinstance(threshold, ThresholdResult):
        threshold = threshold.threshold
    tau = np.atleast_1d(np.asarray(threshold, dtype=float))
    if tau.size == 1:
        tau = np.full(l, tau[0])
    if tau.shape != (l,) or not np.all(np.isfinite(tau)) or np.any(tau <= 0):
        raise ValueError(f"threshold must be a positive number or {l} "
                         f"positive numbers; received {threshold!r}")
    runs = as_scalar(runs, 'runs', integer=True, positive=True)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    faulty_runs = runs if faulty_runs is None else as_scalar(
        faulty_runs, 'faulty_runs', integer=True, positive=True)
    sizes = [as_scalar(s, 'fault_sizes', positive=True) for s in fault_sizes]
    if not sizes:
        raise ValueError("fault_sizes must list at least one size; received "
                         "()")
    channels = list(range(l)) if channels is None else list(channels)
    for c in channels:
        if not isinstance(c, (int, np.integer)) or not 0 <= c < l:
            raise ValueError(f"channels must list fault channels in "
                             f"0..{l - 1}; received {channels!r}")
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
    cols = labels + ['ambiguous']
    conf = np.zeros((l + 1, l + 2), dtype=int)
    for dec in ff['isolated'][ok]:
        conf[0, _column(dec, l)] += 1
    ratio_ff = np.max(ff['max_pre'][ok] / tau, axis=1)
    cases, per_run = [], {'fault_free': ff}
    det_all = []
    for c in channels:
        for s in sizes:
            d, _ = _simulate_set(setup, faulty_runs, seed + runs, fdur,
                                 channel=c, size=s, onset=onset,
                                 window=window, threshold=tau,
                                 chunk_size=chunk_size, scheduler=scheduler)
            per_run[f'f[{c}]={s:g}'] = d
            okd = ~d['diverged']
            fa = d['first_alarm_s'][okd]
            early = fa < onset
            hit = (fa >= onset) & (fa < fd)
            k, n = int(hit.sum()), int(okd.sum())
            iso = d['isolated'][okd]
            for h, dec in zip(hit, iso, strict=True):
                conf[c + 1, _column(dec, l) if h else 0] += 1
            det_all.append((np.max(d['max_pre'][okd] / tau, axis=1),
                            np.max(d['max_post'][okd] / tau, axis=1)))
            cases.append({
                'channel': int(c), 'size': float(s), 'runs': n,
                'detection_probability': k / n if n else float('nan'),
                'detection_ci95': list(wilson_interval(k, n)) if n else None,
                'missed_detection_rate': 1 - k / n if n else float('nan'),
                'early_alarms': int(early.sum()),
                'detection_time_s': _percentiles(fa[hit] - onset),
                'correct_isolation': (float(np.mean(iso[hit] == c + 1))
                                      if k else float('nan'))})
    pre = np.concatenate([a for a, _ in det_all])
    post = np.concatenate([b for _, b in det_all])
    roc = {'scale': scales,
           'false_alarm_rate_per_hour': np.array(
               [rate_per_hour(np.mean(ratio_ff > sc), duration)
                for sc in scales]),
           'detection_probability': np.array(
               [np.mean((pre <= sc) & (post > sc)) for sc in scales])}
    return DiagnosisStudy(
        threshold=tau,
        false_alarm_rate_per_hour=rate_per_hour(k_fa / n_ff, duration),
        false_alarm_ci95=(rate_per_hour(p_lo, duration),
                          rate_per_hour(p_hi, duration)),
        false_alarm_runs=k_fa, fault_free_runs=n_ff, faults=cases,
        confusion={'labels': {'rows': labels, 'columns': cols},
                   'matrix': conf.tolist()},
        roc=roc, runs=per_run, onset=onset, window=window, duration=duration,
        faulty_duration=fdur,
        diverged=int((~ok).sum() + sum(int(v['diverged'].sum())
                                       for k, v in per_run.items()
                                       if k != 'fault_free')),
        wall_s=time.perf_counter() - t0, engine=engine)


def _column(decision, l):
    """Confusion-matrix column of an isolation decision (0, j + 1 or -1)."""
    return l + 1 if decision < 0 else int(decision)


# ---------------------------------------------------------------- plots
def plot_roc(study, ax=None):
    """Plot the ROC curve: detection probability against false-alarm rate per hour.

    Parameters
    ----------
    study : DiagnosisStudy
        The study (from :func:`diagnosis_study`).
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
        The study (from :func:`diagnosis_study`).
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
                     network_name=None, **kwargs):
    """Calibrate thresholds and measure the diagnoser: the ``ncsftc diagnose`` report.

    Three sets of `runs` runs: fault-free runs with seeds from `seed`
    calibrate the thresholds (:func:`calibrate_threshold`); fault-free runs
    from ``seed + runs`` give the false-alarm rate and faulty runs from
    ``seed + 2 runs`` the detection and isolation (:func:`diagnosis_study`).
    The faulty runs have a step at the first change of the scenario's fault,
    on each channel the scenario's fault uses, of the size the fault jumps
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
        Default :func:`~ncsftc_control.default_gains`.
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
    from ..blocks.faults import fault_change_times, scenario_exogenous
    t0 = time.perf_counter()
    setup = _check_setup(model, gains, scenario, network, dt, diagnoser)
    runs = as_scalar(runs, 'runs', integer=True, positive=True)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    profiles = scenario_exogenous(setup.model, scenario, 0)['fault']
    changes = fault_change_times(profiles)
    if not changes:
        raise ValueError(f"scenario {scenario!r} has no fault to detect; "
                         f"choose one of {[s for s in SCENARIOS if s != 'nofault']}")
    onset = float(changes[0])
    channels = [j for j, prof in enumerate(profiles)
                if abs(float(prof(onset))) > 0]
    if fault_sizes is None:
        fault_sizes = sorted({abs(float(profiles[j](onset))) for j in channels})
    common = dict(gains=setup.gains, scenario=scenario, network=setup.network,
                  duration=duration, dt=dt, diagnoser=setup.diagnoser,
                  scheduler=scheduler)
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

