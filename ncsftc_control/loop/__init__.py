# loop - the closed loop and its runs
"""The closed loop and its runs, in data-flow order.

* :mod:`~ncsftc_control.loop.closedloop`: the loop of plant, network,
  observer and controller, assembled with ``control.interconnect``
  (:func:`create_ncs_iosystem`);
* :mod:`~ncsftc_control.loop.evaluator`: one evaluation of its blocks in
  dependency order, for one run or a batch (the engines' single path);
* :mod:`~ncsftc_control.loop.simulation`: one run (:func:`simulate` of any
  loop, :func:`run_scenario` of a named scenario) and its metrics;
* :mod:`~ncsftc_control.loop.metrics`: the metrics of a run (settling of the
  fault estimate, final error, tracking RMS over windows, peak command) and
  whether it tracks (:func:`~ncsftc_control.loop.metrics.tracks`);
* :mod:`~ncsftc_control.loop.batch`: many runs of a sampled loop at once
  (:func:`simulate_batch`);
* :mod:`~ncsftc_control.loop.tasks`: independent tasks run here, in local
  processes or on a dask cluster (:func:`~ncsftc_control.loop.tasks.run_tasks`);
* :mod:`~ncsftc_control.loop.montecarlo`: Monte Carlo studies over seeds,
  scenarios, networks and gains (:func:`grid`, :func:`run_monte_carlo`,
  :class:`MonteCarloResult`: stable and tracking fractions).
"""

from . import (  # noqa: F401 - the modules, as loop.batch, loop.metrics, ...
    batch,
    closedloop,
    evaluator,
    metrics,
    montecarlo,
    simulation,
    tasks,
)
from .batch import BatchResult, simulate_batch
from .closedloop import create_ncs_iosystem
from .metrics import fault_settling_times, final_abs_error, peak_abs, tracking_rms
from .montecarlo import Case, MonteCarloResult, grid, plot_bands, run_monte_carlo
from .simulation import ScenarioResult, compute_metrics, run_scenario, simulate

__all__ = [
    'create_ncs_iosystem',
    'simulate',
    'run_scenario',
    'ScenarioResult',
    'compute_metrics',
    'fault_settling_times',
    'final_abs_error',
    'tracking_rms',
    'peak_abs',
    'simulate_batch',
    'BatchResult',
    'grid',
    'Case',
    'run_monte_carlo',
    'MonteCarloResult',
    'plot_bands',
]
