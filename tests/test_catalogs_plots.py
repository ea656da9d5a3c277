"""Plots and the catalogs CLI: each figure renders, with the expected labels and legend."""

from __future__ import annotations

import re

import numpy as np
import pytest
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.collections import PatchCollection, QuadMesh
from matplotlib.colors import TwoSlopeNorm
from matplotlib.image import imread

import catalogs
import workers
from pipeline.cli import main
from workers import InputError, Integration

MODEL = "sdof"
INTEG = Integration(steps_per_period=64, transient_periods=60, sample_periods=32, max_period=8,
                    spectrum_samples_per_period=16)
LOAD = np.array([0.02, 0.05, 0.3])
FREQ = np.linspace(0.3, 2.5, 16)
CHUNKS = (2, 8)
WRITTEN = [(0, 0), (0, 1), (1, 0)]  # (1, 1): load 0.3, mesh_frequency >= 1.47 not computed
REGIMES = ["periodic", "subharmonic", "quasiperiodic", "chaotic", "unbounded"]
SET = ["--set", "steps_per_period=64", "--set", "transient_periods=60", "--set",
       "sample_periods=32", "--set", "max_period=8", "--set", "spectrum_samples_per_period=16"]


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    store = str(tmp_path_factory.mktemp("plots") / "atlas.zarr")
    catalogs.create_sweep(store, "pl", axes={"load": LOAD, "mesh_frequency": FREQ},
                          spacing={"load": "log", "mesh_frequency": "linear"}, chunks=CHUNKS,
                          model=MODEL, params={}, integration=INTEG,
                          thresholds=workers.Thresholds(), continuation=True, spec_text="",
                          fingerprint="fp")
    regime = np.full((3, 16), -1)
    for i, j in WRITTEN:
        rows, cols = slice(2 * i, 2 * i + 2), slice(8 * j, 8 * j + 8)
        g0, g1 = np.meshgrid(LOAD[rows], FREQ[cols], indexing="ij")
        res = workers.run_chunk(MODEL, {}, {"load": g0, "mesh_frequency": g1},
                                integration=INTEG, continue_along=1)
        catalogs.write_chunk(store, "pl", (i, j), res)
        regime[rows, cols] = res.regime
    return store, catalogs.open_sweep(store, "pl"), regime


def _mesh(ax):
    """The data layer of a map: the last QuadMesh (overlays and hatching come after it)."""
    return [c for c in ax.collections if isinstance(c, QuadMesh)][-1]


def _legend_texts(ax):
    legend = ax.get_legend()
    return [t.get_text() for t in legend.get_texts()] if legend else []


def _check_png(path):
    with open(path, "rb") as fh:
        assert fh.read(8) == b"\x89PNG\r\n\x1a\n"
    img = imread(path)
    assert img.shape[0] > 200 and img.shape[1] > 200
    rgb = (img[::3, ::3, :3] * 255).astype(np.int32)
    colours = np.unique(rgb[..., 0] * 65536 + rgb[..., 1] * 256 + rgb[..., 2])
    assert colours.size > 8  # not a blank canvas


def test_regime_map(sweep, tmp_path):
    _, ds, regime = sweep
    out = tmp_path / "regime.png"
    fig = catalogs.plot_regime_map(ds, out)
    _check_png(out)
    ax = fig.axes[0]
    assert ax.get_xlabel() == r"mesh frequency $\Omega$"
    assert ax.get_ylabel() == r"static mesh force $F_T$"
    assert ax.get_yscale() == "log" and ax.get_xscale() == "linear"
    status = ds["status"].values
    not_ok = sorted({int(c) for c in status[(status > 0)]})
    hatched = ["status " + ", ".join(workers.STATUS[c] for c in not_ok)] if not_ok else []
    assert _legend_texts(ax) == [*REGIMES, "not computed", *hatched]
    assert "8 of 48 points not computed" in ax.get_title()  # chunk (1, 1): 1 x 8 points
    shown = np.asarray(ax.collections[0].get_array()).reshape(3, 16)
    want = np.where(regime >= 0, regime, 5)  # not computed is the sixth colour
    np.testing.assert_array_equal(shown, want)


def test_regime_map_svg(sweep, tmp_path):
    _, ds, _ = sweep
    out = tmp_path / "regime.svg"
    catalogs.plot_regime_map(ds, out)
    text = out.read_text()
    assert text.lstrip().startswith("<?xml") and "<svg" in text


def test_lle_map(sweep, tmp_path):
    _, ds, regime = sweep
    out = tmp_path / "lle.png"
    fig = catalogs.plot_lle_map(ds, out)
    _check_png(out)
    ax, cax = fig.axes
    assert ax.get_xlabel() == r"mesh frequency $\Omega$"
    assert cax.get_ylabel() == r"largest Lyapunov exponent $\lambda_1$ [per unit $\tau$]"
    assert "not computed" in _legend_texts(ax)
    lle = ds["lle"].values
    mesh = _mesh(ax)
    lo, hi = np.nanmin(lle), np.nanmax(lle)
    assert mesh.norm.vmin == pytest.approx(lo) and mesh.norm.vmax == pytest.approx(hi)
    if lo < 0 < hi:
        assert mesh.norm.vcenter == 0.0
    assert np.ma.count_masked(mesh.get_array()) == int((regime < 0).sum())


def test_period_map(sweep, tmp_path):
    _, ds, regime = sweep
    out = tmp_path / "period.png"
    fig = catalogs.plot_period_map(ds, out)
    _check_png(out)
    ax, cax = fig.axes[:2]
    assert cax.get_ylabel() == r"subharmonic order $n$ [mesh periods]"
    ticks = cax.get_yticks()
    assert np.all(ticks == np.round(ticks)) and ticks.min() >= 1
    texts = _legend_texts(ax)
    assert "not computed" in texts
    period = ds["period"].values
    assert ("no period found" in texts) == bool(((period == 0) & (regime >= 0)).any())


def test_separation_map(sweep, tmp_path):
    _, ds, _ = sweep
    out = tmp_path / "sep.png"
    fig = catalogs.plot_separation_map(ds, out)
    _check_png(out)
    ax, cax = fig.axes
    assert cax.get_ylabel() == "tooth separation fraction"
    assert _mesh(ax).norm.vmin == 0.0 and _mesh(ax).norm.vmax == 1.0
    assert ax.get_ylabel() == r"static mesh force $F_T$"


def test_bifurcation_stacked(sweep, tmp_path):
    _, ds, regime = sweep
    out = tmp_path / "bif.png"
    fig = catalogs.plot_bifurcation(ds, at=[0.021, 0.29], path=out)
    _check_png(out)
    panels = fig.axes
    assert len(panels) == 2
    assert panels[0].get_title() == r"static mesh force $F_T$ = 0.02"
    assert panels[1].get_title() == r"static mesh force $F_T$ = 0.3"
    assert panels[-1].get_xlabel() == r"mesh frequency $\Omega$"
    assert all(p.get_ylabel() == r"$X$ [half-backlash]" for p in panels)
    rows = regime[[0, 2]]
    present = [r for k, r in enumerate(REGIMES) if (rows == k).any() and r != "unbounded"]
    want = present + (["not computed"] if (rows < 0).any() else [])
    assert _legend_texts(panels[0]) == want
    # every finite Poincare sample of a computed point of the row is drawn, once
    pts = ds["poincare_dte"].values
    for panel, row in zip(panels, (0, 2), strict=True):
        drawn = sum(len(c.get_offsets()) for c in panel.collections)
        computed = (regime[row] >= 0) & (regime[row] != 4)
        assert drawn == int(np.isfinite(pts[row][computed]).sum())


def test_bifurcation_default_rows_and_bad_axis(sweep):
    _, ds, _ = sweep
    fig = catalogs.plot_bifurcation(ds)
    assert [p.get_title() for p in fig.axes] == [
        rf"static mesh force $F_T$ = {v}" for v in ("0.02", "0.05", "0.3")]
    with pytest.raises(InputError, match="axis='support_stiffness' is not a grid axis"):
        catalogs.plot_bifurcation(ds, axis="support_stiffness")
    with pytest.raises(InputError, match=r"at=\[\] is empty"):
        catalogs.plot_bifurcation(ds, at=[])


def test_plot_paths_are_checked(sweep, tmp_path):
    _, ds, _ = sweep
    with pytest.raises(InputError, match=r"must end in \.png, \.svg or \.pdf"):
        catalogs.plot_regime_map(ds, tmp_path / "map.jpg")
    with pytest.raises(InputError, match="does not exist"):
        catalogs.plot_regime_map(ds, tmp_path / "missing" / "map.png")
    with pytest.raises(InputError, match="expected a sweep Dataset"):
        catalogs.plot_regime_map(ds["regime"])


def test_plot_point(tmp_path):
    res = workers.run_point(MODEL, {"mesh_frequency": 1.4, "load": 0.02}, integration=INTEG,
                            trajectory=True)
    out = tmp_path / "point.png"
    fig = catalogs.plot_point(res, out)
    _check_png(out)
    a1, a2, a3, a4 = fig.axes
    assert a1.get_xlabel() == "tau [dimensionless time]"
    assert a1.get_ylabel() == "DTE [half-backlash]"
    assert a2.get_title() == "phase portrait" and a2.get_xlabel() == "DTE [half-backlash]"
    assert a2.get_ylabel() == "DTE velocity [half-backlash per unit tau]"
    assert a3.get_title().startswith("Poincare map")
    assert len(a3.collections[0].get_offsets()) == INTEG.sample_periods
    assert a4.get_xlabel() == "frequency [multiples of the mesh frequency]"
    assert a4.get_yscale() == "log"
    title = fig._suptitle.get_text()
    assert res.regime in title and "LLE" in title
    assert (f"period {res.period}" if res.period else "no period") in title
    no_traj = workers.run_point(MODEL, {"mesh_frequency": 1.4}, integration=INTEG)
    with pytest.raises(InputError, match="no trajectory"):
        catalogs.plot_point(no_traj)


def test_point_cli_plot(tmp_path, capsys):
    out = tmp_path / "p.svg"
    assert main(["point", "--model", "sdof", "--set", "mesh_frequency=0.8", *SET,
                 "--plot", str(out)]) == 0
    assert out.read_text().lstrip().startswith("<?xml")
    assert f"figure written to {out}" in capsys.readouterr().out


# --------------------------------------------------------------------------- CLI
def test_cli_list(sweep, capsys):
    store, _, _ = sweep
    assert main(["list", store]) == 0
    out = capsys.readouterr().out
    header, row = out.strip().splitlines()
    assert header.split()[:4] == ["sweep", "model", "axes", "shape"]
    assert row.split()[:9] == ["pl", "sdof", "load", "x", "mesh_frequency", "3", "x", "16",
                               "3/4"]
    assert "75%" in row and "1 of 4 chunks missing" in row


def test_cli_inspect(sweep, capsys):
    store, _, regime = sweep
    assert main(["inspect", store, "--sweep", "pl"]) == 0
    out = capsys.readouterr().out
    assert "completion: 3 of 4 chunks of 2 x 8 points (1 chunk missing" in out
    for k, name in enumerate(REGIMES):
        n = int((regime == k).sum())
        assert any(line.split()[:2] == [name, str(n)] for line in out.splitlines()), name
    assert any(line.split()[:2] == ["not_computed", "8"] for line in out.splitlines())
    assert "  steps_per_period = 64" in out and "  mesh_damping = 0.03" in out
    assert "load            3     0.02  0.3  log      1" in out


def test_cli_plot_defaults_and_at(sweep, tmp_path, monkeypatch, capsys):
    store, _, _ = sweep
    monkeypatch.chdir(tmp_path)
    for kind in ("regime-map", "lle-map", "period-map", "separation-map", "bifurcation"):
        assert main(["plot", kind, store]) == 0  # the only sweep: --sweep may be left out
        _check_png(tmp_path / f"pl-{kind}.png")
    assert main(["plot", "bifurcation", store, "--sweep", "pl", "--at", "0.05", "0.3",
                 "-o", "b.svg"]) == 0
    assert (tmp_path / "b.svg").read_text().count("static mesh force $F_T$ = 0.") == 2
    assert "figure written to b.svg" in capsys.readouterr().out


@pytest.mark.parametrize("argv, match", [
    (["list", "{tmp}/none.zarr"], "gearatlas: error: store '.*none.zarr' does not exist"),
    (["inspect", "{store}", "--sweep", "zz"],
     "gearatlas: error: sweep 'zz' is not in store .*; its sweeps are: pl"),
    (["plot", "regime-map", "{store}", "--at", "1"],
     "gearatlas: error: --at .* applies only to 'plot bifurcation'"),
    (["plot", "lle-map", "{store}", "-o", "{tmp}/x.jpg"],
     r"gearatlas: error: figure path .* must end in \.png, \.svg or \.pdf"),
])
def test_cli_errors_exit_2(sweep, tmp_path, capsys, argv, match):
    store, _, _ = sweep
    argv = [a.format(tmp=tmp_path, store=store) for a in argv]
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert len(err.strip().splitlines()) == 1
    assert re.search(match, err), err


def test_cli_inspect_needs_sweep_when_several(sweep, tmp_path, capsys):
    store = str(tmp_path / "many.zarr")
    for name in ("a", "b"):
        catalogs.create_sweep(store, name, axes={"load": LOAD, "mesh_frequency": FREQ},
                              spacing={"load": "log", "mesh_frequency": "linear"},
                              chunks=CHUNKS, model=MODEL, params={}, integration=INTEG,
                              thresholds=workers.Thresholds(), continuation=False,
                              spec_text="", fingerprint=name)
    assert main(["inspect", store]) == 2
    assert "holds several sweeps (a, b); choose one with --sweep NAME" in capsys.readouterr().err


# --------------------------------------------------------------------------- readability
def _hatched(ax):
    return [c for c in ax.collections if isinstance(c, PatchCollection) and c.get_hatch()]


def test_non_ok_points_are_hatched_on_the_maps(sweep):
    _, ds, regime = sweep
    ds = ds.load()
    status = np.where(regime >= 0, 0, -1).astype(np.int8)
    marked = {(0, 3): 1, (1, 10): 2, (2, 5): 1}  # (load index, frequency index): code
    for (i, j), code in marked.items():
        status[i, j] = code
    ds["status"] = ds["status"].copy(data=status)
    for plot in (catalogs.plot_regime_map, catalogs.plot_lle_map,
                 catalogs.plot_separation_map):
        ax = plot(ds).axes[0]
        (layer,) = _hatched(ax)
        boxes = [(p.vertices[:, 0].min(), p.vertices[:, 0].max(), p.vertices[:, 1].min(),
                  p.vertices[:, 1].max()) for p in layer.get_paths()]
        assert len(boxes) == len(marked), plot.__name__
        for i, j in marked:  # each marked point inside exactly one hatched cell
            inside = [x0 < FREQ[j] < x1 and y0 < LOAD[i] < y1 for x0, x1, y0, y1 in boxes]
            assert sum(inside) == 1, (plot.__name__, i, j)
        assert "status unsettled, aperiodic_stable" in _legend_texts(ax)
    ds["status"] = ds["status"].copy(data=np.where(regime >= 0, 0, -1).astype(np.int8))
    assert not _hatched(catalogs.plot_regime_map(ds).axes[0])


def test_pdf_output(sweep, tmp_path, capsys):
    store, ds, _ = sweep
    catalogs.plot_regime_map(ds, tmp_path / "map.pdf")
    assert (tmp_path / "map.pdf").read_bytes()[:5] == b"%PDF-"
    assert main(["plot", "bifurcation", store, "-o", str(tmp_path / "b.pdf")]) == 0
    assert (tmp_path / "b.pdf").read_bytes()[:5] == b"%PDF-"


def test_lle_scale_is_diverging_and_centred_on_zero(sweep):
    _, ds, regime = sweep
    ds = ds.load()
    lle = np.where(regime >= 0, np.linspace(-0.03, 0.15, regime.size).reshape(regime.shape),
                   np.nan)
    ds["lle"] = ds["lle"].copy(data=lle)
    fig = catalogs.plot_lle_map(ds)
    ax, cax = fig.axes
    norm = _mesh(ax).norm
    assert isinstance(norm, TwoSlopeNorm) and norm.vcenter == 0.0
    assert norm.vmin == pytest.approx(np.nanmin(lle)) and norm.vmax == pytest.approx(
        np.nanmax(lle))
    assert norm(0.0) == 0.5  # zero is the middle (white) of RdBu_r
    ticks = cax.get_yticks()
    assert 0.0 in ticks and (ticks < 0).any() and (ticks > 0).any()


def test_labels_come_from_the_attributes(sweep):
    _, ds, _ = sweep
    ds = ds.copy()
    ds["mesh_frequency"].attrs["long_name"] = "dimensionless mesh frequency"
    ds["load"].attrs["units"] = "N m-1"  # pretend: a dimensional axis
    ax = catalogs.plot_regime_map(ds).axes[0]
    assert ax.get_xlabel() == r"dimensionless mesh frequency $\Omega$"
    assert ax.get_ylabel() == r"static mesh force $F_T$ [N m$^{-1}$]"


def test_point_poincare_panel_and_spectrum_are_readable():
    res = workers.run_point(MODEL, {"mesh_frequency": 0.8, "load": 0.1}, integration=INTEG,
                            trajectory=True)
    assert res.period == 1  # a period-1 orbit: every Poincare point in one place
    fig = catalogs.plot_point(res)
    FigureCanvasAgg(fig).draw()
    _, _, a3, a4 = fig.axes
    assert a3.xaxis.get_offset_text().get_text() == ""
    assert a3.yaxis.get_offset_text().get_text() == ""
    lo, hi = a3.get_xlim()
    assert lo <= np.min(res.dte) and hi >= np.max(res.dte)  # the orbit's window, not 1e-12
    assert a3.collections[0].get_sizes()[0] >= 30
    order, amp = np.asarray(res.spectrum_order), np.asarray(res.spectrum_amplitude)
    peak = np.nanmax(amp[(order > 0) & (order <= 4.0)])
    bottom, top = a4.get_ylim()
    assert bottom == pytest.approx(peak * 1e-6 / 2) and top > peak
    drawn = a4.lines[0].get_ydata()
    assert np.min(drawn) >= peak * 1e-6 * (1 - 1e-12)
