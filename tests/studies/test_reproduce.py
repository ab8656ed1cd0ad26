"""ncsftc reproduce: runs, JSON schema, table, targets, figures, CLI."""
import json
from pathlib import Path

import control as ct
import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.cli import main
from ncsftc_control.design import fault_matching_gain
from ncsftc_control.loop.simulation import simulate, time_vector
from ncsftc_control.robot import PAPER_GAINS
from ncsftc_control.studies.reproduce import (
    CONFIGS,
    FIGURES,
    JSON_KEYS,
    PAPER_DT,
    PAPER_RMS_WINDOWS,
    check_targets,
    markdown_table,
    paper_loop_gains,
    reproduce,
    run_config,
    runs_json,
)

ROOT = Path(__file__).resolve().parents[2]


@pytest.fixture(scope='module')
def short(tmp_path_factory):
    """Every scenario and configuration for 1 s: the JSON schema and the drawing.

    No documented number is determined by a 1-s run; those are tested on
    runs of their documented length below.
    """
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
    ({'scenarios': ['case3']}, r"scenarios\[0\] must be one of .*received 'case3'"),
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


REPRODUCTION = ROOT / 'docs' / 'reproduction.md'


def _doc_row(path, prefix):
    """The line of a markdown file that starts with `prefix`."""
    lines = [ln for ln in path.read_text().splitlines() if ln.startswith(prefix)]
    assert len(lines) >= 1, (path, prefix)
    return lines[0]


@pytest.fixture(scope='module')
def case1_full(tmp_path_factory):
    """Case 1 with and without FTC, 100 s as documented, LMI design: `reproduce` itself."""
    out = tmp_path_factory.mktemp('case1')
    res = reproduce(out, duration=100.0, scenarios=['case1'],
                    configs=['ftc', 'noftc'], jobs=1, progress=False)
    return out, res


def test_case1_rows_and_targets_are_the_documented_ones(case1_full):
    """The documented table rows and targets of Case 1 against a 100-s run.

    The expected values are the code's own: this run of ``reproduce``,
    formatted by its own table. The documentation (docs/reproduction.md; the
    README's results are checked against that page by tests/test_docs.py)
    must read exactly as the run's rows, targets and summary numbers.
    """
    path = REPRODUCTION
    out, res = case1_full
    table = res['table'].splitlines()
    for config in ('ftc', 'noftc'):
        prefix = f'| case1 | {config} |'
        ours = next(ln for ln in table if ln.startswith(prefix)).split('|')
        theirs = _doc_row(path, prefix).split('|')
        # column 4, the final error, is at round-off (1e-16) in both: its
        # digits are not a result; every other column reads as computed
        assert float(ours[4]) < 1e-14 and float(theirs[4]) < 1e-14
        assert theirs[:4] + theirs[5:] == ours[:4] + ours[5:]
    md = (out / 'results.md').read_text()
    assert res['table'] in md and res['targets_table'] in md
    met = {tg['target']: tg for tg in res['targets']}
    for target in ('case1: fault estimate settles within 3 s after each change',
                   'case1: final abs error of fhat < 1e-3',
                   'case1: RMS of Y1 - Yd1 over 60-100 s < 0.05',
                   'case1: RMS of Y1 at least 10x smaller than noftc'):
        assert met[target]['met'] is True
        doc_row = _doc_row(path, f'| {target} |')
        if 'final abs error' in target:      # round-off digits (see above)
            assert float(met[target]['measured']) < 1e-14
            assert float(doc_row.split('|')[2]) < 1e-14 and doc_row.endswith('| yes |')
        else:
            assert doc_row == f"| {target} | {met[target]['measured']} | yes |"
    # the numbers the page's summary table ("In short") quotes, from this run
    ftc, noftc = res['runs']
    summary = _doc_row(path, '| Fig. 1: Case 1 fault estimate |')
    s0, s1 = ftc['fault_est_settle_s']
    assert f'| settles in {s0:.2f} s / {s1:.2f} s, final error at round-off' in summary
    assert ftc['fault_est_final_abs_err'] < 1e-14          # "at round-off"
    ratio = noftc['track_rms_60_100'][0] / ftc['track_rms_60_100'][0]
    assert f'noftc/ftc = {ratio:.3g} |' in _doc_row(
        path, '| case1: RMS of Y1 at least 10x smaller than noftc |')
    assert f'{ratio:.0f}x worse than `ftc`' in _doc_row(path, '| Figs. 8-9: without FTC |')


def test_case1_metrics_recomputed_from_trajectories(case1_full):
    """The JSON metrics against numpy on the returned trajectories.

    Continuous runs are sampled at the stored step, so the trajectories are the
    samples the metrics were computed on: RMS over the paper's windows, the
    mean |fhat - f| over the last 5 s, the peak |u| and the settling time by
    hand (first sample after the last one outside the 5 % band).
    """
    _, res = case1_full
    for r, run in zip(res['results'], res['runs'], strict=True):
        t = r.t
        for (t0, t1), key in ((PAPER_RMS_WINDOWS[0], 'track_rms_60_100'),
                              (PAPER_RMS_WINDOWS[1], 'track_rms_5_20')):
            sel = (t >= t0) & (t <= t1)
            rms = np.sqrt(np.mean((r.y[:, sel] - r.yd[:, sel]) ** 2, axis=1))
            np.testing.assert_allclose(run[key], rms, rtol=1e-12)
        last = t >= 95.0
        np.testing.assert_allclose(run['fault_est_final_abs_err'],
                                   np.mean(np.abs(r.fhat[0, last] - r.f[0, last])),
                                   rtol=0, atol=1e-18)
        assert run['peak_u'] == np.max(np.abs(r.u))
        for k, (tc, size, nxt) in enumerate(((20.0, 0.5, 50.0), (50.0, 1.0, np.inf))):
            sel = (t >= tc) & (t < nxt)
            err = np.abs(r.fhat[0, sel] - r.f[0, sel])
            bad = np.flatnonzero(err > 0.05 * size)
            assert run['fault_est_settle_s'][k] == pytest.approx(
                t[sel][bad[-1] + 1] - tc, abs=1e-12)


def test_case2_final_error_target():
    """Case 2's documented row and final-error target against a 100-s run.

    Expected: the code's own row and target (``run_config`` formatted by
    ``markdown_table`` and ``check_targets``); docs/reproduction.md must read
    exactly as they do.
    """
    r = run_config('case2', 'ftc')
    run = runs_json([r])['runs'][0]
    prefix = '| case2 | ftc |'
    assert _doc_row(REPRODUCTION, prefix) == markdown_table([run]).splitlines()[2]
    tg = {t['target']: t for t in check_targets([run])}
    target = 'case2: final abs error of fhat < 1e-2'
    assert tg[target]['met'] is True
    assert (_doc_row(REPRODUCTION, f'| {target} |')
            == f"| {target} | {tg[target]['measured']} | yes |")


def test_cli_reproduce_nofault_target(tmp_path, capsys):
    """The CLI on the run that determines the no-fault target: 20 s covers 5-20 s.

    Expected: the target row and the RMS of the CLI's own run (the RMS over
    5-20 s of a 20-s run is that of the documented 100-s run: the loop is
    causal and the window ends at 20 s); docs/reproduction.md's target row
    "nofault: RMS of Y1 - Yd1 over 5-20 s < 0.05" and the 5-20 s columns of its
    nofault/ftc row must read as computed, and the target is met.
    """
    out = tmp_path / 'o'
    rc = main(['reproduce', '--out', str(out), '--json', str(tmp_path / 'r.json'),
               '--duration', '20', '--scenarios', 'nofault', '--configs', 'ftc',
               '--jobs', '1', '--no-progress'])
    assert rc == 0
    doc = json.loads((tmp_path / 'r.json').read_text())
    assert [(r['scenario'], r['config']) for r in doc['runs']] == [('nofault', 'ftc')]
    assert tuple(doc['runs'][0]) == JSON_KEYS
    text = capsys.readouterr().out
    target = 'nofault: RMS of Y1 - Yd1 over 5-20 s < 0.05'
    ours = next(ln for ln in text.splitlines() if ln.startswith(f'| {target} |'))
    assert ours.endswith('| yes |')
    assert _doc_row(REPRODUCTION, f'| {target} |') == ours
    rms = doc['runs'][0]['track_rms_5_20']
    assert ours == f'| {target} | {rms[0]:.3g} | yes |'
    # the RMS columns 5-20 s of the documented nofault/ftc row
    documented = _doc_row(REPRODUCTION, '| nofault | ftc |').split('|')
    assert [documented[7].strip(), documented[8].strip()] == [f"{v:.3g}" for v in rms]
    assert (out / 'fig04.png').exists() and not (out / 'fig06.png').exists()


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


def test_finite_or_none_is_json_safe():
    """The one JSON sanitiser (reproduce, the CLI and the diagnosis report use it)."""
    from ncsftc_control._validation import finite_or_none
    data = {'a': [1.0, np.nan, np.int64(3), True, np.bool_(False), 'x', None, -np.inf],
            'b': np.array([[1.5, np.inf]]), 'c': (np.float32(2.0),)}
    out = finite_or_none(data)
    assert out == {'a': [1.0, None, 3, True, False, 'x', None, None],
                   'b': [[1.5, None]], 'c': [2.0]}
    assert json.loads(json.dumps(out, allow_nan=False)) == out
    assert type(out['a'][2]) is int and type(out['c'][0]) is float
