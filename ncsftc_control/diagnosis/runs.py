# runs.py - the diagnoser and its Monte Carlo runs
r"""The diagnoser and the Monte Carlo runs it is measured on.

A :class:`Diagnoser` is the residual evaluation
(:mod:`~ncsftc_control.diagnosis.evaluation`) and decision
(:mod:`~ncsftc_control.diagnosis.decision`) applied to the fault estimates
``fhat[j]`` of the standard sampled loop (one residual per fault channel).
Runs come from the batched engine
(:func:`~ncsftc_control.loop.batch.simulate_batch`), in chunks of
``chunk_size`` runs, in-process or on a dask.distributed cluster
(:func:`~ncsftc_control.loop.tasks.run_tasks`: the same chunks either way,
so the results are identical).  Run ``r`` of a set with base seed ``S``
uses the scenario seed ``S + r`` and the channel realisation ``(S, r)``.
Each chunk returns the per-run statistics the calibration
(:mod:`~ncsftc_control.diagnosis.calibration`) and the study
(:mod:`~ncsftc_control.diagnosis.study`) need.
"""

from dataclasses import dataclass, field

import numpy as np

from .._resources import array_bytes, batch_seconds, require_memory, warn_long
from .._validation import as_scalar
from ..blocks.faults import Step, no_fault
from ..blocks.scenarios import check_scenario
from ..design.gains import LoopGains
from ..design.lmi_loop import default_gains
from ..loop.batch import batch_memory, simulate_batch
from ..loop.compiled import check_engine
from ..loop.tasks import run_tasks
from ..model import check_model
from ..network.spec import FilterSpec, NetworkSpec
from .decision import Decision, decide, held_statistic
from .evaluation import FilterEvaluator, RMSEvaluator, evaluate

__all__ = ['Diagnoser']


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
        (:class:`~ncsftc_control.diagnosis.decision.Decision`).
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
        """The :class:`~ncsftc_control.diagnosis.decision.Decision` with these thresholds.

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
            (:func:`~ncsftc_control.diagnosis.decision.held_statistic`).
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
    engine: str = 'numpy'


def _check_setup(model, gains, scenario, network, dt, diagnoser, engine='numpy'):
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
    return _Setup(model, gains, scenario, network, dt, diagnoser,
                  check_engine(engine))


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
                         chunk_size=max(1, len(runs)), engine=setup.engine,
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


def _collect(parts):
    keys = parts[0].keys()
    return {k: np.concatenate([p[k] for p in parts]) for k in keys}


def _simulate_set(setup, runs, seed, duration, *, channel=None, size=0.0,
                  onset=0.0, window=0.0, block_s=None, threshold=None,
                  chunk_size=100, scheduler=None):
    _check_resources(setup, runs, duration, block_s, chunk_size)
    idx = list(range(runs))
    arglists = [(setup, idx[s:s + chunk_size], seed, duration, channel, size,
                 onset, window, block_s, threshold)
                for s in range(0, runs, chunk_size)]
    done = run_tasks(_chunk, arglists, scheduler=scheduler, timeout=10.0,
                     retries=2, key='ncsftc-diag')
    return _collect(done.results), done.engine


def _check_resources(setup, runs, duration, block_s, chunk):
    """Refuse a set of runs that does not fit in memory, warn if it is long: before any run.

    A chunk holds its batch (``fhat`` stored) and five arrays of the same
    size (the evaluated and held residuals, the alarms and isolations);
    the set keeps a few numbers per run and residual (one per block of
    `block_s`).
    """
    steps = int(round(duration / setup.dt)) + 1
    chunk = min(chunk, runs)
    l = setup.model.l
    nblocks = 0 if block_s is None else int(duration / block_s) + 1
    kept, working = batch_memory(setup.model, chunk, steps, ('fhat',), None,
                                 False, chunk)
    need = (kept + working + array_bytes((5, chunk, l, steps))
            + array_bytes((runs, l, 4 + nblocks), (runs, 4)))
    knobs = (f"runs={runs}, duration={duration!r}, dt={setup.dt!r}, "
             f"chunk_size={chunk}")
    require_memory(need, 'the diagnosis runs', knobs)
    warn_long(batch_seconds(runs, steps, chunk), 'the diagnosis runs', knobs,
              stacklevel=5)
