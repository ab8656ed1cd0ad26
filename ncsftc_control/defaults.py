# defaults.py - the package's default times, documented once
r"""Default times of the standard loop, in one place.

Every general function whose default is one of these times refers to the
constant here (and its docstring to this module), so changing a default is
one edit.

``DEFAULT_TAU1``
    Learning period :math:`\tau_1` of the observer's learning law (s).
``DEFAULT_H``
    Controller sampling period :math:`h` of a packet channel, and the sample
    period of the named scenarios' measurement noise (s).
``DEFAULT_DT``
    Sample time of a sampled (discrete-time) loop and of the batched engine
    (s).
``DEFAULT_STEP``
    Output sample step of a continuous-time run (s).
"""

__all__ = ['DEFAULT_TAU1', 'DEFAULT_H', 'DEFAULT_DT', 'DEFAULT_STEP']

#: Learning period tau1 of the learning law (s).
DEFAULT_TAU1 = 0.01

#: Controller sampling period h of a packet channel; noise sample period (s).
DEFAULT_H = 0.01

#: Sample time of sampled loops and of the batched engine (s).
DEFAULT_DT = 0.01

#: Output sample step of continuous-time runs (s).
DEFAULT_STEP = 0.01
