# observers.py - the learning observer (10) and other state/fault estimators
r"""State and fault observers.

:func:`create_learning_observer_iosystem` is the learning observer of
eq. (10), with the sign convention that makes the error dynamics (13) true
(:math:`\varepsilon = Y - \hat Y`, :math:`e = \bar x - \hat x`):

.. math::

    \dot{\hat x} &= \bar A \hat x + \bar g(t, \hat x) + \bar B u + \bar E Z
                   + \bar L \varepsilon, \qquad
                   \varepsilon = Y - \bar C \hat x, \\
    Z(t) &= K_1 Z(t - \tau_1) + K_2 \varepsilon(t - \tau_1),

and the fault estimate is :math:`\hat f = Z`.  The paper's third line
:math:`\dot{\hat f} = W Z` is not used: :math:`W` is never given and once
:math:`Z \to f` its integral ramps without bound, so it cannot be a fault
estimate.

:func:`create_adaptive_observer_iosystem` is the fast adaptive fault
estimator of the baseline the paper compares against ([24]; Zhang, Jiang
and Cocquempot, 2008), with the same signal names, so it replaces the
learning observer in the standard loop.
"""

import numpy as np
from control import nlsys

from .._batching import lit, mark_batched, mark_compiled
from .._integrate import rk4_step
from .._validation import (
    as_matrix,
    as_scalar,
    as_vector,
    bind_params,
    block_params,
    check_dt,
    declare_params,
    multiple_of,
    param_matrix,
    param_scalar,
    reject_kwargs,
    signal_labels,
)
from ..model import check_model

__all__ = ['create_learning_observer_iosystem',
           'create_adaptive_observer_iosystem']


def create_learning_observer_iosystem(
        model, L, K1, K2, tau1, *, innovation='held', xhat0=None,
        applied_input=False,
        inputs=None, outputs=None, states=None, name='observer', dt=0,
        params=None, **kwargs):
    r"""Create the learning observer of eq. (10).

    Parameters
    ----------
    model : NCSModel
        The plant (the observer runs on its augmented model (9)).
    L : array_like, shape (n+m, p)
        Observer gain :math:`\bar L`.
    K1 : array_like, shape (l, l)
        Memory gain of the learning law.
    K2 : array_like, shape (l, p)
        Residual gain of the learning law.
    tau1 : float
        Learning period (s).  In sampled time it must be an integer multiple
        of `dt`.
    innovation : {'held', 'continuous'}, optional
        Sampled time only.  ``'held'`` (default): the residual
        :math:`\varepsilon_k = Y_k - \bar C \hat x_k` is sampled at
        :math:`t_k` and held over the step, like the actuator signal
        :math:`\hat z_k` in the plant part of the model.  The observer's
        prediction is then the sampled plant's own update, so with an exact
        estimate the residual stays exactly zero and a constant fault is
        estimated without bias.  ``'continuous'``: only the measurement is
        held; :math:`\hat z` and :math:`\bar L \bar C \hat x` evolve
        inside the RK4 step;
        biased by :math:`O(dt)`, but RK4-stable for very fast (stiff) observer
        gains (poles of :math:`\bar A - \bar L \bar C` far beyond
        :math:`1/dt`), for which the held residual would need a much
        smaller `dt` (docs/reproduction.md gives an example).
    xhat0 : array_like, shape (n+m,), optional
        Unused offset kept at zero; present for symmetry with
        python-control estimators (initial states are passed to the
        simulation).
    applied_input : bool, optional
        If True the block has the further inputs ``ua[k]``, the command the
        actuators apply (the plant's output with limits,
        :func:`~ncsftc_control.blocks.plant.create_plant_iosystem`), and the plant
        rows use :math:`B u_a` in place of :math:`B \hat z`: a saturating
        input is then not mistaken for a fault, so a constant fault is
        estimated without bias and the fault compensation does not wind up.
        :math:`\hat z` still follows the filter of ``u``.
    inputs, outputs, states : str or list of str, optional
        Labels: a list (one per signal) or a format string expanded over
        all signals (``'xhat[{i}]'``).  Defaults: inputs ``ym[i]``,
        ``u[k]``; outputs ``xhat[i]``, ``fhat[j]``; states ``xhat[i]``,
        ``Z[j]`` (and ``Zn[j]`` in sampled time, the value ``Z`` takes at
        the next learning instant).
    name : str, optional
        System name (default ``'observer'``).
    dt : float, optional
        0: continuous time.  Only the :math:`K_1 = I` limit of the learning
        law exists there: :math:`\dot Z = \Gamma \varepsilon` with
        :math:`\Gamma = K_2/\tau_1`; any other `K1` raises ``ValueError``.
        ``dt > 0``: the recursion is implemented exactly as a sampled
        update of period `tau1` (learning instants :math:`t = j\tau_1`),
        and the observer's state equation is integrated over each `dt` by
        RK4 with `u`, `Z`, :math:`\hat z` (in the plant rows) and the
        residual held (see `innovation`).
    params : dict, optional
        Default parameters; run-time keys ``obs_L``, ``obs_K1``, ``obs_K2``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        The block, ready for :func:`control.interconnect`.

    Notes
    -----
    In sampled time the state ``Zn`` holds
    :math:`K_1 Z(t_j) + K_2 \varepsilon(t_j)` computed at the last learning
    instant :math:`t_j`; at :math:`t_{j+1} = t_j + \tau_1` it becomes
    ``Z``, which is exactly :math:`Z(t) = K_1 Z(t-\tau_1) +
    K_2 \varepsilon(t-\tau_1)`.

    Examples
    --------
    >>> import numpy as np
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> gains = nc.design_pole_placement(robot)
    >>> obs = nc.create_learning_observer_iosystem(
    ...     robot, gains.L, gains.K1, gains.K2, gains.tau1)
    >>> obs.output_labels[-1]
    'fhat[0]'

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt, block='learning observer')
    if innovation not in ('held', 'continuous'):
        raise ValueError("innovation must be 'held' or 'continuous'; "
                         f"received {innovation!r}")
    held_innovation = innovation == 'held'
    aug = model.augmented()
    nb, m, p, l = aug.nbar, model.m, model.p, model.l
    L0 = as_matrix(L, 'L', (nb, p))
    K10 = as_matrix(K1, 'K1', (l, l))
    K20 = as_matrix(K2, 'K2', (l, p))
    tau1 = as_scalar(tau1, 'tau1', positive=True)
    if xhat0 is not None:
        as_vector(xhat0, 'xhat0', nb)
    schema = {'obs_L': param_matrix((nb, p)), 'obs_K1': param_matrix((l, l)),
              'obs_K2': param_matrix((l, p))}
    defaults = block_params(schema, {'obs_L': L0, 'obs_K1': K10, 'obs_K2': K20},
                            params, 'learning observer')
    if dt == 0:
        updfcn, state_labels, emit_update = _continuous_learning_update(
            model, aug, L0, K10, K20, tau1, applied_input)
    else:
        updfcn, state_labels, emit_update = _sampled_learning_update(
            model, aug, L0, K10, K20, tau1, dt, held_innovation, applied_input)

    def outfcn(t, x, u, params):
        return x[:nb + l].copy()

    def emit(cx, params):
        # the compiled form: outputs as outfcn, the next state as updfcn
        cx.set_outputs(cx.x[:nb + l])
        return lambda: emit_update(cx, params)

    inputs, outputs = _observer_labels(inputs, outputs, nb, m, p, l,
                                       applied=applied_input)
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs,
                states=signal_labels(states, 'states', state_labels),
                name=name, dt=dt, params=defaults)
    declare_params(sys, schema)
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=())


def _g_names(cx, model, s, xs):
    # the names of gbar(s, xs) = [g(s, xs[:n]); 0] (AugmentedModel.g)
    n = model.n
    if model._g is None:
        return ['0.0'] * len(xs)
    return cx.g(model._g, s, xs[:n]) + ['0.0'] * (len(xs) - n)


def _plant_row_coupling(model, Ab):
    """Split ``Abar`` into ``A_z`` (the ``B z`` coupling of the plant rows) and the rest."""
    n = model.n
    A_z = np.zeros_like(Ab)
    A_z[:n, n:] = Ab[:n, n:]
    return A_z, Ab - A_z


def _continuous_learning_update(model, aug, L0, K10, K20, tau1, applied_input):
    """Return ``(updfcn, state labels)`` of the continuous-time learning observer."""
    m, l = model.m, model.l
    Ab, Bb, Eb, Cb = aug.A, aug.B, aug.E, aug.C
    A_z, _ = _plant_row_coupling(model, Ab)
    if not np.allclose(K10, np.eye(l), rtol=0, atol=1e-12):
        raise ValueError(
            "K1 must be the identity in continuous time (dt=0): only the "
            "K1 = I limit of the learning law, Z' = (K2/tau1) eps, exists "
            f"there; received K1={K10.tolist()}. Use a sampled observer "
            "(dt > 0) for K1 != I")
    n = model.n

    # [xhat; Z]' = Mx [xhat; Z] + Mu [ym; u] + [gbar(xhat); 0] with
    # Mx = [[Abar - L Cbar, Ebar], [-Gamma Cbar, 0]], Mu = [[L, Bbar], [Gamma, 0]]
    def joint(params):
        Lg = params.get('obs_L', L0)
        Gam = params.get('obs_K2', K20) / tau1
        Mx = np.block([[Ab - Lg @ Cb - (A_z if applied_input else 0), Eb],
                       [-Gam @ Cb, np.zeros((l, l))]])
        Mu = np.block([[Lg, Bb], [Gam, np.zeros((l, m))]])
        if applied_input:     # + [[B_z], [0]] ua
            Mu = np.hstack([Mu, np.vstack([A_z[:, n:], np.zeros((l, m))])])
        return Mx, Mu
    joint_of = bind_params(joint)
    g = model.g if model._g is not None else None

    def updfcn(t, x, u, params):
        Mx, Mu = joint_of(params)
        out = Mx @ x + Mu @ u
        if g is not None:
            out[:n] += g(t, x[:n])
        return out

    def emit_update(cx, params):
        Mx, Mu = joint_of(params)
        out = cx.lin(Mx, cx.x, add=cx.lin(Mu, cx.u))
        if g is not None:
            out = cx.add(out[:n], cx.g(model._g, 't', cx.x[:n])) + out[n:]
        cx.set_next(out)
    state_labels = ([f'xhat[{i}]' for i in range(aug.nbar)]
                    + [f'Z[{j}]' for j in range(l)])
    return updfcn, state_labels, emit_update


def _sampled_learning_update(model, aug, L0, K10, K20, tau1, dt, held_innovation,
                             applied_input):
    """Return ``(updfcn, state labels)`` of the sampled learning observer."""
    nb, n, m, p, l = aug.nbar, model.n, model.m, model.p, model.l
    Ab, Bb, Eb, Cb, gb = aug.A, aug.B, aug.E, aug.C, aug.g
    A_z, A_0 = _plant_row_coupling(model, Ab)
    if dt is True:
        raise ValueError("dt must be a number (0 or > 0) for the learning "
                         "observer; received dt=True")
    N = multiple_of(tau1, dt, 'tau1', 'dt')

    def updfcn(t, x, u, params):
        Lg = params.get('obs_L', L0)
        K1g, K2g = params.get('obs_K1', K10), params.get('obs_K2', K20)
        xh, Z, Zn = x[:nb], x[nb:nb + l], x[nb + l:]
        ym, uu = u[:p], u[p:p + m]
        # B zhat, or B ua (applied_input), in the plant rows, held
        Bz = A_z @ xh if not applied_input else A_z[:, n:] @ u[p + m:]
        k = int(round(t / dt))
        eps = ym - Cb @ xh          # residual sampled at t_k, held
        if k % N == 0:              # learning instant t_j = k dt
            Zn = K1g @ Z + K2g @ eps
        # innovation='held': the actuator signal zhat (plant rows) and the
        # residual are held over the step, as the sampled plant holds z
        if held_innovation:
            held = Bz + Bb @ uu + Eb @ Z + Lg @ eps

            def rhs(s, xs):
                return A_0 @ xs + gb(s, xs) + held
        else:
            held = Bb @ uu + Eb @ Z + Lg @ ym + (Bz if applied_input else 0)
            A_L = (A_0 if applied_input else Ab) - Lg @ Cb

            def rhs(s, xs):
                return A_L @ xs + gb(s, xs) + held
        xh_next = rk4_step(rhs, t, xh, dt)
        Z_next = Zn if (k + 1) % N == 0 else Z
        return np.concatenate([xh_next, Z_next, Zn])

    def emit_update(cx, params):
        # the compiled form of updfcn: the same terms, summed in the same order
        Lg = params.get('obs_L', L0)
        K1g, K2g = params.get('obs_K1', K10), params.get('obs_K2', K20)
        x, u = cx.x, cx.u
        xh, Z, Zn = x[:nb], x[nb:nb + l], x[nb + l:]
        ym, uu = u[:p], u[p:p + m]
        Bz = (cx.lin(A_z, xh) if not applied_input
              else cx.lin(A_z[:, n:], u[p + m:]))
        k = cx.let(f'int(round(t / {lit(dt)}))', step=True)
        learn = cx.let(f'{k} % {N} == 0', step=True)
        advance = cx.let(f'({k} + 1) % {N} == 0', step=True)
        eps = [cx.let(f'{a} - {b}') for a, b in zip(ym, cx.lin(Cb, xh), strict=True)]
        Zn = [cx.let(f'({a} if {learn} else {b})')
              for a, b in zip(cx.lin(K1g, Z, add=cx.lin(K2g, eps)), Zn, strict=True)]
        if held_innovation:
            held = cx.add(cx.add(cx.add(Bz, cx.lin(Bb, uu)), cx.lin(Eb, Z)),
                          cx.lin(Lg, eps))
            M = A_0
        else:
            held = cx.add(cx.add(cx.lin(Bb, uu), cx.lin(Eb, Z)), cx.lin(Lg, ym))
            if applied_input:
                held = cx.add(held, Bz)
            M = (A_0 if applied_input else Ab) - Lg @ Cb

        def rhs(s, xs):
            return cx.add(cx.add(cx.lin(M, xs), _g_names(cx, model, s, xs)), held)
        xh_next = cx.rk4(xh, rhs)
        Z_next = [cx.let(f'({a} if {advance} else {b})') for a, b in zip(Zn, Z, strict=True)]
        cx.set_next(xh_next + Z_next + Zn)
    state_labels = ([f'xhat[{i}]' for i in range(nb)]
                    + [f'Z[{j}]' for j in range(l)]
                    + [f'Zn[{j}]' for j in range(l)])
    return updfcn, state_labels, emit_update


def create_adaptive_observer_iosystem(
        model, L, Gamma, F, sigma, *, inputs=None, outputs=None, states=None,
        name='observer', dt=0, params=None, **kwargs):
    r"""Create the fast adaptive fault-estimation observer of [24].

    .. math::

        \dot{\hat x} &= \bar A \hat x + \bar g(t, \hat x) + \bar B u
                       + \bar E \hat f + \bar L e_y, \qquad
                       e_y = Y - \bar C \hat x, \\
        \dot{\hat f} &= \Gamma F (\dot e_y + \sigma e_y).

    The derivative :math:`\dot e_y` is never formed: with
    :math:`\eta = \hat f - \Gamma F e_y` the law is
    :math:`\dot \eta = \sigma \Gamma F e_y`, :math:`\hat f = \eta +
    \Gamma F e_y` (a proportional-integral fault estimator, so ``fhat``
    has a direct feedthrough from ``ym``; the plant has none, so the loop
    has no algebraic loop).  Gains: :func:`ncsftc_control.design.baseline.
    design_adaptive_observer`.

    Parameters
    ----------
    model : NCSModel
        The plant (the observer runs on its augmented model (9)).
    L : array_like, shape (n+m, p)
        Observer gain :math:`\bar L`.
    Gamma : array_like, shape (l, l)
        Learning rate, symmetric positive definite.
    F : array_like, shape (l, p)
        Residual direction.
    sigma : float
        Weight of :math:`e_y` (> 0).
    inputs, outputs, states : str or list of str, optional
        Labels: a list or a format string (``'xhat[{i}]'``).
        Defaults: inputs ``ym[i]``, ``u[k]``; outputs ``xhat[i]`` (n+m) and
        ``fhat[j]``; states ``xhat[i]``, ``eta[j]``.
    name : str, optional
        System name (default ``'observer'``).
    dt : float, optional
        0 (continuous, default) or a sample time: the state equation is
        then integrated over each `dt` by RK4 with ``ym`` and ``u`` held.
    params : dict, optional
        Run-time keys ``aobs_L``, ``aobs_Gamma``, ``aobs_F``, ``aobs_sigma``.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        The block, ready for :func:`control.interconnect`.

    Examples
    --------
    >>> import numpy as np
    >>> import ncsftc_control as nc
    >>> robot = nc.single_link_robot()
    >>> from ncsftc_control.blocks.observers import create_adaptive_observer_iosystem
    >>> obs = create_adaptive_observer_iosystem(
    ...     robot, np.zeros((5, 2)), [[1.0]], [[0.0, 1.0]], 2.0)
    >>> obs.state_labels[-1], obs.output_labels[-1]
    ('eta[0]', 'fhat[0]')
    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt, block='adaptive observer')
    if dt is True:
        raise ValueError("dt must be a number (0 or > 0) for the adaptive "
                         "observer; received dt=True")
    aug = model.augmented()
    nb, m, p, l = aug.nbar, model.m, model.p, model.l
    L0 = as_matrix(L, 'L', (nb, p))
    G0 = as_matrix(Gamma, 'Gamma', (l, l))
    if not np.allclose(G0, G0.T) or np.linalg.eigvalsh((G0 + G0.T) / 2).min() <= 0:
        raise ValueError("Gamma must be symmetric positive definite; received "
                         f"Gamma={G0.tolist()}")
    F0 = as_matrix(F, 'F', (l, p))
    s0 = as_scalar(sigma, 'sigma', positive=True)
    Ab, Bb, Eb, Cb, gb = aug.A, aug.B, aug.E, aug.C, aug.g

    def rhs(t, x, ym, uu, params):
        Lg = params.get('aobs_L', L0)
        GF = params.get('aobs_Gamma', G0) @ params.get('aobs_F', F0)
        sg = params.get('aobs_sigma', s0)
        xh, eta = x[:nb], x[nb:]
        ey = ym - Cb @ xh
        fh = eta + GF @ ey
        return np.concatenate([Ab @ xh + gb(t, xh) + Bb @ uu + Eb @ fh
                               + Lg @ ey, sg * (GF @ ey)])

    if dt == 0:
        def updfcn(t, x, u, params):
            return rhs(t, x, u[:p], u[p:], params)
    else:
        def updfcn(t, x, u, params):
            ym, uu = u[:p], u[p:]
            return rk4_step(lambda s, xs: rhs(s, xs, ym, uu, params), t,
                            np.asarray(x, dtype=float), dt)

    def outfcn(t, x, u, params):
        GF = params.get('aobs_Gamma', G0) @ params.get('aobs_F', F0)
        xh = x[:nb]
        fh = x[nb:] + GF @ (u[:p] - Cb @ xh)
        return np.concatenate([xh, fh])

    def emit(cx, params):
        # the compiled form: outfcn, then rhs integrated as updfcn does
        Lg = params.get('aobs_L', L0)
        GF = params.get('aobs_Gamma', G0) @ params.get('aobs_F', F0)
        sg = params.get('aobs_sigma', s0)

        def innovation(xs, ym):
            return [cx.let(f'{a} - {b}') for a, b in zip(ym, cx.lin(Cb, xs[:nb]), strict=True)]
        x = cx.x
        cx.set_outputs(x[:nb] + cx.add(x[nb:], cx.lin(GF, innovation(x, cx.u[:p]))))

        def update():
            ym, uu = cx.u[:p], cx.u[p:]
            bu = cx.lin(Bb, uu)             # held over the step

            def rhs(s, xs):
                xh, eta = xs[:nb], xs[nb:]
                ey = innovation(xs, ym)
                GFe = cx.lin(GF, ey)
                fh = cx.add(eta, GFe)
                d = cx.add(cx.lin(Ab, xh), _g_names(cx, model, s, xh))
                d = cx.add(cx.add(cx.add(d, bu), cx.lin(Eb, fh)), cx.lin(Lg, ey))
                return d + [cx.let(f'{lit(sg)}*{e}') for e in GFe]
            cx.set_next(rhs('t', x) if dt == 0 else cx.rk4(x, rhs))
        return update

    inputs, outputs = _observer_labels(inputs, outputs, nb, m, p, l)
    states = signal_labels(states, 'states',
                           [f'xhat[{i}]' for i in range(nb)]
                           + [f'eta[{j}]' for j in range(l)])
    schema = {'aobs_L': param_matrix((nb, p)), 'aobs_Gamma': param_matrix((l, l)),
              'aobs_F': param_matrix((l, p)),
              'aobs_sigma': param_scalar(positive=True)}
    defaults = block_params(
        schema, {'aobs_L': L0, 'aobs_Gamma': G0, 'aobs_F': F0, 'aobs_sigma': s0},
        params, 'adaptive observer')
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs,
                states=states, name=name, dt=dt, params=defaults)
    declare_params(sys, schema)
    mark_compiled(sys, emit)
    return mark_batched(sys, feedthrough=range(p))    # fhat <- ym directly


def _observer_labels(inputs, outputs, nb, m, p, l, applied=False):
    """Default signal labels of an observer block (ym, u (, ua) -> xhat, fhat)."""
    inputs = signal_labels(inputs, 'inputs',
                           [f'ym[{i}]' for i in range(p)]
                           + [f'u[{k}]' for k in range(m)]
                           + ([f'ua[{k}]' for k in range(m)] if applied else []))
    outputs = signal_labels(outputs, 'outputs',
                            [f'xhat[{i}]' for i in range(nb)]
                            + [f'fhat[{j}]' for j in range(l)])
    return inputs, outputs
