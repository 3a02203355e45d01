"""The monotonic clock and an absolute sleep for compiled (numba ``nogil``) loops.

A loop that runs off the interpreter cannot call :func:`time.monotonic_ns` or
:func:`time.sleep`: both take the interpreter, which another thread may hold for hundreds of
microseconds (a 10 kHz period is 100 us). These numba intrinsics call the C library
directly, by name, from nopython code:

* :func:`monotonic_ns` -> ``clock_gettime(CLOCK_MONOTONIC)`` [ns] (the clock
  :func:`time.monotonic_ns` reads);
* :func:`sleep_until_ns` -> ``clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, t)``: sleep
  until the absolute time ``t`` [ns] (no drift from computing a relative interval);
* :func:`data_pointer` -> the typed data pointer of an array, as the first-class C functions
  of a compiled drive take their state (:mod:`hls_controller.drive`);
* :func:`release_fence` -> a release fence: the stores before it are visible to another
  thread before those after it (a ring's slots before its count; on x86 this only keeps
  the compiler from reordering them).

They are symbols resolved when the code is loaded, not addresses baked into it, so the
functions that use them can be cached (``cache=True``) like any other numba function.
Linux (glibc) only, as ``SCHED_FIFO`` is.
"""

from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

__all__ = ["data_pointer", "monotonic_ns", "release_fence", "sleep_until_ns"]

_CLOCK_MONOTONIC = 1
_TIMER_ABSTIME = 1
_NS_PER_S = 1_000_000_000
_I32 = ir.IntType(32)
_I64 = ir.IntType(64)
# struct timespec {time_t tv_sec; long tv_nsec;} on 64-bit Linux.
_TIMESPEC = ir.LiteralStructType([_I64, _I64])


def _field(builder, timespec, index: int):
    return builder.gep(timespec, [ir.Constant(_I32, 0), ir.Constant(_I32, index)])


@intrinsic
def monotonic_ns(typingctx):
    """``monotonic_ns() -> int64``: CLOCK_MONOTONIC now [ns], from nopython code."""

    def codegen(context, builder, signature, args):
        clock_gettime = cgutils.get_or_insert_function(
            builder.module, ir.FunctionType(_I32, [_I32, _TIMESPEC.as_pointer()]), "clock_gettime"
        )
        timespec = cgutils.alloca_once(builder, _TIMESPEC)
        builder.call(clock_gettime, [ir.Constant(_I32, _CLOCK_MONOTONIC), timespec])
        seconds = builder.load(_field(builder, timespec, 0))
        nanoseconds = builder.load(_field(builder, timespec, 1))
        return builder.add(builder.mul(seconds, ir.Constant(_I64, _NS_PER_S)), nanoseconds)

    return types.int64(), codegen


@intrinsic
def sleep_until_ns(typingctx, due_ns):
    """``sleep_until_ns(due_ns: int64) -> int32``: sleep until CLOCK_MONOTONIC reads ``due_ns``.

    Returns ``clock_nanosleep``'s result: 0, or an error number (EINTR: a signal woke it
    early; the caller checks the clock anyway)."""
    if not isinstance(due_ns, types.Integer):
        return None

    def codegen(context, builder, signature, args):
        clock_nanosleep = cgutils.get_or_insert_function(
            builder.module,
            ir.FunctionType(_I32, [_I32, _I32, _TIMESPEC.as_pointer(), _TIMESPEC.as_pointer()]),
            "clock_nanosleep",
        )
        due = context.cast(builder, args[0], signature.args[0], types.int64)
        timespec = cgutils.alloca_once(builder, _TIMESPEC)
        billion = ir.Constant(_I64, _NS_PER_S)
        builder.store(builder.sdiv(due, billion), _field(builder, timespec, 0))
        builder.store(builder.srem(due, billion), _field(builder, timespec, 1))
        return builder.call(
            clock_nanosleep,
            [
                ir.Constant(_I32, _CLOCK_MONOTONIC),
                ir.Constant(_I32, _TIMER_ABSTIME),
                timespec,
                _TIMESPEC.as_pointer()(None),
            ],
        )

    return types.int32(due_ns), codegen


@intrinsic
def data_pointer(typingctx, array):
    """``data_pointer(a) -> CPointer(a.dtype)``: the data of a C-contiguous array, typed."""
    if not isinstance(array, types.Array):
        return None

    def codegen(context, builder, signature, args):
        return context.make_array(signature.args[0])(context, builder, args[0]).data

    return types.CPointer(array.dtype)(array), codegen


@intrinsic
def release_fence(typingctx):
    """``release_fence()``: stores before it become visible to other threads before stores after it."""

    def codegen(context, builder, signature, args):
        builder.fence("release")
        return context.get_dummy_value()

    return types.none(), codegen
