# studies - the paper's study
"""The paper's study: reproduction of its figures and tables, plotting and
the actuator study.
"""

from . import (  # noqa: F401
    actuator_study,
    plotting,
    reproduce,
)
from .actuator_study import (
    ACTUATOR_SCENARIOS,
    FAULT_TIMES,
    VARIANTS,
    actuator_scenario_faults,
    hovercraft_faults,
    hovercraft_gains,
    hovercraft_loop,
    robot_limit_study,
    run_actuator_scenario,
    run_hovercraft_study,
    simulate_loop,
)
from .plotting import (
    draw_fault_estimate,
    draw_output,
    draw_tracking_error,
    new_figure,
    save_figure,
)
from .reproduce import (
    CONFIGS,
    FIGURES,
    JSON_KEYS,
    PAPER_DT,
    PAPER_RMS_WINDOWS,
    PAPER_TAU1,
    baseline_blocks,
    check_targets,
    design_report,
    draw_figures,
    markdown_table,
    paper_gains_diagnostics,
    paper_loop_gains,
    run_config,
    runs_json,
    targets_table,
)

__all__ = [
    'ACTUATOR_SCENARIOS',
    'CONFIGS',
    'FAULT_TIMES',
    'FIGURES',
    'JSON_KEYS',
    'PAPER_DT',
    'PAPER_RMS_WINDOWS',
    'PAPER_TAU1',
    'VARIANTS',
    'actuator_scenario_faults',
    'baseline_blocks',
    'check_targets',
    'design_report',
    'draw_fault_estimate',
    'draw_figures',
    'draw_output',
    'draw_tracking_error',
    'hovercraft_faults',
    'hovercraft_gains',
    'hovercraft_loop',
    'markdown_table',
    'new_figure',
    'paper_gains_diagnostics',
    'paper_loop_gains',
    'robot_limit_study',
    'run_actuator_scenario',
    'run_config',
    'run_hovercraft_study',
    'runs_json',
    'save_figure',
    'simulate_loop',
    'targets_table',
]
