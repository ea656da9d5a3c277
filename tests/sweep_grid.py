"""The small sdof test grid shared by the pipeline and fault tests, and how to compare stores."""

from __future__ import annotations

import dataclasses

import numpy as np
import xarray as xr

import workers
from pipeline import SweepSpec

LOADS = np.linspace(0.05, 0.5, 8)
FREQS = np.linspace(0.3, 2.5, 16)
TINY = dict(steps_per_period=32, transient_periods=50, sample_periods=32, max_period=8,
            spectrum_samples_per_period=16)
FIELDS = {f.name for f in dataclasses.fields(workers.ChunkResult)}


def kernel_reference(settings: dict) -> dict[str, np.ndarray]:
    """Truth for the grid: the kernel called directly on all of it (one call, no dask)."""
    g0, g1 = np.meshgrid(LOADS, FREQS, indexing="ij")
    return workers.run_chunk("sdof", None, {"load": g0, "mesh_frequency": g1},
                             integration=workers.Integration(**settings)).variables()


def grid_spec(store, *, name: str, chunks: tuple[int, int], settings: dict, **kw) -> SweepSpec:
    """A sweep of the grid (load x mesh_frequency) into ``store``."""
    return SweepSpec(name=name, model="sdof", store=store,
                     axes={"load": {"start": 0.05, "stop": 0.5, "num": 8},
                           "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": 16}},
                     integration=settings, chunks=chunks, **kw)


def stored(store, name: str) -> dict[str, np.ndarray]:
    """Every ChunkResult variable of sweep ``name`` as stored."""
    with xr.open_zarr(store, group=name) as ds:
        return {v: ds[v].values for v in ds.data_vars if v in FIELDS}


def assert_equal_values(got: dict, want: dict) -> None:
    """Value for value (NaN equal to NaN)."""
    assert set(want) <= set(got), sorted(set(want) - set(got))
    for name, arr in want.items():
        np.testing.assert_array_equal(got[name], arr, err_msg=name)
