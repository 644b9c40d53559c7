"""Named slots of the compiled kernels' flat float64 arrays, each layout declared once.

The kernels (:mod:`.kernel`, :mod:`abgs_ros.control.slip_kernel`) run on flat arrays
because numba compiles ``p[P_M]`` with a module-level int ``P_M`` to one load: numba
freezes a global int into the code it compiles, as if it were a literal, where a dict
or an object would cost a call per parameter.  Each array's index constants are
declared once, in order, by assignment from a :class:`Slots` allocator::

    _slots = Slots(globals())
    P_M, P_G = _slots.take(2)       # one slot each
    P_H = _slots.one()
    P_WHEEL_X = _slots.block(4)     # four slots (FL, FR, RL, RR); the first one's index
    PARAMETERS = _slots.layout("P_")

The allocator hands out consecutive indices (none is written by hand, so none can be
given twice or skipped), and :meth:`Slots.layout` reads the names back from the module
in the order they were assigned: the name is written once, where a linter, mypy, an
editor and numba all see an ordinary global int (a tuple of names turned into globals
at import would hide them from ruff and mypy, which would then call every use of one
undefined).  The :class:`Layout` it returns is
what the rest derives from: the array's size, and its packing from values by name
(:meth:`Layout.pack`), which refuses a missing or an unknown name, so that no slot is
left at zero by omission.  Adding a slot is one name in the declaration and its value
where the array is packed; the slots after it move by themselves.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping, Sequence

import numpy as np

#: a declared field: a name (one slot) or (name, size) (a block of slots)
Field = str | tuple[str, int]
#: what :meth:`Layout.pack` takes for a name: a number, or a block's numbers
Value = float | Sequence[float] | np.ndarray


class Layout:
    """Consecutive slots of a flat array, in declaration order; constants ``prefix + name``."""

    def __init__(self, prefix: str, fields: Iterable[Field]):
        self.prefix = prefix
        self.offsets: dict[str, int] = {}
        self.sizes: dict[str, int] = {}
        offset = 0
        for field in fields:
            name, size = (field, 1) if isinstance(field, str) else field
            if not (name.isidentifier() and name.isupper()):
                raise ValueError(f"layout {prefix!r}: {name!r} is not an upper-case identifier")
            if name in self.offsets:
                raise ValueError(f"layout {prefix!r}: {prefix}{name} declared twice")
            if type(size) is not int or size < 1:
                raise ValueError(f"layout {prefix!r}: {prefix}{name} has size {size!r}")
            self.offsets[name] = offset
            self.sizes[name] = size
            offset += size
        self.size = offset

    @property
    def names(self) -> tuple[str, ...]:
        return tuple(self.offsets)

    def constants(self) -> dict[str, int]:
        """``{prefix + name: index of its first slot}``, as the module defines them."""
        return {self.prefix + name: offset for name, offset in self.offsets.items()}

    def slot(self, name: str) -> slice:
        """The slots of ``name`` (one, or its block)."""
        start = self.offsets[name]
        return slice(start, start + self.sizes[name])

    def pack(self, values: Mapping[str, Value]) -> np.ndarray:
        """The float64 array of ``values`` by name (without the prefix; a block takes a
        sequence of its size); every declared name must be given, and no other."""
        missing = [n for n in self.offsets if n not in values]
        unknown = [n for n in values if n not in self.offsets]
        if missing or unknown:
            raise KeyError(f"layout {self.prefix!r}: missing {missing}, unknown {unknown}")
        out = np.empty(self.size)
        for name, offset in self.offsets.items():
            value, size = values[name], self.sizes[name]
            if isinstance(value, Sequence | np.ndarray):
                if len(value) != size:
                    raise ValueError(f"{self.prefix}{name}: {len(value)} values for {size} slots")
                out[offset : offset + size] = value
            elif size == 1:
                out[offset] = value
            else:
                raise ValueError(f"{self.prefix}{name}: one value for {size} slots")
        return out


class Slots:
    """Consecutive indices for the names a module assigns them to, in order; see above.

    ``namespace`` is the module's ``globals()``: :meth:`layout` takes the names bound
    in it since the allocator was made, which must be exactly the slots handed out."""

    def __init__(self, namespace: dict):
        self._namespace = namespace
        self._before = set(namespace)
        self._sizes: list[int] = []
        self.size = 0

    def block(self, size: int) -> int:
        """``size`` consecutive slots for one name: the index of the first."""
        if type(size) is not int or size < 1:
            raise ValueError(f"a block of {size!r} slots")
        self._sizes.append(size)
        self.size += size
        return self.size - size

    def one(self) -> int:
        """One slot for one name: its index."""
        return self.block(1)

    def take(self, count: int) -> tuple[int, ...]:
        """One slot each for ``count`` names (unpacked into exactly that many)."""
        return tuple(self.block(1) for _ in range(count))

    def layout(self, prefix: str) -> Layout:
        """The layout of the names assigned since: each must start with ``prefix`` and hold
        the next index handed out (a name assigned twice leaves a slot without one)."""
        names = [
            n for n, value in self._namespace.items() if n not in self._before and value is not self
        ]
        fields: list[Field] = []
        offset = 0
        for name, size in zip(names, self._sizes, strict=False):
            value = self._namespace[name]
            if not name.startswith(prefix) or type(value) is not int or value != offset:
                raise ValueError(
                    f"layout {prefix!r}: {name} = {value!r} where the index "
                    f"{offset} of a {prefix}* name was due"
                )
            fields.append((name[len(prefix) :], size))
            offset += size
        if len(names) != len(self._sizes):
            raise ValueError(
                f"layout {prefix!r}: {len(self._sizes)} slots handed out, "
                f"{len(names)} names bound ({names}): a name declared twice?"
            )
        return Layout(prefix, fields)
