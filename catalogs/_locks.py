"""The writers' locks: one exclusive lock file per sweep, and a short one for the store's root.

Lock files are local files next to the store (``STORE.NAME.lock``, ``STORE.lock``), so only a
local store directory can be locked (:func:`catalogs._layout.local_path`).
"""

from __future__ import annotations

import contextlib
import errno
import json
import os
import socket
import time
from datetime import UTC, datetime

from workers import InputError

from . import _schema as S
from ._layout import ensure_store_parent, local_path

__all__ = ["sweep_lock", "store_lock"]


def _lock_path(path: str, name: str | None) -> str:
    # Next to the store, not inside it: zarr warns about foreign files within a hierarchy.
    return f"{path}.{name}.lock" if name else f"{path}.lock"


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:
        return True
    try:  # a zombie (exited, not yet reaped) is dead for our purpose
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            return fh.read().rsplit(")", 1)[1].split()[0] != "Z"
    except (OSError, IndexError):
        return True


def _read_lock(lockfile: str) -> dict | None:
    try:
        with open(lockfile, encoding="utf-8") as fh:
            return json.loads(fh.read())
    except FileNotFoundError:
        return {}
    except (OSError, ValueError):
        return None  # being written, or garbage


def _holder_dead(holder: dict | None, lockfile: str) -> bool:
    if holder is None:  # unreadable: stale only once it is clearly not being written
        try:
            return time.time() - os.path.getmtime(lockfile) > 10.0
        except OSError:
            return True
    if holder.get("host") != socket.gethostname():
        return False  # cannot tell from here
    pid = holder.get("pid")
    return not (isinstance(pid, int) and _pid_alive(pid))


def _acquire(lockfile: str, describe, *, wait: float = 0.0) -> str:
    """Create ``lockfile`` exclusively; take over a stale one; returns our token."""
    token = json.dumps({"pid": os.getpid(), "host": socket.gethostname(),
                        "since": datetime.now(UTC).isoformat(timespec="seconds"),
                        "nonce": os.urandom(8).hex()})
    deadline = time.monotonic() + wait
    while True:
        try:
            fd = os.open(lockfile, os.O_CREAT | os.O_EXCL | os.O_WRONLY, 0o644)
        except FileExistsError:
            pass
        except OSError as exc:
            if exc.errno in (errno.ENOENT, errno.EACCES, errno.EROFS):
                raise InputError(f"cannot create the lock file {lockfile!r} ({exc.strerror}); "
                                 "make sure the store's directory exists and is writable") from None
            raise
        else:
            with os.fdopen(fd, "w", encoding="utf-8") as fh:
                fh.write(token)
            return token
        holder = _read_lock(lockfile)
        if holder == {}:  # vanished meanwhile: try again
            continue
        if _holder_dead(holder, lockfile):
            _break_stale(lockfile, holder)
            continue
        if time.monotonic() < deadline:
            time.sleep(0.05)
            continue
        raise InputError(describe(holder or {}))


def _break_stale(lockfile: str, holder: dict | None) -> None:
    """Move a stale lock aside; if a live process re-took it meanwhile, put that one back."""
    aside = f"{lockfile}.stale.{os.getpid()}.{os.urandom(4).hex()}"
    try:
        os.rename(lockfile, aside)
    except FileNotFoundError:
        return
    if _read_lock(aside) != holder and holder is not None:
        with contextlib.suppress(OSError):
            os.link(aside, lockfile)  # fails if someone else has it now: fine either way
    with contextlib.suppress(OSError):
        os.unlink(aside)


def _release(lockfile: str, token: str) -> None:
    try:
        with open(lockfile, encoding="utf-8") as fh:
            if fh.read() != token:
                return  # not ours any more (taken over as stale): leave it
        os.unlink(lockfile)
    except FileNotFoundError:
        pass


@contextlib.contextmanager
def sweep_lock(store, name: str, *, make_parents: bool = False):
    """Hold the exclusive write lock of sweep ``name`` in ``store``.

    The lock is the file ``STORE.NAME.lock`` next to the store, created with
    ``O_CREAT | O_EXCL`` and holding the pid and host name of its owner. A lock whose pid is
    dead on this host is stale and taken over; a lock held by a live process (or by any
    process on another host) raises.

    Parameters
    ----------
    store : str, path or zarr.storage.LocalStore
        The store directory (it need not exist yet; its parent must, unless
        ``make_parents``). Other stores cannot be locked (InputError naming what works).
    name : str
        The sweep name.
    make_parents : bool
        Create the store's missing parent directories first (where the lock file goes), as
        :func:`catalogs.create_sweep` does with ``make_parents``.

    Raises
    ------
    InputError
        ``sweep 'x' in 'store' is being written by pid N on host H; ...``

    Examples
    --------
    >>> with sweep_lock("atlas.zarr", "demo"):      # doctest: +SKIP
    ...     create_sweep("atlas.zarr", "demo", ...)
    """
    path = local_path(store)
    S.check_name(name)
    if make_parents:
        ensure_store_parent(path, make_parents=True)
    lockfile = _lock_path(path, name)

    def describe(holder):
        return (f"sweep {name!r} in {path!r} is being written by pid {holder.get('pid', '?')} "
                f"on host {holder.get('host', '?')}; wait for it to finish, or if that process "
                f"is gone, delete {lockfile!r} and rerun")

    token = _acquire(lockfile, describe)
    try:
        yield lockfile
    finally:
        _release(lockfile, token)


@contextlib.contextmanager
def store_lock(path: str):
    """Short exclusive lock for creating/deleting groups and reconsolidating the root."""
    lockfile = _lock_path(path, None)

    def describe(holder):
        return (f"store {path!r} is being modified by pid {holder.get('pid', '?')} on host "
                f"{holder.get('host', '?')}; retry in a moment, or delete {lockfile!r} if that "
                "process is gone")

    token = _acquire(lockfile, describe, wait=30.0)
    try:
        yield
    finally:
        _release(lockfile, token)

