"""gearatlas workers: the model, the compiled integrator, analysis and the classifier.

What a dask worker runs for one chunk of grid points (:func:`run_chunk`), and the same for one
point for inspection (:func:`run_point`). No dask here; numba is imported on the first
integration (:func:`warmup` compiles the kernel ahead of time, once per numba cache directory).
"""

from ._compile import COMPILE_MESSAGE, kernel_cached, warmup
from ._errors import InputError
from ._exports import lazy_exports
from .codes import Regime, Status
from .parameters import (
    MODELS,
    PARAMETERS,
    STIFFNESS_FORMS,
    DimensionlessGroups,
    ParameterInfo,
    ResolvedParameters,
    default_parameters,
    dimensionless_groups,
    gear_geometry,
    parameter_names,
    resolve_parameters,
    with_overrides,
)
from .settings import (
    LEGACY_VALUES,
    SETTING_NAMES,
    Integration,
    Thresholds,
    canonical_settings,
    split_settings,
)

#: public name -> the module that defines it, imported on first use (numpy, and numba for the
#: kernel, only when a result or the analysis is asked for: the command line starts at once)
_LAZY = {
    **dict.fromkeys(("DIRECTIONS", "run_chunk", "run_continuation", "run_point", "state_names",
                     "state_size"), "._run"),
    **dict.fromkeys(("ChunkResult", "ChunkVariables", "PointResult"), "._results"),
    "plot_point": "._point_plots",  # matplotlib only when a figure is drawn
    **dict.fromkeys(("REGIME_CODES", "REGIME_NOT_COMPUTED", "REGIMES", "STATUS",
                     "STATUS_CODES", "STATUS_NOT_COMPUTED"), ".codes"),
    **dict.fromkeys(("N_LINES", "classify", "dominant_lines", "find_period",
                     "lyapunov_estimate", "spectrum"), ".analysis"),
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())


__all__ = [
    "InputError",
    "Regime",
    "Status",
    "MODELS",
    "PARAMETERS",
    "STIFFNESS_FORMS",
    "ParameterInfo",
    "DimensionlessGroups",
    "default_parameters",
    "dimensionless_groups",
    "gear_geometry",
    "parameter_names",
    "resolve_parameters",
    "ResolvedParameters",
    "with_overrides",
    "Integration",
    "Thresholds",
    "SETTING_NAMES",
    "LEGACY_VALUES",
    "canonical_settings",
    "REGIME_CODES",
    "STATUS_CODES",
    "split_settings",
    "REGIMES",
    "REGIME_NOT_COMPUTED",
    "STATUS",
    "STATUS_NOT_COMPUTED",
    "N_LINES",
    "find_period",
    "lyapunov_estimate",
    "spectrum",
    "dominant_lines",
    "classify",
    "ChunkResult",
    "ChunkVariables",
    "DIRECTIONS",
    "run_continuation",
    "PointResult",
    "run_chunk",
    "run_point",
    "plot_point",
    "state_size",
    "state_names",
    "warmup",
    "kernel_cached",
    "COMPILE_MESSAGE",
]
