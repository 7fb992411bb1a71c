"""Flat parameter and state layouts of the compiled controller blocks, declared once.

A compiled block reads its parameters (and keeps its memory) in a flat float64 array, as the
simulator's controller interface requires. Each block declares its array once as ordered
(name, size) fields; the offsets the kernels use and the names a person reads both come
from that one declaration (as Drake's rod2d does with its state vector).
"""

from __future__ import annotations

import numpy as np


class Layout:
    """Ordered named fields of a flat float64 array.

    >>> L = Layout("demo", [("kp", 3), ("kd", 3)])
    >>> L.kp, L.kd, L.size
    (0, 3, 6)
    """

    def __init__(self, name: str, fields: list[tuple[str, int]]) -> None:
        self.name = name
        self.fields: dict[str, tuple[int, int]] = {}
        off = 0
        for fname, size in fields:
            if fname in self.fields or size < 1:
                raise ValueError(f"{name}: bad field {fname!r} ({size})")
            self.fields[fname] = (off, size)
            off += size
        self.size = off

    def __getattr__(self, fname: str) -> int:
        try:
            return self.__dict__["fields"][fname][0]
        except KeyError:
            raise AttributeError(fname) from None

    def slice(self, fname: str) -> slice:
        off, size = self.fields[fname]
        return slice(off, off + size)

    def names(self) -> list[str]:
        """One name per entry: `field` or `field[i]`."""
        out: list[str] = []
        for fname, (_, size) in self.fields.items():
            out += [fname] if size == 1 else [f"{fname}[{i}]" for i in range(size)]
        return out

    def zeros(self) -> np.ndarray:
        return np.zeros(self.size)

    def pack(self, values: dict[str, object], base: np.ndarray | None = None) -> np.ndarray:
        """An array of this layout with `values` (name -> scalar or array) filled in."""
        a = self.zeros() if base is None else np.array(base, dtype=float)
        for fname, v in values.items():
            sl = self.slice(fname)
            a[sl] = np.asarray(v, dtype=float).ravel()
        return a

    def columns(self, a: np.ndarray) -> dict[str, np.ndarray]:
        """The columns of rows of this layout (N, size) by name: (N,) for a field of one
        entry, (N, k) for one of k."""
        return {f: a[:, off] if size == 1 else a[:, off:off + size]
                for f, (off, size) in self.fields.items()}

    def unpack(self, a: np.ndarray) -> dict[str, np.ndarray | float]:
        out: dict[str, np.ndarray | float] = {}
        for fname, (off, size) in self.fields.items():
            out[fname] = float(a[off]) if size == 1 else np.array(a[off:off + size])
        return out
