"""Jumps and coexisting attractors: the softening backlash resonance of the sdof oscillator,
against an independent scipy continuation, and the detector on synthetic branches."""

from functools import cache

import naive
import numpy as np
import pytest

from workers import Integration, run_chunk
from workers.hysteresis import JUMP_DOWN, JUMP_NONE, JUMP_UP, branch_jumps, coexisting

# Kahraman & Singh (1990): lightly loaded, lightly damped, STE-excited backlash oscillator
SDOF = {"load": 0.1, "mesh_damping": 0.02, "stiffness_harmonics": (0.0,),
        "ste_harmonics": (0.05,)}
OMEGA = np.linspace(0.4, 1.2, 17)  # step 0.05
STEP = 0.05
SETTINGS = Integration(steps_per_period=64, transient_periods=300, sample_periods=64,
                       max_period=8)


@cache
def _scipy_branch(reverse: bool) -> np.ndarray:
    """DTE rms along a scipy (DOP853, rtol 1e-9) continuation: each frequency starts from the
    previous one's final state, 100 transient + 20 sampled periods."""
    freqs = OMEGA[::-1] if reverse else OMEGA
    y = np.array([1.0, 0.0])
    rms = []
    for w in freqs:
        m = naive.make_model("sdof", {**SDOF, "mesh_frequency": float(w)})
        out = naive.simulate(m, y, 120, rtol=1e-9, atol=1e-11, dense=16, dense_from=100)
        rms.append(out["states"][:, 0].std())
        y = out["strobe"][-1]
    rms = np.array(rms)
    return rms[::-1] if reverse else rms


def _ours(reverse: bool):
    return run_chunk("sdof", SDOF, {"mesh_frequency": OMEGA}, integration=SETTINGS,
                     continue_along=0, reverse=reverse)


def _stats(res) -> dict:
    return {"regime": res.regime, "period": res.period, "dte_rms": res.dte_rms,
            "poincare_mean": res.poincare_dte.mean(axis=-1),
            "poincare_std": res.poincare_dte.std(axis=-1), "samples": 64}


def test_sdof_resonance_coexistence_matches_scipy_continuation():
    up_ref, down_ref = _scipy_branch(False), _scipy_branch(True)
    ref_coexist = np.abs(up_ref - down_ref) > 0.02
    ref_up_jump = OMEGA[1:][np.diff(up_ref) > 0.1]
    ref_down_jump = OMEGA[:-1][np.diff(down_ref) > 0.1]  # first point after, going down
    assert ref_up_jump.size == 1 and ref_down_jump.size == 1  # one jump each way
    assert ref_coexist.sum() >= 3  # an interval several grid steps wide
    up, down = _ours(False), _ours(True)
    # observed up to 1.4e-6 (up) and 2.8e-6 (down), largest next to the jumps where the
    # transients are slowest (2026-12-16)
    np.testing.assert_allclose(up.dte_rms, up_ref, rtol=0, atol=3e-5)
    np.testing.assert_allclose(down.dte_rms, down_ref, rtol=0, atol=3e-5)
    coexist = coexisting(_stats(up), _stats(down), tolerance=0.02)
    np.testing.assert_array_equal(coexist, ref_coexist)
    jumps_up = branch_jumps(up.dte_rms, up.poincare_dte.mean(-1), 0.1)
    jumps_down = branch_jumps(down.dte_rms, down.poincare_dte.mean(-1), 0.1, reverse=True)
    # sweeping up the response jumps up onto the impacting branch; sweeping down it falls off
    assert OMEGA[jumps_up == JUMP_UP] == pytest.approx(ref_up_jump, abs=STEP / 2)
    assert OMEGA[jumps_down == JUMP_DOWN] == pytest.approx(ref_down_jump, abs=STEP / 2)
    assert not (jumps_up == JUMP_DOWN).any() and not (jumps_down == JUMP_UP).any()
    # the hysteresis interval: from the down jump to just below the up jump
    lo, hi = OMEGA[coexist].min(), OMEGA[coexist].max()
    assert lo == pytest.approx(ref_down_jump[0] + STEP, abs=STEP / 2)
    assert hi == pytest.approx(ref_up_jump[0] - STEP, abs=STEP / 2)


def test_a_row_without_coexistence_reports_none():
    omega = np.linspace(1.3, 2.0, 8)  # above the resonance: one attractor
    up = run_chunk("sdof", SDOF, {"mesh_frequency": omega}, integration=SETTINGS,
                   continue_along=0)
    down = run_chunk("sdof", SDOF, {"mesh_frequency": omega}, integration=SETTINGS,
                     continue_along=0, reverse=True)
    assert not coexisting(_stats(up), _stats(down), tolerance=0.02).any()
    assert (branch_jumps(up.dte_rms, up.poincare_dte.mean(-1), 0.1) == JUMP_NONE).all()


def test_a_synthetic_step_gives_exactly_one_jump_at_the_step():
    x = np.linspace(0, 1, 20)
    branch = 0.2 * x + np.where(x > 0.52, 0.5, 0.0)  # smooth slope 0.01 per point, one step
    up = branch_jumps(branch, np.zeros(20), 0.1)
    down = branch_jumps(branch, np.zeros(20), 0.1, reverse=True)
    first_after = int(np.argmax(x > 0.52))
    assert np.flatnonzero(up).tolist() == [first_after] and up[first_after] == JUMP_UP
    assert np.flatnonzero(down).tolist() == [first_after - 1]
    assert down[first_after - 1] == JUMP_DOWN
    two_rows = branch_jumps(np.stack([branch, branch[::-1]]), np.zeros((2, 20)), 0.1)
    assert (two_rows != JUMP_NONE).sum(axis=1).tolist() == [1, 1]
    nan_row = branch_jumps(np.full(5, np.nan), np.full(5, np.nan), 0.1)
    assert (nan_row == JUMP_NONE).all()


# ----------------------------------------------------------------------------- the pipeline
def _spec(store, direction="both", initial="continuation", **kw):
    from pipeline import SweepSpec

    return SweepSpec(name="res", model="sdof", store=store, initial=initial,
                     direction=direction,
                     axes={"load": {"values": [0.1, 0.15, 0.2]},
                           "mesh_frequency": {"start": 0.4, "stop": 1.2, "num": 17}},
                     params={k: v for k, v in SDOF.items() if k != "load"},
                     integration=dict(steps_per_period=64, transient_periods=300,
                                                   sample_periods=64, max_period=8),
                     chunks=(1, 17), **kw)


def _all(store) -> dict:
    import xarray as xr

    with xr.open_zarr(store, group="res") as ds:
        return {v: ds[v].values for v in ds.data_vars if v != "chunk_done"}


def test_both_directions_stored_like_two_one_way_runs_and_bit_identical_on_resume(tmp_path):
    import catalogs
    from pipeline import run_sweep

    spec = _spec(tmp_path / "a.zarr")
    run_sweep(spec, workers=1, progress=False, report=False)
    ds = catalogs.open_sweep(spec.store, "res")
    assert ds["regime"].dims == ("load", "mesh_frequency", "direction")
    assert ds["direction"].values.tolist() == ["up", "down"]
    # each direction equals the kernel's one-way continuation of the same row
    for i, load in enumerate((0.1, 0.15, 0.2)):
        for d in ("up", "down"):
            one = run_chunk("sdof", {**SDOF, "load": load}, {"mesh_frequency": OMEGA},
                            integration=Integration(steps_per_period=64, transient_periods=300,
                                                    sample_periods=64, max_period=8),
                            continue_along=0, reverse=d == "down")
            np.testing.assert_array_equal(ds["dte_rms"].sel(direction=d).values[i], one.dte_rms)
    # the stored flags equal the detector's on the stored statistics (and the row of the
    # scipy-checked case has its one interval)
    up, down = (ds.sel(direction=d) for d in ("up", "down"))
    stats = {d: {"regime": s["regime"].values, "period": s["period"].values,
                 "dte_rms": s["dte_rms"].values,
                 "poincare_mean": s["poincare_dte"].mean("poincare").values,
                 "poincare_std": s["poincare_dte"].std("poincare").values, "samples": 64}
             for d, s in (("up", up), ("down", down))}
    np.testing.assert_array_equal(ds["coexistence"].values,
                                  coexisting(stats["up"], stats["down"], 0.02))
    intervals = catalogs.hysteresis_intervals(ds)
    assert intervals["count"].values.tolist() == [1, 1, 1]
    assert catalogs.jump_counts(ds).values.tolist() == [[1, 1], [1, 1], [1, 1]]
    # rerun into another store, and an interrupted run resumed: the same bytes
    again = _spec(tmp_path / "b.zarr")
    stop = {"n": 0}

    def interrupt(chunk, summary):
        stop["n"] += 1
        if stop["n"] == 1:
            raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        run_sweep(again, workers=1, progress=False, report=False, max_in_flight=1,
                  _after_write=interrupt)
    assert len(catalogs.completed_chunks(again.store, "res")) == 1
    summary = run_sweep(again, workers=1, progress=False, report=False)
    assert summary.chunks_written == 2
    a, b = _all(spec.store), _all(again.store)
    assert set(a) == set(b)
    for name in a:
        np.testing.assert_array_equal(a[name], b[name], err_msg=name)


def test_one_way_sweeps_store_their_jumps_and_old_specs_keep_their_fingerprint(tmp_path):
    import catalogs
    from pipeline import run_sweep

    down = _spec(tmp_path / "d.zarr", direction="down")
    run_sweep(down, workers=1, progress=False, report=False)
    ds = catalogs.open_sweep(down.store, "res")
    assert "direction" not in ds.dims and "coexistence" not in ds
    assert int((ds["jump"] == JUMP_DOWN).sum()) == 3  # one fall-off per row going down
    plain = _spec(tmp_path / "p.zarr", direction=None)
    assert "direction" not in plain.canonical() and "jump_threshold" not in plain.canonical()
    assert "direction" in down.canonical()


@pytest.mark.parametrize(("changes", "match"), [
    ({"direction": "sideways"}, r"direction='sideways' is not a sweep direction"),
    ({"initial": "fixed"}, r"direction='both' applies only to initial = 'continuation'"),
    ({"continuation_axis": "mesh_damping"}, r"continues along 'mesh_damping', which is not an "
                                            r"axis"),
])
def test_bad_direction_input_is_refused_before_any_work(tmp_path, changes, match):
    from workers import InputError

    with pytest.raises(InputError, match=match):
        _spec(tmp_path / "x.zarr", **changes)


def test_bad_direction_in_a_spec_file_exits_2_with_one_line(tmp_path):
    import subprocess
    import sys

    spec = tmp_path / "s.toml"
    spec.write_text(_spec(tmp_path / "x.zarr").to_toml().replace('direction = "both"',
                                                                 'direction = "both ways"'))
    proc = subprocess.run([sys.executable, "-m", "pipeline.cli", "submit", str(spec)],
                          capture_output=True, text=True, timeout=120)
    assert proc.returncode == 2
    assert proc.stderr.strip().count("\n") == 0 and "direction='both ways'" in proc.stderr
    assert not (tmp_path / "x.zarr").exists()  # nothing written


def test_continuation_along_the_other_axis(tmp_path):
    """continuation_axis = 'load': each point starts from the final state of the point below
    it in load (same frequency), and the chunks hold whole load columns."""
    import catalogs
    from pipeline import SweepSpec, run_sweep

    spec = SweepSpec(name="col", model="sdof", store=tmp_path / "c.zarr",
                     initial="continuation", continuation_axis="load", direction="down",
                     axes={"load": {"start": 0.05, "stop": 0.2, "num": 5},
                           "mesh_frequency": {"values": [0.6, 0.9, 1.4]}},
                     integration=dict(steps_per_period=32, transient_periods=60,
                                      sample_periods=32, max_period=8),
                     chunks={"mesh_frequency": 1})
    assert spec.chunks == (5, 1) and spec.continue_along == 0
    run_sweep(spec, workers=1, progress=False, report=False)
    ds = catalogs.open_sweep(spec.store, "col")
    assert catalogs.continued_axis(ds) == "load"
    init, final = ds["initial_state"].values, ds["final_state"].values
    # swept down in load: point i starts where point i + 1 ended
    np.testing.assert_array_equal(init[:-1], final[1:])
    assert not np.array_equal(init[-1], final[0])
    assert catalogs.jump_counts(ds).dims == ("mesh_frequency",)


def test_a_damaged_two_way_sweep_is_found_and_repaired(tmp_path):
    import glob
    import shutil

    import catalogs
    from pipeline import run_sweep

    spec = _spec(tmp_path / "a.zarr")
    run_sweep(spec, workers=1, progress=False, report=False)
    clean = _all(spec.store)
    assert catalogs.sweep_summary(spec.store, "res")["chunks_missing"] == 0
    assert catalogs.list_sweeps(spec.store)[0]["shape"] == (3, 17)
    damaged = tmp_path / "d.zarr"
    shutil.copytree(spec.store, damaged)
    for var in ("jump", "poincare_dte", "coexistence"):
        victim = sorted(glob.glob(str(damaged / "res" / var / "c" / "1" / "**" / "*"),
                                  recursive=True))[-1]
        with open(victim, "r+b") as fh:
            fh.truncate(5)
    report = catalogs.verify_sweep(damaged, "res")
    assert sorted({d.variable for d in report.damaged}) == ["coexistence", "jump",
                                                            "poincare_dte"]
    assert {d.chunk for d in report.damaged} == {(1, 0)}
    run_sweep(spec.with_store(damaged), workers=1, progress=False, report=False)
    assert not catalogs.verify_sweep(damaged, "res").damaged
    repaired = _all(damaged)
    for name in clean:
        np.testing.assert_array_equal(repaired[name], clean[name], err_msg=name)
