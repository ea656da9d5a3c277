"""Creating sweeps: a sweep's group from its spec (arrays, fill values, metadata), resuming an
identical one, refusing a different one with what differs, and refreshing the root's
consolidated metadata.

The layout itself is defined in :mod:`catalogs._schema`; this module only applies it. Writing
needs a local store directory (:func:`catalogs._layout.local_path`).
"""

from __future__ import annotations

import os
import warnings
from datetime import UTC, datetime
from typing import Any

import numpy as np
import zarr
from zarr.storage import LocalStore

import workers
from workers import InputError

from . import _schema as S
from ._layout import (
    _group,
    _list_dir,
    check_store_path,
    ensure_store_parent,
    local_path,
    package_version,
    run,
    store_ref,
)
from ._lazy import LazyModule
from ._locks import store_lock

xr = LazyModule("xarray")  # imported by the functions that build datasets

__all__ = ["create_sweep", "bytes_per_point", "refusal", "spec_differences", "reconsolidate",
           "RECLASSIFIABLE"]


def reconsolidate(path: str) -> None:
    """Refresh the root's consolidated metadata, so that a plain ``xarray.open_zarr(store,
    group=NAME)`` opens every sweep without a warning. Region writes never change metadata,
    so this is needed only when a sweep group is created or deleted (or its attributes change)."""
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # 'consolidated metadata is not in the v3 spec'
        zarr.consolidate_metadata(path)


def _check_axes(model: str, axes: dict, spacing: dict, chunks) -> tuple[dict, tuple[int, int]]:
    if not isinstance(axes, dict) or len(axes) != 2:
        raise InputError(f"axes={list(axes) if isinstance(axes, dict) else axes!r} must name "
                         "exactly two parameters (a 2-D grid)")
    scalars = [n for n in workers.parameter_names(model)
               if workers.PARAMETERS[n].kind in ("float", "int")]
    out = {}
    for name, values in axes.items():
        if name not in scalars:
            raise InputError(f"axis {name!r} is not a scalar parameter of model {model!r}; use "
                             f"one of {', '.join(scalars)}")
        sp = spacing.get(name) if isinstance(spacing, dict) else None
        out[name] = S.check_axis_values(name, values, sp)  # the one rule, shared with the spec
    try:
        c = tuple(int(x) for x in chunks)
        ok = len(c) == 2 and all(x >= 1 for x in c) and all(
            float(x) == int(x) for x in chunks)
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise InputError(f"chunks={chunks!r} must be two positive integers (points per chunk "
                         "along each axis)")
    return out, c


def _attr_value(v: Any) -> Any:
    if isinstance(v, tuple):
        return [_attr_value(x) for x in v]
    if isinstance(v, np.generic):
        return v.item()
    return v


def bytes_per_point(model: str, integration: workers.Integration,
                    direction: str | None = None) -> int:
    """Uncompressed bytes that one grid point takes in the arrays of a sweep (with its
    ``direction``: the jump flags, and both sweeps and the coexistence flag for 'both')."""
    extra = S.extra_dim_sizes(model, integration)
    return sum(np.dtype(v.dtype).itemsize * (extra[v.extra_dim] if v.extra_dim else 1)
               * (len(S.DIRECTION_VALUES) if per_direction else 1)
               for v, per_direction in S.sweep_variables(direction).values())


def _compressors() -> tuple:
    """The bytes-to-bytes codecs of every stored array: zstd (zarr's default), then a crc32c
    checksum of the compressed chunk, so that a flipped byte is found on reading (stores written
    before it was added have zstd alone and stay readable)."""
    from zarr.codecs import Crc32cCodec, ZstdCodec

    return (ZstdCodec(level=0), Crc32cCodec())


def _template(name, axes, spacing, chunks, model, params, integration, thresholds,
              continuation, spec_text, fingerprint, continuation_axis=None, direction=None):
    import dask.array as da  # here: reading a store (list, inspect, status) needs no dask

    dims = tuple(axes)
    shape = tuple(len(v) for v in axes.values())
    extra = S.extra_dim_sizes(model, integration)
    coords = {}
    for d, v in axes.items():
        coords[d] = xr.Variable((d,), v, S.axis_attrs(d, spacing[d]))
    for d, n in extra.items():
        attrs = {"long_name": S.EXTRA_DIM_LONG_NAMES[d]}
        if d == "state":
            attrs["state_components"] = S.state_components(model)
        coords[d] = xr.Variable((d,), np.arange(n, dtype=np.int32), attrs)
    data_vars = {}
    encoding = {d: {"compressors": _compressors()} for d in coords}
    for vname, (spec, per_direction) in S.sweep_variables(direction).items():
        lead = (S.DIRECTION_DIM,) if per_direction else ()
        n_dir = (len(S.DIRECTION_VALUES),) if per_direction else ()
        vdims = dims + lead + ((spec.extra_dim,) if spec.extra_dim else ())
        vshape = shape + n_dir + ((extra[spec.extra_dim],) if spec.extra_dim else ())
        zchunks = tuple(chunks) + n_dir + ((extra[spec.extra_dim],) if spec.extra_dim else ())
        data = da.full(vshape, spec.fill_value, dtype=spec.dtype, chunks=vshape)
        data_vars[vname] = xr.Variable(vdims, data, S.variable_attrs(vname, model))
        encoding[vname] = {"chunks": zchunks, "fill_value": spec.fill_value,
                           "compressors": _compressors()}
    grid = S.chunk_grid(shape, chunks)
    data_vars[S.DONE_VARIABLE] = xr.Variable(
        S.CHUNK_DIMS, da.zeros(grid, dtype="int8", chunks=grid),
        {"long_name": "1 once the pipeline chunk's data are written, 0 before",
         "flag_values": [0, 1], "flag_meanings": "pending done"})
    encoding[S.DONE_VARIABLE] = {"chunks": (1, 1), "fill_value": 0,
                                 "compressors": _compressors()}
    attrs = {
        "title": f"gearatlas regime atlas sweep {name!r}",
        "Conventions": "CF-1.10",
        "schema_version": S.SCHEMA_VERSION,
        "sweep": name,
        "model": model,
        "axes": list(dims),
        "chunk_shape": list(chunks),
        "continuation": bool(continuation),
    }
    if continuation_axis is not None:
        attrs["continuation_axis"] = continuation_axis
    if direction is not None:
        attrs["direction"] = direction
    attrs.update({f"param_{k}": _attr_value(v) for k, v in params.items() if k not in axes})
    attrs.update({f"integration_{k}": _attr_value(v) for k, v in integration.as_dict().items()})
    attrs.update({f"threshold_{k}": _attr_value(v) for k, v in thresholds.as_dict().items()})
    attrs.update({
        "spec_text": spec_text,
        "spec_fingerprint": fingerprint,
        "gearatlas_version": package_version(),
        "created": datetime.now(UTC).isoformat(timespec="seconds"),
    })
    return xr.Dataset(data_vars, coords, attrs), encoding


def _ensure_root(path: str) -> None:
    """Create the root group of a new store at the local directory ``path`` (a directory or
    missing, with its parent: :func:`create_sweep` checked); refuse a directory that holds
    something else."""
    if os.path.exists(path):
        ref = store_ref(path)
        root = _group(ref)
        if root is None and run(_list_dir(ref.store, "")):
            raise InputError(f"store {path!r} is a non-empty directory that is not a zarr "
                             "store; give a new path for the store")
        if root is not None:
            if S.STORE_MARKER not in root.attrs:
                raise InputError(f"store {path!r} is a zarr store but not a gearatlas store; "
                                 "give a new path for the store")
            return
    zarr.open_group(path, mode="a", zarr_format=3,
                    attributes={S.STORE_MARKER: "gearatlas regime atlas",
                                "schema_version": S.SCHEMA_VERSION})


def _is_array(path: str, key: str) -> bool:
    """Whether the node ``key`` of the store at ``path`` is a readable zarr (v3) array."""
    try:
        zarr.open_array(store_ref(path).store, path=key, mode="r", zarr_format=3)
    except Exception:  # missing, a group, unreadable metadata
        return False
    return True


def create_sweep(store, name: str, *, axes: dict[str, np.ndarray], spacing: dict[str, str],
                 chunks: tuple[int, int], model: str, params: dict,
                 integration: workers.Integration, thresholds: workers.Thresholds,
                 continuation: bool, spec_text: str, fingerprint: str,
                 overwrite: bool = False, continuation_axis: str | None = None,
                 direction: str | None = None, make_parents: bool = False) -> None:
    """Create sweep ``name`` in ``store``: its group, fill values and metadata, nothing computed.

    Parameters
    ----------
    store : str, path or zarr.storage.LocalStore
        Store directory; created (with its root group) when missing. Its parent must exist
        unless ``make_parents``. The path's rule is :func:`catalogs._layout.check_store_path`.
    name : str
        Sweep name, the group name.
    axes : dict of str to 1-D array
        The two grid axes, in dimension order (first = first dim); strictly monotonic.
    spacing : dict of str to {'linear', 'log', 'list'}
        How each axis was generated (drives log axes in plots).
    chunks : (int, int)
        Points per pipeline chunk along each axis = the zarr chunk shape.
    model : {'gear6dof', 'sdof'}
    params : dict or workers.ResolvedParameters
        Fixed parameter overrides, resolved and validated here (all values are stored); a
        :class:`workers.ResolvedParameters` of ``model`` (a spec's ``resolved_params``) is
        taken as it is, not resolved again. Axis names in it are left out.
    integration, thresholds : Integration, Thresholds
    continuation : bool
        Whether points continue from their predecessor along the frequency axis.
    spec_text, fingerprint : str
        The sweep spec's text and a fingerprint of everything that determines the results.
    overwrite : bool
        Delete and recreate an existing sweep of a different fingerprint.
    continuation_axis : str, optional
        The continued axis when it is not ``mesh_frequency`` (stored as an attribute).
    direction : {'up', 'down', 'both'}, optional
        A continuation sweep's direction when the spec gives one: the sweep then stores the
        ``jump`` flags, and with 'both' every variable has a ``direction`` dim (up, down)
        after the grid dims, and ``coexistence`` is stored.
    make_parents : bool
        Create the store's missing parent directories (as ``run_sweep`` does for a spec's
        store); by default a missing parent is refused.

    Raises
    ------
    InputError
        For bad arguments, a store path that is not a gearatlas store, or an existing sweep
        ``name`` with another fingerprint when ``overwrite`` is false.

    Notes
    -----
    An existing sweep with the same fingerprint is left as is (resume): its completed chunks
    stay and :func:`completed_chunks` reports them.
    """
    path = local_path(store)
    check_store_path(path)
    S.check_new_name(name)
    if model not in workers.MODELS:
        raise InputError(f"model={model!r} is not a model; use one of {', '.join(workers.MODELS)}")
    if not isinstance(integration, workers.Integration):
        raise InputError(f"integration={integration!r} must be a workers.Integration")
    if not isinstance(thresholds, workers.Thresholds):
        raise InputError(f"thresholds={thresholds!r} must be a workers.Thresholds")
    if not isinstance(fingerprint, str) or not fingerprint:
        raise InputError(f"fingerprint={fingerprint!r} must be a non-empty string")
    if not isinstance(spec_text, str):
        raise InputError(f"spec_text={spec_text!r} must be a string (the spec's TOML text)")
    axes, chunks = _check_axes(model, axes, spacing, chunks)
    if isinstance(params, workers.ResolvedParameters):  # e.g. a spec's, resolved there
        fixed = params.without(axes)  # still resolved: taken as it is when of this model
    else:
        fixed = {k: v for k, v in (params or {}).items() if k not in axes}
    resolved = workers.resolve_parameters(model, fixed)  # a plain dict is resolved here, once
    ds, encoding = _template(name, axes, spacing, chunks, model, resolved, integration,
                             thresholds, continuation, spec_text, fingerprint,
                             continuation_axis, direction)
    ensure_store_parent(path, make_parents=make_parents)  # every argument checked: now write
    _ensure_root(path)
    with store_lock(path):
        group_dir = os.path.join(path, name)
        store = LocalStore(path)
        group = _group(store_ref(store), name)
        existing = None if group is None else dict(group.attrs)
        if existing is None and run(_list_dir(store, name)):
            # arrays without a readable group zarr.json: which spec made them is unknown
            if not overwrite:
                raise InputError(
                    f"sweep {name!r} in store {path!r} has arrays but its group metadata "
                    f"({os.path.join(group_dir, 'zarr.json')}) is missing or unreadable, so the "
                    "spec that made them is unknown; it is left untouched: restore that file, "
                    "or use --overwrite to recompute the sweep")
            run(store.delete_dir(name))
        if existing is not None:
            same = (existing.get("spec_fingerprint") == fingerprint
                    and existing.get("schema_version") == S.SCHEMA_VERSION)
            if existing.get("reclassify_pending") is not None and not overwrite:
                raise InputError(
                    f"sweep {name!r} in store {path!r} was being relabelled by `gearatlas "
                    "reclassify`, which was interrupted: complete it with `gearatlas reclassify "
                    f"{path} --sweep {name} {existing['reclassify_pending']}`, or use "
                    "--overwrite to recompute the sweep")
            if same:
                broken = [v for v in ds.variables
                          if not _is_array(path, f"{name}/{v}")]
                if not broken:
                    return
                if len(broken) < len(ds.variables):
                    _recreate_arrays(path, name, ds, encoding, broken, existing)
                    return
            if not same and not overwrite:
                raise InputError(refusal(path, name, existing, ds, fingerprint))
            root = zarr.open_group(path, mode="r+", use_consolidated=False)
            del root[name]
        ds.to_zarr(path, group=name, mode="w", compute=False, zarr_format=3,
                   consolidated=False, encoding=encoding)
        reconsolidate(path)


#: Thresholds that ``gearatlas reclassify`` re-applies from the stored metrics (with
#: ``converge`` off for the LLE ones; see ``pipeline.reclassify``).
RECLASSIFIABLE = ("lle_zero_tolerance", "lle_sigmas", "marginal_sigmas", "jump_threshold",
                  "coexistence_tolerance", "shrink_ratio")


def _shown(value: Any) -> str:
    if isinstance(value, list):
        return "[" + ", ".join(_shown(v) for v in value) + "]"
    if isinstance(value, str):
        return repr(value)
    if isinstance(value, bool) or value is None:
        return str(value).lower() if isinstance(value, bool) else "none"
    return repr(value) if isinstance(value, float) else str(value)


def _axis_change(name: str, old: np.ndarray | None, new: np.ndarray) -> str | None:
    if old is None:
        return f"{name} (new axis, {len(new)} values)"
    if old.shape == new.shape and np.array_equal(old, new):
        return None
    if len(old) != len(new):
        head = f"{name} num {len(old)} -> {len(new)}"
    else:
        head = f"{name} values"
    if len(old) and len(new) and (old[0] != new[0] or old[-1] != new[-1]):
        head += (f" (range {float(old[0])!r} .. {float(old[-1])!r} -> {float(new[0])!r} .. "
                 f"{float(new[-1])!r})")
    elif len(old) == len(new):
        k = int(np.flatnonzero(old != new)[0])
        head += f" differ (value {k}: {float(old[k])!r} -> {float(new[k])!r})"
    return head


def spec_differences(path: str, name: str, existing: dict, ds: xr.Dataset) -> list[tuple]:
    """What differs between sweep ``name`` as stored (its group attributes ``existing`` and
    axis coordinates) and a new spec's template ``ds``: ``(key, text)`` pairs, ``key`` the
    setting name (``threshold_*``, ``param_*``, ``integration_*``, an axis name, ...)."""
    out = []
    old_axes, new_axes = list(existing.get("axes") or []), list(ds.attrs["axes"])
    if old_axes != new_axes:
        out.append(("axes", f"axes {', '.join(old_axes) or '?'} -> {', '.join(new_axes)}"))
    else:
        for axis in new_axes:
            try:
                arr = zarr.open_array(store_ref(path).store, path=f"{name}/{axis}", mode="r")
                old = np.asarray(arr[...], dtype=float)
                old_spacing = arr.attrs.get("spacing")
            except Exception:  # unreadable coordinate: compare the rest
                old, old_spacing = None, None
            change = _axis_change(axis, old, np.asarray(ds[axis].values, dtype=float))
            if change:
                out.append((axis, change))
            new_spacing = ds[axis].attrs.get("spacing")
            if old is not None and old_spacing != new_spacing:
                out.append((axis, f"{axis} spacing {_shown(old_spacing)} -> "
                                  f"{_shown(new_spacing)}"))
    skip = {"title", "sweep", "axes", "spec_text", "spec_fingerprint", "gearatlas_version",
            "created", "Conventions", "schema_version", "reclassified",
            "reclassify_pending"}
    keys = [k for k in ds.attrs if k not in skip]
    keys += [k for k in existing if k not in skip and k not in ds.attrs
             and k.startswith(("param_", "integration_", "threshold_", "continuation",
                               "direction", "model", "chunk_shape"))]
    for key in keys:
        old, new = existing.get(key, None), ds.attrs.get(key, None)
        if isinstance(new, tuple):
            new = list(new)
        if old == new:
            continue
        label = key.split("_", 1)[1] if key.startswith(
            ("param_", "integration_", "threshold_")) else key
        out.append((key, f"{label} {_shown(old) if key in existing else '(not stored)'} -> "
                         f"{_shown(new) if key in ds.attrs else '(not set)'}"))
    if existing.get("schema_version") != S.SCHEMA_VERSION:
        out.append(("schema_version", f"schema_version {existing.get('schema_version')!r} -> "
                                      f"{S.SCHEMA_VERSION!r}"))
    return out


def _extension(path: str, name: str, ds: xr.Dataset, keys: list[str]) -> str:
    """Where only one axis changed and its new values hold all the stored ones, with the new
    ones in one block at either end: the spec line that sweeps just the new block."""
    axes = [k for k in keys if k in ds.attrs["axes"]]
    if len(set(keys)) != 1 or len(axes) != 1:
        return ""
    axis = axes[0]
    try:
        arr = zarr.open_array(store_ref(path).store, path=f"{name}/{axis}", mode="r")
        old = np.asarray(arr[...], dtype=float)
    except Exception:
        return ""
    new = np.asarray(ds[axis].values, dtype=float)
    if len(new) <= len(old) or not np.all(np.isin(old, new)):
        return ""
    extra = new[~np.isin(new, old)]
    k = len(extra)
    if not (np.array_equal(new[:-k], old) or np.array_equal(new[k:], old)):
        return ""
    if k == 1:
        table = f"{{ values = [{float(extra[0])!r}] }}"
    else:
        steps = np.diff(extra)
        log = np.all(extra > 0) and np.allclose(np.diff(np.log(extra)),
                                                np.log(extra[1] / extra[0]), rtol=1e-9)
        if np.allclose(steps, steps[0], rtol=1e-9):
            table = f"{{ start = {float(extra[0])!r}, stop = {float(extra[-1])!r}, num = {k} }}"
        elif log:
            table = (f"{{ start = {float(extra[0])!r}, stop = {float(extra[-1])!r}, num = {k}, "
                     "spacing = \"log\" }")
        else:
            table = "{ values = [" + ", ".join(repr(float(v)) for v in extra) + "] }"
    return (f"; to add only the {k} new {axis} values, keep this sweep and submit them as "
            f"another: name = \"{name}_{axis}\", {axis} = {table}")


def refusal(path: str, name: str, existing: dict, ds: xr.Dataset, fingerprint: str) -> str:
    """The one-line refusal of a spec that differs from sweep ``name``'s stored one: what
    differs (name, old -> new) and the command for each way on."""
    diffs = spec_differences(path, name, existing, ds)
    if not diffs:
        return (f"sweep {name!r} already exists in store {path!r} with a different spec "
                f"(fingerprint "
                f"{existing.get('spec_fingerprint')!r}, this spec {fingerprint!r}); use "
                "--overwrite to recompute it or give the sweep a new name")
    what = ", ".join(text for _, text in diffs)
    thresholds = [k for k, _ in diffs if k.startswith("threshold_")]
    if len(thresholds) == len(diffs) and all(k[len("threshold_"):] in RECLASSIFIABLE
                                             for k in thresholds):
        sets = " ".join(f"--set {k[len('threshold_'):]}={_shown(ds.attrs[k])}"
                        for k in thresholds)
        how = (f"only classifier thresholds changed: relabel the stored points with "
               f"`gearatlas reclassify {path} --sweep {name} {sets}`, or use --overwrite to "
               "recompute the sweep")
    else:
        grown = any(k in ds.attrs["axes"] for k, _ in diffs)
        how = ("use --overwrite to recompute the sweep (its stored results are deleted), "
               f"or give this spec a new sweep name (e.g. name = \"{name}_2\") to keep both")
        if grown:
            how += "; a changed axis makes a new grid (the stored points are not reused)"
            extension = _extension(path, name, ds, [k for k, _ in diffs])
            if extension:
                how += extension
        if any(k[len("threshold_"):] in RECLASSIFIABLE for k in thresholds):
            how += "; `gearatlas reclassify` re-applies threshold-only changes"
    return (f"sweep {name!r} already exists in store {path!r} with a different spec: {what}; "
            f"{how}")


def _recreate_arrays(path: str, name: str, ds: xr.Dataset, encoding: dict,
                     broken: list, attrs: dict) -> None:
    """Create the arrays of sweep ``name`` whose metadata are missing or unreadable (a creation
    that was interrupted, a damaged ``zarr.json``), from the same spec's template, keeping every
    other array and every stored chunk: a chunk file under a recreated array reads again (or is
    found damaged by the verification and recomputed)."""
    store = LocalStore(path)
    for v in broken:  # regenerated identically below (same fingerprint, same template)
        run(store.delete(f"{name}/{v}/zarr.json"))
    sub = ds.drop_vars([v for v in ds.data_vars if v not in broken])
    sub.attrs = dict(attrs)  # the group's own attributes (its creation time) stay as they were
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        sub.to_zarr(path, group=name, mode="a", compute=False, zarr_format=3,
                    consolidated=False, encoding={v: encoding[v] for v in broken
                                                  if v in encoding})

