"""Arguments of a compiled call packed into one array of 64-bit words, unpacked in compiled code.

Numba's dispatcher unboxes every array an entry is given into a record of its own (the data,
shape and strides, and a reference to the Python array it allocates and, after the call, frees
under the GIL): about 0.1 us per array and 0.03 us per integer, each call. An entry that takes
a solver's workspace (dozens of arrays and C pointers) pays that at every step for arguments
that do not change between steps.

:func:`pack` writes such a value once, a nested tuple of integers, floats, booleans and
contiguous arrays, into one ``int64`` array: per integer, float (its bits) or boolean one word,
per array its address, shape and strides. :func:`unpacker` makes the intrinsic that rebuilds
the value in compiled code from those words, for a type fixed when the caller is compiled
(the *template*, :func:`template`): its arrays are views without a reference count, so the
unpacking costs a few loads, and the entry's dispatch one array.

The first word is the template's signature (:func:`signature`), and a compiled caller checks
it and the number of words (:func:`slots`) against the constants it was compiled with before it
unpacks: Numba's cache keys a kernel on its own source file, so a kernel cached before a
template changed (in another module) refuses the new words rather than reading them as the old
ones.

The arrays must outlive the calls: :class:`Packed` holds the value it was packed from (its
NumPy arrays; the owners of memory that the value holds only as addresses, C structs and
buffers of a solver, are the caller's to keep), and a caller keeps the :class:`Packed` as long
as it passes its ``words``. An unpacked array has no owner: compiled code must not return one
(or a view of one) to Python.
"""

from __future__ import annotations

import hashlib
from typing import Any, NamedTuple

import numpy as np
from numba import from_dtype, types
from numba.core import cgutils
from numba.extending import intrinsic
from numba.np.arrayobj import make_array, populate_array

from .errors import InvalidArgumentError

__all__ = ["Packed", "array", "pack", "signature", "slots", "template", "unpacker"]

#: The version of the words' layout, part of every :func:`signature`.
FORMAT = "lmpc-cvx/packing/1"


class Packed(NamedTuple):
    """A packed value: its ``words`` (what the compiled caller is given) and the value they point into.

    Attributes
    ----------
    words : ndarray of int64
        The template's :func:`signature`, then the value's integers, floats' bits, booleans, and
        its arrays' addresses, shapes and strides, depth first.
    value : tuple
        The value itself, which holds its arrays (and so the memory the words point to; not the
        memory that it holds only as addresses).
    """

    words: np.ndarray
    value: Any


def array(dtype: Any, ndim: int = 1) -> types.Array:
    """The template of a C-contiguous array of ``dtype`` and ``ndim`` dimensions.

    Parameters
    ----------
    dtype : numpy dtype or numba type
        The arrays' element type (``np.float64``, ``types.int32``).
    ndim : int
        Their number of dimensions.

    Returns
    -------
    numba.types.Array
        Mutable and aligned, as :func:`numba.typeof` types such an array.
    """
    scalar = dtype if isinstance(dtype, types.Type) else from_dtype(np.dtype(dtype))
    return types.Array(scalar, ndim, "C")


def template(*items: Any) -> types.BaseTuple:
    """The template of a tuple, typed as :func:`numba.typeof` types such a tuple.

    Parameters
    ----------
    *items : numba type
        The templates of its items: a tuple of items of one type is a ``UniTuple``, any other a
        ``Tuple``.

    Returns
    -------
    numba.types.BaseTuple
    """
    return types.BaseTuple.from_types(items)


def _members(ty: Any) -> tuple[Any, ...]:
    """The item templates of a tuple template."""
    return tuple(ty.types)


def slots(ty: Any) -> int:
    """How many words a value of template ``ty`` packs into (its :func:`signature`'s included).

    Parameters
    ----------
    ty : numba type
        The template.

    Returns
    -------
    int

    Raises
    ------
    InvalidArgumentError
        (a ``TypeError``) If ``ty`` has a leaf other than an integer, ``float64``, a boolean or a
        mutable, aligned, C-contiguous array.
    """
    return 1 + _words(ty)


def _words(ty: Any) -> int:
    if isinstance(ty, types.BaseTuple):
        return sum(_words(t) for t in _members(ty))
    if isinstance(ty, types.Array) and ty.layout == "C" and ty.mutable and ty.aligned:
        return 1 + 2 * ty.ndim
    if isinstance(ty, (types.Boolean, types.Integer)) or ty == types.float64:
        return 1
    raise InvalidArgumentError(
        f"a template of {ty} cannot be packed (tuples, mutable aligned C-contiguous arrays, int, float64, bool)"
    )


def signature(ty: Any) -> int:
    """The first word of a value of template ``ty``: 63 bits of the SHA-256 of the template and :data:`FORMAT`.

    Parameters
    ----------
    ty : numba type
        The template.

    Returns
    -------
    int
        In ``[0, 2**63)``; the same in every process for the same template.
    """
    slots(ty)
    digest = hashlib.sha256(f"{FORMAT} {ty}".encode()).digest()
    return int.from_bytes(digest[:8], "little") >> 1


def pack(value: Any, ty: Any) -> Packed:
    """``value`` packed for :func:`unpacker`'s intrinsic of template ``ty``.

    Parameters
    ----------
    value : tuple
        Nested tuples of ``int``, ``float``, ``bool`` and NumPy arrays, as ``ty`` has them.
    ty : numba type
        The template (:func:`template`, :func:`array`, ``types.int64``, ``types.float64``,
        ``types.boolean``).

    Returns
    -------
    Packed

    Raises
    ------
    InvalidArgumentError
        (a ``TypeError``) Naming the place in ``value`` (``value[1][3]``) of a leaf that does not
        match ``ty``: another kind or length, an integer out of the template's range, an array
        of another dtype or dimension, or one that is not C-contiguous, writeable and aligned.
    """
    words = [signature(ty)]
    _flatten(value, ty, words, "value")
    return Packed(np.array(words, dtype=np.int64), value)


def _flatten(value: Any, ty: Any, words: list[int], at: str) -> None:
    if isinstance(ty, types.BaseTuple):
        if not isinstance(value, tuple) or len(value) != len(ty):
            raise InvalidArgumentError(f"{at} must be a tuple of {len(ty)}, got {_kind(value)}")
        for i, (v, t) in enumerate(zip(value, _members(ty))):
            _flatten(v, t, words, f"{at}[{i}]")
    elif isinstance(ty, types.Array):
        if not isinstance(value, np.ndarray) or value.ndim != ty.ndim or _scalar(value.dtype) != ty.dtype:
            raise InvalidArgumentError(f"{at} must be a {ty.ndim}-d array of {ty.dtype}, got {_kind(value)}")
        flags = value.flags
        if not (flags.c_contiguous and flags.writeable and flags.aligned):
            raise InvalidArgumentError(
                f"{at} must be C-contiguous, writeable and aligned (strides {value.strides}, "
                f"writeable {flags.writeable}, aligned {flags.aligned})"
            )
        words.append(int(value.ctypes.data))
        words.extend(int(n) for n in value.shape)
        words.extend(int(s) for s in value.strides)
    elif isinstance(ty, types.Boolean):
        if not isinstance(value, (bool, np.bool_)):
            raise InvalidArgumentError(f"{at} must be a bool, got {_kind(value)}")
        words.append(int(bool(value)))
    elif isinstance(ty, types.Integer):
        if isinstance(value, (bool, np.bool_)) or not isinstance(value, (int, np.integer)):
            raise InvalidArgumentError(f"{at} must be an int, got {_kind(value)}")
        bits, signed = int(getattr(ty, "bitwidth")), bool(getattr(ty, "signed"))  # noqa: B009 (untyped in numba)
        low, high = (-(2 ** (bits - 1)), 2 ** (bits - 1)) if signed else (0, 2**bits)
        if not low <= int(value) < min(high, 2**63):
            raise InvalidArgumentError(f"{at} = {int(value)} is out of the range of {ty} (and of a 64-bit word)")
        words.append(int(value))
    elif ty == types.float64:
        if not isinstance(value, (float, np.floating)):
            raise InvalidArgumentError(f"{at} must be a float, got {_kind(value)}")
        words.append(int(np.float64(value).view(np.int64)))
    else:
        raise InvalidArgumentError(f"{at}: a template of {ty} cannot be packed (tuples, arrays, int, float, bool)")


def _scalar(dtype: np.dtype) -> Any:
    """Numba's type of a NumPy dtype, or ``None`` for one it has none of (a byte-swapped one)."""
    try:
        return from_dtype(dtype)
    except Exception:  # numba raises its own NotImplementedError's subclasses for these
        return None


def _kind(value: Any) -> str:
    if isinstance(value, np.ndarray):
        return f"a {value.ndim}-d array of {value.dtype}"
    if isinstance(value, tuple):
        return f"a tuple of {len(value)}"
    return type(value).__name__


def unpacker(ty: Any) -> Any:
    """The intrinsic ``unpack(words)`` that rebuilds a value of template ``ty`` from :func:`pack`'s words.

    The value's arrays are views of the packed arrays' memory (no reference count and no owner:
    the caller keeps the :class:`Packed`, and returns none of them to Python). The intrinsic
    trusts the words: a compiled caller checks ``words.shape[0] == slots(ty)`` and
    ``words[0] == signature(ty)`` first (both constants when it compiles).

    Parameters
    ----------
    ty : numba type
        The template.

    Returns
    -------
    intrinsic
        Of one argument, a 1-d ``int64`` array.
    """
    slots(ty)  # a template of another leaf fails here, not when a caller compiles

    def typer(typingctx: Any, words: Any) -> Any:
        if not (isinstance(words, types.Array) and words.ndim == 1 and words.dtype == types.int64):
            return None

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            data = make_array(words)(context, builder, value=args[0]).data
            at = [1]  # after the signature

            def word() -> Any:
                value = builder.load(cgutils.gep(builder, data, at[0]))
                at[0] += 1
                return value

            def build(t: Any) -> Any:
                if isinstance(t, types.BaseTuple):
                    return context.make_tuple(builder, t, [build(item) for item in _members(t)])
                if isinstance(t, types.Array):
                    pointer = builder.inttoptr(word(), context.get_data_type(t.dtype).as_pointer())
                    shape = [word() for _ in range(t.ndim)]
                    strides = [word() for _ in range(t.ndim)]
                    out = make_array(t)(context, builder)
                    itemsize = context.get_constant(types.intp, context.get_abi_sizeof(context.get_data_type(t.dtype)))
                    populate_array(
                        out,
                        data=pointer,
                        shape=cgutils.pack_array(builder, shape),
                        strides=cgutils.pack_array(builder, strides),
                        itemsize=itemsize,
                        meminfo=None,
                    )
                    return out._getvalue()
                if isinstance(t, types.Boolean):
                    return builder.icmp_unsigned("!=", word(), context.get_constant(types.int64, 0))
                if isinstance(t, types.Float):
                    return builder.bitcast(word(), context.get_value_type(types.float64))
                return context.cast(builder, word(), types.int64, t)

            return build(ty)

        return ty(words), codegen

    typer.__name__ = "unpack"
    return intrinsic(typer)
