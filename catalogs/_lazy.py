"""A module imported on first attribute access, for modules whose import costs more than the
commands that load them use (``gearatlas list`` reads a store with zarr alone)."""

from __future__ import annotations

import importlib
from typing import Any


class LazyModule:
    """``xr = LazyModule("xarray")``: ``xr.Dataset`` imports xarray then."""

    def __init__(self, name: str):
        self._name = name

    def __getattr__(self, attr: str) -> Any:
        return getattr(importlib.import_module(self._name), attr)

    def __repr__(self) -> str:
        return f"<lazy module {self._name!r}>"
