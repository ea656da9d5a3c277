"""gearatlas catalogs: the regime atlas store (the only module that knows its zarr layout),
opening and listing sweeps in xarray, decoding the CF regime flags, and the plots.

Writing (used by ``pipeline``; a local store directory): :func:`create_sweep`, then
``open_writer(store, name).write(chunk_index, result)`` per chunk (:func:`write_chunk` is the
same for one chunk, kept for existing scripts), :func:`completed_chunks`, :func:`sweep_lock`.
Checking and repair: :func:`verify_sweep`, :func:`verify_store`, :func:`repair_sweep`.
Reading (a store directory, a URL or a ``zarr.storage`` store): :func:`open_sweep`,
:func:`open_atlas`, :func:`list_sweeps`, :func:`sweep_summary` and the regime helpers. Plots
return the :class:`matplotlib.figure.Figure` and write PNG, SVG or PDF when given a path.

Importing the package is cheap: each name is imported from its module (xarray and zarr for
the atlas, dask for writing, matplotlib for the plots) on first use.
"""

from workers._exports import lazy_exports

#: public name -> the module that defines it (imported on first use, see ``__getattr__``)
_LAZY = {
    "NOT_COMPUTED": "._schema",
    "NOT_COMPUTED_LABEL": "._schema",
    "SCHEMA_VERSION": "._schema",
    "VARIABLES": "._schema",
    # the store's rules, asked by the spec at the edge (one home each)
    "SPACINGS": "._schema",
    "check_axis_values": "._schema",
    "check_new_name": "._schema",
    "chunk_grid": "._schema",
    "points_in_chunks": "._schema",
    "check_store_path": "._layout",
    "frequency_axis": "._atlas",
    "list_sweeps": "._atlas",
    "open_atlas": "._atlas",
    "open_sweep": "._atlas",
    "regime_boundaries": "._atlas",
    "regime_counts": "._atlas",
    "regime_labels": "._atlas",
    "select_line": "._atlas",
    "status_counts": "._atlas",
    "sweep_settings": "._atlas",
    "sweep_summary": "._atlas",
    "REGIME_COLORS": "._plots",
    "plot_bifurcation": "._plots",
    "plot_lle_map": "._plots",
    "plot_period_map": "._plots",
    "plot_point": "workers._point_plots",  # beside workers.PointResult, which it draws
    "plot_regime_map": "._plots",
    "plot_separation_map": "._plots",
    "SweepWriter": "._write",
    "completed_chunks": "._write",
    "create_sweep": "._create",
    "open_writer": "._write",
    "sweep_lock": "._locks",
    "write_chunk": "._write",
    "bytes_per_point": "._create",
    "plot_hysteresis": "._plots",
    "select_direction": "._plots",
    "plot_jumps": "._plots",
    **dict.fromkeys(("coexistence", "continued_axis", "hysteresis_intervals", "jump_counts",
                     "jumps"), "._hysteresis"),
    **dict.fromkeys(("REPAIR_HINT", "Damage", "VerifyReport", "counts_robust", "done_chunks",
                     "read_robust", "repair_sweep", "verify_store", "verify_sweep"),
                    "._verify"),
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = [
    "SCHEMA_VERSION",
    "VARIABLES",
    "NOT_COMPUTED",
    "NOT_COMPUTED_LABEL",
    "SPACINGS",
    "check_axis_values",
    "check_new_name",
    "chunk_grid",
    "points_in_chunks",
    "check_store_path",
    "create_sweep",
    "write_chunk",
    "open_writer",
    "SweepWriter",
    "completed_chunks",
    "sweep_lock",
    "bytes_per_point",
    "verify_sweep",
    "REPAIR_HINT",
    "verify_store",
    "repair_sweep",
    "done_chunks",
    "read_robust",
    "counts_robust",
    "Damage",
    "VerifyReport",
    "open_sweep",
    "open_atlas",
    "continued_axis",
    "jumps",
    "jump_counts",
    "coexistence",
    "hysteresis_intervals",
    "plot_hysteresis",
    "plot_jumps",
    "list_sweeps",
    "sweep_summary",
    "sweep_settings",
    "regime_labels",
    "regime_counts",
    "status_counts",
    "regime_boundaries",
    "frequency_axis",
    "select_line",
    "REGIME_COLORS",
    "plot_regime_map",
    "plot_lle_map",
    "plot_period_map",
    "plot_separation_map",
    "plot_bifurcation",
    "plot_point",
    "select_direction",
]
