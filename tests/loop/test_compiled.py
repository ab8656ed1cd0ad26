"""The compiled engine against the numpy engine, loop by loop.

Reference: ``simulate_batch(..., engine='numpy')``, which steps every block's
own numpy functions (itself checked against python-control's stepping of the
same interconnection in test_batch*.py).  The compiled kernel is generated from
the blocks' declarations and never calls those functions, so the two agree
only if each declaration computes what its block computes; they may differ by
the rounding of the products (the kernel sums the literal terms of a matrix
row in order, BLAS in its own): every signal and metric must agree to 1e-12
relative to its peak, divergence steps exactly.

Models are the robot and seeded random Lipschitz plants (the helpers of
test_batch_general.py).  The number of distinct kernels (each compiled once)
is kept small: each loop below is one kernel, reused where the only
difference is a kernel argument (the runs, the divergence bound, the
channel's schedule).
"""

import os
import pathlib
import warnings

import control as ct
import numpy as np
import pytest
from test_batch_general import faults, random_gains, random_model

import ncsftc_control as nc
from ncsftc_control._batching import lincomb, lit
from ncsftc_control.blocks.actuator import ActuatorLimits, LockInPlace, LossOfEffectiveness
from ncsftc_control.blocks.controllers import create_pi_ftc_iosystem
from ncsftc_control.blocks.observers import create_adaptive_observer_iosystem
from ncsftc_control.loop.batch import mark_batched, mark_compiled, simulate_batch
from ncsftc_control.loop.compiled import CompiledFallbackWarning
from ncsftc_control.loop.metrics import flatten_metrics
from ncsftc_control.network import BernoulliLoss, Erlang, Exponential, NetworkSpec
from ncsftc_control.network.delaymodels import create_delay_model_iosystem

numba = pytest.importorskip('numba')

DT = 0.01
SIG = ('y', 'yd', 'f', 'fhat', 'u', 'z')
TOL = 1e-12


@pytest.fixture(autouse=True, scope='module')
def kernel_cache(tmp_path_factory):
    # a fresh cache: every kernel of this module is compiled here once
    mp = pytest.MonkeyPatch()
    mp.setenv('NCSFTC_CACHE_DIR', str(tmp_path_factory.mktemp('kernels')))
    yield
    mp.undo()


def rel(a, b):
    scale = np.nanmax(np.abs(b)) if np.any(np.isfinite(b)) else 1.0
    return np.nanmax(np.abs(a - b)) / max(scale, 1e-300) if np.any(np.isfinite(b)) else 0.0


def compare(model, gains, runs, **kw):
    """Both engines on the same loop; assert they agree; return the compiled result."""
    kw.setdefault('store', SIG)
    ref = simulate_batch(model, runs=runs, gains=gains, **kw)
    with warnings.catch_warnings():
        warnings.simplefilter('error', CompiledFallbackWarning)
        got = simulate_batch(model, runs=runs, gains=gains, engine='compiled', **kw)
    assert got.engine == 'compiled' and ref.engine == 'numpy'
    np.testing.assert_array_equal(got.diverged, ref.diverged)
    np.testing.assert_array_equal(got.diverged_at, ref.diverged_at)
    np.testing.assert_allclose(got.diverged_norm, ref.diverged_norm, rtol=TOL)
    for s in kw['store']:
        a, b = got.signals[s], ref.signals[s]
        np.testing.assert_array_equal(np.isnan(a), np.isnan(b))
        assert rel(a, b) <= TOL, s
    if ref.metrics:
        fa = [flatten_metrics(m) for m in got.metrics]
        fb = [flatten_metrics(m) for m in ref.metrics]
        for key in fb[0]:
            va = np.array([m[key] for m in fa], dtype=float)
            vb = np.array([m[key] for m in fb], dtype=float)
            np.testing.assert_array_equal(np.isnan(va), np.isnan(vb))
            assert rel(va, vb) <= TOL, key
        np.testing.assert_array_equal(got.tracking, ref.tracking)
    if ref.bands is not None:
        for key in ('track_err', 'fhat'):
            assert rel(got.bands[key], ref.bands[key]) <= TOL
    return got, ref


def test_literals_and_sums_are_exact():
    # lit: the shortest round-trip repr (Python's float repr), so eval gives
    # back the same double; lincomb: the terms of the row in order, zeros skipped
    rng = np.random.default_rng(0)
    for v in np.concatenate([rng.standard_normal(50) * 10.0 ** rng.integers(-12, 12, 50),
                             [0.0, -0.0, 1e-320, np.inf, -np.inf]]):
        assert eval(lit(v), {'INF': np.inf}) == v
    coefs, x = [0.0, 1.0, -1.0, 2.5, -0.3], rng.standard_normal(5)
    expr = lincomb(coefs, [f'x[{i}]' for i in range(5)])
    assert expr == 'x[1] - x[2] + 2.5*x[3] - 0.3*x[4]'
    assert eval(expr, {'x': x}) == x[1] - x[2] + 2.5 * x[3] + (-0.3) * x[4]
    assert lincomb([0.0, 0.0], ['a', 'b']) == '0.0'


def test_robot_default_loop(robot, pp_gains):
    # the paper's loop: mean-value filter, learning observer, FTC law,
    # case 2 with disturbance and noise; metrics, tracking and bands too
    got, _ = compare(robot, pp_gains, [0, 1, 4], duration=30.0, bands=10)
    assert got.compile_s > 0
    assert np.ptp(got.signals['fhat']) > 0.4     # the fault is estimated
    again = simulate_batch(robot, runs=[2], gains=pp_gains, duration=1.0,
                           engine='compiled', store=SIG)
    assert again.compile_s == 0.0                # the kernel is loaded once
    # its source and numba's cache are in NCSFTC_CACHE_DIR
    folder = pathlib.Path(os.environ['NCSFTC_CACHE_DIR']) / 'kernels'
    assert list(folder.glob('k_*.py')) and list(folder.rglob('*.nbi'))


def test_divergence_time_and_norm(robot, pp_gains):
    # the same kernel with a bound the runs reach: they stop at the step the
    # numpy engine (and the plant block) reports, with the same norm
    got, _ = compare(robot, pp_gains, [0, 1, 2], duration=3.0,
                     divergence_bound=0.5, metrics=False)
    assert got.diverged.all()
    got, _ = compare(robot, pp_gains, [0, 1], duration=3.0,
                     divergence_bound=1.0, metrics=False)
    assert got.diverged.any()


@pytest.mark.parametrize('size', [(2, 1, 1, 1), (4, 2, 2, 1), (5, 2, 3, 2)])
def test_random_plants(size):
    model = random_model(*size, seed=sum(size))
    gains = random_gains(model, sum(size))
    got, _ = compare(model, gains, [0, 3], duration=2.0, fault=faults(model.l),
                     scenario='case2-disturbed')
    assert not got.diverged.any()


@pytest.mark.filterwarnings('ignore::numba.NumbaPerformanceWarning')
def test_numba_g_given_by_the_user():
    # a model whose g is a numba function already: used as given
    base = random_model(3, 1, 2, 1, seed=8)
    G, H = np.linalg.qr(np.random.default_rng(1).standard_normal((3, 3)))[0], np.eye(3)

    @numba.njit
    def g(t, x):
        return 0.2 * (G @ np.sin(H @ x))
    model = nc.NCSModel(base.A, base.B, base.C, base.E, g=g, gamma=0.2, lam=2.0)
    compare(model, random_gains(model, 8), [0, 1], duration=2.0,
            fault=faults(1), metrics=False)


def test_packet_channel_with_loss_both_protocols(robot, pp_gains):
    # one kernel: the protocol only changes the channel's schedule (an argument)
    for protocol in ('newest', 'last'):
        spec = NetworkSpec(Exponential(2.0), loss=BernoulliLoss(0.2), h=0.02,
                           protocol=protocol)
        compare(robot, pp_gains, [0, 1, 5], duration=5.0, network=spec,
                metrics=False)


def test_adaptive_observer_and_pi_law(robot, pp_gains):
    # the baseline's blocks: the adaptive fault estimator and the PI law
    rng = np.random.default_rng(1)
    aobs = create_adaptive_observer_iosystem(robot, pp_gains.L, np.eye(1),
                                             0.1 * rng.standard_normal((1, 2)),
                                             2.0, dt=DT)
    pi = create_pi_ftc_iosystem(robot, pp_gains.L2, 0.1 * rng.standard_normal((1, 1)),
                                pp_gains.L3, feedforward=pp_gains.feedforward,
                                tracked=(0,), dt=DT)
    got, _ = compare(robot, pp_gains, [0, 2], duration=3.0, observer=aobs,
                     controller=pi, fault=faults(1), metrics=False)
    assert np.ptp(got.signals['fhat']) > 0


def test_erlang_delay_model_and_continuous_innovation(robot, pp_gains):
    # a python-control StateSpace block (compiled from its own matrices) and
    # the learning observer whose innovation evolves inside the RK4 step
    delay = create_delay_model_iosystem(robot, Erlang(3, mean=0.5), dt=DT)
    obs = nc.create_learning_observer_iosystem(
        robot, pp_gains.L, pp_gains.K1, pp_gains.K2, pp_gains.tau1, dt=DT,
        innovation='continuous')
    compare(robot, pp_gains, [0, 1], duration=3.0, delay=delay, observer=obs,
            metrics=False)


def test_actuator_limits_and_faults(robot, pp_gains):
    # magnitude and rate limits, a loss of effectiveness then a lock in place,
    # and the observer given the applied command
    lim = ActuatorLimits(1, umax=0.8, rate=4.0)
    plant = nc.create_plant_iosystem(
        robot, dt=DT, limits=lim, disturbance=True, noise=True,
        actuator_faults=[LossOfEffectiveness(0, 1.0, 0.4), LockInPlace(0, 2.5)])
    obs = nc.create_learning_observer_iosystem(
        robot, pp_gains.L, pp_gains.K1, pp_gains.K2, pp_gains.tau1, dt=DT,
        applied_input=True)
    got, _ = compare(robot, pp_gains, [0, 1], duration=4.0, plant=plant,
                     observer=obs, metrics=False)
    assert np.nanmax(np.abs(got.signals['u'])) > 0.8   # the limit is reached


def test_block_without_compiled_form_falls_back_with_one_warning(robot, pp_gains):
    # a user's ct.nlsys controller: the numpy engine runs, after one warning
    # that names the block; its results are the numpy engine's own
    law = ct.nlsys(None, lambda t, x, u, params: -pp_gains.L2 @ u[:5],
                   inputs=[f'xhat[{i}]' for i in range(5)], outputs=['u[0]'],
                   name='mylaw', dt=None)
    kw = dict(runs=[0, 1], gains=pp_gains, duration=1.0, controller=law,
              chunk_size=1, metrics=False)
    with pytest.warns(CompiledFallbackWarning, match="block 'mylaw'") as rec:
        got = simulate_batch(robot, engine='compiled', **kw)
    assert len([w for w in rec if w.category is CompiledFallbackWarning]) == 1
    assert got.engine == 'numpy'
    ref = simulate_batch(robot, **kw)
    np.testing.assert_array_equal(got.signals['y'], ref.signals['y'])
    # the same block declaring its compiled form (docs/compiled.md): compiled
    mark_batched(law, feedthrough=range(5))
    mark_compiled(law, lambda cx, params: cx.set_outputs(cx.lin(-pp_gains.L2, cx.u)))
    compare(robot, pp_gains, [0, 1], duration=1.0, controller=law, metrics=False)


def test_g_that_numba_cannot_compile_falls_back(robot, pp_gains):
    table = {'gain': -0.333}

    def g(t, x):              # a dict lookup: not numba-compilable
        out = np.zeros_like(x)
        out[3] = table['gain'] * np.sin(x[2])
        return out
    model = nc.NCSModel(robot.A, robot.B, robot.C, robot.E, g=g, gamma=0.333)
    with pytest.warns(CompiledFallbackWarning, match='does not compile with numba'):
        got = simulate_batch(model, runs=1, gains=pp_gains, duration=0.5,
                             engine='compiled', metrics=False)
    assert got.engine == 'numpy'


def hide_numba(monkeypatch):
    """Make ``import numba`` fail, as on a machine without the extra."""
    import builtins
    real = builtins.__import__

    def no_numba(name, *args, **kwargs):
        if name == 'numba' or name.startswith('numba.'):
            raise ImportError("No module named 'numba'")
        return real(name, *args, **kwargs)
    monkeypatch.setattr(builtins, '__import__', no_numba)


def test_without_numba_the_error_names_the_extra(robot, pp_gains, monkeypatch):
    hide_numba(monkeypatch)
    with pytest.raises(ImportError, match=r'ncsftc_control\[fast\]'):
        simulate_batch(robot, runs=1, gains=pp_gains, duration=0.1,
                       engine='compiled')


def test_bad_engine(robot, pp_gains):
    with pytest.raises(ValueError, match=r"engine must be one of \['numpy', "
                                         r"'compiled'\]; received 'fast'"):
        simulate_batch(robot, runs=1, gains=pp_gains, duration=0.1, engine='fast')


# ---------------------------------------------------------------- nc.simulate

def _diverged(clsys, T, engine, bound):
    with pytest.raises(nc.SimulationDivergedError) as info:
        nc.simulate(clsys, T, params={'plant_divergence_bound': bound}, engine=engine)
    return info.value


def test_simulate_continuous_compiled_right_hand_side(robot, pp_gains):
    # Case 1 in continuous time: the same pieces, solver and tolerances as
    # engine='fast'; the right-hand sides differ by rounding only, which the
    # adaptive step control may carry to about 1e-11 of the peak (the
    # solver's own error is rtol = 1e-7), so 1e-10 relative
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains, scenario='case1')
    T = np.arange(0, 30.0 + 1e-9, 0.01)
    ref = nc.simulate(clsys, T)
    got = nc.simulate(clsys, T, engine='compiled')
    assert rel(got.outputs, ref.outputs) <= 1e-10
    assert rel(got.states, ref.states) <= 1e-10
    # the plant's divergence test at every evaluation, as the plant block's
    a = _diverged(clsys, T[:301], 'fast', 1.0)
    b = _diverged(clsys, T[:301], 'compiled', 1.0)
    assert b.time == pytest.approx(a.time, rel=1e-9)
    assert b.response.outputs.shape == a.response.outputs.shape


def test_simulate_sampled_compiled_step(robot, pp_gains):
    # a sampled loop is stepped by the batched kernel with one run: equal to
    # engine='fast' (python-control's stepping) to rounding
    clsys = nc.create_ncs_iosystem(robot, gains=pp_gains, scenario='case2-disturbed',
                                   dt=DT)
    T = np.arange(0, 10.0 + 1e-9, DT)
    ref = nc.simulate(clsys, T)
    got = nc.simulate(clsys, T, engine='compiled')
    assert rel(got.outputs, ref.outputs) <= TOL
    a = _diverged(clsys, T, 'fast', 1.0)
    b = _diverged(clsys, T, 'compiled', 1.0)
    assert b.time == a.time and b.norm == pytest.approx(a.norm, rel=TOL)
    assert b.response.outputs.shape == a.response.outputs.shape
    assert rel(b.response.outputs, a.response.outputs) <= TOL


# ---------------------------------------------------------------- command line

def test_cli_engine_compiled(tmp_path, monkeypatch):
    # simulate --engine compiled equals --engine batch; montecarlo --engine
    # compiled equals the numpy engine's per-run metrics
    import json

    from ncsftc_control.cli import main
    out = {}
    for engine in ('batch', 'compiled'):
        npz = tmp_path / f'{engine}.npz'
        rc = main(['simulate', '--scenario', 'case2-disturbed', '--duration', '2',
                   '--dt', '0.01', '--engine', engine, '--npz', str(npz)])
        assert rc == 0
        out[engine] = np.load(npz)
    for key in ('y', 'fhat', 'u'):
        assert rel(out['compiled'][key], out['batch'][key]) <= TOL
    rows = {}
    for engine in ('numpy', 'compiled'):
        js = tmp_path / f'mc_{engine}.json'
        assert main(['montecarlo', '--runs', '3', '--duration', '2', '--workers', '1',
                     '--no-progress', '--engine', engine, '--json', str(js)]) == 0
        rows[engine] = json.loads(js.read_text())['per_run']
    for a, b in zip(rows['compiled'], rows['numpy'], strict=True):
        for key, value in b.items():
            if isinstance(value, float) and np.isfinite(value):
                assert abs(a[key] - value) <= TOL * max(abs(value), 1.0), key
    # without numba the command line refuses before any work (exit status 2)
    hide_numba(monkeypatch)
    js = tmp_path / 'none.json'
    assert main(['montecarlo', '--runs', '2', '--duration', '1', '--engine', 'compiled',
                 '--json', str(js)]) == 2
    assert not js.exists()


def test_diagnosis_study_passes_the_engine(robot, pp_gains, monkeypatch):
    # every chunk of the study runs simulate_batch with the engine asked for
    # (recorded here; the runs themselves use the numpy engine, so that this
    # test compiles nothing)
    import ncsftc_control.diagnosis.runs as runs_mod
    seen, real = [], runs_mod.simulate_batch

    def spy(*args, engine='numpy', **kw):
        seen.append(engine)
        return real(*args, **kw)
    monkeypatch.setattr(runs_mod, 'simulate_batch', spy)
    nc.diagnosis.diagnosis_study(robot, threshold=1.0, gains=pp_gains, runs=2,
                                 faulty_runs=1, duration=2.0, onset=1.0, window=0.5,
                                 engine='compiled')
    assert seen and set(seen) == {'compiled'}
    with pytest.raises(ValueError, match="engine must be one of"):
        nc.diagnosis.diagnosis_study(robot, threshold=1.0, gains=pp_gains, runs=2,
                                     engine='gpu')


def test_calibration_and_diagnose_pass_the_engine(robot, pp_gains, monkeypatch, tmp_path):
    # calibrate_threshold and `ncsftc diagnose --engine compiled` run every
    # chunk with the engine asked for (recorded; the runs use numpy, so that
    # this test compiles nothing); numpy is the default
    import ncsftc_control.diagnosis.runs as runs_mod
    from ncsftc_control.cli import main
    from ncsftc_control.diagnosis.calibration import calibrate_threshold
    seen, real = [], runs_mod.simulate_batch

    def spy(*args, engine='numpy', **kw):
        seen.append(engine)
        return real(*args, **kw)
    monkeypatch.setattr(runs_mod, 'simulate_batch', spy)
    calibrate_threshold(robot, gains=pp_gains, runs=2, duration=2.0, engine='compiled',
                        bootstrap=10)
    assert seen and set(seen) == {'compiled'}
    seen.clear()
    calibrate_threshold(robot, gains=pp_gains, runs=2, duration=2.0, bootstrap=10)
    assert seen and set(seen) == {'numpy'}
    seen.clear()
    js = tmp_path / 'diag.json'
    assert main(['diagnose', '--runs', '2', '--duration', '3', '--window', '1',
                 '--engine', 'compiled', '--json', str(js)]) == 0
    assert seen and set(seen) == {'compiled'}
