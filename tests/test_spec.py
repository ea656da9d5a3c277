"""Sweep spec parsing and validation, and chunk planning (no cluster needed)."""

from __future__ import annotations

import os

import numpy as np
import pytest

from pipeline import Axis, SweepSpec, load_spec, parse_spec, plan_chunks
from pipeline.spec import DEFAULT_CHUNK
from workers import InputError, Integration, Thresholds

ISSUE_SPEC = """\
[sweep]
name = "demo"
model = "gear6dof"
store = "atlas.zarr"

[sweep.axes]
support_stiffness = { start = 1e8, stop = 1e10, num = 16, spacing = "log" }
mesh_frequency = { start = 0.3, stop = 2.5, num = 64 }

[sweep.params]          # fixed overrides of the model defaults
friction = 0.05

[sweep.integration]
steps_per_period = 256
transient_periods = 500
sample_periods = 256

[sweep.chunks]
support_stiffness = 4
mesh_frequency = 16
"""


def test_issue_example_parses_exactly(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    path = tmp_path / "sweep.toml"
    path.write_text(ISSUE_SPEC)
    spec = load_spec(path)
    assert spec.name == "demo" and spec.model == "gear6dof"
    assert spec.axis_names == ("support_stiffness", "mesh_frequency")  # first axis = first dim
    assert spec.shape == (16, 64)
    # independent truth: 16 points evenly spaced in log10 from 8 to 10; 64 linear points
    np.testing.assert_allclose(spec.axes[0].array, 10.0 ** (8 + 2 * np.arange(16) / 15),
                               rtol=1e-13)
    np.testing.assert_allclose(spec.axes[1].array, 0.3 + 2.2 * np.arange(64) / 63, rtol=1e-13)
    assert spec.axes[0].spacing == "log" and spec.axes[1].spacing == "linear"
    assert spec.params == {"friction": 0.05}
    assert spec.resolved_params["friction"] == 0.05
    assert "support_stiffness" not in spec.resolved_params  # swept ones are not fixed
    assert "mesh_frequency" not in spec.resolved_params
    assert spec.integration == Integration(steps_per_period=256, transient_periods=500,
                                           sample_periods=256)
    assert spec.thresholds == Thresholds()
    assert spec.chunks == (4, 16) and spec.chunk_grid == (4, 4)
    assert spec.initial == "fixed" and spec.continue_along is None
    assert spec.store == os.path.join(str(tmp_path), "atlas.zarr")  # relative to the CWD
    assert spec.text == ISSUE_SPEC
    assert len(spec.fingerprint) == 64


def test_store_override_and_cwd(tmp_path, monkeypatch):
    (tmp_path / "a").mkdir()
    monkeypatch.chdir(tmp_path / "a")
    spec = parse_spec(ISSUE_SPEC, store="../other.zarr")
    assert spec.store == os.path.join(str(tmp_path), "other.zarr")
    assert spec.with_store(tmp_path / "x.zarr").store == str(tmp_path / "x.zarr")


def test_fingerprint_is_content_not_formatting_or_store(tmp_path):
    a = parse_spec(ISSUE_SPEC, store=tmp_path / "one.zarr")
    reformatted = ISSUE_SPEC.replace("# fixed overrides of the model defaults", "").replace(
        "friction = 0.05", "friction = 5e-2   # same value")
    b = parse_spec(reformatted, store=tmp_path / "two.zarr")
    assert a.fingerprint == b.fingerprint
    # an explicit override equal to the default changes nothing either: the resolved set counts
    c = parse_spec(ISSUE_SPEC.replace("friction = 0.05", ""), store=tmp_path / "one.zarr")
    assert c.fingerprint == a.fingerprint
    for old, new in [("num = 64", "num = 65"), ("friction = 0.05", "friction = 0.06"),
                     ("transient_periods = 500", "transient_periods = 400"),
                     ("mesh_frequency = 16", "mesh_frequency = 8"),
                     ('name = "demo"', 'name = "demo2"')]:
        assert old in ISSUE_SPEC
        d = parse_spec(ISSUE_SPEC.replace(old, new), store=tmp_path / "one.zarr")
        assert d.fingerprint != a.fingerprint, (old, new)


def test_to_toml_round_trip_and_python_object(tmp_path):
    spec = parse_spec(ISSUE_SPEC, store=tmp_path / "s.zarr")
    again = parse_spec(spec.to_toml())
    assert again == spec and again.fingerprint == spec.fingerprint
    obj = SweepSpec(
        name="demo", model="gear6dof", store=tmp_path / "s.zarr",
        axes={"support_stiffness": {"start": 1e8, "stop": 1e10, "num": 16, "spacing": "log"},
              "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": 64}},
        params={"friction": 0.05},
        integration={"steps_per_period": 256, "transient_periods": 500, "sample_periods": 256},
        chunks={"support_stiffness": 4, "mesh_frequency": 16})
    assert obj == spec and obj.fingerprint == spec.fingerprint
    assert parse_spec(obj.text) == obj  # generated text parses back
    assert len({obj, spec, again}) == 1  # hashable, by content


def test_defaults_values_lists_and_thresholds_in_integration(tmp_path):
    spec = SweepSpec(name="s", model="sdof", store=tmp_path / "s.zarr",
                     axes={"load": [0.1, 0.2, 0.4], "mesh_frequency": {"start": 2.5, "stop": 0.3,
                                                                       "num": 40}},
                     integration={"steps_per_period": 64, "blowup_bound": 1e5})
    assert spec.chunks == (3, DEFAULT_CHUNK)  # whole short axis, 16 otherwise
    assert spec.axes[0].spacing == "list" and spec.axes[0].values == (0.1, 0.2, 0.4)
    assert spec.axes[1].values[0] == 2.5 and spec.axes[1].values[-1] == 0.3  # down-sweep
    assert spec.integration.steps_per_period == 64
    assert spec.thresholds.blowup_bound == 1e5


def test_continuation_chunks_whole_frequency_rows(tmp_path):
    text = ISSUE_SPEC.replace('store = "atlas.zarr"', 'initial = "continuation"').replace(
        "mesh_frequency = 16\n", "")
    spec = parse_spec(text, store=tmp_path / "c.zarr")
    assert spec.chunks == (4, 64) and spec.continue_along == 1
    with pytest.raises(InputError, match=r"mesh_frequency=16: with initial = 'continuation' "
                                         r"each chunk must hold whole mesh_frequency rows"):
        parse_spec(text + "mesh_frequency = 16\n", store=tmp_path / "c.zarr")


@pytest.mark.parametrize("kwargs, match", [
    (dict(axes={"load": [0.1]}), r"has 1 axes \(load\); a sweep needs exactly two"),
    (dict(axes={"load": [0.1], "mesh_frequency": [1.0], "x0": [0.0]}), r"has 3 axes"),
    (dict(axes=[Axis("load", (0.1,)), Axis("load", (0.2,))]), r"'load' is swept twice"),
    (dict(params={"load": 0.1}), r"'load' is both fixed in \[sweep.params\] \(0.1\) and swept"),
    (dict(axes={"stiffness_harmonics": [0.1], "mesh_frequency": [1.0]}),
     r"'stiffness_harmonics' is a floats parameter and cannot be swept"),
    (dict(axes={"support_stiffness": [1e8], "mesh_frequency": [1.0]}),
     r"'support_stiffness' does not belong to model 'sdof'"),
    (dict(initial="continuation", axes={"load": [0.1], "x0": [1.0]}),
     r"continues along 'mesh_frequency', which is not an axis"),
    (dict(initial="random"), r"initial='random' is not an initial-state policy"),
    (dict(chunks=(1, 2, 3)), r"chunks=\(1, 2, 3\) is not a table"),
    (dict(integration={"friction": 0.1}), r"unknown setting 'friction'; model parameters go"),
    (dict(integration={"steps_per_period": 33}), r"steps_per_period=33 must be even"),
    (dict(thresholds={"period_tolerance": -1.0}), r"period_tolerance=-1.0 must be a finite"),
    (dict(axes={"load": [0.3, 0.1, 0.2], "mesh_frequency": [1.0]}),
     r"must be strictly increasing or strictly decreasing"),
    (dict(axes={"load": {"values": [0.1], "start": 0.1}, "mesh_frequency": [1.0]}),
     r"give either values = \[...\] or start/stop/num, not both"),
    (dict(axes={"load": {"start": 0.1, "stop": 0.2}, "mesh_frequency": [1.0]}), r"missing num"),
    (dict(axes={"load": {"start": 0.1, "stop": 0.1, "num": 3}, "mesh_frequency": [1.0]}),
     r"start = stop = 0.1 with num=3 repeats one value"),
    (dict(axes={"load": {"start": 0.1, "stop": 0.2, "num": 2.5}, "mesh_frequency": [1.0]}),
     r"num=2.5 is not an integer"),
    (dict(axes={"load": {"start": 0.1, "stop": 0.2, "num": 3, "spacing": "cubic"},
                "mesh_frequency": [1.0]}), r"spacing='cubic' is not allowed"),
    (dict(axes={"load": {"values": [0.1, 0.2], "spacing": "log"}, "mesh_frequency": [-1.0, 1.0]}),
     r"mesh_frequency: value -1.0 is invalid: mesh_frequency=-1.0 must be positive"),
    (dict(axes={"load": {"values": [-0.1, 0.2], "spacing": "log"}, "mesh_frequency": [1.0]}),
     r"spacing='log' needs positive values"),
    (dict(axes="load"), r"axes='load' is not a table of two axes"),
    (dict(store=""), r"store='' is not a path"),
])
def test_spec_object_errors(tmp_path, kwargs, match):
    base = dict(name="s", model="sdof", store=tmp_path / "s.zarr",
                axes={"load": [0.1, 0.2], "mesh_frequency": [1.0, 1.5]})
    base.update(kwargs)
    with pytest.raises(InputError, match=match) as info:
        SweepSpec(**base)
    assert "\n" not in str(info.value)
    assert not (tmp_path / "s.zarr").exists()


@pytest.mark.parametrize("values, spacing, match", [
    ([0.3, 0.1, 0.2], "list", r"axis 'load' values must be strictly increasing or strictly "
                              r"decreasing \(no repeats\) .*\(got \[0.3, 0.1, 0.2\]\); sort"),
    (list(np.linspace(0.1, 0.5, 30)) + [0.45], "list",
     r"\(got 31 values, value 30 = 0.45 after 0.5\)"),
    ([0.2, 0.2], "list", r"\(got \[0.2, 0.2\]\)"),
    ([-0.1, 0.2], "log", r"axis 'load': spacing='log' needs positive values, got -0.1"),
    ([0.1, float("nan")], "list", r"axis 'load': value nan is not a finite number"),
    ([], "list", r"axis 'load' is empty; give at least one value"),
    ([0.1, 0.2], "cubic", r"spacing of axis 'load' = 'cubic' is not one of linear, log, list"),
])
def test_an_axis_is_refused_alike_by_the_spec_and_the_store(tmp_path, values, spacing, match):
    # One rule (catalogs._schema.check_axis_values): the same bad axis gets the same one-line
    # message from the spec (at the edge) and from a direct catalogs.create_sweep.
    import catalogs

    with pytest.raises(InputError, match=match) as by_spec:
        SweepSpec(name="s", model="sdof", store=tmp_path / "s.zarr",
                  axes={"load": {"values": values, "spacing": spacing},
                        "mesh_frequency": [1.0, 1.5]})
    with pytest.raises(InputError) as by_store:
        catalogs.create_sweep(
            tmp_path / "s.zarr", "s", axes={"load": np.array(values, dtype=float),
                                            "mesh_frequency": np.array([1.0, 1.5])},
            spacing={"load": spacing, "mesh_frequency": "list"}, chunks=(1, 1), model="sdof",
            params={}, integration=Integration(), thresholds=Thresholds(), continuation=False,
            spec_text="", fingerprint="fp")
    assert str(by_store.value) == str(by_spec.value)
    assert "\n" not in str(by_spec.value)
    assert not (tmp_path / "s.zarr").exists()


def test_geometry_combinations_are_validated(tmp_path):
    # Every value is valid along the first row and column of the grid (8 teeth; 18 degrees),
    # but 60 teeth at 16 degrees give a contact ratio outside (1, 2): only the grid check sees it.
    from workers import resolve_parameters

    for teeth, angle in ((8, 18.0), (8, 16.0), (60, 18.0)):
        resolve_parameters("gear6dof", {"teeth_pinion": teeth, "pressure_angle_deg": angle})
    with pytest.raises(InputError, match=r"contact ratio 2.0\d+ .* is outside \(1, 2\)"):
        resolve_parameters("gear6dof", {"teeth_pinion": 60, "pressure_angle_deg": 16.0})
    with pytest.raises(InputError, match=r"point teeth_pinion=60.0, pressure_angle_deg=16.0 is "
                                         r"invalid: contact ratio"):
        SweepSpec(name="g", store=tmp_path / "g.zarr",
                  axes={"teeth_pinion": [8, 60], "pressure_angle_deg": [18.0, 16.0]})
    # and a grid that is valid everywhere is accepted even if a default would not be
    SweepSpec(name="g", store=tmp_path / "g.zarr",
              axes={"teeth_pinion": [8, 10], "pressure_angle_deg": [14.0, 16.0]})
    assert not (tmp_path / "g.zarr").exists()


def test_plan_tiles_grid_once_with_ragged_edges(tmp_path):
    spec = SweepSpec(name="p", model="sdof", store=tmp_path / "p.zarr",
                     axes={"load": np.linspace(0.1, 0.5, 7), "mesh_frequency":
                           {"start": 0.3, "stop": 2.5, "num": 10}},
                     chunks={"load": 3, "mesh_frequency": 4})
    chunks = plan_chunks(spec)
    assert [c.index for c in chunks] == [(i, j) for i in range(3) for j in range(3)]
    cover = np.zeros(spec.shape, dtype=int)
    for c in chunks:
        s0, s1 = c.slices
        assert s0.step is None and s1.step is None
        cover[s0, s1] += 1
        assert c.shape == (s0.stop - s0.start, s1.stop - s1.start)
        np.testing.assert_array_equal(c.values[0], np.linspace(0.1, 0.5, 7)[s0])
        np.testing.assert_array_equal(c.values[1], np.linspace(0.3, 2.5, 10)[s1])
        # chunk-aligned: starts on multiples of the chunk shape (= the zarr chunks)
        assert s0.start % 3 == 0 and s1.start % 4 == 0
        var = c.varying()
        assert set(var) == {"load", "mesh_frequency"}
        assert np.broadcast_shapes(var["load"].shape, var["mesh_frequency"].shape) == c.shape
        np.testing.assert_array_equal(var["load"][:, 0], c.values[0])
        np.testing.assert_array_equal(var["mesh_frequency"][0, :], c.values[1])
    assert (cover == 1).all()
    assert [c.shape for c in chunks][-1] == (1, 2)
    keys = [c.key for c in chunks]
    assert len(set(keys)) == len(keys)
    assert keys[5] == f"gearatlas-p-{spec.fingerprint[:10]}-1-2"


# The fingerprint that gearatlas 0.1.0 (before the convergence windows, commit 7f0db12) gave this
# spec: a store it wrote resumes when the spec adds the settings that reproduce its behaviour.
_OLD_SPEC = """
[sweep]
name = "demo"
model = "gear6dof"
store = "atlas.zarr"

[sweep.axes]
support_stiffness = { start = 1e8, stop = 1e10, num = 4, spacing = "log" }
mesh_frequency = { start = 0.3, stop = 2.5, num = 6 }

[sweep.params]
friction = 0.05

[sweep.integration]
steps_per_period = 256
transient_periods = 500
sample_periods = 256
"""
_OLD_FINGERPRINT = "0ae1c823e4005ef0bfacb2bac2e5ae4a54890389cd9c274aad2d4db532aa9d8e"


#: the same spec without [sweep.integration], fingerprinted by commit 5c7eaf4 (the 96-step
#: convergence defaults, before marginal_wide_error)
_SPEC_96 = _OLD_SPEC.split("[sweep.integration]")[0]
_FINGERPRINT_96 = "3b1b53006dc7b9451d1235d08e9b5497952f9979bcd52591368c468f650efd1c"


def test_the_96_step_defaults_spelled_out_keep_their_fingerprint(tmp_path):
    spelled = _SPEC_96 + ("[sweep.integration]\nsteps_per_period = 96\nlle_sample_periods = 1024\n"
                          "chaos_min_periods = 2000\nmarginal_wide_error = false\n")
    assert parse_spec(spelled, store=tmp_path / "a.zarr").fingerprint == _FINGERPRINT_96
    assert parse_spec(_SPEC_96, store=tmp_path / "a.zarr").fingerprint != _FINGERPRINT_96


def test_a_spec_at_the_legacy_settings_keeps_the_old_fingerprint(tmp_path):
    legacy = _OLD_SPEC + "converge = false\nadaptive_transient = false\nmarginal_sigmas = 0.0\n"
    assert parse_spec(legacy, store=tmp_path / "a.zarr").fingerprint == _OLD_FINGERPRINT
    # the same text without them now means the convergence defaults: another sweep
    assert parse_spec(_OLD_SPEC, store=tmp_path / "a.zarr").fingerprint != _OLD_FINGERPRINT
