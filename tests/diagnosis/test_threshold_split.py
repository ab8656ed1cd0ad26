"""The false-alarm target is split equally over several residuals.

With ``l`` residuals and a target of ``F`` false alarms per hour, residual
``j`` gets ``F / l`` (the union bound then gives ``F``); a block of ``T_b``
seconds exceeds its threshold with probability
``p_b = 1 - exp(-(F / l) T_b / 3600)``.

References: the fault-free runs simulated here with the batch engine (the
same seeds), their block maxima of ``|fhat_j|`` (the default diagnoser's
statistic, no hold) computed with numpy, and

* numpy's ``quantile`` at ``1 - p_b`` when the data reach it (empirical),
* scipy's ``gumbel_r.ppf(1 - p_b)`` at the fitted parameters otherwise.

Model: two pendulums (two faults, two residuals), and the robot (one).
"""

import sys
from pathlib import Path

import numpy as np
import pytest
from scipy.stats import gumbel_r

import ncsftc_control as nc
from ncsftc_control.diagnosis import calibrate_threshold
from ncsftc_control.diagnosis.statistics import _block_quantile
from ncsftc_control.loop.batch import simulate_batch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # tests/plants.py
from plants import two_pendulums  # noqa: E402

RUNS, DURATION, BLOCK, DT = 4, 30.0, 2.0, 0.01


def block_maxima(model, gains, seed):
    """(l, runs * blocks) maxima of |fhat_j| over 2-s blocks of fault-free runs."""
    ff = simulate_batch(model, runs=RUNS, seed=seed, gains=gains, fault='nofault',
                        duration=DURATION, store=('fhat',), metrics=False)
    nblk = int(round(DURATION / BLOCK))
    per = int(round(BLOCK / DT))
    a = np.abs(ff.fhat[:, :, :nblk * per]).reshape(RUNS, model.l, nblk, per).max(axis=-1)
    return np.moveaxis(a, 1, 0).reshape(model.l, -1)


@pytest.mark.parametrize('case', ['two_pendulums', 'robot'])
def test_empirical_threshold_uses_the_split_target(case):
    model = two_pendulums() if case == 'two_pendulums' else nc.single_link_robot()
    gains = nc.design_pole_placement(model)
    l = model.l
    far = 360.0 * l               # F / l = 360 per hour: p_b = 1 - e^-0.2 = 0.181
    res = calibrate_threshold(model, gains=gains, far_per_hour=far, runs=RUNS, seed=3,
                              duration=DURATION, block_s=BLOCK, bootstrap=0)
    a = block_maxima(model, gains, seed=3)
    p_b = 1 - np.exp(-(far / l) * BLOCK / 3600.0)
    assert res.method == ['empirical'] * l
    np.testing.assert_allclose(res.threshold, np.quantile(a, 1 - p_b, axis=1), rtol=1e-12)


def test_gumbel_threshold_uses_the_split_target():
    # a small target: 60 blocks x p_b < 10, so the quantile comes from the tail fit
    model = two_pendulums()
    gains = nc.design_pole_placement(model)
    far = 2.0
    res = calibrate_threshold(model, gains=gains, far_per_hour=far, runs=RUNS, seed=4,
                              duration=DURATION, block_s=BLOCK, bootstrap=0)
    p_b = 1 - np.exp(-(far / model.l) * BLOCK / 3600.0)
    assert res.method == ['gumbel', 'gumbel']
    for j in range(model.l):
        np.testing.assert_allclose(res.threshold[j],
                                   gumbel_r.ppf(1 - p_b, *res.tail_fit[j]), rtol=1e-12)
    # the fit is the maximum-likelihood one of the block maxima (scipy's fit)
    a = block_maxima(model, gains, seed=4)
    for j in range(model.l):
        np.testing.assert_allclose(res.tail_fit[j], gumbel_r.fit(np.sort(a[j])), rtol=1e-6)


def test_empirical_quantile_once_ten_maxima_are_expected_above_it():
    # the rule: the empirical quantile when x.size * p_b >= 10 (ten block
    # maxima expected above the threshold), a tail fit below; exactly at 10
    # (20 maxima, p_b = 1/2, both exact in binary) it is numpy's quantile
    x = np.random.default_rng(0).gumbel(1.0, 0.2, 20)
    thr, method, _ = _block_quantile(x, 0.5)
    assert method == 'empirical'
    assert thr == np.quantile(x, 0.5)
    thr, method, par = _block_quantile(x, 0.5 - 1e-9)
    assert method == 'gumbel'
    np.testing.assert_allclose(thr, gumbel_r.ppf(0.5 + 1e-9, *par), rtol=1e-12)
