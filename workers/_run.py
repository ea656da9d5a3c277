"""Typed layer over the kernel: validate, tabulate, allocate, integrate, analyse, classify.

The runs of a chunk (:func:`run_chunk`, :func:`run_continuation`) and of one point
(:func:`run_point`); what they return is in :mod:`workers._results`.

Importing this module does not import numba: the model (:mod:`workers._model`) and the kernel
driver are imported by the functions that need them, so that the command line starts at once.
"""

from __future__ import annotations

import numpy as np

from ._errors import InputError
from ._results import ChunkResult, ChunkVariables, PointResult
from .analysis import REGIMES, STATUS
from .parameters import (
    PARAMETERS,
    STATE_NAMES,
    STATE_SIZE,
    DimensionlessGroups,
    dimensionless_groups,
    parameter_names,
    resolve_parameters,
    with_overrides,
)
from .settings import Integration, Thresholds

__all__ = ["DIRECTIONS", "run_chunk", "run_continuation", "run_point", "state_size",
           "state_names"]

#: Sweep directions of a continuation: increasing or decreasing values of the continued axis.
DIRECTIONS = ("up", "down")


def state_size(model: str) -> int:
    """Number of first-order states of ``model`` (10 for 'gear6dof', 2 for 'sdof')."""
    parameter_names(model)  # validates the model name
    return STATE_SIZE[model]


def state_names(model: str) -> tuple[str, ...]:
    """Names of the state components of ``model``, in state order (dimensionless)."""
    parameter_names(model)
    return STATE_NAMES[model]


def _prepare(model: str, params: dict | None, varying: dict[str, np.ndarray]):
    """Resolve every point's parameters and dimensionless groups; arrays of shape S."""
    base = resolve_parameters(model, params)  # as it is when already resolved (a sweep's)
    names = list(varying)
    arrays = [np.asarray(varying[n]) for n in names]
    for n in names:
        if n not in PARAMETERS or model not in PARAMETERS[n].models:
            raise InputError(f"unknown varying parameter {n!r} for model {model!r}; use one of "
                             f"{', '.join(parameter_names(model))}")
    try:
        arrays = np.broadcast_arrays(*arrays)
    except ValueError:
        shapes = sorted({a.shape for a in arrays})
        raise InputError(f"varying arrays have shapes {shapes!r} that do not broadcast to one "
                         "chunk shape; give arrays of one shape (np.meshgrid) or open grids "
                         "(np.ix_)") from None
    shape = arrays[0].shape if arrays else ()
    groups = []
    flat = [a.reshape(-1) for a in arrays]
    n_points = int(np.prod(shape)) if shape else 1
    for i in range(n_points):
        overrides = {n: (f[i].item() if hasattr(f[i], "item") else f[i])
                     for n, f in zip(names, flat, strict=True)}
        groups.append(dimensionless_groups(model, with_overrides(base, overrides)))
    return base, shape, groups


def _integrate(model: str, groups: list[DimensionlessGroups], integration: Integration,
               thresholds: Thresholds, order: np.ndarray, source: np.ndarray,
               y_start: np.ndarray, velocity: bool):
    """Run the kernel on flat points and analyse; returns a dict of flat arrays."""
    from ._compile import ensure_compiled
    from ._windows import integrate_points

    if len(groups):
        ensure_compiled()  # the first call of a process: compiled once per cache dir
    return integrate_points(model, groups, integration, thresholds, order, source, y_start,
                            velocity)


def _start_states(groups, initial_states):
    from ._model import initial_state

    dim = len(initial_state(groups[0]))
    if initial_states is None:
        return np.array([initial_state(g) for g in groups]).reshape(len(groups), dim)
    y = np.asarray(initial_states, dtype=float).reshape(len(groups), -1)
    if y.shape[1] != dim or not np.all(np.isfinite(y)):
        raise InputError(f"initial state of shape {y.shape!r} must have {dim} finite components "
                         "per point")
    return y


def run_chunk(model: str, params: dict | None, varying: dict[str, np.ndarray], *,
              integration: Integration | None = None, thresholds: Thresholds | None = None,
              continue_along: int | None = None, reverse: bool = False) -> ChunkResult:
    """Integrate, analyse and classify a chunk of grid points.

    Parameters
    ----------
    model : {'gear6dof', 'sdof'}
    params : dict or None
        Fixed parameter overrides of the model defaults (strings are parsed), or a
        :class:`workers.ResolvedParameters` (what a sweep spec passes), taken as it is.
    varying : dict of str to ndarray
        Parameter name -> values, arrays that broadcast to one chunk shape S (e.g.
        ``np.meshgrid(a, b, indexing="ij")``, or the open grid ``np.ix_(a, b)``, which is
        smaller to send to a worker). Each point is ``params`` updated by its varying values.
    integration : Integration, optional
    thresholds : Thresholds, optional
    continue_along : int, optional
        Axis of S along which each point starts from the final state of its predecessor
        (the first from ``x0``, ``v0``): continuation, the way frequency jumps show up.
    reverse : bool
        Continue from the last point of each row to the first (a down sweep) instead.

    Returns
    -------
    ChunkResult

    Raises
    ------
    InputError
        For a bad model, parameter, value or setting, before anything is integrated.

    Examples
    --------
    >>> import numpy as np
    >>> from workers import Integration, run_chunk
    >>> res = run_chunk("sdof", {"load": 0.1}, {"mesh_frequency": np.array([0.5, 0.8])},
    ...                 integration=Integration(steps_per_period=64, transient_periods=100,
    ...                                         sample_periods=64, max_period=8))
    >>> res.regime.shape
    (2,)
    """
    integration = integration or Integration()
    thresholds = thresholds or Thresholds()
    if not isinstance(integration, Integration) or not isinstance(thresholds, Thresholds):
        raise InputError("integration and thresholds must be Integration and Thresholds objects")
    if not varying:
        raise InputError("varying is empty; give at least one parameter with an array of values")
    _, shape, groups = _prepare(model, params, varying)
    n = len(groups)
    index = np.arange(n).reshape(shape)
    source = np.full(n, -1, dtype=np.int64)
    if continue_along is not None:
        if not isinstance(continue_along, int) or not 0 <= continue_along < len(shape):
            raise InputError(f"continue_along={continue_along!r} is not an axis of the chunk "
                             f"shape {shape!r}")
        moved = np.moveaxis(index, continue_along, -1)
        if reverse:
            moved = moved[..., ::-1]
        source[moved[..., 1:].reshape(-1)] = moved[..., :-1].reshape(-1)
        order = moved.reshape(-1)  # along each row, in order
    else:
        if reverse:
            raise InputError("reverse=True needs continue_along (the axis to sweep down)")
        order = index.reshape(-1)
    y_start = _start_states(groups, None)
    flat, _ = _integrate(model, groups, integration, thresholds, order.astype(np.int64), source,
                         y_start, velocity=False)
    return ChunkResult(**{k: v.reshape(shape + v.shape[1:]) for k, v in flat.items()})


def run_continuation(model: str, params: dict | None, varying: dict[str, np.ndarray], *,
                     continue_along: int, directions: tuple[str, ...] = ("up",),
                     integration: Integration | None = None,
                     thresholds: Thresholds | None = None) -> ChunkVariables:
    """A continuation chunk swept in one or both directions, with its jumps and coexistence.

    Each direction is :func:`run_chunk` with ``continue_along`` (``'down'``: ``reverse``).
    Returns every :class:`ChunkResult` variable, plus ``jump`` (int8 flags of
    :func:`workers.hysteresis.branch_jumps` along the continued axis, at
    ``thresholds.jump_threshold``); with both directions each variable gains an axis of
    length 2 right after the chunk's two axes (up, down), and ``coexistence`` (int8, 1 where
    :func:`workers.hysteresis.coexisting` at ``thresholds.coexistence_tolerance``) is added.
    """
    from .hysteresis import chunk_flags

    thresholds = thresholds or Thresholds()
    if not directions or any(d not in DIRECTIONS for d in directions) or \
            len(set(directions)) != len(directions):
        raise InputError(f"directions={directions!r} must be ('up',), ('down',) or "
                         "('up', 'down')")
    per = {d: run_chunk(model, params, varying, integration=integration, thresholds=thresholds,
                        continue_along=continue_along, reverse=d == "down").variables()
           for d in directions}
    flags = chunk_flags(per, continue_along, thresholds.jump_threshold,
                        thresholds.coexistence_tolerance)
    for d, res in per.items():
        res["jump"] = flags["jump"][d]
    if len(directions) == 1:
        return ChunkVariables(per[directions[0]])
    up, down = (per[d] for d in DIRECTIONS)
    axis = up["regime"].ndim  # right after the chunk axes
    out = ChunkVariables({k: np.stack([up[k], down[k]], axis=axis) for k in up})
    out["coexistence"] = flags["coexistence"]
    return out


def run_point(model: str, params: dict | None = None, *, integration: Integration | None = None,
              thresholds: Thresholds | None = None, initial_state: np.ndarray | None = None,
              trajectory: bool = False) -> PointResult:
    """Integrate, analyse and classify one point, optionally keeping its trajectory.

    Parameters
    ----------
    model : {'gear6dof', 'sdof'}
    params : dict, optional
        Parameter overrides (strings are parsed), or a :class:`workers.ResolvedParameters`,
        taken as it is.
    initial_state : ndarray, optional
        Full initial state (10 components for 'gear6dof', 2 for 'sdof'); default from ``x0``,
        ``v0`` with the bearings at their static deflection.
    trajectory : bool
        Keep the DTE time history, its velocity and the full spectrum of the sampled window.

    Examples
    --------
    >>> from workers import run_point
    >>> run_point("sdof", {"mesh_frequency": 0.5}).regime
    'periodic'
    """
    integration = integration or Integration()
    thresholds = thresholds or Thresholds()
    resolved = resolve_parameters(model, params)
    groups = [dimensionless_groups(model, resolved)]
    y_start = _start_states(groups, initial_state)
    flat, extra = _integrate(model, groups, integration, thresholds, np.zeros(1, np.int64),
                             np.full(1, -1, np.int64), y_start, velocity=trajectory)
    spsp = integration.spectrum_samples_per_period
    traj = {}
    if trajectory:
        h = extra["periods"][0] / spsp
        start = int(flat["transient_periods_used"][0]) * extra["periods"][0]
        m = extra["series"].shape[1]
        traj = dict(time=start + h * np.arange(m), dte=extra["series"][0],
                    dte_velocity=extra["series_velocity"][0],
                    spectrum_order=extra["spectrum"][0], spectrum_amplitude=extra["spectrum"][1][0])
    code = int(flat["regime"][0])
    return PointResult(
        model=model, params=resolved, groups=groups[0], integration=integration,
        regime=REGIMES[code], regime_code=code, period=int(flat["period"][0]),
        lle=float(flat["lle"][0]), lle_error=float(flat["lle_error"][0]),
        dte_mean=float(flat["dte_mean"][0]), dte_rms=float(flat["dte_rms"][0]),
        dte_peak_to_peak=float(flat["dte_peak_to_peak"][0]),
        separation_fraction=float(flat["separation_fraction"][0]),
        backside_fraction=float(flat["backside_fraction"][0]),
        transient_periods_used=int(flat["transient_periods_used"][0]),
        status=STATUS[int(flat["status"][0])],
        poincare_dte=flat["poincare_dte"][0], poincare_state=extra["poincare_state"][0],
        poincare_dte_velocity=extra["poincare_velocity"][0],
        line_order=flat["line_order"][0], line_amplitude=flat["line_amplitude"][0],
        initial_state=flat["initial_state"][0], final_state=flat["final_state"][0],
        **traj,
    )

