"""ncsftc reproduce: runs, JSON schema, table, targets, figures, CLI."""
import json

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.cli import main
from ncsftc_control.design import fault_matching_gain
from ncsftc_control.reproduce import (
    CONFIGS,
    FIGURES,
    JSON_KEYS,
    PAPER_DT,
    check_targets,
    markdown_table,
    paper_loop_gains,
    reproduce,
    run_config,
)
from ncsftc_control.robot import PAPER_GAINS
from ncsftc_control.simulation import simulate, time_vector


@pytest.fixture(scope='module')
def short(tmp_path_factory):
    out = tmp_path_factory.mktemp('repro')
    res = reproduce(out, out / 'runs.json', duration=1.0,
                    design='pole placement', jobs=1, progress=False)
    return out, res


def test_json_schema(short):
    out, res = short
    doc = json.loads((out / 'runs.json').read_text())
    assert list(doc) == ['runs']
    assert len(doc['runs']) == 16
    pairs = {(r['scenario'], r['config']) for r in doc['runs']}
    assert {c for _, c in pairs} == set(CONFIGS)
    for run in doc['runs']:
        assert tuple(run) == JSON_KEYS
        # the fault changes at 20 s and 50 s lie beyond a 1 s run: null
        expected = 0 if run['scenario'] == 'nofault' else 2
        assert run['fault_est_settle_s'] == [None] * expected
        assert len(run['track_rms_60_100']) == 2
        assert len(run['track_rms_5_20']) == 2
        assert run['track_rms_60_100'] == [None, None]
        assert isinstance(run['diverged'], bool)
        assert run['peak_u'] > 0


def test_figures_and_table(short):
    out, res = short
    for name in FIGURES:
        assert (out / name).stat().st_size > 1000, name
    assert len(res['figures']) == len(FIGURES) == 13
    md = (out / 'results.md').read_text()
    assert res['table'] in md
    assert md.count('| case1 |') == 4
    assert res['table'] == markdown_table(res['runs'])


def test_table_numbers_match_json(short):
    _, res = short
    run = next(r for r in res['runs'] if r['config'] == 'paper-gains'
               and r['scenario'] == 'case1')
    row = next(line for line in res['table'].splitlines()
               if line.startswith('| case1 | paper-gains |'))
    assert f"{run['fault_est_final_abs_err']:.2e}" in row
    assert f"{run['peak_u']:.3g}" in row


def test_metrics_against_trajectories(short):
    """Recompute final error and peak u from the stored trajectories."""
    _, res = short
    for r in res['results']:
        last = r.t >= r.t[-1] - 5.0
        np.testing.assert_allclose(
            r.metrics['fault_est_final_abs_err'],
            np.mean(np.abs(r.fhat[0, last] - r.f[0, last])), rtol=0.05,
            atol=1e-12)
        assert r.metrics['peak_u'] >= np.max(np.abs(r.u)) - 1e-12


def test_paper_gains_interpretation():
    g = paper_loop_gains()
    for key, attr in (('L1', 'L'), ('K1', 'K1'), ('K2', 'K2'), ('L2', 'L2'),
                      ('L3', 'L3')):
        np.testing.assert_array_equal(getattr(g, attr),
                                      PAPER_GAINS[key]['value'])
    assert g.tau1 == 0.01
    np.testing.assert_array_equal(g.D, np.zeros((1, 2)))


def test_paper_gains_estimate_stays_near_zero(robot):
    """The audit's claim: with the printed gains Z_ss/f ~ -1e-4 (observer as in reproduce)."""
    pg = paper_loop_gains(robot)
    obs = nc.create_learning_observer_iosystem(robot, pg.L, pg.K1, pg.K2, pg.tau1,
                                               dt=PAPER_DT, innovation='continuous')
    clsys = nc.create_ncs_iosystem(robot, gains=pg, fault=nc.Step(0.2, 0.5), dt=PAPER_DT,
                                   observer=obs)
    T = time_vector(1.2, PAPER_DT)
    resp = simulate(clsys, T)
    fhat = resp.outputs[resp.output_labels.index('fhat[0]')]
    f = resp.outputs[resp.output_labels.index('f[0]')]
    after = T >= 0.7
    assert np.all(f[after] == 0.5)
    # the sampled learning law settles in a few periods (|K1| = 0.48 per
    # 10 ms) to an estimate hundreds of times smaller than the fault
    assert np.max(np.abs(fhat[after])) < 2e-3


def test_check_targets_reports_failures():
    run = {'scenario': 'case1', 'config': 'ftc',
           'fault_est_settle_s': [1.0, None], 'fault_est_final_abs_err': 2e-3,
           'track_rms_60_100': [0.01, 0.02], 'track_rms_5_20': [0.01, 0.02],
           'peak_u': 3.0, 'diverged': False}
    noftc = dict(run, config='noftc', track_rms_60_100=[0.05, 0.1])
    tg = {t['target']: t for t in check_targets([run, noftc])}
    assert tg['case1: fault estimate settles within 3 s after each change'][
        'met'] is False
    assert tg['case1: final abs error of fhat < 1e-3']['met'] is False
    assert tg['case1: RMS of Y1 - Yd1 over 60-100 s < 0.05']['met'] is True
    assert tg['case1: RMS of Y1 at least 10x smaller than noftc']['met'] is False
    assert tg['case2: final abs error of fhat < 1e-2']['met'] is None


@pytest.mark.parametrize('kw, match', [
    ({'scenarios': ['case3']}, r"scenarios must be a subset of .*received 'case3'"),
    ({'configs': ['best']}, r"configs must be a subset of .*received 'best'"),
    ({'duration': -1.0}, r'duration must be > 0; received -1.0'),
    ({'jobs': 0}, r'jobs must be > 0; received 0'),
    ({'colour': 'red'}, 'unrecognized keywords: colour'),
])
def test_reproduce_errors(tmp_path, kw, match):
    exc = TypeError if 'colour' in kw else ValueError
    with pytest.raises(exc, match=match):
        reproduce(tmp_path, **kw)


def test_run_config_errors():
    with pytest.raises(ValueError, match=r"config must be one of .*received 'x'"):
        run_config('case1', 'x')
    with pytest.raises(ValueError, match="design must be 'lmi' or 'pole placement'"):
        run_config('case1', 'ftc', design='guess')


def test_cli_reproduce(tmp_path, capsys):
    out = tmp_path / 'o'
    rc = main(['reproduce', '--out', str(out), '--json', str(tmp_path / 'r.json'),
               '--duration', '1', '--scenarios', 'case1', 'nofault',
               '--configs', 'ftc', 'noftc', '--design', 'pole-placement',
               '--jobs', '1', '--no-progress'])
    assert rc == 0
    doc = json.loads((tmp_path / 'r.json').read_text())
    assert [(r['scenario'], r['config']) for r in doc['runs']] == [
        ('case1', 'ftc'), ('case1', 'noftc'), ('nofault', 'ftc'),
        ('nofault', 'noftc')]
    text = capsys.readouterr().out
    assert '| case1 | ftc |' in text and 'runs in' in text
    assert (out / 'fig06.png').exists() and (out / 'fig08.png').exists()
    assert not (out / 'fig10.png').exists()


def test_printed_L3_over_compensates_the_printed_L2(robot):
    """The DC-matching L3 for the printed L2, against the linear closed loop.

    Independent reference: the closed loop of the linearised augmented model
    (9) under u = -L2 x - L3 f, ``x' = (Abar_lin - Bbar L2) x + (Ebar - Bbar
    L3) f``, built as a ``ct.ss`` with the fault as input; its DC gain from f
    to Y is affine in L3, and the least-squares zero of it is the gain the
    printed L2 needs.  docs/reproduction.md quotes 0.661 and the ratio 2.72.
    """
    aug = robot.augmented()
    L2 = PAPER_GAINS['L2']['value']
    Acl = aug.A_lin - aug.B @ L2

    def dc(L3):
        return ct.ss(Acl, aug.E - aug.B * L3, aug.C, 0).dcgain().ravel()

    g0, g1 = dc(0.0), dc(1.0) - dc(0.0)
    L3_needed = -(g1 @ g0) / (g1 @ g1)
    L3 = fault_matching_gain(robot, L2)
    np.testing.assert_allclose(L3, [[L3_needed]], rtol=1e-10)
    np.testing.assert_allclose(L3, [[0.661]], atol=5e-4)
    # the robot's fault is DC-matchable: the offset vanishes at L3_needed
    np.testing.assert_allclose(dc(L3_needed), 0, atol=1e-12)
    ratio = PAPER_GAINS['L3']['value'][0, 0] / L3[0, 0]
    np.testing.assert_allclose(ratio, 2.72, atol=0.01)
    # the printed L3 leaves a DC offset of -2.66 rad per unit fault on theta_m
    np.testing.assert_allclose(dc(PAPER_GAINS['L3']['value'][0, 0]),
                               [-2.66, 0], atol=5e-3)
