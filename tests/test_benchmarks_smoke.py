"""The benchmark scripts run (``--smoke``) and write their tables; their speed is not judged."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest

REPO = Path(__file__).resolve().parent.parent
BENCH = REPO / "benchmarks"


def _run(script: str, out: Path, *extra: str) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONUNBUFFERED": "1"}
    proc = subprocess.run([sys.executable, str(BENCH / script), "--smoke", "--out", str(out),
                           *extra], cwd=REPO, env=env, capture_output=True, text=True,
                          timeout=300)
    assert proc.returncode == 0, f"{script} failed:\n{proc.stdout[-3000:]}\n{proc.stderr[-3000:]}"
    return proc


@pytest.fixture(scope="module")
def results(tmp_path_factory) -> Path:
    """Each script's smoke run, all into one directory (they take seconds each)."""
    out = tmp_path_factory.mktemp("bench")
    for script in ("batching.py", "scaling.py", "memory.py"):
        _run(script, out)
    return out


def _doc(out: Path, name: str) -> tuple[str, dict]:
    md = (out / f"{name}.md").read_text(encoding="utf-8")
    doc = json.loads((out / f"{name}.json").read_text(encoding="utf-8"))
    # every table states the machine, the date and the command that made it
    assert "nproc" in md and "- date: " in md
    assert f"`python benchmarks/{name}.py --smoke --out {out}`" in md
    assert doc["smoke"] is True and doc["machine"]["nproc"] >= 1
    return md, doc


def test_batching_table(results):
    md, doc = _doc(results, "batching")
    fig = doc["figures"]
    assert fig["points"] == 2 * 8 and fig["sizes"] == [1, 4, 16]  # the smoke grid and sizes
    for size in fig["sizes"]:
        row = fig[f"chunk_{size}"]
        assert row["in_process_points_per_s"] > 0 and row["dask_points_per_s"] > 0
        assert f"| {size} | {16 // size} |" in md  # size, number of tasks
    assert fig["noop_task_ms"] > 0


def test_scaling_table(results):
    md, doc = _doc(results, "scaling")
    fig = doc["figures"]
    assert fig["reduced"]["points"] == 4 * 8 and fig["default"]["points"] == 2 * 4
    assert fig["reduced-large-chunks"]["points"] == 4 * 8
    for case in ("reduced", "default", "reduced-large-chunks"):
        for key in ("kernel_points_per_s", "kernel_pair_points_per_s",
                    "pipeline_points_per_s_1", "pipeline_points_per_s_2", "speedup_2_vs_1",
                    "efficiency_2"):
            assert fig[case][key] > 0, (case, key)
    # raw bytes per gear6dof point with 16 Poincare samples, from the ChunkResult contract:
    # int8 regime + int16 period + 7 float64 scalars + int32 transient + int8 status = 64,
    # poincare 16 x 8, two spectral-line arrays 5 x 8 each, two 10-component states x 8
    assert fig["store"]["default"]["raw"] == 64 + 16 * 8 + 2 * 5 * 8 + 2 * 10 * 8
    assert fig["store"]["default"]["points"] == 2 * 4
    assert md.count("| pipeline, warm cluster of 2 | 2 |") == 3  # one table per sweep
    # the per-round ratios, from the runs of one round (one round in a smoke run)
    rr = fig["default"]["round_ratios"]
    (r,) = fig["default"]["rounds"]
    assert rr["speedup"][0] == pytest.approx(r["1"] / r["2"])
    assert rr["efficiency_2"][0] == pytest.approx(r["kernel"] / (2 * r["2"]))
    assert md.count("Round by round") == 3
    assert "## Store size" in md


def test_memory_table(results):
    md, doc = _doc(results, "memory")
    cases = doc["figures"]["cases"]
    assert [c["points"] for c in cases] == [100, 400]
    for c in cases:
        assert len(c["workers"]) == 2  # one entry per worker of the 2-worker cluster
        assert c["client"]["peak"] >= c["client"]["before"] > 0
        assert all(w["peak"] >= w["before"] > 0 for w in c["workers"])
    assert "| 20 x 20 | 400 | 4 |" in md  # 400 points in 10 x 10 chunks


def test_run_all_summary(results):
    proc = subprocess.run([sys.executable, str(BENCH / "run_all.py"), "--summary-only",
                           "--out", str(results)], cwd=REPO, capture_output=True, text=True,
                          timeout=120)
    assert proc.returncode == 0, proc.stderr
    summary = (results / "summary.md").read_text(encoding="utf-8")
    for source in ("batching.md", "scaling.md", "memory.md"):
        assert source in summary
    assert "speed-up, 2 workers vs 1" in summary and "Machine:" in summary
    for name in ("batching", "scaling", "memory"):
        assert f"`python benchmarks/{name}.py --smoke --out {results}` (smoke)" in summary


def test_convergence_table(tmp_path):
    _run("convergence.py", tmp_path)
    md, doc = _doc(tmp_path, "convergence")
    assert "label agreement" in md and "Cost per point of the defaults" in md
    grids = doc["figures"]["grids"]
    assert [g["label"] for g in grids] == ["gear6dof, friction 0.05", "gear6dof, friction 0.1",
                                           "sdof"]
    for g in grids:
        for side in ("new", "previous"):
            c = g[side]
            assert sum(map(sum, c["confusion"])) == c["points"]  # every point counted once
            assert c["wrong"] == c["points"] - sum(c["confusion"][i][i] for i in range(5))
            # unlike all four neighbours is a subset of unlike both frequency neighbours
            assert c["lone_all"] <= c["lone_f"] and c["lone_all_wrong"] <= c["lone_f_wrong"]
            assert c["lone_f_wrong"] <= c["wrong"]
    assert md.count("Grid neighbours as a flag") == 3
    assert md.count("The exponent as a flag") == sum(
        g["new"]["lle_flag_chaotic"]["wrong"] + g["new"]["lle_flag_orbit"]["wrong"] > 0
        for g in grids)
    for g in grids:
        for kind in ("lle_flag_chaotic", "lle_flag_orbit"):
            f = g["new"][kind]
            assert f["wrong"] <= f["must_flag"] <= f["labels"] and (f["wrong"] == 0) == (
                f["must_flag"] == 0)
    assert md.count("The reference's own LLE scatter") == sum(
        g["reference_lle_scatter"]["points"] > 0 for g in grids)
    for g in grids:  # the reference's scatter is counted over the points both call chaotic
        scatter = g["reference_lle_scatter"]
        assert scatter["points"] >= 0
        assert scatter["points"] == 0 or scatter["median_rel_diff"] >= 0


def test_lone_labels():
    sys.path.insert(0, str(BENCH))
    import numpy as np
    from convergence import lone_labels

    regime = np.array([[0, 0, 1, 0],
                       [2, 1, 1, 0],
                       [2, 2, 0, 3]])
    # unlike both frequency neighbours (an edge point has one): by hand
    along = np.array([[False, False, True, True],
                      [True, False, False, True],
                      [False, False, True, True]])
    assert (lone_labels(regime, rows_too=False) == along).all()
    # unlike the row neighbours too
    assert (lone_labels(regime, rows_too=True) == np.array(
        [[False, False, False, False],
         [False, False, False, False],
         [False, False, True, True]])).all()


def test_threshold_flag():
    sys.path.insert(0, str(BENCH))
    import numpy as np
    from convergence import threshold_flag

    score = np.array([0.1, 0.5, 0.2, 0.9, 0.05])
    wrong = np.array([False, True, False, False, True])
    among = np.array([True, True, True, True, False])
    # among the first four, the wrong one (0.5) is the third lowest: 0.1, 0.2, 0.5
    assert threshold_flag(score, wrong, among) == dict(labels=4, wrong=1, must_flag=3)
    # with the fifth (the lowest, wrong too) the threshold still has to reach 0.5
    assert threshold_flag(score, wrong, np.ones(5, bool)) == dict(labels=5, wrong=2,
                                                                 must_flag=4)
    # nothing wrong: nothing to flag
    assert threshold_flag(score, np.zeros(5, bool), among)["must_flag"] == 0


def test_worker_vs_bare_table(tmp_path):
    _run("worker_vs_bare.py", tmp_path)
    md, doc = _doc(tmp_path, "worker_vs_bare")
    fig = doc["figures"]
    assert fig["points"] == 2 * 8 and fig["chunks"] == 2
    for key in ("same", "fresh"):
        (pair,) = fig[key]["pairs"]
        assert fig[key]["ratios"] == [pytest.approx(pair["worker"][0] / pair["bare"][0])]
    assert "## Fresh processes every round" in md
    (layers,) = fig["layers"]  # bare, one task, a task per chunk, run_sweep: one round
    assert layers["bare"] == pytest.approx(fig["same"]["pairs"][0]["bare"][0])
    assert layers["sweep"] > 0 and 0 < layers["tasks_in_task"]
    assert "each layer of the pipeline" in md


def test_convergence_candidate(tmp_path):
    _run("convergence.py", tmp_path, "--grids", "3", "--candidate",
         "X:steps_per_period=32,chaos_min_periods=300,marginal_sigmas=3")
    doc = json.loads((tmp_path / "convergence.json").read_text(encoding="utf-8"))
    fig = doc["figures"]
    assert fig["candidates"] == {"X": {"steps_per_period": 32, "chaos_min_periods": 300,
                                       "marginal_sigmas": 3.0}}
    (g,) = fig["grids"]
    assert g["label"] == "sdof"
    c = g["candidates"]["X"]
    assert sum(map(sum, c["confusion"])) == c["points"] and c["cost_ratio_median"] > 0
    # against the reference at the candidate's own step as well
    assert set(g["own_step"]) == {"defaults", "X"}
    assert "Candidate X against the reference" in (tmp_path / "convergence.md").read_text()


def test_hysteresis_table(tmp_path):
    _run("hysteresis.py", tmp_path)
    md, doc = _doc(tmp_path, "hysteresis")
    fig = doc["figures"]
    assert "both directions / two one-way sweeps" in md
    assert fig["points"] == 2 * 8 and fig["ratio_median"] > 0 and fig["detect_seconds"] > 0


def test_startup_table(tmp_path):
    _run("startup.py", tmp_path)
    md, doc = _doc(tmp_path, "startup")
    fig = doc["figures"]
    assert fig["rounds"] == 1 and fig["old"] is None  # the smoke run measures this tree only
    new = fig["new"]
    for key in ("`gearatlas --help`", "`gearatlas list STORE`", "first_chunk_warm",
                "kernel_ms"):
        assert len(new[key]) == 1 and 0 < new[key][0] < 120, key
    assert "| `gearatlas --help`, wall (s) |" in md and "first stored chunk, warm cache" in md


def test_second_trajectory_table(tmp_path):
    _run("second_trajectory.py", tmp_path)
    md, doc = _doc(tmp_path, "second_trajectory")
    assert len(doc["figures"]["grids"]) == 2
    for g in doc["figures"]["grids"]:
        for check in g["checks"].values():
            assert 0 <= check["flagged_wrong"] <= check["wrong"]
    assert "| defaults + nudged start |" in md
