# batch.py - the standard sampled loop simulated for many runs at once
r"""A batched engine: N runs of the standard sampled loop, vectorised over runs.

:func:`simulate_batch` runs the loop :func:`~ncsftc_control.create_ncs_iosystem`
builds (plant, network, learning observer, FTC law, reference, fault,
disturbance and noise), in sampled time, for many runs at once.  Each run
``r`` of a batch with base seed ``S`` uses the scenario seed ``S + r`` (the
disturbance phases and the noise) and, with a packet channel, the channel
realisation ``(S, r)`` (:func:`run_seeds`).  It repeats the arithmetic of
the blocks step by step, so its trajectories equal those of
:func:`simulate_interconnect` (the same run through
:func:`control.input_output_response`) to rounding:

.. math::

    x_{k+1} = \mathrm{RK4}_{dt}(x_k; z_k, f_k, d_k), \quad
    z_{k+1} = \mathcal N(z_k, u_k), \quad
    \hat x_{k+1} = \mathrm{RK4}_{dt}(\hat x_k; u_k, y^m_k, Z_k), \quad
    u_k = -L_2 \hat x_k - L_3 \hat f_k + D (y^m_k - y_{d,k}) + N w_k,

where :math:`\mathcal N` is the mean-value filter or the packet channel.
A run diverges at the first :math:`t_k` with :math:`|x_k| > ` bound (or not
finite), exactly where the plant block raises
:class:`~ncsftc_control.SimulationDivergedError`; it stops there and the
others continue.
"""

import time
from dataclasses import dataclass, field

import numpy as np

from ._integrate import exp_filter_coefficients
from ._validation import as_scalar, multiple_of, reject_kwargs
from .closedloop import _is_default_sine, create_ncs_iosystem, default_gains
from .design import LoopGains, default_exosystem
from .errors import SimulationDivergedError
from .faults import SCENARIOS, _as_profiles, fault_change_times, scenario_exogenous
from .model import check_model
from .network import FilterSpec, NetworkSpec
from .reference import create_reference_iosystem
from .robot import single_link_robot
from .simulation import compute_metrics, signal_block, simulate, time_vector

__all__ = ['simulate_batch', 'simulate_interconnect', 'BatchResult',
           'run_seeds', 'SIGNALS']

#: Signals a batch can store, each of shape (runs, signals, samples).
SIGNALS = ('y', 'yd', 'f', 'fhat', 'u', 'z')


def run_seeds(seed, run):
    """Seeds of run `run` in a batch with base seed `seed`.

    Parameters
    ----------
    seed, run : int

    Returns
    -------
    scenario_seed : int
        Seed of the disturbance and noise, ``seed + run``.
    channel_seed : tuple of int
        ``(seed, run)``, the packet channel's realisation.
    """
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    run = as_scalar(run, 'run', integer=True, nonnegative=True)
    return seed + run, (seed, run)


def _check_common(model, gains, scenario, network, dt):
    model = single_link_robot() if model is None else model
    check_model(model)
    if scenario not in SCENARIOS:
        raise ValueError(f"scenario must be one of {list(SCENARIOS)}; "
                         f"received {scenario!r}")
    gains = default_gains(model) if gains is None else gains
    if not isinstance(gains, LoopGains):
        raise TypeError(f"gains must be a LoopGains; received "
                        f"{type(gains).__name__}")
    if isinstance(network, str) and network == 'mean':
        network = None
    if network is None:
        network = FilterSpec()
    if not isinstance(network, (NetworkSpec, FilterSpec)):
        raise TypeError("network must be None or 'mean' (the mean-value "
                        "filter), a FilterSpec or a NetworkSpec; received "
                        f"{type(network).__name__}")
    dt = as_scalar(dt, 'dt', positive=True)
    if isinstance(network, NetworkSpec):
        multiple_of(network.h, dt, 'h', 'dt')
    return model, gains, network, dt


def simulate_interconnect(model=None, *, gains=None, scenario='case2-disturbed',
                          seed=0, run=0, network=None, duration=100.0,
                          dt=0.01, compensation=True, divergence_bound=1e6,
                          fault=None):
    """Simulate one run of a batch through :func:`control.interconnect`.

    The reference path of :func:`simulate_batch`: the loop of
    :func:`create_ncs_iosystem` with the run's seeds (:func:`run_seeds`).

    Parameters
    ----------
    model : NCSModel, optional
        Default :func:`single_link_robot`.
    gains : LoopGains, optional
        Default :func:`default_gains`.
    scenario : str, optional
    seed, run : int, optional
        Base seed and run index.
    network : None, 'mean', FilterSpec or NetworkSpec, optional
        The mean-value filter (default: rate ``model.lam``) or a packet
        channel.
    duration, dt : float, optional
    compensation : bool, optional
        False sets ``L3 = 0``.
    divergence_bound : float, optional
    fault : str, FaultProfile or list of FaultProfile, optional
        Overrides the scenario's fault (as in :func:`create_ncs_iosystem`);
        the scenario's disturbance and noise are kept.

    Returns
    -------
    dict
        ``t``, ``y``, ``yd``, ``f``, ``fhat``, ``u``, ``z`` (arrays of shape
        (signals, samples), truncated before the divergence time),
        ``diverged`` and ``diverged_at``.
    """
    model, gains, network, dt = _check_common(model, gains, scenario,
                                              network, dt)
    sseed, (cseed, crun) = run_seeds(seed, run)
    delay = network.iosystem(model, cseed, crun, dt)
    clsys = create_ncs_iosystem(model, gains=gains, scenario=scenario,
                                seed=sseed, dt=dt, compensation=compensation,
                                delay=delay, fault=fault)
    T = time_vector(duration, dt)
    params = {'plant_divergence_bound': float(divergence_bound)}
    try:
        resp = simulate(clsys, T, params=params)
        out = {k: signal_block(resp, k) for k in SIGNALS}
        out.update(t=T, diverged=False, diverged_at=None)
    except SimulationDivergedError as exc:
        t = T[T < exc.time]
        resp = simulate(clsys, t, params=params) if t.size > 1 else None
        out = {k: (signal_block(resp, k) if resp is not None else None)
               for k in SIGNALS}
        out.update(t=t, diverged=True, diverged_at=exc.time)
    return out


@dataclass
class BatchResult:
    """Results of :func:`simulate_batch`.

    Attributes
    ----------
    t : ndarray, shape (N,)
    runs : ndarray of int, shape (R,)
        Run indices.
    seed : int
        Base seed.
    scenario_seeds : ndarray of int, shape (R,)
    diverged : ndarray of bool, shape (R,)
    diverged_at : ndarray, shape (R,)
        Time of divergence (nan if none).
    simulated_s : ndarray, shape (R,)
        Simulated time of each run (diverging runs stop early).
    signals : dict
        Stored signals, name -> ndarray (R, signals, N); samples at and
        after a run's divergence are nan.
    metrics : list of dict
        :func:`~ncsftc_control.simulation.compute_metrics` of each run
        (empty if not requested).
    wall_s : float
        Wall time of the batch.
    """

    t: np.ndarray
    runs: np.ndarray
    seed: int
    scenario_seeds: np.ndarray
    diverged: np.ndarray
    diverged_at: np.ndarray
    simulated_s: np.ndarray
    signals: dict = field(default_factory=dict)
    metrics: list = field(default_factory=list)
    wall_s: float = 0.0

    @property
    def stable_fraction(self):
        """Fraction of runs that did not diverge."""
        return float(np.mean(~self.diverged)) if self.diverged.size else float('nan')

    def __getattr__(self, name):
        signals = self.__dict__.get('signals', {})
        if name in signals:
            return signals[name]
        raise AttributeError(name)


def _batched_g(model):
    """Vectorised ``g``: ``(cols, fn)`` with ``fn(t, X)`` the g-columns `cols`.

    ``X`` has shape (R, n); None if the model has no ``g``.
    """
    if model._g is None:
        return None
    from . import robot
    if model._g is robot._robot_g:
        gam = robot.ROBOT_GAMMA
        return [3], lambda t, X: -gam * np.sin(X[:, 2:3])
    n = model.n
    rng = np.random.default_rng(0)
    Xt = rng.standard_normal((3, n))
    try:
        trial = np.asarray(model._g(0.0, Xt.T), dtype=float)
        ref = np.stack([model.g(0.0, x) for x in Xt], axis=1)
        vectorised = trial.shape == (n, 3) and np.allclose(trial, ref,
                                                           rtol=0, atol=0)
    except Exception:  # noqa: BLE001 - any failure means "not vectorised"
        vectorised = False
    cols = list(range(n))
    if vectorised:
        return cols, lambda t, X: np.asarray(model._g(t, X.T), dtype=float).T
    return cols, lambda t, X: np.stack([model.g(t, x) for x in X])


def simulate_batch(model=None, *, runs=1, seed=0, scenario='case2-disturbed',
                   gains=None, network=None, duration=100.0, dt=0.01,
                   compensation=True, divergence_bound=1e6,
                   store=('y', 'fhat', 'u'), metrics=True, chunk_size=256,
                   progress=None, fault=None, **kwargs):
    r"""Simulate many runs of the standard sampled loop at once.

    Parameters
    ----------
    model : NCSModel, optional
        Default :func:`single_link_robot`.
    runs : int or sequence of int, optional
        Number of runs (indices ``0 .. runs-1``) or the run indices.
    seed : int, optional
        Base seed (see :func:`run_seeds`).
    scenario : str, optional
        One of :data:`~ncsftc_control.SCENARIOS` (default
        ``'case2-disturbed'``).
    gains : LoopGains, optional
        Default :func:`default_gains`.
    network : None, 'mean', FilterSpec or NetworkSpec, optional
        The mean-value filter (default: rate ``model.lam``) or a packet
        channel.
    duration : float, optional
        Length of each run (s).
    dt : float, optional
        Sample time (s), > 0; the learning period and `h` must be multiples.
    compensation : bool, optional
        False sets ``L3 = 0``.
    divergence_bound : float, optional
        State-norm bound of the plant.
    store : sequence of str, optional
        Signals to keep (of :data:`SIGNALS`); () keeps none.
    metrics : bool, optional
        Compute each run's metrics (as :func:`run_scenario` does).
    chunk_size : int, optional
        Runs simulated together (memory ~ 40 kB per run and 10 s).
    progress : callable, optional
        Called with the number of runs finished after each chunk.
    fault : str, FaultProfile or list of FaultProfile, optional
        Overrides the scenario's fault (as in :func:`create_ncs_iosystem`);
        the scenario's disturbance and noise are kept.

    Returns
    -------
    BatchResult

    Examples
    --------
    >>> import ncsftc_control as nc
    >>> from ncsftc_control.batch import simulate_batch
    >>> robot = nc.single_link_robot()
    >>> res = simulate_batch(robot, runs=2, duration=1.0,
    ...                      gains=nc.design_pole_placement(robot))
    >>> res.y.shape
    (2, 2, 101)
    """
    reject_kwargs(kwargs)
    t_start = time.perf_counter()
    model, gains, network, dt = _check_common(model, gains, scenario,
                                              network, dt)
    if isinstance(runs, (int, np.integer)) and not isinstance(runs, bool):
        runs = np.arange(as_scalar(runs, 'runs', integer=True, positive=True))
    else:
        runs = np.asarray(runs)
        if runs.ndim != 1 or runs.size == 0 or runs.dtype.kind not in 'iu' \
                or np.any(runs < 0):
            raise ValueError("runs must be a positive count or a 1-D sequence "
                             f"of run indices >= 0; received {runs!r}")
    seed = as_scalar(seed, 'seed', integer=True, nonnegative=True)
    store = tuple(store)
    for name in store:
        if name not in SIGNALS:
            raise ValueError(f"store must list names of {list(SIGNALS)}; "
                             f"received {name!r}")
    chunk_size = as_scalar(chunk_size, 'chunk_size', integer=True,
                           positive=True)
    bound = as_scalar(divergence_bound, 'divergence_bound', positive=True)
    T = time_vector(duration, dt)
    R = runs.size
    res = BatchResult(t=T, runs=runs, seed=seed,
                      scenario_seeds=seed + runs,
                      diverged=np.zeros(R, dtype=bool),
                      diverged_at=np.full(R, np.nan),
                      simulated_s=np.zeros(R))
    loop = _Loop(model, gains, scenario, network, T, dt, compensation, bound,
                 fault)
    sizes = {'y': model.p, 'yd': model.p, 'f': model.l, 'fhat': model.l,
             'u': model.m, 'z': model.m}
    for name in store:
        res.signals[name] = np.full((R, sizes[name], T.size), np.nan)
    for start in range(0, R, chunk_size):
        sel = slice(start, min(R, start + chunk_size))
        out, kdiv = loop.run(runs[sel], seed, store)
        res.diverged[sel] = kdiv >= 0
        res.diverged_at[sel] = np.where(kdiv >= 0, T[np.maximum(kdiv, 0)],
                                        np.nan)
        res.simulated_s[sel] = np.where(kdiv >= 0, T[np.maximum(kdiv, 0)],
                                        T[-1])
        for name in store:
            res.signals[name][sel] = out[name]
        if metrics:
            changes = loop.change_times
            for j in range(out['y'].shape[0]):
                k = kdiv[j]
                if k >= 0:
                    nk = int(np.sum(T < T[k])) if np.any(T < T[k]) else 2
                else:
                    nk = T.size
                sig = {s: out[s][j][:, :nk] for s in ('y', 'yd', 'f', 'fhat',
                                                      'u')}
                res.metrics.append(compute_metrics(
                    T[:nk], sig['y'], sig['yd'], sig['f'], sig['fhat'],
                    sig['u'], changes, k >= 0))
        if progress is not None:
            progress(sel.stop - sel.start)
    res.wall_s = time.perf_counter() - t_start
    return res


def _fresh(a):
    return np.array(a, dtype=float, order='C', copy=True)


class _Loop:
    """The standard loop's matrices and exogenous signals, ready to batch."""

    def __init__(self, model, gains, scenario, network, T, dt, compensation,
                 bound, fault=None):
        self.model, self.scenario, self.network = model, scenario, network
        self.T, self.dt, self.bound = T, dt, bound
        aug = model.augmented()
        n, m, p, l = model.n, model.m, model.p, model.l
        self.sizes = (n, m, p, l, aug.nbar)
        # Fresh, aligned copies: matrices unpickled on a cluster worker may
        # be unaligned views, and numpy/BLAS kernels then round differently.
        self.A, self.B, self.C, self.E = (_fresh(model.A), _fresh(model.B),
                                          _fresh(model.C), _fresh(model.E))
        self.Ab, self.Bb, self.Cb, self.Eb = (_fresh(aug.A), _fresh(aug.B),
                                              _fresh(aug.C), _fresh(aug.E))
        tau1 = float(gains.tau1)
        self.K1 = _fresh(gains.K1)
        self.K2 = _fresh(gains.K2 * (tau1 / gains.tau1) if np.allclose(
            gains.K1, np.eye(l)) else gains.K2)
        self.Nl = multiple_of(tau1, dt, 'tau1', 'dt')
        self.L = _fresh(gains.L)
        self.L2 = _fresh(gains.L2)
        self.L3 = _fresh(gains.L3) if compensation else np.zeros(
            np.shape(gains.L3))
        self.D = _fresh(gains.D)
        self.Nff = _fresh(gains.feedforward)
        self.Bstar = _fresh(aug.B_pinv)
        self.g = _batched_g(model)
        self.use_g = self.g is not None
        # Reference: the same block the loop uses, evaluated on the grid.
        S, Q = default_exosystem(model, gains.S, gains.Q)
        if _is_default_sine(S, Q):
            ref = create_reference_iosystem()
        else:
            w0 = np.array([0.0, 1.0]) if S.shape == (2, 2) else None
            ref = create_reference_iosystem(S, Q, w0)
        rows = np.array([ref.output(t, [], []) for t in T])
        self.yd = rows[:, :p]
        self.w = rows[:, p:]
        if self.Nff.shape[1] == 0:
            self.w = np.zeros((T.size, 0))
        exo = scenario_exogenous(model, scenario, 0)
        profiles = exo['fault'] if fault is None else _as_profiles(fault,
                                                                     l)
        self.change_times = fault_change_times(profiles)
        self.f = np.array([[float(prof(t)) for prof in profiles] for t in T])
        self.has_d = exo['disturbance'] is not None
        self.has_v = exo['noise'] is not None
        if isinstance(network, FilterSpec):
            self.a, self.b = exp_filter_coefficients(network.rate(model), dt)

    def _exogenous(self, runs, seed):
        T = self.T
        R = runs.size
        n, p = self.model.n, self.model.p
        dist = np.zeros((R, T.size, n)) if self.has_d else None
        noise = np.zeros((R, T.size, p)) if self.has_v else None
        for j, r in enumerate(runs):
            exo = scenario_exogenous(self.model, self.scenario, int(seed + r))
            if self.has_d:
                dd = exo['disturbance']
                s = np.sin(dd.omegas * T[:, None, None] + dd.phases[None]) \
                    @ dd.amplitudes
                dist[j] = s @ dd.Ed.T
            if self.has_v:
                nz = exo['noise']
                k = np.maximum(np.floor(T / nz.period + 1e-9), 0).astype(int)
                noise[j] = nz.samples(k)
        return dist, noise

    def run(self, runs, seed, store=SIGNALS):
        n, m, p, l, nb = self.sizes
        T, dt, bound = self.T, self.dt, self.bound
        Nt, R = T.size, runs.size
        dist, noise = self._exogenous(runs, seed)
        ns = n + nb
        # Plant and observer integrated together: s = [x, xhat],
        # s' = M s + c(held inputs) + [g(x); g(xhat); 0].
        M = np.zeros((ns, ns))
        M[:n, :n] = self.A
        # observer: the B zhat coupling and the innovation L eps_k are held
        # over the step (the sampled learning observer, innovation='held')
        A_z = np.zeros_like(self.Ab)
        A_z[:n, n:] = self.Ab[:n, n:]
        M[n:, n:] = self.Ab - A_z
        Az_T = A_z.T
        M_T = M.T
        C_T, Cb_T = self.C.T, self.Cb.T
        B_T, E_T, Bb_T, Eb_T, L_T = (self.B.T, self.E.T, self.Bb.T,
                                     self.Eb.T, self.L.T)
        K1_T, K2_T = self.K1.T, self.K2.T
        L2_T, L3_T, D_T, N_T = self.L2.T, self.L3.T, self.D.T, self.Nff.T
        Bs_T = self.Bstar.T
        use_g = self.g is not None
        if use_g:
            gcols, gfun = self.g
            gcols = np.asarray(gcols)
            cols_s = np.concatenate([gcols, n + gcols])
        chan = isinstance(self.network, NetworkSpec)
        if chan:
            chans = [self.network.channel(self.model, seed, int(r), dt)
                     for r in runs]
            K, Np = chans[0].K, chans[0].N
            sched = np.stack([c.schedule(Nt + 1) for c in chans])
            buf = np.zeros((R, K, m))
        S = np.zeros((R, ns))
        zst = np.zeros((R, m))
        Zs = np.zeros((R, l))
        Zn = np.zeros((R, l))
        keep_sig = {'y': p, 'fhat': l, 'u': m, 'z': m}
        out = {s: np.full((Nt, R, k), np.nan) for s, k in keep_sig.items()
               if s in store or s in ('y', 'fhat', 'u')}
        kdiv = np.full(R, -1, dtype=np.int64)
        act = np.arange(R)
        full = True
        h2, h6 = dt / 2, dt / 6

        def rhs(t, X, c):
            r = X @ M_T + c
            if use_g:
                r[:, cols_s] += np.concatenate(
                    [gfun(t, X[:, :n]), gfun(t, X[:, n:n + n])], axis=1)
            return r

        for k in range(Nt):
            t = T[k]
            ix = slice(None) if full else act
            x, xh = S[:, :n], S[:, n:]
            y = x @ C_T
            ym = y + noise[ix, k] if self.has_v else y
            u = -(xh @ L2_T) - Zs @ L3_T + (ym - self.yd[k]) @ D_T \
                + self.w[k] @ N_T
            if use_g:
                gx = np.zeros((xh.shape[0], nb))
                gx[:, gcols] = gfun(t, xh[:, :n])
                u = u - gx @ Bs_T
            out['y'][k, ix] = y
            out['fhat'][k, ix] = Zs
            out['u'][k, ix] = u
            if 'z' in out:
                out['z'][k, ix] = zst
            # Divergence check of the plant, before its update.
            nrm = np.sqrt(np.einsum('ij,ij->i', x, x))
            bad = ~(nrm <= bound)
            if bad.any():
                kdiv[act[bad]] = k
                keep = ~bad
                act = act[keep]
                full = False
                S, zst, Zs, Zn = S[keep], zst[keep], Zs[keep], Zn[keep]
                u, ym = u[keep], ym[keep]
                if chan:
                    buf = buf[keep]
                if act.size == 0:
                    break
                ix = act
                xh = S[:, n:]
            # Learning law (uses the pre-update xhat).
            eps = ym - xh @ Cb_T
            if k % self.Nl == 0:
                Zn = Zs @ K1_T + eps @ K2_T
            # Held inputs of the plant (z, f, d) and observer (u, Z, ym).
            c = np.empty((S.shape[0], ns))
            c[:, :n] = zst @ B_T + self.f[k] @ E_T
            if self.has_d:
                c[:, :n] += dist[ix, k]
            c[:, n:] = u @ Bb_T + Zs @ Eb_T + eps @ L_T + xh @ Az_T
            k1 = rhs(t, S, c)
            k2 = rhs(t + h2, S + h2 * k1, c)
            k3 = rhs(t + h2, S + h2 * k2, c)
            k4 = rhs(t + dt, S + dt * k3, c)
            S = S + h6 * (k1 + 2 * k2 + 2 * k3 + k4)
            # Network / delay filter.
            if chan:
                if k % Np == 0:
                    buf[:, (k // Np) % K] = u
                pk = sched[ix, k + 1]
                new = pk >= 0
                if new.any():
                    rows = np.nonzero(new)[0]
                    zst = zst.copy()
                    zst[rows] = buf[rows, pk[rows] % K]
            else:
                zst = self.a * zst + self.b * u
            if (k + 1) % self.Nl == 0:
                Zs = Zn
        res = {s: np.transpose(v, (1, 2, 0)) for s, v in out.items()}
        res['yd'] = np.broadcast_to(self.yd.T, (R,) + self.yd.T.shape)
        res['f'] = np.broadcast_to(self.f.T, (R,) + self.f.T.shape)
        return res, kdiv
