"""gearatlas pipeline: sweep specs, chunk planning, dask submission with resume, and the CLI.

Thin by design: the physics is in :mod:`workers`, the store layout in :mod:`catalogs`.

Examples
--------
>>> from pipeline import load_spec, run_sweep          # doctest: +SKIP
>>> summary = run_sweep(load_spec("examples/demo.toml"))  # doctest: +SKIP
>>> import pipeline                                    # doctest: +SKIP
>>> ds = pipeline.submit("examples/demo.toml")         # doctest: +SKIP
"""

import importlib

#: public name -> its module, imported on first use (``pipeline.cli`` starts without numpy)
_LAZY = {
    "Chunk": ".plan", "plan_chunks": ".plan", "iter_chunks": ".plan",
    "SweepSummary": ".run", "run_sweep": ".run",
    "Axis": ".spec", "SweepSpec": ".spec", "load_spec": ".spec", "parse_spec": ".spec",
    "submit": "._submit", "close_session": "._submit", "reclassify": "._reclassify",
}


def __getattr__(name: str):
    module = _LAZY.get(name)
    if module is None:
        try:  # a submodule not imported yet (``pipeline._submit``, ``workers.analysis``)
            return importlib.import_module(f".{name}", __name__)
        except ModuleNotFoundError as exc:
            if exc.name != f"{__name__}.{name}":  # a dependency of that submodule is missing
                raise
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}") from None
    value = getattr(importlib.import_module(module, __name__), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted([*globals(), *_LAZY])


__all__ = ["SweepSpec", "load_spec", "parse_spec", "plan_chunks", "iter_chunks", "run_sweep",
           "Axis", "Chunk", "SweepSummary", "submit", "close_session",
           "reclassify"]
