"""Growing a sweep: the refusal of a changed spec names what changed, and ``gearatlas
reclassify`` re-applies threshold-only changes from the stored metrics, equal value for value
to a fresh run of the spec with the new thresholds (the independent truth)."""

from __future__ import annotations

import numpy as np
import pytest
from sweep_grid import assert_equal_values, stored

import catalogs
from pipeline import SweepSpec, reclassify, run_sweep
from pipeline.cli import main
from workers import InputError

SETTINGS = dict(steps_per_period=32, transient_periods=100, sample_periods=64, max_period=8,
                converge=False, adaptive_transient=False)
PARAMS = {"mesh_damping": 0.05, "ste_harmonics": (0.2,), "x0": 0.5}
AXES = {"load": {"start": 0.08, "stop": 0.14, "num": 4},
        "mesh_frequency": {"start": 1.2, "stop": 1.6, "num": 8}}


def spec(store, name="chaos", axes=AXES, **settings) -> SweepSpec:
    return SweepSpec(name=name, model="sdof", store=store, axes=axes, params=PARAMS,
                     integration={**SETTINGS, **settings}, chunks=(2, 4))


def run(s, cluster):
    return run_sweep(s, scheduler=cluster.scheduler_address, progress=False, report=False)


@pytest.fixture(scope="module")
def fresh(cluster, tmp_path_factory):
    """Fresh runs of the grid at the default thresholds and at lle_zero_tolerance = 0.04."""
    root = tmp_path_factory.mktemp("fresh")
    run(spec(root / "a.zarr"), cluster)
    run(spec(root / "b.zarr", lle_zero_tolerance=0.04), cluster)
    return stored(root / "a.zarr", "chaos"), stored(root / "b.zarr", "chaos")


def test_changed_spec_is_refused_naming_the_fields(cluster, tmp_path, fresh):
    store = tmp_path / "s.zarr"
    run(spec(store), cluster)
    with pytest.raises(InputError) as info:
        run(spec(store, lle_zero_tolerance=0.04, lle_sigmas=2.5), cluster)
    msg = str(info.value)
    assert "\n" not in msg
    assert "with a different spec: lle_zero_tolerance 0.005 -> 0.04, lle_sigmas 3.0 -> 2.5;" in msg
    assert (f"`gearatlas reclassify {store} --sweep chaos --set lle_zero_tolerance=0.04 "
            "--set lle_sigmas=2.5`") in msg
    grown = {**AXES, "mesh_frequency": {"start": 1.2, "stop": 2.0, "num": 16}}
    with pytest.raises(InputError) as info:
        run(spec(store, axes=grown, period_tolerance=1e-7), cluster)
    msg = str(info.value)
    assert ("mesh_frequency num 8 -> 16 (range 1.2 .. 1.6 -> 1.2 .. 2.0), period_tolerance "
            "1e-06 -> 1e-07;") in msg
    assert 'new sweep name (e.g. name = "chaos_2")' in msg and "reclassify" not in msg
    # an axis extended at one end: the spec line of just the new values
    longer = {**AXES, "mesh_frequency": {"start": 1.2, "stop": 1.6 + 4 * 0.4 / 7, "num": 12}}
    with pytest.raises(InputError) as info:
        run(spec(store, axes=longer), cluster)
    msg = str(info.value)
    new = spec(store, axes=longer).axes[1].values[8:]
    assert msg.endswith(f'to add only the 4 new mesh_frequency values, keep this sweep and '
                        f'submit them as another: name = "chaos_mesh_frequency", mesh_frequency '
                        f'= {{ start = {new[0]!r}, stop = {new[-1]!r}, num = 4 }}')
    assert_equal_values(stored(store, "chaos"), fresh[0])  # untouched


def test_reclassify_equals_a_fresh_run_and_resumes(cluster, tmp_path, fresh, capsys):
    before, truth = fresh
    relabelled = int(np.sum(before["regime"] != truth["regime"]))
    assert relabelled >= 2 and (before["regime"] == 3).sum() > (truth["regime"] == 3).sum()
    store = tmp_path / "r.zarr"
    run(spec(store), cluster)
    changed = int(np.sum((before["regime"] != truth["regime"])
                         | (before["status"] != truth["status"])))
    assert main(["reclassify", str(store), "--sweep", "chaos", "--dry-run",
                 "--set", "lle_zero_tolerance=0.04"]) == 0
    assert f"would relabel {changed} points in 4 stored chunks" in capsys.readouterr().out
    assert_equal_values(stored(store, "chaos"), before)  # a dry run writes nothing
    assert catalogs.open_sweep(store, "chaos").attrs["spec_fingerprint"] == spec(
        store).fingerprint
    assert main(["reclassify", str(store), "--sweep", "chaos",
                 "--set", "lle_zero_tolerance=0.04"]) == 0
    out = capsys.readouterr().out
    assert f"lle_zero_tolerance 0.005 -> 0.04; relabelled {changed} points in 4 stored" in out
    assert_equal_values(stored(store, "chaos"), truth)
    new = spec(store, lle_zero_tolerance=0.04)
    ds = catalogs.open_sweep(store, "chaos")
    assert ds.attrs["threshold_lle_zero_tolerance"] == 0.04
    assert ds.attrs["spec_fingerprint"] == new.fingerprint
    assert ds.attrs["reclassified"].endswith(": lle_zero_tolerance 0.005 -> 0.04")
    ds.to_netcdf(tmp_path / "r.nc")  # the attributes stay netCDF-safe
    assert not catalogs.verify_sweep(store, "chaos").damaged
    assert run(new, cluster).chunks_submitted == 0  # the spec with the new threshold resumes
    # and back: the original labels, value for value
    reclassify(store, "chaos", lle_zero_tolerance="0.005")
    assert_equal_values(stored(store, "chaos"), before)
    assert catalogs.open_sweep(store, "chaos").attrs["spec_fingerprint"] == spec(
        store).fingerprint


def test_reclassify_marginal_wide_error_equals_a_fresh_run(cluster, tmp_path, fresh):
    """The wide-error status test is re-applied from the stored LLE and error bar, both ways:
    equal to a fresh run with it off (2 quasi-periodic labels of this grid rest on a wide
    error bar), and back to the stored run."""
    before = fresh[0]
    truth_store = tmp_path / "t.zarr"
    run(spec(truth_store, marginal_wide_error=False), cluster)
    truth = stored(truth_store, "chaos")
    assert np.sum(before["status"] != truth["status"]) == 2
    assert np.array_equal(before["regime"], truth["regime"])
    store = tmp_path / "w.zarr"
    run(spec(store), cluster)
    summary = reclassify(store, "chaos", marginal_wide_error="false")
    assert summary["points_relabelled"] == 2
    assert_equal_values(stored(store, "chaos"), truth)
    assert run(spec(store, marginal_wide_error=False), cluster).chunks_submitted == 0
    reclassify(store, "chaos", marginal_wide_error=True)
    assert_equal_values(stored(store, "chaos"), before)


def test_interrupted_reclassify_is_completed_by_a_rerun(cluster, tmp_path, fresh, monkeypatch):
    import pipeline._reclassify as mod

    store = tmp_path / "i.zarr"
    run(spec(store), cluster)
    original, calls = mod._relabel_chunk, []

    def crash_after_two(*args, **kw):
        if len(calls) == 2:
            raise KeyboardInterrupt
        calls.append(1)
        return original(*args, **kw)

    monkeypatch.setattr(mod, "_relabel_chunk", crash_after_two)
    with pytest.raises(KeyboardInterrupt):
        reclassify(store, "chaos", lle_zero_tolerance=0.04)
    monkeypatch.setattr(mod, "_relabel_chunk", original)
    assert catalogs.open_sweep(store, "chaos").attrs["threshold_lle_zero_tolerance"] == 0.005
    for s in (spec(store), spec(store, lle_zero_tolerance=0.04)):  # half relabelled: refused
        with pytest.raises(InputError, match=r"was being relabelled by `gearatlas reclassify`, "
                           r"which was interrupted: complete it with `gearatlas reclassify "
                           r".* --sweep chaos --set lle_zero_tolerance=0.04`"):
            run(s, cluster)
    reclassify(store, "chaos", lle_zero_tolerance=0.04)
    assert_equal_values(stored(store, "chaos"), fresh[1])
    assert "reclassify_pending" not in catalogs.open_sweep(store, "chaos").attrs
    assert run(spec(store, lle_zero_tolerance=0.04), cluster).chunks_submitted == 0
    # interrupted again, then completed by a rerun at the stored (old) value: the old labels
    monkeypatch.setattr(mod, "_relabel_chunk", crash_after_two)
    calls.clear()
    with pytest.raises(KeyboardInterrupt):
        reclassify(store, "chaos", lle_zero_tolerance=0.005)
    monkeypatch.setattr(mod, "_relabel_chunk", original)
    reclassify(store, "chaos", lle_zero_tolerance=0.04)
    assert_equal_values(stored(store, "chaos"), fresh[1])


def test_reclassify_refuses_what_stored_data_cannot_give(cluster, tmp_path, capsys):
    store = tmp_path / "f.zarr"
    run(spec(store), cluster)
    before = stored(store, "chaos")
    assert main(["reclassify", str(store), "--sweep", "chaos", "--set",
                 "period_tolerance=1e-7"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and err.startswith(
        "gearatlas: error: period_tolerance cannot be re-applied from the stored data")
    assert "--overwrite" in err
    for bad, text in [("steps_per_period=64", "'steps_per_period' is not a classifier threshold"),
                      ("lle_sigmas=x", "lle_sigmas='x' is not a valid float"),
                      ("marginal_wide_error=maybe", "marginal_wide_error='maybe' is not a valid "
                       "bool; use true or false"),
                      ("lle_sigmas", "is not NAME=VALUE")]:
        assert main(["reclassify", str(store), "--sweep", "chaos", "--set", bad]) == 2
        assert text in capsys.readouterr().err
    assert main(["reclassify", str(store), "--sweep", "nope", "--set",
                 "lle_sigmas=2"]) == 2
    assert "sweep 'nope' is not in store" in capsys.readouterr().err
    assert_equal_values(stored(store, "chaos"), before)
    # converge on: each window's label steers the integration, so the LLE thresholds refuse
    conv = spec(tmp_path / "c.zarr", converge=True)
    catalogs.create_sweep(conv.store, conv.name, axes={a.name: a.array for a in conv.axes},
                          spacing={a.name: a.spacing for a in conv.axes}, chunks=conv.chunks,
                          model=conv.model, params=conv.resolved_params,
                          integration=conv.integration, thresholds=conv.thresholds,
                          continuation=False, spec_text=conv.text,
                          fingerprint=conv.fingerprint)
    with pytest.raises(InputError, match=r"lle_zero_tolerance cannot be re-applied to sweep "
                                         r"'chaos': it has converge = true"):
        reclassify(conv.store, "chaos", lle_zero_tolerance=0.04)


def test_reclassify_jump_and_coexistence_thresholds(cluster, tmp_path):
    def both(store, **thr):
        return SweepSpec(name="hyst", model="sdof", store=store,
                         axes={"load": [0.1, 0.12],
                               "mesh_frequency": {"start": 0.4, "stop": 1.2, "num": 17}},
                         params={"mesh_damping": 0.02, "stiffness_harmonics": (0.0,),
                                 "ste_harmonics": (0.05,)},
                         integration={**SETTINGS, "steps_per_period": 64, **thr},
                         chunks=(1, 17), initial="continuation", direction="both")

    run(both(tmp_path / "a.zarr"), cluster)
    run(both(tmp_path / "b.zarr", jump_threshold=0.02, coexistence_tolerance=0.005), cluster)
    a, b = stored(tmp_path / "a.zarr", "hyst"), stored(tmp_path / "b.zarr", "hyst")
    with catalogs.open_sweep(tmp_path / "a.zarr", "hyst") as ds:
        a["jump"], a["coexistence"] = ds.jump.values, ds.coexistence.values
    with catalogs.open_sweep(tmp_path / "b.zarr", "hyst") as ds:
        truth = {"jump": ds.jump.values, "coexistence": ds.coexistence.values}
    assert not (np.array_equal(a["jump"], truth["jump"])
                and np.array_equal(a["coexistence"], truth["coexistence"]))
    reclassify(tmp_path / "a.zarr", "hyst", jump_threshold=0.02, coexistence_tolerance=0.005)
    with catalogs.open_sweep(tmp_path / "a.zarr", "hyst") as ds:
        np.testing.assert_array_equal(ds.jump.values, truth["jump"])
        np.testing.assert_array_equal(ds.coexistence.values, truth["coexistence"])
        assert ds.attrs["spec_fingerprint"] == both(
            tmp_path / "a.zarr", jump_threshold=0.02, coexistence_tolerance=0.005).fingerprint
    assert_equal_values(stored(tmp_path / "a.zarr", "hyst"), b)
