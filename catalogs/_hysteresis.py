"""Jumps, coexisting attractors and hysteresis intervals of a continuation sweep, as xarray.

Everything here reads the stored per-point results lazily (dask, one stored chunk at a time:
a continuation chunk holds whole rows along the continued axis, which is all a row's jumps
need), so a sweep of any size is analysed in bounded memory. The detectors are
:func:`workers.hysteresis.branch_jumps` and :func:`workers.hysteresis.coexisting`.
"""

from __future__ import annotations

import numpy as np
import xarray as xr

import workers
from workers import InputError
from workers.hysteresis import (
    JUMP_DOWN,
    JUMP_NONE,
    JUMP_UP,
    branch_jumps,
    branch_statistics,
    coexisting,
)

__all__ = ["DEFAULT_JUMP_THRESHOLD", "DEFAULT_COEXISTENCE_TOLERANCE", "continued_axis", "jumps",
           "jump_counts", "coexistence", "hysteresis_intervals"]

#: Defaults of the thresholds (``workers.Thresholds``), for sweeps that did not store them.
DEFAULT_JUMP_THRESHOLD = workers.Thresholds().jump_threshold
DEFAULT_COEXISTENCE_TOLERANCE = workers.Thresholds().coexistence_tolerance


def _threshold(ds: xr.Dataset, name: str, value: float | None) -> float:
    """``value``, or the sweep's stored threshold, or the default."""
    if value is not None:
        return float(value)
    return float(ds.attrs.get(f"threshold_{name}", getattr(workers.Thresholds(), name)))

JUMP_FLAGS = {"flag_values": [JUMP_NONE, JUMP_UP, JUMP_DOWN],
              "flag_meanings": "none jump_up jump_down"}


def continued_axis(ds: xr.Dataset) -> str:
    """The axis a continuation sweep was continued along (``mesh_frequency`` for sweeps stored
    before any other axis could be continued); an error for a sweep without continuation."""
    a = ds.attrs
    if not bool(a.get("continuation", False)):
        raise InputError(f"sweep {a.get('sweep', '?')!r} was not computed with continuation "
                         "(initial = 'fixed'): it has no branches, so no jumps or hysteresis; "
                         "run it with initial = 'continuation'")
    return str(a.get("continuation_axis", "mesh_frequency"))


def _branch(ds: xr.Dataset) -> tuple[xr.DataArray, xr.DataArray]:
    amplitude = ds["dte_rms"]
    mean = ds["poincare_dte"].mean("poincare")
    return amplitude, mean


def _directions(ds: xr.Dataset) -> list[str]:
    if "direction" in ds.dims:
        return [str(d) for d in ds["direction"].values]
    return [str(ds.attrs.get("direction", "up"))]


def jumps(ds: xr.Dataset, threshold: float | None = None) -> xr.DataArray:
    """Jump flags at every point (CF flags ``none``, ``jump_up``, ``jump_down``): marked at the
    first point after a jump in the direction of travel, with a ``direction`` dimension when
    the sweep ran both ways. ``threshold`` (half-backlash units) defaults to the sweep's own
    ``jump_threshold``; at it, a stored ``jump`` variable is returned as stored, otherwise the
    flags are computed from the stored DTE statistics (lazily)."""
    axis = continued_axis(ds)
    stored = ds.attrs.get("threshold_jump_threshold")
    threshold = _threshold(ds, "jump_threshold", threshold)
    if "jump" in ds.data_vars and stored is not None and float(stored) == threshold:
        out = ds["jump"].copy()
        out.attrs = {**out.attrs, "jump_threshold": threshold}
        return out
    amplitude, mean = _branch(ds)
    dirs = _directions(ds)

    def detect(a, m, reverse):
        if a.chunks is not None:  # whole rows along the continued axis (a continuation
            a = a.chunk({axis: -1})  # sweep's chunks already are)
            m = m.chunk({axis: -1})
        return xr.apply_ufunc(branch_jumps, a, m, input_core_dims=[[axis], [axis]],
                              output_core_dims=[[axis]], dask="parallelized",
                              output_dtypes=[np.int8],
                              kwargs={"threshold": threshold, "reverse": reverse})

    if "direction" in amplitude.dims:
        out = xr.concat([detect(amplitude.sel(direction=d), mean.sel(direction=d), d == "down")
                         for d in dirs], dim="direction")
        out = out.assign_coords(direction=dirs)
    else:
        out = detect(amplitude, mean, dirs[0] == "down")
    out = out.transpose(*[d for d in amplitude.dims])
    out.attrs = {"long_name": "jump of the continued branch", "units": "1",
                 "jump_threshold": threshold, **JUMP_FLAGS}
    return out.rename("jump")


def jump_counts(ds: xr.Dataset, threshold: float | None = None) -> xr.DataArray:
    """Number of jumps of each row (per value of the other axis, and per direction)."""
    axis = continued_axis(ds)
    flags = jumps(ds, threshold)
    out = (flags > JUMP_NONE).sum(axis).astype(np.int32)
    out.attrs = {"long_name": "jumps per row", "units": "1",
                 "jump_threshold": flags.attrs["jump_threshold"]}
    return out.rename("jump_count")


def coexistence(ds: xr.Dataset, tolerance: float | None = None) -> xr.DataArray:
    """True where the up and down sweeps ended on different attractors (regime, period, or the
    DTE rms / mean Poincare DTE apart by more than ``tolerance``, half-backlash units, default
    the sweep's own ``coexistence_tolerance``): needs ``direction = "both"``. At the sweep's
    tolerance the stored ``coexistence`` flag is read (points not computed are False)."""
    continued_axis(ds)
    if "direction" not in ds.dims:
        raise InputError("coexistence needs both sweep directions; run the sweep with "
                         "direction = 'both'")
    stored = ds.attrs.get("threshold_coexistence_tolerance")
    tolerance = _threshold(ds, "coexistence_tolerance", tolerance)
    if "coexistence" in ds.data_vars and stored is not None and float(stored) == tolerance:
        out = ds["coexistence"] == 1
        out.attrs = {"long_name": "coexisting attractors (up and down sweeps differ)",
                     "units": "1", "coexistence_tolerance": tolerance}
        return out.rename("coexistence")
    names = ("regime", "period", "dte_rms", "poincare_dte")

    def block(*arrays):  # one stored chunk of both sweeps, compared as the chunk task does
        up, down = (branch_statistics(*arrays[k:k + 4]) for k in (0, 4))
        return coexisting(up, down, tolerance)

    args = [ds[v].sel(direction=d, drop=True) for d in ("up", "down") for v in names]
    out = xr.apply_ufunc(block, *args, input_core_dims=[[], [], [], ["poincare"]] * 2,
                         dask="parallelized", output_dtypes=[bool])
    out.attrs = {"long_name": "coexisting attractors (up and down sweeps differ)", "units": "1",
                 "coexistence_tolerance": tolerance}
    return out.rename("coexistence")


def hysteresis_intervals(ds: xr.Dataset, tolerance: float | None = None) -> xr.Dataset:
    """Each row's intervals of coexistence along the continued axis: ``start`` and ``stop``
    (the first and last coexisting value of each run), dims (other axis, ``interval``),
    NaN-padded, and ``count`` per row. Computed row block by row block."""
    axis = continued_axis(ds)
    flag = coexistence(ds, tolerance)
    other = [d for d in flag.dims if d != axis][0]
    values = flag[axis].values
    starts, stops = [], []
    step = flag.chunks[flag.dims.index(other)][0] if flag.chunks else flag.sizes[other]
    for b in range(0, flag.sizes[other], step):  # one stored row block at a time
        block = np.asarray(flag.isel({other: slice(b, b + step)}).transpose(other, axis).values,
                           dtype=bool)
        for row in block:
            d = np.diff(np.concatenate([[0], row.astype(int), [0]]))
            a, e = np.flatnonzero(d == 1), np.flatnonzero(d == -1) - 1
            starts.append(values[a])
            stops.append(values[e])
    width = max([len(s) for s in starts] + [1])

    def pad(rows):
        return np.array([np.concatenate([r, np.full(width - len(r), np.nan)]) for r in rows])

    coords = {other: flag[other].values}
    units = ds[axis].attrs.get("units", "")
    out = xr.Dataset(
        {"start": ((other, "interval"), pad(starts), {"units": units}),
         "stop": ((other, "interval"), pad(stops), {"units": units}),
         "count": ((other,), np.array([len(s) for s in starts], dtype=np.int32),
                   {"units": "1"})},
        coords=coords)
    out.attrs = {"continued_axis": axis,
                 "coexistence_tolerance": flag.attrs["coexistence_tolerance"]}
    return out
