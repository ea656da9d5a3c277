"""Start-up: the cold compile, the command line's latency, the time to the first stored chunk,
and the kernel's speed, of this tree and of an older one side by side.

Everything runs in fresh interpreters (``python -m pipeline.cli ...`` or ``python -c``) with
``PYTHONPATH`` pointing at one tree or the other, the two trees interleaved A B A B over
``--rounds`` rounds in one run; the tables give the median and the range of each figure and of
the ratio new / old.

- **cold compile**: a fresh ``NUMBA_CACHE_DIR``; the first ``workers.run_chunk`` of one
  reduced-length ``gear6dof`` point (what any sweep compiles: the kernel's one signature and
  its callees), minus that same call once compiled; wall time and the CPU time of the process
  and of its finished children (the compile helper of :mod:`workers._compile`).
- **CLI latency** (warm numba cache): wall time of ``--help``, ``point --help``,
  ``status --help``, a bad ``--set``, a spec file that does not exist, ``list``, ``status`` and
  ``inspect`` of a small store, and a default ``point --json``.
- **first stored chunk**: ``run_sweep`` of a demo-like spec (the demo's model, parameters,
  axes and default integration, but 4 x 8 points in 2 x 4 chunks) on an embedded cluster of 2
  workers, from the process start to the first chunk written; with a fresh cache (cold) and a
  warm one.
- **kernel**: process CPU time per point (default ``gear6dof`` model, 8 mesh frequencies
  0.4 .. 2.4, at the defaults of commit 15e310f, spelled out: ``KERNEL_SETTINGS``, so that both
  trees do the same work), best of 3 in one process, numba warm.

Usage (from the repository root)::

    python benchmarks/startup.py                      # against commit 15e310f, ~15 min on 2 cores
    python benchmarks/startup.py --old /path/to/tree  # against another tree
    python benchmarks/startup.py --smoke              # this tree only, reduced, seconds
    python benchmarks/startup.py --old TREE --kernel-only --rounds 5
                                  # the guard of a kernel change: compile and ms per point

Writes ``benchmarks/results/startup.md`` and ``startup.json`` (see ``_common.py``).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import _common as C  # noqa: E402

REPO = Path(__file__).resolve().parent.parent
OLD_COMMIT = "15e310f"

COMPILE = """
import json, resource, sys, time
import numpy as np
from workers import Integration, run_chunk
integ = Integration(steps_per_period=32, transient_periods=20, sample_periods=32,
                    max_period=8, converge=False)
def children():  # CPU of the finished child processes (a compile helper), seconds
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime
def once():
    t0, c0 = time.perf_counter(), time.process_time() + children()
    run_chunk("gear6dof", None, {"mesh_frequency": np.array([1.1])}, integration=integ)
    return time.perf_counter() - t0, time.process_time() + children() - c0
first = once()
again = once()
print(json.dumps({"wall": first[0] - again[0], "cpu": first[1] - again[1]}))
"""

#: the kernel's work per point: the defaults of OLD_COMMIT (96 steps, chaotic labels final after
#: 1024 pooled LLE periods and 2000 in all), spelled out so that both trees do the same work
#: whatever their own defaults
KERNEL_SETTINGS = dict(steps_per_period=96, lle_sample_periods=1024, chaos_min_periods=2000)


def _kwargs(d: dict) -> str:
    return ", ".join(f"{k}={v!r}" for k, v in d.items())

KERNEL = """
import json, time
import numpy as np
from workers import Integration, run_chunk
f = np.linspace(0.4, 2.4, {n})
integ = Integration(**{settings!r})
run_chunk("gear6dof", None, {{"mesh_frequency": f[:1]}}, integration=integ)
best = float("inf")
for _ in range({repeats}):
    c0 = time.process_time()
    run_chunk("gear6dof", None, {{"mesh_frequency": f}}, integration=integ)
    best = min(best, time.process_time() - c0)
print(json.dumps({{"ms_per_point": 1e3 * best / len(f)}}))
"""

FIRST_CHUNK = """
import json, os, sys, time
from pipeline import load_spec, run_sweep
first = []
def hook(chunk, summary):
    if not first:
        first.append(time.time())
run_sweep(load_spec(sys.argv[1]), workers=2, progress=False, report=False, _after_write=hook)
print(json.dumps({"first": first[0] - float(os.environ["T0"])}))
"""

SPEC = """
[sweep]
name = "{name}"
model = "gear6dof"
store = "{store}"

[sweep.axes]
support_stiffness = {{ start = 1e8, stop = 1e10, num = 4, spacing = "log" }}
mesh_frequency = {{ start = 0.3, stop = 2.5, num = 8 }}

[sweep.params]
friction = 0.05

[sweep.integration]
{integration}

[sweep.chunks]
support_stiffness = 2
mesh_frequency = 4
"""
SMOKE_INTEGRATION = ("steps_per_period = 32\ntransient_periods = 20\nsample_periods = 32\n"
                     "max_period = 8\nconverge = false")


def _env(tree: Path, cache: Path | None, **extra) -> dict:
    """The environment of a run of ``tree`` with numba's cache in ``cache`` (None: the tree's
    own ``__pycache__``)."""
    env = dict(os.environ, PYTHONPATH=str(tree), NUMBA_NUM_THREADS="1", OMP_NUM_THREADS="1",
               **extra)
    env.pop("NUMBA_CACHE_DIR", None)
    if cache is not None:
        env["NUMBA_CACHE_DIR"] = str(cache)
    return env


def _py(tree: Path, cache: Path | None, code: str, *args: str, cwd: Path, **extra) -> dict:
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code), *args],
                          env=_env(tree, cache, **extra), capture_output=True, text=True,
                          cwd=cwd, timeout=1800)
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: {done.stderr[-3000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _cli(tree: Path, cache: Path | None, args: list[str], cwd: Path) -> float:
    t0 = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "pipeline.cli", *args],
                          env=_env(tree, cache), capture_output=True, text=True, cwd=cwd,
                          timeout=600)
    wall = time.perf_counter() - t0
    if done.returncode not in (0, 2):
        raise RuntimeError(f"{tree} {args}: {done.stderr[-2000:]}")
    return wall


def _old_tree(arg: str | None, tmp: Path) -> Path | None:
    if arg == "none":
        return None
    if arg:
        return Path(arg).resolve()
    old = tmp / "old"
    old.mkdir()
    archive = subprocess.run(["git", "-C", str(REPO), "archive", OLD_COMMIT],
                             capture_output=True, check=True).stdout
    subprocess.run(["tar", "-x", "-C", str(old)], input=archive, check=True)
    return old


def _make_store(tmp: Path, cache: Path | None) -> Path:
    """A small store (one sweep, one chunk of two written) made by this tree."""
    spec = tmp / "store.toml"
    spec.write_text(SPEC.format(name="small", store=tmp / "small.zarr",
                                integration=SMOKE_INTEGRATION))
    code = """
    import sys
    import catalogs, workers
    from pipeline import load_spec, plan_chunks
    s = load_spec(sys.argv[1])
    catalogs.create_sweep(s.store, s.name, axes={a.name: a.array for a in s.axes},
                          spacing={a.name: a.spacing for a in s.axes}, chunks=s.chunks,
                          model=s.model, params=s.resolved_params, integration=s.integration,
                          thresholds=s.thresholds, continuation=s.continuation,
                          spec_text=s.text, fingerprint=s.fingerprint)
    c = plan_chunks(s)[0]
    r = workers.run_chunk(s.model, s.resolved_params, c.varying(), integration=s.integration,
                          thresholds=s.thresholds, continue_along=s.continue_along)
    catalogs.write_chunk(s.store, s.name, c.index, r)
    print("{}")
    """
    _py(REPO, cache, code, str(spec), cwd=tmp)
    return tmp / "small.zarr"


def _cell(values: list[float], digits: int = 3) -> str:
    if not values:
        return "-"
    med, lo, hi = C.median_range(values)
    if len(values) == 1:
        return C.fmt(med, digits)
    return f"{C.fmt(med, digits)} ({C.fmt(lo, digits)}-{C.fmt(hi, digits)})"


def main() -> None:
    p = C.parser(__doc__.splitlines()[0])
    p.add_argument("--old", metavar="TREE",
                   help=f"the tree to compare with (default: commit {OLD_COMMIT}, exported "
                   "with git archive; 'none': this tree only)")
    p.add_argument("--rounds", type=int, default=3, help="interleaved rounds (default 3)")
    p.add_argument("--kernel-only", action="store_true",
                   help="only the cold compile and the kernel's ms per point: the guard of a "
                   "kernel restructuring (writes kernel_guard.md)")
    args = p.parse_args()
    if args.wait_quiet:
        C.wait_quiet(args.wait_quiet)
    started = time.time()
    rounds = 1 if args.smoke else max(1, args.rounds)
    tmp = Path(tempfile.mkdtemp(prefix="gearatlas-startup-"))
    old = _old_tree("none" if args.smoke and not args.old else args.old, tmp)
    trees = {"new": REPO, **({"old": old} if old is not None else {})}
    # warm caches (the cold-compile rounds start fresh ones); the smoke run uses the tree's own
    warm = {k: None if args.smoke else tmp / f"warm-{k}" for k in trees}
    for k, tree in trees.items():
        _py(tree, warm[k], COMPILE, cwd=tmp)
    store = _make_store(tmp, warm["new"])
    commands = {
        "`gearatlas --help`": ["--help"],
        "`gearatlas point --help`": ["point", "--help"],
        "`gearatlas status --help`": ["status", "--help"],
        "bad `--set` (`point --set friction`)": ["point", "--set", "friction"],
        "missing spec (`submit nowhere.toml`)": ["submit", str(tmp / "nowhere.toml")],
        "`gearatlas list STORE`": ["list", str(store)],
        "`gearatlas status STORE`": ["status", str(store)],
        "`gearatlas inspect STORE`": ["inspect", str(store)],
        "`gearatlas point --json` (default point)": ["point", "--json"],
    }
    if args.smoke:
        commands = {k: v for k, v in commands.items()
                    if v[0] in ("--help", "list") or v[-1] == "friction"}
    # the demo-like sweep's runs: from a fresh cache and a warm one
    demo_caches = ("warm",) if args.smoke else ("cold", "warm")
    if args.kernel_only:
        commands, demo_caches = {}, ()
    res: dict[str, dict[str, list[float]]] = {k: {} for k in trees}

    def add(k: str, key: str, value: float) -> None:
        res[k].setdefault(key, []).append(value)

    with C.ForeignCPU() as foreign:
        for r in range(rounds):
            for k, tree in trees.items():
                print(f"round {r + 1}/{rounds}: {k}", file=sys.stderr, flush=True)
                if not args.smoke:
                    fresh = tmp / f"cold-{k}-{r}"
                    out = _py(tree, fresh, COMPILE, cwd=tmp)
                    add(k, "compile_wall", out["wall"])
                    add(k, "compile_cpu", out["cpu"])
                for label, cli in commands.items():
                    add(k, label, _cli(tree, warm[k], cli, tmp))
                integration = SMOKE_INTEGRATION if args.smoke else ""
                for which in demo_caches:
                    spec = tmp / f"demo-{k}-{which}-{r}.toml"
                    spec.write_text(SPEC.format(name="demo", store=tmp / f"{spec.stem}.zarr",
                                                integration=integration))
                    cache = warm[k] if which == "warm" else tmp / f"demo-cache-{k}-{r}"
                    out = _py(tree, cache, FIRST_CHUNK, str(spec), cwd=tmp,
                              T0=repr(time.time()))
                    add(k, f"first_chunk_{which}", out["first"])
                n, repeats = (2, 1) if args.smoke else (8, 3)
                code = KERNEL.format(n=n, repeats=repeats, settings=KERNEL_SETTINGS)
                out = _py(tree, warm[k], code, cwd=tmp)
                add(k, "kernel_ms", out["ms_per_point"])

    def ratios(key: str) -> list[float]:
        if "old" not in res or key not in res["old"]:
            return []
        return [a / b for a, b in zip(res["new"][key], res["old"][key], strict=True)]

    rows = []
    keys = [("cold compile, wall (s)", "compile_wall"), ("cold compile, CPU (s)", "compile_cpu")]
    keys += [(f"{label}, wall (s)", label) for label in commands]
    keys += [("first stored chunk, cold cache (s)", "first_chunk_cold"),
             ("first stored chunk, warm cache (s)", "first_chunk_warm"),
             ("kernel, ms of CPU per point (15e310f defaults)", "kernel_ms")]
    for label, key in keys:
        if key not in res["new"]:
            continue
        rows.append([label, _cell(res.get("old", {}).get(key, [])), _cell(res["new"][key]),
                     _cell(ratios(key))])
    table = C.md_table(["figure", "old", "new", "new / old"], rows)
    figures = {"rounds": rounds, "old": str(old) if old else None,
               "new": {k: v for k, v in res["new"].items()},
               "old_values": res.get("old"),
               "ratios": {key: ratios(key) for _, key in keys if ratios(key)}}
    notes = [
        f"old: {old if old else '(none)'}" + (f" (commit {OLD_COMMIT})" if old and not args.old
                                              else "") + f"; new: {REPO}",
        f"{rounds} rounds, old and new interleaved in each; median (min-max) of the rounds",
        "cold compile: a fresh NUMBA_CACHE_DIR, the first run_chunk of one reduced gear6dof "
        "point minus the same call again (what every sweep compiles)",
        "CLI: `python -m pipeline.cli ...` in a fresh interpreter with a warm cache; the store "
        "holds one 4 x 8 sweep with one of its two chunks written",
        "first stored chunk: a demo-like spec (the demo's model, friction and axes, default "
        "integration, 4 x 8 points in 2 x 4 chunks) on an embedded cluster of 2 workers, from "
        "the process start to the first chunk written",
        "kernel: process CPU time, best of 3 calls of run_chunk on 8 points (default gear6dof, "
        f"mesh_frequency 0.4 .. 2.4, Integration({_kwargs(KERNEL_SETTINGS)}): the defaults of "
        f"{OLD_COMMIT}, the same work in both trees)",
    ]
    name, title = ("kernel_guard", "Kernel guard: cold compile and kernel speed") if (
        args.kernel_only) else ("startup", "Start-up: compile, CLI latency, first chunk")
    C.write_results(args.out, name, title=title,
                    sections=[("Old and new side by side", table)], notes=notes,
                    figures=figures, started=started, foreign=foreign.as_dict(),
                    smoke=args.smoke)


if __name__ == "__main__":
    main()
