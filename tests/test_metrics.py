import numpy as np
import pytest

from ncsftc_control.metrics import fault_settling_times, final_abs_error, peak_abs, tracking_rms


def test_settling_analytic():
    t = np.linspace(0, 40, 40001)
    f = 0.5 * (t >= 10) + 1.0 * (t >= 25)
    # first-order estimate with time constant 0.5 s: settles to 5 % in 0.5 ln 20 s
    fhat = np.where(t < 10, 0, 0.5 * (1 - np.exp(-(t - 10) / 0.5)))
    fhat = np.where(t >= 25, 0.5 + 1.0 * (1 - np.exp(-(t - 25) / 0.5)), fhat)
    s = fault_settling_times(t, f, fhat, [10, 25])
    np.testing.assert_allclose(s, [0.5 * np.log(20)] * 2, atol=2e-3)


def test_settling_never():
    t = np.linspace(0, 10, 101)
    f = 1.0 * (t >= 5)
    assert fault_settling_times(t, f, np.zeros_like(t), [5.0]) == [None]


def test_rms_and_final_error():
    t = np.linspace(0, 100, 100001)
    y = np.vstack([np.sin(t) + 0.1, np.cos(t)])
    yd = np.vstack([np.sin(t), np.cos(t)])
    np.testing.assert_allclose(tracking_rms(t, y, yd, 60, 100), [0.1, 0.0], atol=1e-12)
    assert final_abs_error(t, np.ones_like(t), np.ones_like(t) * 1.01)[0] == pytest.approx(0.01)
    assert peak_abs([-3, 2]) == 3


def test_metric_errors():
    with pytest.raises(ValueError, match='t must be a strictly increasing'):
        tracking_rms([0, 0], [1, 1], [1, 1], 0, 1)
    with pytest.raises(ValueError, match=r'yd must have shape \(signals, 3\)'):
        tracking_rms([0, 1, 2], [1, 1, 1], [1, 1], 0, 1)
