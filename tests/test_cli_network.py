"""The command line of the network analysis: analyze, design --network, --gains.

Keys are those the certified-network issue spells out; the numbers they
carry are checked against the library call they wrap (analyze_network), and
usage errors must come before any work, as one line with exit status 2.
"""

import json
import time

import pytest

import ncsftc_control as nc
from ncsftc_control.analysis.netanalysis import analyze_network
from ncsftc_control.analysis.netdesign import design_to_dict, effective_rate_model
from ncsftc_control.cli import main
from ncsftc_control.network import Exponential, NetworkSpec

KEYS = ('rho', 'ms_rate_per_s', 'mean_square_stable', 'certificate', 'K',
        'tail_mass', 'mean_age_s', 'predicted_tracking_rms',
        'lyapunov_exponent_per_s', 'wall_s')


@pytest.fixture(scope='module')
def design_file(tmp_path_factory):
    """Pole placement on the effective rate of Exp(5), as a design JSON."""
    robot = nc.single_link_robot()
    model = effective_rate_model(robot, 15.0)
    gains = nc.design_pole_placement(model)
    path = tmp_path_factory.mktemp('design') / 'gains.json'
    path.write_text(json.dumps(design_to_dict(gains, model.lam)))
    return path, model, gains


def test_analyze_keys_and_values(tmp_path, design_file):
    path, model, gains = design_file
    out = tmp_path / 'a.json'
    code = main(['analyze', '--network', 'exp', '--mean-delay', '0.2',
                 '--protocol', 'newest', '--gains', str(path), '--json', str(out)])
    assert code == 0
    rep = json.loads(out.read_text())
    for key in KEYS:
        assert key in rep
    assert set(rep['certificate']) >= {'ok', 'min_margin'}
    ref = analyze_network(model, gains, NetworkSpec(Exponential(5.0)),
                          certificate=False, cost=False, lyapunov=False)
    assert rep['rho'] == pytest.approx(ref.rho, rel=1e-6)
    assert rep['K'] == ref.K
    assert rep['mean_square_stable'] == (ref.rho < 1)


def test_analyze_last_falls_back_to_monte_carlo(tmp_path, design_file, capsys):
    path, _, _ = design_file
    out = tmp_path / 'a.json'
    code = main(['analyze', '--network', 'exp', '--protocol', 'last',
                 '--gains', str(path), '--fallback-runs', '2',
                 '--fallback-duration', '1', '--json', str(out)])
    assert code == 0
    rep = json.loads(out.read_text())
    assert rep['rho'] is None and rep['exact'] is False
    assert rep['monte_carlo']['runs'] == 2
    assert 'Monte Carlo' in capsys.readouterr().err


@pytest.mark.parametrize('argv,words', [
    (['analyze', '--network', 'exp', '--json', '/nonexistent/dir/a.json'],
     'argument --json'),
    (['analyze', '--network', 'mean', '--json', 'IGNORED'], 'argument --network'),
    (['analyze', '--network', 'exp', '--gains', '/nonexistent.json',
      '--json', 'OUT'], 'argument --gains'),
    (['design', '--network', 'mean', '--json', 'OUT'], 'argument --network'),
    (['design', '--network', 'exp', '--protocol', 'last', '--json', 'OUT'],
     'argument --protocol'),
    (['montecarlo', '--runs', '2', '--json', '/nonexistent/dir/m.json'],
     'argument --json'),
    (['simulate', '--gains', '/nonexistent.json'], 'argument --gains'),
])
def test_usage_errors_before_any_work(tmp_path, capsys, argv, words):
    argv = [str(tmp_path / 'o.json') if a == 'OUT' else a for a in argv]
    argv = [str(tmp_path / 'x.json') if a == 'IGNORED' else a for a in argv]
    t0 = time.perf_counter()
    code = main(argv)
    elapsed = time.perf_counter() - t0
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2
    assert len(err) == 1 and words in err[0] and 'Traceback' not in err[0]
    assert elapsed < 20          # refused before designing or simulating
    assert not (tmp_path / 'o.json').exists()


def test_design_network_writes_certified_gains(tmp_path):
    out = tmp_path / 'd.json'
    code = main(['design', '--network', 'exp', '--mean-delay', '0.1',
                 '--protocol', 'newest', '--maxfev', '0', '--no-progress',
                 '--json', str(out)])
    assert code == 0
    rep = json.loads(out.read_text())
    assert rep['analysis']['rho'] <= 0.99
    assert rep['analysis']['certificate']['ok'] is True
    for key in KEYS:
        assert key in rep['analysis']
    assert {'L', 'K1', 'K2', 'L2', 'L3', 'feedforward'} <= set(rep['gains'])
    assert rep['model_lam'] > 0


def test_montecarlo_and_simulate_take_gains(tmp_path, design_file):
    path, _, _ = design_file
    out = tmp_path / 'm.json'
    code = main(['montecarlo', '--runs', '2', '--duration', '2', '--network',
                 'exp', '--mean-delay', '0.2', '--gains', str(path),
                 '--no-progress', '--json', str(out)])
    assert code == 0
    rep = json.loads(out.read_text())
    assert 'rho' in rep and 'stable_fraction' in rep
    assert rep['rho'] is not None and rep['mean_square_stable'] == (rep['rho'] < 1)
    sim = tmp_path / 's.json'
    code = main(['simulate', '--engine', 'batch', '--network', 'exp',
                 '--duration', '1', '--gains', str(path), '--json', str(sim)])
    assert code in (0, 1)
    assert json.loads(sim.read_text())['engine'] == 'batch'
