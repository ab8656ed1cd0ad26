# estimation.py - controller-side estimation of actuator effectiveness
r"""Estimating the actuators' effectiveness from the observer's fault estimate.

Every actuator fault of :mod:`ncsftc_control.blocks.actuator` (loss of
effectiveness, lock-in-place, stuck, float; see the table there) is, in the
additive form the learning observer (10) estimates,
:math:`b_j(\theta_{0,j} - k_j u_{a,j})` with a loss :math:`k_j` and an
offset :math:`\theta_{0,j}`, so :math:`-E\hat f \approx
B\,\mathrm{diag}(u_a) k - B\theta_0`: regressing :math:`E \hat f` on
:math:`u_a` over time gives the effectiveness (:func:`estimate_effectiveness`
for a record, :func:`create_effectiveness_estimator_iosystem` recursively in
the loop, :func:`create_isolating_estimator_iosystem` by isolating the few
faulty actuators).  The plant-side stage itself (limits, faults, the
actuator block) is in :mod:`ncsftc_control.blocks.actuator`.
"""

import itertools

import numpy as np
from control import nlsys

from .._batching import mark_batched
from .._validation import (
    as_matrix,
    as_scalar,
    block_params,
    check_dt,
    reject_kwargs,
    signal_labels,
)
from ..model import check_model

__all__ = ['estimate_effectiveness', 'create_effectiveness_estimator_iosystem',
           'create_isolating_estimator_iosystem']


def estimate_effectiveness(fhat, ua, B, E, *, offset=True, bounds=(0.0, 1.0)):
    r"""Loss of effectiveness (and offset) from a record of :math:`\hat f` and :math:`u_a`.

    Solves the bounded least-squares problem

    .. math::

        \min_{k, \theta_0} \sum_t \| E \hat f_t + B\,\mathrm{diag}(u_{a,t}) k
                                  - E \theta_0 \|^2, \qquad
        k \in [0, 1]^m,

    from the additive equivalent of the table of
    :mod:`ncsftc_control.blocks.actuator` (:math:`\theta_0`,
    the constant part, is in the fault space: a stuck actuator's
    :math:`b_j s` when it lies in the range of E).  The loss of actuator j is
    identifiable when :math:`u_{a,j}` varies over the record (one sample
    suffices when ``B diag(ua)`` has full column rank and ``offset=False``).

    Parameters
    ----------
    fhat : array_like, shape (N, l) or (l,)
        Fault estimates.
    ua : array_like, shape (N, m) or (m,)
        Applied inputs at the same times.
    B : array_like, shape (n, m)
        Input matrix.
    E : array_like, shape (n, l)
        Fault matrix.
    offset : bool, optional
        Estimate the constant :math:`\theta_0` as well (default True).
    bounds : tuple of float, optional
        Bounds of `k` (default [0, 1]).

    Returns
    -------
    dict
        ``k`` (ndarray (m,)), ``offset`` (ndarray (l,), zeros if not
        estimated), ``residual`` (RMS of the fit).

    Examples
    --------
    >>> import numpy as np
    >>> from ncsftc_control.actuators import estimate_effectiveness
    >>> B = E = np.eye(2)
    >>> est = estimate_effectiveness([-0.6, 0.0], [1.0, 2.0], B, E, offset=False)
    >>> np.round(est['k'], 6).tolist()
    [0.6, 0.0]

    """
    from scipy.optimize import lsq_linear
    Bm = as_matrix(B, 'B')
    n, m = Bm.shape
    Em = as_matrix(E, 'E', (n, None))
    l = Em.shape[1]
    fh = np.atleast_2d(np.asarray(fhat, dtype=float))
    uu = np.atleast_2d(np.asarray(ua, dtype=float))
    if fh.shape[1] != l:
        raise ValueError(f"fhat must have {l} columns (E has {l}); received "
                         f"shape {np.shape(fhat)}")
    if uu.shape != (fh.shape[0], m):
        raise ValueError(f"ua must have shape ({fh.shape[0]}, {m}) to match "
                         f"fhat; received shape {np.shape(ua)}")
    N = fh.shape[0]
    rows = [Bm * uu[k] for k in range(N)]            # B diag(ua_k)
    Phi = np.vstack(rows)
    if offset:
        Phi = np.hstack([Phi, -np.tile(Em, (N, 1))])
    y = -(fh @ Em.T).reshape(-1)
    lo = np.full(Phi.shape[1], -np.inf)
    hi = np.full(Phi.shape[1], np.inf)
    lo[:m], hi[:m] = bounds
    res = lsq_linear(Phi, y, bounds=(lo, hi), method='bvls')
    theta = res.x
    return {'k': theta[:m],
            'offset': theta[m:] if offset else np.zeros(l),
            'residual': float(np.sqrt(np.mean((Phi @ theta - y) ** 2)))}


def create_effectiveness_estimator_iosystem(
        model, *, forgetting=0.999, regularization=1e-6, offset=True,
        inputs=None, outputs=None, states=None, name='effectiveness', dt=0.01,
        params=None, **kwargs):
    r"""Recursive effectiveness estimator (a sampled block).

    Exponentially weighted least squares for the regression of
    :func:`estimate_effectiveness`: with
    :math:`\Phi_k = [B\,\mathrm{diag}(u_{a,k}), -E]` and
    :math:`y_k = -E \hat f_k`,

    .. math::

        M_{k+1} = \rho M_k + \Phi_k^T \Phi_k, \qquad
        b_{k+1} = \rho b_k + \Phi_k^T y_k, \qquad
        [\hat k; \hat\theta_0] = (M + \delta I)^{-1} b,

    and the output is :math:`\hat k` clipped to [0, 1].  States and inputs
    may carry a trailing runs axis.

    Parameters
    ----------
    model : NCSModel
        The plant (its B and E).
    forgetting : float, optional
        :math:`\rho \in (0, 1]` per sample (default 0.999: a memory of
        about ``dt / (1 - rho)`` = 10 s at dt = 0.01).
    regularization : float, optional
        :math:`\delta > 0`.
    offset : bool, optional
        Estimate the constant offset :math:`\theta_0` (default True).
    inputs, outputs, states : str or list of str, optional
        Labels.  Defaults: inputs ``fhat[j]``, ``ua[k]``; outputs
        ``khat[k]``; states ``M[i]`` (the upper triangle of M, row-major)
        then ``b[i]``.
    name : str, optional
        Default ``'effectiveness'``.
    dt : float, optional
        Sample time (> 0).
    params : dict, optional
        Must be empty or None: the block has no run-time parameters.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With ``_ncs_feedthrough = []`` (the output uses the state only).

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt)
    if not (isinstance(dt, float) and dt > 0):
        raise ValueError(f"dt must be a positive sample time; received {dt!r}")
    rho = as_scalar(forgetting, 'forgetting', positive=True)
    if rho > 1:
        raise ValueError(f"forgetting must be in (0, 1]; received {rho}")
    delta = as_scalar(regularization, 'regularization', positive=True)
    Bm, Em = model.B, model.E
    m, l = model.m, model.l
    q = m + (l if offset else 0)
    iu = np.triu_indices(q)
    nM = iu[0].size

    def unpack(x):
        R = x.shape[1:] if x.ndim == 2 else ()
        M = np.zeros((q, q) + R)
        M[iu] = x[:nM]
        M[iu[1], iu[0]] = x[:nM]          # symmetric: lower = upper
        return M, x[nM:]

    def updfcn(t, x, u, params):
        fh, ua = u[:l], u[l:l + m]
        M, b = unpack(x)
        if x.ndim == 1:
            Phi = Bm * ua
            if offset:
                Phi = np.hstack([Phi, -Em])
            y = -Em @ fh
            M = rho * M + Phi.T @ Phi
            b = rho * b + Phi.T @ y
            return np.concatenate([M[iu], b])
        Phi = Bm[:, :, None] * ua[None, :, :]                   # (n, m, R)
        if offset:
            Phi = np.concatenate(
                [Phi, np.broadcast_to(-Em[:, :, None], Em.shape + ua.shape[1:])],
                axis=1)
        y = -Em @ fh                                            # (n, R)
        M = rho * M + np.einsum('niR,njR->ijR', Phi, Phi)
        b = rho * b + np.einsum('niR,nR->iR', Phi, y)
        return np.concatenate([M[iu], b])

    def outfcn(t, x, u, params):
        M, b = unpack(x)
        if x.ndim == 1:
            theta = np.linalg.solve(M + delta * np.eye(q), b)
            return np.clip(theta[:m], 0.0, 1.0)
        Mr = np.moveaxis(M, -1, 0) + delta * np.eye(q)
        theta = np.linalg.solve(Mr, b.T[:, :, None])[:, :, 0].T
        return np.clip(theta[:m], 0.0, 1.0)

    inputs = signal_labels(inputs, 'inputs', [f'fhat[{j}]' for j in range(l)]
                           + [f'ua[{k}]' for k in range(m)])
    outputs = signal_labels(outputs, 'outputs', [f'khat[{k}]' for k in range(m)])
    states = signal_labels(states, 'states', [f'M[{i}]' for i in range(nM)]
                           + [f'b[{i}]' for i in range(q)])
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs, states=states,
                name=name, dt=dt, params=block_params({}, {}, params, name))
    return mark_batched(sys, feedthrough=())


def create_isolating_estimator_iosystem(
        model, *, max_faulty=2, forgetting=0.998, penalty=0.02,
        regularization=1e-6, inputs=None, outputs=None, states=None,
        name='effectiveness', dt=0.01, params=None, **kwargs):
    r"""Effectiveness by isolation: the few faulty actuators that explain :math:`\hat f`.

    Every actuator fault of :mod:`ncsftc_control.blocks.actuator` is
    :math:`b_j(\theta_{0,j} - k_j u_{a,j})`, so :math:`-E\hat f \approx
    \sum_{j \in S} b_j (k_j u_{a,j} - s_j)` for the set S of faulty
    actuators.  With exponentially weighted statistics of the regressor
    :math:`\Phi = [B\,\mathrm{diag}(u_a), -B]` and :math:`y = -E \hat f` (as
    :func:`create_effectiveness_estimator_iosystem`), each hypothesis S of at
    most `max_faulty` actuators is fitted (2 parameters per actuator) and
    scored by its residual plus ``penalty * |S| * y'y``; the output is the
    loss of the best hypothesis (0 for the others), clipped to [0, 1].  With
    only two parameters per suspected actuator (the offset along
    :math:`b_j`, not a free offset) the fit stays identifiable where the
    joint regression is not.

    Parameters
    ----------
    model : NCSModel
        The plant (its B and E).
    max_faulty : int, optional
        Largest number of simultaneously faulty actuators considered.
    forgetting : float, optional
        :math:`\rho \in (0, 1]` per sample.
    penalty : float, optional
        Weight of the hypothesis size (a fraction of :math:`y^T y`).
    regularization : float, optional
        Ridge :math:`\delta > 0` of each fit.
    inputs, outputs, states : str or list of str, optional
        Labels.  Defaults: inputs ``fhat[j]``, ``ua[k]``; outputs
        ``khat[k]``; states ``M[i]`` (upper triangle), ``b[i]``, ``yy``.
    name : str, optional
        Default ``'effectiveness'``.
    dt : float, optional
        Sample time (> 0).
    params : dict, optional
        Must be empty or None.
    **kwargs
        Unrecognised keywords raise ``TypeError`` (as in python-control).

    Returns
    -------
    control.NonlinearIOSystem
        With ``hypotheses`` (the tuples of actuators considered).

    """
    reject_kwargs(kwargs)
    check_model(model)
    dt = check_dt(dt)
    if not (isinstance(dt, float) and dt > 0):
        raise ValueError(f"dt must be a positive sample time; received {dt!r}")
    rho = as_scalar(forgetting, 'forgetting', positive=True)
    if rho > 1:
        raise ValueError(f"forgetting must be in (0, 1]; received {rho}")
    lam = as_scalar(penalty, 'penalty', nonnegative=True)
    delta = as_scalar(regularization, 'regularization', positive=True)
    Bm, Em = model.B, model.E
    m, l = model.m, model.l
    kmax = as_scalar(max_faulty, 'max_faulty', integer=True, positive=True)
    hyps = [S for size in range(1, min(kmax, m) + 1)
            for S in itertools.combinations(range(m), size)]
    q = 2 * m
    iu = np.triu_indices(q)
    nM = iu[0].size

    def unpack(x):
        R = x.shape[1:]
        M = np.zeros((q, q) + R)
        M[iu] = x[:nM]
        M[iu[1], iu[0]] = x[:nM]
        return M, x[nM:nM + q], x[nM + q]

    def updfcn(t, x, u, params):
        fh, ua = u[:l], u[l:l + m]
        M, b, yy = unpack(x)
        y = -Em @ fh
        if x.ndim == 1:
            Phi = np.hstack([Bm * ua, -Bm])
            M = rho * M + Phi.T @ Phi
            b = rho * b + Phi.T @ y
        else:
            Phi = np.concatenate([Bm[:, :, None] * ua[None], np.broadcast_to(
                -Bm[:, :, None], Bm.shape + ua.shape[1:])], axis=1)
            M = rho * M + np.einsum('niR,njR->ijR', Phi, Phi)
            b = rho * b + np.einsum('niR,nR->iR', Phi, y)
        yy = rho * yy + np.einsum('n...,n...->...', y, y)
        return np.concatenate([M[iu], b, np.reshape(yy, (1,) + np.shape(yy))])

    def outfcn(t, x, u, params):
        M, b, yy = unpack(x)
        batch = x.ndim == 2
        R = x.shape[1] if batch else 1
        Mr = np.moveaxis(M, -1, 0) if batch else M[None]
        br = b.T if batch else b[None]
        yyr = np.atleast_1d(yy)
        best = yyr.copy()                       # the empty hypothesis
        khat = np.zeros((R, m))
        for S in hyps:
            idx = np.array(list(S) + [j + m for j in S])
            sub = Mr[:, idx[:, None], idx[None, :]] + delta * np.eye(idx.size)
            theta = np.linalg.solve(sub, br[:, idx, None])[:, :, 0]
            score = yyr - np.einsum('ri,ri->r', br[:, idx], theta) + lam * len(S) * yyr
            better = score < best
            if np.any(better):
                best = np.where(better, score, best)
                kk = np.zeros((R, m))
                kk[:, list(S)] = theta[:, :len(S)]
                khat = np.where(better[:, None], kk, khat)
        khat = np.clip(khat, 0.0, 1.0)
        return khat.T if batch else khat[0]

    inputs = signal_labels(inputs, 'inputs', [f'fhat[{j}]' for j in range(l)]
                           + [f'ua[{k}]' for k in range(m)])
    outputs = signal_labels(outputs, 'outputs', [f'khat[{k}]' for k in range(m)])
    states = signal_labels(states, 'states', [f'M[{i}]' for i in range(nM)]
                           + [f'b[{i}]' for i in range(q)] + ['yy'])
    sys = nlsys(updfcn, outfcn, inputs=inputs, outputs=outputs, states=states,
                name=name, dt=dt, params=block_params({}, {}, params, name))
    sys.hypotheses = hyps
    return mark_batched(sys, feedthrough=())
