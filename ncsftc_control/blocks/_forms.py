# _forms.py - the compiled forms of the exogenous block's seeded signals
r"""Compiled forms (:func:`~ncsftc_control._batching.mark_compiled`) of the
exogenous block of :mod:`~ncsftc_control.blocks.faults`: its fault profiles
(each profile's own ``_source``), its seeded disturbance and its noise.

* :class:`~ncsftc_control.blocks.faults.SinusoidalDisturbance`:
  :math:`d = E_d \sum_k a_k \sin(\omega_k t + \phi_k)` from the same
  amplitudes, frequencies and phases (the cosines and sines of the runs'
  phases array arguments of the kernel);
* :class:`~ncsftc_control.blocks.faults.GaussianNoise`: the samples drawn by
  its own ``samples`` (the same stream), handed to the kernel for each block
  of steps.
"""

import numpy as np

from .._batching import NotCompilableError, lit

__all__ = []


def disturbance_source(sig, cx):
    """Names of the disturbance ``sig(t)`` of each run in a generated kernel.

    Each sinusoid as ``sin(w t) cos(phi) + cos(w t) sin(phi)``: the sine and
    cosine of ``w t`` once per step, those of the runs' phases once per chunk
    (equal to ``sin(w t + phi)`` to a few units in the last place).
    """
    phases = sig.phases if sig.runs is not None else sig.phases[..., None]
    cph, sph = cx.data(np.cos(phases)), cx.data(np.sin(phases))     # (r, K, R)
    wt = [cx.let(f'{lit(w)}*t', step=True) for w in sig.omegas]
    sw = [cx.let(f'math.sin({a})', step=True) for a in wt]
    cw = [cx.let(f'math.cos({a})', step=True) for a in wt]
    s = []
    for c in range(phases.shape[0]):
        sines = [cx.let(f'{sw[q]}*{cph}[{c}, {q}, r] + {cw[q]}*{sph}[{c}, {q}, r]')
                 for q in range(len(wt))]
        s.append(cx.lin(sig.amplitudes[None, :], sines)[0])
    return cx.lin(sig.Ed, s)


def noise_source(sig, cx):
    """Names of the noise ``sig(t)`` of each run in a generated kernel (sampled time)."""
    if cx.dt == 0:
        raise NotCompilableError(
            "the measurement noise has a compiled form in sampled time only "
            "(its samples are handed to the kernel per block of steps)")
    def fill(times):
        k = sig._index(times)
        for c in np.unique(k // sig._CHUNK):      # each chunk drawn once, whole
            sig._chunk(int(c), sig._CHUNK)
        out = sig.samples(k)                      # (n, p) or (n, p, R)
        return out if sig.runs is not None else out[..., None]
    feed = cx.feed(fill)
    return [cx.let(f'{feed}[kk, {i}, r]') for i in range(sig.p)]


def fault_block_form(name, profiles, forms, disturbance, noise):
    """The ``emit(cx, params)`` of the exogenous block (``create_fault_iosystem``).

    `forms` maps the signal classes with a compiled form to their source
    function (``source(sig, cx) -> names``).
    """
    def emit(cx, params):
        scale = params.get('fault_scale', 1.0)
        out = [cx.let(f'{lit(scale)}*{prof._source("t")}', step=True)
               for prof in profiles]
        for what, sig in (('disturbance', disturbance), ('noise', noise)):
            if sig is not None:
                source = forms.get(type(sig))
                if source is None:
                    raise NotCompilableError(
                        f"block {name!r}: the {what} {type(sig).__name__} "
                        "declares no compiled form")
                out += source(sig, cx)
        cx.set_outputs(out)
    return emit

