"""Reading a store's layout through zarr's public API: which store, its sweeps, a sweep's
group, and which chunk objects an array has stored.

A store is given as a local directory path, a URL (``file://``, ``s3://``, ... read through
fsspec) or a :mod:`zarr.storage` store object (``LocalStore``, ``MemoryStore``,
``FsspecStore``, ...). Reading works from any of them; writing (locks, creation, chunks) needs
a local directory, see :func:`local_path`. The layout itself is :mod:`catalogs._schema`'s.
"""

from __future__ import annotations

import asyncio
import importlib.metadata
import os
import threading
from collections.abc import Coroutine
from dataclasses import dataclass
from typing import Any, TypeVar

import numpy as np
import zarr
from zarr.abc.store import Store
from zarr.storage import LocalStore

from workers import InputError

from . import _schema as S

__all__ = ["StoreRef", "store_ref", "open_store", "check_store", "local_path", "check_store_path",
           "ensure_store_parent", "sweep_groups",
           "sweep_names", "sweep_group", "sweep_group_attrs", "check_schema", "checked_sweep",
           "stored_chunks", "done_grid", "run"]

T = TypeVar("T")


@dataclass(frozen=True)
class StoreRef:
    """A store as gearatlas reads it.

    Attributes
    ----------
    store : zarr.abc.store.Store
        zarr's store object (read-only when made from a path or URL).
    label : str
        How messages name the store: the normalised path, the URL, or the store's repr.
    local : str or None
        The store's local directory, where locks and writing work; None for other stores.
    """

    store: Store
    label: str
    local: str | None


_io_loop: tuple[int, asyncio.AbstractEventLoop] | None = None
_io_lock = threading.Lock()


def _loop() -> asyncio.AbstractEventLoop:
    """This process's event loop for the store's async calls, running in a daemon thread
    (made on first use, and again in a forked child, where the thread did not survive)."""
    global _io_loop
    with _io_lock:
        if _io_loop is None or _io_loop[0] != os.getpid():
            loop = asyncio.new_event_loop()
            threading.Thread(target=loop.run_forever, name="gearatlas-store-io",
                             daemon=True).start()
            _io_loop = (os.getpid(), loop)
        return _io_loop[1]


def run(coro: Coroutine[Any, Any, T]) -> T:
    """Run ``coro`` (zarr's async store or array calls) to completion from synchronous code.

    zarr has no public synchronous runner for its async API, so this runs the coroutine on one
    long-lived event loop of this process, in its own thread (so it works where the calling
    thread already runs a loop, in a notebook): a new loop per call (:func:`asyncio.run`) would
    cost a loop and a thread pool per chunk written. Used for what zarr's synchronous API has
    no call for: listing a store's keys, and many chunk reads or writes at once. (A store whose
    client is tied to zarr's own loop would need that loop; the local, memory and ``file://``
    stores are not.)"""
    return asyncio.run_coroutine_threadsafe(coro, _loop()).result()


def store_ref(store) -> StoreRef:
    """The :class:`StoreRef` of ``store`` (a path, URL, zarr store or StoreRef), unchecked."""
    if isinstance(store, StoreRef):
        return store
    if isinstance(store, LocalStore):
        path = os.path.normpath(os.fspath(store.root))
        return StoreRef(store, path, path)
    if isinstance(store, Store):
        return StoreRef(store, repr(store), None)
    if not isinstance(store, (str, os.PathLike)):
        raise InputError(f"store={store!r} is not a path; give the directory of a zarr store "
                         "(or a URL, or a zarr.storage store object to read one)")
    text = os.fsdecode(store)
    if not text:
        raise InputError("store='' is empty; give the directory of a zarr store")
    if "://" in text:
        try:
            from zarr.storage import FsspecStore

            return StoreRef(FsspecStore.from_url(text, read_only=True), text, None)
        except ImportError:
            raise InputError(f"store {text!r} is a URL, which needs the fsspec package; install "
                             "it or give a local directory") from None
        except Exception as exc:
            raise InputError(f"store {text!r} cannot be opened through fsspec "
                             f"({type(exc).__name__}: {exc}); check the URL") from None
    path = os.path.normpath(text)
    return StoreRef(LocalStore(path, read_only=True), path, path)


def local_path(store) -> str:
    """The normalised local directory of ``store``, for writing; InputError for other stores.

    Locks are files next to the store (:mod:`catalogs._locks`), so only a local directory can
    be written safely."""
    ref = store_ref(store)
    if ref.local is None:
        hint = ""
        if ref.label.startswith("file://"):
            hint = f" (here: {ref.label[len('file://'):]!r})"
        raise InputError(f"store {ref.label!r} is not a local directory; writing a sweep (its "
                         "lock file, creation, chunks, repair) needs the store's local path"
                         f"{hint}; reading (open_sweep, list_sweeps, inspect) works from any "
                         "zarr store or URL")
    return ref.local


def check_store_path(store) -> str:
    """The rule of a local path to write a sweep's store at, new or existing: its one home
    (the spec checks it at the edge, before any work; :func:`catalogs.create_sweep` on entry).

    A non-empty path (str or os.PathLike) that is not an existing non-directory, whose nearest
    existing ancestor is a writable directory (so the missing directories can be made: see
    :func:`ensure_store_parent`). Returns the absolute path; InputError (one line) otherwise.
    """
    if not isinstance(store, (str, os.PathLike)) or str(store).strip() == "":
        raise InputError(f"store={store!r} is not a path; give a directory path such as "
                         "'atlas.zarr'")
    path = os.path.abspath(os.fspath(store))
    if os.path.exists(path) and not os.path.isdir(path):
        raise InputError(f"store={os.fspath(store)!r} exists and is not a directory; give a new "
                         "path or an existing zarr store")
    probe = path
    while not os.path.exists(probe):
        probe = os.path.dirname(probe)
    if not os.path.isdir(probe) or not os.access(probe, os.W_OK | os.X_OK):
        raise InputError(f"store={os.fspath(store)!r} is not writable (no write permission on "
                         f"{probe!r}); choose a writable location with --store")
    return path


def ensure_store_parent(path: str, *, make_parents: bool) -> None:
    """Make sure the parent directory of the store at local ``path`` exists (where the store
    and its lock files go): created with its missing ancestors when ``make_parents``, otherwise
    a missing one is refused (InputError)."""
    parent = os.path.dirname(os.path.abspath(path))
    if os.path.isdir(parent):
        return
    if make_parents:
        os.makedirs(parent, exist_ok=True)
        return
    raise InputError(f"store {path!r}: its parent directory does not exist; create it first "
                     "(or pass make_parents=True) or give another store path")


def _group(ref: StoreRef, path: str = "") -> zarr.Group | None:
    """The zarr (v3) group at ``path`` of the store, or None when there is none (missing,
    an array, unreadable metadata)."""
    try:
        return zarr.open_group(ref.store, path=path, mode="r", use_consolidated=False,
                               zarr_format=3)
    except Exception:
        return None


def open_store(store) -> StoreRef:
    """The checked :class:`StoreRef` of an existing gearatlas store; InputError otherwise."""
    ref = store_ref(store)
    path = ref.label
    if ref.local is not None:
        if not os.path.exists(path):
            raise InputError(f"store {path!r} does not exist; give the directory of a gearatlas "
                             "store (the 'store' of a sweep spec, written by `gearatlas submit`)")
        if not os.path.isdir(path):
            raise InputError(f"store {path!r} is a file, not a zarr store directory; give the "
                             "directory that `gearatlas submit` wrote")
    root = _group(ref)
    if root is None:
        raise InputError(f"store {path!r} is not a zarr (v3) store (no group zarr.json at its "
                         "root); give the directory that `gearatlas submit` wrote")
    if S.STORE_MARKER not in root.attrs:
        raise InputError(f"store {path!r} is a zarr store but not a gearatlas store (no "
                         f"{S.STORE_MARKER!r} attribute); write sweeps into a new store path")
    return ref


def check_store(store) -> str:
    """The normalised local path of an existing gearatlas store (for writing); InputError
    otherwise. Readers use :func:`open_store`, which takes any zarr store."""
    return local_path(open_store(store))


async def _list_dir(store: Store, prefix: str) -> list[str]:
    return [key async for key in store.list_dir(prefix)]


def sweep_groups(store) -> dict[str, zarr.Group]:
    """The sweep groups of a (checked) store, by name (sorted): its child groups that carry a
    ``spec_fingerprint``. One listing of the root and one metadata read per child."""
    ref = store_ref(store)
    out = {}
    for entry in sorted(run(_list_dir(ref.store, ""))):
        group = _group(ref, entry)
        if group is not None and "spec_fingerprint" in group.attrs:
            out[entry] = group
    return out


def sweep_names(store) -> list[str]:
    """Names of the sweep groups of a (checked) store (sorted)."""
    return list(sweep_groups(store))


def sweep_group(store, name: str) -> zarr.Group:
    """The (read-only) group of sweep ``name`` of a checked store; InputError naming the
    sweeps when there is none."""
    ref = store_ref(store)
    S.check_name(name)
    group = _group(ref, name)
    if group is None or "spec_fingerprint" not in group.attrs:
        names = sweep_names(ref)
        have = (f"its sweeps are: {', '.join(names)}" if names
                else "it holds no sweeps yet (run `gearatlas submit SPEC.toml`)")
        raise InputError(f"sweep {name!r} is not in store {ref.label!r}; {have}")
    return group


def sweep_group_attrs(store, name: str) -> dict:
    """Attributes of sweep ``name`` (a checked store); InputError naming the sweeps."""
    return dict(sweep_group(store, name).attrs)


def check_schema(store, name: str, attrs: dict) -> None:
    """InputError unless sweep ``name`` (its group attributes ``attrs``) has this gearatlas's
    schema_version."""
    version = attrs.get("schema_version")
    if version != S.SCHEMA_VERSION:
        raise InputError(
            f"sweep {name!r} in store {store_ref(store).label!r} has schema_version={version!r} "
            f"but this gearatlas ({package_version()}) reads schema_version={S.SCHEMA_VERSION}; "
            f"rerun its spec with `gearatlas submit SPEC --overwrite` or open it with gearatlas "
            f"{attrs.get('gearatlas_version', '(the version that wrote it)')}")


def checked_sweep(store, name: str) -> tuple[StoreRef, zarr.Group]:
    """The checked store and the group of its sweep ``name`` of this schema_version: the one
    check of a reading entry point."""
    ref = open_store(store)
    group = sweep_group(ref, name)
    check_schema(ref, name, dict(group.attrs))
    return ref, group


def package_version() -> str:
    try:
        return importlib.metadata.version("gearatlas")
    except importlib.metadata.PackageNotFoundError:
        return "unknown"


# --------------------------------------------------------------------------- chunk listing
async def _list_prefix(store: Store, prefix: str) -> list[str]:
    return [key async for key in store.list_prefix(prefix)]


def _local_chunks(root: str, prefix: str, ndim: int) -> tuple[set, list[str]]:
    """:func:`stored_chunks` of the array whose chunk keys start with ``prefix`` in the local
    store at ``root``, from an :func:`os.scandir` walk: the same keys zarr's
    ``LocalStore.list_prefix`` gives, but that stats every path through :mod:`pathlib` and is
    measured 4-10x slower for a 150 x 150 chunk grid, and listing the done markers is on the
    path of every ``list``, ``status`` and resume."""
    found: set[tuple[int, int]] = set()
    partial: list[str] = []

    def walk(d: str, key: str, index: tuple[int, ...]) -> None:
        try:
            entries = list(os.scandir(d))
        except (FileNotFoundError, NotADirectoryError):
            return
        for e in entries:
            if e.name.endswith(".partial"):
                partial.append(key + e.name)
                continue
            try:
                k = int(e.name)
            except ValueError:
                continue
            at = (*index, k)
            if len(at) == ndim:
                if e.is_file():
                    found.add(at[:2])
            elif e.is_dir():
                walk(e.path, f"{key}{e.name}/", at)

    walk(os.path.join(root, *prefix.strip("/").split("/")), prefix, ())
    return found, partial


def stored_chunks(array: zarr.Array) -> tuple[set[tuple[int, int]], list[str]]:
    """Grid-chunk indices (the first two chunk coordinates) of the chunk objects stored for
    ``array``, and the store keys of zarr's leftover ``*.partial`` files of interrupted writes.

    One listing of the array's chunk prefix (``Store.list_prefix``): no chunk is read, so it
    costs the same whatever the grid size. Only zarr's default ``/`` chunk key encoding is
    listed (every gearatlas store has it); NotImplementedError for another one."""
    encoding = array.metadata.chunk_key_encoding
    if (getattr(encoding, "name", "default") != "default"
            or getattr(encoding, "separator", "/") != "/"):
        raise NotImplementedError("only zarr's default '/' chunk key encoding is listed")
    prefix = f"{array.path}/c/" if array.path else "c/"
    ndim = array.ndim
    if isinstance(array.store, LocalStore):
        return _local_chunks(os.fspath(array.store.root), prefix, ndim)
    found: set[tuple[int, int]] = set()
    partial: list[str] = []
    for key in run(_list_prefix(array.store, prefix)):
        parts = key[len(prefix):].split("/")
        if parts[-1].endswith(".partial"):
            partial.append(key)
            continue
        if len(parts) != ndim:
            continue
        try:
            found.add((int(parts[0]), int(parts[1])) if ndim >= 2 else (int(parts[0]),))
        except ValueError:
            continue
    return found, partial


def done_grid(group: zarr.Group) -> np.ndarray:
    """Boolean chunk-grid array: True where the sweep ``group``'s ``chunk_done`` marker object
    exists (one listing, never a read of every marker: a pending chunk has no object, its
    marker being the fill 0). KeyError when the group has no ``chunk_done``."""
    done = group[S.DONE_VARIABLE]
    files, _ = stored_chunks(done)
    grid = np.zeros(done.shape, dtype=bool)
    for i, j in files:
        if i < grid.shape[0] and j < grid.shape[1]:
            grid[i, j] = True
    return grid
