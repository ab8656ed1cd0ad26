"""ncsftc montecarlo --workers / --chunk-size."""

import json
import math
import warnings

import pytest

from ncsftc_control.cli import main


@pytest.fixture(autouse=True)
def _quiet():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        yield


ARGV = ['montecarlo', '--runs', '4', '--duration', '2', '--network', 'mean',
        '--no-progress', '--chunk-size', '2']


@pytest.mark.parametrize('bad', ['0', '-2', 'x', '1.5'])
def test_workers_bad_value_is_a_usage_error(bad, tmp_path, capsys):
    with pytest.raises(SystemExit) as exc:
        main(ARGV + ['--workers', bad, '--json', str(tmp_path / 'o.json')])
    assert exc.value.code == 2
    err = capsys.readouterr().err
    assert '--workers' in err
    assert len(err.strip().splitlines()) <= 2


def test_workers_same_per_run_rows(tmp_path):
    out = {}
    for w in ('1', '2'):
        path = tmp_path / f'w{w}.json'
        assert main(ARGV + ['--workers', w, '--json', str(path)]) == 0
        out[w] = json.loads(path.read_text())
    assert out['1']['per_run'] == out['2']['per_run']
    assert out['1'].keys() == out['2'].keys()
    assert out['1']['runs'] == 4 and len(out['1']['per_run']) == 4
    m1, m2 = out['1']['metrics'], out['2']['metrics']
    for k in m1:
        for s in m1[k]:
            u, v = m1[k][s], m2[k][s]
            assert u == v or (u is None and v is None) or (math.isnan(u) and math.isnan(v))
