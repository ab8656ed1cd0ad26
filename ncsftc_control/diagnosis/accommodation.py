# accommodation.py - the FTC law that compensates a fault once it is detected
r"""Accommodation: the FTC law gated by the decision.

:func:`create_accommodating_ftc_iosystem` is the standard FTC law fed with
the fault estimate only once the decision
(:mod:`~ncsftc_control.diagnosis.decision`) has raised the fault's alarm;
the evaluator (:mod:`~ncsftc_control.diagnosis.evaluation`) and the
decision run inside the block.
"""

import numpy as np
from control import interconnect, nlsys

from .._validation import reject_kwargs
from ..blocks.controllers import create_ftc_iosystem
from ..design.gains import LoopGains
from ..model import check_model
from .decision import _check_decision, create_decision_iosystem
from .evaluation import create_evaluator_iosystem

__all__ = ['create_accommodating_ftc_iosystem']


def create_accommodating_ftc_iosystem(model, gains, decision, *,
                                      evaluator=None, name='ftc', dt=0,
                                      **kwargs):
    r"""FTC law that compensates a fault only after it has been detected.

    The standard FTC law (eq. (28),
    :func:`~ncsftc_control.blocks.controllers.create_ftc_iosystem`)
    fed with the gated estimate :math:`\hat f_j \cdot \mathrm{alarm}_j`
    instead of :math:`\hat f_j`: the evaluator and decision blocks run on
    ``fhat[j]`` inside the block.  It has the standard law's inputs and
    outputs plus ``alarm[j]`` and ``isolated``, so it replaces the
    controller of :func:`~ncsftc_control.loop.closedloop.create_ncs_iosystem`
    (``controller=``; list ``alarm[j]`` and ``isolated`` in its
    ``outputs``).  Use a latching `decision` for "compensate from the
    detection on".

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        Loop gains (``L2``, ``L3``, ``D``, ``feedforward``).
    decision : Decision
        One threshold per fault channel.
    evaluator : FilterEvaluator or RMSEvaluator, optional
        Default ``FilterEvaluator()``.
    name : str, optional
        System name (default ``'ftc'``).
    dt : float, optional
        0 (continuous) or the sample time of the loop.
    **kwargs
        Unrecognised keywords raise ``TypeError``.

    Returns
    -------
    control.InterconnectedSystem
        The gated law: inputs ``xhat[i]``, ``fhat[j]``, ``ym[i]``,
        ``yd[i]``, ``w[i]``; outputs ``u[k]``, ``alarm[j]``, ``isolated``.
    """
    reject_kwargs(kwargs)
    check_model(model)
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    decision = _check_decision(decision)
    l, nb, p, m = model.l, model.n + model.m, model.p, model.m
    if decision.nr != l:
        raise ValueError(f"decision must have {l} thresholds (one per fault "
                         f"channel); received {decision.nr}")
    ev = create_evaluator_iosystem(evaluator, l, dt=dt, name='evaluator')
    dec = create_decision_iosystem(decision, dt=dt, name='decision')

    def gate(t, x, u, params):
        return u[:l] * (u[l:] > 0.5)

    gated = nlsys(None, gate, inputs=[f'fhat[{j}]' for j in range(l)]
                  + [f'alarm[{j}]' for j in range(l)],
                  outputs=[f'fhatc[{j}]' for j in range(l)], name='gate',
                  dt=None)
    q = np.shape(gains.feedforward)[1]
    law = create_ftc_iosystem(
        model, gains.L2, gains.L3, D=gains.D, feedforward=gains.feedforward,
        inputs=([f'xhat[{i}]' for i in range(nb)]
                + [f'fhatc[{j}]' for j in range(l)]
                + [f'ym[{i}]' for i in range(p)]
                + [f'yd[{i}]' for i in range(p)]
                + [f'w[{i}]' for i in range(q)]), name='law')
    inputs = ([f'xhat[{i}]' for i in range(nb)] + [f'fhat[{j}]' for j in range(l)]
              + [f'ym[{i}]' for i in range(p)] + [f'yd[{i}]' for i in range(p)]
              + [f'w[{i}]' for i in range(q)])
    outputs = ([f'u[{k}]' for k in range(m)] + [f'alarm[{j}]' for j in range(l)]
               + ['isolated'])
    return interconnect([ev, dec, gated, law], inplist=inputs, inputs=inputs,
                        outlist=outputs, outputs=outputs, name=name,
                        check_unused=False)
