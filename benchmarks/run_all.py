"""Run every benchmark, one after another, then write the summary table of the latest figures.

Each script runs in its own process (so that one's clusters and memory cannot affect the next)
with the same ``--smoke``, ``--out`` and ``--wait-quiet``; then ``OUT/summary.md`` collects the
headline figures of their ``NAME.json`` files into the table the README shows.

Run from the repository root::

    python benchmarks/run_all.py                   # everything (about 10 minutes on 2 cores)
    python benchmarks/run_all.py --with-1e6        # and a 1e6-point memory case
    python benchmarks/run_all.py --smoke           # seconds each
    python benchmarks/run_all.py --only scaling memory
"""

from __future__ import annotations

import json
import subprocess
import sys
import time
from pathlib import Path

from _common import RESULTS, command_line, fmt, machine, md_table, parser

HERE = Path(__file__).resolve().parent
#: In this order: the kernel alone first, the cluster benchmarks after it.
BENCHMARKS = ("kernel", "batching", "scaling", "memory")


def _load(out: Path, name: str) -> dict | None:
    path = out / f"{name}.json"
    if not path.is_file():
        return None
    return json.loads(path.read_text(encoding="utf-8"))


def _e(n: int) -> str:
    """1000 -> '1e3'."""
    return f"{n:.0e}".replace("e+0", "e").replace("e+", "e")


def summary_rows(out: Path) -> list[list[str]]:
    """(figure, value, target, source) rows from the JSON results in ``out``."""
    rows = []
    k = _load(out, "kernel")
    if k is not None:
        f = k["figures"]
        rows.append(["kernel: seconds per default gear6dof point, one core",
                     fmt(f["kernel_seconds_per_point"]), "", "kernel.md"])
        rows.append(["kernel vs scipy solve_ivp (same equations and lengths)",
                     f"{f['speedup']:.0f}x", f">= {f.get('target', 300):.0f}x", "kernel.md"])
    b = _load(out, "batching")
    if b is not None:
        f = b["figures"]
        sizes = f["sizes"]
        rates = ", ".join(f"{s}: {f[f'chunk_{s}']['dask_points_per_s']:.0f}" for s in sizes)
        rows.append([f"dask points/s by chunk size ({rates}), 1 worker",
                     f"{f['dask_speedup_largest_vs_1']:.1f}x from {sizes[0]} to {sizes[-1]}",
                     "overhead amortised", "batching.md"])
        rows.append(["dask overhead per task (no-op round trip)",
                     f"{f['noop_task_ms']:.1f} ms", "", "batching.md"])
    s = _load(out, "scaling")
    if s is not None:
        f = s["figures"]
        for case, label in (("default", "default settings"), ("reduced", "reduced periods")):
            c = f[case]
            rows.append([f"speed-up, 2 workers vs 1, pipeline end to end ({label})",
                         f"{c['speedup_2_vs_1']:.2f}x", ">= 1.8x", "scaling.md"])
            rows.append([f"end-to-end throughput on 2 workers, of 2 x single-core kernel "
                         f"({label})", f"{100 * c['efficiency_2']:.0f} %", ">= 90 %",
                         "scaling.md"])
        c = f["default"]
        rows.append(["two bare kernel processes side by side (this machine's ceiling)",
                     f"{c['kernel_pair_points_per_s'] / c['kernel_points_per_s']:.2f}x", "",
                     "scaling.md"])
        rows.append(["default settings, end to end on 2 workers: core time per point",
                     f"{f['default']['pipeline_core_ms_per_point_2']:.1f} ms", "",
                     "scaling.md"])
        st = f["store"]["default"]
        rows.append(["store, default settings: bytes per point raw / stored (zstd)",
                     f"{st['raw']} / {st['data'] / st['points']:.0f}", "", "scaling.md"])
    m = _load(out, "memory")
    if m is not None:
        f = m["figures"]
        cases = [c for c in f["cases"] if c.get("log_length") is None]
        first, last = cases[0], cases[-1]
        span = f"{_e(first['points'])} -> {_e(last['points'])} points"
        rows.append([f"client peak RSS, {span}",
                     f"{first['client']['peak'] / 2**20:.0f} -> "
                     f"{last['client']['peak'] / 2**20:.0f} MiB", "flat", "memory.md"])
        wp = [max(w["peak"] for w in c["workers"]) / 2**20 for c in (first, last)]
        rows.append([f"worker peak RSS, {span}",
                     f"{wp[0]:.0f} -> {wp[1]:.0f} MiB", "flat", "memory.md"])
    return rows


def write_summary(out: Path) -> Path:
    """``OUT/summary.md``: the headline figures, the machine and the commands."""
    rows = summary_rows(out)
    docs = [d for d in (_load(out, n) for n in BENCHMARKS) if d is not None]
    mach = machine()
    lines = ["# Latest benchmark figures", "",
             md_table(["figure", "value", "target", "table"], rows), "",
             f"Machine: `{mach['platform']}`, {mach['processor']}, nproc {mach['nproc']}, "
             f"{mach['memory_gib']} GiB; Python {mach['python']}, numba {mach['numba']}, "
             f"dask {mach['dask']}, zarr {mach['zarr']}.", "", "Made by:", ""]
    for d in docs:
        share = d.get("foreign_cpu") or {}
        shared = (f"; other processes used {100 * share['fraction']:.0f} % of the CPUs"
                  if share else "")
        smoke = " (smoke)" if d.get("smoke") else ""
        lines.append(f"- `{d['command']}`{smoke}: {d['date']}, {d['seconds']:.0f} s{shared}")
    lines += ["", f"Summary written by `{command_line()}`."]
    path = out / "summary.md"
    path.write_text("\n".join(lines) + "\n", encoding="utf-8")
    return path


def main(argv=None) -> int:
    p = parser(__doc__.splitlines()[0])
    p.add_argument("--only", nargs="+", choices=BENCHMARKS, metavar="NAME",
                   help=f"run only these ({', '.join(BENCHMARKS)})")
    p.add_argument("--with-1e6", dest="million", action="store_true",
                   help="memory.py also on a 1000 x 1000 grid (a few more minutes)")
    p.add_argument("--summary-only", action="store_true",
                   help="run nothing; rewrite OUT/summary.md from the results already in OUT")
    args = p.parse_args(argv)
    failed = []
    for name in () if args.summary_only else (args.only or BENCHMARKS):
        script = HERE / f"{name}.py"
        if not script.is_file():
            print(f"run_all: {script} does not exist; skipped", file=sys.stderr)
            continue
        cmd = [sys.executable, str(script.relative_to(HERE.parent))]
        if Path(args.out).resolve() != RESULTS.resolve():
            cmd += ["--out", str(args.out)]
        if args.smoke:
            cmd.append("--smoke")
        if args.wait_quiet:
            cmd += ["--wait-quiet", f"{args.wait_quiet:g}"]
        if args.million and name == "memory":
            cmd.append("--with-1e6")
        print(f"run_all: {' '.join(cmd)}", file=sys.stderr, flush=True)
        t0 = time.perf_counter()
        rc = subprocess.run(cmd, cwd=HERE.parent).returncode
        print(f"run_all: {name} exited {rc} after {time.perf_counter() - t0:.0f} s",
              file=sys.stderr, flush=True)
        if rc:
            failed.append(name)
    path = write_summary(Path(args.out))
    print(path.read_text(encoding="utf-8"))
    if failed:
        print(f"run_all: failed: {', '.join(failed)}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
