"""The solve-and-certify step: one retry at a stronger margin.

The problems here are one-variable LPs whose solution is known by hand, so
the margin each attempt imposes and the margin each re-check uses are
read off exactly (no solver noise involved).
"""
import cvxpy as cp
import pytest

from ncsftc_control.design.lmi_solve import _RETRY_FACTOR, _solve_once


def _problem(upper):
    """``build(margin)``: maximise t subject to t <= -margin, t >= -upper.

    The solution is t = -margin (the active bound) whenever
    upper >= margin, else the problem is infeasible.
    """
    built = []

    def build(margin, drop):
        built.append(margin)
        t = cp.Variable(name='t')
        return cp.Problem(cp.Maximize(t), [t <= -margin, t >= -upper]), {'t': t}
    return build, built


def _certify_needs(threshold):
    """Re-check that fails while t is closer to 0 than ``threshold``.

    With ``Maximize(t)`` the solution sits on its active constraint
    t = -margin, so this mimics a solution inside the solver's noise of
    the re-check bound until the margin exceeds ``threshold``.
    """
    checked = []

    def certify(values, margin):
        checked.append(margin)
        t = float(values['t'])
        ok = t <= -margin and t <= -threshold
        return {'t': t}, ([] if ok else ['t<0']), t
    return certify, checked


def test_retry_at_the_stronger_margin_certifies():
    build, built = _problem(upper=10.0)
    certify, checked = _certify_needs(5e-3)
    result, failed, note = _solve_once(build, certify, 'CLARABEL', {}, 1e-4)
    # first attempt at 1e-4 (t = -1e-4 fails the 5e-3 need), retry at 1e-2
    assert built == pytest.approx([1e-4, 1e-4 * _RETRY_FACTOR])
    assert checked == pytest.approx([5e-5, 1e-4 * _RETRY_FACTOR / 2])
    assert failed == [] and note is None
    payload, margins, margin, name, status, _ = result
    assert margin == pytest.approx(1e-4 * _RETRY_FACTOR / 2)
    assert payload == pytest.approx(-1e-2, abs=1e-6)
    assert name == 'CLARABEL' and status == cp.OPTIMAL


def test_no_retry_when_the_first_attempt_certifies():
    build, built = _problem(upper=10.0)
    certify, checked = _certify_needs(0.0)
    result, failed, note = _solve_once(build, certify, 'CLARABEL', {}, 1e-4)
    assert built == [1e-4] and checked == [5e-5]
    assert result[2] == 5e-5 and failed == [] and note is None


def test_infeasible_problem_is_not_retried():
    build, built = _problem(upper=1e-6)      # t <= -1e-4 and t >= -1e-6
    certify, checked = _certify_needs(0.0)
    result, failed, note = _solve_once(build, certify, 'CLARABEL', {}, 1e-4)
    assert result is None and built == [1e-4] and checked == []
    assert note.startswith('CLARABEL: status infeasible')


def test_failed_retry_reports_both_attempts():
    # feasible at 1e-4, infeasible at 1e-2: the note names both outcomes
    build, built = _problem(upper=1e-3)
    certify, checked = _certify_needs(5e-3)
    result, failed, note = _solve_once(build, certify, 'CLARABEL', {}, 1e-4)
    assert result is None and failed == ['t<0']
    assert built == pytest.approx([1e-4, 1e-2])
    assert 'does not re-check for t<0' in note
    assert f'at {_RETRY_FACTOR:g}x margin: status infeasible' in note
