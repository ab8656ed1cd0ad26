"""Readable LMI design results: short reprs, HTML tables, DataFrames.

References: the numbers shown are compared with the attributes of the
:class:`LMIInfo` objects read directly (``margins``, ``alpha``, ...), and
with the design's own ``choices`` dict.
"""

import warnings

import numpy as np
import pytest

import ncsftc_control as nc


@pytest.fixture(scope='module')
def design():
    with warnings.catch_warnings():
        warnings.simplefilter('ignore', UserWarning)
        return nc.design_lmi(nc.single_link_robot())


def test_lmi_info_frame_equals_its_margins(design):
    for info in (design.info.observer, design.info.controller):
        df = info.to_dataframe()
        assert df['lmi'].tolist() == list(info.margins)
        np.testing.assert_array_equal(df['value'].to_numpy(),
                                      [float(v) for v in info.margins.values()])
        text = repr(info)
        assert text.startswith('LMIInfo(') and '\n' not in text and 'array' not in text
        assert f"alpha={info.alpha:.6g}" in text and f"solver={info.solver}" in text
        html = info._repr_html_()
        assert info.design in html and '<table' in html


def test_lmi_design_info_frame_equals_its_parts(design):
    info = design.info
    df = info.to_dataframe()
    assert df['part'].tolist() == ['observer', 'controller']
    for row, part in zip(df.to_dict('records'), (info.observer, info.controller), strict=True):
        assert row['design'] == part.design and row['solver'] == part.solver
        assert row['alpha'] == part.alpha and row['decay_rate'] == part.decay_rate
        assert row['solve_time'] == part.solve_time
    assert df['how'].tolist() == [info.choices['observer_how'], info.choices['controller_how']]
    text = repr(info)
    assert text.startswith('LMIDesignInfo(') and '\n' not in text and 'array' not in text
    assert f"learning_decay_rate={info.learning_decay_rate:.6g}" in text
    dc = float(np.asarray(info.fault_dc_gain).reshape(-1)[0])
    assert f"fault_dc_gain={dc:.6g}" in text
    assert '<table' in info._repr_html_()
