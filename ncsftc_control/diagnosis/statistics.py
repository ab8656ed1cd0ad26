# statistics.py - rates, their intervals and the tails of block maxima
r"""Rates with their intervals, detection-time percentiles and tail fits.

* :func:`wilson_interval`: the Wilson score interval of a proportion.
* :func:`rate_per_hour`: the alarm rate per hour of a per-run probability,
  :math:`-\ln(1 - p) \cdot 3600/T` (the rate of a Poisson alarm process with
  that per-run probability).
* The quantile of block maxima for a small exceedance probability: empirical
  inside the data, otherwise from a Gumbel or generalised extreme-value
  distribution fitted by maximum likelihood; the percentiles of detection
  times.

Used by :mod:`~ncsftc_control.diagnosis.calibration` and
:mod:`~ncsftc_control.diagnosis.study`.
"""

import numpy as np
from scipy.stats import genextreme, gumbel_r

from .._validation import as_scalar

__all__ = ['wilson_interval', 'rate_per_hour']

_Z95 = 1.959963984540054


def wilson_interval(k, n, z=_Z95):
    r"""Wilson score interval of a binomial proportion :math:`k/n`.

    .. math::

        \frac{\hat p + z^2/2n \pm z \sqrt{\hat p (1 - \hat p)/n + z^2/4n^2}}
             {1 + z^2/n}

    Parameters
    ----------
    k : int
        Successes, ``0 <= k <= n``.
    n : int
        Trials, > 0.
    z : float, optional
        Normal quantile (default 1.96: 95 %).

    Returns
    -------
    (float, float)
        Lower and upper bounds.
    """
    n = as_scalar(n, 'n', integer=True, positive=True)
    k = as_scalar(k, 'k', integer=True, nonnegative=True)
    if k > n:
        raise ValueError(f"k must be <= n={n}; received k={k}")
    p = k / n
    den = 1 + z * z / n
    mid = (p + z * z / (2 * n)) / den
    half = z * np.sqrt(p * (1 - p) / n + z * z / (4 * n * n)) / den
    return (max(0.0, mid - half) if k else 0.0,
            min(1.0, mid + half) if k < n else 1.0)


def rate_per_hour(p, duration):
    r"""Alarm rate per hour of a per-run probability: :math:`-\ln(1-p)\,3600/T`.

    Parameters
    ----------
    p : float or ndarray
        Probability of at least one alarm in a run of length `duration`.
    duration : float
        Run length :math:`T` (s).

    Returns
    -------
    float or ndarray
        Alarms per hour.
    """
    p = np.asarray(p, dtype=float)
    with np.errstate(divide='ignore'):
        out = -np.log1p(-np.minimum(p, 1.0)) * 3600.0 / duration
    return out if out.ndim else float(out)


def _block_quantile(x, p_block, tail='gumbel', min_tail=10):
    """(threshold, method, params) for the exceedance probability p_block."""
    x = np.sort(x[np.isfinite(x)])
    if x.size == 0:
        raise ValueError("the calibration runs gave no finite maxima (every "
                         "run diverged?); received 0 usable blocks")
    if x.size * p_block >= min_tail:
        return float(np.quantile(x, 1 - p_block)), 'empirical', ()
    if x.size < min_tail or np.ptp(x) <= 1e-12 * max(1.0, abs(x[-1])):
        # too few (or identical) maxima to fit a tail: the largest one
        return float(x[-1]), 'sample-max', ()
    if tail == 'gev':
        par = genextreme.fit(x)
        q = genextreme.ppf(1 - p_block, *par)
    else:
        par = gumbel_r.fit(x)
        q = gumbel_r.ppf(1 - p_block, *par)
    return float(q), tail, par


def _percentiles(x):
    """Percentiles 5, 50, 95, mean and count of the finite values of `x`."""
    x = np.asarray(x, dtype=float)
    x = x[np.isfinite(x)]
    if not x.size:
        return {'p05': None, 'p50': None, 'p95': None, 'mean': None,
                'count': 0}
    p05, p50, p95 = np.percentile(x, [5, 50, 95])
    return {'p05': float(p05), 'p50': float(p50), 'p95': float(p95),
            'mean': float(np.mean(x)), 'count': int(x.size)}
