"""The regime atlas store: schema, round trip against the kernel, resume, locks, reading, errors."""

from __future__ import annotations

import importlib.metadata
import json
import os
import shutil
import subprocess
import sys
import warnings
from datetime import datetime

import dask.array
import numpy as np
import pytest
import xarray as xr
import zarr

import catalogs
import workers
from workers import InputError, Integration, Thresholds

MODEL = "sdof"
INTEG = Integration(steps_per_period=64, transient_periods=60, sample_periods=32, max_period=8,
                    spectrum_samples_per_period=16)
THR = Thresholds()
PARAMS = {"mesh_damping": 0.03}
AXES = {"load": np.geomspace(0.02, 0.3, 4), "mesh_frequency": np.linspace(0.4, 2.2, 10)}
SPACING = {"load": "log", "mesh_frequency": "linear"}
CHUNKS = (2, 4)  # chunk grid 2 x 3; the last column of chunks is 2 wide
WRITTEN = [(0, 0), (0, 2), (1, 1)]
REGIME_NAMES = "periodic subharmonic quasiperiodic chaotic unbounded"


def _create(store, name="rt", *, fingerprint="fp-1", overwrite=False, integration=INTEG,
            axes=AXES, spacing=SPACING, chunks=CHUNKS, continuation=True, **kw):
    args = dict(axes=axes, spacing=spacing, chunks=chunks, model=MODEL, params=PARAMS,
                integration=integration, thresholds=THR, continuation=continuation,
                spec_text="[sweep]\nname = 'rt'\n", fingerprint=fingerprint)
    args.update(kw)
    catalogs.create_sweep(store, name, overwrite=overwrite, **args)


def _run(index, axes=AXES, chunks=CHUNKS):
    """What the pipeline computes for chunk ``index``: the kernel on that chunk's points."""
    (n0, n1), (c0, c1) = (len(v) for v in axes.values()), chunks
    i, j = index
    a0 = list(axes.values())[0][i * c0:min((i + 1) * c0, n0)]
    a1 = list(axes.values())[1][j * c1:min((j + 1) * c1, n1)]
    g0, g1 = np.meshgrid(a0, a1, indexing="ij")
    names = list(axes)
    return workers.run_chunk(MODEL, PARAMS, {names[0]: g0, names[1]: g1}, integration=INTEG,
                             thresholds=THR, continue_along=1)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """A 4 x 10 sdof sweep with 3 of its 6 chunks written; returns (store, {index: result})."""
    store = str(tmp_path_factory.mktemp("atlas") / "atlas.zarr")
    results = {}
    with catalogs.sweep_lock(store, "rt"):
        _create(store)
        for index in WRITTEN:
            results[index] = _run(index)
            catalogs.write_chunk(store, "rt", index, results[index])
    return store, results


def _chunk_region(index):
    (c0, c1), (i, j) = CHUNKS, index
    return {"load": slice(i * c0, (i + 1) * c0), "mesh_frequency": slice(j * c1, (j + 1) * c1)}


# --------------------------------------------------------------------------- round trip
def test_round_trip_equals_kernel_chunk_by_chunk(sweep):
    store, results = sweep
    ds = catalogs.open_sweep(store, "rt")
    assert isinstance(ds["regime"].data, dask.array.Array)  # lazy
    for index, res in results.items():
        block = ds.isel(_chunk_region(index)).load()
        for name, expected in res.variables().items():
            got = block[name].values
            assert got.dtype == expected.dtype, name
            np.testing.assert_array_equal(got, expected, err_msg=f"{name} of chunk {index}")


def test_unwritten_chunks_read_as_fill(sweep):
    store, _ = sweep
    ds = catalogs.open_sweep(store, "rt").load()
    written = np.zeros((4, 10), dtype=bool)
    for index in WRITTEN:
        r = _chunk_region(index)
        written[r["load"], r["mesh_frequency"]] = True
    for name in ("regime", "status", "period", "transient_periods_used"):
        assert (ds[name].values[~written] == -1).all(), name
        assert (ds[name].values[written] != -1).all(), name
    for name in ("lle", "dte_rms", "separation_fraction", "poincare_dte", "final_state"):
        assert np.isnan(ds[name].values[~written]).all(), name
    assert np.isfinite(ds["dte_rms"].values[written]).all()


def test_layout_one_zarr_chunk_per_pipeline_chunk(sweep):
    store, _ = sweep
    group = zarr.open_group(store, path="rt", mode="r", use_consolidated=False)
    assert group["regime"].chunks == CHUNKS
    assert group["poincare_dte"].chunks == (*CHUNKS, INTEG.sample_periods)
    assert group["line_order"].chunks == (*CHUNKS, workers.N_LINES)
    assert group["final_state"].chunks == (*CHUNKS, workers.state_size(MODEL))
    assert group["chunk_done"].chunks == (1, 1)
    # On disk every written pipeline chunk is exactly one chunk object per variable.
    for var in ("regime", "poincare_dte", "lle"):
        stored = sorted(os.path.relpath(os.path.join(d, f), os.path.join(store, "rt", var))
                        for d, _, fs in os.walk(os.path.join(store, "rt", var)) for f in fs
                        if f != "zarr.json")
        extra = "/0" if var == "poincare_dte" else ""
        assert stored == sorted(f"c/{i}/{j}{extra}" for i, j in WRITTEN), var


def test_coordinates_flags_and_attributes(sweep):
    store, _ = sweep
    ds = catalogs.open_sweep(store, "rt")
    assert ds["regime"].dims == ("load", "mesh_frequency")
    np.testing.assert_array_equal(ds["load"].values, AXES["load"])
    np.testing.assert_array_equal(ds["mesh_frequency"].values, AXES["mesh_frequency"])
    assert ds["load"].attrs["units"] == "1"  # CF: dimensionless
    assert ds["load"].attrs["long_name"] == "static mesh force"
    assert "F_T / (k_m b)" in ds["load"].attrs["description"]
    assert ds["load"].attrs["spacing"] == "log"
    assert ds["mesh_frequency"].attrs["spacing"] == "linear"
    assert ds["mesh_frequency"].attrs["long_name"] == "mesh frequency"
    assert ds.sizes["poincare"] == 32 and ds.sizes["line"] == 5 and ds.sizes["state"] == 2
    assert ds["regime"].dtype == np.int8 and ds["status"].dtype == np.int8
    assert ds["regime"].attrs["flag_meanings"] == REGIME_NAMES
    assert list(ds["regime"].attrs["flag_values"]) == [0, 1, 2, 3, 4]
    assert ds["regime"].attrs["flag_values"].dtype == np.int8  # CF: the variable's type
    assert "units" not in ds["regime"].attrs and "units" not in ds["status"].attrs
    assert ds["status"].attrs["flag_meanings"].split()[:5] == [
        "ok", "unsettled", "aperiodic_stable", "nonfinite", "bound_exceeded"]
    assert "_FillValue" not in ds["regime"].attrs and "_FillValue" not in ds["regime"].encoding
    assert ds["dte_rms"].attrs["units"] == "1"
    assert "half-backlash" in ds["dte_rms"].attrs["description"]
    a = ds.attrs
    assert a["schema_version"] == 1 and a["model"] == "sdof"
    assert a["param_mesh_damping"] == 0.03 and list(a["param_stiffness_harmonics"]) == [0.2]
    assert a["axes"] == "load mesh_frequency"  # netCDF-safe: one string
    assert "param_load" not in a and "param_mesh_frequency" not in a  # they are the axes
    assert a["integration_steps_per_period"] == 64 and a["integration_sample_periods"] == 32
    assert a["threshold_period_tolerance"] == 1e-6
    assert a["continuation"] == 1 and a["integration_lle"] == 1  # netCDF-safe: 0/1
    assert a["spec_text"] == "[sweep]\nname = 'rt'\n" and a["spec_fingerprint"] == "fp-1"
    assert a["gearatlas_version"] == importlib.metadata.version("gearatlas")
    created = datetime.fromisoformat(a["created"])
    assert created.utcoffset().total_seconds() == 0
    settings = catalogs.sweep_settings(ds)
    assert settings["integration"] == INTEG and settings["thresholds"] == THR
    assert settings["params"]["mesh_damping"] == 0.03


def test_plain_xarray_open_zarr_keeps_integer_codes(sweep):
    store, results = sweep
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # no consolidated-metadata warning either
        ds = xr.open_zarr(store, group="rt")
    assert ds["regime"].dtype == np.int8
    block = ds["regime"].isel(_chunk_region((1, 1))).values
    np.testing.assert_array_equal(block, results[(1, 1)].regime)
    assert int(ds["regime"].isel(load=0, mesh_frequency=4)) == -1


def test_sel_nearest_on_both_axes(sweep):
    store, results = sweep
    ds = catalogs.open_sweep(store, "rt")
    row = ds.sel(load=0.021, method="nearest")
    assert float(row["load"]) == AXES["load"][0]
    np.testing.assert_array_equal(row["regime"].values[:4], results[(0, 0)].regime[0])
    col = ds.sel(mesh_frequency=0.41, method="nearest")["regime"]
    assert col.dims == ("load",)
    # select_line measures nearest in log10 on a log axis, .sel linearly: for 0.085 between
    # 0.0493 and 0.1216 they differ (linear distances 0.0357 / 0.0366, log10 0.237 / 0.155).
    v = AXES["load"]
    assert float(ds.sel(load=0.085, method="nearest")["load"]) == v[1]
    line = catalogs.select_line(ds, 0.085)
    assert float(line["load"]) == v[2]
    assert line["regime"].dims == ("mesh_frequency",)


# --------------------------------------------------------------------------- decoding helpers
def test_regime_labels_and_counts_decode_the_flags(sweep):
    store, results = sweep
    ds = catalogs.open_sweep(store, "rt")
    labels = catalogs.regime_labels(ds)
    names = REGIME_NAMES.split()
    for index, res in results.items():
        got = labels.isel(_chunk_region(index)).values
        want = np.vectorize(lambda c: names[c])(res.regime)
        np.testing.assert_array_equal(got, want)
    assert labels.values[0, 4] == "not_computed"
    assert labels.attrs["categories"] == [*names, "not_computed"]
    counts = catalogs.regime_counts(ds)
    codes = np.concatenate([r.regime.ravel() for r in results.values()])
    assert list(counts) == [*names, "not_computed"]
    for k, name in enumerate(names):
        assert counts[name] == int((codes == k).sum())
    assert counts["not_computed"] == 40 - codes.size
    assert sum(catalogs.status_counts(ds).values()) == 40


def test_regime_boundaries_marks_both_sides():
    regime = xr.DataArray(np.array([[0, 0, 1], [0, 0, 1], [-1, 3, 3]], dtype=np.int8),
                          dims=("a", "b"), name="regime",
                          attrs={"flag_values": [0, 1, 2, 3, 4], "flag_meanings": REGIME_NAMES})
    got = catalogs.regime_boundaries(regime).values
    # (1, 0) touches only 0s and a not-computed cell; (2, 0) is not computed itself
    want = np.array([[False, True, True], [False, True, True], [False, True, True]])
    np.testing.assert_array_equal(got, want)


def test_labels_of_a_variable_without_flags_is_refused(sweep):
    store, _ = sweep
    ds = catalogs.open_sweep(store, "rt")
    with pytest.raises(InputError, match="no CF flag_values"):
        catalogs.regime_labels(ds["lle"])


# --------------------------------------------------------------------------- listing, atlas
def test_list_sweeps_reports_completion(sweep):
    store, _ = sweep
    (row,) = catalogs.list_sweeps(store)
    assert row["name"] == "rt" and row["model"] == "sdof"
    assert row["axes"] == ("load", "mesh_frequency") and row["shape"] == (4, 10)
    assert (row["chunks_done"], row["chunks_total"]) == (3, 6)
    assert row["completion"] == pytest.approx(0.5)
    assert row["note"] == "3 of 6 chunks missing"
    assert catalogs.completed_chunks(store, "rt") == set(WRITTEN)


def test_open_atlas_is_a_datatree_of_sweeps(sweep, tmp_path):
    store, results = sweep
    copy = str(tmp_path / "two.zarr")
    shutil.copytree(store, copy)
    _create(copy, "second", fingerprint="fp-2")
    tree = catalogs.open_atlas(copy)
    assert isinstance(tree, xr.DataTree)
    assert sorted(tree.children) == ["rt", "second"]
    np.testing.assert_array_equal(
        tree["rt"]["regime"].isel(_chunk_region((0, 0))).values, results[(0, 0)].regime)
    assert (tree["second"]["regime"].values == -1).all()
    assert [r["name"] for r in catalogs.list_sweeps(copy)] == ["rt", "second"]


def test_summary_counts_missing_chunks(sweep):
    store, _ = sweep
    s = catalogs.sweep_summary(store, "rt")
    assert (s["chunks_done"], s["chunks_total"], s["chunks_missing"]) == (3, 6, 3)
    assert s["regime_counts"]["not_computed"] == 40 - 3 * 8 + 4  # (0, 2) is 2 x 2 points
    assert [a["name"] for a in s["axes"]] == ["load", "mesh_frequency"]


# --------------------------------------------------------------------------- other zarr stores
def _memory_copy(path):
    """A zarr MemoryStore holding every object of the local store at ``path`` (copied through
    zarr's own store API, not by gearatlas)."""
    import asyncio

    from zarr.buffer import default_buffer_prototype
    from zarr.storage import LocalStore, MemoryStore

    async def copy(src, dst):
        async for key in src.list():
            await dst.set(key, await src.get(key, default_buffer_prototype()))

    mem = MemoryStore()
    asyncio.run(copy(LocalStore(path, read_only=True), mem))
    return mem


def _same_reads(local, other):
    """Every reading entry point gives the same from ``other`` as from the local directory."""
    assert catalogs.open_sweep(other, "rt").load().identical(
        catalogs.open_sweep(local, "rt").load())
    assert catalogs.open_atlas(other).identical(catalogs.open_atlas(local))
    assert catalogs.list_sweeps(other) == catalogs.list_sweeps(local)
    assert catalogs.sweep_summary(other, "rt") == catalogs.sweep_summary(local, "rt")
    assert catalogs.completed_chunks(other, "rt") == catalogs.completed_chunks(local, "rt")
    np.testing.assert_array_equal(catalogs.done_chunks(other, "rt"),
                                  catalogs.done_chunks(local, "rt"))
    mine, theirs = catalogs.verify_sweep(other, "rt"), catalogs.verify_sweep(local, "rt")
    assert mine.ok and theirs.ok
    assert (mine.chunks_read, mine.done, mine.checksummed) == (theirs.chunks_read, theirs.done,
                                                               theirs.checksummed)
    for variable in ("regime", "lle"):
        values, damaged = catalogs.read_robust(other, "rt", variable)
        want, _ = catalogs.read_robust(local, "rt", variable)
        np.testing.assert_array_equal(values, want)
        assert damaged == []


def test_a_memory_store_reads_like_the_local_directory(sweep):
    store, _ = sweep
    mem = _memory_copy(store)
    _same_reads(store, mem)
    with pytest.raises(InputError, match=r"is not a local directory; writing a sweep .* "
                                         r"reading \(open_sweep, list_sweeps, inspect\) works"):
        catalogs.open_writer(mem, "rt")
    with pytest.raises(InputError, match="is not a local directory"):
        with catalogs.sweep_lock(mem, "rt"):
            pass
    with pytest.raises(InputError, match="is not a local directory"):
        _create(mem, "other")
    with pytest.raises(InputError, match=r"sweep 'nope' is not in store .*its sweeps are: rt"):
        catalogs.open_sweep(mem, "nope")
    from zarr.storage import MemoryStore

    with pytest.raises(InputError, match="is not a zarr"):
        catalogs.list_sweeps(MemoryStore())


def test_store_reads_work_inside_a_running_event_loop_and_in_a_forked_child(sweep):
    """The store's async calls run on a loop of their own: reading works from code that runs
    inside an event loop (a notebook cell) and in a child forked after a read (whose copy of
    that loop's thread is gone), with the same answer as a plain read."""
    import asyncio
    import multiprocessing

    store, _ = sweep
    expected = _reads_through_the_loop(store)

    async def in_a_loop():
        return _reads_through_the_loop(store)

    assert asyncio.run(in_a_loop()) == expected
    ctx = multiprocessing.get_context("fork")
    with ctx.Pool(1) as pool:
        assert pool.apply(_reads_through_the_loop, (store,)) == expected


def _reads_through_the_loop(store):
    """Reads that go through the store's async calls (listing keys, reading every chunk)."""
    report = catalogs.verify_sweep(store, "rt")
    return (catalogs.list_sweeps(store), report.chunks_read, report.damaged)


def test_a_local_store_object_and_a_file_url_read_like_the_path(sweep):
    from zarr.storage import LocalStore

    store, _ = sweep
    _same_reads(store, LocalStore(store, read_only=True))
    pytest.importorskip("fsspec")
    url = "file://" + os.path.abspath(store)
    _same_reads(store, url)
    with pytest.raises(InputError, match=rf"not a local directory; .*\(here: '{store}'\)"):
        catalogs.write_chunk(url, "rt", (0, 1), None)


def test_the_local_chunk_listing_equals_zarrs(sweep, tmp_path):
    """The fast os.scandir listing of a LocalStore finds what zarr's own list_prefix does."""
    from zarr.storage import LocalStore

    from catalogs import _layout

    store, _ = sweep
    copy = str(tmp_path / "l.zarr")
    shutil.copytree(store, copy)
    open(os.path.join(copy, "rt", "lle", "c", "0", "0.0123abcd.partial"), "w").close()
    local = zarr.open_group(LocalStore(copy, read_only=True), path="rt", mode="r",
                            use_consolidated=False)
    other = zarr.open_group(_memory_copy(copy), path="rt", mode="r", use_consolidated=False)
    for name in local.array_keys():
        assert _layout.stored_chunks(local[name]) == _layout.stored_chunks(other[name]), name
    files, partial = _layout.stored_chunks(local["lle"])
    assert files == set(WRITTEN) and partial == ["rt/lle/c/0/0.0123abcd.partial"]


# --------------------------------------------------------------------------- resume semantics
def test_create_same_fingerprint_is_a_no_op(sweep):
    store, _ = sweep
    before = catalogs.open_sweep(store, "rt").attrs["created"]
    _create(store)  # same spec: resume
    assert catalogs.completed_chunks(store, "rt") == set(WRITTEN)
    assert catalogs.open_sweep(store, "rt").attrs["created"] == before


def test_create_different_fingerprint_is_refused_then_overwritten(sweep, tmp_path):
    store, _ = sweep
    copy = str(tmp_path / "copy.zarr")
    shutil.copytree(store, copy)
    with pytest.raises(InputError, match=r"sweep 'rt' already exists .* use --overwrite"):
        _create(copy, fingerprint="fp-other")
    assert catalogs.completed_chunks(copy, "rt") == set(WRITTEN)  # untouched
    _create(copy, fingerprint="fp-other", overwrite=True)
    assert catalogs.completed_chunks(copy, "rt") == set()
    ds = catalogs.open_sweep(copy, "rt")
    assert ds.attrs["spec_fingerprint"] == "fp-other"
    assert (ds["regime"].values == -1).all()


# --------------------------------------------------------------------------- locks
def _read_json(path):
    with open(path, encoding="utf-8") as fh:
        return json.load(fh)


_HOLD = """
import sys, time, catalogs
with catalogs.sweep_lock(sys.argv[1], "rt"):
    print("locked", flush=True)
    time.sleep(120)
"""


def test_lock_held_by_a_live_process_then_stale_after_it_dies(tmp_path):
    store = str(tmp_path / "locked.zarr")
    proc = subprocess.Popen([sys.executable, "-c", _HOLD, store], stdout=subprocess.PIPE,
                            text=True)
    try:
        assert proc.stdout.readline().strip() == "locked"
        with pytest.raises(InputError, match=rf"sweep 'rt' in '.*locked.zarr' is being written "
                                             rf"by pid {proc.pid} on host .*; wait for it"):
            with catalogs.sweep_lock(store, "rt"):
                pass
    finally:
        proc.stdout.close()
        proc.kill()  # no clean-up runs: the lock file stays behind, stale
        proc.wait()
    lockfile = f"{store}.rt.lock"
    assert _read_json(lockfile)["pid"] == proc.pid
    with catalogs.sweep_lock(store, "rt"):
        assert _read_json(lockfile)["pid"] == os.getpid()
    assert not os.path.exists(lockfile)


def test_stale_lock_of_a_dead_pid_is_taken_over(tmp_path):
    store = str(tmp_path / "stale.zarr")
    dead = subprocess.Popen([sys.executable, "-c", "pass"])
    dead.wait()
    import socket

    with open(f"{store}.rt.lock", "w") as fh:
        json.dump({"pid": dead.pid, "host": socket.gethostname()}, fh)
    with catalogs.sweep_lock(store, "rt") as lockfile:
        assert _read_json(lockfile)["pid"] == os.getpid()


def test_lock_of_another_host_is_respected(tmp_path):
    store = str(tmp_path / "remote.zarr")
    with open(f"{store}.rt.lock", "w") as fh:
        json.dump({"pid": 1, "host": "some-other-host"}, fh)
    with pytest.raises(InputError, match="by pid 1 on host some-other-host"):
        with catalogs.sweep_lock(store, "rt"):
            pass


def test_lock_in_a_missing_directory(tmp_path):
    with pytest.raises(InputError, match="cannot create the lock file"):
        with catalogs.sweep_lock(str(tmp_path / "no" / "such.zarr"), "rt"):
            pass


# --------------------------------------------------------------------------- error paths
def test_open_missing_store(tmp_path):
    with pytest.raises(InputError, match=r"store '.*nothing.zarr' does not exist"):
        catalogs.open_sweep(tmp_path / "nothing.zarr", "rt")


def test_open_a_directory_that_is_not_a_store(tmp_path):
    (tmp_path / "plain").mkdir()
    with pytest.raises(InputError, match="is not a zarr"):
        catalogs.list_sweeps(tmp_path / "plain")
    (tmp_path / "file.zarr").write_text("x")
    with pytest.raises(InputError, match="is a file"):
        catalogs.open_atlas(tmp_path / "file.zarr")


def test_open_a_foreign_zarr_store(tmp_path):
    zarr.open_group(str(tmp_path / "foreign.zarr"), mode="w", zarr_format=3)
    with pytest.raises(InputError, match="not a gearatlas store"):
        catalogs.open_sweep(tmp_path / "foreign.zarr", "rt")
    with pytest.raises(InputError, match="not a gearatlas store"):
        _create(str(tmp_path / "foreign.zarr"))


def test_open_unknown_sweep_lists_the_available_ones(sweep):
    store, _ = sweep
    with pytest.raises(InputError, match=r"sweep 'nope' is not in store .*its sweeps are: rt"):
        catalogs.open_sweep(store, "nope")


def test_other_schema_version_is_refused_clearly(sweep, tmp_path):
    store, _ = sweep
    copy = str(tmp_path / "old.zarr")
    shutil.copytree(store, copy)
    zarr.open_group(copy, path="rt", mode="r+", use_consolidated=False).attrs["schema_version"] = 0
    with pytest.raises(InputError, match=r"sweep 'rt' .* has schema_version=0 but this "
                                         r"gearatlas .* reads schema_version=1; rerun"):
        catalogs.open_sweep(copy, "rt")
    (row,) = catalogs.list_sweeps(copy)
    assert "schema_version 0" in row["note"]
    with pytest.warns(UserWarning, match="rt were written with another schema_version"):
        tree = catalogs.open_atlas(copy)
    assert list(tree.children) == []
    with pytest.raises(InputError, match="schema_version=0"):
        catalogs.write_chunk(copy, "rt", (0, 1), _run((0, 1)))


def test_write_chunk_validates_before_writing(sweep, tmp_path):
    store, results = sweep
    copy = str(tmp_path / "w.zarr")
    shutil.copytree(store, copy)
    with pytest.raises(InputError, match=r"chunk_index=\(2, 0\) is outside the chunk grid"):
        catalogs.write_chunk(copy, "rt", (2, 0), results[(0, 0)])
    with pytest.raises(InputError, match=r"variable 'regime' .* has shape \(2, 4\), the chunk "
                                         r"needs \(2, 2\)"):
        catalogs.write_chunk(copy, "rt", (1, 2), results[(0, 0)])
    bad = dict(results[(0, 0)].variables())
    del bad["lle"]
    with pytest.raises(InputError, match=r"missing variables \['lle'\]"):
        catalogs.write_chunk(copy, "rt", (0, 1), bad)
    assert catalogs.completed_chunks(copy, "rt") == set(WRITTEN)
    assert (catalogs.open_sweep(copy, "rt")["regime"].isel(_chunk_region((0, 1))) == -1).all()


@pytest.mark.parametrize("kwargs, match", [
    ({"name": "bad/name"}, r"name='bad/name' is not a valid sweep name"),
    ({"axes": {"load": AXES["load"]}}, "must name exactly two parameters"),
    ({"axes": {"load": AXES["load"], "teeth_pinion": [20, 30]}},
     "axis 'teeth_pinion' is not a scalar parameter of model 'sdof'"),
    ({"axes": {"load": [0.1, 0.05, 0.2], "mesh_frequency": [1.0]}},
     "axis 'load' values must be strictly increasing or strictly decreasing"),
    ({"spacing": {"load": "geometric", "mesh_frequency": "linear"}},
     "spacing of axis 'load' = 'geometric' is not one of linear, log, list"),
    ({"axes": {"load": [-0.1, 0.1], "mesh_frequency": [1.0]}},
     "axis 'load': spacing='log' needs positive values"),
    ({"chunks": (0, 4)}, r"chunks=\(0, 4\) must be two positive integers"),
    ({"model": "gear9dof"}, "model='gear9dof' is not a model"),
    ({"fingerprint": ""}, "fingerprint='' must be a non-empty string"),
    ({"integration": {"steps_per_period": 64}}, "must be a workers.Integration"),
])
def test_create_sweep_rejects_bad_arguments(tmp_path, kwargs, match):
    store = str(tmp_path / "bad.zarr")
    name = kwargs.pop("name", "rt")
    with pytest.raises(InputError, match=match):
        _create(store, name, **kwargs)
    assert not os.path.exists(store)  # nothing written


def test_create_into_a_non_store_directory_is_refused(tmp_path):
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "notes.txt").write_text("mine")
    with pytest.raises(InputError, match="non-empty directory that is not a zarr store"):
        _create(str(tmp_path / "busy"))


def test_create_makes_missing_parents_only_when_asked(tmp_path):
    nested = tmp_path / "a" / "b" / "atlas.zarr"
    with pytest.raises(InputError, match=r"its parent directory does not exist; create it "
                                         r"first \(or pass make_parents=True\)"):
        _create(str(nested))
    assert not (tmp_path / "a").exists()  # refused: nothing made
    with catalogs.sweep_lock(str(nested), "rt", make_parents=True):
        _create(str(nested), make_parents=True)
    assert sorted(os.listdir(tmp_path / "a" / "b")) == ["atlas.zarr"]  # and the lock released
    ds = xr.open_zarr(str(nested), group="rt")  # a plain xarray open: a complete store
    np.testing.assert_array_equal(ds["load"].values, AXES["load"])
    assert ds.attrs["spec_fingerprint"] == "fp-1" and int(ds["regime"].max()) == -1
    assert [s["name"] for s in catalogs.list_sweeps(str(nested))] == ["rt"]


def test_create_refuses_a_store_path_as_the_spec_does(tmp_path):
    # One rule (catalogs._layout.check_store_path): a file where the store would go.
    from pipeline import SweepSpec

    (tmp_path / "afile").write_text("x")
    for store, match in ((tmp_path / "afile", r"'.*afile' exists and is not a directory"),
                         (tmp_path / "afile" / "x.zarr", r"'.*x.zarr' is not writable \(no write "
                                                         r"permission on '.*afile'\)")):
        with pytest.raises(InputError, match=match) as by_spec:
            SweepSpec(name="rt", model=MODEL, store=store,
                      axes={"load": [0.1, 0.2], "mesh_frequency": [1.0, 1.5]})
        with pytest.raises(InputError) as by_store:
            _create(str(store), make_parents=True)
        assert str(by_store.value) == str(by_spec.value)
    assert os.listdir(tmp_path) == ["afile"] and (tmp_path / "afile").read_text() == "x"


def test_create_takes_a_specs_resolved_parameters_as_they_are(tmp_path, monkeypatch):
    # Parameters are resolved once: by the spec; create_sweep does not parse them again, and
    # stores the same attributes as from the equal plain dict (which it resolves, once).
    import workers.parameters
    from pipeline import SweepSpec

    spec = SweepSpec(name="rt", model=MODEL, store=tmp_path / "a.zarr", params=PARAMS,
                     axes={"load": [0.1, 0.2], "mesh_frequency": [1.0, 1.5]})
    assert isinstance(spec.resolved_params, workers.ResolvedParameters)
    calls = []
    real = workers.parameters._resolve
    monkeypatch.setattr(workers.parameters, "_resolve",
                        lambda *a, **k: calls.append(a) or real(*a, **k))
    attrs = {}
    for store, params in (("a.zarr", spec.resolved_params), ("b.zarr", dict(spec.resolved_params)),
                          ("c.zarr", {**PARAMS, "load": 0.5})):
        calls.clear()
        _create(str(tmp_path / store), params=params,
                axes={k: np.asarray(v) for k, v in (("load", [0.1, 0.2]),
                                                    ("mesh_frequency", [1.0, 1.5]))})
        attrs[store] = ({k: v for k, v in catalogs.open_sweep(str(tmp_path / store), "rt")
                         .attrs.items() if k != "created"}, len(calls))
    assert attrs["a.zarr"][1] == 0 and attrs["b.zarr"][1] == 1 and attrs["c.zarr"][1] == 1
    assert attrs["a.zarr"][0] == attrs["b.zarr"][0] == attrs["c.zarr"][0]
    assert attrs["a.zarr"][0]["param_mesh_damping"] == 0.03 and "param_load" not in attrs[
        "a.zarr"][0]
    stored = zarr.open_group(str(tmp_path / "a.zarr"), path="rt", mode="r").attrs
    assert list(stored) == list(zarr.open_group(str(tmp_path / "b.zarr"), path="rt",
                                                mode="r").attrs)  # same keys, same order


def test_plot_of_a_sweep_without_lle_is_refused(tmp_path):
    store = str(tmp_path / "nolle.zarr")
    no_lle = Integration(steps_per_period=64, transient_periods=60, sample_periods=32,
                         max_period=8, spectrum_samples_per_period=16, lle=False)
    _create(store, integration=no_lle)
    with pytest.raises(InputError, match="ran with lle=false"):
        catalogs.plot_lle_map(catalogs.open_sweep(store, "rt"))


def test_schema_table_matches_the_workers_result():
    import dataclasses

    fields = {f.name for f in dataclasses.fields(workers.ChunkResult)}
    assert set(catalogs.VARIABLES) == fields
    for name, dim in workers.ChunkResult.EXTRA_DIMS.items():
        assert catalogs.VARIABLES[name].extra_dim == dim
    res = _run((0, 0))
    for name, arr in res.variables().items():
        assert np.dtype(catalogs.VARIABLES[name].dtype) == arr.dtype, name
    assert catalogs.NOT_COMPUTED == workers.REGIME_NOT_COMPUTED == workers.STATUS_NOT_COMPUTED


def test_example_study_spec_is_valid():
    import pipeline

    here = os.path.join(os.path.dirname(__file__), "..", "examples", "paper_study.toml")
    spec = pipeline.load_spec(here, store="unused.zarr")
    assert spec.model == "gear6dof" and spec.shape == (32, 200)
    assert spec.axis_names == ("support_stiffness", "mesh_frequency")
    assert spec.continuation and spec.chunks == (1, 200)  # whole rows for continuation
