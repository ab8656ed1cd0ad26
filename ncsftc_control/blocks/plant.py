# plant.py - the nonlinear networked plant (1) as a python-control block
r"""The nonlinear plant of eq. (1) as a python-control block.

For a model imported from a python-control plant
(:meth:`~ncsftc_control.model.NCSModel.from_iosystem`) the block integrates
the plant itself, :math:`\dot x = F(t, x_{eq} + x, u_{eq} + z) + E f (+ d)`
(``model.truth``), by default; ``dynamics='model'`` integrates the model
(1) instead.

The block's input is the signal the actuator actually applies, ``z[k]``
(the output of the network block: the mean-value delay filter or a random
channel), and the fault ``f[j]``.  Optionally a process disturbance
``d[i]`` (added to :math:`\dot x`) and a measurement noise ``v[i]`` enter.
It outputs the true output ``y[i]`` and the measurement ``ym[i] = y + v``.
"""

import numpy as np
from control import nlsys

from .._batching import NotCompilableError, mark_batched, mark_compiled
from .._integrate import rk4_step
from .._validation import (
    as_scalar,
    bind_params,
    block_params,
    check_dt,
    declare_params,
    param_scalar,
    reject_kwargs,
    signal_labels,
)
from ..errors import SimulationDivergedError
from ..model import check_model
from .actuator import actuator_stage

__all__ = ['create_plant_iosystem']


def create_plant_iosystem(model, *, disturbance=False, noise=False,
                          divergence_bound=1e6, limits=None,
                          actuator_faults=None, inputs=None, outputs=None,
                          states=None, name=None, dt=0, params=None,
                          dynamics=None, **kwargs):
    r"""Create the plant :math:`\dot x = Ax + g(t,x) + B z + E f (+ d)`.

    For a model with a true plant (``model.truth``, set by
    :meth:`~ncsftc_control.model.NCSModel.from_iosystem`) the block
    integrates :math:`\dot x = \mathrm{truth}(t, x, z) + E f (+ d)` by
    default: the loop runs the user's plant, the designs use the model.

    Parameters
    ----------
    model : NCSModel
        Plant model.
    disturbance : bool, optional
        Add the process-disturbance input ``d[i]`` (n of them).
    noise : bool, optional
        Add the measurement-noise input ``v[i]`` (p of them).
    divergence_bound : float, optional
        If the state norm exceeds this value (or is not finite) the block
        raises :class:`SimulationDivergedError` with the time and norm.
        Parameter ``plant_divergence_bound`` overrides it at run time.
    limits : ActuatorLimits, optional
        Magnitude and rate limits of the actuators, applied to ``z``: the
        applied command :math:`u_a` is then the output ``ua[k]`` (after
        ``ym``).  A rate limit needs ``dt > 0`` (state ``uaprev[k]``, the
        previous applied command).  See :mod:`ncsftc_control.blocks.actuator`.
    actuator_faults : ActuatorFaultSet or list of ActuatorFault, optional
        Loss of effectiveness, lock-in-place, stuck and float faults acting
        on :math:`u_a`; the plant is driven by what the actuators deliver.
        Lock-in-place needs ``dt > 0`` (state ``ualock[k]``).  With
        `limits` or `actuator_faults` the block outputs ``ua[k]``.
    inputs, outputs, states : str or list of str, optional
        Signal labels: a list (one label per signal) or a format string
        expanded over all signals (``'x[{i}]'``).  Defaults ``z[k]``,
        ``f[j]`` (then ``d[i]``, ``v[i]``); ``y[i]``, ``ym[i]``; ``x[i]``.
    name : str, optional
        System name; defaults to ``model.name``.
    dt : float, optional
        0 for continuous time; ``dt > 0`` gives a sampled block that
        integrates the dynamics over one ``dt`` by RK4 with inputs held.
    params : dict, optional
        Default parameter values.
    dynamics : {'truth', 'model'}, optional
        What the block integrates: ``'truth'`` the model's true plant
        (``model.truth``; the default when the model has one), ``'model'``
        the model (1) (the default, and the only choice, otherwise).
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        The block, ready for :func:`control.interconnect`.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> plant = nc.create_plant_iosystem(nc.single_link_robot())
    >>> plant.input_labels
    ['z[0]', 'f[0]']

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt, block='plant')
    truth = _truth_of(model, dynamics)
    bound0 = as_scalar(divergence_bound, 'divergence_bound', positive=True)
    stage = None
    if limits is not None or actuator_faults is not None:
        stage = actuator_stage(model.m, limits, actuator_faults, dt)
    n, m, p, l = model.n, model.m, model.p, model.l
    A, C = model.A, model.C
    g = model.g if model._g is not None else None   # None: nothing to add
    nd = n if disturbance else 0
    nv = p if noise else 0
    i_v = m + l + nd
    # x' = A x + [B E I] [z; f; d] + g: one product with the input matrix
    BE = np.hstack([model.B, model.E] + ([np.eye(n)] if nd else []))
    EI = BE[:, m:]                # the truth: x' = truth(t, x, z) + [E I] [f; d]
    CC = np.vstack([C, C])        # [y; ym] = [C; C] x (+ [0; v])
    plant_name = model.name if name is None else name

    # Every function below takes one state (n,) or a batch of runs as the
    # columns of an (n, R) array, with inputs (ninputs,) or (ninputs, R).
    if truth is None:
        def deriv(t, x, u):
            xdot = A @ x + BE @ u[:i_v]
            if g is not None:
                xdot += g(t, x)
            return xdot
    else:
        def deriv(t, x, u):
            return truth(t, x, u[:m]) + EI @ u[m:i_v]

    bound_of = bind_params(lambda params: params.get('plant_divergence_bound',
                                                     bound0))

    def state_norm(t, x, params):
        """State norm(s) and the divergence bound in force (inf for a state that is not finite)."""
        nrm = np.sqrt(np.einsum('i...,i...->...', x, x))
        return np.where(np.isfinite(nrm), nrm, np.inf), bound_of(params)

    def check(t, x, params):
        # One run raises here; a batch is checked by the engine (the same
        # state_norm, before the update) so the other runs continue.
        if x.ndim == 1:
            nrm, bound = state_norm(t, x, params)
            if not nrm <= bound:
                raise SimulationDivergedError(t, float(nrm), bound, plant_name)

    if dt == 0:
        def updfcn(t, x, u, params):
            check(t, x, params)
            return deriv(t, x, u)
    else:
        def updfcn(t, x, u, params):
            check(t, x, params)
            return rk4_step(lambda s, xs: deriv(s, xs, u), t, x, dt)

    if nv:
        def outfcn(t, x, u, params):
            out = CC @ x
            out[p:] += u[i_v:i_v + nv]
            return out
    else:
        def outfcn(t, x, u, params):
            return CC @ x

    emit = _model_form(truth, plant_name, A, BE, CC, model._g, bound_of,
                       (n, p, nv, i_v), dt)

    ft = range(i_v, i_v + nv)
    if stage is not None:
        updfcn, outfcn = _with_actuators(stage, updfcn, outfcn, n, m)
        ft = [*range(m), *ft]      # ua[k] <- z[k] directly
    emit = _plain_emit(emit) if stage is None else _stage_emit(stage, emit, n, m)
    inputs = signal_labels(
        inputs, 'inputs',
        [f'z[{k}]' for k in range(m)] + [f'f[{j}]' for j in range(l)]
        + [f'd[{i}]' for i in range(nd)] + [f'v[{i}]' for i in range(nv)])
    outputs = signal_labels(
        outputs, 'outputs',
        [f'y[{i}]' for i in range(p)] + [f'ym[{i}]' for i in range(p)]
        + ([f'ua[{k}]' for k in range(m)] if stage is not None else []))
    states = signal_labels(states, 'states', [f'x[{i}]' for i in range(n)]
                           + (stage.state_labels if stage is not None else []))
    schema = {'plant_divergence_bound': param_scalar(positive=True)}
    defaults = block_params(schema, {'plant_divergence_bound': bound0},
                            params, 'plant')
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs,
                states=states, name=plant_name, dt=dt, params=defaults)
    declare_params(sys, schema)
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=ft, state_norm=state_norm)


def _model_form(truth, plant_name, A, BE, CC, g, bound_of, dims, dt):
    # the compiled form of the plant (1): its outputs, and its update for
    # the inputs given (the same matrices, the same order of sums)
    n, p, nv, i_v = dims

    def emit(cx, params):
        if truth is not None:
            raise NotCompilableError(
                f"block {plant_name!r} integrates the model's true plant "
                "(model.truth), which has no compiled form")
        x = cx.x[:n]
        cx.divergence_test(bound_of(params))
        out = cx.lin(CC, x)
        if nv:
            out = out[:p] + cx.add(out[p:], cx.u[i_v:i_v + nv])

        def rhs(s, xs, held):
            xdot = cx.lin(A, xs, add=held)
            return xdot if g is None else cx.add(xdot, cx.g(g, s, xs))

        def update(u):
            held = cx.lin(BE, u[:i_v])           # the held input, once per step
            if dt == 0:
                return rhs('t', x, held)
            return cx.rk4(x, lambda s, xs: rhs(s, xs, held))
        return out, update
    return emit


def _plain_emit(emit):
    # the plant without an actuator stage: outputs, then the next state
    def declare(cx, params):
        out, update = emit(cx, params)
        cx.set_outputs(out)
        return lambda: cx.set_next(update(cx.u))
    return declare


def _stage_emit(stage, emit, n, m):
    # the plant behind its actuator stage (limits, faults), as _with_actuators
    def declare(cx, params):
        out, update = emit(cx, params)
        xa = cx.x[n:]
        ua = stage._received_source(cx, xa, cx.u[:m])
        cx.set_outputs(out + ua)

        def next_state():
            u = list(cx.u)
            u[:m] = stage._deliver_source(cx, ua, xa)
            cx.set_next(update(u) + stage._advance_source(cx, ua, xa))
        return next_state
    return declare


def _truth_of(model, dynamics):
    """The true plant the block integrates, or None for the model (1)."""
    truth = getattr(model, 'truth', None)
    if dynamics is None:
        return truth
    if dynamics not in ('truth', 'model'):
        raise ValueError("dynamics must be 'truth' or 'model'; received "
                         f"{dynamics!r}")
    if dynamics == 'truth' and truth is None:
        raise ValueError(
            f"dynamics='truth' needs a model with a true plant (model.truth, "
            f"set by NCSModel.from_iosystem); model {model.name!r} has none")
    return truth if dynamics == 'truth' else None


def _with_actuators(stage, updfcn, outfcn, n, m):
    # The plant driven by what the actuators deliver (limits, then faults);
    # the stage's memory follows the plant state, ua is appended to the outputs.
    def delivered(t, x, u):
        ua = stage.received(x[n:], u[:m])
        ud = np.array(u, dtype=float, copy=True)
        ud[:m] = stage.deliver(t, ua, x[n:])
        return ua, ud

    def upd(t, x, u, params):
        ua, ud = delivered(t, x, u)
        xn = updfcn(t, x[:n], ud, params)
        if stage.nstates == 0:
            return xn
        return np.concatenate([xn, stage.advance(t, ua, x[n:])])

    def out(t, x, u, params):
        ua, _ = delivered(t, x, u)
        return np.concatenate([outfcn(t, x[:n], u, params), ua])
    return upd, out
