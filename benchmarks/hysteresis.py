"""Both sweep directions against two one-way sweeps, and the cost of reading jumps lazily.

- **Both directions**: :func:`workers.run_continuation` with ``directions=('up', 'down')`` (both
  ways, the jump and coexistence flags) against :func:`workers.run_chunk` continued up plus
  :func:`workers.run_chunk` continued down (two one-way sweeps), on the same chunk of whole
  frequency rows of the default ``gear6dof`` model (friction 0.05), process CPU time,
  interleaved A B A B over ``--rounds`` rounds; the median ratio and its range.
- **Lazy detection**: a two-way sweep stored through the pipeline, then
  :func:`catalogs.jump_counts`, :func:`catalogs.coexistence` and
  :func:`catalogs.hysteresis_intervals` recomputed from the stored statistics at a threshold
  other than the stored one (dask, chunk by chunk), wall time and the peak RSS they add.

Usage (from the repository root)::

    python benchmarks/hysteresis.py           # about two minutes on 2 cores
    python benchmarks/hysteresis.py --smoke   # seconds

Writes ``benchmarks/results/hysteresis.md`` and ``hysteresis.json`` (see ``_common.py``).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import resource  # noqa: E402
import sys  # noqa: E402
import tempfile  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import _common as C  # noqa: E402

import workers  # noqa: E402


def main() -> None:
    p = C.parser(__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=3)
    args = p.parse_args()
    if args.wait_quiet:
        C.wait_quiet(args.wait_quiet)
    started = time.time()
    smoke = args.smoke
    rows = np.geomspace(1e8, 1e10, 2 if smoke else 4)
    omega = np.linspace(0.3, 2.5, 8 if smoke else 60)
    integ = workers.Integration(**(dict(steps_per_period=16, transient_periods=20,
                                        sample_periods=32, max_period=8) if smoke else {}))
    varying = {"support_stiffness": rows[:, None], "mesh_frequency": omega[None, :]}
    params = {"friction": 0.05}
    tiny = workers.Integration(steps_per_period=16, transient_periods=10, sample_periods=32,
                               max_period=8)
    workers.run_continuation("gear6dof", params, varying, continue_along=1,
                             directions=("up", "down"), integration=tiny)  # compile first

    def both():
        workers.run_continuation("gear6dof", params, varying, continue_along=1,
                                 directions=("up", "down"), integration=integ)

    def two_one_way():
        for reverse in (False, True):
            workers.run_chunk("gear6dof", params, varying, continue_along=1, reverse=reverse,
                              integration=integ)

    ratios = []
    with C.ForeignCPU() as foreign:
        for _ in range(1 if smoke else args.rounds):
            t = time.process_time()
            two_one_way()
            t_two = time.process_time() - t
            t = time.process_time()
            both()
            t_both = time.process_time() - t
            ratios.append(t_both / t_two)
        # lazy detection on a stored two-way sweep
        import catalogs
        from pipeline import SweepSpec, run_sweep

        with tempfile.TemporaryDirectory() as tmp:
            spec = SweepSpec(name="h", store=Path(tmp) / "h.zarr", initial="continuation",
                             direction="both", params=params,
                             axes={"support_stiffness": {"values": rows.tolist()},
                                   "mesh_frequency": {"values": omega.tolist()}},
                             integration=integ.as_dict(), chunks=(1, len(omega)))
            run_sweep(spec, workers=1, progress=False, report=False)
            rss0 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
            t = time.perf_counter()
            ds = catalogs.open_sweep(spec.store, "h")
            counts = catalogs.jump_counts(ds, threshold=0.15).values
            coexist = int(catalogs.coexistence(ds, tolerance=0.03).sum())
            catalogs.hysteresis_intervals(ds, tolerance=0.03)
            detect = time.perf_counter() - t
            rss1 = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss
    points = len(rows) * len(omega)
    figures = {"ratio_median": float(np.median(ratios)), "ratio_min": float(min(ratios)),
               "ratio_max": float(max(ratios)), "points": points,
               "detect_seconds": detect, "detect_rss_growth_mib": (rss1 - rss0) / 1024,
               "jumps": int(counts.sum()), "coexisting": coexist}
    table = C.md_table(
        ["what", "value"],
        [["grid (support_stiffness x mesh_frequency, whole rows per chunk)",
          f"{len(rows)} x {len(omega)} = {points} points"],
         ["CPU both directions / two one-way sweeps (median, range)",
          f"{figures['ratio_median']:.3f} ({figures['ratio_min']:.3f}-"
          f"{figures['ratio_max']:.3f}), {len(ratios)} interleaved rounds"],
         ["jump counts + coexistence + intervals recomputed lazily from the store",
          f"{detect:.2f} s, peak RSS +{figures['detect_rss_growth_mib']:.0f} MiB"],
         ["jumps / coexisting points found (thresholds 0.15 / 0.03)",
          f"{figures['jumps']} / {coexist}"]])
    notes = [f"integration: {'tiny smoke settings' if smoke else 'the defaults'}",
             "the ratio includes the jump and coexistence flags computed in the two-way task"]
    C.write_results(args.out, "hysteresis", title="Both directions and lazy jump detection",
                    sections=[("Cost", table)], notes=notes, figures=figures, started=started,
                    foreign=foreign.as_dict(), smoke=smoke)


if __name__ == "__main__":
    main()
