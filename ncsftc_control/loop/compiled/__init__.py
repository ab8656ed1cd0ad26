# compiled/__init__.py - the compiled engine: one kernel generated from a loop's blocks
r"""The compiled engine (``engine='compiled'``).

The loop's blocks declare their compiled form where they are built
(:func:`~ncsftc_control._batching.mark_compiled`): ``emit(cx, params)``
writes the block's outputs and next state as source text from the same
matrices and parameters its numpy functions use.  :func:`build_step`
composes the declarations in the evaluator's block order into one kernel
(runs as the inner loop, matrix entries as literals, zeros skipped, a held
input's products once per step), compiles it with numba (optional extra
``ncsftc_control[fast]``) and caches it on disk (:func:`cache_dir`).
A block without a compiled form makes the loop fall back to the numpy
engine with one :class:`CompiledFallbackWarning` naming the block.
See docs/compiled.md.
"""

from .engine import (
    ENGINES,
    CompiledFallbackWarning,
    CompiledStep,
    build_step,
    check_engine,
    run_steps,
    warn_fallback,
)
from .evaluators import CompiledEvaluator, CompiledStepper
from .kernel import cache_dir, require_numba

__all__ = ['CompiledEvaluator', 'CompiledStepper', 'ENGINES',
           'CompiledFallbackWarning', 'CompiledStep', 'build_step', 'check_engine',
           'run_steps', 'warn_fallback', 'cache_dir', 'require_numba']
