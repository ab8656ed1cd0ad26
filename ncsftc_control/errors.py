# errors.py - exceptions raised by the toolbox
"""Exceptions raised by the toolbox."""

__all__ = ['SimulationDivergedError', 'LMIInfeasibleError', 'NetworkDesignError',
           'ExtremeGainWarning']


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


class NetworkDesignError(LMIInfeasibleError):
    """No design certified for the packet channel.

    Raised by :func:`~ncsftc_control.analysis.design_for_network` when no
    candidate it tried is certified; a subclass of
    :class:`LMIInfeasibleError`, so code catching that catches this too.

    Parameters
    ----------
    message : str
        What failed and which setting to relax.
    best_rho : float, optional
        The smallest spectral radius found over every candidate (``inf``
        when no candidate could be analysed).
    tried : list of dict, optional
        One record per evaluated design (the search history, with each
        candidate's gains under ``'gains'``).
    best : dict, optional
        The record of the candidate with the smallest spectral radius.
    lmi : str, optional
        Name of the failed step (default ``'network'``).

    """

    def __init__(self, message, best_rho=float('inf'), tried=(), best=None,
                 lmi='network'):
        self.best_rho = float(best_rho)
        self.tried = list(tried)
        self.best = best
        super().__init__(message, lmi=lmi)


class ExtremeGainWarning(UserWarning):
    """A design returned gains that are extreme for the loop.

    Issued with the number: a gain norm above the documented bound
    (:data:`ncsftc_control.design.checks.GAIN_NORM_BOUND`) or a sampled loop
    that the chosen step cannot integrate stably
    (:func:`ncsftc_control.design.checks.sampled_loop_radii`).
    """
