"""The store's writing side, as one import for older callers: its parts live in

- :mod:`catalogs._layout`: which store, its sweeps and their groups, chunk listings (reading);
- :mod:`catalogs._locks`: the writers' lock files;
- :mod:`catalogs._create`: creating (or resuming, or refusing) a sweep's group;
- :mod:`catalogs._write`: writing a chunk's results and reading which chunks are done.

The names here are those modules' (``pipeline._reclassify`` imports some of them from here).
"""

from __future__ import annotations

from ._create import RECLASSIFIABLE, bytes_per_point, create_sweep, refusal, spec_differences
from ._create import reconsolidate as _reconsolidate
from ._layout import check_schema, check_store, sweep_group_attrs, sweep_names
from ._layout import local_path as _path
from ._layout import package_version as _package_version
from ._locks import store_lock as _store_lock
from ._locks import sweep_lock
from ._write import SweepWriter, completed_chunks, open_writer, write_chunk

__all__ = ["create_sweep", "open_writer", "SweepWriter", "write_chunk", "completed_chunks",
           "sweep_lock", "bytes_per_point", "check_store", "check_schema", "sweep_group_attrs",
           "sweep_names", "refusal", "spec_differences", "RECLASSIFIABLE", "_reconsolidate",
           "_store_lock", "_path", "_package_version"]
