"""Plots of a sweep: regime, LLE, period and separation maps, bifurcation diagrams, hysteresis
and jumps (the plot of one point, ``plot_point``, is beside the point's result, in
:mod:`workers._point_plots`; ``catalogs.plot_point`` is the same function).

Every function builds a :class:`matplotlib.figure.Figure` without pyplot (no global state, no
display needed: the Agg, SVG and PDF canvases draw it), returns it, and writes it to ``path``
(.png, .svg or .pdf) when one is given. Axis labels come from the variables' ``long_name`` and
``units`` attributes, with the model's symbol of the quantity.
"""

from __future__ import annotations

import re
from typing import Any

import numpy as np
import xarray as xr
from matplotlib import colormaps
from matplotlib.collections import PatchCollection
from matplotlib.colors import BoundaryNorm, ListedColormap, Normalize, TwoSlopeNorm
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch, Rectangle
from matplotlib.ticker import MaxNLocator

from workers import InputError
from workers._figures import check_figure_path as _check_path
from workers._figures import save_figure as _finish

from . import _schema as S
from ._atlas import frequency_axis, select_line
from ._flags import _flags

__all__ = [
    "REGIME_COLORS",
    "plot_regime_map",
    "plot_lle_map",
    "plot_period_map",
    "plot_separation_map",
    "plot_bifurcation",
    "select_direction",
]

REGIME_COLORS = {
    "periodic": "#4c72b0",
    "subharmonic": "#55a868",
    "quasiperiodic": "#dd8452",
    "chaotic": "#c44e52",
    "unbounded": "#222222",
}
NOT_COMPUTED_COLOR = "#d9d9d9"
NO_PERIOD_COLOR = "#f0e6c8"
NOT_OK_HATCH = "////"
NOT_OK_EDGE = "0.55"  # mid grey: visible on dark and on pale cells

#: Symbols (matplotlib mathtext) of the quantities, shown after the long_name in labels.
SYMBOLS = {
    "mesh_frequency": r"$\Omega$", "mesh_damping": r"$\zeta_h$", "load": r"$F_T$",
    "x0": r"$X_0$", "v0": r"$X'_0$", "module": r"$m_n$", "teeth_pinion": r"$z_1$",
    "teeth_gear": r"$z_2$", "pressure_angle_deg": r"$\alpha$", "face_width": r"$w$",
    "density": r"$\rho$", "mesh_stiffness": r"$k_m$", "stiffness_ratio": r"$k_d/k_s$",
    "half_backlash": r"$b$", "support_stiffness": r"$k_b$", "support_damping": r"$\zeta_b$",
    "friction": r"$\mu$", "harmonics": r"$H$",
    "lle": r"$\lambda_1$", "period": r"$n$", "poincare_dte": r"$X$", "dte_mean": r"$X$",
    "dte_rms": r"$X$", "dte_peak_to_peak": r"$X$",
}
#: How a dimensionless ('1') quantity is scaled, for the brackets of its label.
_SCALES = {"lle": r"per unit $\tau$", "lle_error": r"per unit $\tau$",
           "period": "mesh periods"}


# --------------------------------------------------------------------------- helpers
def _regime_color(name: str, i: int) -> str:
    return REGIME_COLORS.get(name, f"C{i % 10}")


def _check_sweep(ds) -> None:
    if not isinstance(ds, xr.Dataset) or "regime" not in ds or len(S.axis_names(ds.attrs)) != 2:
        raise InputError("expected a sweep Dataset (from catalogs.open_sweep) with a 'regime' "
                         f"variable and two 'axes'; got {type(ds).__name__}")


def _axes_names(ds) -> tuple[str, str]:
    x = frequency_axis(ds)
    y = next(a for a in S.axis_names(ds.attrs) if a != x)
    return x, y


def _units_text(units: str) -> str:
    """CF units as mathtext: 'N m-1' -> 'N m$^{-1}$'."""
    return re.sub(r"([A-Za-z])(-?\d+)\b", r"\1$^{\2}$", units)


def _units_of(da: xr.DataArray) -> str:
    """What goes in the label's brackets: the units, or the scale of a dimensionless quantity
    ('' when plainly dimensionless)."""
    units = da.attrs.get("units")
    if units == "1" and da.name in S.HALF_BACKLASH_SCALED:
        return "half-backlash"  # dimensionless, but the scale matters to the reader
    if units == "1" or units is None:
        return _SCALES.get(str(da.name), "")
    return _units_text(units)


def _name_of(da: xr.DataArray) -> str:
    """long_name and symbol, e.g. 'bearing support stiffness $k_b$'."""
    name = str(da.attrs.get("long_name", da.name))
    symbol = SYMBOLS.get(str(da.name))
    return f"{name} {symbol}" if symbol else name


def _label(da: xr.DataArray, *, short: bool = False) -> str:
    """'long_name symbol [units]'; ``short``: the symbol alone when there is one."""
    units = _units_of(da)
    name = SYMBOLS.get(str(da.name), _name_of(da)) if short else _name_of(da)
    return f"{name} [{units}]" if units else name


def _not_ok_cells(ds, x, y) -> np.ndarray:
    """Computed cells whose classification status is not 'ok' (unsettled, ...), as (y, x)."""
    values, meanings = _flags(ds["status"])
    status = _grid(ds, "status", x, y)
    ok = [v for v, m in zip(values, meanings, strict=True) if m == "ok"]
    return np.isin(status, values) & ~np.isin(status, ok)


def _hatch_not_ok(ax, ds, x, y) -> list:
    """Hatch the computed cells whose status is not 'ok'; the legend handle (or none)."""
    cells = _not_ok_cells(ds, x, y)
    if not cells.any():
        return []
    xe, ye = _edges(ds[x]), _edges(ds[y])
    rects = [Rectangle((xe[j], ye[i]), xe[j + 1] - xe[j], ye[i + 1] - ye[i])
             for i, j in np.argwhere(cells)]
    ax.add_collection(PatchCollection(rects, facecolor="none", edgecolor=NOT_OK_EDGE,
                                      linewidth=0.0, hatch=NOT_OK_HATCH, zorder=3,
                                      label="status not ok"))
    values, meanings = _flags(ds["status"])
    status = _grid(ds, "status", x, y)
    present = [m for v, m in zip(values, meanings, strict=True) if (status[cells] == v).any()]
    return [Patch(facecolor="white", edgecolor=NOT_OK_EDGE, hatch=NOT_OK_HATCH,
                  label="status " + ", ".join(present))]


def _is_log(coord: xr.DataArray) -> bool:
    return coord.attrs.get("spacing") == "log" and bool(np.all(np.asarray(coord) > 0))


def _edges(coord: xr.DataArray) -> np.ndarray:
    """Cell edges around the coordinate values (geometric midpoints on a log axis)."""
    v = np.asarray(coord.values, dtype=float)
    log = _is_log(coord)
    w = np.log10(v) if log else v
    if w.size == 1:
        half = 0.05 if log else (0.05 * abs(w[0]) or 0.5)
        e = np.array([w[0] - half, w[0] + half])
    else:
        mid = (w[1:] + w[:-1]) / 2
        e = np.concatenate([[w[0] - (mid[0] - w[0])], mid, [w[-1] + (w[-1] - mid[-1])]])
    return 10.0**e if log else e


def _setup_grid_axes(ax, ds, x, y) -> None:
    ax.set_xlabel(_label(ds[x]))
    ax.set_ylabel(_label(ds[y]))
    if _is_log(ds[x]):
        ax.set_xscale("log")
    if _is_log(ds[y]):
        ax.set_yscale("log")


def _title(ds, what: str, regime: np.ndarray) -> str:
    name = ds.attrs.get("sweep", "")
    model = ds.attrs.get("model", "")
    missing = int((regime == S.NOT_COMPUTED).sum())
    text = f"{what} of sweep {name!r} ({model})"
    if missing:
        text += f"\n{missing} of {regime.size} points not computed yet"
    return text


def _grid(ds, var, x, y) -> np.ndarray:
    return np.asarray(ds[var].transpose(y, x).values)


def _legend(ax, handles, *, title=None, outside=True):
    if not handles:
        return None
    if outside:
        return ax.legend(handles=handles, title=title, loc="upper left",
                         bbox_to_anchor=(1.02, 1.0), borderaxespad=0.0, fontsize="small")
    return ax.legend(handles=handles, title=title, fontsize="small")


def _overlay(ax, xe, ye, regime: np.ndarray, values, meanings) -> list:
    """Grey cells for points not computed, black for unbounded ones; their legend handles."""
    handles = []
    not_computed = ~np.isin(regime, values)
    if not_computed.any():
        ax.pcolormesh(xe, ye, np.ma.masked_where(~not_computed, np.ones(regime.shape)),
                      cmap=ListedColormap([NOT_COMPUTED_COLOR]), vmin=0, vmax=2)
        handles.append(Patch(facecolor=NOT_COMPUTED_COLOR, edgecolor="0.5",
                             label="not computed"))
    if "unbounded" in meanings:
        code = values[meanings.index("unbounded")]
        unb = regime == code
        if unb.any():
            ax.pcolormesh(xe, ye, np.ma.masked_where(~unb, np.ones(regime.shape)),
                          cmap=ListedColormap([REGIME_COLORS["unbounded"]]), vmin=0, vmax=2)
            handles.append(Patch(facecolor=REGIME_COLORS["unbounded"], label="unbounded"))
    return handles


# --------------------------------------------------------------------------- maps
def plot_regime_map(ds: xr.Dataset, path=None) -> Figure:
    """The 2-D grid coloured by regime, with a legend of every regime.

    The frequency axis (``mesh_frequency`` if swept) is horizontal; a log-spaced axis is drawn
    on a log scale; points not computed yet are grey and listed as 'not computed'.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep from :func:`catalogs.open_sweep`.
    path : str or path, optional
        Write the figure there (.png, .svg or .pdf).

    Returns
    -------
    matplotlib.figure.Figure
    """
    _check_sweep(ds)
    path = _check_path(path)
    x, y = _axes_names(ds)
    values, meanings = _flags(ds["regime"])
    regime = _grid(ds, "regime", x, y)
    index = np.full(regime.shape, len(values), dtype=float)
    for i, v in enumerate(values):
        index[regime == v] = i
    colors = [_regime_color(m, i) for i, m in enumerate(meanings)] + [NOT_COMPUTED_COLOR]
    cmap = ListedColormap(colors)
    norm = BoundaryNorm(np.arange(-0.5, len(colors) + 0.5), cmap.N)
    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    ax.pcolormesh(_edges(ds[x]), _edges(ds[y]), index, cmap=cmap, norm=norm)
    _setup_grid_axes(ax, ds, x, y)
    handles = [Patch(facecolor=c, label=m) for m, c in zip(meanings, colors, strict=False)]
    if (index == len(values)).any():
        handles.append(Patch(facecolor=NOT_COMPUTED_COLOR, edgecolor="0.5", label="not computed"))
    handles += _hatch_not_ok(ax, ds, x, y)
    _legend(ax, handles, title="regime")
    ax.set_title(_title(ds, "regime map", regime))
    return _finish(fig, path)


def _scalar_map(ds, var, *, cmap, norm, label, what, extra_handles=()
                ) -> tuple[Figure, Any, Any]:
    x, y = _axes_names(ds)
    values, meanings = _flags(ds["regime"])
    regime = _grid(ds, "regime", x, y)
    data = _grid(ds, var, x, y).astype(float)
    xe, ye = _edges(ds[x]), _edges(ds[y])
    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    handles = _overlay(ax, xe, ye, regime, values, meanings)
    shown = np.ma.masked_invalid(np.where(np.isin(regime, values), data, np.nan))
    mesh = ax.pcolormesh(xe, ye, shown, cmap=cmap, norm=norm)
    cbar = fig.colorbar(mesh, ax=ax, pad=0.02)
    cbar.set_label(label)
    _setup_grid_axes(ax, ds, x, y)
    handles += _hatch_not_ok(ax, ds, x, y)
    _legend(ax, [*handles, *extra_handles], outside=False)
    ax.set_title(_title(ds, what, regime))
    return fig, ax, cbar


def plot_lle_map(ds: xr.Dataset, path=None) -> Figure:
    """The largest Lyapunov exponent over the grid, diverging colours centred on zero.

    Positive (chaotic) is red, negative (stable periodic) blue; unbounded points are black and
    points not computed grey.

    Raises
    ------
    InputError
        When the sweep ran with ``lle = false`` (there is nothing to map).
    """
    _check_sweep(ds)
    path = _check_path(path)
    if ds.attrs.get("integration_lle", True) in (False, 0):  # bool in zarr, 0/1 as read
        raise InputError(f"sweep {ds.attrs.get('sweep')!r} ran with lle=false, so it has no LLE "
                         "to map; rerun it with [sweep.integration] lle = true")
    lle = np.asarray(ds["lle"].values, dtype=float)
    finite = lle[np.isfinite(lle)]
    lo, hi = (float(finite.min()), float(finite.max())) if finite.size else (-1.0, 1.0)
    if lo < 0 < hi:
        norm = TwoSlopeNorm(vmin=lo, vcenter=0.0, vmax=hi)
    else:
        span = max(abs(lo), abs(hi), 1e-12)
        norm = Normalize(vmin=min(lo, -span), vmax=max(hi, span))
    fig, _, cbar = _scalar_map(ds, "lle", cmap="RdBu_r", norm=norm, label=_label(ds["lle"]),
                               what="largest Lyapunov exponent")
    # a TwoSlopeNorm bar is linear on either side of 0: tick each side, and 0 itself
    ticks = np.union1d(MaxNLocator(4).tick_values(norm.vmin, 0.0),
                       MaxNLocator(4).tick_values(0.0, norm.vmax))
    cbar.set_ticks(ticks[(ticks >= norm.vmin) & (ticks <= norm.vmax)])
    return _finish(fig, path)


def plot_separation_map(ds: xr.Dataset, path=None) -> Figure:
    """The fraction of the sampled time with the teeth separated, 0..1."""
    _check_sweep(ds)
    path = _check_path(path)
    fig, _, _ = _scalar_map(ds, "separation_fraction", cmap="viridis",
                            norm=Normalize(0.0, 1.0), label=_label(ds["separation_fraction"]),
                            what="tooth separation fraction")
    return _finish(fig, path)


def plot_period_map(ds: xr.Dataset, path=None) -> Figure:
    """The subharmonic order n of the Poincare section (1 = period-1); cells where no period
    was found (quasiperiodic, chaotic) are pale and labelled 'no period found'."""
    _check_sweep(ds)
    path = _check_path(path)
    period = np.asarray(ds["period"].values)
    top = int(max(1, period.max(initial=1)))
    cmap = colormaps["viridis"].resampled(top)
    norm = BoundaryNorm(np.arange(0.5, top + 1.5), top)
    x, y = _axes_names(ds)
    none = (_grid(ds, "period", x, y) == 0)
    extra = [Patch(facecolor=NO_PERIOD_COLOR, edgecolor="0.5", label="no period found")] \
        if none.any() else []
    masked = ds.assign(period=ds["period"].where(ds["period"] > 0))
    fig, ax, cbar = _scalar_map(masked, "period", cmap=cmap, norm=norm,
                                label=_label(ds["period"]), what="period map",
                                extra_handles=extra)
    if none.any():
        values, _ = _flags(ds["regime"])
        regime = _grid(ds, "regime", x, y)
        cells = none & np.isin(regime, values)
        ax.pcolormesh(_edges(ds[x]), _edges(ds[y]),
                      np.ma.masked_where(~cells, np.ones(cells.shape)),
                      cmap=ListedColormap([NO_PERIOD_COLOR]), vmin=0, vmax=2)
    ticks = list(range(1, top + 1)) if top <= 16 else list(range(1, top + 1, max(1, top // 8)))
    cbar.set_ticks(ticks)
    return _finish(fig, path)


# --------------------------------------------------------------------------- bifurcation
def _default_at(coord: xr.DataArray) -> list[float]:
    v = np.asarray(coord.values, dtype=float)
    if v.size <= 3:
        return list(v)
    return [float(v[0]), float(v[v.size // 2]), float(v[-1])]


def plot_bifurcation(ds: xr.Dataset, at=None, path=None, *, axis: str | None = None) -> Figure:
    """Bifurcation diagrams: Poincare DTE samples against the frequency axis, coloured by regime.

    One panel per value in ``at`` of the other axis (nearest grid line; in log10 for a log
    axis), stacked with a shared frequency axis: how the paper shows frequency jumps.
    Unbounded points are marked x at the top of a panel, points not computed | at the bottom.

    Parameters
    ----------
    ds : xarray.Dataset
        A sweep from :func:`catalogs.open_sweep`.
    at : float or sequence of float, optional
        Values of the held axis; default its first, middle and last values.
    path : str or path, optional
        Write the figure there (.png, .svg or .pdf).
    axis : str, optional
        The axis held fixed; default the one that is not the frequency axis.
    """
    _check_sweep(ds)
    path = _check_path(path)
    fx = frequency_axis(ds)
    axes = S.axis_names(ds.attrs)
    held = axis or next(a for a in axes if a != fx)
    if held not in axes:
        raise InputError(f"axis={held!r} is not a grid axis of this sweep; use one of "
                         f"{', '.join(axes)}")
    if held == fx:
        fx = next(a for a in axes if a != held)
    if at is None:
        at = _default_at(ds[held])
    at = [at] if np.isscalar(at) else list(at)
    if not at:
        raise InputError("at=[] is empty; give at least one value of the held axis (--at VALUE)")
    values, meanings = _flags(ds["regime"])
    unb_code = values[meanings.index("unbounded")] if "unbounded" in meanings else None
    n = len(at)
    fig = Figure(figsize=(8.0, 1.0 + 2.3 * n), layout="constrained")
    panels = fig.subplots(n, 1, sharex=True, squeeze=False)[:, 0]
    present: set[str] = set()
    units = _units_of(ds[held])
    for ax, value in zip(panels, at, strict=True):
        line = select_line(ds, value, axis=held)
        xv = np.asarray(line[fx].values, dtype=float)
        pts = np.asarray(line["poincare_dte"].transpose(fx, "poincare").values, dtype=float)
        reg = np.asarray(line["regime"].values)
        for code, name in zip(values, meanings, strict=True):
            if code == unb_code:
                continue
            m = reg == code
            if not m.any():
                continue
            xs = np.repeat(xv[m], pts.shape[1])
            ys = pts[m].ravel()
            ok = np.isfinite(ys)
            size = 6.0 if name in ("periodic", "subharmonic") else 1.5  # few points: larger
            ax.scatter(xs[ok], ys[ok], s=size, color=_regime_color(name, code), linewidths=0,
                       rasterized=True)
            present.add(name)
        if unb_code is not None and (reg == unb_code).any():
            ax.plot(xv[reg == unb_code], np.full((reg == unb_code).sum(), 0.96), "x",
                    color=REGIME_COLORS["unbounded"], transform=ax.get_xaxis_transform())
            present.add("unbounded")
        nc = ~np.isin(reg, values)
        if nc.any():
            ax.plot(xv[nc], np.full(nc.sum(), 0.04), "|", color="0.6",
                    transform=ax.get_xaxis_transform())
            present.add(S.NOT_COMPUTED_LABEL)
        held_value = float(line[held].values)
        ax.set_title(f"{_name_of(ds[held])} = {held_value:.4g} {units}".rstrip(),
                     fontsize="medium")
        ax.set_ylabel(_label(ds["poincare_dte"], short=True))  # the title names it
        if _is_log(ds[fx]):
            ax.set_xscale("log")
    panels[-1].set_xlabel(_label(ds[fx]))
    handles = [Line2D([], [], marker="o", linestyle="", color=_regime_color(m, i), label=m)
               for i, m in enumerate(meanings) if m in present and m != "unbounded"]
    if "unbounded" in present:
        handles.append(Line2D([], [], marker="x", linestyle="", color=REGIME_COLORS["unbounded"],
                              label="unbounded"))
    if S.NOT_COMPUTED_LABEL in present:
        handles.append(Line2D([], [], marker="|", linestyle="", color="0.6",
                              label="not computed"))
    _legend(panels[0], handles, title="regime")
    fig.suptitle(f"bifurcation diagram of sweep {ds.attrs.get('sweep', '')!r}: Poincare DTE "
                 f"vs {_name_of(ds[fx])}")
    return _finish(fig, path)


# --------------------------------------------------------------------------- hysteresis
def select_direction(ds: xr.Dataset, direction: str = "up") -> xr.Dataset:
    """The sweep seen along one direction (the maps draw one direction of a two-way sweep; a
    sweep without a ``direction`` dimension is returned as it is)."""
    if S.DIRECTION_DIM in ds.dims:
        if direction not in ds[S.DIRECTION_DIM].values:
            raise InputError(f"direction={direction!r} is not a direction of this sweep; use "
                             f"{' or '.join(map(repr, ds[S.DIRECTION_DIM].values.tolist()))}")
        return ds.sel({S.DIRECTION_DIM: direction})
    return ds


def plot_hysteresis(ds: xr.Dataset, path=None) -> Figure:
    """Where up and down sweeps coexist on different attractors, with the jumps of each sweep.

    Cells: coexisting (up and down differ) in orange, single attractor in light grey, not
    computed in white; markers: jump-up (triangle up) and jump-down (triangle down) positions
    of the up sweep (filled) and of the down sweep (open). Needs ``direction = "both"``.
    """
    from ._hysteresis import coexistence, continued_axis, jumps

    _check_sweep(ds)
    path = _check_path(path)
    along = continued_axis(ds)
    flag = coexistence(ds)
    x, y = _axes_names(ds)
    if along not in (x, y):
        raise InputError(f"continued axis {along!r} is not an axis of the sweep")
    grid = np.asarray(flag.transpose(y, x).values, dtype=float)
    regime = _grid(select_direction(ds), "regime", x, y)
    grid[regime < 0] = np.nan
    fig = Figure(figsize=(8.0, 4.8), layout="constrained")
    ax = fig.add_subplot()
    cmap = ListedColormap(["0.9", "tab:orange"])
    ax.pcolormesh(_edges(ds[x]), _edges(ds[y]), np.ma.masked_invalid(grid), cmap=cmap,
                  vmin=-0.5, vmax=1.5)
    _setup_grid_axes(ax, ds, x, y)
    flags = jumps(ds)
    xv, yv = np.meshgrid(ds[x].values, ds[y].values)
    handles = [Patch(facecolor="tab:orange", label="coexisting"),
               Patch(facecolor="0.9", label="single attractor")]
    for d, face in (("up", "k"), ("down", "none")):
        j = np.asarray(flags.sel({S.DIRECTION_DIM: d}).transpose(y, x).values)
        for code, marker, what in ((1, "^", "jump up"), (2, "v", "jump down")):
            m = j == code
            if m.any():
                h = ax.scatter(xv[m], yv[m], marker=marker, s=18, facecolors=face,
                               edgecolors="k", linewidths=0.7, label=f"{what}, {d} sweep")
                handles.append(h)
    _legend(ax, handles)
    n = int(np.nansum(grid))
    ax.set_title(_title(ds, f"coexistence ({n} points)", regime))
    return _finish(fig, path)


def plot_jumps(ds: xr.Dataset, path=None) -> Figure:
    """Jumps per row against the other axis (left) and where they are along the continued
    axis (right), for each sweep direction."""
    from ._hysteresis import continued_axis, jump_counts, jumps

    _check_sweep(ds)
    path = _check_path(path)
    along = continued_axis(ds)
    other = next(a for a in S.axis_names(ds.attrs) if a != along)
    flags = jumps(ds)
    counts = jump_counts(ds)
    fig = Figure(figsize=(10.0, 4.2), layout="constrained")
    left, right = fig.subplots(1, 2)
    dirs = (ds[S.DIRECTION_DIM].values.tolist() if S.DIRECTION_DIM in ds.dims
            else [str(ds.attrs.get("direction", "up"))])
    ov = ds[other].values
    for d, color in zip(dirs, ("tab:blue", "tab:red"), strict=False):
        c = counts.sel({S.DIRECTION_DIM: d}) if S.DIRECTION_DIM in counts.dims else counts
        f = flags.sel({S.DIRECTION_DIM: d}) if S.DIRECTION_DIM in flags.dims else flags
        left.plot(ov, np.asarray(c.values), "o-", color=color, ms=3, label=f"{d} sweep")
        j = np.asarray(f.transpose(other, along).values)
        ii, kk = np.nonzero(j)
        right.scatter(ds[along].values[kk], ov[ii], s=14, color=color,
                      marker="o" if d == "up" else "x", label=f"{d} sweep")
    for ax in (left, right):
        if _is_log(ds[other]):
            ax.set_yscale("log") if ax is right else ax.set_xscale("log")
    left.set_xlabel(_label(ds[other]))
    left.set_ylabel("jumps per row")
    left.yaxis.get_major_locator().set_params(integer=True)
    right.set_xlabel(_label(ds[along]))
    right.set_ylabel(_label(ds[other]))
    right.set_xlim(float(ds[along].min()), float(ds[along].max()))
    left.legend(fontsize="small")
    right.legend(fontsize="small")
    fig.suptitle(f"jumps of sweep {ds.attrs.get('sweep', '?')!r} "
                 f"(threshold {float(flags.attrs['jump_threshold']):g})")
    return _finish(fig, path)
