"""The example study: support stiffness x mesh frequency of the default gear6dof model.

Runs ``examples/paper_study.toml`` through the pipeline (resuming if the store already holds
part of it; a finished sweep computes nothing), then draws the figures of the README into
``docs/figures/``:

- ``paper-regime-map.png``: the regime of every grid point;
- ``paper-bifurcation.png``: Poincare DTE against mesh frequency, stacked for several support
  stiffness values, coloured by regime;
- ``paper-lle-map.png``: the largest Lyapunov exponent.

It also prints, per support stiffness row, its chaotic windows and the frequency jumps of its
periodic branches (see :func:`row_report`).

Usage::

    python examples/paper_study.py [--workers 2] [--store paper_study.zarr] [--figures DIR]
"""

from __future__ import annotations

import argparse
from pathlib import Path

import numpy as np

import catalogs
import pipeline

HERE = Path(__file__).resolve().parent
SPEC = HERE / "paper_study.toml"
FIGURES = HERE.parent / "docs" / "figures"
BIFURCATION_AT = (1e8, 6e8, 2e9, 1e10)  # support stiffness of the stacked diagrams, N m-1


def _runs(mask: np.ndarray, shortest: int) -> list[tuple[int, int]]:
    """(first, last) indices of the runs of True at least ``shortest`` long."""
    d = np.diff(np.concatenate([[0], mask.astype(int), [0]]))
    return [(a, b - 1) for a, b in zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1),
                                       strict=True) if b - a >= shortest]


def row_report(ds, *, jump: float, window: int) -> list[str]:
    """One line per support stiffness row: its chaotic windows and its periodic-branch jumps.

    A chaotic window is a run of at least ``window`` consecutive chaotic frequencies. A jump is
    a step of more than ``jump`` (half-backlash) in the mean Poincare DTE between neighbouring
    frequencies that both have a period (periodic or subharmonic).
    """
    freq = ds["mesh_frequency"].values
    labels = catalogs.regime_labels(ds).values
    mean = ds["poincare_dte"].mean("poincare").values
    period = ds["period"].values
    lines = []
    for i, k in enumerate(ds["support_stiffness"].values):
        windows = _runs(labels[i] == "chaotic", window)
        steps = np.abs(np.diff(mean[i]))
        both = (period[i][1:] >= 1) & (period[i][:-1] >= 1)
        jumps = np.flatnonzero(both & (steps > jump))
        w = " ".join(f"{freq[a]:.2f}-{freq[b]:.2f}" for a, b in windows)
        j = " ".join(f"{freq[x + 1]:.2f} ({mean[i][x]:.2f}->{mean[i][x + 1]:.2f})" for x in jumps)
        lines.append(f"  k_b = {k:9.3g} N/m: {int((labels[i] == 'chaotic').sum()):3d} chaotic "
                     f"points, {len(windows)} windows [{w}]; {len(jumps)} jumps [{j}]")
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=2, help="local worker processes")
    parser.add_argument("--store", help="zarr store (default: the spec's, here paper_study.zarr)")
    parser.add_argument("--figures", type=Path, default=FIGURES, help="output directory")
    parser.add_argument("--jump", type=float, default=0.15,
                        help="mean Poincare DTE step counted as a jump (half-backlash units)")
    parser.add_argument("--window", type=int, default=4,
                        help="consecutive chaotic frequencies counted as a chaotic window")
    args = parser.parse_args(argv)

    spec = pipeline.load_spec(SPEC, store=args.store)
    pipeline.run_sweep(spec, workers=args.workers)

    ds = catalogs.open_sweep(spec.store, spec.name).load()
    args.figures.mkdir(parents=True, exist_ok=True)
    catalogs.plot_regime_map(ds, args.figures / "paper-regime-map.png")
    catalogs.plot_bifurcation(ds, at=BIFURCATION_AT, path=args.figures / "paper-bifurcation.png")
    catalogs.plot_lle_map(ds, args.figures / "paper-lle-map.png")
    print(f"figures written to {args.figures}")
    print("regime counts:", catalogs.regime_counts(ds))
    print("\n".join(row_report(ds, jump=args.jump, window=args.window)))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
