"""Chunk planning: split a sweep's grid into rectangular chunks, one dask task each (pure)."""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from catalogs import _schema as S

from .spec import SweepSpec

__all__ = ["Chunk", "plan_chunks", "iter_chunks", "chunk_at", "task_key"]


@dataclass(frozen=True, eq=False)
class Chunk:
    """One rectangular block of the grid, computed by one task and stored as one zarr chunk.

    Attributes
    ----------
    index : (int, int)
        Position in the chunk grid (row, column).
    slices : (slice, slice)
        The block's region in the grid (step 1, chunk-aligned).
    values : (ndarray, ndarray)
        The axis values of the block along each axis.
    names : (str, str)
        The swept parameters (axis 0, axis 1).
    key : str
        Explicit dask task key, unique per sweep name, spec fingerprint and chunk.
    """

    index: tuple[int, int]
    slices: tuple[slice, slice]
    values: tuple[np.ndarray, np.ndarray]
    names: tuple[str, str]
    key: str

    @property
    def shape(self) -> tuple[int, int]:
        return len(self.values[0]), len(self.values[1])

    @property
    def size(self) -> int:
        return self.shape[0] * self.shape[1]

    def varying(self) -> dict[str, np.ndarray]:
        """The block's parameter arrays for ``workers.run_chunk``: an open grid that broadcasts
        to the block shape S (n0 + n1 values to send instead of 2 n0 n1)."""
        g0, g1 = np.ix_(self.values[0], self.values[1])
        return {self.names[0]: g0, self.names[1]: g1}


def task_key(spec: SweepSpec, index: tuple[int, int]) -> str:
    """The explicit dask key of chunk ``index`` of ``spec``."""
    return f"gearatlas-{spec.name}-{spec.fingerprint[:10]}-{index[0]}-{index[1]}"


def chunk_at(spec: SweepSpec, index: tuple[int, int], arrays=None) -> Chunk:
    """Chunk ``index`` of ``spec``'s grid (``arrays``: the two axis arrays, if already made)."""
    a0, a1 = arrays if arrays is not None else (spec.axes[0].array, spec.axes[1].array)
    i, j = index
    s0, s1 = S.chunk_slices(spec.shape, spec.chunks, (i, j))
    return Chunk((i, j), (s0, s1), (a0[s0].copy(), a1[s1].copy()), spec.axis_names,
                 task_key(spec, (i, j)))


def iter_chunks(spec: SweepSpec, skip=None) -> Iterator[Chunk]:
    """The chunks of ``spec``'s grid, row-major, made one at a time as they are consumed.

    ``skip``: a boolean chunk-grid array (or a set of indices) of chunks to leave out (those
    already stored). Nothing of size grid points is ever built, so planning a grid of any size
    costs memory only for the chunks in flight.
    """
    g0, g1 = spec.chunk_grid
    arrays = (spec.axes[0].array, spec.axes[1].array)
    for i in range(g0):
        for j in range(g1):
            if skip is not None and (skip[i, j] if isinstance(skip, np.ndarray)
                                     else (i, j) in skip):
                continue
            yield chunk_at(spec, (i, j), arrays)


def plan_chunks(spec: SweepSpec) -> list[Chunk]:
    """All chunks of ``spec``'s grid, row-major (``list(iter_chunks(spec))``).

    Chunk (i, j) covers grid rows ``i*c0 : min((i+1)*c0, n0)`` and columns
    ``j*c1 : min((j+1)*c1, n1)`` for chunk shape ``spec.chunks = (c0, c1)`` and grid shape
    ``(n0, n1)``; the last chunk along an axis may be shorter. The chunks tile the grid exactly
    once and match the store's zarr chunks, so no two tasks ever write the same zarr chunk.
    Under continuation the chunk spans the whole ``mesh_frequency`` axis (the spec ensures it).
    """
    return list(iter_chunks(spec))
