# loss.py - packet loss models of a network
"""Packet loss: none, independent (Bernoulli) or in bursts (Gilbert-Elliott).

Every loss model answers ``lost(seed, run, count)``: which of the first
`count` packets of realisation ``(seed, run)`` are lost, drawn from
``numpy.random.default_rng([seed, run, 1, chunk])`` in chunks, so a run is a
function of ``(seed, run)`` alone.
"""

import numbers

import numpy as np

from .._docs import inherit_docstrings
from .._validation import as_scalar

__all__ = ['NoLoss', 'BernoulliLoss', 'GilbertElliottLoss']

#: Random numbers are drawn in chunks of this many packets.
_CHUNK = 4096


def _probability(value, name):
    value = as_scalar(value, name)
    if not 0.0 <= value <= 1.0:
        raise ValueError(f"{name} must be a probability in [0, 1]; received "
                         f"{value!r}")
    return value


class NoLoss:
    """No packet is lost."""

    def __init_subclass__(cls, **kwargs):
        super().__init_subclass__(**kwargs)
        inherit_docstrings(cls, NoLoss, ('lost',))

    def lost(self, seed, run, count):
        """Flag which of the first `count` packets of run (seed, run) are lost.

        Parameters
        ----------
        seed : int
            Base seed of the realisation.
        run : int
            Run index.
        count : int
            Number of packets.

        Returns
        -------
        ndarray of bool, shape (count,)
            True for a lost packet; a function of (seed, run) alone, so the
            first packets' flags do not depend on `count`.

        """
        return np.zeros(count, dtype=bool)

    def __repr__(self):
        return "NoLoss()"


class BernoulliLoss(NoLoss):
    """Each packet is lost independently with probability `p`.

    Parameters
    ----------
    p : float
        Loss probability in [0, 1].

    """

    def __init__(self, p):
        self.p = _probability(p, 'p')

    def lost(self, seed, run, count):
        """See :meth:`NoLoss.lost`."""
        out = np.empty(count, dtype=bool)
        for c in range(-(-count // _CHUNK)):
            # the first n draws of the chunk's stream (draws are sequential)
            n = min(_CHUNK, count - c * _CHUNK)
            u = np.random.default_rng([seed, run, 1, c]).random(n)
            out[c * _CHUNK:c * _CHUNK + n] = u < self.p
        return out

    def __repr__(self):
        return f"BernoulliLoss({self.p:g})"


class GilbertElliottLoss(NoLoss):
    r"""Bursty loss: a two-state (good/bad) Markov chain over packets.

    From good the chain goes bad with probability `p_gb` per packet, from
    bad it recovers with probability `p_bg`; a packet is lost with
    probability `loss_good` in the good state and `loss_bad` in the bad
    state.  The stationary loss rate is :math:`(p_{bg} l_g + p_{gb} l_b) /
    (p_{gb} + p_{bg})`.  The chain starts in the good state.

    Parameters
    ----------
    p_gb, p_bg : float
        Transition probabilities in [0, 1] (`p_bg` > 0).
    loss_good, loss_bad : float, optional
        Loss probabilities in each state (default 0 and 1).

    """

    def __init__(self, p_gb, p_bg, loss_good=0.0, loss_bad=1.0):
        self.p_gb = _probability(p_gb, 'p_gb')
        self.p_bg = _probability(p_bg, 'p_bg')
        if self.p_bg == 0:
            raise ValueError("p_bg must be > 0 (the bad state must be left); "
                             "received 0")
        self.loss_good = _probability(loss_good, 'loss_good')
        self.loss_bad = _probability(loss_bad, 'loss_bad')

    @property
    def loss_rate(self):
        """Stationary loss probability."""
        tot = self.p_gb + self.p_bg
        return (self.p_bg * self.loss_good + self.p_gb * self.loss_bad) / tot

    def bad_states(self, seed, run, count):
        """Flag the packets of the first `count` sent in the bad state.

        Sojourns are geometric and drawn in fixed batches from
        ``default_rng([seed, run, 2])``, so the first packets' states do not
        depend on `count`.

        Parameters
        ----------
        seed : int
            Base seed of the realisation.
        run : int
            Run index.
        count : int
            Number of packets.

        Returns
        -------
        ndarray of bool, shape (count,)
            True where the channel is in its bad state for that packet.

        """
        rng = np.random.default_rng([seed, run, 2])
        bad = np.zeros(count, dtype=bool)
        pos = 0
        while pos < count:
            good_len = (rng.geometric(self.p_gb, 1024) if self.p_gb > 0
                        else np.full(1024, count + 1))
            bad_len = rng.geometric(self.p_bg, 1024)
            for gl, bl in zip(good_len, bad_len, strict=True):
                # Sojourns alternate good, bad, ... from packet 0 (good);
                # a geometric(p) sojourn ends with probability p per packet.
                pos += int(gl)
                if pos >= count:
                    break
                bad[pos:pos + int(bl)] = True
                pos += int(bl)
                if pos >= count:
                    break
        return bad

    def lost(self, seed, run, count):
        """See :meth:`NoLoss.lost`."""
        bad = self.bad_states(seed, run, count)
        out = np.empty(count)
        for c in range(-(-count // _CHUNK)):
            n = min(_CHUNK, count - c * _CHUNK)
            out[c * _CHUNK:c * _CHUNK + n] = np.random.default_rng(
                [seed, run, 1, c]).random(n)
        prob = np.where(bad, self.loss_bad, self.loss_good)
        return out < prob

    def __repr__(self):
        return (f"GilbertElliottLoss(p_gb={self.p_gb:g}, p_bg={self.p_bg:g}, "
                f"loss_good={self.loss_good:g}, loss_bad={self.loss_bad:g})")


def _as_loss(loss):
    if loss is None:
        return NoLoss()
    if isinstance(loss, NoLoss):
        return loss
    if isinstance(loss, numbers.Real) and not isinstance(loss, bool):
        return BernoulliLoss(_probability(loss, 'loss'))
    raise TypeError("loss must be None, a probability, BernoulliLoss or "
                    f"GilbertElliottLoss; received {type(loss).__name__}")
