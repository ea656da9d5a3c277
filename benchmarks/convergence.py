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

A step-convergence section repeats the reference at 48, 64, 96, 128 and 512 steps per period
(same lengths): how much of the disagreement is the step and how much the reference's own
sensitivity (a chaotic transient's lifetime and the basin a trajectory falls into change with
any perturbation, the step included). The points where the 128-, 256- and 512-step references
agree are the **step-robust** points; every run's disagreements are counted on them too.

Grids (each point from the model's x0, v0; two processes, one per core):

1. ``gear6dof``, friction 0.05: support_stiffness log 1e8..1e10 (8) x mesh_frequency 0.3..2.5
   (48), 384 points.
2. ``gear6dof``, friction 0.1: support_stiffness log 1e8..1e10 (4) x mesh_frequency 0.3..2.5
   (48), 192 points.
3. ``sdof`` (its defaults): load 0.05..0.2 (4) x mesh_frequency 0.3..2.5 (48), 192 points.

Candidate settings (``--candidate [NAME:]name=value,...``, repeatable; any
``workers.Integration`` or ``workers.Thresholds`` field, over the defaults) are evaluated like
the defaults: their own agreement / flags / LLE rows, their cost measured interleaved with the
previous defaults in the same rounds, and a list of the points whose label still differs from
the reference. For every run the DTE rms and mean of the points both it and the reference call
periodic are compared too (the step's accuracy on an orbit: 256 steps in the reference). A run
at another step than the reference's is also compared with the long reference at its own step
(the same trajectory from x0, only longer): the disagreement that is the run's length alone.
The reference's LLE (1024 periods) scatters itself, nearly as much as the difference it is
meant to measure; ``--lle-reference`` (default 4096 sampled periods, the reference's run
otherwise) gives a second, tighter yardstick for the LLE, and a line per grid gives the
reference's own scatter against it (the difference an exact exponent would still show). Two
lines per grid measure would-be flags of the defaults' labels: how many labels a grid-neighbour
check would flag (a label unlike each of its neighbours) and how many of the differing labels
are among them, and how many labels a threshold on the label's own LLE would have to flag to
flag every differing one.

The reference of a grid is cached in ``--cache`` (default ``/tmp/gearatlas-convergence``),
keyed by the grid, the reference settings and the source of ``workers``, so that repeated
candidate studies do not recompute it (``--no-cache`` recomputes and overwrites; ``--smoke``
never uses it).

Usage (from the repository root)::

    python benchmarks/convergence.py           # the full study (about 10 minutes on 2 cores)
    python benchmarks/convergence.py --smoke   # tiny grids, seconds
    python benchmarks/convergence.py --no-steps --grids 1,2 \\
        --candidate G:steps_per_period=64,chaos_min_periods=3000,lle_sample_periods=1536

Writes ``benchmarks/results/convergence.md`` and ``convergence.json`` (see ``_common.py``).
"""

from __future__ import annotations

import os

for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import hashlib  # noqa: E402
import json  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from multiprocessing import get_context  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parent))
sys.path.insert(0, str(Path(__file__).resolve().parent.parent))

import _common as C  # noqa: E402

import workers  # noqa: E402
from pipeline import settings_from_text  # noqa: E402
from workers import REGIMES, Integration, Thresholds, run_chunk  # noqa: E402
from workers.codes import STATUS  # noqa: E402
from workers.settings import SETTING_NAMES  # noqa: E402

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


#: The per-point scalars kept from a run (and stored in the reference cache).
KEEP = ("regime", "period", "status", "lle", "lle_error", "dte_mean", "dte_rms",
        "transient_periods_used")
CACHE = Path("/tmp/gearatlas-convergence")
#: Steps per period of the step study; the references at ROBUST_STEPS and the reference's
#: define the step-robust points (not the candidates' likely steps, which would favour them).
STEP_STUDY = (48, 64, 96, 128, 512)
ROBUST_STEPS = (128, 512)


def parse_candidate(text: str) -> tuple[str, dict, dict]:
    """``[NAME:]name=value,...`` -> (name, Integration overrides, Thresholds overrides)."""
    name, _, spec = text.rpartition(":")
    pairs = dict(item.split("=", 1) for item in spec.split(",") if item.strip())
    pairs = {k.strip(): v for k, v in pairs.items()}
    params, integ, thr = settings_from_text(pairs)  # parses and validates the values
    if params:
        raise SystemExit(f"--candidate {text!r}: not a setting: {', '.join(params)}")
    return (name or spec,
            {k: getattr(integ, k) for k in pairs if k in SETTING_NAMES["integration"]},
            {k: getattr(thr, k) for k in pairs if k in SETTING_NAMES["thresholds"]})


def budget_note(name: str, integ: dict) -> str | None:
    """A warning when ``period_budget`` ends every chaotic point before ``chaos_min_periods``
    (a chaotic point runs the whole transient, then windows of ``sample_periods``)."""
    i = Integration(**integ)
    if not i.converge:
        return None
    w = i.sample_periods
    need = max(i.chaos_min_periods, i.transient_periods + max(i.lle_sample_periods, 2 * w))
    first = i.transient_periods + -(-(need - i.transient_periods) // w) * w
    if first > i.period_budget:
        return (f"{name}: a chaotic label is final only after {first} periods, beyond "
                f"period_budget {i.period_budget}: every chaotic point ends unconverged")
    return None


def _source_hash() -> str:
    h = hashlib.sha256()
    for f in sorted(Path(workers.__file__).parent.glob("*.py")):
        h.update(f.name.encode() + f.read_bytes())
    return h.hexdigest()[:16]


def cached_reference(pool, grid: dict, settings: dict, reuse: bool, cache: Path | None,
                     ) -> tuple[dict, float, bool]:
    """The reference results of ``grid`` (and their CPU seconds, and whether they came from the
    cache): from the cache file of this grid, settings and ``workers`` source when ``reuse``,
    else computed (and stored there unless ``cache`` is None)."""
    name, values = grid["rows"]
    key = json.dumps(dict(model=grid["model"], params=grid["params"], rows=name,
                          values=[float(v) for v in values],
                          omega=[float(w) for w in grid["omega"]], settings=settings,
                          source=_source_hash()), sort_keys=True)
    path = None if cache is None else (
        cache / f"reference-{hashlib.sha256(key.encode()).hexdigest()[:20]}.npz")
    if reuse and path is not None and path.exists():
        with np.load(path) as f:
            if str(f["key"]) == key:
                return {k: f[k] for k in KEEP}, float(f["cpu"]), True
    res, cpu = run_grid(pool, grid, settings)
    if path is not None:
        cache.mkdir(parents=True, exist_ok=True)
        tmp = path.with_suffix(f".{os.getpid()}.npz")
        np.savez(tmp, cpu=cpu, key=key, **res)
        tmp.replace(path)
    return res, cpu, False


def _row(args):
    model, params, name, value, omega, integ, thr = args
    t = time.process_time()
    res = run_chunk(model, params, {name: np.array([value]), "mesh_frequency": omega[None, :]},
                    integration=Integration(**integ), thresholds=Thresholds(**thr))
    return {k: v[0] for k, v in res.variables().items() if k in KEEP}, time.process_time() - t


def run_grid(pool, grid: dict, integ: dict, thr: dict | None = None) -> tuple[dict, float]:
    """Results of every point (arrays rows x frequencies) and the CPU seconds they took."""
    name, values = grid["rows"]
    jobs = [(grid["model"], grid["params"], name, float(v), grid["omega"], integ, thr or {})
            for v in values]
    out = pool.map(_row, jobs)
    res = {k: np.stack([o[0][k] for o in out]) for k in out[0][0]}
    return res, sum(o[1] for o in out)


def lone_labels(regime: np.ndarray, rows_too: bool) -> np.ndarray:
    """Points whose label differs from each of their neighbours along mesh_frequency (and, with
    ``rows_too``, along the row axis too): the labels a grid-neighbour check would flag."""
    lone = np.ones(regime.shape, dtype=bool)
    axes = (0, 1) if rows_too else (1,)
    for axis in axes:
        n = regime.shape[axis]
        for shift in (-1, 1):
            other = np.roll(regime, shift, axis=axis)
            differs = other != regime
            edge = [slice(None)] * 2
            edge[axis] = 0 if shift == 1 else n - 1  # no neighbour there: not a match
            differs[tuple(edge)] = True
            lone &= differs
    return lone


def threshold_flag(score: np.ndarray, wrong: np.ndarray, among: np.ndarray) -> dict:
    """The best one-sided threshold on ``score`` as a flag of the labels ``among``: how many of
    them it must flag (lowest scores first) to flag every wrong one. A label's own metric would
    make a useful flag only if that number were close to the number of wrong labels."""
    s, w = score[among], wrong[among]
    need = 0
    if w.any():
        ranks = np.argsort(np.argsort(s, kind="stable"), kind="stable")  # 0 = lowest score
        need = int(ranks[w].max()) + 1
    return dict(labels=int(among.sum()), wrong=int(w.sum()), must_flag=need)


def compare(ref: dict, new: dict, robust: np.ndarray | None = None,
            lle_ref: dict | None = None) -> dict:
    """``new`` against ``ref``; ``robust``: a mask of the points also counted apart;
    ``lle_ref``: a longer LLE reference, the LLE also compared with."""
    a, b = ref["regime"].ravel(), new["regime"].ravel()
    wrong = a != b
    status = new["status"].ravel()
    extra = {}
    if robust is not None:
        r = robust.ravel()
        extra = dict(robust_points=int(r.sum()), robust_wrong=int((wrong & r).sum()),
                     robust_wrong_flagged=int((wrong & r & (status != 0)).sum()))
    if lle_ref is not None:
        sel = (lle_ref["regime"].ravel() == REGIMES.index("chaotic")) & (
            b == REGIMES.index("chaotic"))
        long_rel = np.abs(new["lle"].ravel()[sel] / lle_ref["lle"].ravel()[sel] - 1)
        extra.update(lle_long_median_rel_diff=float(np.median(long_rel)) if sel.any()
                     else float("nan"), lle_long_points=int(sel.sum()))
    both = (a == REGIMES.index("chaotic")) & (b == REGIMES.index("chaotic"))
    rel = np.abs(new["lle"].ravel()[both] - ref["lle"].ravel()[both]) / np.abs(
        ref["lle"].ravel()[both])
    confusion = np.zeros((len(REGIMES), len(REGIMES)), dtype=int)
    np.add.at(confusion, (a, b), 1)
    # the step's accuracy on an orbit: DTE statistics of the points both call period 1
    orbit = ((a == REGIMES.index("periodic")) & (b == REGIMES.index("periodic"))
             & (ref["period"].ravel() == 1) & (new["period"].ravel() == 1))
    rms_rel = np.abs(new["dte_rms"].ravel()[orbit] / ref["dte_rms"].ravel()[orbit] - 1)
    mean_abs = np.abs(new["dte_mean"].ravel()[orbit] - ref["dte_mean"].ravel()[orbit])
    used = new["transient_periods_used"].ravel()
    chaotic = b == REGIMES.index("chaotic")

    def q(x, p):
        return float(np.percentile(x, p)) if x.size else float("nan")

    lone = {k: lone_labels(new["regime"], rows_too=k == "all").ravel() for k in ("f", "all")}
    extra.update(lone_f=int(lone["f"].sum()), lone_f_wrong=int((lone["f"] & wrong).sum()),
                 lone_all=int(lone["all"].sum()),
                 lone_all_wrong=int((lone["all"] & wrong).sum()))
    # a label's own exponent as a flag: chaotic labels with the smallest exponents, orbits
    # (a period found) with the exponents nearest zero (closest to a bifurcation)
    lle = np.nan_to_num(new["lle"].ravel(), nan=np.inf)
    extra.update(lle_flag_chaotic=threshold_flag(lle, wrong, chaotic),
                 lle_flag_orbit=threshold_flag(np.abs(lle), wrong,
                                               new["period"].ravel() > 0))
    return dict(points=int(a.size), agreement=float((~wrong).mean()), wrong=int(wrong.sum()),
                wrong_flagged=int((status[wrong] != 0).sum()),
                not_ok=int((status != 0).sum()),
                lle_median_rel_diff=float(np.median(rel)) if rel.size else float("nan"),
                both_chaotic=int(both.sum()), confusion=confusion.tolist(),
                orbit_points=int(orbit.sum()), orbit_rms_rel_median=q(rms_rel, 50),
                orbit_rms_rel_max=q(rms_rel, 100), orbit_mean_abs_median=q(mean_abs, 50),
                orbit_mean_abs_max=q(mean_abs, 100),
                chaotic_before_last_median=q(used[chaotic], 50), **extra)


def disagreements(grid: dict, ref: dict, new: dict, sample_periods: int,
                  own_ref: dict | None = None, robust: np.ndarray | None = None) -> list[list]:
    """One row per point whose label differs from the reference's (with the label of the
    reference at the run's own step, and whether the point is step-robust, when known)."""
    name, values = grid["rows"]
    rows = []

    def lab(r, i, j):
        per = int(r["period"][i, j])
        return REGIMES[r["regime"][i, j]] + (f" ({per})" if per > 1 else "")

    for i, j in zip(*np.nonzero(ref["regime"] != new["regime"]), strict=True):
        rows.append([f"{values[i]:.3g}", f"{grid['omega'][j]:.4f}", lab(ref, i, j),
                     lab(new, i, j),
                     STATUS[int(new["status"][i, j])],
                     f"{new['lle'][i, j]:.4f} ± {new['lle_error'][i, j]:.4f}",
                     f"{ref['lle'][i, j]:.4f} ± {ref['lle_error'][i, j]:.4f}",
                     int(new["transient_periods_used"][i, j]) + sample_periods,
                     lab(own_ref, i, j) if own_ref is not None else "-",
                     ("yes" if robust[i, j] else "no") if robust is not None else "-"])
    return rows


DISAGREE_HEAD = ["row value", "mesh_frequency", "reference", "run", "status", "LLE ± error",
                 "reference LLE ± error", "periods used", "reference at the run's step",
                 "step-robust"]


def confusion_table(conf: list[list[int]]) -> str:
    used = [i for i in range(len(REGIMES)) if any(conf[i]) or any(r[i] for r in conf)]
    return C.md_table(["reference \\ run"] + [REGIMES[j] for j in used],
                      [[REGIMES[i]] + [conf[i][j] for j in used] for i in used])


def run_row(what: str, c: dict, own: dict | None) -> list:
    """A row of the table: against the reference, its own step's reference, the robust points."""
    row = [what, f"{100 * c['agreement']:.1f} %", f"{c['wrong']} of {c['points']}",
           f"{c['wrong_flagged']} of {c['wrong']}", f"{c['not_ok']}",
           f"{100 * c['lle_median_rel_diff']:.1f} % ({c['both_chaotic']})"]
    row.append(f"{own['wrong']} ({own['wrong_flagged']} not ok)" if own else "-")
    row.append(f"{c['robust_wrong']} of {c['robust_points']} ({c['robust_wrong_flagged']} not "
               "ok)" if "robust_points" in c else "-")
    row.append(f"{100 * c['lle_long_median_rel_diff']:.1f} % ({c['lle_long_points']})"
               if "lle_long_points" in c else "-")
    return row


def main() -> None:
    p = C.parser(__doc__.split("\n")[0])
    p.add_argument("--rounds", type=int, default=3, help="interleaved cost rounds (default 3)")
    p.add_argument("--no-steps", action="store_true",
                   help="skip the step-convergence study (and the step-robust points)")
    p.add_argument("--candidate", action="append", default=[], metavar="[NAME:]SPEC",
                   help="candidate settings name=value,... over the defaults (repeatable)")
    p.add_argument("--grids", default="1,2,3", help="which grids, e.g. 1,2 (default 1,2,3)")
    p.add_argument("--lle-reference", type=int, default=4096, metavar="PERIODS",
                   help="sampled periods of the longer LLE reference (default 4096; 0: none)")
    p.add_argument("--cache", type=Path, default=CACHE, metavar="DIR",
                   help=f"directory of the cached reference results (default {CACHE})")
    p.add_argument("--no-cache", action="store_true",
                   help="recompute the references (and overwrite their cache files)")
    args = p.parse_args()
    candidates = [parse_candidate(c) for c in args.candidate]
    chosen = {int(g) for g in args.grids.split(",")}
    reuse = not args.no_cache
    lle_periods = min(args.lle_reference, 128) if args.smoke else args.lle_reference
    cache = None if args.smoke else args.cache  # a smoke run leaves no files behind
    if args.wait_quiet:
        C.wait_quiet(args.wait_quiet)
    started = time.time()
    defaults = Integration()
    rounds = 1 if args.smoke else args.rounds
    smoke_cut = dict(transient_periods=40, sample_periods=64, max_period=8)
    figures: dict = {"defaults": {**defaults.as_dict(), **Thresholds().as_dict()},
                     "candidates": {n: {**i, **t} for n, i, t in candidates}, "grids": []}
    sections = []
    # the runs evaluated like the defaults: (name, Integration and Thresholds overrides)
    runs = [("defaults", smoke_cut if args.smoke else {}, {})]
    runs += [(n, dict(smoke_cut, **i) if args.smoke else i, t) for n, i, t in candidates]
    budget_notes = [b for n, i, _ in runs[1:] if (b := budget_note(n, i))]
    for b in budget_notes:
        print("warning:", b, file=sys.stderr)
    with C.ForeignCPU() as foreign, get_context("fork").Pool(2) as pool:
        run_grid(pool, grids(True)[0], dict(steps_per_period=16, **smoke_cut))  # warm numba
        for number, grid in enumerate(grids(args.smoke), 1):
            if number not in chosen:
                continue
            ref_settings = dict(REFERENCE, **(dict(smoke_cut, transient_periods=200)
                                              if args.smoke else {}))
            ref, ref_cpu, cached = cached_reference(pool, grid, ref_settings, reuse,
                                                    cache)
            prev_integ = dict(PREVIOUS, **(smoke_cut if args.smoke else {}))
            ratios = {name: [] for name, _, _ in runs}
            results, old, t_old = {}, None, None
            for _ in range(rounds):  # interleaved: previous, the runs, previous, the runs, ...
                old, t_old = run_grid(pool, grid, prev_integ, PREVIOUS_THRESHOLDS)
                for name, integ, thr in runs:
                    results[name], t_new = run_grid(pool, grid, integ, thr)
                    ratios[name].append(t_new / t_old)
            steps, step_refs, robust = {}, {}, None
            if not args.no_steps and not args.smoke:
                for spp in STEP_STUDY:
                    step_refs[spp] = cached_reference(pool, grid, dict(REFERENCE,
                                                                       steps_per_period=spp),
                                                      reuse, cache)[0]
                    steps[spp] = compare(ref, step_refs[spp])
                robust = np.all([step_refs[spp]["regime"] == ref["regime"]
                                 for spp in ROBUST_STEPS], axis=0)
            # the long reference at a run's own step (the same trajectory, only longer)
            own, own_refs = {}, {}
            for name, integ, _ in runs:
                spp = Integration(**integ).steps_per_period
                if spp != ref_settings["steps_per_period"]:
                    own_ref = step_refs.get(spp) or cached_reference(
                        pool, grid, dict(ref_settings, steps_per_period=spp), reuse,
                        cache)[0]
                    own[name] = compare(own_ref, results[name])
                    own_refs[name] = own_ref
            # the LLE against a longer sampled window (the reference's own scatter halved)
            lle_ref = lle_cpu = None
            if lle_periods:
                lle_ref, lle_cpu, _ = cached_reference(
                    pool, grid, dict(ref_settings, sample_periods=lle_periods), reuse, cache)
            comp = {name: compare(ref, res, robust, lle_ref) for name, res in results.items()}
            c_new, c_old = comp["defaults"], compare(ref, old, robust, lle_ref)
            # the reference's own LLE scatter: its exponent against the longer one's, the
            # median difference that an exact exponent would still show against it
            ref_scatter = compare(lle_ref, ref) if lle_ref is not None else None
            g = dict(label=grid["label"], new=c_new, previous=c_old,
                     cost_ratio_median=float(np.median(ratios["defaults"])),
                     cost_ratio_min=float(min(ratios["defaults"])),
                     cost_ratio_max=float(max(ratios["defaults"])),
                     reference_cpu_per_point_ms=1e3 * ref_cpu / c_new["points"],
                     reference_cached=cached,
                     lle_reference_periods=lle_periods,
                     lle_reference_cpu_per_point_ms=(1e3 * lle_cpu / c_new["points"]
                                                     if lle_cpu is not None else None),
                     previous_cpu_per_point_ms=1e3 * t_old / c_new["points"],
                     own_step=own,
                     candidates={name: dict(comp[name],
                                            cost_ratio_median=float(np.median(ratios[name])),
                                            cost_ratio_min=float(min(ratios[name])),
                                            cost_ratio_max=float(max(ratios[name])))
                                 for name, _, _ in runs[1:]})
            if steps:
                g["steps"] = steps
            if ref_scatter is not None:
                g["reference_lle_scatter"] = dict(
                    median_rel_diff=ref_scatter["lle_median_rel_diff"],
                    points=ref_scatter["both_chaotic"])
            figures["grids"].append(g)
            rows = [run_row(name, comp[name], own.get(name)) for name, _, _ in runs]
            rows.insert(1, run_row("previous defaults (256 / 500 / 256)", c_old, None))
            body = C.md_table(["settings", "label agreement", "labels that differ",
                               "of those not ok", "points not ok",
                               "median rel. LLE difference (points)",
                               "differ from the reference at its step",
                               "differ on step-robust points",
                               f"median rel. LLE difference, {lle_periods}-period reference"],
                              rows)
            body += (f"\n\nCost per point of the defaults / previous defaults: "
                     f"**{g['cost_ratio_median']:.3f}** (median of {rounds} interleaved "
                     f"rounds, range {g['cost_ratio_min']:.3f}-{g['cost_ratio_max']:.3f}); "
                     f"previous defaults {g['previous_cpu_per_point_ms']:.1f} ms of CPU per "
                     f"point, reference {g['reference_cpu_per_point_ms']:.1f} ms"
                     f"{' (cached)' if cached else ''}.\n\n")
            if candidates:
                body += ("Every run against the reference: cost per point / the previous "
                         f"defaults' (median and range of {rounds} interleaved rounds), periods "
                         "before the last window of its chaotic points (median), and the DTE "
                         "rms (relative) and mean (absolute, half-backlash units) of the points "
                         "both call period 1 (median / max):\n\n" + C.md_table(
                             ["settings", "cost ratio", "range", "chaotic: periods before last",
                              "period 1 points", "DTE rms rel. diff", "DTE mean abs. diff"],
                             [[name, f"{np.median(ratios[name]):.3f}",
                               f"{min(ratios[name]):.3f}-{max(ratios[name]):.3f}",
                               f"{comp[name]['chaotic_before_last_median']:.0f}",
                               comp[name]["orbit_points"],
                               f"{comp[name]['orbit_rms_rel_median']:.1e} / "
                               f"{comp[name]['orbit_rms_rel_max']:.1e}",
                               f"{comp[name]['orbit_mean_abs_median']:.1e} / "
                               f"{comp[name]['orbit_mean_abs_max']:.1e}"]
                              for name, _, _ in runs]) + "\n\n")
            if ref_scatter is not None and ref_scatter["both_chaotic"]:
                body += (f"The reference's own LLE scatter: its {ref_settings['sample_periods']}"
                         f"-period exponent against the {lle_periods}-period one, median "
                         f"relative difference {100 * ref_scatter['lle_median_rel_diff']:.1f} % "
                         f"({ref_scatter['both_chaotic']} points both call chaotic): an exact "
                         "exponent would still differ from the reference by about this much."
                         "\n\n")
            body += (f"Grid neighbours as a flag (the defaults): {c_new['lone_f']} labels "
                     f"differ from both mesh-frequency neighbours, {c_new['lone_f_wrong']} of "
                     f"the {c_new['wrong']} that differ from the reference among them; "
                     f"{c_new['lone_all']} differ from all their neighbours, "
                     f"{c_new['lone_all_wrong']} of the {c_new['wrong']} among them.\n\n")
            fc, fo = c_new["lle_flag_chaotic"], c_new["lle_flag_orbit"]
            if fc["wrong"] or fo["wrong"]:
                body += ("The exponent as a flag (the defaults): to flag the "
                         f"{fc['wrong']} wrong chaotic labels a threshold on the LLE must "
                         f"flag {fc['must_flag']} of the {fc['labels']} chaotic labels "
                         f"(smallest exponents first); to flag the {fo['wrong']} wrong "
                         f"periodic or subharmonic labels, {fo['must_flag']} of the "
                         f"{fo['labels']} (exponents nearest zero first).\n\n")
            body += ("Defaults against the reference (rows: reference label, columns: "
                     "defaults):\n\n" + confusion_table(c_new["confusion"]))
            body += ("\n\nPrevious defaults against the reference:\n\n"
                     + confusion_table(c_old["confusion"]))
            for name, _, _ in runs[1:]:
                body += (f"\n\nCandidate {name} against the reference:\n\n"
                         + confusion_table(comp[name]["confusion"]))
            if candidates:
                for name, integ, _ in runs:
                    dis = disagreements(grid, ref, results[name],
                                        Integration(**integ).sample_periods,
                                        own_refs.get(name), robust)
                    if dis:
                        body += (f"\n\nPoints where {name} differs from the reference "
                                 f"({grid['rows'][0]}; periods used: all, the last window "
                                 "included):\n\n" + C.md_table(DISAGREE_HEAD, dis))
            if steps:
                body += "\n\nStep convergence: the reference's lengths at other steps, " \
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
        f"LLE reference: the reference with {lle_periods} sampled periods (0: none); the "
        "step-robust points: the 128-, 256- and 512-step references agree (step study)",
        "cost: process CPU seconds of run_chunk over the grid (two worker processes), the "
        "defaults and the previous defaults interleaved in this run",
        f"workers {workers.__name__} from {Path(workers.__file__).parent}",
    ]
    notes[2:2] = [f"candidate {n}: "
                  + ", ".join(f"{k}={v}" for k, v in {**i, **t}.items()) + " (over the defaults)"
                  for n, i, t in candidates] + budget_notes
    C.write_results(args.out, "convergence", title="Label convergence against a long reference",
                    sections=sections, notes=notes, figures=figures, started=started,
                    foreign=foreign.as_dict(), smoke=args.smoke)


if __name__ == "__main__":
    main()
