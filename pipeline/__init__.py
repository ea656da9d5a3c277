"""gearatlas pipeline: sweep specs, chunk planning, dask submission with resume, and the CLI.

Thin by design: the physics is in :mod:`workers`, the store layout in :mod:`catalogs`.

Examples
--------
>>> from pipeline import load_spec, run_sweep          # doctest: +SKIP
>>> summary = run_sweep(load_spec("examples/demo.toml"))  # doctest: +SKIP
>>> import pipeline                                    # doctest: +SKIP
>>> ds = pipeline.submit("examples/demo.toml")         # doctest: +SKIP
"""

from workers._exports import lazy_exports

#: public name -> its module, imported on first use (``pipeline.cli`` starts without numpy)
_LAZY = {
    "Chunk": ".plan", "plan_chunks": ".plan", "iter_chunks": ".plan",
    "SweepSummary": ".run", "run_sweep": ".run",
    "Axis": "._axis", "SweepSpec": ".spec", "load_spec": ".spec", "parse_spec": ".spec",
    "submit": "._submit", "close_session": "._submit", "reclassify": "._reclassify",
    "settings_from_text": "._settings_text",
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = ["SweepSpec", "load_spec", "parse_spec", "plan_chunks", "iter_chunks", "run_sweep",
           "Axis", "Chunk", "SweepSummary", "submit", "close_session",
           "reclassify", "settings_from_text"]
