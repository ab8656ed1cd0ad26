# controllers.py - the FTC law (28) and other controllers
r"""Fault-tolerant controllers.

:func:`create_ftc_iosystem` is the state-feedback FTC law of eq. (28) with
an optional reference feedforward on the exosystem state :math:`w`:

.. math::

    u = -L_2 \hat x - L_3 \hat f + D (Y - Y_d) + N w .

The paper's (28) also subtracts :math:`\bar B^* \bar g(t, \hat x)`.  That
term is identically zero for every plant: the augmented model (9) has
:math:`\bar B = [0; \lambda I_m]`, so :math:`\bar B^* = [0, I_m/\lambda]`
vanishes on the first n rows, where :math:`\bar g = [g; 0]` lives.  The
block omits it (docs/deviations.md).

No finite :math:`D` makes :math:`Y` track :math:`\sin t` exactly; the
feedforward :math:`N` from the regulator equations does
(:func:`regulator_feedforward`).

:func:`create_pi_ftc_iosystem` is the PI tracking FTC law of the baseline
the paper compares against ([24]), with the same signal names as
:func:`create_ftc_iosystem`, so it replaces it in the standard loop.
"""

import numpy as np
from control import nlsys

from .._batching import lit, mark_batched, mark_compiled
from .._validation import (
    as_indices,
    as_matrix,
    bind_params,
    block_params,
    check_dt,
    declare_params,
    param_matrix,
    reject_kwargs,
    signal_labels,
)
from ..model import check_model

__all__ = ['create_ftc_iosystem', 'create_pi_ftc_iosystem']


def create_ftc_iosystem(model, L2, L3, *, D=None, feedforward=None,
                        inputs=None, outputs=None, name='ftc', dt=None, params=None,
                        **kwargs):
    r"""Create the FTC law of eq. (28) as a static python-control block.

    Parameters
    ----------
    model : NCSModel
        The plant.
    L2 : array_like, shape (m, n+m)
        State-feedback gain on :math:`\hat x`.
    L3 : array_like, shape (m, l)
        Fault-compensation gain on :math:`\hat f`.
    D : array_like, shape (m, p), optional
        Gain on :math:`V = Y - Y_d`; zero if omitted.
    feedforward : array_like, shape (m, q), optional
        Reference feedforward :math:`N`; if given the block has the
        exosystem inputs ``w[i]`` (q of them).
    inputs, outputs : str or list of str, optional
        Labels: a list (one per signal) or a format string expanded over
        all signals (``'u[{i}]'``).  Defaults: inputs ``xhat[i]``,
        ``fhat[j]``, ``ym[i]``, ``yd[i]`` (then ``w[i]``); outputs ``u[k]``.
        The block is static, so it has no states.
    name : str, optional
        System name (default ``'ftc'``).
    dt : None, 0 or float, optional
        The block is static; ``None`` (default) fits either timebase.
    params : dict, optional
        Run-time keys ``ftc_L2``, ``ftc_L3``, ``ftc_D``, ``ftc_N``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        The block, ready for :func:`control.interconnect`.

    Examples
    --------
    >>> import control as ct
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> g = nc.design_pole_placement(robot)
    >>> ftc = nc.create_ftc_iosystem(robot, g.L2, g.L3, feedforward=g.feedforward)
    >>> ftc.ninputs, ftc.noutputs
    (12, 1)

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt)
    aug = model.augmented()
    nb, m, p, l = aug.nbar, model.m, model.p, model.l
    L20 = as_matrix(L2, 'L2', (m, nb))
    L30 = as_matrix(L3, 'L3', (m, l))
    D0 = np.zeros((m, p)) if D is None else as_matrix(D, 'D', (m, p))
    if feedforward is None:
        q = 0
        N0 = np.zeros((m, 0))
    else:
        N0 = as_matrix(feedforward, 'feedforward', (m, None))
        q = N0.shape[1]

    # u = K [xhat; fhat; ym; yd; w] with K = [-L2, -L3, D, -D, N]
    def law(params):
        Dg = params.get('ftc_D', D0)
        return np.hstack([-params.get('ftc_L2', L20), -params.get('ftc_L3', L30),
                          Dg, -Dg, params.get('ftc_N', N0)])
    law_of = bind_params(law)

    def outfcn(t, x, u, params):
        return law_of(params) @ u

    def emit(cx, params):
        # the compiled form: the same law, its entries as literals
        cx.set_outputs(cx.lin(law_of(params), cx.u))

    inputs = signal_labels(inputs, 'inputs', _controller_inputs(nb, l, p, q))
    outputs = signal_labels(outputs, 'outputs', [f'u[{k}]' for k in range(m)])
    schema = {'ftc_L2': param_matrix((m, nb)), 'ftc_L3': param_matrix((m, l)),
              'ftc_D': param_matrix((m, p)), 'ftc_N': param_matrix((m, q))}
    defaults = block_params(
        schema, {'ftc_L2': L20, 'ftc_L3': L30, 'ftc_D': D0, 'ftc_N': N0},
        params, 'ftc')
    sys = nlsys(None, outfcn, inputs=inputs, outputs=outputs,
                name=name, dt=dt, params=defaults)
    declare_params(sys, schema)
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=range(sys.ninputs))


def create_pi_ftc_iosystem(model, Kp, Ki, L3, *, feedforward=None,
                           tracked=(0,), inputs=None, outputs=None,
                           states=None, name='ftc', dt=0, params=None,
                           **kwargs):
    r"""Create a PI tracking FTC law (the baseline of [24]).

    .. math::

        \dot q = Y_r - Y_{d,r}, \qquad
        u = -K_p \hat x - K_i q - L_3 \hat f + N w,

    where :math:`Y_r` are the measured outputs listed in `tracked`.  Gains:
    :func:`ncsftc_control.design.baseline.design_pi_tracking`.

    Parameters
    ----------
    model : NCSModel
        The plant.
    Kp : array_like, shape (m, n+m)
        Proportional (state-feedback) gain.
    Ki : array_like, shape (m, r)
        Integral gain, r = ``len(tracked)``.
    L3 : array_like, shape (m, l)
        Fault compensation gain.
    feedforward : array_like, shape (m, q), optional
        Reference feedforward :math:`N`; if given the block has the inputs
        ``w[i]``.
    tracked : sequence of int, optional
        Outputs whose tracking error is integrated (default ``(0,)``).
    inputs, outputs, states : str or list of str, optional
        Labels (a list or a format string).  Defaults as
        :func:`create_ftc_iosystem` (inputs ``xhat[i]``,
        ``fhat[j]``, ``ym[i]``, ``yd[i]``, then ``w[i]``; outputs
        ``u[k]``); states ``q[i]``.
    name : str, optional
        System name (default ``'ftc'``).
    dt : float, optional
        0 (continuous, default) or a sample time (then
        :math:`q_{k+1} = q_k + dt\,(Y_r - Y_{d,r})`).
    params : dict, optional
        Run-time keys ``pi_Kp``, ``pi_Ki``, ``pi_L3``, ``pi_N``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        The block, ready for :func:`control.interconnect`.

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.design.baseline import design_pi_tracking
    >>> robot = nc.single_link_robot()
    >>> g = design_pi_tracking(robot)
    >>> from ncsftc_control.blocks.controllers import create_pi_ftc_iosystem
    >>> pi = create_pi_ftc_iosystem(robot, g.Kp, g.Ki, g.L3,
    ...                             feedforward=g.feedforward)
    >>> pi.ninputs, pi.nstates, pi.noutputs
    (12, 1, 1)
    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt, block='PI law')
    aug = model.augmented()
    nb, m, p, l = aug.nbar, model.m, model.p, model.l
    rows = as_indices(tracked, 'tracked', p)
    r = len(rows)
    Kp0 = as_matrix(Kp, 'Kp', (m, nb))
    Ki0 = as_matrix(Ki, 'Ki', (m, r))
    L30 = as_matrix(L3, 'L3', (m, l))
    if feedforward is None:
        q = 0
        N0 = np.zeros((m, 0))
    else:
        N0 = as_matrix(feedforward, 'feedforward', (m, None))
        q = N0.shape[1]
    i_f, i_y, i_yd, i_w = nb, nb + l, nb + l + p, nb + l + 2 * p
    sel = np.array(rows)

    def err(u):
        return u[i_y:i_yd][sel] - u[i_yd:i_w][sel]

    if dt == 0:
        def updfcn(t, x, u, params):
            return err(u)
    else:
        def updfcn(t, x, u, params):
            return x + dt * err(u)

    def outfcn(t, x, u, params):
        out = (-params.get('pi_Kp', Kp0) @ u[:nb]
               - params.get('pi_Ki', Ki0) @ x
               - params.get('pi_L3', L30) @ u[i_f:i_y])
        if q:
            out = out + params.get('pi_N', N0) @ u[i_w:i_w + q]
        return out

    def emit(cx, params):
        # the compiled form: outfcn's terms in its order, then updfcn
        x, u = cx.x, cx.u
        a = cx.lin(-params.get('pi_Kp', Kp0), u[:nb])
        b = cx.lin(params.get('pi_Ki', Ki0), x)
        c = cx.lin(params.get('pi_L3', L30), u[i_f:i_y])
        out = [cx.let(f'{ai} - {bi} - {ci}') for ai, bi, ci in zip(a, b, c, strict=True)]
        if q:
            out = cx.add(out, cx.lin(params.get('pi_N', N0), u[i_w:i_w + q]))
        cx.set_outputs(out)

        def update():
            u = cx.u
            err = [cx.let(f'{u[i_y + i]} - {u[i_yd + i]}') for i in rows]
            cx.set_next(err if dt == 0 else
                        [cx.let(f'{xi} + {lit(dt)}*{e}') for xi, e in zip(x, err, strict=True)])
        return update

    inputs = signal_labels(inputs, 'inputs', _controller_inputs(nb, l, p, q))
    schema = {'pi_Kp': param_matrix((m, nb)), 'pi_Ki': param_matrix((m, r)),
              'pi_L3': param_matrix((m, l)), 'pi_N': param_matrix((m, q))}
    defaults = block_params(
        schema, {'pi_Kp': Kp0, 'pi_Ki': Ki0, 'pi_L3': L30, 'pi_N': N0},
        params, 'PI law')
    sys = nlsys(updfcn, outfcn, inputs=inputs,
                outputs=signal_labels(outputs, 'outputs',
                                      [f'u[{k}]' for k in range(m)]),
                states=signal_labels(states, 'states',
                                     [f'q[{i}]' for i in range(r)]),
                name=name, dt=dt, params=defaults)
    # u depends directly on xhat, fhat and w; ym and yd enter only q
    declare_params(sys, schema)
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=[*range(nb + l), *range(i_w, i_w + q)])


def _controller_inputs(nb, l, p, q):
    """Default input labels of a controller block: xhat, fhat, ym, yd, w."""
    return ([f'xhat[{i}]' for i in range(nb)] + [f'fhat[{j}]' for j in range(l)]
            + [f'ym[{i}]' for i in range(p)] + [f'yd[{i}]' for i in range(p)]
            + [f'w[{i}]' for i in range(q)])
