# closedloop.py - the integrated fault-diagnosis / FTC loop via interconnect
r"""The paper's integrated fault-diagnosis / fault-tolerant-control loop.

Data flow (signal names in brackets)::

    reference [yd, w] ─┐
    fault [f, d, v] ───┼─> plant [y, ym] ─> observer [xhat, fhat] ─> ftc [u]
                       │        ^                                     │
                       │        └── delay (network) [z] <─────────────┘
                       └────────────────────────────────> ftc

:func:`create_ncs_iosystem` assembles it with :func:`control.interconnect`;
every block can be replaced by any python-control system with the same
signal names.
"""

import numpy as np
from control import InputOutputSystem, interconnect

from ._validation import as_scalar, check_dt, reject_kwargs
from .controllers import create_ftc_iosystem
from .delay import create_delay_iosystem
from .design import LoopGains, default_exosystem, design_pole_placement
from .faults import create_fault_iosystem, scenario_exogenous
from .model import check_model
from .observers import create_learning_observer_iosystem
from .plant import create_plant_iosystem
from .reference import create_reference_iosystem

__all__ = ['create_ncs_iosystem', 'default_gains', 'loop_blocks']

_GAIN_CACHE = {}


def default_gains(model, tau1=0.01):
    """Default loop gains: the LMI design if available, else pole placement.

    The LMI design (:func:`ncsftc_control.lmi.design_lmi`) is used when
    cvxpy is installed; results are cached per model object and `tau1`.

    Parameters
    ----------
    model : NCSModel
    tau1 : float, optional
        Learning period (s).

    Returns
    -------
    LoopGains

    """
    key = (id(model), float(tau1))
    if key in _GAIN_CACHE and _GAIN_CACHE[key][0] is model:
        return _GAIN_CACHE[key][1]
    try:
        from .lmi import design_lmi
    except ImportError:  # pragma: no cover - cvxpy is a hard dependency
        gains = design_pole_placement(model, tau1=tau1)
    else:
        gains = design_lmi(model, tau1=tau1)
    _GAIN_CACHE[key] = (model, gains)
    return gains


def loop_blocks(model, gains, *, dt=0, tau1=None, compensation=True,
                disturbance=False, noise=False):
    r"""The standard loop's plant, observer, controller and reference blocks.

    The one place where :class:`~ncsftc_control.design.LoopGains` become
    blocks: :func:`create_ncs_iosystem` and the network analysis
    (:mod:`~ncsftc_control.jumpsystem`) both build their loops from it.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains
        Loop gains.
    dt : float, optional
        Timebase of the plant and observer (0: continuous).
    tau1 : float, optional
        Learning period; default ``gains.tau1``.  For a :math:`K_1 = I` law
        a different `tau1` keeps the learning rate :math:`K_2/\tau_1`.
    compensation : bool, optional
        If False, ``L3 = 0``.
    disturbance, noise : bool, optional
        Give the plant the ``d[i]`` and ``v[i]`` inputs.

    Returns
    -------
    dict
        ``plant``, ``observer``, ``controller`` and ``reference`` blocks.

    """
    check_model(model)
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    tau1 = gains.tau1 if tau1 is None else as_scalar(tau1, 'tau1', positive=True)
    K2 = gains.K2 * (tau1 / gains.tau1) if np.allclose(gains.K1, np.eye(model.l)) \
        else gains.K2
    plant = create_plant_iosystem(model, disturbance=disturbance, noise=noise,
                                  dt=dt)
    observer = create_learning_observer_iosystem(
        model, gains.L, gains.K1, K2, tau1, dt=dt)
    S, Q = default_exosystem(model, gains.S, gains.Q)
    w0 = np.array([0.0, 1.0]) if S.shape == (2, 2) else None
    reference = create_reference_iosystem(
        None if _is_default_sine(S, Q) else S,
        None if _is_default_sine(S, Q) else Q,
        None if _is_default_sine(S, Q) else w0)
    L3 = gains.L3 if compensation else np.zeros_like(gains.L3)
    controller = create_ftc_iosystem(model, gains.L2, L3, D=gains.D,
                                     feedforward=gains.feedforward)
    return {'plant': plant, 'observer': observer, 'controller': controller,
            'reference': reference}


def create_ncs_iosystem(model, *, gains=None, scenario='case1', fault=None,
                        disturbance=None, noise=None, seed=0, dt=0,
                        tau1=None, compensation=True, plant=None, delay=None,
                        observer=None, controller=None, exogenous=None,
                        reference=None, outputs=None, name='ncs', **kwargs):
    r"""Assemble the integrated FD/FTC loop with :func:`control.interconnect`.

    Parameters
    ----------
    model : NCSModel
        The plant.
    gains : LoopGains or str, optional
        Loop gains; default :func:`default_gains` (LMI design).  The string
        ``'pole placement'`` selects :func:`design_pole_placement`.
    scenario : str, optional
        Named scenario for the default exogenous block (``'case1'``
        default, ``'case2'``, ``'case2-disturbed'``, ``'nofault'``).
    fault : str, FaultProfile or list, optional
        Overrides the scenario's fault.
    disturbance, noise : callable, optional
        Override the scenario's disturbance and noise.
    seed : int, optional
        Seed of the scenario's disturbance and noise.
    dt : float, optional
        Timebase of every default block: 0 (continuous, default) or
        ``dt > 0`` (sampled).
    tau1 : float, optional
        Learning period; default ``gains.tau1`` (in sampled time it must be a
        multiple of `dt`).  For a :math:`K_1 = I` law a different `tau1`
        keeps the learning rate :math:`\Gamma = K_2/\tau_1` (``K2`` is
        rescaled); otherwise ``K2`` is used as given.
    compensation : bool, optional
        If False, ``L3 = 0`` (the "without FTC" loop of the paper).
    plant, delay, observer, controller, exogenous, reference : InputOutputSystem, optional
        Replace the default block.  A replacement must use the default
        signal names it connects to (see the module docstring).
    outputs : list of str, optional
        Signals to expose as outputs, in order (any block output, e.g.
        ``['y[0]', 'yd[0]']``); default the standard list below.
    name : str, optional
        Name of the interconnected system.

    Returns
    -------
    control.InterconnectedSystem
        No external inputs; outputs ``y[i]``, ``fhat[j]``, ``f[j]``,
        ``u[k]``, ``xhat[i]``, ``yd[i]`` and ``z[k]`` unless `outputs` is
        given.

    Examples
    --------
    >>> import numpy as np
    >>> import control as ct
    >>> import ncsftc_control as nc
    >>> clsys = nc.create_ncs_iosystem(nc.single_link_robot())
    >>> resp = ct.input_output_response(clsys, np.linspace(0, 1, 11), 0, 0)
    >>> resp.outputs.shape
    (11, 11)

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt)
    if gains is None:
        gains = default_gains(model, 0.01 if tau1 is None else tau1)
    elif isinstance(gains, str):
        if gains != 'pole placement':
            raise ValueError("gains must be a LoopGains, None or 'pole "
                             f"placement'; received {gains!r}")
        gains = design_pole_placement(model, tau1=0.01 if tau1 is None else tau1)
    elif not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    for key, blk in (('plant', plant), ('delay', delay), ('observer', observer),
                     ('controller', controller), ('exogenous', exogenous),
                     ('reference', reference)):
        if blk is not None and not isinstance(blk, InputOutputSystem):
            raise TypeError(f"{key} must be a python-control system; "
                            f"received {type(blk).__name__}")

    if exogenous is None:
        exo = scenario_exogenous(model, scenario, seed)
        exogenous = create_fault_iosystem(
            model.l, exo['fault'] if fault is None else fault,
            disturbance=exo['disturbance'] if disturbance is None else disturbance,
            noise=exo['noise'] if noise is None else noise)
    exo_out = set(exogenous.output_labels)
    std = loop_blocks(model, gains, dt=dt, tau1=tau1, compensation=compensation,
                      disturbance=any(s.startswith('d[') for s in exo_out),
                      noise=any(s.startswith('v[') for s in exo_out))
    plant = std['plant'] if plant is None else plant
    delay = create_delay_iosystem(model, dt=dt) if delay is None else delay
    observer = std['observer'] if observer is None else observer
    reference = std['reference'] if reference is None else reference
    controller = std['controller'] if controller is None else controller

    blocks = [exogenous, reference, plant, delay, observer, controller]
    _check_timebases(blocks)
    if outputs is None:
        outputs = _loop_outputs(model, blocks)
    else:
        have = [lab for blk in blocks for lab in blk.output_labels]
        if isinstance(outputs, str) or not all(isinstance(o, str) for o in outputs):
            raise TypeError(f"outputs must be a list of signal names; received "
                            f"{outputs!r}")
        unknown = [o for o in outputs if o not in have]
        if unknown:
            raise ValueError(f"outputs {unknown} are not signals of the loop; "
                             f"available: {have}")
        outputs = list(outputs)
    return interconnect(blocks, inplist=[], outlist=outputs, outputs=outputs,
                        name=name, check_unused=False)


def _is_default_sine(S, Q):
    return (S.shape == (2, 2) and np.allclose(S, [[0, 1], [-1, 0]])
            and Q.shape == (2, 2) and np.allclose(Q, np.eye(2)))


def _check_timebases(blocks):
    bases = {}
    for blk in blocks:
        if blk.dt is not None:
            bases.setdefault(blk.dt, []).append(blk.name)
    if len(bases) > 1:
        desc = "; ".join(f"dt={k}: {', '.join(v)}" for k, v in bases.items())
        raise ValueError(
            f"blocks must share one timebase (dt); received {desc}. Build "
            "every block with the same dt, static blocks with dt=None")


def _loop_outputs(model, blocks):
    have = {lab for blk in blocks for lab in blk.output_labels}
    nb = model.n + model.m
    wanted = ([f'y[{i}]' for i in range(model.p)]
              + [f'fhat[{j}]' for j in range(model.l)]
              + [f'f[{j}]' for j in range(model.l)]
              + [f'u[{k}]' for k in range(model.m)]
              + [f'xhat[{i}]' for i in range(nb)]
              + [f'yd[{i}]' for i in range(model.p)]
              + [f'z[{k}]' for k in range(model.m)])
    return [lab for lab in wanted if lab in have]
