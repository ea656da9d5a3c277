"""Chunk planning: split a sweep's grid into rectangular chunks, one dask task each (pure)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .spec import SweepSpec

__all__ = ["Chunk", "plan_chunks", "task_key"]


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


def plan_chunks(spec: SweepSpec) -> list[Chunk]:
    """All chunks of ``spec``'s grid, row-major.

    Chunk (i, j) covers grid rows ``i*c0 : min((i+1)*c0, n0)`` and columns
    ``j*c1 : min((j+1)*c1, n1)`` for chunk shape ``spec.chunks = (c0, c1)`` and grid shape
    ``(n0, n1)``; the last chunk along an axis may be shorter. The chunks tile the grid exactly
    once and match the store's zarr chunks, so no two tasks ever write the same zarr chunk.
    Under continuation the chunk spans the whole ``mesh_frequency`` axis (the spec ensures it).
    """
    (n0, n1), (c0, c1) = spec.shape, spec.chunks
    a0, a1 = spec.axes[0].array, spec.axes[1].array
    out = []
    for i in range(-(-n0 // c0)):
        s0 = slice(i * c0, min((i + 1) * c0, n0))
        for j in range(-(-n1 // c1)):
            s1 = slice(j * c1, min((j + 1) * c1, n1))
            out.append(Chunk((i, j), (s0, s1), (a0[s0].copy(), a1[s1].copy()), spec.axis_names,
                             task_key(spec, (i, j))))
    return out
