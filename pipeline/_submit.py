"""The notebook-first entry point: :func:`submit` a spec, get the atlas back as a Dataset.

Built on :func:`pipeline.run_sweep`; what it adds is the choice of cluster (a given client, the
default client of ``distributed``, or one embedded cluster per Python session, kept for later
calls) and a clear error where a script lacks its ``if __name__ == "__main__":`` guard.
"""

from __future__ import annotations

import ast
import atexit
import multiprocessing
import os
import sys
import threading
from typing import Any

from workers import InputError

from .spec import SweepSpec, load_spec, parse_spec

__all__ = ["submit", "session_client", "close_session"]

GUARD_HINT = ("put the call under `if __name__ == '__main__':` (dask starts its worker "
              "processes by re-importing the main script, which then calls it again)")

_session: dict[str, Any] = {}
_session_lock = threading.Lock()


def _as_spec(spec_or_path: Any, store: Any) -> SweepSpec:
    if isinstance(spec_or_path, SweepSpec):
        return spec_or_path if store is None else spec_or_path.with_store(store)
    if isinstance(spec_or_path, str) and ("\n" in spec_or_path
                                          or spec_or_path.lstrip().startswith("[")):
        return parse_spec(spec_or_path, store=store, source="spec text")
    if isinstance(spec_or_path, (str, os.PathLike)):
        return load_spec(spec_or_path, store=store)
    raise InputError(f"spec {spec_or_path!r} is not a sweep spec; give a pipeline.SweepSpec, "
                     "the path of a TOML spec or TOML text")


def _guarded(tree: ast.Module, lineno: int) -> bool:
    """Whether line ``lineno`` of a module lies in a top-level ``if __name__ == '__main__':``."""
    for node in tree.body:
        end = getattr(node, "end_lineno", node.lineno)
        if not node.lineno <= lineno <= end:
            continue
        if not isinstance(node, ast.If):
            return False
        parts = list(ast.walk(node.test))
        names = {n.id for n in parts if isinstance(n, ast.Name)}
        consts = {c.value for c in parts if isinstance(c, ast.Constant)}
        return "__name__" in names and "__main__" in consts  # either branch: do not guess
    return True  # not found: do not guess


def check_main_guard() -> None:
    """Raise :class:`InputError` where starting worker processes would re-run the caller.

    Worker processes are spawned: each re-imports the main script (as ``__mp_main__``), so a
    call at the top level of a script without the ``__main__`` guard starts again in every
    worker (which then waits on the sweep's lock, and the nannies fail to start). Detected in
    the parent, from the script's source, before any process starts; and in a child being
    bootstrapped, where the call must not run at all.
    """
    if multiprocessing.parent_process() is not None and "__mp_main__" in sys.modules:
        frame = sys._getframe(1)
        while frame is not None:
            if frame.f_globals.get("__name__") == "__mp_main__":
                raise InputError(f"pipeline.submit() was called while a worker process was "
                                 f"importing the main script; {GUARD_HINT}")
            frame = frame.f_back
    main = sys.modules.get("__main__")
    path = getattr(main, "__file__", None)
    if not path or not os.path.isfile(path):
        return  # Jupyter, `python -c`, the REPL: nothing to re-import
    frame = sys._getframe(1)
    while frame is not None:
        if frame.f_globals is vars(main) and frame.f_code.co_name == "<module>":
            break
        frame = frame.f_back
    if frame is None:
        return
    try:
        with open(path, encoding="utf-8") as fh:
            tree = ast.parse(fh.read(), filename=path)
    except (OSError, SyntaxError, ValueError):
        return
    if not _guarded(tree, frame.f_lineno):
        raise InputError(f"{os.path.basename(path)} line {frame.f_lineno} calls "
                         f"pipeline.submit() at the top level of the script; {GUARD_HINT}")


def close_session() -> None:
    """Close the embedded cluster that :func:`submit` started (also done at interpreter exit)."""
    with _session_lock:
        client, cluster = _session.pop("client", None), _session.pop("cluster", None)
    if client is not None:
        client.close()
    if cluster is not None:
        cluster.close()


def session_client(workers: int | None = None):
    """The client of this session's embedded cluster, started on first use (``workers``
    processes, default one per core) and kept until :func:`close_session` or exit."""
    from distributed import Client

    from .run import default_workers, local_cluster

    with _session_lock:
        cluster = _session.get("cluster")
        if cluster is not None and cluster.status.name in ("closing", "closed"):
            _session.clear()
            cluster = None
        if cluster is None:
            check_main_guard()
            cluster = local_cluster(workers or default_workers())
            _session["cluster"] = cluster
            _session["client"] = Client(cluster, set_as_default=False)
            if not _session.get("atexit"):
                atexit.register(close_session)
                _session["atexit"] = True
        elif workers is not None and len(cluster.workers) != workers:
            cluster.scale(workers)
            _session["client"].wait_for_workers(workers)
        return _session["client"]


def _default_client():
    try:
        from distributed import default_client

        return default_client()
    except ValueError:  # no client made yet
        return None


def submit(spec_or_path: Any, client: Any = None, *, store: Any = None,
           workers: int | None = None, progress: bool = True, overwrite: bool = False):
    """Compute a sweep (only what is not stored yet) and return its atlas as an xarray.Dataset.

    Parameters
    ----------
    spec_or_path : SweepSpec, path or str
        The sweep: a :class:`pipeline.SweepSpec`, the path of a TOML spec, or TOML text.
    client : distributed.Client, optional
        The cluster to use. Default: the client ``distributed`` already has as its default
        (e.g. ``Client("tcp://...")`` made earlier), else an embedded cluster started once per
        Python session (``workers`` processes, default one per core), kept for later calls and
        closed at interpreter exit (or by :func:`pipeline.close_session`).
    store : path, optional
        Overrides the spec's store.
    workers : int, optional
        Worker processes of the session's embedded cluster (only when it is used).
    progress : bool
        Show a ``tqdm.auto`` progress bar (a widget in Jupyter, text on stderr elsewhere).
    overwrite : bool
        Replace an existing sweep of the same name made from a different spec.

    Returns
    -------
    xarray.Dataset
        ``catalogs.open_sweep(store, name)``.

    Raises
    ------
    InputError
        Bad input (one line naming the value and the fix), before any work; also where a
        script calls this at its top level without the ``if __name__ == "__main__":`` guard.

    Examples
    --------
    >>> import pipeline, catalogs                          # doctest: +SKIP
    >>> ds = pipeline.submit("examples/demo.toml")         # doctest: +SKIP
    >>> catalogs.regime_counts(ds)                         # doctest: +SKIP
    """
    import catalogs

    from .run import run_sweep

    spec = _as_spec(spec_or_path, store)
    if workers is not None and (isinstance(workers, bool) or not isinstance(workers, int)
                                or workers < 1):
        raise InputError(f"workers={workers!r} must be a positive integer, e.g. workers=2")
    if client is None:
        client = _default_client()
    if client is None:
        client = session_client(workers)
    link = getattr(client, "dashboard_link", None)
    if link:
        print(f"dashboard: {link}", flush=True)
    run_sweep(spec, client=client, overwrite=overwrite, progress="auto" if progress else False,
              report=False)
    return catalogs.open_sweep(spec.store, spec.name)

