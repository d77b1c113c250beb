"""Calling a generated chain function by its address from numba code (imports numba).

`call_chain(addr, q, v, tau, mf, mode, a, info)` calls the C function at ``addr`` (the
``cfunc.address`` of `pegasus.integration.codegen.chain_dynamics`) with the data pointers of
seven float64 arrays. An address is an int64 in the packed parameters, so that the kernels are
compiled (and cached) once for every robot, and a call from Python costs no more than with
plain arrays (a first-class function value in the tuple costs ~200 us per call to type).
"""

from __future__ import annotations

from typing import Any

from llvmlite import ir
from numba import types
from numba.core.extending import intrinsic


@intrinsic
def call_chain(typingctx: Any, addr: Any, q: Any, v: Any, tau: Any, mf: Any, mode: Any,
               a: Any, info: Any) -> Any:
    arrays = (q, v, tau, mf, mode, a, info)
    if not isinstance(addr, types.Integer) or not all(
        isinstance(x, types.Array) and x.dtype == types.float64 for x in arrays
    ):
        return None
    sig = types.void(addr, *arrays)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> None:
        dptr = ir.DoubleType().as_pointer()
        fnty = ir.FunctionType(ir.VoidType(), [dptr] * len(arrays))
        fn = builder.inttoptr(args[0], fnty.as_pointer())
        ptrs = [
            context.make_array(ty)(context, builder, value).data
            for ty, value in zip(signature.args[1:], args[1:], strict=True)
        ]
        builder.call(fn, ptrs)

    return sig, codegen
