# studies - the paper's study and the studies built on the loop
"""The paper's study and the studies built on the loop, in data-flow order.

* :mod:`~ncsftc_control.studies.reproduce`: the paper's Section 5, every
  scenario under every configuration (``reproduce.reproduce`` runs them,
  draws Figures 1-11, writes the tables and the JSON and checks the
  targets; :func:`run_config` runs one);
* :mod:`~ncsftc_control.studies.plotting`: the figure helpers it draws with;
* :mod:`~ncsftc_control.studies.actuator_study`: the actuator study (limits,
  loss of effectiveness, a stuck actuator; the hovercraft).

The function ``reproduce`` is reached as ``studies.reproduce.reproduce``:
the name ``studies.reproduce`` is its module.
"""

from . import (  # noqa: F401 - the modules, as studies.reproduce, ...
    actuator_study,
    plotting,
    reproduce,
)
from .actuator_study import run_actuator_scenario, run_hovercraft_study
from .plotting import (
    draw_fault_estimate,
    draw_output,
    draw_tracking_error,
    new_figure,
    save_figure,
)
from .reproduce import (
    CONFIGS,
    PAPER_RMS_WINDOWS,
    check_targets,
    design_report,
    draw_figures,
    run_config,
    runs_frame,
    runs_json,
    targets_frame,
)

__all__ = [
    'CONFIGS',
    'PAPER_RMS_WINDOWS',
    'run_config',
    'runs_json',
    'runs_frame',
    'check_targets',
    'targets_frame',
    'draw_figures',
    'design_report',
    'new_figure',
    'draw_fault_estimate',
    'draw_output',
    'draw_tracking_error',
    'save_figure',
    'run_actuator_scenario',
    'run_hovercraft_study',
]
