"""One check of a packet channel's arguments, for the spec and the channel.

Reference: the messages of NetworkSpec and NetworkChannel before they shared
their check (each case below is the text both raised), so both must raise
the same error with the same message for the same bad argument.
"""

import pytest
from control.exception import ControlArgument

from ncsftc_control.network import Exponential, NetworkChannel, NetworkSpec

GOOD = {'delay': Exponential(1.0), 'loss': None, 'protocol': 'newest', 'h': 0.01,
        'max_age': None}

CASES = [
    ({'delay': 1.0}, TypeError, r'delay must be a DelayDistribution; received float'),
    ({'protocol': 'oldest'}, ValueError,
     r"protocol must be one of \['newest', 'last'\]; received 'oldest'"),
    ({'h': 0.0}, ValueError, r'h must be > 0; received 0.0'),
    ({'h': 'fast'}, ControlArgument, r'h must be a real number'),
    ({'max_age': -1.0}, ValueError, r'max_age must be > 0; received -1.0'),
    ({'loss': 1.5}, ValueError, r'loss'),
]


def _spec(**kw):
    args = {**GOOD, **kw}
    return NetworkSpec(args['delay'], loss=args['loss'], protocol=args['protocol'],
                       h=args['h'], max_age=args['max_age'])


def _channel(**kw):
    args = {**GOOD, **kw}
    return NetworkChannel(args['delay'], args['loss'], args['protocol'], args['h'], 0.01,
                          0, 0, args['max_age'])


@pytest.mark.parametrize('bad, exc, msg', CASES)
def test_spec_and_channel_raise_the_same(bad, exc, msg):
    with pytest.raises(exc, match=msg) as spec_err:
        _spec(**bad)
    with pytest.raises(exc, match=msg) as chan_err:
        _channel(**bad)
    assert str(spec_err.value) == str(chan_err.value)


def test_spec_may_leave_the_delay_to_the_model():
    assert _spec(delay=None).delay is None
    with pytest.raises(TypeError, match='delay must be a DelayDistribution; received NoneType'):
        _channel(delay=None)


def test_checked_values_are_kept():
    spec, chan = _spec(max_age=0.5, h=0.02), _channel(max_age=0.5, h=0.02)
    for obj in (spec, chan):
        assert obj.h == 0.02 and obj.max_age == 0.5 and obj.protocol == 'newest'
    assert spec.channel(_Model(), 0, 0, 0.01).max_age == 0.5


class _Model:
    lam = 1.0
