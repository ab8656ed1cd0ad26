# delay.py - the exponential-delay filter lambda/(s + lambda) of eq. (4)-(8)
r"""The mean-value network model: the filter :math:`\lambda/(s+\lambda)`.

For a delay :math:`\tau \sim \mathrm{Exp}(\lambda)` the expected delayed
signal :math:`z = E[u(t-\tau)]` obeys :math:`\dot z = -\lambda z +
\lambda u` (eq. (8)); this block is that filter, one per input channel.
"""

from control import nlsys

from .._batching import lit, mark_batched, mark_compiled
from .._integrate import exp_filter_coefficients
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
from ..model import check_model

__all__ = ['create_delay_iosystem']


def create_delay_iosystem(model, *, lam=None, inputs=None, outputs=None,
                          states=None, name='delay', dt=0, params=None,
                          **kwargs):
    r"""Create the exponential-delay filter :math:`\dot z = -\lambda z + \lambda u`.

    Parameters
    ----------
    model : NCSModel
        Gives the number of channels ``m`` and the default rate.
    lam : float, optional
        Delay rate; defaults to ``model.lam``.  The run-time parameter
        ``delay_lam`` overrides it.
    inputs, outputs, states : str or list of str, optional
        Labels (a list, or a format string such as ``'z[{i}]'``); defaults
        ``u[k]``, ``z[k]``, ``z[k]``.
    name : str, optional
        System name (default ``'delay'``).
    dt : float, optional
        0 for continuous time; ``dt > 0`` uses the exact zero-order-hold
        discretisation :math:`z_{k+1} = e^{-\lambda dt} z_k +
        (1 - e^{-\lambda dt}) u_k`.
    params : dict, optional
        Default parameters.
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
    >>> delay = nc.create_delay_iosystem(nc.single_link_robot())
    >>> ct.linearize(delay, 0, 0).A
    array([[-1.]])

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt, block='delay')
    lam0 = model.lam if lam is None else as_scalar(lam, 'lam', positive=True)
    m = model.m

    if dt == 0:
        lam_of = bind_params(lambda params: params.get('delay_lam', lam0))

        def updfcn(t, z, u, params):
            return lam_of(params) * (u - z)
    else:
        cache = {}

        def updfcn(t, z, u, params):
            lam = params.get('delay_lam', lam0)
            if lam not in cache:
                cache[lam] = exp_filter_coefficients(lam, dt)
            a, b = cache[lam]
            return a * z + b * u

    def outfcn(t, z, u, params):
        return z.copy()

    def emit(cx, params):
        # the compiled form: the same filter, the same coefficients
        z = cx.x
        cx.set_outputs(z)

        def update():
            u = cx.u
            if dt == 0:
                lam = lam_of(params)
                cx.set_next([cx.let(f'{lit(lam)}*({b} - {a})') for a, b in zip(z, u, strict=True)])
                return
            lam = params.get('delay_lam', lam0)
            if lam not in cache:
                cache[lam] = exp_filter_coefficients(lam, dt)
            a, b = cache[lam]
            cx.set_next([cx.let(f'{lit(a)}*{zi} + {lit(b)}*{ui}')
                         for zi, ui in zip(z, u, strict=True)])
        return update

    labels = [f'z[{k}]' for k in range(m)]
    schema = {'delay_lam': param_scalar(positive=True)}
    defaults = block_params(schema, {'delay_lam': lam0}, params, 'delay')
    sys = nlsys(updfcn, outfcn,
                inputs=signal_labels(inputs, 'inputs',
                                     [f'u[{k}]' for k in range(m)]),
                outputs=signal_labels(outputs, 'outputs', labels),
                states=signal_labels(states, 'states', labels),
                name=name, dt=dt, params=defaults)
    declare_params(sys, schema)
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=())
