"""Reading sweeps: open one or all, list them, summarise, and decode the CF regime flags."""

from __future__ import annotations

import dataclasses
import types
import warnings
from typing import Any

import numpy as np
import zarr

import workers
from workers import InputError

from . import _schema as S
from ._flags import _counts, _flags, _Stored
from ._layout import checked_sweep, done_grid, open_store, sweep_groups
from ._lazy import LazyModule
from ._verify import group_counts_robust

xr = LazyModule("xarray")  # imported by the functions that build datasets

__all__ = [
    "open_sweep",
    "open_atlas",
    "list_sweeps",
    "sweep_summary",
    "sweep_settings",
    "regime_labels",
    "regime_counts",
    "status_counts",
    "regime_boundaries",
    "frequency_axis",
    "select_line",
]


def open_sweep(store, name: str, *, chunks: Any = "auto") -> xr.Dataset:
    """Open sweep ``name`` of ``store`` as a lazy (dask-backed) :class:`xarray.Dataset`.

    A partly written sweep opens too: its points that are not computed yet read as the fill
    (``regime == -1``, NaN floats); :func:`list_sweeps` and :func:`sweep_summary` say how many
    chunks are missing.

    Parameters
    ----------
    store : str, path, URL or zarr.storage store
        A gearatlas store: its directory, a URL read through fsspec (e.g. ``file://...``)
        or a zarr store object (``zarr.storage.MemoryStore``, ``FsspecStore``, ...).
    name : str
        The sweep (group) name.
    chunks : optional
        As for :func:`xarray.open_zarr`: the default ``"auto"`` gives dask arrays of the stored
        chunks; ``None`` lazily loaded numpy-backed variables, without importing dask.

    Returns
    -------
    xarray.Dataset
        Grid dims named after the two axis parameters; ``regime`` and ``status`` are int8 codes
        with CF ``flag_values`` / ``flag_meanings``.

    Raises
    ------
    InputError
        For a missing path, a path that is not a gearatlas store, an unknown sweep (the message
        lists the sweeps) or a sweep written with another schema_version.

    Examples
    --------
    >>> ds = open_sweep("atlas.zarr", "demo")                       # doctest: +SKIP
    >>> ds.regime.sel(support_stiffness=1e9, method="nearest")      # doctest: +SKIP
    """
    ref, _ = checked_sweep(store, name)
    return _user_view(xr.open_zarr(ref.store, group=name, consolidated=False, chunks=chunks))


def _user_view(ds: xr.Dataset) -> xr.Dataset:
    """The sweep as users see it (docs/schema.md, 'Reading'), from the stored group.

    - the bookkeeping variable ``chunk_done`` is left out (completion is read from the store by
      :func:`list_sweeps`, :func:`sweep_summary` and the pipeline), so that ``to_dataframe``
      sees only the grid and result dims;
    - data variables in schema order (zarr lists them in no particular order);
    - the ``state`` dimension labelled by the component names, its integer position kept as
      the coordinate ``state_index``;
    - the attributes of the current schema on every variable and coordinate (so stores written
      before a change of wording read like new ones), except the stored CF flags and state
      component names, which say what the stored codes mean; and the sweep attributes in a
      netCDF-safe encoding (:func:`catalogs._schema.dataset_attrs`).
    """
    model = ds.attrs.get("model")
    names = [v for v in S.sweep_variables(S.sweep_direction(ds.attrs)) if v in ds.data_vars]
    ds = ds[names + [v for v in ds.data_vars if v not in names and v != S.DONE_VARIABLE]]
    for v in names:
        stored = ds[v].attrs
        attrs = S.variable_attrs(v, model)
        # What the codes meant when they were written stays the store's own word (a later
        # gearatlas may add status codes); only the wording and units are refreshed.
        for key in ("flag_values", "flag_meanings", "state_components"):
            if key in stored:
                attrs[key] = stored[key]
        if "flag_values" in stored:
            attrs["flag_values"] = np.asarray(stored["flag_values"], dtype=ds[v].dtype)
        ds[v].attrs = attrs
    for axis in S.axis_names(ds.attrs):
        if axis in ds.coords and axis in workers.PARAMETERS:
            spacing = ds[axis].attrs.get("spacing", "list")
            ds[axis].attrs = S.axis_attrs(axis, spacing)
    for dim in ("poincare", "line"):
        if dim in ds.coords:
            ds[dim].attrs = {"long_name": S.EXTRA_DIMS[dim][0], "units": "1"}
    if S.DIRECTION_DIM in ds.dims:
        ds = ds.assign_coords({S.DIRECTION_DIM: (S.DIRECTION_DIM,
                                                 np.array(S.DIRECTION_VALUES, dtype=str),
                                                 {"long_name": "sweep direction"})})
    if "state" in ds.dims and model in workers.MODELS:
        components = list(workers.state_names(model))
        if len(components) == ds.sizes["state"]:
            ds = ds.assign_coords(
                state=("state", np.array(components, dtype=str),
                       {"long_name": S.EXTRA_DIMS["state"][0]}),
                state_index=("state", np.arange(len(components), dtype=np.int32),
                             {"long_name": "state component position", "units": "1"}))
    ds.attrs = S.dataset_attrs(ds.attrs)
    return ds


def open_atlas(store) -> xr.DataTree:
    """Open the whole store as an :class:`xarray.DataTree`, one child node per sweep.

    Sweeps written with another schema_version are left out with a warning naming them.
    ``store`` is as for :func:`open_sweep`.
    """
    ref = open_store(store)
    root = zarr.open_group(ref.store, mode="r", use_consolidated=False)
    nodes: dict[str, Any] = {"/": xr.Dataset(attrs=dict(root.attrs))}
    skipped = []
    for name, group in sweep_groups(ref).items():
        if group.attrs.get("schema_version") != S.SCHEMA_VERSION:
            skipped.append(name)
            continue
        nodes[f"/{name}"] = _user_view(xr.open_zarr(ref.store, group=name, consolidated=False))
    if skipped:
        warnings.warn(f"store {ref.label!r}: sweeps {', '.join(skipped)} were written with another "
                      f"schema_version (this gearatlas reads {S.SCHEMA_VERSION}) and are left "
                      "out; rerun their specs with --overwrite", UserWarning, stacklevel=2)
    return xr.DataTree.from_dict(nodes)


def _array_shape(group: zarr.Group, var: str) -> tuple[int, ...] | None:
    """The shape of array ``var`` of ``group`` from its metadata; None if it cannot be read."""
    try:
        return tuple(group[var].shape)
    except Exception:  # missing or damaged metadata: list_sweeps shows no shape
        return None


def _completion(group: zarr.Group) -> tuple[int, int]:
    done = done_grid(group)  # the marker objects' listing: no read of every marker
    return int(done.sum()), int(done.size)


def list_sweeps(store) -> list[dict[str, Any]]:
    """A table of the sweeps of ``store``, one dict per sweep.

    Keys: ``name``, ``model``, ``axes`` (tuple of names), ``shape`` (tuple), ``chunks_done``,
    ``chunks_total``, ``completion`` (0..1), ``created`` (UTC ISO string), ``schema_version``
    and ``note`` ('complete', 'N of M chunks missing', or why the sweep cannot be read).
    ``pandas.DataFrame(list_sweeps(store))`` makes it a data frame. ``store`` is as for
    :func:`open_sweep`.
    """
    rows = []
    for name, group in sweep_groups(open_store(store)).items():
        attrs = dict(group.attrs)
        row = {
            "name": name,
            "model": attrs.get("model"),
            "axes": S.axis_names(attrs),
            "shape": (lambda shape: shape[:2] if shape else shape)(
                _array_shape(group, "regime")),  # the grid (not a direction dim)
            "chunks_done": None,
            "chunks_total": None,
            "completion": None,
            "created": attrs.get("created"),
            "schema_version": attrs.get("schema_version"),
        }
        if attrs.get("schema_version") != S.SCHEMA_VERSION:
            row["note"] = (f"schema_version {attrs.get('schema_version')!r}, not readable by this "
                           f"gearatlas (reads {S.SCHEMA_VERSION})")
        else:
            try:
                done, total = _completion(group)
            except (KeyError, FileNotFoundError, ValueError):
                row["note"] = "incomplete group (creation interrupted?); rerun its spec"
            except Exception as exc:  # damaged metadata: name it, never a traceback
                row["note"] = (f"damaged ({type(exc).__name__}: "
                               f"{' '.join(str(exc).split())[:120]}); rerun its spec with "
                               "`gearatlas submit SPEC.toml --overwrite`")
            else:
                row.update(chunks_done=done, chunks_total=total,
                           completion=done / total if total else 1.0)
                row["note"] = ("complete" if done == total
                               else f"{total - done} of {total} chunks missing")
        rows.append(row)
    return rows


def sweep_settings(ds: xr.Dataset) -> dict[str, Any]:
    """The model, fixed parameters, Integration, Thresholds and continuation of a sweep.

    Rebuilt from the stored attributes, e.g. to rerun one grid point with
    :func:`workers.run_point` (set the two axis parameters to its coordinates). Works on the
    Dataset of :func:`open_sweep`, of a plain ``xarray.open_zarr`` and of either re-opened
    from netCDF (where booleans are 0/1 and a one-element list reads back as a number).
    """
    a = ds.attrs
    params = {}
    for key, value in a.items():
        if not key.startswith("param_"):
            continue
        name = key[len("param_"):]
        info = workers.PARAMETERS.get(name)
        if info is not None and info.kind == "floats":
            params[name] = tuple(float(v) for v in np.atleast_1d(value))
        else:
            params[name] = _plain(value)
    integ = _settings(workers.Integration, "integration_", a)
    thr = _settings(workers.Thresholds, "threshold_", a)
    return {
        "model": a["model"],
        "axes": S.axis_names(a),
        "params": params,
        # a sweep stored before a setting existed was computed at its legacy value
        "integration": workers.Integration(**{**workers.LEGACY_VALUES["integration"], **integ}),
        "thresholds": workers.Thresholds(**{**workers.LEGACY_VALUES["thresholds"], **thr}),
        "continuation": bool(_plain(a.get("continuation", False))),
    }


def _plain(value: Any) -> Any:
    """A numpy scalar or 0-d array (as netCDF reads attributes) as the Python value."""
    if isinstance(value, np.ndarray) and value.ndim == 0:
        value = value[()]
    return value.item() if isinstance(value, np.generic) else value


def _settings(cls, prefix: str, attrs: dict) -> dict[str, Any]:
    """The fields of ``cls`` stored as ``prefix<name>``, with their Python types restored."""
    types = {f.name: str(f.type) for f in dataclasses.fields(cls)}
    out = {}
    for key, value in attrs.items():
        name = key[len(prefix):]
        if not key.startswith(prefix) or name not in types:
            continue
        value = _plain(value)
        if types[name] == "bool":
            value = bool(value)
        elif types[name].startswith("int") and isinstance(value, float) and value.is_integer():
            value = int(value)
        out[name] = value
    return out


# --------------------------------------------------------------------------- CF flag decoding
def _flag_variable(obj, default: str) -> xr.DataArray:
    if isinstance(obj, xr.Dataset):
        if default not in obj:
            raise InputError(f"dataset has no {default!r} variable; open a sweep with "
                             "catalogs.open_sweep")
        return obj[default]
    if isinstance(obj, xr.DataArray):
        return obj
    raise InputError(f"{type(obj).__name__} is not an xarray Dataset or DataArray")


def _labels(da: xr.DataArray) -> xr.DataArray:
    values, meanings = _flags(da)
    codes = np.asarray(da.values)
    categories = [*meanings, S.NOT_COMPUTED_LABEL]
    lut = np.array(categories, dtype=str)
    index = np.full(codes.shape, len(meanings), dtype=np.intp)
    for i, v in enumerate(values):
        index[codes == v] = i
    names = np.take(lut, index.ravel()).reshape(codes.shape)  # a 0-d selection stays an array
    out = xr.DataArray(names, coords=da.coords, dims=da.dims, name=da.name,
                       attrs={"categories": categories,
                              "long_name": da.attrs.get("long_name", da.name)})
    return out


def regime_labels(obj) -> xr.DataArray:
    """The regime of every point as its name ('periodic', ..., 'not_computed').

    Decoded from the variable's own CF ``flag_values`` / ``flag_meanings``; any code that is
    not a flag value (the fill -1) becomes ``'not_computed'``. The result's ``categories``
    attribute lists every possible label in code order, so
    ``pandas.Categorical(labels.values.ravel(), categories=labels.attrs['categories'])`` is the
    categorical form.

    Parameters
    ----------
    obj : xarray.Dataset or xarray.DataArray
        A sweep (its ``regime`` is used) or a regime DataArray (any selection of one).
    """
    return _labels(_flag_variable(obj, "regime"))


def regime_counts(obj) -> dict[str, int]:
    """Number of points per regime name (every regime, then 'not_computed'), in code order."""
    return _counts(_flag_variable(obj, "regime"))


def status_counts(obj) -> dict[str, int]:
    """Number of points per classification status (then 'not_computed')."""
    return _counts(_flag_variable(obj, "status"))


def regime_boundaries(obj) -> xr.DataArray:
    """True at the computed cells that have a computed 4-neighbour of another regime.

    Both cells on either side of a boundary are marked. Works on the grid dims of a sweep's
    ``regime`` (any extra dims are not expected).
    """
    da = _flag_variable(obj, "regime")
    if da.ndim != 2:
        raise InputError(f"regime_boundaries needs a 2-D regime grid, got dims {da.dims!r}")
    r = np.asarray(da.values).astype(np.int16)
    values, _ = _flags(da)
    ok = np.isin(r, values)
    edge = np.zeros(r.shape, dtype=bool)
    for axis in (0, 1):
        a = np.moveaxis(r, axis, 0)
        m = np.moveaxis(ok, axis, 0)
        e = np.moveaxis(edge, axis, 0)  # a view: writes go to edge
        differ = (a[1:] != a[:-1]) & m[1:] & m[:-1]
        e[1:] |= differ
        e[:-1] |= differ
    return xr.DataArray(edge, coords=da.coords, dims=da.dims, name="regime_boundary",
                        attrs={"long_name": "cell on a boundary between regimes"})


def frequency_axis(ds: xr.Dataset) -> str:
    """The axis drawn horizontally: 'mesh_frequency' if swept, else the second axis."""
    axes = S.axis_names(ds.attrs)
    if len(axes) != 2:
        raise InputError("dataset has no 'axes' attribute of two names; open a sweep with "
                         "catalogs.open_sweep")
    return "mesh_frequency" if "mesh_frequency" in axes else axes[1]


def select_line(ds: xr.Dataset, value: float, *, axis: str | None = None) -> xr.Dataset:
    """The grid line of ``ds`` at the ``axis`` value nearest to ``value``.

    ``axis`` defaults to the axis that is not the frequency axis, so the result is a line along
    the frequency axis (a bifurcation diagram). Nearest is measured in log10 for a log-spaced
    axis, linearly otherwise; plain ``ds.sel({axis: value}, method="nearest")`` also works.
    """
    axes = S.axis_names(ds.attrs)
    if axis is None:
        fx = frequency_axis(ds)
        axis = next(a for a in axes if a != fx)
    if axis not in ds.dims:
        raise InputError(f"axis={axis!r} is not a grid axis of this sweep; use one of "
                         f"{', '.join(axes)}")
    try:
        v = float(value)
    except (TypeError, ValueError):
        raise InputError(f"{axis}={value!r} is not a number") from None
    coord = np.asarray(ds[axis].values, dtype=float)
    if ds[axis].attrs.get("spacing") == "log" and v > 0:
        i = int(np.argmin(np.abs(np.log10(coord) - np.log10(v))))
    else:
        i = int(np.argmin(np.abs(coord - v)))
    return ds.isel({axis: i})


def _open_group(store, name: str):
    """The checked sweep: its attributes as :func:`open_sweep` shows them and the group's zarr
    handle (read with zarr alone: no xarray, dask or pandas work)."""
    _, group = checked_sweep(store, name)
    return S.dataset_attrs(dict(group.attrs)), group


def stored_counts(store, name: str, variable: str = "regime") -> dict[str, int]:
    """:func:`regime_counts` (or :func:`status_counts`, ``variable="status"``) of a sweep in a
    store, read with zarr alone (what ``gearatlas status`` prints)."""
    attrs, group = _open_group(store, name)
    return _counts(_Stored(group, variable, attrs["model"]))


def sweep_summary(store, name: str) -> dict[str, Any]:
    """Everything ``gearatlas inspect`` prints about a sweep, as a dict.

    Read with zarr alone (no xarray dataset): the same values :func:`open_sweep` would show.
    ``store`` is as for :func:`open_sweep`.
    """
    attrs, group = _open_group(store, name)
    done, total = _completion(group)
    axes = []
    coordinate_damage = []
    for a in S.axis_names(attrs):
        c = group[a]
        try:
            values = np.asarray(c[...])
        except Exception as exc:  # a damaged coordinate: shown as NaN here, repaired by submit
            values = np.full(c.shape, np.nan)
            coordinate_damage.append(f"{name}/{a}: the coordinate cannot be read "
                                     f"({type(exc).__name__})")
        shown = dict(c.attrs)
        if a in workers.PARAMETERS:
            shown = S.axis_attrs(a, shown.get("spacing", "list"))
        axes.append({"name": a, "size": int(values.size), "min": float(np.min(values)),
                     "max": float(np.max(values)), "spacing": shown.get("spacing"),
                     "units": shown.get("units")})
    model = attrs["model"]
    regime_counts_, damaged = group_counts_robust(group, name, "regime")
    status_counts_, status_damaged = group_counts_robust(group, name, "status")
    settings = sweep_settings(types.SimpleNamespace(attrs=attrs))
    return {
        "name": name,
        "model": model,
        "created": attrs.get("created"),
        "gearatlas_version": attrs.get("gearatlas_version"),
        "schema_version": attrs.get("schema_version"),
        "fingerprint": attrs.get("spec_fingerprint"),
        "axes": axes,
        "chunk_shape": tuple(attrs["chunk_shape"]),
        "chunks_done": done,
        "chunks_total": total,
        "chunks_missing": total - done,
        "points_total": int(sum(regime_counts_.values())),
        "regime_counts": regime_counts_,
        "status_counts": status_counts_,
        "damaged": coordinate_damage + list(dict.fromkeys(
            d.describe() for d in damaged + status_damaged)),
        "continuation": settings["continuation"],
        "continuation_axis": attrs.get("continuation_axis"),
        "direction": attrs.get("direction"),
        "params": settings["params"],
        "integration": settings["integration"].as_dict(),
        "thresholds": settings["thresholds"].as_dict(),
    }
