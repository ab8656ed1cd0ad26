"""Memory and time estimates before batches, studies and runs (ncsftc_control._resources)."""

import math
import warnings

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control import _resources
from ncsftc_control.diagnosis.calibration import calibrate_threshold
from ncsftc_control.diagnosis.study import diagnosis_study
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.montecarlo import grid, run_monte_carlo

MiB = 2**20


@pytest.fixture(scope='module')
def robot():
    return nc.single_link_robot()


@pytest.fixture
def small_memory(monkeypatch):
    # pretend 100 MiB are free (the allowance is MEMORY_FRACTION of it)
    monkeypatch.setattr(_resources, 'available_memory', lambda: 100 * MiB)
    return 100 * MiB


def test_array_bytes_is_the_float64_size():
    # reference: numpy's own nbytes of the same arrays
    shapes = [(3, 4), (2, 5, 7)]
    assert _resources.array_bytes(*shapes) == sum(np.zeros(s).nbytes for s in shapes)
    # a size numpy could not allocate is still counted exactly
    assert _resources.array_bytes((10**6, 4, 10001)) == 8 * 4 * 10001 * 10**6


def test_available_memory_reads_meminfo():
    # reference: /proc/meminfo read here independently (Linux only)
    try:
        with open('/proc/meminfo') as fh:
            kb = next(int(line.split()[1]) for line in fh
                      if line.startswith('MemAvailable:'))
    except (OSError, StopIteration):
        pytest.skip('no MemAvailable on this system')
    got = _resources.available_memory()
    # the value moves while tests run; a cgroup limit can only lower it
    assert 0 < got <= kb * 1024 * 1.5


def test_format_bytes():
    assert _resources.format_bytes(512) == '512 B'
    assert _resources.format_bytes(1.5 * 2**30) == '1.5 GiB'


def test_batch_refused_before_allocating(robot, small_memory, monkeypatch):
    # the stored signals alone: runs x (p + l + m) rows x samples x 8 bytes
    def no_alloc(*args, **kwargs):
        raise AssertionError('allocated before the memory check')
    runs, samples = 4000, 1001
    need = runs * (robot.p + robot.l + robot.m) * samples * 8
    assert need > 0.8 * small_memory          # so it must be refused
    monkeypatch.setattr('ncsftc_control.loop.batch.time_vector', no_alloc)
    with pytest.raises(MemoryError, match=r"simulate_batch would need about "
                       r"[\d.]+ MiB of memory with runs=4000, duration=10\.0, "
                       r"dt=0\.01, store=\('y', 'fhat', 'u'\), but 80 MiB is "
                       r"available") as info:
        simulate_batch(robot, runs=runs, duration=10.0)
    # the estimate in the message is at least the stored signals
    est = float(str(info.value).split('about ')[1].split(' MiB')[0]) * MiB
    assert est >= need * (1 - 1e-3)
    # a ValueError too: the command line prints it as one line
    assert isinstance(info.value, ValueError)


def test_issue_sizes_refused_at_once(robot):
    # 1e6 runs of the default 100 s need 1e6 x 4 x 10001 x 8 B = 298 GiB
    # (more than any test machine has)
    with pytest.raises(MemoryError, match=r"runs=1000000"):
        simulate_batch(robot, runs=10**6)
    with pytest.raises(MemoryError, match=r"duration=1000000000000\.0"):
        simulate_batch(robot, duration=1e12)


def test_long_batch_warns_with_estimate(robot, monkeypatch):
    # the estimate is chunks x steps x STEP_SECONDS + runs x steps x RUN_STEP_SECONDS
    calls = []
    monkeypatch.setattr('ncsftc_control.loop.batch.time_vector',
                        lambda *a: calls.append(a) or (_ for _ in ()).throw(
                            RuntimeError('stop')))
    expect = _resources.batch_seconds(1, 10**8 + 1, 256)
    assert math.isclose(expect, (10**8 + 1) * (2.5e-4 + 1e-6))
    with pytest.warns(_resources.LongRunWarning, match=r"simulate_batch with "
                      r"runs=1, duration=1000000\.0.* about 6\.97 h of CPU"):
        with pytest.raises(RuntimeError, match='stop'):
            simulate_batch(robot, duration=1e6)


def test_small_batch_still_runs(robot):
    with warnings.catch_warnings():
        warnings.simplefilter('error', _resources.LongRunWarning)
        res = simulate_batch(robot, runs=3, duration=0.5)
    assert res.y.shape == (3, robot.p, 51)


def test_montecarlo_refused_names_arguments(robot, small_memory):
    cases = grid(model=robot)
    # kept: per run RUN_RECORD_BYTES plus the bands, 20000 runs > 80 MiB
    assert 20000 * _resources.RUN_RECORD_BYTES > 0.8 * small_memory
    with pytest.raises(MemoryError, match=r"run_monte_carlo would need about "
                       r".* with runs=20000 per case \(1 cases\), "
                       r"duration=10\.0, store=\(\), keep_every=10"):
        run_monte_carlo(cases, runs=20000, duration=10.0, progress=False)


def test_montecarlo_halves_default_chunk_to_fit(robot, monkeypatch):
    # what the study keeps fits, one default chunk (512 runs) does not:
    # the chunk is halved until kept + working fits
    from ncsftc_control.loop import _studyplan
    from ncsftc_control.loop.batch import batch_memory
    steps = 1001
    kept = batch_memory(robot, 1000, steps, (), 10, True, 512)[0]
    w512 = sum(batch_memory(robot, 512, steps, (), 10, True, 512))
    w128 = sum(batch_memory(robot, 128, steps, (), 10, True, 128))
    avail = (kept + (w128 + w512) / 2) / _resources.MEMORY_FRACTION
    monkeypatch.setattr(_studyplan, 'available_memory', lambda: avail)
    monkeypatch.setattr(_resources, 'available_memory', lambda: avail)
    monkeypatch.setattr(_studyplan, 'local_jobs', lambda *a: 1)
    chunk = _studyplan.plan_study(grid(model=robot), 1000, 10.0, 0.01, None,
                                  10, None, 1, None)
    assert chunk < 512 and chunk >= 128
    # an explicit chunk_size is never changed: refused instead
    with pytest.raises(MemoryError, match='chunk_size=512'):
        _studyplan.plan_study(grid(model=robot), 1000, 10.0, 0.01, None, 10,
                              512, 1, None)


def test_small_montecarlo_still_runs(robot):
    res = run_monte_carlo(grid(model=robot), runs=2, duration=0.5,
                          progress=False)
    assert len(res.per_run) == 2


def test_diagnosis_refused_names_arguments(robot, small_memory):
    # a chunk holds fhat and five arrays like it: 100 x 1 x 20001 x 8 x 6 B = 92 MiB
    with pytest.raises(MemoryError, match=r"the diagnosis runs would need "
                       r"about .* with runs=200, duration=200\.0, dt=0\.01, "
                       r"chunk_size=100"):
        calibrate_threshold(robot, runs=200, duration=200.0)
    with pytest.raises(MemoryError, match=r"runs=200, duration=200\.0"):
        diagnosis_study(robot, threshold=0.1, runs=200, duration=200.0)


def test_simulate_refuses_horizon_that_does_not_fit(robot):
    # a noise sample every 0.01 s over 1e12 s: 1e14 jumps of 32 B = 2.8 PiB
    clsys = nc.create_ncs_iosystem(robot, scenario='case2-disturbed')
    with pytest.raises(MemoryError, match=r"simulate would need about [\d.]+ "
                       r"PiB of memory with T from 0 to 1e\+12 s \(2 samples, "
                       r"1e\+14 exogenous jumps"):
        nc.simulate(clsys, [0, 1e12])


def test_simulate_refuses_outputs_that_do_not_fit(robot, small_memory):
    # outputs, states and inputs: 3 x rows x samples x 8 B > 80 MiB
    clsys = nc.create_ncs_iosystem(robot)
    T = np.arange(0, 2e4 + 1e-9, 0.01)
    rows = clsys.noutputs + clsys.nstates + clsys.ninputs
    assert 3 * rows * T.size * 8 > 0.8 * small_memory
    with pytest.raises(MemoryError, match=r"T from 0 to 20000 s \(2000001 samples"):
        nc.simulate(clsys, T)


def test_time_vector_refused_before_numpy(robot):
    # 1e14 samples of 8 B (three copies) = 2.1 PiB; numpy would fail inside arange
    with pytest.raises(MemoryError, match=r"time_vector would need about 2\.13 "
                       r"PiB of memory with duration=1000000000000\.0, step=0\.01"):
        nc.run_scenario('case1', model=robot, duration=1e12)


def test_long_continuous_run_warns_with_estimate(robot, monkeypatch):
    # case2-disturbed samples its noise every 0.01 s: 100 s give 10001
    # samples and 10002 pieces, estimated 10001 x 2.5e-4 + 10002 x 1e-2 s
    clsys = nc.create_ncs_iosystem(robot, scenario='case2-disturbed')
    T = np.linspace(0.0, 100.0, 10001)
    expect = _resources.continuous_seconds(10001, 10002)
    assert math.isclose(expect, 10001 * 2.5e-4 + 10002 * 1e-2)

    def stop(*args):
        raise RuntimeError('stop')     # the checks are done: do not run
    monkeypatch.setattr('ncsftc_control.loop.simulation.stiff', stop)
    with pytest.warns(_resources.LongRunWarning, match=r"simulate with T from 0 "
                      r"to 100 s \(10001 samples, 1e\+04 exogenous jumps.* "
                      r"about 1\.71 min of CPU"):
        with pytest.raises(RuntimeError, match='stop'):
            nc.simulate(clsys, T)
