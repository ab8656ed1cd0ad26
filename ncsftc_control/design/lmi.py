# lmi.py - the LMI designs under one name (re-exports)
r"""The LMI designs of the loop, under one name.

The designs live in modules named for what they hold, in the loop's order:

* :mod:`~ncsftc_control.design.lmi_solve`: solving and certifying (solvers,
  margins, regions, the Lipschitz term, :func:`certify_decay_rate`);
* :mod:`~ncsftc_control.design.lmi_observer`: the learning observer (joint,
  unbiased; Theorem 3.1, corrected);
* :mod:`~ncsftc_control.design.lmi_controller`: the FTC state feedback;
* :mod:`~ncsftc_control.design.lmi_loop`: :func:`design_lmi`, both at once with
  defaults chosen from the model;
* :mod:`~ncsftc_control.design.checks` (numpy only): diagnostics of any gains.

This module re-exports their public names so that
``from ncsftc_control.design.lmi import design_lmi`` keeps working.  The paper's
printed gains are diagnosed by
:func:`ncsftc_control.studies.reproduce.paper_gains_diagnostics` and the CLI's
design report is :func:`ncsftc_control.studies.reproduce.design_report`.
"""

from .checks import (
    controller_eigenvalues,
    fault_dc_gain,
    gains_diagnostics,
    learning_loop_decay_rate,
    observer_error_eigenvalues,
)
from .lmi_controller import design_ftc_controller
from .lmi_loop import LMIDesignInfo, default_gains, design_lmi
from .lmi_observer import design_joint_observer, design_lipschitz_observer
from .lmi_solve import LMIInfo, certify_decay_rate

__all__ = ['LMIInfo', 'LMIDesignInfo', 'design_lipschitz_observer',
           'design_joint_observer', 'design_ftc_controller', 'design_lmi',
           'default_gains', 'fault_dc_gain', 'learning_loop_decay_rate',
           'observer_error_eigenvalues', 'controller_eigenvalues',
           'gains_diagnostics', 'certify_decay_rate']
