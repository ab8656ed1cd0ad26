# diagnosis - fault diagnosis
"""Fault diagnosis: residuals, evaluation, decision, thresholds,
accommodation and performance studies.
"""

from . import (  # noqa: F401
    residuals,
    study,
)
from .residuals import (
    Decision,
    FaultSignature,
    FilterEvaluator,
    RMSEvaluator,
    analytic_threshold,
    create_accommodating_ftc_iosystem,
    create_decision_iosystem,
    create_evaluator_iosystem,
    create_residual_iosystem,
    decide,
    evaluate,
    fault_signature,
    held_statistic,
    hinf_norm,
    isolate,
    peak_to_peak_gain,
)
from .study import (
    Diagnoser,
    DiagnosisStudy,
    ThresholdResult,
    calibrate_threshold,
    diagnosis_report,
    diagnosis_study,
    plot_detection_time,
    plot_roc,
    rate_per_hour,
    savefig_atomic,
    wilson_interval,
    write_json_atomic,
)

__all__ = [
    'Decision',
    'Diagnoser',
    'DiagnosisStudy',
    'FaultSignature',
    'FilterEvaluator',
    'RMSEvaluator',
    'ThresholdResult',
    'analytic_threshold',
    'calibrate_threshold',
    'create_accommodating_ftc_iosystem',
    'create_decision_iosystem',
    'create_evaluator_iosystem',
    'create_residual_iosystem',
    'decide',
    'diagnosis_report',
    'diagnosis_study',
    'evaluate',
    'fault_signature',
    'held_statistic',
    'hinf_norm',
    'isolate',
    'peak_to_peak_gain',
    'plot_detection_time',
    'plot_roc',
    'rate_per_hour',
    'savefig_atomic',
    'wilson_interval',
    'write_json_atomic',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('diagnosis', __all__)
