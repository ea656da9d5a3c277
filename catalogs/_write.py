"""Writing sweeps: one chunk's results into its region of every variable, then its done marker.

The one way to write is :func:`open_writer` (the pipeline keeps one writer for a whole run);
:func:`write_chunk` and constructing :class:`SweepWriter` directly are kept as thin shortcuts
for existing scripts. Writing needs a local store directory (:func:`catalogs._layout.local_path`).
"""

from __future__ import annotations

import asyncio

import numpy as np
import zarr

from workers import InputError

from . import _schema as S
from ._layout import checked_sweep, done_grid, local_path, run

__all__ = ["open_writer", "SweepWriter", "write_chunk", "completed_chunks"]


class SweepWriter:
    """The writer of one sweep's chunks: its arrays opened once, each chunk written in one go.

    Made by :func:`open_writer` (``SweepWriter(store, name)`` is the same). The pipeline keeps
    one for a whole run, so a chunk costs no metadata reads, and the variables of a chunk are
    encoded and written concurrently (one event-loop run for all of them, not one per variable).
    """

    def __init__(self, store, name: str):
        ref, _ = checked_sweep(store, name)
        path = local_path(ref)
        group = zarr.open_group(path, path=name, mode="r+", use_consolidated=False)
        self.name = name
        # every data chunk is stored, even one equal to the fill (an all-NaN variable), so a
        # chunk marked done must have a file for every variable; the done marker keeps zarr's
        # default: a pending (0) marker has no file, so completion is a directory listing
        every = {"write_empty_chunks": True}
        self._variables = S.sweep_variables(S.sweep_direction(dict(group.attrs)))
        self._targets = {vname: group[vname].with_config(every) for vname in self._variables}
        self._done = group[S.DONE_VARIABLE]
        self.shape = tuple(self._targets["regime"].shape[:2])  # the grid
        self.chunks = tuple(int(c) for c in group.attrs["chunk_shape"])
        self.grid = S.chunk_grid(self.shape, self.chunks)

    def write(self, chunk_index: tuple[int, int], result) -> None:
        """Write one pipeline chunk's results into its region, then mark it done.

        Parameters
        ----------
        chunk_index : (int, int)
            Position of the chunk in the chunk grid (row, column).
        result : workers.ChunkResult
            What :func:`workers.run_chunk` returned for that chunk's points.

        Raises
        ------
        InputError
            For a chunk index outside the grid or a result whose variables, shapes or dtypes do
            not match the chunk; nothing is written then.
        """
        index, slices, arrays = self._checked(chunk_index, result)
        targets = self._targets

        async def write_all():
            await asyncio.gather(*(targets[v].async_array.setitem(slices, a)
                                   for v, a in arrays.items()))

        # Order of writes: zarr's LocalStore (3.1) writes each chunk to a temporary
        # ``*.partial`` file and renames it into place, so every file is either its old or its
        # new content. The done marker is written only after every variable's write returned,
        # so a crash or an error (a full disk) at any moment leaves the chunk pending. Files
        # are not fsynced: after a power loss, ``gearatlas verify`` (which ``submit`` runs)
        # finds a marker whose data did not reach the disk.
        run(write_all())  # returns once every variable's chunk object is written
        self._done[index] = 1

    def _checked(self, chunk_index, result):
        name, grid = self.name, self.grid
        try:
            index = tuple(int(i) for i in chunk_index)
            ok = len(index) == 2 and all(0 <= i < n for i, n in zip(index, grid, strict=True))
        except (TypeError, ValueError):
            ok = False
        if not ok:
            raise InputError(f"chunk_index={chunk_index!r} is outside the chunk grid {grid!r} "
                             f"of sweep {name!r}; give (row, col) with 0 <= row < {grid[0]}, "
                             f"0 <= col < {grid[1]}")
        slices = S.chunk_slices(self.shape, self.chunks, index)
        block = tuple(s.stop - s.start for s in slices)
        variables = result.variables() if hasattr(result, "variables") else dict(result)
        if set(variables) != set(self._variables):
            missing = sorted(set(self._variables) - set(variables))
            extra = sorted(set(variables) - set(self._variables))
            raise InputError(f"result for chunk {index!r} of sweep {name!r} has missing "
                             f"variables {missing!r} and unknown ones {extra!r}; pass a "
                             "workers.ChunkResult")
        arrays = {}
        for vname, (spec, _) in self._variables.items():
            arr = np.asarray(variables[vname])
            want = block + tuple(self._targets[vname].shape[2:])  # grid block + trailing dims
            if arr.shape != want:
                raise InputError(f"variable {vname!r} of the result for chunk {index!r} of "
                                 f"sweep {name!r} has shape {arr.shape!r}, the chunk needs "
                                 f"{want!r}; run the chunk's own points with the sweep's "
                                 "integration settings")
            if not np.can_cast(arr.dtype, spec.dtype, casting="same_kind"):
                raise InputError(f"variable {vname!r} of the result for chunk {index!r} has "
                                 f"dtype {arr.dtype.name!r}, which does not fit the stored "
                                 f"{spec.dtype!r}")
            arrays[vname] = arr.astype(spec.dtype, copy=False)
        return index, slices, arrays


def open_writer(store, name: str) -> SweepWriter:
    """The writer of sweep ``name`` (made by :func:`create_sweep`) of ``store``: the way to
    write chunks, ``open_writer(store, name).write(chunk_index, result)``.

    Parameters
    ----------
    store : str, path or zarr.storage.LocalStore
        A local gearatlas store directory (other stores are read-only here: InputError).
    name : str
        The sweep name.

    Raises
    ------
    InputError
        For a path that is not a gearatlas store, an unknown sweep, another schema_version or
        a store that is not a local directory.
    """
    return SweepWriter(store, name)


def write_chunk(store, name: str, chunk_index: tuple[int, int], result) -> None:
    """``open_writer(store, name).write(chunk_index, result)``, kept for existing scripts:
    see :meth:`SweepWriter.write` for the arguments and errors. It opens the sweep's arrays for
    every chunk; to write many chunks, keep one :func:`open_writer`.

    Notes
    -----
    The region is exactly one zarr chunk of every variable, so concurrent writers of other
    chunks never touch the same object. ``chunk_done`` is set only after every variable's
    write returned, so an interrupted write leaves the chunk pending (it is recomputed).
    """
    open_writer(store, name).write(chunk_index, result)


def completed_chunks(store, name: str) -> set[tuple[int, int]]:
    """The (row, col) indices of the chunks of sweep ``name`` whose data are written.

    Read from the listing of the ``chunk_done`` marker objects (see
    :func:`catalogs.done_chunks`), so it costs the same whatever the grid size; whether
    those chunks read back intact is :func:`catalogs.verify_sweep`'s job. ``store`` may be any
    zarr store or URL (reading).
    """
    _, group = checked_sweep(store, name)
    return {(int(i), int(j)) for i, j in np.argwhere(done_grid(group))}
