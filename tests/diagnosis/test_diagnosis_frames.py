"""Tests of the tables and summaries of the diagnosis results.

DiagnosisStudy.to_dataframes() and ThresholdResult.to_dataframe() are
checked cell by cell against an independent reference: the study's JSON
(``as_dict()`` written with ``write_json_atomic`` and read back with
``json.load``), and the calibration's own attributes.  The JSON writer
writes a non-finite number as null, and a missing value is null too: a
null is NaN or infinite in the tables (an infinite rate per hour is a
scale at which every run alarms).
"""
import json
import math

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.diagnosis import calibrate_threshold, diagnosis_study
from ncsftc_control.diagnosis.report import write_json_atomic


@pytest.fixture(scope='module')
def study(pp_gains):
    # a small, fast study: 4 fault-free runs of 20 s, 3 faulty runs per case,
    # two fault sizes; the threshold lies inside the fault-free range of
    # |fhat| (test_diagnosis: 0.069-0.072), so the rates are not all 0 or 1
    return diagnosis_study(nc.single_link_robot(), threshold=0.0705,
                           gains=pp_gains, runs=4, seed=3, faulty_runs=3,
                           fault_sizes=(0.3, 0.001), duration=20.0, onset=10.0,
                           window=4.0, roc_scales=[0.5, 1.0, 2.0], chunk_size=4)


@pytest.fixture(scope='module')
def study_json(study, tmp_path_factory):
    path = tmp_path_factory.mktemp('frames') / 'study.json'
    write_json_atomic(path, study.as_dict())
    return json.loads(path.read_text())


def same(cell, ref):
    """A table cell equals its JSON value (null: NaN or infinite in the table)."""
    if ref is None:
        return isinstance(cell, float) and not math.isfinite(cell)
    if isinstance(ref, float) and math.isnan(ref):
        return math.isnan(cell)
    return cell == ref


def test_false_alarm_table_equals_the_json(study, study_json):
    fa = study.to_dataframes()['false_alarms']
    assert list(fa.columns) == ['rate_per_hour', 'ci95_low', 'ci95_high',
                                'alarm_runs', 'runs', 'duration_s']
    assert len(fa) == 1
    row = fa.iloc[0]
    ref = {'rate_per_hour': study_json['false_alarm_rate_per_hour'],
           'ci95_low': study_json['false_alarm_ci95'][0],
           'ci95_high': study_json['false_alarm_ci95'][1],
           'alarm_runs': study_json['false_alarm_runs'],
           'runs': study_json['fault_free_runs'],
           'duration_s': study_json['duration']}
    for col, val in ref.items():
        assert same(row[col], val), col


def test_fault_table_equals_the_json(study, study_json):
    faults = study.to_dataframes()['faults']
    cases = study_json['faults']
    assert len(faults) == len(cases) == 2
    for i, case in enumerate(cases):
        row = faults.iloc[i]
        ci = case['detection_ci95'] or [None, None]
        ref = {'channel': case['channel'], 'size': case['size'],
               'runs': case['runs'],
               'detection_probability': case['detection_probability'],
               'detection_ci95_low': ci[0], 'detection_ci95_high': ci[1],
               'missed_detection_rate': case['missed_detection_rate'],
               'early_alarms': case['early_alarms'],
               'detection_time_p05': case['detection_time_s']['p05'],
               'detection_time_p50': case['detection_time_s']['p50'],
               'detection_time_p95': case['detection_time_s']['p95'],
               'detection_time_mean': case['detection_time_s']['mean'],
               'detection_count': case['detection_time_s']['count'],
               'correct_isolation': case['correct_isolation']}
        assert list(faults.columns) == list(ref)
        for col, val in ref.items():
            assert same(row[col], val), (i, col)
    # the large step is detected, the tiny one is not: the table has both a
    # detection time and an undefined one (NaN where the JSON has null)
    assert faults['detection_count'].iloc[0] > 0
    assert faults['detection_count'].iloc[1] == 0
    assert math.isnan(faults['detection_time_p50'].iloc[1])


def test_confusion_table_equals_the_json(study, study_json):
    conf = study.to_dataframes()['confusion']
    labels = study_json['confusion']['labels']
    assert list(conf.index) == labels['rows'] == ['none', 'f[0]']
    assert list(conf.columns) == labels['columns'] == ['none', 'f[0]', 'ambiguous']
    matrix = study_json['confusion']['matrix']
    for i, row in enumerate(labels['rows']):
        for k, col in enumerate(labels['columns']):
            assert conf.loc[row, col] == matrix[i][k], (row, col)
    # every run is counted once: 4 fault-free, 2 cases x 3 faulty
    assert int(conf.to_numpy().sum()) == 4 + 2 * 3


def test_roc_table_equals_the_json(study, study_json):
    roc = study.to_dataframes()['roc']
    ref = study_json['roc']
    assert list(roc.columns) == ['scale', 'false_alarm_rate_per_hour',
                                 'detection_probability']
    assert len(roc) == len(ref['scale']) == 3
    for col in roc.columns:
        for i, val in enumerate(ref[col]):
            assert same(roc[col].iloc[i], val), (col, i)


def test_study_repr_is_one_short_line(study):
    text = repr(study)
    assert text.startswith('DiagnosisStudy(') and '\n' not in text
    assert len(text) < 300
    # the numbers shown are the study's (describe_value: 6 digits)
    assert f'false_alarm_runs={study.false_alarm_runs}' in text
    assert 'cases=2' in text
    html = study._repr_html_()
    assert html.startswith('<div>') and '<table' in html
    assert 'detection_probability' in html


def test_threshold_table_equals_the_calibration(pp_gains):
    # reference: the ThresholdResult's own attributes (threshold, ci95,
    # method, tail_fit), set by calibrate_threshold
    res = calibrate_threshold(nc.single_link_robot(), gains=pp_gains,
                              far_per_hour=360.0, runs=3, seed=1,
                              duration=10.0, block_s=2.0, bootstrap=3,
                              chunk_size=3)
    tab = res.to_dataframe()
    assert list(tab.columns) == ['residual', 'threshold', 'ci95_low',
                                 'ci95_high', 'method', 'tail_fit']
    assert list(tab['residual']) == ['fhat[0]']
    np.testing.assert_array_equal(tab['threshold'], res.threshold)
    np.testing.assert_array_equal(tab[['ci95_low', 'ci95_high']].to_numpy(), res.ci95)
    assert list(tab['method']) == res.method
    assert [list(t) for t in tab['tail_fit']] == res.tail_fit
    text = repr(res)
    assert text.startswith('ThresholdResult(') and '\n' not in text
    assert f'threshold={res.threshold[0]:.6g}' in text
    assert '<table' in res._repr_html_()
