"""What users do with a sweep beyond gearatlas: netCDF, pandas, CF attributes, labels.

Truth is independent of the reader under test: the kernel's own results for the written chunks,
the raw zarr arrays, and the netCDF file re-opened by xarray's netCDF reader.
"""

from __future__ import annotations

import json
import os
import shutil

import numpy as np
import pytest
import xarray as xr
import zarr

import catalogs
import workers
from workers import Integration, Thresholds

MODEL = "sdof"
INTEG = Integration(steps_per_period=32, transient_periods=40, sample_periods=16, max_period=4,
                    spectrum_samples_per_period=16)
PARAMS = {"mesh_damping": 0.04, "stiffness_harmonics": (0.2, 0.05)}
AXES = {"load": np.array([0.05, 0.1, 0.2]), "mesh_frequency": np.linspace(0.5, 2.0, 8)}
CHUNKS = (2, 4)  # chunk grid 2 x 2
WRITTEN = [(0, 0), (0, 1), (1, 0)]
GRID_DIMS = ("load", "mesh_frequency")


def _region(index):
    (c0, c1), (i, j) = CHUNKS, index
    return slice(i * c0, (i + 1) * c0), slice(j * c1, (j + 1) * c1)


@pytest.fixture(scope="module")
def sweep(tmp_path_factory):
    """3 x 8 sdof sweep with 3 of its 4 chunks written; returns (store, truth arrays, written)."""
    store = str(tmp_path_factory.mktemp("interop") / "atlas.zarr")
    catalogs.create_sweep(store, "io", axes=AXES, spacing={"load": "list",
                                                           "mesh_frequency": "linear"},
                          chunks=CHUNKS, model=MODEL, params=PARAMS, integration=INTEG,
                          thresholds=Thresholds(), continuation=False, spec_text="spec",
                          fingerprint="fp")
    truth = {}
    written = np.zeros((3, 8), dtype=bool)
    for index in WRITTEN:
        r0, r1 = _region(index)
        g0, g1 = np.meshgrid(AXES["load"][r0], AXES["mesh_frequency"][r1], indexing="ij")
        res = workers.run_chunk(MODEL, PARAMS, {"load": g0, "mesh_frequency": g1},
                                integration=INTEG)
        catalogs.write_chunk(store, "io", index, res)
        truth[index] = res.variables()
        written[r0, r1] = True
    return store, truth, written


def test_to_netcdf_round_trips_values_and_attributes(sweep, tmp_path):
    store, truth, written = sweep
    ds = catalogs.open_sweep(store, "io")
    path = tmp_path / "io.nc"
    ds.to_netcdf(path)
    with xr.open_dataset(path) as back:
        back = back.load()
    # values: the kernel's own results where written, the fills elsewhere
    for index, variables in truth.items():
        r0, r1 = _region(index)
        for name, want in variables.items():
            got = back[name].values[r0, r1]
            assert got.dtype == want.dtype, name
            np.testing.assert_array_equal(got, want, err_msg=f"{name} of chunk {index}")
    assert (back["regime"].values[~written] == -1).all()
    assert np.isnan(back["lle"].values[~written]).all()
    np.testing.assert_array_equal(back["load"].values, AXES["load"])
    # attributes that a netCDF reader sees keep their meaning
    assert back.attrs["axes"] == "load mesh_frequency"
    assert back.attrs["continuation"] == 0 and back.attrs["integration_lle"] == 1
    assert list(back.attrs["chunk_shape"]) == list(CHUNKS)
    assert back["regime"].attrs["flag_meanings"] == " ".join(workers.REGIMES)
    assert back["mesh_frequency"].attrs["units"] == "1"
    assert list(back["state"].values) == list(workers.state_names(MODEL))
    # and rebuild the sweep's settings exactly
    settings = catalogs.sweep_settings(back)
    assert settings["integration"] == INTEG and settings["thresholds"] == Thresholds()
    assert settings["params"]["stiffness_harmonics"] == (0.2, 0.05)
    assert settings["params"]["ste_harmonics"] == workers.PARAMETERS["ste_harmonics"].default
    assert settings["axes"] == GRID_DIMS and settings["continuation"] is False
    # the flags decode the same from the file
    np.testing.assert_array_equal(catalogs.regime_labels(back).values,
                                  catalogs.regime_labels(ds).values)


def test_netcdf_with_empty_and_one_element_list_parameters(tmp_path):
    """netCDF reads a one-element attribute back as a number: sweep_settings still gives lists."""
    store = str(tmp_path / "a.zarr")
    params = {"ste_harmonics": (), "stiffness_harmonics": (0.3,)}
    catalogs.create_sweep(store, "e", axes={"load": [0.1, 0.2], "mesh_frequency": [1.0]},
                          spacing={"load": "list", "mesh_frequency": "list"}, chunks=(1, 1),
                          model=MODEL, params=params, integration=INTEG,
                          thresholds=Thresholds(), continuation=True, spec_text="",
                          fingerprint="e")
    catalogs.open_sweep(store, "e").to_netcdf(tmp_path / "e.nc")
    with xr.open_dataset(tmp_path / "e.nc") as back:
        settings = catalogs.sweep_settings(back)
        assert back.attrs["continuation"] == 1
    assert settings["params"]["ste_harmonics"] == ()
    assert settings["params"]["stiffness_harmonics"] == (0.3,)
    assert settings["continuation"] is True


def test_bookkeeping_is_not_in_the_dataset_but_resume_still_sees_it(sweep):
    store, _, _ = sweep
    ds = catalogs.open_sweep(store, "io")
    assert "chunk_done" not in ds.variables
    assert "chunk_row" not in ds.dims and "chunk_col" not in ds.dims
    # one row per point for the grid variables
    frame = ds.drop_dims(["poincare", "line", "state"]).to_dataframe()
    assert len(frame) == 3 * 8
    assert frame.index.names == list(GRID_DIMS)
    # the store still holds it, and completion is read from there
    group = zarr.open_group(store, path="io", mode="r", use_consolidated=False)
    assert int(np.asarray(group["chunk_done"][...]).sum()) == len(WRITTEN)
    assert catalogs.completed_chunks(store, "io") == set(WRITTEN)
    row = catalogs.list_sweeps(store)[0]
    assert (row["chunks_done"], row["chunks_total"]) == (3, 4)
    tree = catalogs.open_atlas(store)
    assert "chunk_done" not in tree["io"].dataset.variables


def test_cf_attributes(sweep):
    store, _, _ = sweep
    ds = catalogs.open_sweep(store, "io")
    for name in GRID_DIMS:
        assert ds[name].attrs["units"] == "1"
    assert ds["mesh_frequency"].attrs["long_name"] == "mesh frequency"
    assert "omega_h / omega_n" in ds["mesh_frequency"].attrs["description"]
    for name, var in ds.data_vars.items():
        assert "=" not in var.attrs["long_name"], name  # formulas go to the description
        assert var.attrs["description"], name
        if name in ("regime", "status"):
            assert "units" not in var.attrs  # CF flag variables: codes, not quantities
            assert var.attrs["flag_values"].dtype == var.dtype
        else:
            assert var.attrs["units"] == "1", name


def test_old_store_wording_reads_like_the_current_schema(sweep, tmp_path):
    """A store written before the CF cleanup ('dimensionless', 'half-backlash', formulas in
    long_name, list flag_values) opens with the current attributes and the same values."""
    store, truth, _ = sweep
    old = str(tmp_path / "old.zarr")
    shutil.copytree(store, old)
    edits = {"load": {"units": "dimensionless", "long_name": "static mesh force FT = F_T"},
             "dte_rms": {"units": "half-backlash", "long_name": "rms of the DTE"},
             "regime": {"flag_values": [0, 1, 2, 3, 4]},
             "status": {"flag_values": [0, 1], "flag_meanings": "ok unsettled"}}
    for var, attrs in edits.items():
        meta = os.path.join(old, "io", var, "zarr.json")
        with open(meta, encoding="utf-8") as fh:
            doc = json.load(fh)
        doc["attributes"].update(attrs)
        with open(meta, "w", encoding="utf-8") as fh:
            json.dump(doc, fh)
    ds = catalogs.open_sweep(old, "io")
    assert ds["load"].attrs["units"] == "1" and ds["load"].attrs["long_name"] == "static mesh force"
    assert ds["dte_rms"].attrs["units"] == "1"
    assert ds["regime"].attrs["flag_values"].dtype == np.int8
    # the stored flags say what the stored codes mean: kept, not replaced by today's list
    assert ds["status"].attrs["flag_meanings"] == "ok unsettled"
    assert list(ds["status"].attrs["flag_values"]) == [0, 1]
    r0, r1 = _region((0, 0))
    np.testing.assert_array_equal(ds["dte_rms"].values[r0, r1], truth[(0, 0)]["dte_rms"])


def test_state_is_labelled_by_component_name(sweep):
    store, truth, _ = sweep
    ds = catalogs.open_sweep(store, "io")
    names = list(workers.state_names(MODEL))
    assert list(ds["state"].values) == names
    np.testing.assert_array_equal(ds["state_index"].values, np.arange(len(names)))
    r0, r1 = _region((0, 1))
    final = truth[(0, 1)]["final_state"]
    np.testing.assert_array_equal(ds["final_state"].sel(state="dx").values[r0, r1],
                                  final[..., names.index("dx")])
    np.testing.assert_array_equal(ds["final_state"].isel(state=0).values[r0, r1], final[..., 0])
    # the stored names and dims are unchanged
    raw = xr.open_zarr(store, group="io")
    assert raw["final_state"].dims == ds["final_state"].dims


def test_regime_labels_of_one_point(sweep):
    store, truth, _ = sweep
    ds = catalogs.open_sweep(store, "io")
    point = ds["regime"].sel(load=0.1, mesh_frequency=1.2, method="nearest")
    label = catalogs.regime_labels(point)
    i = 1
    j = int(np.argmin(np.abs(AXES["mesh_frequency"] - 1.2)))
    code = truth[(0, j // CHUNKS[1])]["regime"][i, j % CHUNKS[1]]
    assert label.ndim == 0 and label.item() == workers.REGIMES[code]
    missing = catalogs.regime_labels(ds["regime"].isel(load=2, mesh_frequency=7))
    assert missing.item() == "not_computed"
    assert catalogs.regime_labels(ds.isel(load=0, mesh_frequency=0)).ndim == 0
