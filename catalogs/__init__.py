"""gearatlas catalogs: the regime atlas store (the only module that knows its zarr layout),
opening and listing sweeps in xarray, decoding the CF regime flags, and the plots.

Writing (used by ``pipeline``): :func:`create_sweep`, :func:`open_writer`, :func:`write_chunk`,
:func:`completed_chunks`, :func:`sweep_lock`. Checking and repair: :func:`verify_sweep`,
:func:`verify_store`, :func:`repair_sweep`. Reading: :func:`open_sweep`, :func:`open_atlas`,
:func:`list_sweeps`, :func:`sweep_summary` and the regime helpers. Plots return the
:class:`matplotlib.figure.Figure` and write PNG, SVG or PDF when given a path.
"""

from ._atlas import (
    frequency_axis,
    list_sweeps,
    open_atlas,
    open_sweep,
    regime_boundaries,
    regime_counts,
    regime_labels,
    select_line,
    status_counts,
    sweep_settings,
    sweep_summary,
)
from ._plots import (
    REGIME_COLORS,
    plot_bifurcation,
    plot_lle_map,
    plot_period_map,
    plot_point,
    plot_regime_map,
    plot_separation_map,
)
from ._schema import NOT_COMPUTED, NOT_COMPUTED_LABEL, SCHEMA_VERSION, VARIABLES
from ._store import (
    SweepWriter,
    bytes_per_point,
    completed_chunks,
    create_sweep,
    open_writer,
    sweep_lock,
    write_chunk,
)
from ._verify import (
    REPAIR_HINT,
    Damage,
    VerifyReport,
    counts_robust,
    done_chunks,
    read_robust,
    repair_sweep,
    verify_store,
    verify_sweep,
)

__all__ = [
    "SCHEMA_VERSION",
    "VARIABLES",
    "NOT_COMPUTED",
    "NOT_COMPUTED_LABEL",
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
]
