"""Output files: distinct paths, strict JSON, links written through, modes kept,
input files refused with one line, a full disk reported with one line.

The command-line cases assert what :mod:`ncsftc_control.cli` promises: exit
status 2 and one line for a usage error (before any work: nothing is
written), 1 and one line for a file-system failure, an existing file left
byte-identical.  The full disk is an injected ``OSError(ENOSPC)`` from the
staging file's ``write``.
"""

import errno
import json
import os
import shutil
import stat
import subprocess
import threading

import numpy as np
import pytest

from ncsftc_control import _outputs
from ncsftc_control.cli import _common, main
from ncsftc_control.design.lmi_loop import default_gains
from ncsftc_control.robot import single_link_robot

OLD = '{"old": 1}\n'


@pytest.fixture(autouse=True)
def _in_tmp(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)


def _one_line_error(capsys, code, expected, status=2):
    assert code == status
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1, err
    assert 'Traceback' not in err[0]
    assert expected in err[0], err[0]
    return err[0]


def _strict(text):
    """json.loads that refuses NaN and Infinity (RFC 8259)."""
    def refuse(token):
        raise ValueError(f"non-standard JSON token {token}")
    return json.loads(text, parse_constant=refuse)


# -- colliding paths: refused before any work ------------------------------

COLLISIONS = [
    (['simulate', '--json', 'X', '--npz', 'X'], "--npz: expected a path distinct from --json"),
    (['simulate', '--json', 'sub/../X', '--npz', './X'], "--npz: expected a path distinct"),
    (['simulate', '--gains', 'old.json', '--json', 'old.json'],
     "--json: expected a path distinct from --gains (the output would overwrite the input)"),
    (['montecarlo', '--out', 'D', '--json', 'D/bands.npz'],
     "--out: expected a path distinct from --json"),
    (['montecarlo', '--out', 'D', '--json', 'D/fhat_bands.png'],
     "--out: expected a path distinct from --json"),
    (['diagnose', '--out', 'D', '--json', 'D/roc.png'],
     "--out: expected a path distinct from --json"),
    (['reproduce', '--out', 'D', '--json', 'D/fig03.png'],
     "--out: expected a path distinct from --json"),
    (['reproduce', '--out', 'D', '--json', 'D/results.md'],
     "--out: expected a path distinct from --json"),
    (['analyze', '--network', 'exp', '--gains', 'old.json', '--json', 'old.json'],
     "--json: expected a path distinct from --gains"),
]


@pytest.mark.parametrize('argv, expected', COLLISIONS, ids=lambda v: ' '.join(v)
                         if isinstance(v, list) else None)
def test_colliding_paths_refused_before_any_work(argv, expected, tmp_path, capsys):
    (tmp_path / 'old.json').write_text(OLD)
    (tmp_path / 'sub').mkdir()
    _one_line_error(capsys, main(argv), expected)
    assert sorted(os.listdir(tmp_path)) == ['old.json', 'sub']     # D not made
    assert (tmp_path / 'old.json').read_text() == OLD


def test_collision_through_a_symlink(tmp_path, capsys):
    (tmp_path / 'target.json').write_text(OLD)
    os.symlink('target.json', tmp_path / 'link.json')
    _one_line_error(capsys, main(['simulate', '--json', 'link.json', '--npz',
                                  'target.json']), "both name")
    assert (tmp_path / 'target.json').read_text() == OLD


# -- strict JSON ------------------------------------------------------------

def test_non_finite_numbers_written_as_null(tmp_path):
    path = tmp_path / 'r.json'
    with _outputs.StagedOutputs() as out:
        out.json(path, {'a': float('inf'), 'b': [1.0, float('nan'), -np.inf],
                        'c': np.float64(2.5), 'd': np.array([np.nan, 3.0])})
    assert _strict(path.read_text()) == {'a': None, 'b': [1.0, None, None], 'c': 2.5,
                                         'd': [None, 3.0]}
    assert _outputs.dumps({'x': np.inf}) == '{\n  "x": null\n}'


def test_diverged_simulate_json_is_strict(tmp_path):
    # the default design with the controller gain L2 x 1e200: the input
    # overflows to infinity within a few steps of the batch engine
    design = default_gains(single_link_robot()).as_dict()
    design['L2'] = (1e200 * np.asarray(design['L2'])).tolist()
    (tmp_path / 'huge.json').write_text(json.dumps({'gains': design}))
    code = main(['simulate', '--gains', 'huge.json', '--duration', '1', '--engine',
                 'batch', '--json', 'm.json', '--npz', 't.npz'])
    assert code == 1                                 # diverged
    report = _strict((tmp_path / 'm.json').read_text())
    assert report['diverged'] is True
    # the reference: the stored input itself reaches infinity, so its peak
    # is not a finite number and is written as null
    assert np.isinf(np.load(tmp_path / 't.npz')['u']).any()
    assert report['peak_u'] is None and report['peak_u_per_input'] == [None]


# -- every JSON a command writes is read by the options that read designs ----

def test_design_json_is_accepted_by_gains(tmp_path, capsys):
    assert main(['design', '--json', 'd.json']) == 0
    capsys.readouterr()
    robot = single_link_robot()
    gains, _ = _common._load_design('d.json', robot)
    # the reference: the default design computed here
    ref = default_gains(robot)
    for name in ('L', 'K1', 'K2', 'L2', 'L3', 'feedforward'):
        np.testing.assert_allclose(getattr(gains, name), getattr(ref, name), rtol=1e-12)
    assert main(['simulate', '--gains', 'd.json', '--duration', '2', '--json',
                 's.json']) == 0
    assert main(['montecarlo', '--gains', 'd.json', '--runs', '2', '--duration', '2',
                 '--network', 'mean', '--no-progress', '--json', 'm.json']) == 0
    assert _strict((tmp_path / 's.json').read_text())['tau1'] == ref.tau1


@pytest.mark.parametrize('command', ['simulate', 'analyze', 'montecarlo'])
def test_empty_gains_is_a_usage_error(command, capsys):
    argv = [command, '--gains', '', '--json', 'o.json']
    if command == 'analyze':
        argv += ['--network', 'exp']
    _one_line_error(capsys, main(argv), "argument --gains: expected the path of a JSON "
                                        "file; received ''")
    assert not os.path.exists('o.json')


# -- links written through, modes kept --------------------------------------

def test_symlink_written_through_and_mode_kept(tmp_path):
    target = tmp_path / 'real' / 'r.json'
    target.parent.mkdir()
    target.write_text(OLD)
    os.chmod(target, 0o600)
    link = tmp_path / 'link.json'
    os.symlink(target, link)
    assert main(['simulate', '--duration', '2', '--json', str(link)]) == 0
    assert os.path.islink(link) and os.readlink(link) == str(target)
    assert stat.S_IMODE(os.stat(target).st_mode) == 0o600
    assert _strict(target.read_text())['duration_s'] == 2.0
    assert sorted(os.listdir(target.parent)) == ['r.json']      # no staging left


def test_new_file_gets_the_umask_mode(tmp_path):
    old = os.umask(0o027)
    try:
        with _outputs.StagedOutputs() as out:
            out.json(tmp_path / 'n.json', {'a': 1})
    finally:
        os.umask(old)
    assert stat.S_IMODE(os.stat(tmp_path / 'n.json').st_mode) == 0o640


# -- input files: special, huge, deep, unreadable ----------------------------

def _run_bounded(argv):
    """main(argv) in a thread: a read that blocks fails the test instead of hanging."""
    out = []
    thread = threading.Thread(target=lambda: out.append(main(argv)), daemon=True)
    thread.start()
    thread.join(60)
    assert out, f"ncsftc {' '.join(argv)} did not return (blocked on its input?)"
    return out[0]


def test_fifo_refused_without_blocking(tmp_path, capsys):
    os.mkfifo(tmp_path / 'fifo')
    _one_line_error(capsys, _run_bounded(['simulate', '--gains', 'fifo']),
                    "expected a regular JSON file; received 'fifo', a FIFO")


def test_device_refused(capsys):
    _one_line_error(capsys, main(['simulate', '--gains', '/dev/zero']),
                    "received '/dev/zero', a device or special file")


def test_folder_refused(tmp_path, capsys):
    (tmp_path / 'g').mkdir()
    _one_line_error(capsys, main(['simulate', '--gains', 'g']), "'g', a folder")


def test_huge_file_refused(tmp_path, capsys):
    with open(tmp_path / 'huge.json', 'wb') as fh:
        fh.truncate(_common.MAX_INPUT_BYTES + 1)          # sparse: no disk used
    _one_line_error(capsys, main(['simulate', '--gains', 'huge.json']),
                    f"at most {_common.MAX_INPUT_BYTES} bytes")


def test_deep_file_refused(tmp_path, capsys):
    (tmp_path / 'deep.json').write_text('[' * 200_000 + ']' * 200_000)
    _one_line_error(capsys, main(['simulate', '--gains', 'deep.json']),
                    f"nested at most {_common.MAX_INPUT_DEPTH} deep; 'deep.json' is "
                    "nested 200000 deep")


@pytest.mark.parametrize('text, depth', [
    ('{}', 1), ('[[1, [2]], {"a": [3]}]', 3), ('{"a": "[[[[[[", "b": "\\"[["}', 1),
    ('5', 0)])
def test_json_depth_skips_strings(text, depth):
    # the depths counted by hand from the texts
    assert _common._json_depth(text) == depth


def test_not_json_refused(tmp_path, capsys):
    (tmp_path / 'g.json').write_bytes(b'\xff\xfe not json')
    _one_line_error(capsys, main(['simulate', '--gains', 'g.json']),
                    "'g.json' is not JSON")


@pytest.mark.skipif(os.geteuid() == 0, reason='root reads every file')
def test_unreadable_file_refused(tmp_path, capsys):
    path = tmp_path / 'g.json'
    path.write_text('{}')
    os.chmod(path, 0)
    _one_line_error(capsys, main(['simulate', '--gains', 'g.json']),
                    "cannot open 'g.json' (Permission denied)")


# -- a full disk --------------------------------------------------------------

class _FullDisk:
    """A file whose writes fail as on a full disk."""

    def __init__(self, fh):
        self._fh = fh

    def write(self, data):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self._fh.close()
        return False


def test_full_disk_is_one_line_and_leaves_outputs(tmp_path, capsys, monkeypatch):
    (tmp_path / 'm.json').write_text(OLD)
    real_open = open

    def full_open(path, mode='r', *args, **kwargs):
        fh = real_open(path, mode, *args, **kwargs)
        return _FullDisk(fh) if 'w' in mode else fh

    monkeypatch.setattr(_outputs, 'open', full_open, raising=False)
    code = main(['simulate', '--duration', '2', '--json', 'm.json'])
    monkeypatch.undo()
    line = _one_line_error(capsys, code, 'No space left on device', status=1)
    assert line.startswith('ncsftc simulate: failed: [Errno 28]')
    assert (tmp_path / 'm.json').read_text() == OLD
    assert sorted(os.listdir(tmp_path)) == ['m.json']


@pytest.fixture
def full_tmpfs(tmp_path):
    """A 64-kB tmpfs, filled; skipped where mounting is not permitted."""
    mount = tmp_path / 'small'
    mount.mkdir()
    tool = shutil.which('mount')
    if tool is None or os.geteuid() != 0 or subprocess.run(
            [tool, '-t', 'tmpfs', '-o', 'size=64k', 'tmpfs', str(mount)],
            capture_output=True).returncode != 0:
        pytest.skip('mounting a tmpfs is not permitted here')
    try:
        (mount / 'm.json').write_text(OLD)
        with open(mount / 'fill', 'wb', buffering=0) as fh:
            try:
                while True:
                    fh.write(b'\0' * 4096)
            except OSError as exc:
                assert exc.errno == errno.ENOSPC
        yield mount
    finally:
        subprocess.run(['umount', str(mount)], check=False)


def test_full_tmpfs_is_one_line_and_leaves_outputs(full_tmpfs, capsys):
    code = main(['simulate', '--duration', '2', '--json', str(full_tmpfs / 'm.json'),
                 '--npz', str(full_tmpfs / 't.npz')])
    _one_line_error(capsys, code, 'No space left on device', status=1)
    assert (full_tmpfs / 'm.json').read_text() == OLD
    assert sorted(os.listdir(full_tmpfs)) == ['fill', 'm.json']
