"""DataFrames and readable results of the loop's studies and the reproduction.

Each frame is checked cell by cell against a reference computed apart from
it: the per-run records of ``rows()``, statistics recomputed here with numpy
from those records, the JSON the code writes (parsed back), and the metric
dicts of a batch.
"""

import json
import math

import numpy as np
import pytest

from ncsftc_control._validation import finite_or_none
from ncsftc_control.loop.batch import simulate_batch
from ncsftc_control.loop.montecarlo import MonteCarloResult, grid, run_monte_carlo
from ncsftc_control.robot import single_link_robot
from ncsftc_control.studies.reproduce import (
    JSON_KEYS,
    check_targets,
    run_config,
    runs_frame,
    runs_json,
    targets_frame,
)

pytestmark = pytest.mark.filterwarnings("ignore:Assumption 4.1:UserWarning")


def _same(a, b):
    """Cell equality with None and NaN both meaning 'no value'."""
    none_a = a is None or (isinstance(a, float) and math.isnan(a))
    none_b = b is None or (isinstance(b, float) and math.isnan(b))
    if none_a or none_b:
        return none_a and none_b
    return a == b


@pytest.fixture(scope='module')
def study():
    # a small seeded study: 2 cases x 3 runs of 4 s, two chunks per case
    model = single_link_robot()
    cases = grid(scenarios=('case1', 'nofault'), model=model)
    return run_monte_carlo(cases, runs=3, seed=7, duration=4.0, progress=False,
                           chunk_size=2)


def test_montecarlo_frame_equals_rows(study):
    df = study.to_dataframe()
    rows = study.rows()                       # the reference: the result's records
    assert len(df) == len(rows) == 2 * 3
    keys = list(dict.fromkeys(k for r in rows for k in r))
    assert list(df.columns) == keys
    for i, row in enumerate(rows):
        for key in keys:
            assert _same(df.iloc[i][key], row.get(key)), (i, key)
    # no run of this study diverges: the column is a float column of NaN
    assert all(r['diverged_at'] is None for r in rows)
    assert df['diverged_at'].dtype == float and df['diverged_at'].isna().all()


def test_montecarlo_summary_frame_equals_the_json_and_numpy(study):
    sf = study.summary_frame()
    assert list(sf.columns) == ['case', 'metric', 'mean', 'p05', 'p50', 'p95', 'count']
    names = study.metric_names() + ['diverged_at']
    assert len(sf) == len(study.cases) * len(names)
    for case in study.cases:
        # reference 1: the summary as the CLI writes it (finite_or_none, JSON)
        doc = json.loads(json.dumps(finite_or_none(study.summary(case.name))))
        # reference 2: the statistics recomputed from the stable rows
        stable = [r for r in study.rows(case.name) if not r['diverged']]
        sub = sf[sf['case'] == case.name].set_index('metric')
        assert list(sub.index) == names
        for name in names:
            for stat in ('mean', 'p05', 'p50', 'p95', 'count'):
                assert _same(float(sub.loc[name, stat]),
                             doc['metrics'][name][stat]), (case.name, name, stat)
            if name == 'diverged_at':
                continue
            x = np.array([r.get(name, np.nan) for r in stable], dtype=float)
            x = x[np.isfinite(x)]
            assert sub.loc[name, 'count'] == x.size
            if x.size:
                assert sub.loc[name, 'mean'] == np.mean(x)
                assert sub.loc[name, 'p50'] == np.percentile(x, 50)


def test_montecarlo_repr_is_short(study):
    text = repr(study)
    assert text.startswith('MonteCarloResult(') and '\n' not in text
    assert 'cases=2' in text and 'runs=3' in text and 'engine=local' in text
    assert len(text) < 200
    html = study._repr_html_()
    assert '<table' in html and 'case1/mean/default' in html


def test_empty_montecarlo_frames():
    # a result without runs: frames with no rows, and still a short repr
    res = MonteCarloResult(cases=[], runs=0, seed=0, per_run=[], bands={})
    assert len(res.to_dataframe()) == 0
    assert len(res.summary_frame()) == 0
    assert repr(res).startswith('MonteCarloResult(cases=0')


def test_batch_frame_equals_metrics():
    model = single_link_robot()
    res = simulate_batch(model, runs=3, seed=2, scenario='case1', duration=3.0)
    df = res.to_dataframe()
    assert len(df) == 3
    for j in range(3):
        # reference: the batch's own arrays and metric dicts, flattened here
        assert df.iloc[j]['run'] == res.runs[j]
        assert df.iloc[j]['seed'] == res.scenario_seeds[j]
        assert bool(df.iloc[j]['diverged']) == bool(res.diverged[j])
        assert _same(float(df.iloc[j]['diverged_at']), float(res.diverged_at[j]))
        assert df.iloc[j]['simulated_s'] == res.simulated_s[j]
        for key, val in res.metrics[j].items():
            if key == 'diverged':
                continue
            if isinstance(val, (list, tuple)):
                for i, v in enumerate(val):
                    assert _same(float(df.iloc[j][f'{key}[{i}]']),
                                 None if v is None else float(v)), (j, key, i)
            else:
                assert _same(float(df.iloc[j][key]),
                             None if val is None else float(val)), (j, key)


@pytest.fixture(scope='module')
def runs_doc(tmp_path_factory):
    # two short configurations of case1; the JSON written as reproduce writes it
    results = [run_config('case1', cf, duration=2.0) for cf in ('ftc', 'noftc')]
    path = tmp_path_factory.mktemp('rep') / 'results.json'
    path.write_text(json.dumps(runs_json(results), indent=2))
    return json.loads(path.read_text())


def test_runs_frame_equals_the_json(runs_doc):
    df = runs_frame(runs_doc)
    runs = runs_doc['runs']                   # the reference: the parsed JSON
    assert len(df) == len(runs) == 2
    for i, run in enumerate(runs):
        for key in JSON_KEYS:
            val = run[key]
            if isinstance(val, list):
                for k, v in enumerate(val):
                    assert _same(float(df.iloc[i][f'{key}[{k}]']), v), (i, key, k)
            elif key in ('scenario', 'config', 'diverged'):
                assert df.iloc[i][key] == val
            else:
                assert _same(float(df.iloc[i][key]), val), (i, key)
    assert len(runs_frame(runs)) == 2         # the list alone works too


def test_targets_frame_equals_check_targets(runs_doc):
    targets = check_targets(runs_doc['runs'])
    df = targets_frame(targets)
    assert list(df.columns) == ['target', 'measured', 'met']
    assert len(df) == len(targets)
    for i, tg in enumerate(targets):         # the reference: check_targets itself
        for key in ('target', 'measured', 'met'):
            assert _same(df.iloc[i][key], tg[key]), (i, key)
