"""Physical-to-dimensionless conversion, parameter validation and the ``gearatlas point`` CLI.

The geometry and the dimensionless groups are checked against tests/naive.py (written from
docs/model.md) and against the values docs/model.md states for its default set.
"""

from __future__ import annotations

import json
import math
import re

import naive
import numpy as np
import pytest

import workers
from pipeline.cli import main

OTHER_GEAR = {"module": 2e-3, "teeth_pinion": 21, "teeth_gear": 55, "pressure_angle_deg": 25.0,
              "face_width": 30e-3, "density": 7800.0, "mesh_stiffness": 5e8,
              "stiffness_ratio": 1.6, "support_stiffness": 1.2e9}


@pytest.mark.parametrize("overrides", [{}, OTHER_GEAR], ids=["default", "other-gear"])
def test_dimensionless_groups_match_naive(overrides):
    params = workers.resolve_parameters("gear6dof", overrides)
    groups = workers.dimensionless_groups("gear6dof", params)
    g = naive.geometry(params)
    m = naive.make_model("gear6dof", params)
    expected = {"contact_ratio": g.eps, "pitch_point": g.xi_p, "natural_frequency": g.omega_n,
                "support_frequency_1": m.wb1, "support_frequency_2": m.wb2,
                "mass_ratio_1": m.r1, "mass_ratio_2": m.r2,
                "stiffness_ratio": params["stiffness_ratio"]}
    for name, value in expected.items():
        assert getattr(groups, name) == pytest.approx(value, rel=1e-12), name
    # friction arms: eta(xi) = eta_a + eta_b xi, and eta = tan(alpha) at the pitch point
    assert groups.arm_coefficients == pytest.approx((m.eta_a, m.eta_b), rel=1e-12)
    alpha = math.radians(params["pressure_angle_deg"])
    assert m.eta_a + m.eta_b * g.xi_p == pytest.approx(math.tan(alpha), rel=1e-12)


def test_default_geometry_is_model_md():
    """docs/model.md: eps ~ 1.68, xi_P ~ 0.86, omega_n ~ 2.96e4 rad/s for the default set."""
    groups = workers.dimensionless_groups("gear6dof", workers.resolve_parameters("gear6dof", {}))
    assert groups.contact_ratio == pytest.approx(1.68, abs=0.005)
    assert groups.pitch_point == pytest.approx(0.86, abs=0.005)
    assert groups.natural_frequency == pytest.approx(2.96e4, rel=0.005)
    defaults = workers.default_parameters("gear6dof")
    for name, value in naive.GEAR6DOF_DEFAULTS.items():
        assert defaults[name] == (tuple(value) if isinstance(value, tuple) else value), name


def test_naive_fourier_series_is_the_rectangular_wave():
    """docs/model.md's D(s) is the Fourier series of the indicator of s < d (numerically)."""
    d = 0.68
    s = np.linspace(0.0, 1.0, 20001)[:-1]
    wave = (s < d).astype(float)
    far = (np.abs(s - d) > 0.02) & (s > 0.02) & (s < 0.98)
    errs = [np.max(np.abs(naive.d_fourier(s, d, h) - wave)[far]) for h in (5, 50, 500)]
    assert errs[0] > errs[1] > errs[2] and errs[2] < 0.02
    assert np.mean(naive.d_fourier(s, d, 15)) == pytest.approx(d, abs=1e-12)


BAD_PARAMETERS = [
    ("gear6dof", {"nonsense": 1.0}, r"unknown parameter 'nonsense'"),
    ("sdof", {"module": 3e-3}, r"'module'.*sdof"),
    ("gear6dof", {"mesh_stiffness": -1e8}, r"mesh_stiffness=-100000000\.0 must be positive"),
    ("gear6dof", {"support_stiffness": -1.0}, r"support_stiffness=-1\.0 must be positive"),
    ("gear6dof", {"friction": float("nan")}, r"friction=nan must be finite"),
    ("sdof", {"load": float("nan")}, r"load=nan must be finite"),
    ("gear6dof", {"mesh_frequency": 0.0}, r"mesh_frequency=0\.0 must be positive"),
    ("sdof", {"mesh_frequency": 0.0}, r"mesh_frequency=0\.0 must be positive"),
    ("gear6dof", {"teeth_pinion": 60, "teeth_gear": 90, "pressure_angle_deg": 14.5},
     r"contact ratio 2\.24.*outside \(1, 2\)"),
    ("gear6dof", {"teeth_pinion": 100, "teeth_gear": 150, "pressure_angle_deg": 10.0},
     r"contact ratio 3\.06.*outside \(1, 2\)"),
    ("gear6dof", {"pressure_angle_deg": 50.0}, r"pressure_angle_deg=50\.0"),
    ("gear6dof", {"teeth_pinion": 3}, r"teeth_pinion=3"),
    ("gear6dof", {"stiffness_form": "bogus"}, r"stiffness_form='bogus'"),
    ("gear6dof", {"stiffness_ratio": 0.5}, r"stiffness_ratio=0\.5"),
    ("sdof", {"stiffness_harmonics": (1.5,)}, r"stiffness_harmonics"),
    ("bogus", {}, r"model='bogus'"),
]


@pytest.mark.parametrize("model, overrides, match", BAD_PARAMETERS,
                         ids=[m for _, _, m in BAD_PARAMETERS])
def test_bad_parameters_raise_one_line_input_error(model, overrides, match):
    with pytest.raises(workers.InputError, match=match) as info:
        workers.resolve_parameters(model, overrides)
    assert "\n" not in str(info.value)
    assert isinstance(info.value, ValueError)


@pytest.mark.parametrize("varying, match", [
    ({"mesh_frequency": np.array([1.0, 0.0])}, r"mesh_frequency=0\.0 must be positive"),
    ({"friction": np.array([0.1, np.nan])}, r"friction=nan must be finite"),
    ({"nonsense": np.array([1.0])}, r"unknown varying parameter 'nonsense'"),
], ids=["zero-frequency", "nan", "unknown"])
def test_run_chunk_validates_before_integrating(varying, match):
    with pytest.raises(workers.InputError, match=match):
        workers.run_chunk("gear6dof", None, varying)


@pytest.mark.parametrize("settings, match", [
    ({"steps_per_period": 0}, r"steps_per_period=0"),
    ({"transient_periods": -1}, r"transient_periods=-1"),
    ({"sample_periods": 4, "max_period": 32}, r"sample_periods=4"),
], ids=["steps", "transient", "samples"])
def test_bad_integration_settings(settings, match):
    with pytest.raises(workers.InputError, match=match):
        workers.Integration(**settings)


SHORT = ["--set", "transient_periods=300", "--set", "sample_periods=64",
         "--set", "max_period=16"]
KS_SETS = ["--set", "mesh_damping=0.05", "--set", "load=0.1", "--set", "stiffness_harmonics=0.2",
           "--set", "ste_harmonics=0.2", "--set", "x0=0.5"]


def test_cli_point_json_against_naive(capsys):
    """``gearatlas point --model sdof --json`` on a separated period-1 case: regime, period,
    LLE, DTE rms and separation fraction agree with the naive solution."""
    code = main(["point", "--model", "sdof", "--json", "--set", "mesh_frequency=2.2",
                 *KS_SETS, *SHORT])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    for key in ("regime", "period", "lle", "dte_rms", "separation_fraction"):
        assert key in out
    params = {"mesh_frequency": 2.2, "mesh_damping": 0.05, "load": 0.1,
              "stiffness_harmonics": (0.2,), "ste_harmonics": (0.2,)}
    m = naive.make_model("sdof", params)
    y = naive.poincare(m, naive.initial_state(m, 0.5, 0.0), 300, 1)[0]
    x = naive.simulate(m, y, 1, dense=256)["states"][:, 0]  # the periodic orbit, 256 / period
    assert out["regime"] == "periodic" and out["period"] == 1
    assert out["lle"] == pytest.approx(-0.05, rel=5e-3)  # observed 9.1e-4 (2026-12-16)
    assert out["dte_rms"] == pytest.approx(np.std(x), rel=4e-7)  # observed 4.0e-8 (2026-12-16)
    # a fraction of samples: each sampling (the run's steps, the 256 reference samples) puts
    # each of the period's two separation crossings at most half a sample off
    steps = workers.Integration().steps_per_period
    assert out["separation_fraction"] == pytest.approx(np.mean(np.abs(x) < 1.0),
                                                       abs=1 / steps + 1 / 256)
    assert 0.2 < out["separation_fraction"] < 0.6


def test_cli_point_default_gear6dof(capsys):
    code = main(["point", "--json", "--set", "steps_per_period=64", "--set",
                 "transient_periods=50", "--set", "sample_periods=32", "--set", "max_period=16"])
    assert code == 0
    out = json.loads(capsys.readouterr().out)
    assert out["regime"] in workers.REGIMES
    assert 0.0 <= out["separation_fraction"] <= 1.0


@pytest.mark.parametrize("sets, match", [
    (["bogus=1"], r"unknown parameter 'bogus'"),
    (["mesh_frequency=0"], r"mesh_frequency='0' must be positive"),
    (["friction=nan"], r"friction='nan' must be finite"),
    (["mesh_stiffness=-3e8"], r"mesh_stiffness='-3e8' must be positive"),
    (["mesh_frequency"], r"--set 'mesh_frequency' is not NAME=VALUE"),
    (["stiffness_harmonics=0.2,x"], r"stiffness_harmonics='x' is not a number"),
    (["teeth_pinion=60", "teeth_gear=90", "pressure_angle_deg=14.5"], r"contact ratio 2\.24"),
    (["steps_per_period=0"], r"steps_per_period=0"),
], ids=lambda v: v if isinstance(v, str) else "+".join(v))
def test_cli_bad_set_exits_2_with_one_line(capsys, sets, match):
    argv = ["point"]
    for item in sets:
        argv += ["--set", item]
    assert main(argv) == 2
    captured = capsys.readouterr()
    assert captured.out == ""
    lines = captured.err.strip().splitlines()
    assert len(lines) == 1
    assert lines[0].startswith("gearatlas: error: ")
    assert re.search(match, lines[0]), lines[0]
