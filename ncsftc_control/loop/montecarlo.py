# montecarlo.py - Monte Carlo studies over seeds, scenarios and parameters
r"""Monte Carlo studies of the loop, locally or on a dask.distributed cluster.

A study is a list of *cases* (a scenario, a network, gains, a model: see
:func:`grid`), each run for ``runs`` seeds with the batched engine
(:func:`~ncsftc_control.loop.batch.simulate_batch`).  Run ``r`` of every case
uses the scenario seed ``seed + r`` and the channel realisation
``(seed, r)``, so a case's per-run results do not depend on where it runs:
the runs are split into the same chunks locally and on a cluster.

Every case names its model: there is no default plant.  Each run's metrics
are :func:`~ncsftc_control.loop.simulation.compute_metrics` of its trajectories
(RMS windows given by ``windows=``, by default derived from the duration
and the fault change times).

For each case :meth:`MonteCarloResult.summary` reports the stable fraction
(:math:`1 -` fraction diverged), the tracking fraction (the runs whose
steady tracking RMS is within a tolerance, :func:`~ncsftc_control.loop.metrics.tracks`:
a stable loop that does not track is never counted as working), the statistics ``mean``, ``p05``,
``p50``, ``p95`` of every metric over the **stable** runs only (a study
whose runs all diverged has no metric statistics: they are NaN with count
0), the diverged runs separately (their count, fraction and divergence
times), and bands over time (mean and 5-95 % percentiles) of the tracking
error of the first output, :math:`y_0 - y_{d,0}`, and of the fault
estimate.
"""

import itertools
import multiprocessing
import time
import warnings
from dataclasses import dataclass, field

import numpy as np

from .._frames import SummaryDisplay, describe_value, frame
from .._validation import as_scalar, reject_kwargs
from ..blocks.scenarios import (
    check_scenario,
    check_scenarios,
    scenario_exogenous,
)
from ..defaults import DEFAULT_DT
from ..design.lmi_loop import default_gains
from ..model import NCSModel
from ..network.spec import FilterSpec, NetworkSpec
from ._studyplan import plan_study
from .batch import SIGNALS, _simulate
from .compiled import check_engine
from .metrics import (
    _check_window,
    check_tracking_tol,
    flatten_metrics,
    rms_key_window,
    steady_rms_key,
    tracks,
)
from .tasks import (  # noqa: F401 - connect_scheduler: its old path
    blas_threads,
    connect_scheduler,
    local_jobs,
    progress_bar,
    run_tasks,
)

__all__ = ['Case', 'grid', 'run_monte_carlo', 'MonteCarloResult',
           'summarize', 'plot_bands']


@dataclass
class Case:
    """One configuration of a Monte Carlo study.

    Attributes
    ----------
    name : str
        Case label.
    scenario : str
        Named scenario.
    network : FilterSpec or NetworkSpec or None
        None: the mean-value filter with the model's rate.
    gains : LoopGains or None
        None: :func:`default_gains` of the model.
    model : NCSModel
        The plant (required: :func:`run_monte_carlo` rejects a case without
        one).
    compensation : bool
        False runs the loop with ``L3 = 0``.
    params : dict
        Free-form labels (for example the mean delay), copied to each run.
    """

    name: str
    scenario: str = 'case2-disturbed'
    network: object = None
    gains: object = None
    model: object = None
    compensation: bool = True
    params: dict = field(default_factory=dict)


def grid(scenarios=('case2-disturbed',), networks=None, gains=None,
         model=None, compensation=True):
    """Build the cases for every combination of scenarios, networks and gains.

    Parameters
    ----------
    scenarios : sequence of str, optional
        Named scenarios.
    networks : dict of str to FilterSpec/NetworkSpec/None, optional
        Default ``{'mean': None}``.
    gains : dict of str to LoopGains/None, optional
        Default ``{'default': None}``.
    model : NCSModel
        The plant of every case (required).
    compensation : bool, optional
        False runs the loop with ``L3 = 0``.

    Returns
    -------
    list of Case
        One case per combination.

    Raises
    ------
    TypeError
        If `model` is missing or not an NCSModel.
    """
    if not isinstance(model, NCSModel):
        raise TypeError("model must be an NCSModel (grid has no default "
                        f"model); received {type(model).__name__}")
    networks = {'mean': None} if networks is None else dict(networks)
    gains = {'default': None} if gains is None else dict(gains)
    scenarios = check_scenarios(scenarios)
    return [Case(name=f"{sc}/{nname}/{gname}", scenario=sc, network=net,
                 gains=gn, model=model, compensation=compensation,
                 params={'scenario': sc, 'network': nname, 'gains': gname})
            for sc, (nname, net), (gname, gn) in itertools.product(
                scenarios, networks.items(), gains.items())]


def summarize(values):
    """``mean``, ``p05``, ``p50``, ``p95`` and ``count`` of the finite values.

    Parameters
    ----------
    values : array_like
        Values (nan and None are left out).

    Returns
    -------
    dict
        NaN statistics (count 0) if no value is finite.
    """
    x = np.asarray(values, dtype=float)
    x = x[np.isfinite(x)]
    if x.size == 0:
        return {'mean': float('nan'), 'p05': float('nan'),
                'p50': float('nan'), 'p95': float('nan'), 'count': 0}
    p05, p50, p95 = np.percentile(x, [5, 50, 95])
    return {'mean': float(np.mean(x)), 'p05': float(p05), 'p50': float(p50),
            'p95': float(p95), 'count': int(x.size)}


def _run_chunk(case, runs, seed, duration, dt, keep_every, windows=None,
               tracking_tol=None, store=None, engine='numpy'):
    """One chunk of runs of a case (a picklable task); metrics streamed, bands and `store` kept."""
    model = case.model
    gains = default_gains(model) if case.gains is None else case.gains
    profiles = scenario_exogenous(model, case.scenario, seed)['fault']
    res = _simulate(model, runs=np.asarray(runs), seed=seed,
                    scenario=case.scenario, gains=gains, network=case.network,
                    duration=duration, dt=dt, compensation=case.compensation,
                    divergence_bound=1e6, store=store, metrics=True,
                    chunk_size=max(1, len(runs)), progress=None, fault=None,
                    windows=windows, tracking_tol=tracking_tol,
                    bands=keep_every, blocks={}, metric_duration=duration,
                    profiles=profiles, engine=engine)
    per_run = []
    for j, r in enumerate(res.runs):
        row = {'case': case.name, 'run': int(r),
               'seed': int(res.scenario_seeds[j]),
               'diverged': bool(res.diverged[j]),
               'diverged_at': (None if not res.diverged[j]
                               else float(res.diverged_at[j])),
               'simulated_s': float(res.simulated_s[j])}
        row.update(case.params)
        row.update(flatten_metrics(res.metrics[j]))
        row['tracking'] = bool(res.tracking[j])
        row.update({f'tracking_tol[{i}]': float(v)
                    for i, v in enumerate(res.tracking_tol[j])})
        per_run.append(row)
    return {'per_run': per_run, 'bands': res.bands, 'wall_s': res.wall_s,
            'simulated_s': float(np.sum(res.simulated_s)),
            'signals': dict(res.signals)}


@dataclass(repr=False)
class MonteCarloResult(SummaryDisplay):
    """Results of :func:`run_monte_carlo`.

    Attributes
    ----------
    cases : list of Case
        The cases of the study.
    runs, seed : int
        Number of runs per case, and the base seed of the study.
    per_run : list of dict
        One row per (case, run): ``case``, ``run``, ``seed``, ``diverged``,
        ``diverged_at``, ``simulated_s``, the case's params, the
        flattened metrics, ``tracking`` (the run's steady tracking RMS is
        within its tolerance, :func:`~ncsftc_control.loop.metrics.tracks`)
        and ``tracking_tol[i]`` (the tolerance of output ``i``; NaN for a
        diverged run under the default tolerance).
    bands : dict
        Case name -> ``t``, and arrays (runs, samples) ``track_err`` and
        ``fhat`` (decimated; nan after a run diverges).
    failed : list of dict
        Chunks that could not be computed (case, runs, error), if any.
    wall_s : float
        Wall time of the study (s).
    simulated_s : float
        Total simulated time over all runs (s).
    engine : str
        ``'local'`` or the scheduler address.
    tracking_tol : float or list of float or None
        The tolerance given to :func:`run_monte_carlo` (None: the default,
        :func:`~ncsftc_control.loop.metrics.default_tracking_tol`).
    signals : dict
        Case name -> signal name -> array (runs, signals, samples), the
        trajectories of ``run_monte_carlo(store=...)`` (nan after a run
        diverges); empty by default.
    """

    cases: list
    runs: int
    seed: int
    per_run: list
    bands: dict
    failed: list = field(default_factory=list)
    wall_s: float = 0.0
    simulated_s: float = 0.0
    engine: str = 'local'
    tracking_tol: object = None
    signals: dict = field(default_factory=dict)

    def rows(self, case=None):
        """Per-run rows, optionally of one case (by name).

        Parameters
        ----------
        case : str, optional
            Case name.

        Returns
        -------
        list of dict
            The per-run rows of the case.
        """
        return [r for r in self.per_run if case is None or r['case'] == case]

    def stable_fraction(self, case=None):
        """Fraction of runs (of one case, or all) that did not diverge.

        Parameters
        ----------
        case : str, optional
            Case name.

        Returns
        -------
        float
            Fraction of the case's runs that did not diverge.
        """
        rows = self.rows(case)
        return float(np.mean([not r['diverged'] for r in rows])) if rows \
            else float('nan')

    def metric_names(self):
        """Return the names of the flattened metrics.

        Returns
        -------
        list of str
            Metric names in a stable order.
        """
        skip = {'case', 'run', 'seed', 'diverged', 'diverged_at',
                'simulated_s', 'tracking'}
        skip |= {k for c in self.cases for k in c.params}
        names = []
        for r in self.per_run:
            for k in r:
                if k not in skip and k not in names \
                        and not k.startswith('tracking_tol['):
                    names.append(k)
        return names

    def tracking(self, case=None, tracking_tol=None):
        """Per-run tracking decisions (of one case, or all) and their tolerances.

        Parameters
        ----------
        case : str, optional
            Case name.
        tracking_tol : float or array_like, optional
            Absolute tolerance on the steady tracking RMS: a scalar (every
            output) or one value per output, finite and > 0.  Default: the
            tolerance each run was judged with in :func:`run_monte_carlo`
            (its ``tracking`` and ``tracking_tol[i]`` columns).

        Returns
        -------
        decisions : list of bool
            One per row of :meth:`rows`: the run did not diverge and the RMS
            of every output over the steady window (the latest-ending
            ``track_rms_{t0}_{t1}``) is at most its tolerance.
        tolerances : list of list of float
            The tolerance per output of each row.

        Raises
        ------
        ValueError
            If `tracking_tol` is not finite and > 0, or not a scalar or one
            value per output of the cases' models.
        """
        rows = self.rows(case)
        if tracking_tol is None:
            out = [(bool(r['tracking']), _row_list(r, 'tracking_tol'))
                   for r in rows]
        else:
            for c in self.cases:
                if case is None or c.name == case:
                    check_tracking_tol(tracking_tol, c.model.p)
            out = []
            for r in rows:
                rms = _row_list(r, steady_rms_key(r))
                tol = check_tracking_tol(tracking_tol, len(rms))
                out.append((tracks(rms, tol, r['diverged']), tol.tolist()))
        return [d for d, _ in out], [t for _, t in out]

    def tracking_fraction(self, case=None, tracking_tol=None):
        """Fraction of runs (of one case, or all) that track.

        Parameters
        ----------
        case : str, optional
            Case name.
        tracking_tol : float or array_like, optional
            Absolute tolerance, as in :meth:`tracking` (default: the one the
            runs were judged with).

        Returns
        -------
        float
            Fraction of the runs whose steady tracking RMS is within the
            tolerance (diverged runs never track); NaN without runs.
        """
        decisions, _ = self.tracking(case, tracking_tol)
        return float(np.mean(decisions)) if decisions else float('nan')

    def summary(self, case=None, tracking_tol=None):
        """Summarise a case: every metric over its stable runs, the diverged runs apart.

        Parameters
        ----------
        case : str, optional
            Default: all runs together.
        tracking_tol : float or array_like, optional
            Absolute tolerance on the steady tracking RMS (a scalar, or one
            value per output); default: the one the runs were judged with in
            :func:`run_monte_carlo` (its `tracking_tol`, by default
            :func:`~ncsftc_control.loop.metrics.default_tracking_tol`).

        Returns
        -------
        dict
            ``runs``, ``completed_runs``
                Runs computed: the denominator of every fraction (``failed`` chunks' runs are not).
            ``stable_fraction``
                Fraction of the runs that did not diverge.
            ``stable_runs``, ``diverged_runs``
                Their counts.
            ``tracking_fraction``
                Fraction of the runs that track (:meth:`tracking`): did not
                diverge, and the RMS of every output over the steady window
                is at most its tolerance.  At most ``stable_fraction``.
            ``tracking_runs``
                Their count.
            ``tracking_tol``
                The tolerance per output (list of float) the stable runs were
                judged with; a dict case name -> list if the cases of the
                summary differ; None if no run is stable and no tolerance was
                given (the default needs a stable run's reference).
            ``tracking_window``
                The steady window ``[t0, t1]`` (s) (a dict case name -> window
                if the cases differ; None without runs).
            ``diverged_fraction``
                ``diverged_runs / runs``.
            ``diverged_at_s``
                Divergence time of each diverged run (s), sorted.
            ``metrics``
                Name -> :func:`summarize` dict **over the stable runs only**
                (within them, over the runs where the metric is defined: its
                ``count``).  With no stable run every statistic is NaN with
                ``count`` 0: metrics of diverged runs describe truncated
                trajectories and are never averaged in.  The entry
                ``diverged_at`` summarises the divergence times of the
                diverged runs.
        """
        rows = self.rows(case)
        stable = [r for r in rows if not r['diverged']]
        times = sorted(float(r['diverged_at']) for r in rows if r['diverged']
                       and r['diverged_at'] is not None)
        n_div = len(rows) - len(stable)
        decisions, tols = self.tracking(case, tracking_tol)
        out = {'runs': len(rows), 'completed_runs': len(rows),
               'stable_fraction': self.stable_fraction(case), 'stable_runs': len(stable),
               'diverged_runs': n_div,
               'diverged_fraction': n_div / len(rows) if rows else float('nan'),
               'diverged_at_s': times,
               'tracking_fraction': (float(np.mean(decisions)) if rows
                                     else float('nan')),
               'tracking_runs': int(sum(decisions)),
               'tracking_tol': _per_case(
                   (r['case'], t) for r, t in zip(rows, tols, strict=True)
                   if not r['diverged']),
               'tracking_window': _per_case(
                   (r['case'], list(rms_key_window(steady_rms_key(r))))
                   for r in rows),
               'metrics': {}}
        for name in self.metric_names():
            out['metrics'][name] = summarize([r.get(name, np.nan)
                                              for r in stable])
        out['metrics']['diverged_at'] = summarize(times)
        return out

    def table(self):
        """One summary line per case: name, stable and tracking fractions, median RMS.

        The RMS is that of the first output over the last RMS window (the
        latest-ending ``track_rms_{t0}_{t1}``), over the stable runs.

        Returns
        -------
        list of dict
            Keys ``case``, ``runs`` (= ``completed_runs``), ``stable_fraction``, ``stable_runs``,
            ``diverged_runs``, ``tracking_fraction``, ``tracking_runs``,
            ``'<rms key>[0] p50'`` and the case's params.
        """
        rms_keys = [k for k in self.metric_names()
                    if k.startswith('track_rms_') and k.endswith('[0]')]
        key = max(rms_keys, key=_window_end, default=None)
        out = []
        for c in self.cases:
            s = self.summary(c.name)
            row = {'case': c.name, 'runs': s['runs'], 'completed_runs': s['completed_runs'],
                   'stable_fraction': s['stable_fraction'],
                   'stable_runs': s['stable_runs'],
                   'diverged_runs': s['diverged_runs'],
                   'tracking_fraction': s['tracking_fraction'],
                   'tracking_runs': s['tracking_runs']}
            if key is not None:
                row[f'{key} p50'] = s['metrics'].get(key, {}).get('p50')
            row.update(c.params)
            out.append(row)
        return out

    def to_dataframe(self):
        """Return the per-run rows as a DataFrame, one row per (case, run).

        Returns
        -------
        pandas.DataFrame
            The records of :meth:`rows`, columns in their order (a metric a
            run does not have is NaN; ``diverged_at`` is NaN for a stable
            run).
        """
        df = frame(self.rows())
        if 'diverged_at' in df:       # None (stable) as NaN, even when no run diverged
            df['diverged_at'] = df['diverged_at'].astype(float)
        return df

    def summary_frame(self):
        """Return the statistics of every case and metric as a DataFrame.

        Returns
        -------
        pandas.DataFrame
            One row per case and metric: ``case``, ``metric``, ``mean``,
            ``p05``, ``p50``, ``p95`` and ``count``, the numbers of
            :meth:`summary` of the case (over its stable runs; the metric
            ``diverged_at`` over its diverged runs).
        """
        rows = []
        for c in self.cases:
            for name, stats in self.summary(c.name)['metrics'].items():
                rows.append({'case': c.name, 'metric': name, **stats})
        return frame(rows, columns=_SUMMARY_COLUMNS)

    def _summary(self):
        return [('cases', str(len(self.cases))), ('runs', str(self.runs)),
                ('seed', str(self.seed)),
                ('stable_fraction', describe_value(self.stable_fraction())),
                ('tracking_fraction', describe_value(self.tracking_fraction())),
                ('failed', str(len(self.failed))), ('engine', self.engine),
                ('wall_s', describe_value(self.wall_s, 4))]

    def _summary_title(self):
        return f'{type(self).__name__}: {len(self.cases)} case(s) x {self.runs} runs'

    def _summary_table(self):
        return frame(self.table())


#: Columns of :meth:`MonteCarloResult.summary_frame`.
_SUMMARY_COLUMNS = ('case', 'metric', 'mean', 'p05', 'p50', 'p95', 'count')


def _window_end(key):
    # 'track_rms_60_100[0]' -> (100.0, 60.0): sort by end, then start
    return rms_key_window(key)[::-1]


def _row_list(row, key):
    """The flattened entries ``key[0]``, ``key[1]``, ... of a row, as a list."""
    out = []
    while f'{key}[{len(out)}]' in row:
        out.append(row[f'{key}[{len(out)}]'])
    return out


def _per_case(pairs):
    """One value if every case has the same (the first of each case), else a dict by case."""
    by_case = {}
    for name, value in pairs:
        by_case.setdefault(name, value)
    values = list(by_case.values())
    if not values:
        return None
    return values[0] if all(v == values[0] for v in values) else by_case


def run_monte_carlo(cases=None, *, runs=100, seed=0, duration=100.0,
                    dt=DEFAULT_DT, scheduler=None, progress=True,
                    chunk_size=None, keep_every=10, retries=2, timeout=5.0,
                    windows=None, tracking_tol=None, workers=None, store=None,
                    engine='numpy', **kwargs):
    """Run every case for `runs` seeds; locally or on a dask cluster.

    Parameters
    ----------
    cases : list of Case
        The study (required; :func:`grid` builds one): each case names its
        model.
    runs : int, optional
        Runs per case.
    seed : int, optional
        Base seed (run ``r``: scenario seed ``seed + r``, channel
        ``(seed, r)``).
    duration, dt : float, optional
        Length of each run and sample time (s).
    scheduler : str or distributed.Client, optional
        None (default): in-process.  Otherwise the address of a
        dask.distributed scheduler; chunks are submitted as tasks with
        `retries` (a task on a lost worker is re-run elsewhere; a chunk
        that still fails is listed in ``failed``, its runs missing).
    progress : bool, optional
        Show a tqdm progress bar (runs done).
    chunk_size : int, optional
        Runs per task (the same locally and on a cluster).  Default None:
        :func:`~ncsftc_control.loop.tasks.default_chunk_size` of `runs`
        (one chunk up to 255 runs, else at least two of at most 512),
        halved while a chunk does not fit in memory
        (:mod:`~ncsftc_control.loop._studyplan`).  A run's row does not
        depend on `workers`; in its last bits it may depend on the width of
        its chunk (BLAS kernels differ by width).
    keep_every : int, optional
        Decimation of the stored bands.
    retries : int, optional
        Retries of a failed task on the cluster.
    timeout : float, optional
        Deadline (s) of each wait on a cluster (:func:`~ncsftc_control.loop.tasks.run_tasks`).
    windows : sequence of (t0, t1), optional
        RMS windows of every run's metrics (s); default derived from
        `duration` and the fault change times
        (:func:`~ncsftc_control.loop.metrics.default_rms_windows`).
    tracking_tol : float or array_like, optional
        Absolute tolerance on each run's steady tracking RMS (the RMS of
        ``y_i - yd_i`` over the latest-ending window): a scalar (every
        output) or one value per output, finite and > 0.  Default, per
        output: 10 % of the reference's amplitude over the window (the
        largest ``|yd_i|``), at least 1 % of the output's range over the
        unit box of states
        (:func:`~ncsftc_control.loop.metrics.default_tracking_tol`).  A run
        tracks when every output is within its tolerance and it did not
        diverge; :meth:`MonteCarloResult.summary` reports the fraction.
    workers : int, optional
        Without a scheduler: the number of local processes the chunks run
        in (default None: every core, :func:`os.cpu_count`; 1: in this
        process).  A study of one chunk runs in this process whatever
        `workers`.  The chunks are the same whatever the number of workers
        (`chunk_size` runs each), and every process (this one too, while
        the study runs) uses one BLAS thread, so the results are bit for
        bit the same.
    store : sequence of str, optional
        Trajectories to keep (of
        :data:`~ncsftc_control.loop.batch.SIGNALS`), in
        :attr:`MonteCarloResult.signals`.  Default None keeps none: the
        metrics are computed as the runs go, so memory does not grow with
        `duration` (only the bands, decimated by `keep_every`).
    engine : {'numpy', 'compiled'}, optional
        The engine of every chunk (:func:`~ncsftc_control.loop.batch.simulate_batch`).
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    MonteCarloResult
        Per-run rows, summaries and bands.

    Raises
    ------
    TypeError
        If `cases` is missing, or a case has no model.
    ValueError
        If `tracking_tol` is not finite and > 0, or not a scalar or one
        value per output of every case's model; if `workers` is not a
        positive integer, or is > 1 with a `scheduler`; if `store` names
        an unknown signal.
    MemoryError
        Before any run, if what the study keeps (`runs`, `duration`,
        `store`, `keep_every`) does not fit in memory.

    Notes
    -----
    Each run's metrics are computed as it goes
    (:class:`~ncsftc_control.loop.streaming.StreamingMetrics`).  They equal
    :func:`~ncsftc_control.loop.simulation.compute_metrics` of the run's
    stored trajectory bit for bit, except, for a model with one output and
    a run that diverges inside an RMS window, that window's ``track_rms_*``
    (equal to about 1e-16 relative: the sum of the window's squares with the
    samples after the divergence as zeros, in the pairwise order of the
    whole window).
    """
    reject_kwargs(kwargs)
    if cases is None:
        raise TypeError("cases must be a list of Case (there is no default "
                        "study: build one with grid(model=...)); received None")
    cases = list(cases)
    for k, c in enumerate(cases):
        if not isinstance(c, Case):
            raise TypeError(f"cases[{k}] must be a Case; received "
                            f"{type(c).__name__}")
        check_scenario(c.scenario, f"cases[{k}].scenario")
        if not isinstance(c.model, NCSModel):
            raise TypeError(f"cases[{k}].model must be an NCSModel (a case "
                            "names its model); received "
                            f"{type(c.model).__name__}")
        if c.network is not None and not isinstance(c.network,
                                                     (FilterSpec, NetworkSpec)):
            raise TypeError(f"cases[{k}].network must be None, a FilterSpec "
                            f"or a NetworkSpec; received "
                            f"{type(c.network).__name__}")
    if len({c.name for c in cases}) != len(cases):
        raise ValueError("cases must have distinct names")
    if tracking_tol is not None:
        for c in cases:
            check_tracking_tol(tracking_tol, c.model.p)
    runs = as_scalar(runs, 'runs', integer=True, positive=True)
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    duration = as_scalar(duration, 'duration', positive=True)
    dt = as_scalar(dt, 'dt', positive=True)
    keep_every = as_scalar(keep_every, 'keep_every', integer=True,
                           positive=True)
    if windows is not None:
        windows = [_check_window(w, f'windows[{k}]')
                   for k, w in enumerate(windows)]
        if not windows:
            raise ValueError("windows must hold at least one (t0, t1) (the "
                             "latest-ending is the steady window of the "
                             "tracking decision); received []")
    if store is not None:
        store = (store,) if isinstance(store, str) else tuple(store)
        for name in store:
            if name not in SIGNALS:
                raise ValueError(f"store must list names of {list(SIGNALS)}; "
                                 f"received {name!r}")
    chunk_size = plan_study(cases, runs, duration, dt, store, keep_every,
                            chunk_size, workers, scheduler)
    tasks = [(ci, list(range(s, min(runs, s + chunk_size))))
             for ci in range(len(cases)) for s in range(0, runs, chunk_size)]
    jobs = local_jobs(workers, scheduler, len(tasks))
    bar = progress_bar(progress, runs * len(cases), 'Monte Carlo')
    t0 = time.perf_counter()
    arglists = [(cases[ci], rr, seed, duration, dt, keep_every, windows,
                 tracking_tol, store, check_engine(engine)) for ci, rr in tasks]
    fn = _run_chunk
    if jobs is not None and jobs > 1 \
            and multiprocessing.get_start_method() == 'fork':
        # forked workers inherit the tasks: only their index is sent, so a
        # case need not be picklable (gains may hold local functions)
        _FORKED[:] = arglists
        fn, arglists = _run_forked, [(i,) for i in range(len(arglists))]
    try:
        with blas_threads(scheduler is None):
            done = run_tasks(fn, arglists, scheduler=scheduler, jobs=jobs,
                             timeout=timeout, retries=retries,
                             on_error='raise' if scheduler is None else 'collect',
                             progress=lambda ti: bar.update(len(tasks[ti][1])),
                             key='ncsftc-mc')
    finally:
        _FORKED.clear()
        bar.close()             # also on an interrupt: the bar's line ends
    failed = [{'case': cases[tasks[f['task']][0]].name,
               'runs': tasks[f['task']][1], 'error': f['error']}
              for f in done.failures]
    lost = {f['task'] for f in done.failures}
    outputs = {ti: out for ti, out in enumerate(done.results) if ti not in lost}
    per_run, bands, signals, sim_s = [], {}, {}, 0.0
    for ti in sorted(outputs):
        ci, _ = tasks[ti]
        out = outputs[ti]
        per_run.extend(out['per_run'])
        sim_s += out['simulated_s']
        b = bands.setdefault(cases[ci].name, {'t': out['bands']['t'],
                                              'track_err': [], 'fhat': []})
        b['track_err'].append(out['bands']['track_err'])
        b['fhat'].append(out['bands']['fhat'])
        for name, arr in out.get('signals', {}).items():
            signals.setdefault(cases[ci].name, {}).setdefault(name, []).append(arr)
    for b in bands.values():
        b['track_err'] = np.concatenate(b['track_err'])
        b['fhat'] = np.concatenate(b['fhat'])
    for sig in signals.values():
        for name in sig:
            sig[name] = np.concatenate(sig[name])
    return MonteCarloResult(cases=cases, runs=runs, seed=seed,
                            per_run=per_run, bands=bands, failed=failed,
                            wall_s=time.perf_counter() - t0,
                            simulated_s=sim_s, engine=done.engine,
                            tracking_tol=tracking_tol, signals=signals)


#: The tasks of the study running in forked workers (see :func:`_run_forked`).
_FORKED = []


def _run_forked(i):
    """Task `i` of the study, in a worker forked from the process that set :data:`_FORKED`."""
    return _run_chunk(*_FORKED[i])


def plot_bands(result, signal='track_err', cases=None, ax=None):
    """Plot the mean over runs with a 5-95 % band, per case.

    Diverged runs contribute until they diverge (nan afterwards is
    ignored), so late bands describe the surviving runs.

    Parameters
    ----------
    result : MonteCarloResult
        The study.
    signal : {'track_err', 'fhat'}, optional
    cases : list of str, optional
        Case names (default all).
    ax : matplotlib.axes.Axes, optional
        Axes to draw on (default: new figure).

    Returns
    -------
    matplotlib.axes.Axes
        The axes drawn on.
    """
    if signal not in ('track_err', 'fhat'):
        raise ValueError("signal must be 'track_err' or 'fhat'; received "
                         f"{signal!r}")
    import matplotlib.pyplot as plt
    if ax is None:
        _, ax = plt.subplots(figsize=(8, 3.5))
    names = list(result.bands) if cases is None else list(cases)
    for name in names:
        if name not in result.bands:
            raise ValueError(f"cases must list names of {list(result.bands)};"
                             f" received {name!r}")
        b = result.bands[name]
        x = b[signal]
        with warnings.catch_warnings():
            warnings.simplefilter('ignore', RuntimeWarning)
            mean = np.nanmean(x, axis=0)
            lo, hi = np.nanpercentile(x, [5, 95], axis=0)
        line, = ax.plot(b['t'], mean, label=f"{name} (mean)")
        ax.fill_between(b['t'], lo, hi, color=line.get_color(), alpha=0.25,
                        label=f"{name} (5-95 %)")
    ax.set_xlabel('t (s)')
    ax.set_ylabel({'track_err': r'$y_0 - y_{d,0}$',
                   'fhat': r'$\hat f$'}[signal])
    ax.legend(fontsize='small')
    return ax
