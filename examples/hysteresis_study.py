"""The hysteresis study: jumps and coexisting attractors of the default gear6dof model.

Runs ``examples/hysteresis_study.toml`` (each support-stiffness row swept up and down in mesh
frequency, resuming if the store holds part of it), then prints per row the jumps of each sweep
(frequency and direction), the coexistence intervals and their total width, and whether the
number of jumps grows with the support stiffness (the seed paper's claim), and draws
``docs/figures/hysteresis-map.png`` and ``docs/figures/hysteresis-jumps.png``.

Usage::

    python examples/hysteresis_study.py [--workers 2] [--store hysteresis_study.zarr]
"""

from __future__ import annotations

import argparse
import time
from pathlib import Path

import numpy as np

import catalogs
import pipeline

HERE = Path(__file__).resolve().parent
SPEC = HERE / "hysteresis_study.toml"
FIGURES = HERE.parent / "docs" / "figures"


def row_table(ds) -> tuple[list[str], dict]:
    """Markdown rows, one per support stiffness, and the figures for the claim check."""
    flags = catalogs.jumps(ds)
    counts = catalogs.jump_counts(ds)
    intervals = catalogs.hysteresis_intervals(ds)
    freq = ds["mesh_frequency"].values
    step = float(np.median(np.diff(freq)))
    lines = ["| k_b [N/m] | jumps up sweep | jumps down sweep | coexistence intervals (Omega) "
             "| total width |", "|---:|---|---|---|---:|"]
    kb = ds["support_stiffness"].values
    total_jumps = []
    for i, k in enumerate(kb):
        cells = []
        for d in ("up", "down"):
            f = np.asarray(flags.sel(direction=d).isel(support_stiffness=i).values)
            where = [f"{freq[j]:.2f}{'↑' if f[j] == 1 else '↓'}" for j in np.flatnonzero(f)]
            cells.append(f"{int(counts.sel(direction=d).values[i])}: " + (" ".join(where) or "-"))
        start = intervals["start"].values[i]
        stop = intervals["stop"].values[i]
        ok = np.isfinite(start)
        spans = " ".join(f"{a:.2f}-{b:.2f}" for a, b in zip(start[ok], stop[ok], strict=True))
        width = float(np.sum(stop[ok] - start[ok] + step))
        lines.append(f"| {k:.3g} | {cells[0]} | {cells[1]} | {spans or '-'} | {width:.2f} |")
        total_jumps.append(int(counts.values[i].sum()))
    rho = float(np.corrcoef(np.log(kb), total_jumps)[0, 1]) if np.std(total_jumps) else 0.0
    return lines, {"jumps_per_row": total_jumps, "correlation_log_kb": rho}


def main() -> None:
    p = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    p.add_argument("--workers", type=int, default=None)
    p.add_argument("--store", default=None)
    p.add_argument("--figures", type=Path, default=FIGURES)
    args = p.parse_args()
    spec = pipeline.load_spec(SPEC, store=args.store)
    pipeline.run_sweep(spec, workers=args.workers)
    ds = catalogs.open_sweep(spec.store, spec.name)
    t = time.perf_counter()
    lines, claim = row_table(ds)
    took = time.perf_counter() - t
    print("\n".join(lines))
    rows = claim["jumps_per_row"]
    print(f"\njumps per row (up + down), softest to stiffest: {rows}; correlation with "
          f"log k_b: {claim['correlation_log_kb']:+.2f}")
    print(f"jump and coexistence detection read from the store in {took:.2f} s")
    args.figures.mkdir(parents=True, exist_ok=True)
    catalogs.plot_hysteresis(ds, args.figures / "hysteresis-map.png")
    catalogs.plot_jumps(ds, args.figures / "hysteresis-jumps.png")
    print(f"figures written to {args.figures}")


if __name__ == "__main__":
    main()
