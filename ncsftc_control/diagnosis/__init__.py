# diagnosis - fault diagnosis: residuals, evaluation, decision, thresholds, studies
r"""Fault diagnosis that decides, in the order the data flow.

1. Residuals (:mod:`~ncsftc_control.diagnosis.residuals`): the fault
   estimates ``fhat[j]`` of the learning observer and the output residual
   ``eps[i]`` (:func:`create_residual_iosystem`); their
   :func:`fault_signature` (structure, DC and peak gains, fault-to-noise
   gap, isolability: a :class:`FaultSignature`).
2. Evaluation (:mod:`~ncsftc_control.diagnosis.evaluation`): a residual
   becomes an evaluated residual ``theta[j]`` (:class:`FilterEvaluator`,
   :class:`RMSEvaluator`; the block :func:`create_evaluator_iosystem`).
3. Decision (:mod:`~ncsftc_control.diagnosis.decision`): thresholds, hold
   time, latching and isolation (:class:`Decision`); the block
   :func:`create_decision_iosystem` with outputs ``alarm[j]`` and
   ``isolated``.
4. Thresholds: from bounds on the disturbance and the noise
   (:func:`analytic_threshold`, :mod:`~ncsftc_control.diagnosis.thresholds`)
   or for a target false-alarm rate from fault-free runs
   (:func:`calibrate_threshold` and its :class:`ThresholdResult`,
   :mod:`~ncsftc_control.diagnosis.calibration`).
5. Accommodation (:mod:`~ncsftc_control.diagnosis.accommodation`): the FTC
   law that compensates a fault once it is detected
   (:func:`create_accommodating_ftc_iosystem`).
6. Study (:mod:`~ncsftc_control.diagnosis.study`): the measured
   false-alarm rate, detection, isolation and ROC of a :class:`Diagnoser`
   (:mod:`~ncsftc_control.diagnosis.runs`) by Monte Carlo
   (:func:`diagnosis_study`, a :class:`DiagnosisStudy`, whose
   ``to_dataframes()`` gives the tables); the rates and intervals are in
   :mod:`~ncsftc_control.diagnosis.statistics`, the command line's report,
   its plots and its files in :mod:`~ncsftc_control.diagnosis.report`.

Blocks connect by name: residual ``fhat[j]`` -> evaluator ``theta[j]`` ->
decision ``alarm[j]``, so ``control.interconnect`` of the standard loop's
blocks with an evaluator and a decision block needs no connection list.
"""

from .accommodation import create_accommodating_ftc_iosystem
from .calibration import ThresholdResult, calibrate_threshold
from .decision import Decision, create_decision_iosystem
from .evaluation import FilterEvaluator, RMSEvaluator, create_evaluator_iosystem
from .report import diagnosis_report, plot_detection_time, plot_roc
from .residuals import FaultSignature, create_residual_iosystem, fault_signature
from .runs import Diagnoser
from .study import DiagnosisStudy, diagnosis_study
from .thresholds import analytic_threshold

__all__ = [
    'create_residual_iosystem',
    'fault_signature',
    'FaultSignature',
    'FilterEvaluator',
    'RMSEvaluator',
    'create_evaluator_iosystem',
    'Decision',
    'create_decision_iosystem',
    'analytic_threshold',
    'create_accommodating_ftc_iosystem',
    'Diagnoser',
    'calibrate_threshold',
    'ThresholdResult',
    'diagnosis_study',
    'DiagnosisStudy',
    'diagnosis_report',
    'plot_roc',
    'plot_detection_time',
]

from .. import _deprecated  # noqa: E402

__getattr__ = _deprecated.forwarder('diagnosis', __all__)
