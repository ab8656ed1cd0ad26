import json

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.cli import main


def test_version(capsys):
    with pytest.raises(SystemExit) as exc:
        main(['--version'])
    assert exc.value.code == 0
    assert nc.__version__ in capsys.readouterr().out


def test_simulate_writes_json_and_npz(tmp_path):
    js, npz = tmp_path / 'm.json', tmp_path / 't.npz'
    code = main(['simulate', '--scenario', 'case1', '--duration', '30',
                 '--json', str(js), '--npz', str(npz)])
    assert code == 0
    metrics = json.loads(js.read_text())
    assert metrics['diverged'] is False
    assert metrics['scenario'] == 'case1'
    assert metrics['track_rms_5_20'][0] < 0.05
    data = np.load(npz)
    assert {'t', 'y', 'fhat', 'u'} <= set(data.files)
    assert data['y'].shape == (2, data['t'].size)
    assert data['fhat'].shape == (1, data['t'].size)
    assert data['u'].shape == (1, data['t'].size)
    late = data['t'] >= 27
    np.testing.assert_allclose(data['fhat'][0, late], 0.5, atol=0.025)


def test_simulate_bad_arguments(capsys):
    with pytest.raises(SystemExit):
        main(['simulate', '--scenario', 'storm'])
    assert "invalid choice: 'storm'" in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['simulate', '--duration', '-3'])
    assert 'expected a positive number' in capsys.readouterr().err
    with pytest.raises(SystemExit):
        main(['simulate', '--seed', 'x'])
    assert 'expected a non-negative integer' in capsys.readouterr().err


def test_reproduce_rejects_zero_jobs(capsys):
    with pytest.raises(SystemExit):
        main(['reproduce', '--out', 'x', '--json', 'x/r.json', '--jobs', '0'])
    assert 'argument --jobs' in capsys.readouterr().err
