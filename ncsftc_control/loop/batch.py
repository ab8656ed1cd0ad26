# batch.py - many runs of any loop of the package's blocks, simulated at once
r"""A batched engine: R runs of a sampled loop, vectorised over runs.

:func:`simulate_batch` runs the loop :func:`~ncsftc_control.create_ncs_iosystem`
builds (plant, network, observer, controller, reference, fault, disturbance
and noise, any of them replaced by another of the package's blocks), in
sampled time, for many runs at once.  Each run ``r`` of a batch with base
seed ``S`` uses the scenario seed ``S + r`` (the disturbance phases and the
noise) and, with a packet channel, the channel realisation ``(S, r)``
(:func:`run_seeds`).

The engine has no dynamics of its own.  It builds the same interconnection
as the one-run path :func:`simulate_interconnect`, with the per-run signals
(disturbance, noise, channel) held for R runs at once, and steps it with
:class:`~ncsftc_control.loop.evaluator.LoopEvaluator`, which calls every block's
own update and output functions on states with a trailing runs axis
(:mod:`~ncsftc_control._batching`), in the order the interconnection's
direct feedthroughs define.  Its trajectories therefore equal those of
:func:`simulate_interconnect` (python-control's
:func:`~control.input_output_response` on the same blocks) to rounding.

A run diverges at the first :math:`t_k` with :math:`|x_k| >` bound (or a
state that is not finite), exactly where the plant block raises
:class:`~ncsftc_control.SimulationDivergedError`; it stops there and the
others continue.
"""

import time
from dataclasses import dataclass, field

import numpy as np
from control import InputOutputSystem

from .. import _compat
from .._batching import NotCompilableError, mark_batched, mark_compiled, stack_runs
from .._frames import frame
from .._resources import batch_bytes, batch_seconds, require_memory, warn_long
from .._validation import as_scalar, multiple_of
from ..blocks.faults import _as_profiles, fault_change_times
from ..blocks.scenarios import check_scenario, output_ranges, scenario_exogenous
from ..design.gains import LoopGains
from ..errors import SimulationDivergedError
from ..model import check_model
from ..network.spec import FilterSpec, NetworkSpec
from .closedloop import create_ncs_iosystem
from .compiled import (
    ENGINES,
    build_step,
    check_engine,
    run_steps,
    warn_fallback,
)
from .evaluator import LoopEvaluator
from .metrics import (
    FINAL_WINDOW_FRACTION,
    check_tracking_tol,
    flatten_metrics,
    run_tracking,
    steady_rms_key,
    tracks,
)
from .simulation import signal_block, simulate, time_vector
from .streaming import StreamingMetrics

__all__ = ['simulate_batch', 'simulate_interconnect', 'BatchResult',
           'run_seeds', 'mark_batched', 'mark_compiled', 'SIGNALS', 'BLOCKS',
           'ENGINES']

#: Signals a batch can store, each of shape (runs, signals, samples).
SIGNALS = ('y', 'yd', 'f', 'fhat', 'u', 'z')

#: Blocks of the loop that :func:`simulate_batch` and
#: :func:`simulate_interconnect` let a caller replace (as in
#: :func:`~ncsftc_control.create_ncs_iosystem`).
BLOCKS = ('plant', 'delay', 'observer', 'controller', 'reference', 'exogenous')


def run_seeds(seed, run):
    """Return the seeds of run `run` in a batch with base seed `seed`.

    Parameters
    ----------
    seed : int
        Base seed of the batch.
    run : int
        Run index.

    Returns
    -------
    scenario_seed : int
        Seed of the disturbance and noise, ``seed + run``.
    channel_seed : tuple of int
        ``(seed, run)``, the packet channel's realisation.
    """
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    run = as_scalar(run, 'run', integer=True, nonnegative=True)
    return seed + run, (seed, run)


def _check_common(model, gains, scenario, network, dt, blocks):
    if model is None:
        raise TypeError("model is required: pass the NCSModel to simulate; "
                        "received None")
    check_model(model)
    check_scenario(scenario)
    if gains is not None and not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains or None; received "
                        f"{type(gains).__name__}")
    for key, blk in blocks.items():
        if key not in BLOCKS:
            raise TypeError(f"unrecognized keywords: {key} (blocks that "
                            f"can be replaced: {list(BLOCKS)})")
        if blk is not None and not isinstance(blk, InputOutputSystem):
            raise TypeError(f"{key} must be a python-control system; "
                            f"received {type(blk).__name__}")
    if isinstance(network, str) and network == 'mean':
        network = None
    if network is not None and blocks.get('delay') is not None:
        raise ValueError("network and delay exclude each other: give the "
                         "network as a spec or the delay block, not both")
    if network is None:
        network = FilterSpec()
    if not isinstance(network, (NetworkSpec, FilterSpec)):
        raise TypeError("network must be None or 'mean' (the mean-value "
                        "filter), a FilterSpec or a NetworkSpec; received "
                        f"{type(network).__name__}")
    dt = as_scalar(dt, 'dt', positive=True)
    if isinstance(network, NetworkSpec):
        multiple_of(network.h, dt, 'h', 'dt')
    return model, gains, network, dt


def _loop(model, gains, scenario, network, dt, compensation, fault, seed,
          runs, blocks, outputs=None):
    """The loop of one run (`runs` an int) or of a batch (a 1-D int array).

    The one place both engines build their interconnection: the same
    blocks, with the disturbance, noise and channel of the given runs.
    """
    if np.ndim(runs) == 0:
        sseed, (cseed, crun) = run_seeds(seed, runs)
        exo = scenario_exogenous(model, scenario, sseed)
        dist, noise, run_arg = exo['disturbance'], exo['noise'], crun
    else:
        exos = [scenario_exogenous(model, scenario, run_seeds(seed, r)[0])
                for r in runs]
        dist = stack_runs(e['disturbance'] for e in exos)
        noise = stack_runs(e['noise'] for e in exos)
        run_arg = [int(r) for r in runs]
    blocks = dict(blocks)
    if blocks.get('delay') is None:
        blocks['delay'] = network.iosystem(model, seed, run_arg, dt)
    return create_ncs_iosystem(model, gains=gains, scenario=scenario,
                               fault=fault, disturbance=dist, noise=noise,
                               dt=dt, compensation=compensation,
                               outputs=outputs, **blocks)


def simulate_interconnect(model, *, gains=None, scenario='case2-disturbed',
                          seed=0, run=0, network=None, duration=100.0,
                          dt=0.01, compensation=True, divergence_bound=1e6,
                          fault=None, **blocks):
    """Simulate one run of a batch through :func:`control.interconnect`.

    The reference path of :func:`simulate_batch`: the same loop, with the
    run's seeds (:func:`run_seeds`), stepped by :func:`simulate`.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains, optional
        Default :func:`~ncsftc_control.design.lmi_loop.default_gains`.
    scenario : str, optional
        One of :data:`~ncsftc_control.SCENARIOS`.
    seed, run : int, optional
        Base seed and run index.
    network : None, 'mean', FilterSpec or NetworkSpec, optional
        The mean-value filter (default: rate ``model.lam``) or a packet
        channel.
    duration, dt : float, optional
        Length of the run and sample time (s).
    compensation : bool, optional
        False sets ``L3 = 0``.
    divergence_bound : float, optional
        State-norm bound of the plant.
    fault : str, FaultProfile or list of FaultProfile, optional
        Overrides the scenario's fault (as in :func:`create_ncs_iosystem`);
        the scenario's disturbance and noise are kept.
    **blocks : InputOutputSystem, optional
        Replacements of the loop's ``plant``, ``delay``, ``observer``,
        ``controller``, ``reference`` or ``exogenous`` block (as in
        :func:`create_ncs_iosystem`), sampled at `dt`.

    Returns
    -------
    dict
        ``t``, ``y``, ``yd``, ``f``, ``fhat``, ``u``, ``z`` (arrays of shape
        (signals, samples), truncated before the divergence time),
        ``diverged``, ``diverged_at`` and ``diverged_norm`` (the state norm
        the plant's test failed on).
    """
    model, gains, network, dt = _check_common(model, gains, scenario,
                                              network, dt, blocks)
    clsys = _loop(model, gains, scenario, network, dt, compensation, fault,
                  seed, run, blocks)
    T = time_vector(duration, dt)
    params = {'plant_divergence_bound': float(divergence_bound)}
    try:
        resp = simulate(clsys, T, params=params)
        out = {k: signal_block(resp, k) for k in SIGNALS}
        out.update(t=T, diverged=False, diverged_at=None, diverged_norm=None)
    except SimulationDivergedError as exc:
        resp = getattr(exc, 'response', None)   # the run before t = exc.time
        t = T[T < exc.time]
        out = {k: (signal_block(resp, k)[:, :t.size] if resp is not None
                   else None) for k in SIGNALS}
        out.update(t=t, diverged=True, diverged_at=exc.time,
                   diverged_norm=exc.norm)
    return out


@dataclass
class BatchResult:
    """Results of :func:`simulate_batch`.

    Attributes
    ----------
    t : ndarray, shape (N,)
        Sample times (s).
    runs : ndarray of int, shape (R,)
        Run indices.
    seed : int
        Base seed.
    scenario_seeds : ndarray of int, shape (R,)
        Scenario seed of each run.
    diverged : ndarray of bool, shape (R,)
        True for each run that diverged.
    diverged_at : ndarray, shape (R,)
        Time of divergence (nan if none).
    diverged_norm : ndarray, shape (R,)
        State norm at the divergence (nan if none; inf for a state that is
        not finite), as :class:`~ncsftc_control.SimulationDivergedError`
        reports it for one run.
    simulated_s : ndarray, shape (R,)
        Simulated time of each run (diverging runs stop early).
    signals : dict
        Stored signals, name -> ndarray (R, signals, N); samples at and
        after a run's divergence are nan.
    metrics : list of dict
        :func:`~ncsftc_control.loop.simulation.compute_metrics` of each run
        (empty if not requested).
    wall_s : float
        Wall time of the batch.
    tracking : ndarray of bool, shape (R,) or None
        True for each run whose steady tracking RMS is within its tolerance
        (:func:`~ncsftc_control.loop.metrics.run_tracking`; None without
        metrics).
    tracking_tol : ndarray, shape (R, p) or None
        The tolerance per run and output (NaN for a diverged run under the
        default tolerance).
    bands : dict or None
        With ``simulate_batch(bands=k)``: ``t`` (every k-th sample time) and
        arrays (R, samples) ``track_err`` (``y[0] - yd[0]``) and ``fhat``
        (the first fault estimate).
    engine : str
        The engine that ran the batch: ``'numpy'``, or ``'compiled'`` (also
        ``'numpy'`` when a compiled request fell back).
    compile_s : float
        With ``engine='compiled'``: the time of the kernel's first call
        (numba's compilation, or loading it from the disk cache); 0 when the
        kernel was already loaded in this process.
    """

    t: np.ndarray
    runs: np.ndarray
    seed: int
    scenario_seeds: np.ndarray
    diverged: np.ndarray
    diverged_at: np.ndarray
    simulated_s: np.ndarray
    diverged_norm: np.ndarray = None
    signals: dict = field(default_factory=dict)
    metrics: list = field(default_factory=list)
    wall_s: float = 0.0
    tracking: np.ndarray = None
    tracking_tol: np.ndarray = None
    bands: dict = None
    engine: str = 'numpy'
    compile_s: float = 0.0

    @property
    def stable_fraction(self):
        """Fraction of runs that did not diverge."""
        return float(np.mean(~self.diverged)) if self.diverged.size else float('nan')

    @property
    def tracking_fraction(self):
        """Fraction of runs that track, with the batch's tolerance (:meth:`tracks`)."""
        return float(np.mean(self.tracks()))

    def tracks(self, tracking_tol=None):
        """Whether each run tracks: not diverged, steady tracking RMS within tolerance.

        Parameters
        ----------
        tracking_tol : float or array_like, optional
            Absolute tolerance on the RMS of ``y_i - yd_i`` over the steady
            window (the latest-ending ``track_rms_{t0}_{t1}`` of
            :attr:`metrics`): a scalar or one value per output, finite and
            > 0.  Default: the tolerance of :func:`simulate_batch`
            (:attr:`tracking`).

        Returns
        -------
        ndarray of bool, shape (R,)
            One decision per run (:func:`~ncsftc_control.loop.metrics.tracks`).

        Raises
        ------
        ValueError
            If the batch has no metrics, or `tracking_tol` is not valid.
        """
        if not self.metrics:
            raise ValueError("tracking needs the runs' metrics: run "
                             "simulate_batch(..., metrics=True)")
        if tracking_tol is None:
            return np.array(self.tracking, dtype=bool)
        rms = [m[steady_rms_key(m)] for m in self.metrics]
        tol = check_tracking_tol(tracking_tol, len(rms[0]))
        return np.array([tracks(r, tol, d) for r, d in
                         zip(rms, self.diverged, strict=True)], dtype=bool)

    def to_dataframe(self):
        """Return the runs and their metrics as a DataFrame, one row per run.

        Returns
        -------
        pandas.DataFrame
            ``run``, ``seed`` (the scenario seed), ``diverged``,
            ``diverged_at`` (NaN: none), ``simulated_s`` and, when the batch
            computed them, the metrics of :attr:`metrics` flattened by
            :func:`~ncsftc_control.loop.metrics.flatten_metrics` (a list
            metric ``name`` becomes ``name[i]``; None becomes NaN), then
            ``tracking`` and ``tracking_tol[i]``.
        """
        rows = []
        for j, run in enumerate(self.runs):
            row = {'run': int(run), 'seed': int(self.scenario_seeds[j]),
                   'diverged': bool(self.diverged[j]),
                   'diverged_at': float(self.diverged_at[j]),
                   'simulated_s': float(self.simulated_s[j])}
            if self.metrics:
                row.update(flatten_metrics(self.metrics[j]))
                row['tracking'] = bool(self.tracking[j])
                row.update({f'tracking_tol[{i}]': float(v)
                            for i, v in enumerate(self.tracking_tol[j])})
            rows.append(row)
        return frame(rows)

    def __getattr__(self, name):
        signals = self.__dict__.get('signals', {})
        if name in signals:
            return signals[name]
        raise AttributeError(name)


def simulate_batch(model, *, runs=1, seed=0, scenario='case2-disturbed',
                   gains=None, network=None, duration=100.0, dt=0.01,
                   compensation=True, divergence_bound=1e6,
                   store=('y', 'fhat', 'u'), metrics=True, chunk_size=256,
                   progress=None, fault=None, windows=None, tracking_tol=None,
                   bands=None, engine='numpy', **blocks):
    r"""Simulate many runs of a sampled loop at once.

    Parameters
    ----------
    model : NCSModel
        The plant.
    runs : int or sequence of int, optional
        Number of runs (indices ``0 .. runs-1``) or the run indices.
    seed : int, optional
        Base seed (see :func:`run_seeds`).
    scenario : str, optional
        One of :data:`~ncsftc_control.SCENARIOS` (default
        ``'case2-disturbed'``).
    gains : LoopGains, optional
        Default :func:`~ncsftc_control.design.lmi_loop.default_gains`.
    network : None, 'mean', FilterSpec or NetworkSpec, optional
        The mean-value filter (default: rate ``model.lam``) or a packet
        channel.
    duration : float, optional
        Length of each run (s).
    dt : float, optional
        Sample time (s), > 0; the learning period and `h` must be multiples.
    compensation : bool, optional
        False sets ``L3 = 0``.
    divergence_bound : float, optional
        State-norm bound of the plant.
    store : sequence of str, optional
        Signals to keep (of :data:`SIGNALS`); () or None keeps none.  The
        metrics and bands do not need them: they are computed as the runs
        go (:class:`~ncsftc_control.loop.streaming.StreamingMetrics`), so
        memory does not grow with `duration` unless signals are stored.
    metrics : bool, optional
        Compute each run's metrics (as :func:`run_scenario` does): those of
        :func:`~ncsftc_control.loop.simulation.compute_metrics` on the run's
        samples before its divergence step, bit for bit, except, for a model
        with one output, the RMS of a window that a divergence cuts (equal to
        about 1e-16 relative, see
        :class:`~ncsftc_control.loop.streaming.StreamingMetrics`).
    chunk_size : int, optional
        Runs simulated together.
    progress : callable, optional
        Called with the number of runs finished after each chunk.
    fault : str, FaultProfile or list of FaultProfile, optional
        Overrides the scenario's fault (as in :func:`create_ncs_iosystem`);
        the scenario's disturbance and noise are kept.
    windows : sequence of (t0, t1), optional
        RMS windows of the metrics (default: derived from `duration` and the
        fault's change times, as :func:`~ncsftc_control.loop.simulation.compute_metrics`
        does; a diverged run keeps the windows of the full run).
    tracking_tol : float or array_like, optional
        Absolute tolerance on each run's steady tracking RMS (a scalar, or
        one value per output, finite and > 0) for :attr:`BatchResult.tracking`;
        default :func:`~ncsftc_control.loop.metrics.default_tracking_tol`
        (10 % of each reference's amplitude over the steady window, at least
        1 % of the output's range over the unit box of states).
    bands : int, optional
        Keep every `bands`-th sample of the tracking error of the first
        output, ``y[0] - yd[0]``, and of the first fault estimate in
        :attr:`BatchResult.bands` (``t``, ``track_err`` and ``fhat`` of shape
        (R, samples); nan after a run diverges).  Default None: no bands.
    engine : {'numpy', 'compiled'}, optional
        ``'numpy'`` (default) steps every block's numpy functions;
        ``'compiled'`` steps one kernel generated from the blocks'
        declarations and compiled by numba (the extra
        ``ncsftc_control[fast]``; without numba, ``ImportError``), equal to
        the numpy engine to rounding (docs/compiled.md).  A loop with a
        block that has no compiled form (a user's ``ct.nlsys``, a ``g``
        numba cannot compile) runs on the numpy engine after one
        :class:`~ncsftc_control.loop.compiled.CompiledFallbackWarning`.
    **blocks : InputOutputSystem, optional
        Replacements of the loop's ``plant``, ``delay``, ``observer``,
        ``controller``, ``reference`` or ``exogenous`` block, as in
        :func:`create_ncs_iosystem` (for example the adaptive observer, the
        PI law, or the learning observer with ``innovation='continuous'``),
        sampled at `dt`.  The package's blocks are evaluated for all runs
        at once; any other block one run at a time.

    Returns
    -------
    BatchResult
        Times, divergence, stored signals and metrics of every run.

    Raises
    ------
    MemoryError
        Before any work, if the batch (`runs`, `duration`, `store`) would not
        fit in the available memory (:mod:`~ncsftc_control._resources`; a
        batch estimated to take over a minute warns first).

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.loop.batch import simulate_batch
    >>> robot = nc.single_link_robot()
    >>> res = simulate_batch(robot, runs=2, duration=1.0,
    ...                      gains=nc.design_pole_placement(robot))
    >>> res.y.shape
    (2, 2, 101)

    Both runs are stable, but after 1 s their transient has not decayed: over
    the steady window 0.5-1 s they do not track yet.

    >>> res.stable_fraction, res.tracking_fraction
    (1.0, 0.0)
    """
    return _simulate(model, runs=runs, seed=seed, scenario=scenario,
                     gains=gains, network=network, duration=duration, dt=dt,
                     compensation=compensation,
                     divergence_bound=divergence_bound, store=store,
                     metrics=metrics, chunk_size=chunk_size, progress=progress,
                     fault=fault, windows=windows, tracking_tol=tracking_tol,
                     bands=bands, blocks=blocks, engine=engine,
                     warn_time=True)


def _simulate(model, *, runs, seed, scenario, gains, network, duration, dt,
              compensation, divergence_bound, store, metrics, chunk_size,
              progress, fault, windows, tracking_tol, bands, blocks,
              metric_duration=None, profiles=None, engine='numpy',
              warn_time=False):
    """Run :func:`simulate_batch`.

    `metric_duration` (default ``T[-1] - T[0]``) is the duration the
    metrics' default windows derive from, `profiles` the fault profiles
    whose change times the metrics use.  The memory is always checked
    (:func:`batch_memory`); the time estimate is reported with `warn_time`
    (the studies report their own, for all their chunks).
    """
    t_start = time.perf_counter()
    model, gains, network, dt = _check_common(model, gains, scenario,
                                              network, dt, blocks)
    engine = check_engine(engine)
    if isinstance(runs, (int, np.integer)) and not isinstance(runs, bool):
        runs = np.arange(as_scalar(runs, 'runs', integer=True, positive=True))
    else:
        runs = np.asarray(runs)
        if runs.ndim != 1 or runs.size == 0 or runs.dtype.kind not in 'iu' \
                or np.any(runs < 0):
            raise ValueError("runs must be a positive count or a 1-D sequence "
                             f"of run indices >= 0; received {runs!r}")
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    store = () if store is None else tuple(store)
    for name in store:
        if name not in SIGNALS:
            raise ValueError(f"store must list names of {list(SIGNALS)}; "
                             f"received {name!r}")
    chunk_size = as_scalar(chunk_size, 'chunk_size', integer=True,
                           positive=True)
    if bands is not None:
        bands = as_scalar(bands, 'bands', integer=True, positive=True)
    if progress is not None and not callable(progress):
        raise TypeError("progress must be None or a callable taking the "
                        f"number of runs finished; received {progress!r}")
    if not isinstance(compensation, (bool, np.bool_)):
        raise TypeError("compensation must be True or False; received "
                        f"{compensation!r}")
    bound = as_scalar(divergence_bound, 'divergence_bound', positive=True)
    if tracking_tol is not None:
        check_tracking_tol(tracking_tol, model.p)
    if metrics and windows is not None and len(windows) == 0:
        raise ValueError("windows must hold at least one (t0, t1) (the "
                         "latest-ending is the steady window of the tracking "
                         "decision); received an empty sequence")
    R = runs.size
    _check_resources(model, R, duration, dt, store, bands, metrics,
                     chunk_size, warn_time)
    T = time_vector(duration, dt)
    res = BatchResult(t=T, runs=runs, seed=seed,
                      scenario_seeds=seed + runs,
                      diverged=np.zeros(R, dtype=bool),
                      diverged_at=np.full(R, np.nan),
                      simulated_s=np.zeros(R),
                      diverged_norm=np.full(R, np.nan))
    if profiles is None:
        profiles = (scenario_exogenous(model, scenario, 0)['fault']
                    if fault is None else _as_profiles(fault, model.l))
    changes = fault_change_times(profiles)
    per_channel = [sorted(float(c) for c in prof.change_times) for prof in profiles]
    sizes = signal_sizes(model)
    need = (('y', 'yd', 'f', 'fhat', 'u') if metrics else ()) \
        + (('y', 'yd', 'fhat') if bands is not None else ())
    kept = tuple(dict.fromkeys(store + need))
    labels = [f'{s}[{i}]' for s in kept for i in range(sizes[s])]
    for name in store:
        res.signals[name] = np.full((R, sizes[name], T.size), np.nan)
    if bands is not None:
        tb = T[::bands]
        res.bands = {'t': tb, 'track_err': np.full((R, tb.size), np.nan),
                     'fhat': np.full((R, tb.size), np.nan)}
    ranges = output_ranges(model) if metrics else None
    for start in range(0, R, chunk_size):
        sel = slice(start, min(R, start + chunk_size))
        nrun = sel.stop - sel.start
        clsys = _loop(model, gains, scenario, network, dt, compensation, fault,
                      seed, runs[sel], blocks, outputs=labels)
        stream = (StreamingMetrics(
            T, nrun, (model.p, model.l, model.m), changes, per_channel,
            windows=windows, duration=(float(T[-1] - T[0])
                                       if metric_duration is None
                                       else metric_duration),
            block=_BLOCK) if metrics else None)
        sink = _Sink(res, sel, kept, sizes, store, bands, stream, T.size)
        if engine == 'compiled':
            kdiv, norms, engine = _step_compiled(res, clsys, T, nrun, bound,
                                                 dt, sink)
        if engine == 'numpy':
            _, kdiv, norms = _step_batch(clsys, T, nrun, bound, sink=sink,
                                         block=_BLOCK)
        res.diverged_norm[sel] = norms
        res.diverged[sel] = kdiv >= 0
        res.diverged_at[sel] = np.where(kdiv >= 0, T[np.maximum(kdiv, 0)],
                                        np.nan)
        res.simulated_s[sel] = np.where(kdiv >= 0, T[np.maximum(kdiv, 0)],
                                        T[-1])
        if metrics:
            _chunk_metrics(res, stream, _ends(kdiv, T.size), kdiv >= 0,
                           ranges, tracking_tol)
        if progress is not None:
            progress(nrun)
    if metrics:
        res.tracking = np.array(res.tracking, dtype=bool)
        res.tracking_tol = np.array(res.tracking_tol, dtype=float)
    res.engine = engine
    res.wall_s = time.perf_counter() - t_start
    return res


def _check_resources(model, R, duration, dt, store, bands, metrics, chunk,
                     warn_time):
    """Refuse a batch that does not fit in memory, warn if it is long: before any array."""
    steps = int(round(as_scalar(duration, 'duration', positive=True) / dt)) + 1
    knobs = f"runs={R}, duration={duration!r}, dt={dt!r}, store={store!r}"
    require_memory(sum(batch_memory(model, R, steps, store, bands, metrics,
                                    min(chunk, R))), 'simulate_batch', knobs)
    if warn_time:
        warn_long(batch_seconds(R, steps, chunk), 'simulate_batch', knobs,
                  stacklevel=5)


def batch_memory(model, runs, steps, store, bands, metrics, chunk):
    """``(kept, working)`` bytes of a batch (:func:`~ncsftc_control._resources.batch_bytes`)."""
    final = int(FINAL_WINDOW_FRACTION * steps) + 1 if metrics else None
    return batch_bytes(signal_sizes(model), runs, steps, store, bands, chunk,
                       min(_BLOCK, steps), final)


def signal_sizes(model):
    """Rows of each signal of :data:`SIGNALS` for `model`."""
    return {'y': model.p, 'yd': model.p, 'f': model.l, 'fhat': model.l,
            'u': model.m, 'z': model.m}


def _step_compiled(res, clsys, T, R, bound, dt, sink):
    """Step a chunk with the compiled engine.

    Returns ``(kdiv, norms, 'compiled')``, or ``(None, None, 'numpy')``
    after warning, when the loop has a block without a compiled form.
    """
    _compat.update_params(clsys, {'plant_divergence_bound': float(bound)})
    try:
        step = build_step(clsys, R, dt)
    except NotCompilableError as exc:
        warn_fallback(exc)
        return None, None, 'numpy'
    kdiv, norms = run_steps(step, T, R, bound,
                            lambda k0, rec, kdiv: _flush(sink, k0, rec, kdiv),
                            _BLOCK)
    res.compile_s += step.compile_s
    return kdiv, norms, 'compiled'


def _flush(sink, k0, part, kdiv):
    """Hand the samples ``k0 ..`` to `sink`, nan from each run's divergence step on."""
    for j in np.flatnonzero(kdiv >= 0):
        part[max(0, kdiv[j] - k0):, :, j] = np.nan
    sink(k0, part, kdiv)


#: Samples per block of the step loop's outputs (their memory: this many
#: samples of every output, per run of a chunk).
_BLOCK = 512


def _ends(kdiv, n):
    """Each run's end: the samples its metrics see.

    Those before the divergence step, at least 2; all `n` for a run that
    did not diverge.
    """
    return np.where(kdiv >= 0, np.maximum(kdiv, 2), n)


class _Sink:
    """Takes the step loop's blocks: stored signals, decimated bands, metrics."""

    def __init__(self, res, sel, kept, sizes, store, bands, stream, n):
        self.res, self.sel, self.store = res, sel, store
        self.bands, self.stream, self.n = bands, stream, n
        self.rows, row = {}, 0
        for name in kept:
            self.rows[name] = slice(row, row + sizes[name])
            row += sizes[name]

    def __call__(self, k0, rec, kdiv):
        k = rec.shape[0]
        out = {name: rec[:, rows] for name, rows in self.rows.items()}
        for name in self.store:
            self.res.signals[name][self.sel, :, k0:k0 + k] = \
                np.transpose(out[name], (2, 1, 0))
        if self.bands is not None:
            first = -(-k0 // self.bands) * self.bands
            if first < k0 + k:
                b = self.res.bands
                cols = slice(first // self.bands,
                             (k0 + k - 1) // self.bands + 1)
                pick = slice(first - k0, k, self.bands)
                b['track_err'][self.sel, cols] = \
                    (out['y'][pick, 0] - out['yd'][pick, 0]).T
                b['fhat'][self.sel, cols] = out['fhat'][pick, 0].T
        if self.stream is not None:
            self.stream.update(k0, out['y'], out['yd'], out['f'], out['fhat'],
                               out['u'], _ends(kdiv, self.n))


def _chunk_metrics(res, stream, ends, diverged, ranges, tracking_tol):
    """Append the metrics and tracking decision of each run of a chunk to `res`.

    A diverged run is measured on the samples before its divergence step
    (at least 2).  The decisions are collected in ``res.tracking`` and
    ``res.tracking_tol`` as lists (:func:`simulate_batch` makes them arrays).
    """
    if res.tracking is None:
        res.tracking, res.tracking_tol = [], []
    for j in range(ends.size):
        metrics = stream.metrics(j, ends[j], bool(diverged[j]))
        res.metrics.append(metrics)
        decision = run_tracking(metrics, None, None, ranges, bool(diverged[j]),
                                tracking_tol,
                                amplitudes=stream.amplitudes(j, ends[j]))
        res.tracking.append(decision['tracking'])
        res.tracking_tol.append(decision['tracking_tol'])


def _step_batch(clsys, T, R, bound, sink=None, block=512):
    """Step the loop `clsys` (built for R runs) over `T`.

    Returns the outputs, shape (R, noutputs, N), nan at and after a run's
    divergence, the divergence step of each run (-1: none) and the state
    norm the test failed on (nan: none).  A run
    diverges where the plant's own test (``state_norm``, the test the plant
    block applies to one run) fails, or, in a loop whose plant declares no
    test, where a state is not finite; its state is then held at zero so it
    cannot overflow while the others run.

    With a `sink`, the outputs are not kept: every `block` steps (and at the
    end) ``sink(k0, rec, kdiv)`` receives the samples ``k0 ..`` of the block,
    ``rec`` of shape (samples, noutputs, R) with nan at and after a run's
    divergence, and the divergence steps so far; the outputs returned are
    None.  If every run diverges, the last block ends with the step where
    the last one did (all nan).
    """
    _compat.update_params(clsys, {'plant_divergence_bound': float(bound)})
    ev = LoopEvaluator(clsys, runs=R)
    X = np.zeros((ev.nstates, R))
    B = T.size if sink is None else max(1, min(int(block), T.size))
    rec = np.empty((B, clsys.noutputs, R))
    kdiv = np.full(R, -1, dtype=np.int64)
    norms = np.full(R, np.nan)
    tested = bool(ev.state_norms(T[0], X))
    dead = None                      # runs already stopped (None: none yet)

    def flush(k0, n):
        _flush(sink, k0, rec[:n], kdiv)

    k0 = 0
    with np.errstate(over='ignore', invalid='ignore'):
        for k, t in enumerate(T):
            # The plant's test (a norm that is not finite fails it too); a
            # loop without one: every state finite.
            bad = None if tested else ~np.isfinite(X.sum(axis=0))
            nrm_k = None if tested else np.where(bad, np.inf, np.nan)
            for _, nrm, bnd in ev.state_norms(t, X):
                fail = ~(nrm <= bnd)
                if fail.any():
                    if bad is None:
                        bad, nrm_k = fail, np.where(fail, nrm, np.nan)
                    else:
                        nrm_k = np.where(fail & ~bad, nrm, nrm_k)
                        bad = bad | fail
            if bad is not None and dead is not None:
                bad &= ~dead
            if bad is not None and bad.any():
                kdiv[bad] = k
                norms[bad] = nrm_k[bad]
                dead = bad if dead is None else dead | bad
                if dead.all():
                    if sink is not None:
                        flush(k0, k - k0 + 1)        # through step k, all nan
                        k0 = T.size
                    break
            if dead is not None:
                X[:, dead] = 0.0
            rec[k - k0], X = ev.step(t, X)
            if sink is not None and k - k0 + 1 == B:
                flush(k0, B)
                k0 = k + 1
    if sink is not None:
        if k0 < T.size:
            flush(k0, T.size - k0)
        return None, kdiv, norms
    rec = np.transpose(rec, (2, 1, 0))
    for j in np.flatnonzero(kdiv >= 0):
        rec[j, :, kdiv[j]:] = np.nan
    return rec, kdiv, norms
