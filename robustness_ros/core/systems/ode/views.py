"""Arrays without reference counting inside compiled code.

A compiled function that calls another one it does not inline passes every array argument
with an atomic incref/decref; for an ODE right-hand side called four times per RK4 step
that made a whole step 2-3x slower (measured 109 vs 43 ns per pendulum step). The kernel
therefore hands the system's functions views that carry no meminfo: a ``carray`` over the
array's address. A view must not outlive the array it looks at. Small work arrays live on
the stack (:func:`stack2`), where no store through another pointer can reach them.
"""

from __future__ import annotations

from numba import carray, njit, types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def _pointer(typingctx, address, like):
    """The integer ``address`` as a pointer to ``like``'s dtype (cacheable, unlike ctypes casts)."""
    sig = types.CPointer(like.dtype)(address, like)

    def codegen(context, builder, signature, args):
        return builder.inttoptr(args[0], context.get_value_type(signature.return_type))

    return sig, codegen


@intrinsic
def _stack_pair(typingctx, like):
    """A pointer to two entries of ``like``'s dtype on the calling function's stack."""
    sig = types.CPointer(like.dtype)(like)

    def codegen(context, builder, signature, args):
        return cgutils.alloca_once(builder, context.get_data_type(like.dtype), size=2)

    return sig, codegen


@njit(inline="always")
def stack2(like):
    """A 2-entry 1-D work array of ``like``'s dtype on the stack (valid in the function it is
    inlined into). No other pointer can reach it, so the compiler may keep it in registers."""
    return carray(_stack_pair(like), 2)


@njit(inline="always")
def view(a):
    """``a`` without its meminfo."""
    return carray(_pointer(a.ctypes.data, a), a.shape)


@njit(inline="always")
def row(w, i):
    """Row ``i`` of the 2-D array ``w`` as a 1-D view without meminfo."""
    s = w.shape[1]
    return carray(_pointer(w.ctypes.data + i * s * w.itemsize, w), s)


@njit
def keep_alive(a):
    """A use of ``a`` after the loops that use views of it, so it is not freed before."""
    return a.shape[0]
