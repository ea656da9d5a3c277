"""The plot of one point (:class:`workers.PointResult`): time history, phase portrait, Poincare
map and spectrum. ``catalogs.plot_point`` is this function.

matplotlib is imported when a figure is drawn, not with this module: the module sits in
:mod:`workers`, beside the result it draws, and dask workers never draw.
"""

from __future__ import annotations

import math
from typing import TYPE_CHECKING

import numpy as np

from ._errors import InputError
from ._figures import check_figure_path, save_figure

if TYPE_CHECKING:
    from matplotlib.figure import Figure

__all__ = ["plot_point", "SPECTRUM_RANGE"]

#: The DTE spectrum of plot_point is drawn down to this fraction of its peak (120 dB).
SPECTRUM_RANGE = 1e-6


def _poincare_panel(ax, x: np.ndarray, v: np.ndarray, context: tuple[np.ndarray, ...]) -> None:
    """Poincare points, large when there are few distinct ones (period n), on plain tick labels.

    A period-n orbit repeats to ~1e-12: autoscaling would zoom onto the rounding noise and
    label the axis with an offset ('1e-12 + 1.0968'); for such a cluster the limits are those of
    the trajectory (``context``: its DTE and velocity), so the panel shows where on the orbit the
    section sits.
    """
    ok = np.isfinite(x) & np.isfinite(v)
    x, v = x[ok], v[ok]
    distinct = np.unique(np.round(np.column_stack([x, v]), 6), axis=0) if x.size else x
    few = len(distinct) <= 64
    ax.scatter(x, v, s=36 if few else 6, color="C3", zorder=2)
    ax.ticklabel_format(useOffset=False)
    for values, around, set_lim in ((x, context[0], ax.set_xlim), (v, context[1], ax.set_ylim)):
        if not values.size:
            continue
        lo, hi = float(values.min()), float(values.max())
        scale = max(abs(lo), abs(hi), 1e-3)
        if hi - lo < 1e-3 * scale:  # one cluster: the trajectory's range, or +-5 % around it
            around = np.asarray(around)[np.isfinite(around)]
            a, b = ((float(around.min()), float(around.max())) if around.size
                    else (lo, hi))
            a, b = min(a, lo), max(b, hi)
            if b - a < 1e-3 * scale:
                a, b = 0.5 * (lo + hi) - 0.05 * scale, 0.5 * (lo + hi) + 0.05 * scale
            margin = 0.05 * (b - a)
            set_lim(a - margin, b + margin)


def plot_point(result, path=None, *, periods: int = 20) -> Figure:
    """One point: DTE time history, phase portrait, Poincare map and DTE spectrum.

    Parameters
    ----------
    result : workers.PointResult
        From ``run_point(..., trajectory=True)``.
    path : str or path, optional
        Write the figure there (.png, .svg or .pdf).
    periods : int
        Mesh periods of the time history shown (the last ones of the sampled window).

    Returns
    -------
    matplotlib.figure.Figure
        Title: model, mesh frequency, regime, period and LLE.

    Raises
    ------
    InputError
        When ``result`` has no trajectory.
    """
    if getattr(result, "time", None) is None or getattr(result, "dte", None) is None:
        raise InputError("the point result has no trajectory; run it with "
                         "run_point(..., trajectory=True) (gearatlas point --plot does)")
    path = check_figure_path(path)
    from matplotlib.figure import Figure  # here: a worker imports this module, not matplotlib

    omega = float(result.params["mesh_frequency"])
    t = np.asarray(result.time)
    x = np.asarray(result.dte)
    v = np.asarray(result.dte_velocity)
    fig = Figure(figsize=(10.0, 7.5), layout="constrained")
    (a1, a2), (a3, a4) = fig.subplots(2, 2)
    keep = t >= t[-1] - periods * 2 * math.pi / omega
    a1.plot(t[keep], x[keep], lw=0.8, color="C0")
    for b in (-1.0, 1.0):
        a1.axhline(b, color="0.5", lw=0.6, ls="--")
    a1.set_xlabel("tau [dimensionless time]")
    a1.set_ylabel("DTE [half-backlash]")
    a1.set_title(f"time history (last {periods} mesh periods; dashed: backlash)",
                 fontsize="medium")
    a2.plot(x, v, lw=0.4, color="C0")
    a2.set_xlabel("DTE [half-backlash]")
    a2.set_ylabel("DTE velocity [half-backlash per unit tau]")
    a2.set_title("phase portrait", fontsize="medium")
    _poincare_panel(a3, np.asarray(result.poincare_dte),
                    np.asarray(result.poincare_dte_velocity), (x, v))
    a3.set_xlabel("DTE [half-backlash]")
    a3.set_ylabel("DTE velocity [half-backlash per unit tau]")
    a3.set_title("Poincare map (once per mesh period)", fontsize="medium")
    order = np.asarray(result.spectrum_order)
    amp = np.asarray(result.spectrum_amplitude)
    shown = (order > 0) & (order <= 4.0)
    finite = amp[shown][np.isfinite(amp[shown])]
    peak = float(finite.max()) if finite.size and finite.max() > 0 else 1.0
    floor = peak * SPECTRUM_RANGE  # relative to the peak: numerical noise is not drawn
    a4.semilogy(order[shown], np.maximum(amp[shown], floor), lw=0.8, color="C0")
    a4.set_ylim(bottom=floor / 2, top=peak * 3)
    lines = np.isfinite(result.line_order) & (np.asarray(result.line_order) > 0)
    a4.plot(np.asarray(result.line_order)[lines], np.asarray(result.line_amplitude)[lines], "o",
            color="C3", ms=4, label="dominant lines")
    a4.set_xlabel("frequency [multiples of the mesh frequency]")
    a4.set_ylabel("DTE amplitude [half-backlash]")
    a4.set_title("DTE spectrum", fontsize="medium")
    if lines.any():
        a4.legend(fontsize="small")
    period = f"period {result.period}" if result.period else "no period"
    lle = f"LLE {result.lle:.3g}" if math.isfinite(result.lle) else "LLE n/a"
    fig.suptitle(f"{result.model}, mesh_frequency {omega:g}: {result.regime} ({period}, {lle}; "
                 f"status {result.status})")
    return save_figure(fig, path)
