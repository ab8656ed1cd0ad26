"""The numpy re-check of an LMI certificate refuses what the solver got wrong.

Every LMI is imposed as ``F << -margin I`` and re-checked at the margin:
``neg`` blocks need a largest eigenvalue ``<= -margin``, ``pos`` blocks a
smallest eigenvalue ``>= -margin`` (``>= margin`` for those named ``...>0``),
``strict`` blocks (the Lyapunov matrices) ``>= margin``.  References:
diagonal (and rotated diagonal) blocks whose eigenvalues are known
analytically, each violating exactly one rule by a factor 2.  And
:func:`certify_decay_rate` with a solver answer spoiled after the solve
(``P + c I``, still positive definite but no longer a certificate for a
non-normal ``J``): it must return None, as a numpy evaluation of the LMI
(written here) shows it fails.
"""

import numpy as np
import pytest

from ncsftc_control.design import lmi_solve
from ncsftc_control.design.lmi_solve import _check_blocks, certify_decay_rate

MARGIN = 1e-4


def rotated(eigs, seed):
    """A symmetric matrix with eigenvalues `eigs` (a random rotation of diag(eigs))."""
    Q, _ = np.linalg.qr(np.random.default_rng(seed).standard_normal((len(eigs), len(eigs))))
    return Q @ np.diag(eigs) @ Q.T


GOOD = {'neg': {'lyap': rotated([-1.0, -2 * MARGIN, -3.0], 1)},
        'pos': {'bound': rotated([0.5, -MARGIN / 2], 2), 'X>0': rotated([2 * MARGIN, 1.0], 3)},
        'strict': {'P': rotated([2 * MARGIN, 5.0, 1.0], 4)}}


def test_blocks_that_satisfy_every_rule_pass():
    margins, failed = _check_blocks(GOOD, MARGIN)
    assert failed == []
    np.testing.assert_allclose(margins['lyap'], -2 * MARGIN, rtol=1e-9)
    np.testing.assert_allclose(margins['P (min eig)'], 2 * MARGIN, rtol=1e-9)


@pytest.mark.parametrize('kind,key,eigs,name', [
    ('neg', 'lyap', [-1.0, -MARGIN / 2, -3.0], 'lyap'),
    ('pos', 'bound', [0.5, -2 * MARGIN], 'bound'),
    ('pos', 'X>0', [MARGIN / 2, 1.0], 'X>0'),
    ('strict', 'P', [MARGIN / 2, 5.0, 1.0], 'P'),
])
def test_each_violated_rule_is_reported(kind, key, eigs, name):
    blocks = {k: dict(v) for k, v in GOOD.items()}
    blocks[kind][key] = rotated(eigs, 9)
    _, failed = _check_blocks(blocks, MARGIN)
    assert failed == [name]


def test_spoiled_decay_certificate_is_refused(monkeypatch):
    J = np.array([[-1.0, 10.0], [0.0, -1.0]])       # non-normal: J + J^T is indefinite
    alpha = 0.1
    honest = certify_decay_rate(J, alpha)
    assert honest is not None
    P = honest['P']
    lmi = P @ J + J.T @ P + 2 * alpha * P
    np.testing.assert_allclose(honest['max_eig'], np.linalg.eigvalsh(lmi).max(), rtol=1e-9)
    assert honest['max_eig'] < -1e-7

    real = lmi_solve._solve
    c = 100.0 * np.abs(P).max()

    def spoiled(prob, name, opts):
        out = real(prob, name, opts)
        for v in prob.variables():
            if v.name() == 'P':
                v.value = v.value + c * np.eye(2)
        return out
    monkeypatch.setattr(lmi_solve, '_solve', spoiled)
    Ps = P + c * np.eye(2)
    assert np.linalg.eigvalsh(Ps).min() > 0
    assert np.linalg.eigvalsh(Ps @ J + J.T @ Ps + 2 * alpha * Ps).max() > 0
    assert certify_decay_rate(J, alpha) is None
