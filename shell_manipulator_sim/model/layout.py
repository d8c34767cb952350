"""Flat float64 records of the compiled code, each declared once as named fields with sizes.

The compiled model passes its records (the header P, the outputs `aux`, the solver's statistics, ...) as
plain float vectors: numba is fastest on them, and a vector crosses the Python/numba border for free. A
`Layout` declares one such record as an ordered list of fields; from it come the offsets, the total size and
the column names. The kernels index a record through `layout.at`, a namedtuple of plain ints kept in a
module global (`OUT = OUTPUTS.at`, then `aux[OUT.gap + k]`): numba freezes a global namedtuple at compile
time, so `OUT.gap` is the same integer constant in the machine code as a literal (checked: identical
assembly). Adding a field is one line in the declaration; every reader follows.
"""
from __future__ import annotations

from collections import namedtuple
from typing import NamedTuple


class Field(NamedTuple):
    """One field: `name` (the offset's name in `Layout.at`) and the names of its `size` elements."""

    name: str
    elements: tuple[str, ...]

    @property
    def size(self) -> int:
        return len(self.elements)


def field(name: str, *elements: str, size: int | None = None) -> Field:
    """A field of one element named `name` (no `elements`), of the named `elements`, or of `size` elements
    named name_0, name_1, ..."""
    if elements and size is not None:
        raise ValueError(f"field {name}: give element names or a size, not both")
    if not elements:
        elements = (name,) if size is None else tuple(f"{name}_{i}" for i in range(size))
    return Field(name, tuple(elements))


class Layout:
    """A record of consecutive fields: `at` (field name -> offset), `size`, `names` (one per element)."""

    def __init__(self, record: str, fields: list[Field] | tuple[Field, ...]):
        self.record = record
        self.fields = tuple(fields)
        offsets = []
        offset = 0
        for f in self.fields:
            offsets.append(offset)
            offset += f.size
        self.offsets = tuple(offsets)
        self.size = offset
        self.names = tuple(name for f in self.fields for name in f.elements)
        field_names = [f.name for f in self.fields]
        if len(set(field_names)) != len(field_names):
            raise ValueError(f"{record}: a field name is used twice")
        if len(set(self.names)) != len(self.names):
            raise ValueError(f"{record}: an element name is used twice")
        self.at = namedtuple(f"{record.title().replace('_', '')}Offsets", field_names)(*offsets)

    def slice(self, name: str) -> slice:
        """The elements of field `name`."""
        i = self.at._fields.index(name)
        return slice(self.offsets[i], self.offsets[i] + self.fields[i].size)

    def index(self, element: str) -> int:
        """The position of one element by its name (e.g. 'gap_right')."""
        return self.names.index(element)

    def __len__(self) -> int:
        return self.size

    def __repr__(self) -> str:
        return f"Layout({self.record!r}, {self.size} elements: {', '.join(self.at._fields)})"
