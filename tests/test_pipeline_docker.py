"""docker-compose.yml and the Dockerfile (no Docker engine here: what can be tested is), the same
topology started with the `dask` CLI on loopback, and `gearatlas cluster`."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import json
import os
import re
import signal
import subprocess
import sys
import time
import tomllib

import numpy as np
import pytest
import xarray as xr
import yaml

import workers
from pipeline import SweepSpec, load_spec, run_sweep
from pipeline.cli import build_parser
from workers import Integration

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
TINY = dict(steps_per_period=32, transient_periods=50, sample_periods=32, max_period=8,
            spectrum_samples_per_period=16)
FIELDS = {f.name for f in dataclasses.fields(workers.ChunkResult)}


@pytest.fixture(scope="module")
def compose():
    with open(os.path.join(ROOT, "docker-compose.yml"), encoding="utf-8") as fh:
        return yaml.safe_load(fh)


def _spec(store) -> SweepSpec:
    return SweepSpec(name="topo", model="sdof", store=store,
                     axes={"load": [0.1, 0.2, 0.3], "mesh_frequency": np.linspace(0.5, 2.0, 10)},
                     integration=TINY, chunks=(2, 4))


def _check_against_kernel(store) -> None:
    g0, g1 = np.meshgrid([0.1, 0.2, 0.3], np.linspace(0.5, 2.0, 10), indexing="ij")
    want = workers.run_chunk("sdof", None, {"load": g0, "mesh_frequency": g1},
                             integration=Integration(**TINY)).variables()
    with xr.open_zarr(store, group="topo") as ds:
        for v in FIELDS:
            np.testing.assert_array_equal(ds[v].values, want[v], err_msg=v)


def test_compose_services_and_shared_volume(compose):
    services = compose["services"]
    assert set(services) == {"scheduler", "worker-1", "worker-2", "client"}
    images = {s["image"] for s in services.values()}
    assert len(images) == 1  # one image ...
    assert {s["build"] for s in services.values()} == {"."}  # ... from the one Dockerfile
    assert os.path.isfile(os.path.join(ROOT, "Dockerfile"))
    for s in services.values():
        assert "atlas:/data" in s["volumes"]
    assert "atlas" in compose["volumes"]
    # the dashboard, if published, only on the host's loopback
    for port in services["scheduler"].get("ports", []):
        assert str(port).startswith("127.0.0.1:")


def test_compose_runs_with_the_embedded_cluster_settings(compose):
    import dask

    from pipeline.run import CLUSTER_CONFIG

    for name, service in compose["services"].items():
        env = {k: str(v) for k, v in service["environment"].items()}
        assert len(env) == len(CLUSTER_CONFIG), name  # one variable per setting, no others
        got = dask.config.collect_env(env)  # how dask itself reads DASK_* variables
        for key, value in CLUSTER_CONFIG.items():
            if key.startswith("distributed.nanny.pre-spawn-environ."):
                # plain variables: dask lower-cases DASK_* names, and workers inherit these
                assert env[key.rsplit(".", 1)[1]] == str(value), (name, key)
            else:
                assert dask.config.get(key, config=got) == value, (name, key)


def test_compose_commands_are_the_real_clis(compose):
    import click
    from distributed.cli import dask_scheduler, dask_worker

    services = compose["services"]
    dask_subcommands = {e.name for e in importlib.metadata.entry_points(group="dask_cli")}
    # scheduler: `dask scheduler`
    cmd = services["scheduler"]["command"]
    assert cmd[:2] == ["dask", "scheduler"] and "scheduler" in dask_subcommands
    ctx = dask_scheduler.main.make_context("dask scheduler", list(cmd[2:]))
    assert ctx.params["port"] in (None, 8786)  # the workers' and client's address
    # workers: `dask worker tcp://scheduler:8786 --nthreads 1`
    for name in ("worker-1", "worker-2"):
        cmd = services[name]["command"]
        assert cmd[:2] == ["dask", "worker"] and "worker" in dask_subcommands
        ctx = dask_worker.main.make_context("dask worker", list(cmd[2:]))
        assert ctx.params["scheduler"] == "tcp://scheduler:8786"
        assert ctx.params["nthreads"] == 1
    with pytest.raises(click.UsageError):  # the parse above is a real one
        dask_worker.main.make_context("dask worker", ["--nthreads", "one"])
    # client: gearatlas submit examples/demo.toml --scheduler ... --store /data/atlas.zarr
    cmd = services["client"]["command"]
    assert cmd[0] == "gearatlas"
    scripts = tomllib.loads(open(os.path.join(ROOT, "pyproject.toml")).read())["project"]
    assert scripts["scripts"]["gearatlas"] == "pipeline.cli:main"
    args = build_parser().parse_args(cmd[1:])
    assert args.command == "submit" and args.func.__name__ == "_cmd_submit"
    assert args.scheduler == "tcp://scheduler:8786" and args.store == "/data/atlas.zarr"
    assert args.workers is None
    workdir = services["client"]["working_dir"]
    spec_file = os.path.join(ROOT, os.path.relpath(os.path.join(workdir, args.spec), "/app"))
    assert os.path.isfile(spec_file)
    load_spec(spec_file, store=os.path.join(ROOT, "build", "unused.zarr"))  # it validates


def test_dockerfile_builds_the_package_and_its_inputs():
    text = open(os.path.join(ROOT, "Dockerfile"), encoding="utf-8").read()
    assert re.search(r"^FROM python:3\.11-slim\s*$", text, re.M)
    assert re.search(r"^RUN pip install \.", text, re.M)
    pyproject = tomllib.loads(open(os.path.join(ROOT, "pyproject.toml")).read())
    copied = " ".join(re.findall(r"^COPY (.+)$", text, re.M))
    for pkg in pyproject["tool"]["setuptools"]["packages"]:
        assert re.search(rf"\b{pkg}\b", copied), pkg  # every package the build installs
    assert "pyproject.toml" in copied and pyproject["project"]["readme"] in copied
    assert "examples" in copied  # the client's spec


def _stop(proc: subprocess.Popen) -> None:
    if proc.poll() is None:
        proc.terminate()
        try:
            proc.wait(timeout=15)
        except subprocess.TimeoutExpired:
            proc.kill()
            proc.wait()


def test_same_topology_with_the_dask_cli_on_loopback(tmp_path):
    """One `dask scheduler` and two `dask worker --nthreads 1` processes, then a sweep."""
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    sched_file = tmp_path / "scheduler.json"
    log = open(tmp_path / "cluster.log", "w")
    procs = [subprocess.Popen(
        ["dask", "scheduler", "--host", "127.0.0.1", "--port", "0", "--dashboard-address",
         "127.0.0.1:0", "--scheduler-file", str(sched_file)],
        stdout=log, stderr=subprocess.STDOUT, env=env, cwd=tmp_path)]
    try:
        deadline = time.monotonic() + 60
        while not sched_file.exists() or not sched_file.read_text().strip():
            assert time.monotonic() < deadline and procs[0].poll() is None
            time.sleep(0.1)
        address = json.loads(sched_file.read_text())["address"]
        assert address.startswith("tcp://127.0.0.1:")
        for _ in range(2):
            procs.append(subprocess.Popen(
                ["dask", "worker", address, "--nthreads", "1", "--host", "127.0.0.1",
                 "--dashboard-address", "127.0.0.1:0"],
                stdout=log, stderr=subprocess.STDOUT, env=env, cwd=tmp_path))
        from distributed import Client

        with Client(address) as client:
            client.wait_for_workers(2, timeout=60)
            assert sorted(client.nthreads().values()) == [1, 1]
            assert all(a.startswith("tcp://127.0.0.1:") for a in client.nthreads())
        summary = run_sweep(_spec(tmp_path / "t.zarr"), scheduler=address, progress=False,
                            report=False)
        assert summary.complete and summary.chunks_submitted == 6
        assert summary.scheduler == address
    finally:
        for p in reversed(procs):
            _stop(p)
        log.close()
    _check_against_kernel(tmp_path / "t.zarr")


def test_gearatlas_cluster_command(tmp_path):
    env = dict(os.environ, PYTHONPATH=ROOT + os.pathsep + os.environ.get("PYTHONPATH", ""))
    proc = subprocess.Popen([sys.executable, "-m", "pipeline.cli", "cluster", "--workers", "2",
                             "--port", "0"], stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            text=True, env=env, cwd=tmp_path)
    try:
        address = None
        deadline = time.monotonic() + 60
        lines = []
        while address is None:
            assert time.monotonic() < deadline and proc.poll() is None, lines
            line = proc.stdout.readline()
            lines.append(line)
            if line.startswith("scheduler: "):
                address = line.split()[1]
        assert address.startswith("tcp://127.0.0.1:")
        summary = run_sweep(_spec(tmp_path / "c.zarr"), scheduler=address, progress=False,
                            report=False)
        assert summary.complete
        proc.send_signal(signal.SIGINT)  # Ctrl-C
        out, _ = proc.communicate(timeout=30)
    finally:
        _stop(proc)
    assert proc.returncode == 0
    assert "cluster stopped" in out
    _check_against_kernel(tmp_path / "c.zarr")
