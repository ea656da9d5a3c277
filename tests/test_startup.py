"""Fast start: the kernel compiles once per numba cache directory, and the command line
answers without importing what it does not use.

Each test runs fresh interpreters (``subprocess``), as a user's shell or a cluster does. The
compile count is taken from numba's own event API (``numba:compile`` events of
``_integrate_chunk``) and from numba's C-callback compiler (``CFunc._compile_uncached``, for
the kernel's callbacks ``_point`` and ``_redo``), recorded in every process of the run, the
compile helper included, by a ``sitecustomize`` module.
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import workers
from workers._compile import COMPILE_MESSAGE, usable_cpus

ROOT = Path(__file__).resolve().parents[1]
HEAVY = ("numba", "matplotlib", "scipy", "dask", "distributed")

SITECUSTOMIZE = """
import os
from numba.core import ccallback, event

def _log(name):
    with open(os.environ["GEARATLAS_TEST_COMPILE_LOG"], "a") as fh:
        fh.write(f"{name} {os.getpid()}\\n")

class _Count(event.Listener):
    def on_start(self, ev):
        pass

    def on_end(self, ev):
        disp = ev.data.get("dispatcher")
        if getattr(getattr(disp, "py_func", None), "__name__", "") == "_integrate_chunk":
            _log("_integrate_chunk")

event.register("numba:compile", _Count())
_uncached = ccallback.CFunc._compile_uncached

def _compile_uncached(self):
    _log(self.__name__)
    return _uncached(self)

ccallback.CFunc._compile_uncached = _compile_uncached
"""
#: the kernel's three compiles
UNITS = ["_integrate_chunk", "_point", "_redo"]

SPEC = """
[sweep]
name = "once"
model = "sdof"
store = "{store}"

[sweep.axes]
load = {{ start = 0.05, stop = 0.2, num = 4 }}
mesh_frequency = {{ start = 0.5, stop = 1.5, num = 4 }}

[sweep.integration]
steps_per_period = 32
transient_periods = 40
sample_periods = 32
max_period = 8
converge = false

[sweep.chunks]
load = 1
mesh_frequency = 4
"""


def _env(tmp_path: Path, cache: Path, log: Path) -> dict:
    site = tmp_path / "site"
    site.mkdir(exist_ok=True)
    (site / "sitecustomize.py").write_text(SITECUSTOMIZE)
    env = dict(os.environ, NUMBA_CACHE_DIR=str(cache), GEARATLAS_TEST_COMPILE_LOG=str(log),
               PYTHONPATH=os.pathsep.join([str(site), str(ROOT)]))
    return env


def _compiles(log: Path) -> dict[str, list[str]]:
    """The processes (pids) that compiled each of the kernel's compiles."""
    out: dict[str, list[str]] = {}
    for line in (log.read_text().splitlines() if log.exists() else []):
        name, pid = line.split()
        out.setdefault(name, []).append(pid)
    return out


def _once_each(log: Path) -> None:
    """Each compiled exactly once, ``_point`` by the driver's process and ``_redo`` by a helper
    process (another pid) where this machine has a second CPU."""
    done = _compiles(log)
    assert sorted(done) == UNITS and all(len(done[u]) == 1 for u in UNITS), done
    assert done["_point"] == done["_integrate_chunk"], done
    if usable_cpus() >= 2:
        assert done["_redo"] != done["_integrate_chunk"], done


def test_embedded_cluster_of_two_workers_compiles_once(tmp_path):
    cache, log = tmp_path / "numba-cache", tmp_path / "compiles.log"
    spec = tmp_path / "once.toml"
    spec.write_text(SPEC.format(store=tmp_path / "a.zarr"))
    env = _env(tmp_path, cache, log)
    run = subprocess.run(
        [sys.executable, "-m", "pipeline.cli", "submit", str(spec), "--workers", "2"],
        env=env, capture_output=True, text=True, timeout=300, cwd=tmp_path)
    assert run.returncode == 0, run.stderr
    assert "computed 4 chunks (16 points)" in run.stdout
    # the progress line said why the first chunks took long
    assert COMPILE_MESSAGE in run.stderr
    # two workers started together, both ran chunks, one process compiled (with its helper)
    _once_each(log)
    assert list(cache.rglob("_kernel._integrate_chunk-*.nbi"))
    assert list(cache.rglob("_kernel._redo-*.nbi")) and list(cache.rglob("_kernel._point-*.nbi"))

    # the stored results are those of the kernel called here (with its own cache)
    import catalogs

    ds = catalogs.open_sweep(tmp_path / "a.zarr", "once")
    ref = workers.run_chunk("sdof", {}, {"load": ds["load"].values[:, None],
                                         "mesh_frequency": ds["mesh_frequency"].values[None]},
                            integration=workers.Integration(steps_per_period=32,
                                                            transient_periods=40,
                                                            sample_periods=32, max_period=8,
                                                            converge=False))
    np.testing.assert_array_equal(ds["regime"].values, ref.regime)
    np.testing.assert_array_equal(ds["final_state"].values, ref.final_state)

    # a later process with the same cache loads it: `gearatlas warmup` says so, no compile
    warm = subprocess.run([sys.executable, "-m", "pipeline.cli", "warmup"], env=env,
                          capture_output=True, text=True, timeout=120)
    assert warm.returncode == 0, warm.stderr
    assert "already compiled" in warm.stdout and str(cache) in warm.stdout
    _once_each(log)


def test_processes_sharing_a_cache_wait_for_one_compile(tmp_path):
    """What `dask worker --nworkers N` does with a shared NUMBA_CACHE_DIR: N fresh processes
    whose first chunk starts at the same moment."""
    cache, log = tmp_path / "numba-cache", tmp_path / "compiles.log"
    env = _env(tmp_path, cache, log)
    code = textwrap.dedent("""
        import numpy as np
        from workers import Integration, run_chunk
        r = run_chunk("sdof", None, {"mesh_frequency": np.array([0.5, 0.9])},
                      integration=Integration(steps_per_period=16, transient_periods=10,
                                              sample_periods=16, max_period=4,
                                              converge=False))
        print(r.regime.tolist())
    """)
    procs = [subprocess.Popen([sys.executable, "-c", code], env=env, stdout=subprocess.PIPE,
                              stderr=subprocess.PIPE, text=True) for _ in range(3)]
    outs = [p.communicate(timeout=300) for p in procs]
    assert all(p.returncode == 0 for p in procs), [o[1][-2000:] for o in outs]
    assert len({o[0] for o in outs}) == 1  # the same answer from each
    _once_each(log)


@pytest.mark.parametrize("without_helper", [
    "workers._compile.usable_cpus = lambda: 1",  # one CPU: no helper is started
    "workers._compile.HELPER_CODE = 'raise SystemExit(3)'",  # a helper that fails
])
def test_without_a_working_helper_the_process_compiles_everything(tmp_path, without_helper):
    cache, log = tmp_path / "numba-cache", tmp_path / "compiles.log"
    env = _env(tmp_path, cache, log)
    code = textwrap.dedent(f"""
        import json
        import numpy as np
        import workers._compile
        {without_helper}
        from workers import Integration, run_chunk
        r = run_chunk("sdof", None, {{"mesh_frequency": np.array([0.5, 0.9])}},
                      integration=Integration(steps_per_period=16, transient_periods=10,
                                              sample_periods=16, max_period=4,
                                              converge=False))
        print(json.dumps(r.final_state.tolist()))
    """)
    run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True,
                         timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    done = _compiles(log)
    assert sorted(done) == UNITS and len({pid for u in UNITS for pid in done[u]}) == 1, done
    here = workers.run_chunk("sdof", None, {"mesh_frequency": np.array([0.5, 0.9])},
                             integration=workers.Integration(
                                 steps_per_period=16, transient_periods=10, sample_periods=16,
                                 max_period=4, converge=False))
    assert json.loads(run.stdout) == here.final_state.tolist()


def _imported(args: list[str], tmp_path: Path) -> tuple[subprocess.CompletedProcess, set]:
    code = textwrap.dedent(f"""
        import sys
        from pipeline.cli import main
        try:
            status = main({args!r})
        except SystemExit as exc:
            status = exc.code
        print("MODULES", *sorted(m for m in sys.modules if "." not in m), file=sys.stderr)
        sys.exit(status)
    """)
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                          timeout=120, cwd=tmp_path,
                          env=dict(os.environ, PYTHONPATH=str(ROOT)))
    line = [x for x in done.stderr.splitlines() if x.startswith("MODULES")][-1]
    return done, set(line.split()[1:])


def test_help_errors_and_store_commands_import_no_heavy_module(tmp_path):
    import catalogs
    import pipeline

    spec = tmp_path / "s.toml"
    spec.write_text(SPEC.format(store=tmp_path / "a.zarr"))
    s = pipeline.load_spec(spec)
    catalogs.create_sweep(s.store, s.name, axes={a.name: a.array for a in s.axes},
                          spacing={a.name: a.spacing for a in s.axes}, chunks=s.chunks,
                          model=s.model, params=s.resolved_params, integration=s.integration,
                          thresholds=s.thresholds, continuation=s.continuation,
                          spec_text=s.text, fingerprint=s.fingerprint)
    store = str(tmp_path / "a.zarr")
    bad = tmp_path / "bad.toml"
    bad.write_text(SPEC.format(store=store).replace("num = 4 }", "num = -4 }", 1))
    cases = {
        ("--help",): 0, ("point", "--help"): 0, ("submit", "--help"): 0,
        ("status", "--help"): 0, ("list", "--help"): 0, ("inspect", "--help"): 0,
        ("plot", "--help"): 0, ("cluster", "--help"): 0, ("warmup", "--help"): 0,
        ("point", "--set", "friction"): 2, ("point", "--set", "nonsense=1"): 2,
        ("point", "--set", "mesh_frequency=0"): 2, ("point", "--model", "nope"): 2,
        ("submit", str(bad)): 2, ("submit", str(tmp_path / "missing.toml")): 2,
        ("list", store): 0, ("status", store): 0, ("inspect", store): 0,
        ("list", str(tmp_path / "nowhere")): 2,
    }
    for args, status in cases.items():
        done, modules = _imported(list(args), tmp_path)
        assert done.returncode == status, (args, done.stderr[-500:])
        assert not modules & set(HEAVY), (args, sorted(modules & set(HEAVY)))
        if args[0] in ("list", "status", "inspect") and args[1] == store:
            assert "once" in done.stdout, (args, done.stdout)
        store_command = args[0] in ("list", "status", "inspect") and args[-1] != "--help"
        # list, status and inspect read the store with zarr alone; help and bad input (but
        # that of a store path) need no store library at all
        unused = {"xarray", "pandas"} if store_command else {"xarray", "zarr", "pandas"}
        assert not modules & unused, (args, sorted(modules & unused))
        if args[-1] == "--help" or args[0] == "point":  # not even numpy
            assert "numpy" not in modules, args
    # what a plot or a point does need still comes in
    done, modules = _imported(["point", "--model", "sdof", "--json"], tmp_path)
    assert done.returncode == 0 and "numba" in modules and "matplotlib" not in modules


def test_plain_python_kernel_under_disable_jit_gives_the_compiled_results(tmp_path):
    """``NUMBA_DISABLE_JIT=1`` (for debugging the kernel in Python): nothing is compiled, the
    callbacks are the plain functions, and a tiny chunk gives the compiled kernel's results."""
    code = textwrap.dedent("""
        import json
        import numpy as np
        from workers import Integration, run_chunk
        r = run_chunk("sdof", None, {"mesh_frequency": np.array([0.5, 0.9])},
                      integration=Integration(steps_per_period=16, transient_periods=5,
                                              sample_periods=16, max_period=4,
                                              converge=False))
        print(json.dumps([r.regime.tolist(), r.final_state.tolist()]))
    """)
    out = {}
    for jit in ("0", "1"):
        env = dict(os.environ, NUMBA_DISABLE_JIT=jit, NUMBA_CACHE_DIR=str(tmp_path / "cache"),
                   PYTHONPATH=str(ROOT))
        run = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True,
                             text=True, timeout=300)
        assert run.returncode == 0, run.stderr[-2000:]
        out[jit] = run.stdout
    assert out["0"] == out["1"]
