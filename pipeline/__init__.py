"""gearatlas pipeline: sweep specs, chunk planning, dask submission with resume, and the CLI.

Thin by design: the physics is in :mod:`workers`, the store layout in :mod:`catalogs`.

Examples
--------
>>> from pipeline import load_spec, run_sweep          # doctest: +SKIP
>>> summary = run_sweep(load_spec("examples/demo.toml"))  # doctest: +SKIP
>>> import pipeline                                    # doctest: +SKIP
>>> ds = pipeline.submit("examples/demo.toml")         # doctest: +SKIP
"""

from ._reclassify import reclassify
from ._submit import close_session, submit
from .plan import Chunk, iter_chunks, plan_chunks
from .run import SweepSummary, run_sweep
from .spec import Axis, SweepSpec, load_spec, parse_spec

__all__ = ["SweepSpec", "load_spec", "parse_spec", "plan_chunks", "iter_chunks", "run_sweep",
           "Axis", "Chunk", "SweepSummary", "submit", "close_session",
           "reclassify"]
