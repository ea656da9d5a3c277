"""Shared pytest configuration (keep it small: several helpers add to it)."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

# The independent reference implementations live in tests/naive.py; make ``import naive``
# work whichever way pytest imports the test modules.
_TESTS = str(Path(__file__).resolve().parent)
if _TESTS not in sys.path:
    sys.path.insert(0, _TESTS)


@pytest.fixture(scope="module")
def cluster():
    """A real two-worker dask cluster on loopback, one per test module (faults kill workers)."""
    from distributed import LocalCluster

    with LocalCluster(n_workers=2, threads_per_worker=1, processes=True, host="127.0.0.1",
                      dashboard_address="127.0.0.1:0") as c:
        yield c
