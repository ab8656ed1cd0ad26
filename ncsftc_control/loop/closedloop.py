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

import difflib

import numpy as np
from control import InputOutputSystem, interconnect, nlsys

from .._batching import mark_batched
from .._compat import copy_marks
from .._validation import as_scalar, check_dt, reject_kwargs
from ..blocks.controllers import create_ftc_iosystem
from ..blocks.delay import create_delay_iosystem
from ..blocks.faults import create_fault_iosystem
from ..blocks.observers import create_learning_observer_iosystem
from ..blocks.plant import create_plant_iosystem
from ..blocks.reference import create_reference_iosystem
from ..blocks.scenarios import scenario_exogenous
from ..defaults import DEFAULT_TAU1
from ..design.checks import warn_extreme_gains
from ..design.gains import LoopGains
from ..design.lmi_loop import default_gains
from ..design.placement import default_exosystem, design_pole_placement
from ..model import check_model

__all__ = ['create_ncs_iosystem', 'loop_blocks',
           'exposed_inputs', 'check_connections', 'INPUT_GROUPS', 'LOOP_SIGNALS']


def loop_blocks(model, gains, *, dt=0, tau1=None, compensation=True,
                disturbance=False, noise=False):
    r"""The standard loop's plant, observer, controller and reference blocks.

    The one place where :class:`~ncsftc_control.design.LoopGains` become
    blocks: :func:`create_ncs_iosystem` and the network analysis
    (:mod:`~ncsftc_control.analysis.jumpsystem`) both build their loops from it.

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
        ``plant``, ``observer``, ``controller`` and ``reference`` blocks;
        the reference starts its exosystem at ``gains.loop_w0`` (the
        gains' ``w0`` when set).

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
    with np.errstate(all='ignore'):         # a huge gain's norm is inf: reported
        warn_extreme_gains(model, gains, dt or None, stacklevel=4)
    S, Q = default_exosystem(model, gains.S, gains.Q)
    w0 = gains.loop_w0        # gains.w0, or [0, 1] for q = 2, zeros otherwise
    if _is_default_sine(S, Q) and np.array_equal(w0, [0.0, 1.0]):
        reference = create_reference_iosystem()   # Yd = [sin t, cos t]
    else:
        reference = create_reference_iosystem(S, Q, w0)
    if not isinstance(compensation, (bool, np.bool_)):
        raise TypeError("compensation must be True or False; received "
                        f"{compensation!r}")
    L3 = gains.L3 if compensation else np.zeros_like(gains.L3)
    controller = create_ftc_iosystem(model, gains.L2, L3, D=gains.D,
                                     feedforward=gains.feedforward)
    return {'plant': plant, 'observer': observer, 'controller': controller,
            'reference': reference}


def create_ncs_iosystem(model, *, gains=None, scenario='case1', fault=None,
                        disturbance=None, noise=None, seed=0, dt=0,
                        tau1=None, compensation=True, plant=None, delay=None,
                        observer=None, controller=None, exogenous=None,
                        reference=None, inputs=None, outputs=None, name='ncs',
                        **kwargs):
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
        Overrides the scenario's fault (one profile per fault channel).
    disturbance, noise : callable, optional
        Override the scenario's disturbance ``d(t)`` (n values) and noise
        ``v(t)`` (p values); other lengths raise ``ValueError``.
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
        Replace the default block.  Every input of every block must be a
        signal of the loop or an exposed input, and every output of a
        replacement block a signal some block uses or one of the loop's
        signal families (``y``, ``ym``, ``u``, ``z``, ``xhat``, ``fhat``,
        ``f``, ``d``, ``v``, ``yd``, ``w``); otherwise ``ValueError`` names
        the block, the signal and the names it could connect to.
    inputs : str or list of str, optional
        Exogenous signals to expose as external inputs instead of generating
        them inside the loop: the reference ``yd[i]``, the fault ``f[j]``,
        the disturbance ``d[i]`` (added to :math:`\dot x`) and the noise
        ``v[i]`` (added to the measurement).  Give labels, format strings
        (``'f[{i}]'``) or groups: ``'reference'`` (all ``yd[i]``),
        ``'fault'``, ``'disturbance'``, ``'noise'``.  The reference is
        exposed as a whole; the feedforward's exosystem state is then
        :math:`w = Q^+ Y_d` (exact for :math:`Y_d = Q w` when `Q` has full
        column rank, e.g. the default :math:`Q = I`).  Default: none (the
        loop generates every exogenous signal and has no inputs).
    outputs : list of str, optional
        Signals to expose as outputs, in order (any block output, e.g.
        ``['y[0]', 'yd[0]']``); default the standard list below.
    name : str, optional
        Name of the interconnected system.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.InterconnectedSystem
        Inputs: the exposed signals, in the order given.  Outputs ``y[i]``,
        ``fhat[j]``, ``f[j]``, ``u[k]``, ``xhat[i]``, ``yd[i]`` and ``z[k]``
        unless `outputs` is given.

    Examples
    --------
    >>> import numpy as np
    >>> import control as ct
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> clsys = nc.create_ncs_iosystem(robot)
    >>> resp = ct.input_output_response(clsys, np.linspace(0, 1, 11), 0, 0)
    >>> resp.outputs.shape
    (13, 11)
    >>> fault_loop = nc.create_ncs_iosystem(robot, inputs='fault',
    ...                                     outputs=['y[0]', 'fhat[0]'])
    >>> fault_loop.input_labels
    ['f[0]']

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt)
    if gains is None:
        gains = default_gains(model, DEFAULT_TAU1 if tau1 is None else tau1)
    elif isinstance(gains, str):
        if gains != 'pole placement':
            raise ValueError("gains must be a LoopGains, None or 'pole "
                             f"placement'; received {gains!r}")
        gains = design_pole_placement(model, tau1=DEFAULT_TAU1 if tau1 is None else tau1)
    elif not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    given = {'plant': plant, 'delay': delay, 'observer': observer,
             'controller': controller, 'exogenous': exogenous,
             'reference': reference}
    for key, blk in given.items():
        if blk is not None and not isinstance(blk, InputOutputSystem):
            raise TypeError(f"{key} must be a python-control system; "
                            f"received {type(blk).__name__}")
    external = exposed_inputs(model, inputs)
    ref_exposed = any(lab.startswith('yd[') for lab in external)
    if ref_exposed and reference is not None:
        raise ValueError("reference= and inputs exposing the reference "
                         "(yd[i]) exclude each other: the exposed reference "
                         "replaces the reference block")

    if exogenous is None:
        exo = scenario_exogenous(model, scenario, seed)
        exogenous = create_fault_iosystem(
            model.l, exo['fault'] if fault is None else fault,
            disturbance=exo['disturbance'] if disturbance is None else disturbance,
            noise=exo['noise'] if noise is None else noise)
        _check_exogenous_sizes(model, exogenous)
    have = set(exogenous.output_labels) | set(external)
    std = loop_blocks(model, gains, dt=dt, tau1=tau1, compensation=compensation,
                      disturbance=any(s.startswith('d[') for s in have),
                      noise=any(s.startswith('v[') for s in have))
    plant = std['plant'] if plant is None else plant
    delay = create_delay_iosystem(model, dt=dt) if delay is None else delay
    observer = std['observer'] if observer is None else observer
    controller = std['controller'] if controller is None else controller
    if ref_exposed:
        reference = _exposed_reference(model, gains, controller)
    elif reference is None:
        reference = std['reference']

    blocks = [exogenous, reference, plant, delay, observer, controller]
    blocks = [_without_outputs(blk, external) for blk in blocks]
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
    replaced = [blk for blk, key in zip(
        blocks, ('exogenous', 'reference', 'plant', 'delay', 'observer',
                 'controller'), strict=True) if given[key] is not None]
    unused = check_connections(blocks, external, outputs, replaced)
    return interconnect(blocks, inplist=external, inputs=external,
                        outlist=outputs, outputs=outputs, name=name,
                        check_unused=True, ignore_outputs=unused or None)


#: The exogenous signal groups ``inputs=`` accepts, and their label prefix.
INPUT_GROUPS = {'reference': 'yd', 'fault': 'f', 'disturbance': 'd',
                'noise': 'v'}

#: Signal families of the standard loop (label prefixes).
LOOP_SIGNALS = ('y', 'ym', 'u', 'z', 'xhat', 'fhat', 'f', 'd', 'v', 'yd', 'w', 'ua')


def exposed_inputs(model, inputs):
    """Return the labels of the exogenous signals that `inputs` names.

    Parameters
    ----------
    model : NCSModel
        Gives the sizes: ``yd`` (p), ``f`` (l), ``d`` (n), ``v`` (p).
    inputs : None, str or list of str
        Labels, format strings (``'f[{i}]'``) or the groups of
        :data:`INPUT_GROUPS`.

    Returns
    -------
    list of str
        Labels in the order given, without repeats.

    Raises
    ------
    ValueError
        If a name is not an exogenous signal of the model, or the
        reference is exposed only in part.
    """
    check_model(model)
    sizes = {'yd': model.p, 'f': model.l, 'd': model.n, 'v': model.p}
    allowed = [f'{fam}[{i}]' for fam, k in sizes.items() for i in range(k)]
    if inputs is None:
        return []
    items = [inputs] if isinstance(inputs, str) else inputs
    if not isinstance(items, (list, tuple)) or not all(
            isinstance(it, str) for it in items):
        raise TypeError("inputs must be a str or a list of str (signal "
                        "labels, format strings or groups "
                        f"{sorted(INPUT_GROUPS)}); received {inputs!r}")
    out = []
    for item in items:
        if item in INPUT_GROUPS:
            fam = INPUT_GROUPS[item]
            labels = [f'{fam}[{i}]' for i in range(sizes[fam])]
        elif '{' in item:
            fam = item.split('[')[0]
            try:
                labels = [item.format(i=i) for i in range(sizes.get(fam, 0))]
            except (KeyError, IndexError, ValueError):
                labels = [item]
            labels = labels or [item]
        else:
            labels = [item]
        for lab in labels:
            if lab not in allowed:
                raise ValueError(
                    f"inputs: {lab!r} (from {item!r}) is not an exogenous "
                    f"signal of the loop; expected one of {allowed} or a "
                    f"group {sorted(INPUT_GROUPS)}")
            if lab not in out:
                out.append(lab)
    ref = [lab for lab in out if lab.startswith('yd[')]
    if ref and len(ref) != model.p:
        raise ValueError(
            f"inputs must expose the whole reference ({model.p} signals "
            f"yd[0..{model.p - 1}], e.g. inputs='reference'); received only "
            f"{ref}")
    return out


def check_connections(blocks, external, outputs=(), replaced=()):
    """Check that the blocks form a closed loop by signal name.

    Every block input must be the output of exactly one block or an
    external input; every output of a block in `replaced` must feed some
    block, be exposed in `outputs`, or belong to one of the loop's signal
    families (:data:`LOOP_SIGNALS`).

    Parameters
    ----------
    blocks : list of InputOutputSystem
        The loop's blocks.
    external : list of str
        External input labels.
    outputs : list of str, optional
        Labels exposed as outputs.
    replaced : list of InputOutputSystem, optional
        User-supplied blocks, whose outputs are checked too.

    Returns
    -------
    list of tuple
        ``(block index, output index)`` of the outputs no block uses (for
        ``interconnect(..., ignore_outputs=...)``).

    Raises
    ------
    ValueError
        Naming the block, the signal and the names it could connect to.
    """
    source = {}
    for blk in blocks:
        for lab in blk.output_labels:
            if lab in source:
                raise ValueError(
                    f"signal {lab!r} is an output of both {source[lab]!r} and "
                    f"{blk.name!r}; each signal of the loop needs one source")
            if lab in external:
                raise ValueError(
                    f"signal {lab!r} is both an external input and an output of "
                    f"{blk.name!r}")
            source[lab] = blk.name
    consumed = {lab for blk in blocks for lab in blk.input_labels}
    for blk in replaced:
        for lab in blk.output_labels:
            if (lab in consumed or lab in outputs
                    or lab.split('[')[0] in LOOP_SIGNALS):
                continue
            raise ValueError(
                f"{blk.name} output {lab!r} connects to no block of the loop"
                f"{_suggest(lab, consumed)}; the loop's block inputs are "
                f"{sorted(consumed)}")
    signals = sorted(set(source) | set(external))
    for blk in blocks:
        for lab in blk.input_labels:
            if lab not in source and lab not in external:
                raise ValueError(
                    f"{blk.name} input {lab!r} matches no signal of the loop"
                    f"{_suggest(lab, signals)}; it could connect to "
                    f"{signals} (or expose it with inputs=)")
    return [(b, k) for b, blk in enumerate(blocks)
            for k, lab in enumerate(blk.output_labels)
            if lab not in consumed and lab not in outputs]


def _suggest(label, names):
    close = difflib.get_close_matches(label, list(names), n=3, cutoff=0.5)
    return f" (did you mean {', '.join(map(repr, close))}?)" if close else ""


def _check_exogenous_sizes(model, exogenous):
    sizes = {'f': ('fault', model.l), 'd': ('disturbance', model.n),
             'v': ('noise', model.p)}
    labels = exogenous.output_labels
    for fam, (what, want) in sizes.items():
        got = sum(1 for lab in labels if lab.split('[')[0] == fam)
        if got and got != want:
            raise ValueError(
                f"{what} must give {want} values per time (the model's "
                f"{'l' if fam == 'f' else 'n' if fam == 'd' else 'p'} = "
                f"{want}); received {got}")


def _exposed_reference(model, gains, controller):
    # With the reference exposed, the controller's exosystem inputs w get
    # w = Q^+ yd from a static block (nothing when it has no w inputs).
    q = sum(1 for lab in controller.input_labels if lab.startswith('w['))
    yd = [f'yd[{i}]' for i in range(model.p)]
    if q == 0:
        return mark_batched(nlsys(None, lambda t, x, u, params: np.zeros(0),
                                  inputs=yd, outputs=0, name='reference',
                                  dt=None), feedthrough=())
    _, Q = default_exosystem(model, gains.S, gains.Q)
    if Q.shape[1] != q or np.linalg.matrix_rank(Q) < q:
        raise ValueError(
            "inputs: the reference can be exposed only when Yd = Q w "
            f"determines w (Q of full column rank {q}); received Q of shape "
            f"{Q.shape} and rank {np.linalg.matrix_rank(Q)}")
    Qp = np.linalg.pinv(Q)
    if np.array_equal(Q, np.eye(q)):
        def outfcn(t, x, u, params):
            return u
    else:
        def outfcn(t, x, u, params):
            return Qp @ u
    return mark_batched(nlsys(None, outfcn, inputs=yd,
                              outputs=[f'w[{i}]' for i in range(q)],
                              name='reference', dt=None),
                        feedthrough=range(len(yd)))


def _without_outputs(blk, external):
    # An exposed signal replaces the block output of the same name: rename
    # that output (it is then an unused output of the block).
    hit = [lab for lab in blk.output_labels if lab in external]
    if not hit:
        return blk
    new = blk.copy(name=blk.name)
    for attr in ('fault_profiles', 'disturbance', 'noise', 'channel'):
        if hasattr(blk, attr):
            setattr(new, attr, getattr(blk, attr))
    copy_marks(blk, new)                    # the batch marks (_batching)
    new.set_outputs([f'{lab}_internal' if lab in external else lab
                     for lab in blk.output_labels])
    return new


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
