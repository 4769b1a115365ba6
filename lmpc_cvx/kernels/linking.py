"""Calls of compiled kernels by address, so that a caller does not compile its callee again.

Numba compiles a kernel together with a copy of everything it calls: the callee's LLVM IR is
linked into the caller's module, optimized again and turned into machine code again, so a
large kernel called from an entry costs its compilation twice. A call by address does not:
the caller takes the callee's native entry point as an int64 (:func:`address`, read once per
process from the callee's compiled or cached code) and calls it with Numba's own calling
convention (:func:`by_address`), so the callee is compiled once, alone, and the caller stays
cacheable (an address is an ordinary argument, not a global).

The callee's argument types are read when the caller is compiled, its return type is declared
(so that compiling the caller does not compile the callee: the two may be compiled in two
processes, :mod:`lmpc_cvx.kernels.background`); the address must be of the callee compiled for
the same types, which :func:`address` takes as the ``typeof`` of the same Python objects, and
checks against the declared return type. The callees therefore take only arguments the caller itself was given
(the block, its layout, the settings tuple): their types are those of the caller's arguments
by construction.
"""

from __future__ import annotations

import inspect
from typing import Any

from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: The declared return type of each kernel called by address.
_RETURNS: dict[Any, Any] = {}


def declare(kernel: Any, restype: Any) -> None:
    """Declare what ``kernel`` returns, for :func:`address` to check (:func:`by_address` declares its kernel's).

    Parameters
    ----------
    kernel : numba Dispatcher
        A kernel called by address (through another's :func:`by_address` call of the same arguments).
    restype : numba type
        What it returns.
    """
    _RETURNS[kernel] = restype


def by_address(kernel: Any, restype: Any) -> Any:
    """An intrinsic ``call(address, *args)`` that calls ``kernel``'s native code at ``address``.

    The intrinsic takes the kernel's own number of arguments (not a starred tuple, which Numba
    would build at each call, with a reference count per array).

    Parameters
    ----------
    kernel : numba Dispatcher
        The callee.
    restype : numba type
        What it returns (:func:`address` checks it on the compiled callee).

    Returns
    -------
    intrinsic
        ``call(address, *args)`` returns what ``kernel(*args)`` returns, and raises what it raises.
    """
    declare(kernel, restype)

    def typed(address: Any, args: tuple[Any, ...]) -> Any:
        argtys = tuple(types.unliteral(a) for a in args)

        def codegen(context: Any, builder: Any, signature: Any, llargs: Any) -> Any:
            fnty = context.call_conv.get_function_type(restype, argtys)
            fn = builder.inttoptr(llargs[0], fnty.as_pointer())
            status, result = context.call_conv.call_function(builder, fn, restype, argtys, llargs[1:])
            with cgutils.if_unlikely(builder, status.is_error):
                context.call_conv.return_status_propagate(builder, status)
            return result

        return restype(types.int64, *argtys), codegen

    names = ", ".join(inspect.signature(kernel.py_func).parameters)
    namespace = {"typed": typed}
    exec(f"def typer(typingctx, address, {names}):\n    return typed(address, ({names},))\n", namespace)
    typer = namespace["typer"]
    typer.__name__ = f"call_{kernel.py_func.__name__}"
    return intrinsic(typer)


def address(kernel: Any, argtypes: tuple[Any, ...]) -> int:
    """The native entry point of ``kernel`` compiled for ``argtypes`` (compiled or loaded from the cache).

    Parameters
    ----------
    kernel : numba Dispatcher
        The callee.
    argtypes : tuple of numba types
        Its argument types (``numba.typeof`` of the arguments the caller passes on).

    Returns
    -------
    int
        The address, for :func:`by_address`'s call.

    Raises
    ------
    TypeError
        If the compiled kernel does not return the type :func:`by_address` declared.
    """
    kernel.compile(argtypes)
    cres = kernel.overloads[argtypes]
    declared = _RETURNS.get(kernel)
    if declared is not None and cres.signature.return_type != declared:
        raise TypeError(
            f"{kernel.py_func.__qualname__} returns {cres.signature.return_type}, not the declared {declared}"
        )
    return int(cres.library.get_pointer_to_function(cres.fndesc.llvm_func_name))


def _optimize_size(typingctx: Any) -> Any:
    """``optimize_size()``: compile the calling kernel for size (LLVM's ``optsize``), not for speed."""

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        builder.function.attributes.add("optsize")
        return context.get_dummy_value()

    return types.void(), codegen


#: Called first in a kernel of glue code (copies, checks, a few calls), it tells LLVM to keep the
#: kernel's code small: no unrolling or vectorizing of its loops, so about a third of the IR to
#: optimize and compile. A kernel whose loops are hot does not call it.
optimize_size: Any = intrinsic(_optimize_size)
