"""Checking a sweep's stored chunks and preparing their repair.

Every stored chunk of every array of a sweep is read back through zarr (decompressed and, in
stores written since the checksum was added, checked against its crc32c); a chunk that fails
to decode, a chunk marked done whose data are missing, and a chunk marked done that still
holds not-computed points are *damaged*. :func:`verify_sweep` reports them, naming the grid
ranges each covers; :func:`repair_sweep` marks them pending again (so ``gearatlas submit``
recomputes them), rewrites damaged coordinates and removes zarr's leftover ``*.partial``
files of interrupted writes.

Which chunks are done is read from the store's listing of ``chunk_done`` (one object per
done chunk; a pending chunk has none), never by reading the whole array, so it costs the same
for a grid of any size. Checking and counting read any zarr store (:mod:`catalogs._layout`);
repairing writes, so it needs a local store directory.
"""

from __future__ import annotations

import asyncio
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field

import numpy as np
import zarr
from zarr.codecs import Crc32cCodec

from . import _schema as S
from ._flags import _counts, _Stored
from ._layout import (
    StoreRef,
    check_schema,
    done_grid,
    local_path,
    open_store,
    run,
    stored_chunks,
    sweep_group,
    sweep_names,
)

__all__ = ["Damage", "VerifyReport", "verify_sweep", "verify_store", "repair_sweep",
           "done_chunks", "read_robust", "counts_robust", "REPAIR_HINT"]

#: What the messages tell the user to run to repair a sweep.
REPAIR_HINT = ("`gearatlas submit SPEC.toml --store {store}` recomputes the damaged chunks "
               "(`gearatlas verify {store}` lists them)")
_BATCH = 256  # chunks read concurrently


@dataclass(frozen=True)
class Damage:
    """One damaged piece of a sweep.

    Attributes
    ----------
    sweep, variable : str
        Where: the sweep and the stored array (a data variable, ``chunk_done`` or a coordinate).
    chunk : (int, int) or None
        The pipeline chunk (row, col); None for damage not tied to one chunk (a coordinate, an
        array's metadata).
    ranges : tuple
        ``(axis, first index, last index, first value, last value)`` per grid axis of the chunk.
    problem : str
        One line: ``unreadable (...)``, ``missing (...)``, ``incomplete (...)``.
    """

    sweep: str
    variable: str
    chunk: tuple[int, int] | None
    ranges: tuple = ()
    problem: str = ""

    def describe(self) -> str:
        where = f"sweep {self.sweep!r} variable {self.variable!r}"
        if self.chunk is not None:
            where += f" chunk {self.chunk}"
        if self.ranges:
            where += " (" + ", ".join(f"{a}[{i0}:{i1 + 1}] = {v0:.6g} .. {v1:.6g}"
                                      for a, i0, i1, v0, v1 in self.ranges) + ")"
        return f"{where}: {self.problem}"


@dataclass
class VerifyReport:
    """What :func:`verify_sweep` found in one sweep."""

    store: str
    sweep: str
    chunks_total: int = 0
    chunks_done: int = 0
    chunks_read: int = 0
    done: set = field(default_factory=set)
    damaged: list[Damage] = field(default_factory=list)
    leftovers: list[str] = field(default_factory=list)  # store keys of *.partial files
    checksummed: bool = False

    @property
    def ok(self) -> bool:
        return not self.damaged

    @property
    def chunks_to_recompute(self) -> set[tuple[int, int]]:
        """Chunks with any damage (their data, or their done marker)."""
        return {d.chunk for d in self.damaged if d.chunk is not None}

    @property
    def unrepairable(self) -> list[Damage]:
        """Damage that recomputing chunks cannot fix (an array's metadata)."""
        return [d for d in self.damaged if d.chunk is None and d.problem.startswith("metadata")]

    def lines(self) -> list[str]:
        return [d.describe() for d in self.damaged]


def _error_text(exc: BaseException) -> str:
    msg = " ".join(str(exc).split())
    return f"{type(exc).__name__}: {msg[:160]}" if msg else type(exc).__name__


def _ranges(axes: list[tuple[str, np.ndarray]], shape, chunks, index) -> tuple:
    out = []
    for (axis, values), s in zip(axes, S.chunk_slices(shape, chunks, index), strict=True):
        i0, i1 = s.start, s.stop - 1
        out.append((axis, i0, i1, float(values[i0]), float(values[i1])))
    return tuple(out)


def _read_blocks(arr: zarr.Array, regions: Iterable) -> Iterator[tuple]:
    """``(key, values or None, error or None)`` for each ``(key, region)``, read concurrently in
    batches, each one event-loop run (a failing chunk does not stop the others)."""
    async def one(key, region):
        try:
            return key, await arr.async_array.getitem(region), None
        except Exception as exc:  # any decoding failure is the finding, not a crash
            return key, None, exc

    batch: list = []

    def flush():
        async def gather():
            return await asyncio.gather(*(one(k, r) for k, r in batch))
        out = run(gather())
        batch.clear()
        return out

    for key, region in regions:
        batch.append((key, region))
        if len(batch) >= _BATCH:
            yield from flush()
    if batch:
        yield from flush()


def _region(ndim: int, shape, chunks, index) -> tuple:
    return S.chunk_slices(shape, chunks, index) + (slice(None),) * (ndim - 2)


def done_chunks(store, name: str) -> np.ndarray:
    """Boolean chunk-grid array: True where sweep ``name``'s ``chunk_done`` marker file exists.

    One listing of the store, never a read of every marker (a pending chunk has no object:
    the marker array's fill is 0 and zarr stores no chunk equal to the fill). Damaged markers
    are found by :func:`verify_sweep`. ``store`` may be any zarr store or URL.
    """
    return done_grid(sweep_group(open_store(store), name))


def _checksummed(arr: zarr.Array) -> bool:
    return any(isinstance(c, Crc32cCodec) for c in arr.metadata.codecs)


def verify_sweep(store, name: str) -> VerifyReport:
    """Read back every stored chunk of every array of sweep ``name``; report the damaged ones.

    Damaged: a chunk (of any variable, ``chunk_done`` or a coordinate) that zarr cannot decode
    (truncated, corrupted, checksum mismatch); a chunk marked done whose ``regime`` or
    ``status`` still holds the not-computed code (-1) or, in checksummed stores (which store
    every chunk, fill or not), whose data file of any variable is missing; an array whose
    metadata cannot be read. Chunks not marked done are read too (their damage is reported; they
    are recomputed anyway).

    ``store`` may be any zarr store or URL (reading only).

    Raises
    ------
    InputError
        For a path that is not a gearatlas store, an unknown sweep or another schema_version.
    """
    return _verify_sweep(open_store(store), name)


def _verify_sweep(ref: StoreRef, name: str) -> VerifyReport:
    group = sweep_group(ref, name)
    attrs = dict(group.attrs)
    check_schema(ref, name, attrs)
    report = VerifyReport(store=ref.label, sweep=name)

    def open_array(v: str):
        try:
            return group[v]
        except Exception as exc:
            report.damaged.append(Damage(name, v, None, (), f"metadata unreadable or missing "
                                         f"({_error_text(exc)}); `gearatlas submit` of its "
                                         "spec recreates it and keeps the other arrays"))
            return None

    axes_names = list(attrs.get("axes", ()))
    chunks = tuple(int(c) for c in attrs.get("chunk_shape", ()))
    # coordinates: small, read whole
    axes: list[tuple[str, np.ndarray]] = []
    for coord in [*axes_names, *S.EXTRA_DIM_LONG_NAMES]:
        arr = open_array(coord)
        if arr is None:
            continue
        try:
            values = np.asarray(arr[...])
        except Exception as exc:
            report.damaged.append(Damage(name, coord, None, (),
                                         f"unreadable ({_error_text(exc)})"))
            values = np.full(arr.shape, np.nan)
        if coord in axes_names:
            axes.append((coord, values))
    done_arr = open_array(S.DONE_VARIABLE)
    regime = open_array("regime")
    if done_arr is None or regime is None or len(axes) != 2 or len(chunks) != 2:
        for v in S.sweep_variables(S.sweep_direction(attrs)):  # name every damaged array
            if v != "regime":
                open_array(v)
        return report
    shape = tuple(regime.shape[:2])
    grid = S.chunk_grid(shape, chunks)
    report.chunks_total = grid[0] * grid[1]
    report.checksummed = _checksummed(regime)

    def ranges(index):
        return _ranges(axes, shape, chunks, index)

    # done markers: the files that exist, each read back (a marker reads 1)
    files, partial = stored_chunks(done_arr)
    report.leftovers += partial
    done: set[tuple[int, int]] = set()
    regions = ((ij, (slice(ij[0], ij[0] + 1), slice(ij[1], ij[1] + 1))) for ij in sorted(files))
    for ij, values, exc in _read_blocks(done_arr, regions):
        report.chunks_read += 1
        if exc is not None:
            report.damaged.append(Damage(name, S.DONE_VARIABLE, ij, ranges(ij),
                                         f"unreadable done marker ({_error_text(exc)})"))
        elif int(np.asarray(values).ravel()[0]) == 1:
            done.add(ij)
    report.chunks_done = len(done)
    report.done = done
    # data variables
    for v in S.sweep_variables(S.sweep_direction(attrs)):
        arr = regime if v == "regime" else open_array(v)
        if arr is None:
            continue
        files, partial = stored_chunks(arr)
        report.leftovers += partial
        strict = _checksummed(arr) or v in ("regime", "status")
        for ij in sorted(done - files):
            if strict:
                report.damaged.append(Damage(name, v, ij, ranges(ij),
                                             "missing (the chunk is marked done but its data "
                                             "file is not in the store)"))
        regions = ((ij, _region(arr.ndim, shape, chunks, ij)) for ij in sorted(files))
        for ij, values, exc in _read_blocks(arr, regions):
            report.chunks_read += 1
            if exc is not None:
                report.damaged.append(Damage(name, v, ij, ranges(ij),
                                             f"unreadable ({_error_text(exc)})"))
            elif v in ("regime", "status") and ij in done:
                n = int((np.asarray(values) == S.NOT_COMPUTED).sum())
                if n:
                    report.damaged.append(Damage(
                        name, v, ij, ranges(ij), f"incomplete ({n} of {np.size(values)} points "
                        "not computed in a chunk marked done)"))
    return report


def verify_store(store, sweep: str | None = None) -> list[VerifyReport]:
    """:func:`verify_sweep` of every sweep of ``store`` (or only ``sweep``)."""
    ref = open_store(store)
    names = [sweep] if sweep is not None else sweep_names(ref)
    return [_verify_sweep(ref, n) for n in names]


def repair_sweep(store, name: str, report: VerifyReport,
                 axes: dict[str, np.ndarray] | None = None) -> set[tuple[int, int]]:
    """Prepare the recomputation of ``report``'s damaged chunks; returns their indices.

    Their ``chunk_done`` markers are reset to pending (so an interrupted repair is seen as work
    left, never as done), damaged coordinates are rewritten from ``axes`` (the spec's values;
    the extra dims' coordinates are 0..n-1), and leftover ``*.partial`` files are removed. The
    caller (``pipeline.run_sweep``, holding the sweep's lock) then recomputes the chunks.
    ``store`` must be a local store directory (InputError otherwise).
    """
    path = local_path(open_store(store))
    group = zarr.open_group(path, path=name, mode="r+", use_consolidated=False)
    bad = report.chunks_to_recompute
    if bad:
        done = group[S.DONE_VARIABLE]
        for i, j in sorted(bad):
            done[i, j] = 0  # equal to the fill: zarr deletes the marker's file
    for d in report.damaged:
        if d.chunk is not None or d.problem.startswith("metadata"):
            continue
        arr = group[d.variable]
        if axes is not None and d.variable in axes:
            arr[...] = np.asarray(axes[d.variable], dtype=arr.dtype)
        elif d.variable in S.EXTRA_DIM_LONG_NAMES:
            arr[...] = np.arange(arr.shape[0], dtype=arr.dtype)
    if report.leftovers:
        async def delete_all():
            await asyncio.gather(*(group.store.delete(key) for key in report.leftovers))

        run(delete_all())  # a key already gone is no error
    return bad


def counts_robust(store, name: str, variable: str = "regime") -> tuple[dict, list[Damage]]:
    """:func:`catalogs.regime_counts` (or status counts) of a sweep read with
    :func:`read_robust`: damaged chunks count as not computed and are returned as damage.
    Needs neither the coordinates nor xarray, so a damaged coordinate does not stop it.
    ``store`` may be any zarr store or URL."""
    return group_counts_robust(sweep_group(open_store(store), name), name, variable)


def group_counts_robust(group: zarr.Group, name: str,
                        variable: str = "regime") -> tuple[dict, list[Damage]]:
    """:func:`counts_robust` of the (checked) group of sweep ``name``."""
    values, damaged = _read_group_robust(group, name, variable)
    da = _Stored(group, variable, dict(group.attrs).get("model"), values)
    # chunks marked done that hold not-computed points (their data never landed)
    chunks = tuple(int(c) for c in group.attrs["chunk_shape"])
    unreadable = {d.chunk for d in damaged}
    missing = values == S.NOT_COMPUTED
    for i, j in np.argwhere(done_grid(group)):
        region = S.chunk_slices(values.shape[:2], chunks, (int(i), int(j)))
        n = int(missing[region].sum())
        if n and (int(i), int(j)) not in unreadable:
            damaged.append(Damage(name, variable, (int(i), int(j)), (),
                                  f"incomplete ({n} of {missing[region].size} points not "
                                  "computed in a chunk marked done)"))
    return _counts(da), damaged


def read_robust(store, name: str, variable: str) -> tuple[np.ndarray, list[Damage]]:
    """The whole of ``variable`` of sweep ``name``, with any chunk that cannot be decoded read
    as the fill (and listed as damage) instead of raising. For ``status`` and ``inspect``;
    ``store`` may be any zarr store or URL."""
    return _read_group_robust(sweep_group(open_store(store), name), name, variable)


def _read_group_robust(group: zarr.Group, name: str,
                       variable: str) -> tuple[np.ndarray, list[Damage]]:
    attrs = dict(group.attrs)
    arr = group[variable]
    chunks = tuple(int(c) for c in attrs["chunk_shape"])
    shape = tuple(arr.shape[:2])
    grid = S.chunk_grid(shape, chunks)
    try:
        files, _ = stored_chunks(arr)
    except NotImplementedError:
        files = None
    # a few chunks stored (a big sweep just started): read those only, not every chunk key
    sparse = files is not None and len(files) < grid[0] * grid[1] // 4
    if not sparse:
        try:
            return np.asarray(arr[...]), []
        except Exception:  # some chunk is damaged: read chunk by chunk, keep the readable ones
            pass
    axes = []
    for a, n in zip(attrs["axes"], shape, strict=True):
        try:
            axes.append((a, np.asarray(group[a][...])))
        except Exception:  # a damaged coordinate: the ranges show indices, values NaN
            axes.append((a, np.full(n, np.nan)))
    out = np.full(arr.shape, arr.fill_value, dtype=arr.dtype)
    damaged = []
    which = (sorted(files) if sparse else
             [(i, j) for i in range(grid[0]) for j in range(grid[1])])
    regions = ((ij, _region(arr.ndim, shape, chunks, ij)) for ij in which)
    for ij, values, exc in _read_blocks(arr, regions):
        if exc is not None:
            damaged.append(Damage(name, variable, ij, _ranges(axes, shape, chunks, ij),
                                  f"unreadable ({_error_text(exc)})"))
        else:
            out[_region(arr.ndim, shape, chunks, ij)] = values
    return out, damaged
