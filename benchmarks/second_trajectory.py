"""Second trajectory: would a second run of each point flag the labels a long run changes?

The labels the long reference of ``convergence.py`` changes are, for the most part, points whose
label depends on the trajectory itself: a chaotic transient whose lifetime, or the basin a
trajectory falls into, changes with any perturbation, the step included. One trajectory cannot
see that. A second one can: integrate every point again from a nudged start (``x0`` + 1e-3
half-backlash) or at another step count, and call its label doubtful where the two runs
disagree on the kind of response (period n, or aperiodic). This script measures how many of the
defaults' differing labels such a check would flag, how many labels it flags in all, and what it
costs, on grids 1 and 2 of ``convergence.py``:

- **defaults**: ``workers.Integration()``, its disagreements with the cached long reference;
- each **second run** (the defaults with a nudged start, at 32 steps with a nudged start, at 128
  steps; LLE pooled over 256 periods only, the label's kind needs no exponent) on its own and
  with the others;
- the cost of the defaults plus the second runs per point relative to the previous defaults
  (256 / 500 / 256), interleaved A B A B over ``--rounds`` rounds in this run.

Usage (from the repository root)::

    python benchmarks/second_trajectory.py            # about 3 minutes on 2 cores
    python benchmarks/second_trajectory.py --smoke    # tiny grids, seconds

Writes ``benchmarks/results/second_trajectory.md`` and ``.json`` (see ``_common.py``).
"""

from __future__ import annotations

import itertools
import sys
import time
from multiprocessing import get_context
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import _common as C  # noqa: E402
import convergence as CV  # noqa: E402

from workers import REGIMES  # noqa: E402

#: (name, Integration overrides, parameter overrides) of the second runs
SECOND_RUNS = (
    ("nudged start", dict(lle_sample_periods=256), {"x0": 1.001}),
    ("32 steps, nudged start", dict(steps_per_period=32, lle_sample_periods=256), {"x0": 1.001}),
    ("128 steps", dict(steps_per_period=128, lle_sample_periods=256), {}),
)


def kind(res: dict) -> np.ndarray:
    """The kind of response of each point: its period n, -1 aperiodic, -2 unbounded."""
    out = np.where(res["period"] > 0, res["period"].astype(int), -1)
    return np.where(res["regime"] == REGIMES.index("unbounded"), -2, out)


def main() -> None:
    p = C.parser(__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=2, help="interleaved cost rounds (default 2)")
    args = p.parse_args()
    if args.wait_quiet:
        C.wait_quiet(args.wait_quiet)
    started = time.time()
    smoke_cut = dict(transient_periods=40, sample_periods=64, max_period=8,
                     chaos_min_periods=200, lle_sample_periods=128)
    cut = smoke_cut if args.smoke else {}
    rounds = 1 if args.smoke else args.rounds
    figures: dict = {"grids": []}
    sections = []
    with C.ForeignCPU() as foreign, get_context("fork").Pool(2) as pool:
        CV.run_grid(pool, CV.grids(True)[0], dict(steps_per_period=16, **smoke_cut))  # numba
        for grid in CV.grids(args.smoke)[:2]:
            ref_settings = dict(CV.REFERENCE, **(dict(smoke_cut, transient_periods=200)
                                                 if args.smoke else {}))
            ref, _, _ = CV.cached_reference(pool, grid, ref_settings, not args.smoke,
                                            None if args.smoke else CV.CACHE)
            prev_integ = dict(CV.PREVIOUS, **cut)
            cost = {name: [] for name in ["defaults"] + [r[0] for r in SECOND_RUNS]}
            second = {}
            for _ in range(rounds):
                _, t_old = CV.run_grid(pool, grid, prev_integ, CV.PREVIOUS_THRESHOLDS)
                main_res, t = CV.run_grid(pool, grid, dict(cut))
                cost["defaults"].append(t / t_old)
                for name, integ, params in SECOND_RUNS:
                    g2 = dict(grid, params=dict(grid["params"], **params))
                    second[name], t = CV.run_grid(pool, g2, dict(integ, **{
                        k: v for k, v in cut.items() if k != "lle_sample_periods"}))
                    cost[name].append(t / t_old)
            wrong = ref["regime"] != main_res["regime"]
            flagged = main_res["status"] != 0
            rows, found = [], {}
            rows.append(["defaults alone", f"{int((wrong & flagged).sum())} of {wrong.sum()}",
                         f"{flagged.sum()} ({100 * flagged.mean():.1f} %)",
                         f"{np.median(cost['defaults']):.2f}"])
            for r in (1, 2, 3):
                for combo in itertools.combinations([s[0] for s in SECOND_RUNS], r):
                    doubt = flagged.copy()
                    for name in combo:
                        doubt |= kind(second[name]) != kind(main_res)
                    c = np.median(cost["defaults"]) + sum(np.median(cost[n]) for n in combo)
                    label = "defaults + " + " + ".join(combo)
                    found[label] = dict(flagged_wrong=int((wrong & doubt).sum()),
                                        wrong=int(wrong.sum()), doubtful=int(doubt.sum()),
                                        cost=float(c))
                    rows.append([label, f"{int((wrong & doubt).sum())} of {wrong.sum()}",
                                 f"{doubt.sum()} ({100 * doubt.mean():.1f} %)", f"{c:.2f}"])
            figures["grids"].append(dict(label=grid["label"], checks=found,
                                         cost={k: [float(x) for x in v]
                                               for k, v in cost.items()}))
            body = C.md_table(["runs", "differing labels flagged", "points flagged",
                               "cost per point vs previous defaults"], rows)
            body += ("\n\nCost of each run alone (median of the rounds): " + ", ".join(
                f"{k} {np.median(v):.2f}" for k, v in cost.items()) + ".")
            sections.append((f"{grid['label']}: {wrong.size} points", body))
    notes = [
        "flagged: a status other than ok in the defaults' run, or a second run whose kind of "
        "response (period n, aperiodic, unbounded) differs from the defaults' run",
        "reference: as in convergence.py (256 steps, 4000 transient + 1024 sampled periods), "
        "from its cache",
        "cost: process CPU seconds of run_chunk over the grid, each run over the previous "
        f"defaults (256 / 500 / 256) of the same round, {rounds} rounds",
    ]
    C.write_results(args.out, "second_trajectory",
                    title="A second trajectory of each point: what it flags and what it costs",
                    sections=sections, notes=notes, figures=figures, started=started,
                    foreign=foreign.as_dict(), smoke=args.smoke)


if __name__ == "__main__":
    main()
