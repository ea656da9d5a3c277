"""Faults and bad input (issue 5): killed workers and clients, concurrent submissions, points that
blow up, a table of bad specs and --set values, and the embedded cluster's loopback binding."""

from __future__ import annotations

import math
import os
import signal
import subprocess
import sys
import time

import numpy as np
import psutil
import pytest
import sweep_grid
import xarray as xr
from distributed import Client, LocalCluster
from sweep_grid import FIELDS, TINY, assert_equal_values, grid_spec, kernel_reference

import catalogs
import workers
from pipeline import SweepSpec, plan_chunks, run_sweep
from pipeline.cli import main
from pipeline.run import local_cluster

# Heavier than the other tests' settings so that a chunk takes long enough (~20-70 ms) for a
# kill to land while work is in flight; still ~0.6 s of kernel time for the whole grid. The
# transient is fixed (no adaptive stop, one window) so that every chunk takes that long.
SLOW = dict(steps_per_period=64, transient_periods=1000, sample_periods=64, max_period=8,
            spectrum_samples_per_period=16, adaptive_transient=False, converge=False)
ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))


@pytest.fixture(scope="module")
def reference():
    return kernel_reference(SLOW)


def make_spec(store, *, chunks=(1, 4), settings=SLOW, name="f", **kw) -> SweepSpec:
    return grid_spec(store, name=name, chunks=chunks, settings=settings, **kw)


def stored(store, name="f") -> dict[str, np.ndarray]:
    return sweep_grid.stored(store, name)


def submit_process(spec_path, store, scheduler, *extra) -> subprocess.Popen:
    """`gearatlas submit` in its own process (the console script's module)."""
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    return subprocess.Popen(
        [sys.executable, "-m", "pipeline.cli", "submit", str(spec_path), "--store", str(store),
         "--scheduler", scheduler, "--no-progress", *extra],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env)


def wait_for_chunks(store, name, n, proc, timeout=60.0) -> set:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        assert proc.poll() is None, proc.communicate()
        try:
            done = catalogs.completed_chunks(store, name)
        except Exception:  # the sweep may not be created yet
            done = set()
        if len(done) >= n:
            return done
        time.sleep(0.005)
    raise AssertionError(f"fewer than {n} chunks after {timeout} s")


def test_worker_killed_mid_sweep_loses_nothing(cluster, tmp_path):
    # chunks must take longer than a chunk's store write (~0.1 s), or every chunk in flight has
    # finished by the time a write returns and there is nothing left to kill: ~0.3 s a chunk
    heavy = dict(SLOW, transient_periods=20000)
    reference = kernel_reference(heavy)
    store = tmp_path / "w.zarr"
    spec = make_spec(store, chunks=(2, 8), settings=heavy)  # 8 chunks of 16 points
    killed = []
    with Client(cluster.scheduler_address) as client:
        pids = client.run(os.getpid)

        def kill_a_busy_worker(chunk, summary):
            # kill a worker that holds a chunk (if none does, try again after the next write)
            busy = {w: keys for w, keys in client.processing().items() if keys}
            if busy and not killed:
                addr, keys = next(iter(busy.items()))
                os.kill(pids[addr], signal.SIGKILL)
                killed.append((addr, list(keys)))

        # four in flight on two workers: when a chunk is written, both workers still hold one
        # (with two in flight the workers ran in lockstep and both could be idle at a write)
        summary = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False,
                            report=False, max_in_flight=4, _after_write=kill_a_busy_worker)
        assert len(killed) == 1 and killed[0][1]  # a worker died while it held a chunk
        assert not psutil.pid_exists(pids[killed[0][0]]) or \
            psutil.Process(pids[killed[0][0]]).status() == psutil.STATUS_ZOMBIE
        client.wait_for_workers(2, timeout=60)  # the nanny restarts it for the next tests
    assert summary.complete and summary.chunks_written == 8
    assert catalogs.completed_chunks(store, "f") == {c.index for c in plan_chunks(spec)}
    assert_equal_values(stored(store), reference)


def test_client_killed_then_rerun_computes_only_missing(cluster, reference, tmp_path, capsys):
    store = tmp_path / "c.zarr"
    spec = make_spec(store)  # 8 x 4 = 32 chunks
    path = tmp_path / "spec.toml"
    path.write_text(spec.to_toml())
    proc = submit_process(path, store, cluster.scheduler_address, "--max-in-flight", "1")
    try:
        wait_for_chunks(store, "f", 3, proc)
    finally:
        proc.kill()  # SIGKILL: no cleanup at all, the lock file stays behind
        proc.communicate()
    assert proc.returncode == -signal.SIGKILL
    done = catalogs.completed_chunks(store, "f")
    assert 3 <= len(done) < 32
    assert os.path.exists(f"{store}.f.lock")  # stale: its pid is dead, the rerun takes it over
    # the same command again
    capsys.readouterr()
    assert main(["submit", str(path), "--store", str(store), "--scheduler",
                 cluster.scheduler_address, "--no-progress"]) == 0
    out = capsys.readouterr().out
    assert f"computed {32 - len(done)} chunks ({(32 - len(done)) * 4} points)" in out
    assert_equal_values(stored(store), reference)
    assert not os.path.exists(f"{store}.f.lock")


def test_ctrl_c_keeps_stored_chunks_releases_lock_and_resumes(cluster, reference, tmp_path):
    store = tmp_path / "i.zarr"
    spec = make_spec(store)
    path = tmp_path / "spec.toml"
    path.write_text(spec.to_toml())
    proc = submit_process(path, store, cluster.scheduler_address, "--max-in-flight", "1")
    try:
        wait_for_chunks(store, "f", 2, proc)
        proc.send_signal(signal.SIGINT)
        _, err = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.communicate()
    assert proc.returncode == 130
    assert f"gearatlas: interrupted; the chunks already stored in {store} are kept" in err
    assert not os.path.exists(f"{store}.f.lock")  # released on the way out
    done = catalogs.completed_chunks(store, "f")
    assert 2 <= len(done) < 32
    rerun = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert rerun.chunks_submitted == 32 - len(done)
    assert_equal_values(stored(store), reference)


def test_two_submissions_at_once_one_refuses(cluster, reference, tmp_path, capsys):
    store = tmp_path / "two.zarr"
    spec = make_spec(store)
    path = tmp_path / "spec.toml"
    path.write_text(spec.to_toml())
    first = submit_process(path, store, cluster.scheduler_address, "--max-in-flight", "1")
    try:
        wait_for_chunks(store, "f", 1, first)
        capsys.readouterr()
        rc = main(["submit", str(path), "--store", str(store), "--scheduler",
                   cluster.scheduler_address, "--no-progress"])
        err = capsys.readouterr().err
        assert first.poll() is None  # the first one was still running when the second came
        out, first_err = first.communicate(timeout=120)
    finally:
        if first.poll() is None:
            first.kill()
            first.communicate()
    assert rc == 2 and err.count("\n") == 1
    assert err.startswith(f"gearatlas: error: sweep 'f' in {str(store)!r} is being written by "
                          f"pid {first.pid}")
    assert first.returncode == 0, first_err
    assert "computed 32 chunks" in out
    assert_equal_values(stored(store), reference)  # no chunk corrupted or lost


def _mathieu_multiplier(omega: float, kappa: float, zeta: float) -> float:
    """Largest Floquet multiplier of x'' + 2 zeta x' + (1 + kappa cos(omega t)) x = 0."""
    from scipy.integrate import solve_ivp

    period = 2 * math.pi / omega
    cols = []
    for y0 in ([1.0, 0.0], [0.0, 1.0]):
        sol = solve_ivp(lambda t, y: [y[1], -2 * zeta * y[1] - (1 + kappa * math.cos(omega * t))
                                      * y[0]], (0.0, period), y0, rtol=1e-11, atol=1e-13)
        cols.append(sol.y[:, -1])
    return float(max(abs(np.linalg.eigvals(np.array(cols).T))))


def test_blowup_points_are_unbounded_and_neighbours_unaffected(cluster, tmp_path):
    # Strong stiffness modulation near the principal parametric resonance (mesh_frequency ~ 2):
    # outside the backlash the sdof model is a damped Mathieu equation, which grows without
    # bound where its Floquet multiplier exceeds 1.
    fixed = {"stiffness_harmonics": [0.9], "mesh_damping": 0.03}
    freqs = np.linspace(1.5, 2.5, 21)
    spec = SweepSpec(name="u", model="sdof", store=tmp_path / "u.zarr", params=fixed,
                     axes={"load": [0.1, 0.2], "mesh_frequency": freqs.tolist()},
                     integration=TINY, chunks=(1, 4))
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    with xr.open_zarr(tmp_path / "u.zarr", group="u") as ds:
        regime, status = ds["regime"].values, ds["status"].values
        full = {v: ds[v].values for v in ds.data_vars if v in FIELDS}
    unbounded = regime == workers.REGIMES.index("unbounded")
    assert unbounded.sum() >= 3
    assert (status[unbounded] == [k for k, v in workers.STATUS.items()
                                  if v == "bound_exceeded"][0]).all()
    for _, j in np.argwhere(unbounded):  # a necessary condition for growth, checked independently
        assert _mathieu_multiplier(freqs[j], 0.9, 0.03) > 1.0, freqs[j]
    assert (regime >= 0).all()  # every point computed, nothing crashed
    keep = ~unbounded.any(axis=0)
    assert keep.sum() >= 5 and (~keep).sum() >= 3
    # the neighbours alone (same chunking, no blow-up among them) give the same values
    alone = SweepSpec(name="u", model="sdof", store=tmp_path / "n.zarr", params=fixed,
                      axes={"load": [0.1, 0.2], "mesh_frequency": freqs[keep].tolist()},
                      integration=TINY, chunks=(1, 4))
    run_sweep(alone, scheduler=cluster.scheduler_address, progress=False, report=False)
    with xr.open_zarr(tmp_path / "n.zarr", group="u") as ds:
        for v in FIELDS:
            np.testing.assert_array_equal(ds[v].values, full[v][:, keep], err_msg=v)
    assert np.isfinite(full["dte_rms"][:, keep]).all()


GOOD = """\
[sweep]
name = "bad"
model = "sdof"
store = "atlas.zarr"

[sweep.axes]
load = { start = 0.05, stop = 0.5, num = 4 }
mesh_frequency = { start = 0.3, stop = 2.5, num = 6 }

[sweep.params]
mesh_damping = 0.03

[sweep.integration]
steps_per_period = 32
transient_periods = 50
sample_periods = 32
max_period = 8
spectrum_samples_per_period = 16

[sweep.chunks]
load = 2
mesh_frequency = 3
"""

BAD_SPECS = [
    # (what, edit of GOOD, message regex)
    ("unknown parameter", ("mesh_damping = 0.03", "mesh_dampin = 0.03"),
     r"unknown parameter 'mesh_dampin'; the parameters of model 'sdof' are"),
    ("unknown axis parameter", ("load = {", "lod = {"), r"unknown parameter 'lod'"),
    ("negative value", ("mesh_damping = 0.03", "mesh_damping = -0.03"),
     r"mesh_damping=-0.03 must not be negative"),
    ("NaN value", ("mesh_damping = 0.03", "mesh_damping = nan"),
     r"mesh_damping=nan must be finite"),
    ("negative axis value", ("start = 0.3", "start = -0.3"),
     r"mesh_frequency: value -0.3 is invalid: mesh_frequency=-0.3 must be positive"),
    ("NaN axis value", ("load = { start = 0.05, stop = 0.5, num = 4 }", "load = [0.1, nan]"),
     r"axis 'load': value nan is not a finite number"),
    ("empty axis", ("num = 4", "num = 0"), r"load: num=0 makes an empty axis"),
    ("empty values", ("load = { start = 0.05, stop = 0.5, num = 4 }", "load = { values = [] }"),
     r"axis 'load' is empty"),
    ("num < 1", ("num = 4", "num = -2"), r"num=-2 must be >= 1"),
    ("log spacing through zero", ("start = 0.05, stop = 0.5, num = 4",
                                  'start = 0.0, stop = 0.5, num = 4, spacing = "log"'),
     r"log spacing needs positive bounds, got start=0.0"),
    ("chunk larger than the grid", ("load = 2", "load = 5"),
     r"\[sweep.chunks\] load=5 is larger than the axis \(4 points\); use at most 4"),
    ("chunk < 1", ("mesh_frequency = 3\n", "mesh_frequency = 0\n"),
     r"mesh_frequency=0 must be >= 1"),
    ("unknown chunk key", ("load = 2", "lode = 2"), r"\[sweep.chunks\]: unknown key 'lode'"),
    ("unknown model", ('model = "sdof"', 'model = "sdof7"'), r"model='sdof7' is not a model"),
    ("parameter of another model", ("mesh_damping = 0.03", "support_stiffness = 1e9"),
     r"parameter 'support_stiffness' does not belong to model 'sdof'"),
    ("fixed and swept", ("mesh_damping = 0.03", "load = 0.1"),
     r"'load' is both fixed in \[sweep.params\] \(0.1\) and swept"),
    ("duplicated key", ("mesh_damping = 0.03", "mesh_damping = 0.03\nmesh_damping = 0.04"),
     r"malformed TOML: Cannot overwrite a value \(at line 12"),
    ("malformed TOML", ("[sweep.params]", "[sweep.params"), r"malformed TOML: .*line 1[0-9]"),
    ("unknown top-level table", ("[sweep]\n", "[sweeps]\n"), r"unknown key 'sweeps'"),
    ("unknown sweep key", ('store = "atlas.zarr"', 'stor = "atlas.zarr"'),
     r"\[sweep\]: unknown key 'stor'"),
    ("unknown axis key", ("num = 6 }", "num = 6, step = 2 }"),
     r"\[sweep.axes\] mesh_frequency: unknown key 'step'"),
    ("unknown integration setting", ("max_period = 8", "max_periods = 8"),
     r"unknown setting 'max_periods'"),
    ("bad integration value", ("transient_periods = 50", "transient_periods = -5"),
     r"transient_periods=-5 must be an integer >= 0"),
    ("bad sweep name", ('name = "bad"', 'name = "../bad"'), r"name='../bad' is not a valid sweep"),
    ("bad initial policy", ('store = "atlas.zarr"', 'store = "atlas.zarr"\ninitial = "warm"'),
     r"initial='warm' is not an initial-state policy"),
    ("continuation with partial rows", ('store = "atlas.zarr"',
                                        'store = "atlas.zarr"\ninitial = "continuation"'),
     r"mesh_frequency=3: with initial = 'continuation' each chunk must hold whole"),
    ("one axis only", ("mesh_frequency = { start = 0.3, stop = 2.5, num = 6 }\n", ""),
     r"\[sweep.axes\] has 1 axes \(load\); a sweep needs exactly two"),
    ("unwritable store path", ('store = "atlas.zarr"', 'store = "afile/atlas.zarr"'),
     r"store='afile/atlas.zarr' is not writable"),
    ("store is a file", ('store = "atlas.zarr"', 'store = "afile"'),
     r"store='afile' exists and is not a directory"),
]


def _snapshot(root) -> dict:
    out = {}
    for d, _, files in os.walk(root):
        for f in files:
            st = os.stat(os.path.join(d, f))
            out[os.path.relpath(os.path.join(d, f), root)] = (st.st_size, st.st_mtime_ns)
    return out


@pytest.fixture(scope="module")
def existing_store(tmp_path_factory, cluster):
    """A directory holding a finished sweep 'bad' (from GOOD) and a regular file 'afile'."""
    from pipeline import parse_spec

    root = tmp_path_factory.mktemp("bad")
    (root / "afile").write_text("not a directory\n")
    run_sweep(parse_spec(GOOD, store=root / "atlas.zarr"), scheduler=cluster.scheduler_address,
              progress=False, report=False)
    return root


@pytest.mark.parametrize("what, edit, match", BAD_SPECS, ids=[b[0] for b in BAD_SPECS])
def test_bad_spec_one_line_exit_2_store_untouched(what, edit, match, existing_store,
                                                  monkeypatch, capsys):
    import re

    old, new = edit
    assert old in GOOD, what
    monkeypatch.chdir(existing_store)
    spec_path = existing_store.parent / f"{existing_store.name}-spec.toml"
    spec_path.write_text(GOOD.replace(old, new, 1))
    before = _snapshot(existing_store)
    capsys.readouterr()
    rc = main(["submit", str(spec_path), "--no-progress"])
    err = capsys.readouterr().err
    assert rc == 2, (what, err)
    assert err.startswith("gearatlas: error: ") and err.count("\n") == 1, err
    assert re.search(match, err), (what, err)
    assert _snapshot(existing_store) == before, what


def test_bad_store_override_and_missing_spec(existing_store, capsys):
    spec_path = existing_store.parent / "good.toml"
    spec_path.write_text(GOOD)
    before = _snapshot(existing_store)
    for argv, match in [
        (["submit", str(spec_path), "--store", str(existing_store / "afile" / "x.zarr")],
         r"is not writable"),
        (["submit", str(existing_store / "nope.toml")], r"spec file .*nope.toml' does not exist"),
        (["submit", str(spec_path), "--workers", "0"], r"--workers 0 must be a positive integer"),
        (["status", str(existing_store / "afile")], r"is a file, not a zarr store"),
        (["status", str(existing_store / "atlas.zarr"), "--sweep", "nope"],
         r"sweep 'nope' is not in"),
    ]:
        capsys.readouterr()
        assert main(argv + ["--no-progress"] if argv[0] == "submit" else argv) == 2, argv
        err = capsys.readouterr().err
        assert err.startswith("gearatlas: error: ") and err.count("\n") == 1, err
        import re
        assert re.search(match, err), err
    assert _snapshot(existing_store) == before


BAD_SETS = [
    ("unknown parameter", "mesh_dampin=0.1", r"unknown parameter 'mesh_dampin'"),
    ("negative value", "mesh_damping=-0.1", r"mesh_damping='-0.1' must not be negative"),
    ("NaN value", "load=nan", r"load='nan' must be finite"),
    ("zero frequency", "mesh_frequency=0", r"mesh_frequency='0' must be positive"),
    ("not a number", "load=heavy", r"load='heavy' is not a number"),
    ("bad integration setting", "steps_per_period=33", r"steps_per_period=33 must be even"),
    ("not NAME=VALUE", "load", r"--set 'load' is not NAME=VALUE"),
    ("too large harmonics", "stiffness_harmonics=0.7,0.5", r"sum of \|kappa_j\| must stay below 1"),
]


@pytest.mark.parametrize("what, item, match", BAD_SETS, ids=[b[0] for b in BAD_SETS])
def test_bad_set_values_one_line_exit_2(what, item, match, tmp_path, monkeypatch, capsys):
    import re

    monkeypatch.chdir(tmp_path)
    rc = main(["point", "--model", "sdof", "--set", item])
    err = capsys.readouterr().err
    assert rc == 2 and err.startswith("gearatlas: error: ") and err.count("\n") == 1, err
    assert re.search(match, err), err
    assert os.listdir(tmp_path) == []


def _listening(procs) -> list[tuple[int, str, int]]:
    out = []
    for p in procs:
        try:
            conns = p.net_connections(kind="inet")
        except psutil.NoSuchProcess:
            continue
        out += [(p.pid, c.laddr.ip, c.laddr.port) for c in conns if c.status == psutil.CONN_LISTEN]
    return out


def test_embedded_cluster_listens_only_on_loopback(tmp_path):
    from urllib.parse import urlparse

    with local_cluster(2) as cluster, Client(cluster) as client:
        assert cluster.scheduler_address.startswith("tcp://127.0.0.1:")
        assert urlparse(cluster.dashboard_link).hostname == "127.0.0.1"
        info = client.scheduler_info()
        assert all(a.startswith("tcp://127.0.0.1:") for a in info["workers"])
        assert all(w["nanny"].startswith("tcp://127.0.0.1:") for w in info["workers"].values())
        assert set(client.nthreads().values()) == {1}
        # the quiet settings reached the scheduler and every worker: no statistical profiler
        assert not any(client.run(lambda dask_worker: "profile" in
                                  dask_worker.periodic_callbacks).values())
        assert client.run_on_scheduler(lambda dask_scheduler: dask_scheduler._tick_interval) \
            == 0.5
        assert set(client.run(os.environ.get, "MALLOC_MMAP_THRESHOLD_").values()) == {
            str(32 * 1024 * 1024)}
        pids = set(client.run(os.getpid).values())
        me = psutil.Process()
        listening = _listening([me, *me.children(recursive=True)])
        ports = {port for _, _, port in listening}
        assert urlparse(cluster.dashboard_link).port in ports  # the HTTP/dashboard server
        assert pids <= {pid for pid, _, _ in listening}  # the worker processes are included
        assert all(ip == "127.0.0.1" for _, ip, _ in listening), listening
    # and during a real embedded run_sweep: every socket of this process tree listens on loopback
    seen = []

    def inspect(chunk, summary):
        me = psutil.Process()
        seen.extend(_listening([me, *me.children(recursive=True)]))

    spec = make_spec(tmp_path / "l.zarr", settings=TINY, chunks=(8, 8))
    run_sweep(spec, progress=False, report=False, _after_write=inspect)
    assert len({pid for pid, _, _ in seen}) >= 3  # this process and two workers
    assert all(ip == "127.0.0.1" for _, ip, _ in seen), seen


def test_in_flight_chunks_are_bounded(cluster, tmp_path):
    spec = make_spec(tmp_path / "b.zarr", settings=TINY, chunks=(2, 4))  # 16 chunks
    seen = []

    def count_scheduler_tasks(chunk, summary):
        for _ in range(10):
            try:
                keys = list(cluster.scheduler.tasks)
                break
            except RuntimeError:  # changed during iteration (the scheduler runs in a thread)
                continue
        seen.append(sum(str(k).startswith(f"gearatlas-{spec.name}-") for k in keys))

    summary = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False,
                        max_in_flight=3, _after_write=count_scheduler_tasks)
    assert summary.chunks_written == 16 and len(seen) == 16
    assert max(seen) <= 3 and max(seen) >= 2  # bounded, and more than one at a time


_calls: dict = {}


def _flaky_run_chunk(model, params, varying, **kw):
    """Fails for every chunk that holds load = 0.5 (the last row), counting its attempts."""
    if np.any(varying["load"] == 0.5):
        _calls["bad"] = _calls.get("bad", 0) + 1
        raise RuntimeError("boom")
    return _real_run_chunk(model, params, varying, **kw)


_real_run_chunk = workers.run_chunk


def test_failing_chunk_is_retried_then_reported_and_rest_kept(tmp_path, monkeypatch):
    # an in-process cluster, so that the test's stand-in for the kernel is what the tasks run
    spec = make_spec(tmp_path / "x.zarr", settings=TINY, chunks=(4, 16))  # rows 0-3, 4-7
    monkeypatch.setattr(workers, "run_chunk", _flaky_run_chunk)
    _calls.clear()
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False,
                      dashboard_address="127.0.0.1:0") as local:
        with pytest.raises(RuntimeError, match=r"chunk \(1, 0\) of sweep 'f' failed after 3 "
                                               r"retries: RuntimeError: boom; the chunks already "
                                               r"stored are kept"):
            run_sweep(spec, scheduler=local.scheduler_address, progress=False, report=False,
                      max_in_flight=1)
        assert _calls["bad"] == 1 + 3  # the first attempt and three retries
        assert catalogs.completed_chunks(tmp_path / "x.zarr", "f") == {(0, 0)}
        monkeypatch.setattr(workers, "run_chunk", _real_run_chunk)
        rerun = run_sweep(spec, scheduler=local.scheduler_address, progress=False, report=False)
    assert rerun.chunks_before == 1 and rerun.chunks_submitted == 1 and rerun.complete
