"""solvers.packing: a nested value packed into 64-bit words and rebuilt in compiled code, leaf for leaf."""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import pytest

numba = pytest.importorskip("numba", reason="the packed words are unpacked in compiled code")
from numba import njit, types  # noqa: E402

from solvers.packing import array, pack, signature, slots, template, unpacker  # noqa: E402

TEMPLATE = template(
    array(np.float64),
    template(types.int64, types.float64, types.boolean, types.float64),
    array(np.int64, 2),
    template(array(np.bool_), array(np.int32)),
    template(*[types.int64] * 3),
)
unpack = unpacker(TEMPLATE)


@njit
def _leaves(words: Any) -> Any:
    """The unpacked value's leaves (copies), and the first float array written through its view."""
    x, (i, f, flag, g), table, (mask, small), ints = unpack(words)
    x[0] = -7.5  # written into the packed array's memory
    return x.copy(), i, f, flag, g, table.copy(), table.strides, mask.copy(), small.copy(), ints


def _value() -> Any:
    table = np.arange(24, dtype=np.int64).reshape(4, 6)
    return (
        np.linspace(0.0, 1.0, 5),
        (-(2**62), -0.0, True, math.inf),
        table[1:3],  # a C-contiguous view of rows
        (np.array([True, False, True]), np.array([3, -4], dtype=np.int32)),
        (1, 2, 2**40),
    )


def test_every_leaf_comes_back_and_arrays_are_views_of_the_packed_memory() -> None:
    """Integers (at 2**62), floats (their bits: -0.0 and inf), booleans, and arrays of four dtypes
    and two dimensions come back as packed; the rows' view keeps its shape and strides; a write
    through an unpacked array lands in the packed one."""
    value = _value()
    packed = pack(value, TEMPLATE)
    assert packed.words.dtype == np.int64 and packed.words.shape == (slots(TEMPLATE),)
    x, i, f, flag, g, table, strides, mask, small, ints = _leaves(packed.words)
    assert np.array_equal(x[1:], value[0][1:]) and value[0][0] == -7.5 == x[0]
    assert i == -(2**62) and math.copysign(1.0, f) == -1.0 and f == 0.0 and flag is True and g == math.inf
    assert np.array_equal(table, value[2]) and strides == value[2].strides
    assert np.array_equal(mask, value[3][0]) and np.array_equal(small, value[3][1])
    assert ints == (1, 2, 2**40)
    assert packed.value is value  # the value, and so its arrays, live as long as the words


@pytest.mark.parametrize(
    ("place", "replacement", "message"),
    [
        ((0,), np.zeros(5, dtype=np.float32), r"value\[0\] must be a 1-d array of float64"),
        ((0,), np.zeros((5, 1)), r"value\[0\] must be a 1-d array of float64, got a 2-d array"),
        ((0,), np.zeros(10)[::2], r"value\[0\] must be C-contiguous"),
        ((1, 0), True, r"value\[1\]\[0\] must be an int, got bool"),
        ((1, 1), 1, r"value\[1\]\[1\] must be a float, got int"),
        ((1, 2), 1, r"value\[1\]\[2\] must be a bool, got int"),
        ((4,), (1, 2), r"value\[4\] must be a tuple of 3, got a tuple of 2"),
        ((3,), np.zeros(3), r"value\[3\] must be a tuple of 2, got a 1-d array of float64"),
    ],
)
def test_a_leaf_that_does_not_match_the_template_is_named(
    place: tuple[int, ...], replacement: Any, message: str
) -> None:
    """A leaf of another kind, dtype, dimension, length or layout is refused with its place."""
    value = list(_value())
    if len(place) == 1:
        value[place[0]] = replacement
    else:
        inner = list(value[place[0]])
        inner[place[1]] = replacement
        value[place[0]] = tuple(inner)
    with pytest.raises(TypeError, match=message):
        pack(tuple(value), TEMPLATE)


@pytest.mark.parametrize(
    "leaf", [types.float32, types.Array(types.float64, 1, "A"), types.none, types.unicode_type], ids=str
)
def test_a_template_of_another_leaf_is_refused_when_made(leaf: Any) -> None:
    """``slots`` and ``unpacker`` refuse a template whose leaves the words cannot hold, before any caller compiles."""
    with pytest.raises(TypeError, match="cannot be packed"):
        slots(template(types.int64, leaf))
    with pytest.raises(TypeError, match="cannot be packed"):
        unpacker(template(types.int64, leaf))


def test_slots_count_a_word_per_scalar_and_one_plus_two_per_dimension_per_array() -> None:
    """An array of ``d`` dimensions packs its address, shape and strides: ``1 + 2 d`` words."""
    assert slots(TEMPLATE) == 1 + 3 + 4 + 5 + (3 + 3) + 3  # the signature first
    assert len(pack(_value(), TEMPLATE).words) == slots(TEMPLATE)


def test_the_first_word_is_the_templates_signature() -> None:
    """The words start with the template's signature, which differs between templates (a kernel
    compiled for one refuses the other's words) and is a non-negative 63-bit integer."""
    other = template(array(np.float64), template(types.int64, types.float64, types.boolean, types.float64))
    words = pack(_value(), TEMPLATE).words
    assert words[0] == signature(TEMPLATE) != signature(other)
    assert 0 <= signature(TEMPLATE) < 2**63 and signature(TEMPLATE) == signature(TEMPLATE)


def test_arrays_that_compiled_code_could_not_use_as_the_template_types_them_are_refused() -> None:
    """A read-only array (the template's are writeable), an unaligned one and a byte-swapped one
    (no Numba type) are refused by name, as are integers out of the template's range."""
    value = list(_value())
    readonly = np.linspace(0.0, 1.0, 5)
    readonly.flags.writeable = False
    unaligned = np.frombuffer(bytearray(41), dtype=np.float64, count=5, offset=1)
    swapped = np.zeros(5, dtype=">f8")
    for bad, message in ((readonly, "writeable False"), (unaligned, "aligned False"), (swapped, "got a 1-d array")):
        value[0] = bad
        with pytest.raises(TypeError, match=rf"value\[0\] must be .*{message}"):
            pack(tuple(value), TEMPLATE)
    value[0] = np.zeros(5)
    for wrong in (2**63, -(2**63) - 1):
        value[4] = (1, 2, wrong)
        with pytest.raises(TypeError, match=r"value\[4\]\[2\] = .* is out of the range of int64"):
            pack(tuple(value), TEMPLATE)
    small = template(types.int32)
    with pytest.raises(TypeError, match="out of the range of int32"):
        pack((2**40,), small)
    assert pack((-(2**31),), small).words[1] == -(2**31)
