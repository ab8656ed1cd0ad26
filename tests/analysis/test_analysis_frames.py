"""Readable results of the analysis layer: short reprs, HTML tables, DataFrames.

References: every number shown is compared with the object's own JSON
values (``as_dict()`` through ``json``) or its attributes read directly:
the per-output RMS of ``NetworkAnalysis.as_dict()``, the ``history`` list a
``NetworkDesign`` keeps, and ``AgeChain.age_pmf()`` (the stationary
distribution summed per age, an independent bincount of ``pi``).
"""

import json
import warnings

import numpy as np
import pytest

import ncsftc_control as nc
from ncsftc_control.analysis import NetworkDesign, age_chain, analyze_network
from ncsftc_control.network import Exponential, NetworkSpec

NET = NetworkSpec(Exponential(20.0))


@pytest.fixture(scope='module')
def analysed():
    robot = nc.single_link_robot(lam=20.0)
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        gains = nc.design_pole_placement(robot)
    res = analyze_network(robot, gains, NET, tail=1e-6, lyapunov=False)
    return robot, gains, res


def test_network_analysis_frame_equals_its_json(analysed):
    _, _, res = analysed
    data = json.loads(json.dumps(res.as_dict()))
    df = res.to_dataframe()
    assert list(df.columns) == ['output', 'predicted_tracking_rms']
    assert df['output'].tolist() == list(range(len(data['predicted_tracking_rms'])))
    np.testing.assert_array_equal(df['predicted_tracking_rms'].to_numpy(),
                                  data['predicted_tracking_rms'])
    assert len(df) == 2                    # the robot's two outputs


def test_network_analysis_repr_is_short_and_exact(analysed):
    _, _, res = analysed
    text = repr(res)
    assert text.startswith('NetworkAnalysis(') and '\n' not in text and len(text) < 400
    assert f"rho={res.as_dict()['rho']:.6g}" in text
    assert f"K={res.K}" in text
    assert f"certified={res.certificate['ok']}" in text
    assert 'array' not in text and 'info' not in text
    html = res._repr_html_()
    assert html.startswith('<div>') and '<table' in html
    assert f"{res.mean_age_s:.6g}" in html
    for v in res.predicted_tracking_rms:
        assert f"{v:.6g}" in html


def test_unstable_analysis_has_no_rows():
    # rows() follows predicted_tracking_rms: None (not mean-square stable) -> none
    res = nc.NetworkAnalysis(rho=1.2, ms_rate_per_s=9.1, mean_square_stable=False,
                             certificate={'ok': False}, K=3, tail_mass=0.0, mean_age_s=0.02,
                             predicted_tracking_rms=None, lyapunov_exponent_per_s=None,
                             lyapunov_stderr_per_s=None, wall_s=0.1, variant='small-signal',
                             protocol='newest', h=0.01)
    assert res.rows() == []
    assert list(res.to_dataframe().columns) == ['output', 'predicted_tracking_rms']
    assert 'rho=1.2' in repr(res)


def test_network_design_frame_equals_its_history(analysed):
    robot, gains, res = analysed
    # a search record as design_for_network writes it: starts (one
    # infeasible) then optimiser steps
    history = [{'knobs': {}, 'rho': 0.97, 'cost': 0.5, 'rms': [0.1, 0.2]},
               {'knobs': {'controller_alpha': 1.0}, 'error': 'infeasible'},
               {'step': 2, 'rho': 0.96, 'cost': 0.45},
               {'step': 3, 'rho': 1.01, 'cost': float('inf')}]
    des = NetworkDesign(gains=gains, model=robot, analysis=res,
                        start={'knobs': {}, 'rho': 0.97, 'cost': 0.5}, history=history,
                        wall_s=2.5)
    df = des.to_dataframe()
    assert len(df) == len(history)
    assert df['kind'].tolist() == ['start', 'start', 'step', 'step']
    assert df['knobs'].tolist()[:2] == [repr({}), repr({'controller_alpha': 1.0})]
    for i, rec in enumerate(history):
        for key in ('rho', 'cost'):
            got = df[key].iloc[i]
            if key in rec:
                assert got == rec[key]
            else:
                assert np.isnan(got)
    assert df['error'].iloc[1] == 'infeasible'
    text = repr(des)
    assert text.startswith('NetworkDesign(') and '\n' not in text
    assert f"rho={res.rho:.6g}" in text and 'evaluations=4' in text
    assert f"effective_rate={robot.lam:g}" in text
    assert '<table' in des._repr_html_()


def test_age_chain_frame_equals_its_distribution():
    chain = age_chain(NET, tail=1e-6)
    df = chain.to_dataframe()
    pmf = np.bincount(chain.age - 1, weights=chain.pi, minlength=chain.K)
    assert df['age_steps'].tolist() == list(range(1, chain.K + 1))
    np.testing.assert_allclose(df['age_s'].to_numpy(), np.arange(1, chain.K + 1) * chain.dt,
                               rtol=1e-15)
    np.testing.assert_array_equal(df['probability'].to_numpy(), pmf)
    assert df['probability'].sum() == pytest.approx(1.0, abs=1e-12)
    html = chain._repr_html_()
    assert f"{chain.mean_age_s:.6g}" in html and 'array' not in html
    assert repr(chain).startswith('AgeChain(') and '\n' not in repr(chain)
