"""Faults in a loop (issue 13): one sweep on an external `dask scheduler` / `dask worker` cluster
(127.0.0.1 only) interrupted by 12 SIGKILLs at seeded random moments, 6 of the client (then
rerun) and 6 of a worker (then restarted). The final store equals a clean run value for value,
every chunk is computed, no chunk is computed again once stored, and the recomputations are no
more than the faults explain (at most the chunks in flight per fault)."""

from __future__ import annotations

import json
import os
import random
import signal
import subprocess
import sys
import time

import numpy as np
import pytest
import sweep_grid
from distributed import Client
from sweep_grid import FREQS, LOADS, assert_equal_values, grid_spec

import catalogs

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
HERE = os.path.dirname(os.path.abspath(__file__))
# ~90 ms a point (most of it transient), so a kill often lands while chunks are computing
SOAK = dict(steps_per_period=16, transient_periods=150_000, sample_periods=64, max_period=8,
            spectrum_samples_per_period=16, adaptive_transient=False, converge=False)
CHUNKS = (1, 1)  # 128 chunks of one point
IN_FLIGHT = 2
FAULTS = ["client"] * 6 + ["worker"] * 6
SEED = 13


def _env(log) -> dict:
    return dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""),
                GEARATLAS_SOAK_LOG=str(log))


class Cluster:
    """An external scheduler and two single-thread workers without nannies, on loopback."""

    def __init__(self, tmp_path, env):
        self.env, self.tmp = env, tmp_path
        self.file = tmp_path / "scheduler.json"
        self.scheduler = subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_scheduler", "--host", "127.0.0.1",
             "--port", "0", "--no-dashboard", "--scheduler-file", str(self.file)],
            env=env, stdout=subprocess.DEVNULL, stderr=open(tmp_path / "scheduler.log", "w"))
        deadline = time.monotonic() + 60
        while not self.file.exists() or not self.file.read_text().strip():
            assert time.monotonic() < deadline and self.scheduler.poll() is None
            time.sleep(0.05)
        time.sleep(0.1)
        self.address = json.loads(self.file.read_text())["address"]
        assert self.address.startswith("tcp://127.0.0.1:")
        self.workers = [self.start_worker(i) for i in range(2)]

    def start_worker(self, i) -> subprocess.Popen:
        return subprocess.Popen(
            [sys.executable, "-m", "distributed.cli.dask_worker", self.address, "--nthreads",
             "1", "--no-nanny", "--host", "127.0.0.1", "--no-dashboard", "--preload",
             os.path.join(HERE, "soak_preload.py")],
            env=self.env, stdout=subprocess.DEVNULL,
            stderr=open(self.tmp / f"worker{i}.log", "a"))

    def wait_for_workers(self, n=2) -> None:
        with Client(self.address, timeout="30s") as client:
            client.wait_for_workers(n, timeout=60)

    def close(self) -> None:
        for p in [*self.workers, self.scheduler]:
            if p.poll() is None:
                p.kill()
            p.wait()


@pytest.fixture
def soak_cluster(tmp_path):
    log = tmp_path / "computations.log"
    c = Cluster(tmp_path, _env(log))
    c.log = log
    try:
        c.wait_for_workers()
        yield c
    finally:
        c.close()


def _submit(spec_path, store, cluster, n) -> subprocess.Popen:
    out = open(cluster.tmp / f"client{n}.out", "w")
    return subprocess.Popen(
        [sys.executable, "-m", "pipeline.cli", "submit", str(spec_path), "--store", str(store),
         "--scheduler", cluster.address, "--no-progress", "--max-in-flight", str(IN_FLIGHT)],
        env=cluster.env, stdout=out, stderr=subprocess.STDOUT)


def _computations(log) -> list[tuple[float, tuple[int, int]]]:
    out = []
    for line in open(log).read().splitlines():
        t, _, load, freq = line.split()
        i = int(np.argmin(np.abs(LOADS - float(load.split("=")[1]))))
        j = int(np.argmin(np.abs(FREQS - float(freq.split("=")[1]))))
        out.append((float(t), (i, j // CHUNKS[1])))
    return out


@pytest.mark.timeout(300)
def test_sweep_survives_repeated_kills_of_client_and_workers(soak_cluster, tmp_path):
    cluster = soak_cluster
    rng = random.Random(SEED)
    faults = list(FAULTS)
    rng.shuffle(faults)
    store, clean_store = tmp_path / "soak.zarr", tmp_path / "clean.zarr"
    spec = grid_spec(store, name="s", chunks=CHUNKS, settings=SOAK)
    spec_path = tmp_path / "spec.toml"
    spec_path.write_text(spec.to_toml())
    n_chunks = spec.chunk_grid[0] * spec.chunk_grid[1]

    # the clean run, on the same cluster (it also warms the workers' kernel)
    clean = _submit(spec_path, clean_store, cluster, "clean")
    assert clean.wait(timeout=120) == 0, (tmp_path / "clientclean.out").read_text()
    os.unlink(cluster.log)  # count the soak's computations only
    # the clean run's mean time between two stored chunks: the random moments are drawn on that
    # scale, so the faults come every few chunks however fast the kernel is on this machine
    marks = sorted(os.stat(os.path.join(dirpath, f)).st_mtime
                   for dirpath, _, files in os.walk(clean_store / "s" / "chunk_done" / "c")
                   for f in files)
    assert len(marks) == n_chunks
    interval = (marks[-1] - marks[0]) / (n_chunks - 1)

    stored_at: dict[tuple[int, int], float] = {}  # chunk -> mtime of its done marker, first seen

    def poll() -> int:
        try:
            done = catalogs.completed_chunks(store, "s")
        except Exception:  # not created yet
            return 0
        for i, j in done - set(stored_at):
            try:
                stored_at[(i, j)] = os.stat(os.path.join(store, "s", "chunk_done", "c", str(i),
                                                         str(j))).st_mtime
            except FileNotFoundError:
                pass
        return len(done)

    t0 = time.monotonic()
    client, n_clients, self_exits, at_fault = None, 0, [], []
    for kind in faults:
        if client is None or client.poll() is not None:
            if client is not None:  # exited by itself (e.g. a task lost too many workers)
                self_exits.append(client.returncode)
            n_clients += 1
            client = _submit(spec_path, store, cluster, n_clients)
        base, k = poll(), rng.randint(0, 2)
        deadline = time.monotonic() + 60
        while poll() < base + k and client.poll() is None and time.monotonic() < deadline:
            time.sleep(0.01)
        time.sleep(rng.uniform(0.0, 3.0) * interval)
        at_fault.append(poll())
        if kind == "client":
            client.send_signal(signal.SIGKILL)
            client.wait()
            client = None
        else:
            w = rng.randrange(2)
            cluster.workers[w].send_signal(signal.SIGKILL)
            cluster.workers[w].wait()
            cluster.workers[w] = cluster.start_worker(w)
    # run to the end (again if a client gives up after a task lost too many workers)
    for _ in range(3):
        if client is None or client.poll() is not None:
            if client is not None and client.returncode != 0:
                self_exits.append(client.returncode)
            n_clients += 1
            client = _submit(spec_path, store, cluster, n_clients)
        while client.poll() is None:
            poll()
            time.sleep(0.02)
        if client.returncode == 0:
            break
    poll()
    seconds = time.monotonic() - t0
    outputs = "".join((tmp_path / f"client{n}.out").read_text() for n in range(1, n_clients + 1))
    print(f"soak: {interval * 1e3:.0f} ms between stored chunks in the clean run; "
          f"{len(faults)} faults ({', '.join(faults)}), chunks stored at each fault "
          f"{at_fault}, {n_clients} clients, self exits {self_exits}, {seconds:.1f} s")

    assert client.returncode == 0, outputs[-3000:]
    assert max(at_fault) < n_chunks  # every fault interrupted an unfinished sweep
    assert "repaired" not in outputs  # a kill never left a damaged chunk to repair
    assert catalogs.verify_sweep(store, "s").ok
    assert_equal_values(sweep_grid.stored(store, "s"), sweep_grid.stored(clean_store, "s"))
    runs = _computations(cluster.log)
    per_chunk: dict[tuple[int, int], int] = {}
    for t, ij in runs:
        per_chunk[ij] = per_chunk.get(ij, 0) + 1
        assert t < stored_at[ij], f"chunk {ij} computed again after it was stored"
    assert set(per_chunk) == set(stored_at) and len(per_chunk) == n_chunks
    extra = len(runs) - n_chunks
    print(f"soak: {len(runs)} computations of {n_chunks} chunks ({extra} repeated)")
    assert extra <= IN_FLIGHT * (len(faults) + len(self_exits)), per_chunk
