"""Fixed-size scratch arrays on the stack of a compiled kernel (numba intrinsics).

LLVM vectorises a loop that loads through an index array (``x[pj[k]]``, a *gather*) only if it can prove that
the loop's stores cannot overwrite what it loads. A scratch array from ``np.empty`` is, to LLVM, just another
pointer; one on the stack (an ``alloca`` that does not escape) provably aliases nothing else. The force kernel's
tiles (:mod:`quadrons.dem.forces`) live in such arrays.

Use inside an ``@njit`` function, with a size known at compile time (a module-level integer constant)::

    buf = numba.carray(stack_f64(SIZE), (SIZE,))

The array lives until the function returns (the ``alloca`` sits in the function's entry block, so calling this
in a loop does not grow the stack). Never return it or store it in another array. Contents are undefined until
written.
"""

from __future__ import annotations

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["stack_f64", "stack_i64"]


def _alloca(dtype, n):
    """Typing and lowering of a stack array of ``n`` (an integer literal) items of ``dtype``."""
    if not isinstance(n, types.IntegerLiteral):
        return None  # the size must be a compile-time constant
    size = n.literal_value

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_value_type(dtype), size=size)

    return types.CPointer(dtype)(n), codegen


@intrinsic
def stack_f64(typingctx, n):
    """A pointer to ``n`` float64 on the calling kernel's stack (``n`` a compile-time constant)."""
    return _alloca(types.float64, n)


@intrinsic
def stack_i64(typingctx, n):
    """A pointer to ``n`` int64 on the calling kernel's stack (``n`` a compile-time constant)."""
    return _alloca(types.int64, n)
