# calibration.py - thresholds for a target false-alarm rate, from fault-free runs
r"""Thresholds for a target false-alarm rate per hour, from fault-free runs.

:func:`calibrate_threshold` finds, per residual, the threshold whose
exceedance rate is the target false-alarm rate per hour (split equally
between the residuals, so the union bound gives the total), from the maxima
of the hold-filtered evaluated residual
(:func:`~ncsftc_control.diagnosis.decision.held_statistic`) over blocks of
fault-free operation (:mod:`~ncsftc_control.diagnosis.runs`): the empirical
quantile when the data reach it, otherwise the quantile of a Gumbel (or
generalised extreme-value) distribution fitted to the block maxima (maximum
likelihood, :mod:`~ncsftc_control.diagnosis.statistics`), with a bootstrap
95 % interval over runs.  It returns a :class:`ThresholdResult`, which
:func:`~ncsftc_control.diagnosis.study.diagnosis_study` accepts as its
threshold.
"""

import time
from dataclasses import dataclass

import numpy as np

from .._frames import SummaryDisplay, frame, summary_items
from .._validation import as_scalar, reject_kwargs
from .runs import _check_setup, _simulate_set
from .statistics import _block_quantile

__all__ = ['ThresholdResult', 'calibrate_threshold']

_SUMMARY = ('threshold', 'far_per_hour', 'method', 'runs', 'duration',
            'block_s', 'blocks', 'engine')


@dataclass(repr=False)
class ThresholdResult(SummaryDisplay):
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

    def rows(self):
        """One record per residual: its threshold, interval, method and tail fit.

        Returns
        -------
        list of dict
            ``residual`` (``'fhat[j]'``), ``threshold``, ``ci95_low``,
            ``ci95_high``, ``method`` and ``tail_fit`` (the fitted
            parameters, a tuple; empty without a fit).
        """
        thr, ci = np.asarray(self.threshold), np.asarray(self.ci95)
        return [{'residual': f'fhat[{j}]', 'threshold': float(thr[j]),
                 'ci95_low': float(ci[j, 0]), 'ci95_high': float(ci[j, 1]),
                 'method': self.method[j], 'tail_fit': tuple(self.tail_fit[j])}
                for j in range(thr.size)]

    def to_dataframe(self):
        """The thresholds as a table, one row per residual (:meth:`rows`).

        Returns
        -------
        pandas.DataFrame
            Columns ``residual``, ``threshold``, ``ci95_low``,
            ``ci95_high``, ``method``, ``tail_fit``.
        """
        return frame(self.rows(), ['residual', 'threshold', 'ci95_low',
                                   'ci95_high', 'method', 'tail_fit'])

    def _summary(self):
        return summary_items(self, _SUMMARY)

    def _summary_title(self):
        return f'ThresholdResult: {self.far_per_hour:g} false alarms per hour'


def calibrate_threshold(model, *, gains=None, far_per_hour=0.01,
                        runs=1000, seed=0, scenario='case2-disturbed',
                        network=None, duration=100.0, dt=0.01,
                        diagnoser=None, block_s=None, tail='gumbel',
                        bootstrap=200, chunk_size=100, scheduler=None,
                        engine='numpy', **kwargs):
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
        Default :func:`~ncsftc_control.design.lmi_loop.default_gains`.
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
        per run).  The false-alarm rate of
        :func:`~ncsftc_control.diagnosis.study.diagnosis_study` counts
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
    engine : {'numpy', 'compiled'}, optional
        The batch engine of the runs
        (:func:`~ncsftc_control.loop.batch.simulate_batch`).
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    ThresholdResult
        The thresholds, their bootstrap intervals and the tail fits.

    Raises
    ------
    MemoryError
        Before any run, if the `runs` of `duration` (in chunks of
        `chunk_size`) would not fit in memory
        (:mod:`~ncsftc_control._resources`; runs estimated to take over a
        minute warn first).
    """
    reject_kwargs(kwargs)
    t0 = time.perf_counter()
    setup = _check_setup(model, gains, scenario, network, dt, diagnoser, engine)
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
