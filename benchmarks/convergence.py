"""Label convergence: do the default settings give the labels a much longer run gives?

On fixed grids, each point is classified at

- the **defaults** (``workers.Integration()``: windows until the label converges),
- the **previous defaults** (256 steps per period, 500 transient + 256 sampled periods, one
  window, no adaptive transient, no ``lle_marginal``), and
- a **long reference** (256 steps, 4000 transient + 1024 sampled periods, one window, no
  adaptive shortcut),

and the table reports, for the defaults and the previous defaults against the reference: label
agreement, the confusion matrix, the median relative LLE difference on points both call
chaotic, how many of the disagreeing labels carry a status other than ``ok``, and the compute
cost per point relative to the previous defaults (process CPU time of the same grid, the two
interleaved A B A B over ``--rounds`` rounds in this run; median and range of the ratios).

A step-convergence section repeats the reference at 64, 96 and 128 steps per period (same
lengths): how much of the disagreement is the step and how much the reference's own
sensitivity (a chaotic transient's lifetime and the basin a trajectory falls into change with
any perturbation, the step included).

Grids (each point from the model's x0, v0; two processes, one per core):

1. ``gear6dof``, friction 0.05: support_stiffness log 1e8..1e10 (8) x mesh_frequency 0.3..2.5
   (48), 384 points.
2. ``gear6dof``, friction 0.1: support_stiffness log 1e8..1e10 (4) x mesh_frequency 0.3..2.5
   (48), 192 points.
3. ``sdof`` (its defaults): load 0.05..0.2 (4) x mesh_frequency 0.3..2.5 (48), 192 points.

Usage (from the repository root)::

    python benchmarks/convergence.py           # the full study (about 10 minutes on 2 cores)
    python benchmarks/convergence.py --smoke   # tiny grids, seconds

Writes ``benchmarks/results/convergence.md`` and ``convergence.json`` (see ``_common.py``).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import sys  # noqa: E402
import time  # noqa: E402
from multiprocessing import get_context  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import _common as C  # noqa: E402

import workers  # noqa: E402
from workers import REGIMES, Integration, Thresholds, run_chunk  # noqa: E402

PREVIOUS = dict(steps_per_period=256, transient_periods=500, sample_periods=256,
                converge=False, adaptive_transient=False)
PREVIOUS_THRESHOLDS = dict(marginal_sigmas=0.0)
REFERENCE = dict(steps_per_period=256, transient_periods=4000, sample_periods=1024,
                 converge=False, adaptive_transient=False)


def grids(smoke: bool) -> list[dict]:
    omega = np.linspace(0.3, 2.5, 6 if smoke else 48)
    return [
        dict(label="gear6dof, friction 0.05", model="gear6dof", params={"friction": 0.05},
             rows=("support_stiffness", np.geomspace(1e8, 1e10, 2 if smoke else 8)),
             omega=omega),
        dict(label="gear6dof, friction 0.1", model="gear6dof", params={"friction": 0.1},
             rows=("support_stiffness", np.geomspace(1e8, 1e10, 1 if smoke else 4)),
             omega=omega),
        dict(label="sdof", model="sdof", params={},
             rows=("load", np.linspace(0.05, 0.2, 1 if smoke else 4)), omega=omega),
    ]


def _row(args):
    model, params, name, value, omega, integ, thr = args
    t = time.process_time()
    res = run_chunk(model, params, {name: np.array([value]), "mesh_frequency": omega[None, :]},
                    integration=Integration(**integ), thresholds=Thresholds(**thr))
    return {k: v[0] for k, v in res.variables().items()}, time.process_time() - t


def run_grid(pool, grid: dict, integ: dict, thr: dict | None = None) -> tuple[dict, float]:
    """Results of every point (arrays rows x frequencies) and the CPU seconds they took."""
    name, values = grid["rows"]
    jobs = [(grid["model"], grid["params"], name, float(v), grid["omega"], integ, thr or {})
            for v in values]
    out = pool.map(_row, jobs)
    res = {k: np.stack([o[0][k] for o in out]) for k in out[0][0]}
    return res, sum(o[1] for o in out)


def compare(ref: dict, new: dict) -> dict:
    a, b = ref["regime"].ravel(), new["regime"].ravel()
    wrong = a != b
    status = new["status"].ravel()
    both = (a == REGIMES.index("chaotic")) & (b == REGIMES.index("chaotic"))
    rel = np.abs(new["lle"].ravel()[both] - ref["lle"].ravel()[both]) / np.abs(
        ref["lle"].ravel()[both])
    confusion = np.zeros((len(REGIMES), len(REGIMES)), dtype=int)
    np.add.at(confusion, (a, b), 1)
    return dict(points=int(a.size), agreement=float((~wrong).mean()), wrong=int(wrong.sum()),
                wrong_flagged=int((status[wrong] != 0).sum()),
                not_ok=int((status != 0).sum()),
                lle_median_rel_diff=float(np.median(rel)) if rel.size else float("nan"),
                both_chaotic=int(both.sum()), confusion=confusion.tolist())


def confusion_table(conf: list[list[int]]) -> str:
    used = [i for i in range(len(REGIMES)) if any(conf[i]) or any(r[i] for r in conf)]
    return C.md_table(["reference \\ run"] + [REGIMES[j] for j in used],
                      [[REGIMES[i]] + [conf[i][j] for j in used] for i in used])


def main() -> None:
    p = C.parser(__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=3, help="interleaved cost rounds (default 3)")
    p.add_argument("--no-steps", action="store_true", help="skip the step-convergence study")
    args = p.parse_args()
    if args.wait_quiet:
        C.wait_quiet(args.wait_quiet)
    started = time.time()
    defaults = Integration()
    rounds = 1 if args.smoke else args.rounds
    smoke_cut = dict(transient_periods=40, sample_periods=64, max_period=8)
    figures: dict = {"defaults": {**defaults.as_dict(), **Thresholds().as_dict()}, "grids": []}
    sections = []
    with C.ForeignCPU() as foreign, get_context("fork").Pool(2) as pool:
        run_grid(pool, grids(True)[0], dict(steps_per_period=16, **smoke_cut))  # warm numba
        for grid in grids(args.smoke):
            ref_settings = dict(REFERENCE, **(dict(smoke_cut, transient_periods=200)
                                              if args.smoke else {}))
            ref, ref_cpu = run_grid(pool, grid, ref_settings)
            new_integ = smoke_cut if args.smoke else {}
            prev_integ = dict(PREVIOUS, **(smoke_cut if args.smoke else {}))
            ratios, new, old = [], None, None
            for _ in range(rounds):  # interleaved: previous, new, previous, new, ...
                old, t_old = run_grid(pool, grid, prev_integ, PREVIOUS_THRESHOLDS)
                new, t_new = run_grid(pool, grid, new_integ)
                ratios.append(t_new / t_old)
            c_new, c_old = compare(ref, new), compare(ref, old)
            g = dict(label=grid["label"], new=c_new, previous=c_old,
                     cost_ratio_median=float(np.median(ratios)),
                     cost_ratio_min=float(min(ratios)), cost_ratio_max=float(max(ratios)),
                     reference_cpu_per_point_ms=1e3 * ref_cpu / c_new["points"],
                     previous_cpu_per_point_ms=1e3 * t_old / c_new["points"])
            steps = {}
            if not args.no_steps and not args.smoke and grid["label"] == grids(False)[0]["label"]:
                for spp in (64, 96, 128):
                    res, _ = run_grid(pool, grid, dict(REFERENCE, steps_per_period=spp))
                    steps[spp] = compare(ref, res)
                g["steps"] = steps
            figures["grids"].append(g)
            rows = []
            for what, c in (("defaults", c_new), ("previous defaults (256 / 500 / 256)",
                                                  c_old)):
                rows.append([what, f"{100 * c['agreement']:.1f} %",
                             f"{c['wrong']} of {c['points']}",
                             f"{c['wrong_flagged']} of {c['wrong']}",
                             f"{c['not_ok']}",
                             f"{100 * c['lle_median_rel_diff']:.1f} % ({c['both_chaotic']})"])
            body = C.md_table(["settings", "label agreement", "labels that differ",
                               "of those not ok", "points not ok",
                               "median rel. LLE difference (points)"], rows)
            body += (f"\n\nCost per point of the defaults / previous defaults: "
                     f"**{g['cost_ratio_median']:.3f}** (median of {rounds} interleaved "
                     f"rounds, range {g['cost_ratio_min']:.3f}-{g['cost_ratio_max']:.3f}); "
                     f"previous defaults {g['previous_cpu_per_point_ms']:.1f} ms of CPU per "
                     f"point, reference {g['reference_cpu_per_point_ms']:.1f} ms.\n\n"
                     "Defaults against the reference (rows: reference label, columns: "
                     "defaults):\n\n" + confusion_table(c_new["confusion"]))
            body += ("\n\nPrevious defaults against the reference:\n\n"
                     + confusion_table(c_old["confusion"]))
            if steps:
                body += "\n\nStep convergence: the reference's lengths at fewer steps, " \
                        "against the 256-step reference:\n\n" + C.md_table(
                            ["steps per period", "label agreement", "labels that differ",
                             "median rel. LLE difference"],
                            [[spp, f"{100 * s['agreement']:.1f} %", s["wrong"],
                              f"{100 * s['lle_median_rel_diff']:.1f} %"]
                             for spp, s in steps.items()])
            sections.append((f"{grid['label']}: {grid['rows'][0]} x mesh_frequency, "
                             f"{c_new['points']} points", body))
    d = defaults
    notes = [
        f"defaults: {d.steps_per_period} steps per period, adaptive transient up to "
        f"{d.transient_periods} periods (min {d.min_transient_periods}), windows of "
        f"{d.sample_periods} periods until the label converges, budget {d.period_budget} "
        f"periods, chaotic labels final after {d.lle_sample_periods} pooled LLE periods and "
        f"{d.chaos_min_periods} periods in all, lle_marginal at "
        f"{Thresholds().marginal_sigmas} error bars",
        "reference: 256 steps, 4000 transient + 1024 sampled periods, one window, no adaptive "
        "transient, thresholds at their defaults except marginal_sigmas (it does not change a "
        "label)",
        "cost: process CPU seconds of run_chunk over the grid (two worker processes), the "
        "defaults and the previous defaults interleaved in this run",
        f"workers {workers.__name__} from {Path(workers.__file__).parent}",
    ]
    C.write_results(args.out, "convergence", title="Label convergence against a long reference",
                    sections=sections, notes=notes, figures=figures, started=started,
                    foreign=foreign.as_dict(), smoke=args.smoke)


if __name__ == "__main__":
    main()
