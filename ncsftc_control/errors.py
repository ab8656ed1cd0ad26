# errors.py - exceptions raised by the toolbox
"""Exceptions raised by the toolbox."""

__all__ = ['SimulationDivergedError', 'LMIInfeasibleError', 'ExtremeGainWarning']


class SimulationDivergedError(RuntimeError):
    """A simulation left the region where its results mean anything.

    Raised by the plant block (and the batched engine) when the state norm
    exceeds the plant's divergence bound or becomes non-finite.

    Parameters
    ----------
    time : float
        Simulation time at which divergence was detected (s).
    norm : float
        Euclidean norm of the offending state.
    bound : float
        The divergence bound in force.
    block : str
        Name of the block that detected it.

    """

    def __init__(self, time, norm, bound, block='plant'):
        self.time = float(time)
        self.norm = float(norm)
        self.bound = float(bound)
        self.block = block
        super().__init__(
            f"simulation diverged: |x| = {self.norm:.3g} exceeds the "
            f"divergence bound {self.bound:.3g} in block '{block}' at "
            f"t = {self.time:.6g} s")


class LMIInfeasibleError(RuntimeError):
    """An LMI design failed or could not be certified.

    Parameters
    ----------
    message : str
        What failed and which knob to relax.
    lmi : str, optional
        Name of the LMI (or certificate check) that failed.
    status : str, optional
        Solver status string.

    """

    def __init__(self, message, lmi=None, status=None):
        self.lmi = lmi
        self.status = status
        super().__init__(message)


class ExtremeGainWarning(UserWarning):
    """A design returned gains that are extreme for the loop.

    Issued with the number: a gain norm above the documented bound
    (:data:`ncsftc_control.design.checks.GAIN_NORM_BOUND`) or a sampled loop
    that the chosen step cannot integrate stably
    (:func:`ncsftc_control.design.checks.sampled_loop_radii`).
    """
