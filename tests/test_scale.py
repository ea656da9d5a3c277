"""Big grids (issue 13): a 1e4 x 1e4 sweep is planned, created and started in seconds with a
flat client RSS (chunks are planned lazily, completion is a listing); grids beyond the stated
limits are refused with one line, exit 2, before anything is written."""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
import tracemalloc

import numpy as np
import pytest

import catalogs
from pipeline import SweepSpec, iter_chunks, parse_spec, plan_chunks
from pipeline.cli import main
from pipeline.spec import MAX_AXIS_POINTS, MAX_CHUNKS, MAX_GRID_POINTS

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))

# The client process: build the spec, run the sweep until its first chunk is stored, report.
CLIENT = """
import json, resource, sys, time
from pipeline import SweepSpec, run_sweep
n0, n1, addr, store = int(sys.argv[1]), int(sys.argv[2]), sys.argv[3], sys.argv[4]
t0 = time.perf_counter()
spec = SweepSpec(name="big", model="sdof", store=store,
                 axes={"load": {"start": 0.05, "stop": 0.5, "num": n0},
                       "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": n1}},
                 integration=dict(steps_per_period=16, transient_periods=4, sample_periods=16,
                                  max_period=4, spectrum_samples_per_period=16))
out = {"spec_s": time.perf_counter() - t0}
class Stop(Exception):
    pass
def first_write(chunk, summary):
    out.update(first_write_s=time.perf_counter() - t0, submitted=summary.chunks_submitted,
               chunks_total=summary.chunks_total)
    raise Stop
try:
    run_sweep(spec, scheduler=addr, progress=False, report=False, max_in_flight=2,
              _after_write=first_write)
except Stop:
    pass
out["maxrss_mib"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
print(json.dumps(out))
"""


def _client(n0, n1, scheduler, store) -> dict:
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.run([sys.executable, "-c", CLIENT, str(n0), str(n1), scheduler,
                           str(store)], capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr[-3000:]
    return json.loads(proc.stdout.strip().splitlines()[-1])


def test_1e4_by_1e4_grid_starts_in_seconds_with_flat_client_rss(cluster, tmp_path):
    small = _client(100, 100, cluster.scheduler_address, tmp_path / "small.zarr")
    big = _client(10_000, 10_000, cluster.scheduler_address, tmp_path / "big.zarr")
    print("client, 1e4 and 1e8 points:", small, big)
    assert big["chunks_total"] == 625 * 625  # default 16 x 16 chunks
    assert big["submitted"] <= 2  # bounded in flight: no full task list
    assert big["first_write_s"] <= 10.0, big  # spec, store, first chunk computed and stored
    assert big["maxrss_mib"] <= 500, big
    assert big["maxrss_mib"] - small["maxrss_mib"] <= 60, (small, big)  # flat in the grid size
    # the store holds the first chunk; completion of the 390625-chunk grid is a listing
    t0 = time.perf_counter()
    done = catalogs.completed_chunks(tmp_path / "big.zarr", "big")
    assert len(done) == 1 and done <= {(0, 0), (0, 1)} and time.perf_counter() - t0 < 2.0
    assert catalogs.verify_sweep(tmp_path / "big.zarr", "big").ok


def test_chunks_are_planned_lazily(tmp_path):
    spec = SweepSpec(name="lazy", model="sdof", store=tmp_path / "l.zarr",
                     axes={"load": {"start": 0.05, "stop": 0.5, "num": 10_000},
                           "mesh_frequency": {"start": 0.3, "stop": 2.5, "num": 10_000}})
    tracemalloc.start()
    try:
        chunks = iter_chunks(spec)
        first = [next(chunks) for _ in range(5)]
        _, peak = tracemalloc.get_traced_memory()
    finally:
        tracemalloc.stop()
    assert peak < 2e6  # two axis arrays (160 kB) and five chunks, nothing of the grid's size
    assert [c.index for c in first] == [(0, j) for j in range(5)]
    np.testing.assert_array_equal(first[4].values[1], spec.axes[1].array[64:80])
    skip = np.zeros(spec.chunk_grid, dtype=bool)
    skip[0, :3] = True
    assert next(iter_chunks(spec, skip=skip)).index == (0, 3)
    small = SweepSpec(name="s", model="sdof", store=tmp_path / "s.zarr",
                      axes={"load": [0.1, 0.2, 0.3], "mesh_frequency": [1.0, 1.5]}, chunks=(2, 1))
    assert [c.index for c in plan_chunks(small)] == [c.index for c in iter_chunks(small)] == [
        (0, 0), (0, 1), (1, 0), (1, 1)]


AXES = "[sweep]\nname = \"big\"\nmodel = \"{model}\"\n{extra}\n[sweep.axes]\n{axes}\n"
LIMITS = [
    ("the issue's 8 x 1e8 grid", "gear6dof",
     "support_stiffness = { start = 1e8, stop = 1e10, num = 8 }\n"
     "mesh_frequency = { start = 0.3, stop = 2.5, num = 100000000 }", "",
     rf"mesh_frequency: num=100000000 is more than the limit of {MAX_AXIS_POINTS} points per "
     r"axis"),
    ("too many points", "sdof", "load = { start = 0.1, stop = 1, num = 100000 }\n"
     "mesh_frequency = { start = 0.3, stop = 2.5, num = 2000 }", "",
     r"100000 x 2000 = 2e\+08 points is more than the limit of 1e\+08 points per sweep"),
    ("too many chunks", "sdof", "load = { start = 0.1, stop = 1, num = 10000 }\n"
     "mesh_frequency = { start = 0.3, stop = 2.5, num = 10000 }",
     "[sweep.chunks]\nload = 1\nmesh_frequency = 1",
     rf"10000 x 10000 = 100000000 chunks, more than the limit of {MAX_CHUNKS} chunks"),
    ("too many bytes", "gear6dof", "support_stiffness = { start = 1e8, stop = 1e10, num = 10000 }\n"
     "mesh_frequency = { start = 0.3, stop = 2.5, num = 10000 }",
     "[sweep.integration]\nsample_periods = 4096",
     r"would store 3\.31 TB uncompressed \(100000000 points x 33072 bytes\), more than the limit "
     r"of 1\.1 TB"),
]


@pytest.mark.parametrize("what, model, axes, extra, match", LIMITS, ids=[x[0] for x in LIMITS])
def test_grids_beyond_the_limits_are_refused_at_once(what, model, axes, extra, match, tmp_path,
                                                     monkeypatch, capsys):
    import re

    monkeypatch.chdir(tmp_path)
    text = AXES.format(model=model, axes=axes, extra="")
    if extra:
        text += extra + "\n"
    (tmp_path / "big.toml").write_text(text)
    t0 = time.perf_counter()
    rc = main(["submit", "big.toml", "--no-progress"])
    seconds = time.perf_counter() - t0
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("gearatlas: error: ") and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert seconds < 5.0
    assert sorted(os.listdir(tmp_path)) == ["big.toml"]  # nothing written


def test_the_largest_allowed_grid_validates(tmp_path):
    spec = parse_spec(AXES.format(model="sdof", extra="", axes=(
        f"load = {{ start = 0.1, stop = 1, num = {MAX_GRID_POINTS // MAX_AXIS_POINTS} }}\n"
        f"mesh_frequency = {{ start = 0.3, stop = 2.5, num = {MAX_AXIS_POINTS} }}")),
        store=tmp_path / "x.zarr")
    assert spec.size == MAX_GRID_POINTS
    assert not os.path.exists(tmp_path / "x.zarr")
