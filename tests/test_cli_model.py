"""``--model MODULE:FUNCTION`` on the commands: your plant on the command line.

Each command runs on the cart-pole of tests/plants.py (module and file
forms) and writes the keys it writes for the robot: the robot's key set is
computed here by running the same command without ``--model``.  The numbers
are checked against the library call the command wraps, or against a
regulator solve written out here.  Every bad ``--model`` is one line with
exit status 2, before any work and without an output file.
"""

import json
import os
import re

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.analysis.netdesign import design_to_dict, effective_rate_model
from ncsftc_control.cli import main
from ncsftc_control.network.spec import network_spec
from ncsftc_control.studies.reproduce import PAPER_RMS_WINDOWS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
MODULE_FORM = 'tests.plants:cart_pole'
FILE_FORM = os.path.join('tests', 'plants.py') + ':cart_pole'


def _cart_pole():
    # the same plant, built here for the reference computations
    import importlib.util
    spec = importlib.util.spec_from_file_location(
        '_ref_plants', os.path.join(ROOT, 'tests', 'plants.py'))
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod.cart_pole()


@pytest.fixture(autouse=True)
def _repo_root(monkeypatch):
    # MODULE:FUNCTION resolves against the current folder, as python -m does
    monkeypatch.chdir(ROOT)


@pytest.fixture(scope='module')
def designs(tmp_path_factory):
    """Pole-placement designs on Exp(5)'s effective rate (no LMI solve)."""
    folder = tmp_path_factory.mktemp('designs')
    out = {}
    for name, model, kw in (('robot', nc.single_link_robot(), {}),
                            ('cart_pole', _cart_pole(), {'outputs': [0]})):
        model = effective_rate_model(model, 15.0)
        gains = nc.design_pole_placement(model, **kw)
        path = folder / f'{name}.json'
        path.write_text(json.dumps(design_to_dict(gains, model.lam)))
        out[name] = (str(path), model, gains)
    return out


def _run(argv, path):
    code = main(argv + ['--json', str(path)])
    return code, json.loads(path.read_text())


def _keys(data):
    # the key set with the window-named keys apart (their names come from
    # the windows, which come from the model)
    plain = {k for k in data if not k.startswith('track_rms_')}
    return plain, {k for k in data if k.startswith('track_rms_')}


def test_analyze_cart_pole_same_keys_as_robot(tmp_path, designs):
    # a constant 50-ms delay: the age chain has 5 states (a cheap analysis)
    argv = ['analyze', '--network', 'constant', '--mean-delay', '0.05']
    path, model, gains = designs['cart_pole']
    code, cart = _run(argv + ['--model', MODULE_FORM, '--gains', path],
                      tmp_path / 'c.json')
    assert code == 0
    code, robot = _run(argv + ['--gains', designs['robot'][0]], tmp_path / 'r.json')
    assert code == 0
    assert set(cart) == set(robot)
    assert set(cart['certificate']) == set(robot['certificate'])
    assert cart['model'] == MODULE_FORM and robot['model'] == 'robot'
    # the number is the cart-pole's: the library's analysis of these gains
    ref = analyze_network(model, gains, network_spec('constant', 0.05),
                          certificate=False, cost=False, lyapunov=False)
    assert cart['rho'] == pytest.approx(ref.rho, rel=1e-6)
    assert len(cart['predicted_tracking_rms'] or [0, 0]) == 2


def test_simulate_cart_pole_file_form(tmp_path, designs):
    argv = ['simulate', '--scenario', 'case1', '--duration', '2']
    path, model, gains = designs['cart_pole']
    code, cart = _run(argv + ['--model', FILE_FORM, '--gains', path],
                      tmp_path / 'c.json')
    assert code == 0
    code, robot = _run(argv + ['--gains', designs['robot'][0]], tmp_path / 'r.json')
    assert code == 0
    assert _keys(cart)[0] == _keys(robot)[0]
    # windows from the run (docs/metrics.md): one segment [0, 2] without a
    # fault change, its second half; the robot keeps the paper's windows
    assert _keys(cart)[1] == {'track_rms_1_2'}
    assert _keys(robot)[1] == {f'track_rms_{a:g}_{b:g}'
                               for a, b in PAPER_RMS_WINDOWS}
    # the numbers are the cart-pole's: the library's own run of it
    ref = nc.run_scenario('case1', model=model, duration=2.0, gains=gains)
    np.testing.assert_allclose(cart['track_rms_1_2'],
                               ref.metrics['track_rms_1_2'], rtol=1e-9)
    assert cart['peak_u'] == pytest.approx(ref.metrics['peak_u'], rel=1e-9)


def test_montecarlo_cart_pole_same_keys_as_robot(tmp_path, designs):
    argv = ['montecarlo', '--runs', '2', '--duration', '1', '--network', 'mean',
            '--no-progress']
    code, cart = _run(argv + ['--model', MODULE_FORM, '--gains',
                              designs['cart_pole'][0]], tmp_path / 'c.json')
    assert code == 0
    code, robot = _run(argv + ['--gains', designs['robot'][0]], tmp_path / 'r.json')
    assert code == 0
    assert set(cart) == set(robot)
    assert _keys(cart['metrics'])[0] == _keys(robot['metrics'])[0]
    assert _keys(cart['per_run'][0])[0] == _keys(robot['per_run'][0])[0]
    # a 1-s run without a fault change: the window 0.5-1 s (docs/metrics.md),
    # summarised per output
    assert _keys(cart['metrics'])[1] == {'track_rms_0.5_1[0]', 'track_rms_0.5_1[1]'}
    assert cart['stable_fraction'] == 1.0 and cart['runs'] == 2
    # --tracking-tol per output: a tolerance on x between the two runs' RMS
    # and a loose one on theta, so exactly one run of two tracks (reference:
    # the rule rms_i <= tol_i for every output, applied to the per-run RMS)
    rms = [row['track_rms_0.5_1[0]'] for row in cart['per_run']]
    assert rms[0] != rms[1]
    tol = 0.5 * (rms[0] + rms[1])
    code, judged = _run(argv + ['--model', MODULE_FORM, '--gains',
                                designs['cart_pole'][0], '--tracking-tol',
                                repr(tol), '1e6'], tmp_path / 't.json')
    assert code == 0
    assert judged['tracking_tol'] == [tol, 1e6]
    expected = np.mean([row['track_rms_0.5_1[0]'] <= tol
                        and row['track_rms_0.5_1[1]'] <= 1e6
                        for row in judged['per_run']])
    assert expected == 0.5
    assert judged['tracking_fraction'] == expected
    assert judged['tracking_runs'] == 1


def test_montecarlo_tracking_tol_counts_the_outputs(tmp_path, capsys):
    out = tmp_path / 'm.json'
    code = main(['montecarlo', '--runs', '1', '--model', MODULE_FORM,
                 '--tracking-tol', '1', '2', '3', '--json', str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and 'argument --tracking-tol' in err[0]
    assert 'expected one value or 2' in err[0]
    assert not out.exists()


def test_design_cart_pole_tracks_the_outputs_it_can(tmp_path):
    code, cart = _run(['design', '--model', MODULE_FORM], tmp_path / 'c.json')
    assert code == 0
    code, robot = _run(['design'], tmp_path / 'r.json')
    assert code == 0
    assert set(cart) == set(robot)
    assert cart['paper_gains'] is None and robot['paper_gains'] is not None
    # [sin t, cos t] on (x, theta) has no regulator solution with one force;
    # x = sin t alone has one.  Reference: the regulator equations solved
    # here, Pi S = Abar_lin Pi + Bbar G, Cbar[0] Pi = Q[0], N = G + L2 Pi.
    aug = _cart_pole().augmented()
    S = np.array([[0.0, 1.0], [-1.0, 0.0]])   # w = [sin t, cos t]
    nb, q = aug.nbar, 2
    M = np.block([[np.kron(S.T, np.eye(nb)) - np.kron(np.eye(q), aug.A_lin),
                   -np.kron(np.eye(q), aug.B)],
                  [np.kron(np.eye(q), aug.C[:1]), np.zeros((q, q))]])
    rhs = np.concatenate([np.zeros(nb * q), [1.0, 0.0]])   # x = w[0]
    sol = np.linalg.solve(M, rhs)
    Pi = sol[:nb * q].reshape((nb, q), order='F')
    G = sol[nb * q:].reshape((1, q), order='F')
    L2 = np.array(cart['controller']['L2'])
    np.testing.assert_allclose(cart['controller']['feedforward'], G + L2 @ Pi,
                               rtol=1e-6, atol=1e-8)


def test_diagnose_cart_pole_same_keys_as_robot(tmp_path):
    argv = ['diagnose', '--scenario', 'case1', '--runs', '2', '--duration', '2',
            '--window', '1']
    code, cart = _run(argv + ['--model', MODULE_FORM], tmp_path / 'c.json')
    assert code == 0
    code, robot = _run(argv, tmp_path / 'r.json')
    assert code == 0
    assert set(cart) == set(robot)
    assert cart['model'] == MODULE_FORM


def test_design_network_refuses_mean_before_work(tmp_path, capsys):
    out = tmp_path / 'd.json'
    code = main(['design', '--network', 'mean', '--model', MODULE_FORM,
                 '--json', str(out)])
    assert code == 2
    assert 'argument --network' in capsys.readouterr().err
    assert not out.exists()


def test_gains_of_another_model_refused(tmp_path, designs, capsys):
    # a design of the cart-pole (n = 4, m = 1) on a plant with m = 2
    out = tmp_path / 'a.json'
    code = main(['analyze', '--network', 'exp', '--model',
                 'tests.plants:two_pendulums', '--gains',
                 designs['cart_pole'][0], '--json', str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and 'argument --gains' in err[0]
    assert 'tests.plants:two_pendulums' in err[0] and 'm=2' in err[0]
    assert not out.exists()


BAD_PLANTS = '''
def boom():
    raise RuntimeError("no plant today")

def number():
    return 42

NOT_CALLABLE = 3.5
'''


@pytest.fixture
def bad_file(tmp_path):
    path = tmp_path / 'bad_plants.py'
    path.write_text(BAD_PLANTS)
    broken = tmp_path / 'broken_plants.py'
    broken.write_text('import no_such_dependency_xyz\n')
    return str(path), str(broken)


@pytest.mark.parametrize('spec,words', [
    ('tests.plants', r'no colon'),
    ('tests.plants:', r'nothing after the colon'),
    ('tests.no_such_module:f', r"no module named 'tests\.no_such_module'"),
    ('no/such/file.py:f', r"no file 'no/such/file\.py'"),
    ('tests.plants:no_such_plant', r"no attribute 'no_such_plant'"),
    ('BAD:NOT_CALLABLE', r'received float NOT_CALLABLE'),
    ('BAD:boom', r'raised RuntimeError: no plant today'),
    ('BAD:number', r'expected .*number to return an NCSModel; received int 42'),
    ('BROKEN:f', r"raised ModuleNotFoundError: No module named "
                 r"'no_such_dependency_xyz'"),
])
@pytest.mark.parametrize('command', [
    ['simulate'], ['design'], ['analyze', '--network', 'exp'],
    ['montecarlo', '--runs', '1'], ['diagnose', '--runs', '1']])
def test_bad_model_is_one_line_usage_error(tmp_path, capsys, bad_file, spec,
                                           words, command):
    spec = spec.replace('BAD', bad_file[0]).replace('BROKEN', bad_file[1])
    out = tmp_path / 'o.json'
    with pytest.raises(SystemExit) as exc:
        main(command + ['--model', spec, '--json', str(out)])
    assert exc.value.code == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and 'argument --model' in err[0]
    assert re.search(words, err[0]), err[0]
    assert not out.exists()
