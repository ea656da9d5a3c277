"""The pipeline on a real two-worker cluster: correctness against the kernel called directly,
determinism across chunkings and worker counts, resume, refusal of a different spec, CLI."""

from __future__ import annotations

import os

import numpy as np
import pytest
import sweep_grid
import xarray as xr
from sweep_grid import FREQS, LOADS, TINY, assert_equal_values, grid_spec, kernel_reference

import workers
from pipeline import SweepSpec, load_spec, plan_chunks, run_sweep
from pipeline.cli import main
from workers import InputError, Integration


@pytest.fixture(scope="module")
def reference():
    return kernel_reference(TINY)


def make_spec(store, *, name="grid", chunks=(3, 5), **kw) -> SweepSpec:
    return grid_spec(store, name=name, chunks=chunks, settings=TINY, **kw)


def stored(store, name="grid") -> dict[str, np.ndarray]:
    return sweep_grid.stored(store, name)


def test_sweep_equals_kernel_point_by_point(cluster, reference, tmp_path, capsys):
    store = tmp_path / "atlas.zarr"
    spec = make_spec(store)
    summary = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False)
    assert summary.chunks_total == 3 * 4 and summary.chunks_submitted == 12
    assert summary.points_computed == 128 and summary.complete
    # the summary's regime counts are the kernel's
    want = np.bincount(reference["regime"].ravel(), minlength=5)
    assert [summary.regime_counts[r] for r in workers.REGIMES] == want.tolist()
    out = capsys.readouterr().out
    assert f"xarray.open_zarr({str(store)!r}, group='grid')" in out
    assert f"gearatlas inspect {store} --sweep grid" in out
    with xr.open_zarr(store, group="grid") as ds:
        np.testing.assert_array_equal(ds["load"].values, LOADS)
        np.testing.assert_array_equal(ds["mesh_frequency"].values, FREQS)
        assert ds["regime"].dims == ("load", "mesh_frequency")
        assert ds["poincare_dte"].shape == (8, 16, TINY["sample_periods"])
    assert_equal_values(stored(store), reference)


def test_determinism_over_chunk_shapes_and_worker_counts(cluster, reference, tmp_path):
    a = make_spec(tmp_path / "a.zarr", chunks=(8, 16))  # one chunk, on the 2-worker cluster
    run_sweep(a, scheduler=cluster.scheduler_address, progress=False, report=False)
    b = make_spec(tmp_path / "b.zarr", chunks=(1, 7))  # 24 ragged chunks, embedded 1 worker
    sb = run_sweep(b, workers=1, progress=False, report=False, max_in_flight=3)
    assert sb.chunks_submitted == 8 * 3
    assert a.fingerprint != b.fingerprint
    assert_equal_values(stored(tmp_path / "a.zarr"), reference)
    assert_equal_values(stored(tmp_path / "b.zarr"), reference)


class _Stop(Exception):
    pass


def test_resume_computes_only_missing_chunks(cluster, reference, tmp_path, capsys):
    import catalogs

    store = tmp_path / "r.zarr"
    spec = make_spec(store, chunks=(2, 4))  # 4 x 4 = 16 chunks
    seen = []

    def stop_after_three(chunk, summary):
        seen.append(chunk.index)
        if len(seen) == 3:
            raise _Stop

    with pytest.raises(_Stop):
        run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, max_in_flight=2,
                  _after_write=stop_after_three)
    done = catalogs.completed_chunks(store, "grid")
    assert done == set(seen) and len(done) == 3
    # status shows the partial sweep
    assert main(["status", str(store)]) == 0
    out = capsys.readouterr().out
    assert "grid: 3/16 chunks (13 chunks missing)" in out
    # rerun: exactly the 13 missing chunks are submitted, none of the stored ones
    submitted = []
    rerun = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False,
                      _after_write=lambda c, s: submitted.append(c.index))
    assert rerun.chunks_before == 3 and rerun.chunks_submitted == 13
    assert set(submitted) == {c.index for c in plan_chunks(spec)} - done
    assert_equal_values(stored(store), reference)
    # a finished sweep computes nothing (no cluster is even started) and says so
    capsys.readouterr()
    again = run_sweep(spec, progress=False)
    assert again.chunks_submitted == 0 and again.scheduler is None
    assert "already complete" in capsys.readouterr().out and "nothing to compute" in again.message()
    assert main(["status", str(store), "--sweep", "grid"]) == 0
    out = capsys.readouterr().out
    counts = np.bincount(reference["regime"].ravel(), minlength=5)
    assert "grid: 16/16 chunks (complete)" in out
    assert f"periodic {counts[0]}, subharmonic {counts[1]}" in out


def test_different_spec_refused_unless_overwrite(cluster, tmp_path, capsys):
    store = tmp_path / "o.zarr"
    spec = make_spec(store, chunks=(8, 8))
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    before = stored(store)
    other = make_spec(store, chunks=(8, 8), params={"mesh_damping": 0.05})
    assert other.fingerprint != spec.fingerprint
    with pytest.raises(InputError, match=r"sweep 'grid' already exists in store .* with a "
                                         r"different spec: mesh_damping 0.03 -> 0.05; use "
                                         r"--overwrite"):
        run_sweep(other, scheduler=cluster.scheduler_address, progress=False)
    assert_equal_values(stored(store), before)  # untouched
    # the same through the CLI: exit 2, one line; then --overwrite replaces it
    path = tmp_path / "other.toml"
    path.write_text(other.to_toml())
    capsys.readouterr()
    assert main(["submit", str(path), "--scheduler", cluster.scheduler_address,
                 "--no-progress"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("gearatlas: error: sweep 'grid' already exists") and err.count("\n") == 1
    assert main(["submit", str(path), "--scheduler", cluster.scheduler_address, "--no-progress",
                 "--overwrite"]) == 0
    g0, g1 = np.meshgrid(LOADS, FREQS[:8], indexing="ij")
    want = workers.run_chunk("sdof", {"mesh_damping": 0.05}, {"load": g0, "mesh_frequency": g1},
                             integration=Integration(**TINY)).variables()
    got = stored(store)
    assert_equal_values({k: v[:, :8] for k, v in got.items()}, want)


def test_continuation_carries_final_state_along_frequency(cluster, tmp_path):
    spec = make_spec(tmp_path / "c.zarr", chunks=(3, 16), initial="continuation")
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    got = stored(tmp_path / "c.zarr")
    g0, g1 = np.meshgrid(LOADS, FREQS, indexing="ij")
    want = workers.run_chunk("sdof", None, {"load": g0, "mesh_frequency": g1},
                             integration=Integration(**TINY), continue_along=1).variables()
    assert_equal_values(got, want)
    # each point after the first of its row starts where its predecessor ended
    np.testing.assert_array_equal(got["initial_state"][:, 1:], got["final_state"][:, :-1])


def test_submit_cli_embedded_cluster_and_store_override(tmp_path, monkeypatch, capsys, reference):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "s.toml"
    path.write_text(make_spec("ignored.zarr", chunks=(4, 8)).to_toml().replace(
        str(tmp_path / "ignored.zarr"), "rel.zarr"))
    assert main(["submit", str(path), "--workers", "2"]) == 0  # store relative to the CWD
    cap = capsys.readouterr()
    assert f"atlas: {tmp_path / 'rel.zarr'}" in cap.out
    assert "pt" in cap.err and "128/128" in cap.err  # the progress bar, on stderr
    assert_equal_values(stored(tmp_path / "rel.zarr"), reference)
    assert main(["submit", str(path), "--store", "sub/x.zarr", "--no-progress"]) == 0
    cap = capsys.readouterr()
    assert cap.err == ""
    assert os.path.isdir(tmp_path / "sub" / "x.zarr") and not os.path.exists("sub/rel.zarr")
    assert_equal_values(stored(tmp_path / "sub" / "x.zarr"), reference)


def test_run_argument_errors(tmp_path, monkeypatch):
    from pipeline import run as run_module

    monkeypatch.setattr(run_module, "CONNECT_TIMEOUT", "1s")
    spec = make_spec(tmp_path / "e.zarr")
    for kwargs, match in [
        (dict(workers=2, scheduler="tcp://127.0.0.1:1"), r"give one of them"),
        (dict(workers=0), r"--workers 0 must be a positive integer"),
        (dict(max_in_flight=0), r"max_in_flight=0 must be a positive integer"),
        (dict(scheduler="tcp://127.0.0.1:1"), r"--scheduler 'tcp://127.0.0.1:1': cannot connect"),
    ]:
        with pytest.raises(InputError, match=match):
            run_sweep(spec, progress=False, **kwargs)
    assert os.listdir(tmp_path) == []


def test_demo_spec_is_a_small_default_gear_sweep(tmp_path):
    root = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
    spec = load_spec(os.path.join(root, "examples", "demo.toml"), store=tmp_path / "d.zarr")
    assert spec.model == "gear6dof" and spec.axis_names == ("support_stiffness", "mesh_frequency")
    assert spec.axes[0].spacing == "log" and spec.size <= 6000
