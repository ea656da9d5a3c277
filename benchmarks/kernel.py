"""Kernel speed: seconds per default ``gear6dof`` point, compiled kernel vs scipy ``solve_ivp``.

Both sides do the same work on one core: 256 steps per mesh period (kernel), 500 transient +
256 sampled mesh periods, a stroboscopic Poincare sample every period and the largest Lyapunov
exponent over the sampled window, measured side by side in one run.

- kernel: :func:`workers.run_chunk` on a chunk of 64 default points (``mesh_frequency`` spread
  over [0.3, 2.5]), numba warm (one tiny chunk first), best of ``--repeats``; the time includes
  the whole analysis (period, spectrum, classification).
- scipy: a straightforward implementation of the same equations (docs/model.md, the coefficients of
  ``tests/naive.py``): one ``solve_ivp`` call per mesh period (DOP853, rtol 1e-8, atol 1e-10),
  the phase taken from the time inside the right-hand side, the LLE from the tangent equation
  renormalised every period. Timed on 2 points (a periodic and a chaotic one), since it is slow.
  For reference also ``tests/naive.py`` itself (pieces between coefficient switches, backlash
  boundaries as events) at the same tolerances on one point.

Usage (from the repository root)::

    python benchmarks/kernel.py            # the full measurement (a few minutes)
    python benchmarks/kernel.py --smoke    # tiny settings, seconds

Writes ``benchmarks/results/kernel.md`` and ``kernel.json`` (see ``_common.py``).
"""

from __future__ import annotations

import os

# one core, one thread: set before numpy / numba are imported
for _var in ("NUMBA_NUM_THREADS", "OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import math  # noqa: E402
import sys  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402
from scipy.integrate import solve_ivp  # noqa: E402

_HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(_HERE))
sys.path.insert(0, str(_HERE.parent / "tests"))

import _common  # noqa: E402
import naive  # noqa: E402

import workers  # noqa: E402

TARGET = 300.0


def _pin_one_core() -> tuple[int, set[int]]:
    """Restrict this process to one CPU; returns its number and the previous CPU set."""
    before = os.sched_getaffinity(0)
    cpu = min(before)
    os.sched_setaffinity(0, {cpu})
    return cpu, before


def _plain_rhs(m: naive.Model):
    """Right-hand side of state + tangent (20 components) with the phase taken from t."""
    T, d, xi_p = m.period, m.eps - 1.0, m.xi_p
    mu, ks, kd = m.mu, m.kappa_s, m.kappa_d
    c1, k1, c2, k2 = 2 * m.zeta_b1 * m.wb1, m.wb1**2, 2 * m.zeta_b2 * m.wb2, m.wb2**2
    r1, r2, z2, load = m.r1, m.r2, 2 * m.zeta_h, m.load
    ea, eb, omega = m.eta_a, m.eta_b, m.omega
    ste = list(enumerate(m.ste, start=1))

    def rhs(t, y):
        s = (t / T) % 1.0
        double = s < d
        kap = kd if double else ks
        w0, w1 = (0.5, 0.5) if double else (1.0, 0.0)
        l0 = -1.0 if s < xi_p else 1.0
        l1 = -1.0 if s + 1.0 < xi_p else 1.0
        phi = mu * (l0 * w0 + l1 * w1)
        psi = mu * (l0 * w0 * (ea + eb * s) + l1 * w1 * (ea + eb * (s + 1.0)))
        e = de = 0.0
        for j, ej in ste:
            e += ej * math.cos(2 * math.pi * j * s)
            de -= ej * j * omega * math.sin(2 * math.pi * j * s)
        x = y[1] - y[3] + y[4] - e
        xd = y[6] - y[8] + y[9] - de
        f = x - 1.0 if x > 1.0 else (x + 1.0 if x < -1.0 else 0.0)
        force = kap * f + z2 * xd
        out = np.empty_like(y)
        out[0:5] = y[5:10]
        out[5] = -c1 * y[5] - k1 * y[0] + r1 * phi * force
        out[6] = -c1 * y[6] - k1 * y[1] - r1 * force
        out[7] = -c2 * y[7] - k2 * y[2] - r2 * phi * force
        out[8] = -c2 * y[8] - k2 * y[3] + r2 * force
        out[9] = load - force - psi * force
        if y.size > 10:
            t_ = y[10:]
            slope = kap if abs(x) > 1.0 else 0.0
            df = slope * (t_[1] - t_[3] + t_[4]) + z2 * (t_[6] - t_[8] + t_[9])
            out[10:15] = t_[5:10]
            out[15] = -c1 * t_[5] - k1 * t_[0] + r1 * phi * df
            out[16] = -c1 * t_[6] - k1 * t_[1] - r1 * df
            out[17] = -c2 * t_[7] - k2 * t_[2] - r2 * phi * df
            out[18] = -c2 * t_[8] - k2 * t_[3] + r2 * df
            out[19] = -df - psi * df
        return out

    return rhs


def plain_scipy_point(params: dict, transient: int, samples: int, *, method: str = "DOP853",
                      rtol: float = 1e-8, atol: float = 1e-10) -> dict:
    """The straightforward scipy loop: Poincare DTE samples and the LLE of one point."""
    m = naive.make_model("gear6dof", params)
    rhs = _plain_rhs(m)
    T = m.period
    y = naive.initial_state(m, float(params.get("x0", 1.0)), float(params.get("v0", 0.0)),
                            static_bearings=True)
    for n in range(transient):
        y = solve_ivp(rhs, (n * T, (n + 1) * T), y, method=method, rtol=rtol, atol=atol).y[:, -1]
    z = np.concatenate([y, np.full(10, 1.0 / math.sqrt(10.0))])
    dte, logs = np.empty(samples), np.empty(samples)
    for k in range(samples):
        n = transient + k
        dte[k] = naive.dte(m, z[:10], 0.0)
        z = solve_ivp(rhs, (n * T, (n + 1) * T), z, method=method, rtol=rtol, atol=atol).y[:, -1]
        g = np.linalg.norm(z[10:])
        logs[k] = math.log(g)
        z[10:] /= g
    return {"poincare_dte": dte, "lle": float(np.mean(logs) / T)}


def naive_point(params: dict, transient: int, samples: int, *, rtol: float = 1e-8,
                atol: float = 1e-10) -> dict:
    """tests/naive.py at the same tolerances: pieces between switches, events at X = +-1."""
    m = naive.make_model("gear6dof", params)
    y0 = naive.initial_state(m, float(params.get("x0", 1.0)), float(params.get("v0", 0.0)),
                             static_bearings=True)
    lle, _, section = naive.lle(m, y0, transient, samples, rtol=rtol, atol=atol, states=True)
    return {"poincare_dte": naive.dte(m, section), "lle": lle}


def main(argv: list[str] | None = None) -> int:
    p = _common.parser(__doc__.splitlines()[0])
    p.add_argument("--repeats", type=int, default=3, help="kernel chunk repeats (best of)")
    args = p.parse_args(argv)
    started = time.time()
    cpu, all_cpus = _pin_one_core()
    if args.wait_quiet:
        _common.wait_quiet(args.wait_quiet)
    if args.smoke:
        steps, transient, samples, max_period, chunk = 64, 20, 32, 16, 4
        baseline_omegas, naive_omegas = (0.9,), (0.9,)
    else:
        steps, transient, samples, max_period, chunk = 256, 500, 256, 32, 64
        baseline_omegas, naive_omegas = (0.9, 1.5), (0.9,)
    # fixed lengths, as the scipy baselines run them (no convergence windows, no adaptive
    # transient): the previous defaults' protocol, whatever the defaults are now
    integration = workers.Integration(steps_per_period=steps, transient_periods=transient,
                                      sample_periods=samples, max_period=max_period, lle=True,
                                      converge=False, adaptive_transient=False)
    omegas = np.linspace(0.3, 2.5, chunk)

    with _common.ForeignCPU() as foreign:
        # warm the numba kernel, then time the chunk
        workers.run_chunk("gear6dof", None, {"mesh_frequency": omegas[:2]},
                          integration=workers.Integration(steps_per_period=16,
                                                          transient_periods=2, sample_periods=8,
                                                          max_period=4,
                                                          spectrum_samples_per_period=16))
        chunk_seconds, result = _common.best_of(
            args.repeats, lambda: workers.run_chunk("gear6dof", None, {"mesh_frequency": omegas},
                                                    integration=integration))
        kernel_per_point = chunk_seconds / chunk

        baseline = []
        for omega in baseline_omegas:
            t0 = time.perf_counter()
            out = plain_scipy_point({"mesh_frequency": omega}, transient, samples)
            baseline.append((omega, time.perf_counter() - t0, out))
        naive_runs = []
        for omega in naive_omegas:
            t0 = time.perf_counter()
            out = naive_point({"mesh_frequency": omega}, transient, samples)
            naive_runs.append((omega, time.perf_counter() - t0, out))

    os.sched_setaffinity(0, all_cpus)  # the machine description lists every usable core
    plain_per_point = float(np.mean([s for _, s, _ in baseline]))
    naive_per_point = float(np.mean([s for _, s, _ in naive_runs]))
    ratio = plain_per_point / kernel_per_point
    # accuracy cross-check at the periodic point: kernel vs the two scipy implementations
    solo = workers.run_point("gear6dof", {"mesh_frequency": baseline_omegas[0]},
                             integration=integration)
    diff_plain = float(np.max(np.abs(solo.poincare_dte - baseline[0][2]["poincare_dte"])))
    diff_naive = float(np.max(np.abs(solo.poincare_dte - naive_runs[0][2]["poincare_dte"])))

    rows = [[f"workers.run_chunk (numba RK4, {steps} steps/period, chunk of {chunk})",
             kernel_per_point, 1.0, float(solo.lle)]]
    for omega, sec, out in baseline:
        rows.append([f"scipy solve_ivp DOP853 rtol 1e-8, one call per period (Omega={omega})",
                     sec, sec / kernel_per_point, out["lle"]])
    for omega, sec, out in naive_runs:
        rows.append([f"tests/naive.py DOP853 rtol 1e-8, pieces + events (Omega={omega})",
                     sec, sec / kernel_per_point, out["lle"]])
    table = _common.md_table(["implementation", "seconds per point", "x kernel time", "LLE"],
                             rows)
    headline = _common.md_table(
        ["kernel s/point", "scipy s/point", "speed-up", "target", "met"],
        [[kernel_per_point, plain_per_point, ratio, f">= {TARGET:.0f}x",
          "yes" if ratio >= TARGET else "no"]])
    regimes = {workers.REGIMES[c]: int(np.sum(result.regime == c))
               for c in np.unique(result.regime) if c >= 0}
    notes = [
        f"settings: {steps} steps per mesh period (kernel), {transient} transient + {samples} "
        f"sampled mesh periods, LLE on, max_period {max_period}; default gear6dof parameters",
        f"kernel chunk: {chunk} points, mesh_frequency linspace(0.3, 2.5, {chunk}); best of "
        f"{args.repeats}; regimes in the chunk: {regimes}",
        f"scipy baseline: mean over Omega = {', '.join(map(str, baseline_omegas))}; "
        f"tests/naive.py: {naive_per_point:.3g} s per point "
        f"({naive_per_point / kernel_per_point:.0f}x the kernel)",
        f"accuracy at Omega={baseline_omegas[0]} (period-1): max |Poincare DTE kernel - scipy| "
        f"= {diff_plain:.1e} (plain loop), {diff_naive:.1e} (naive.py)",
        f"one core: pinned to CPU {cpu} (sched_setaffinity), NUMBA_NUM_THREADS=1",
    ]
    figures = {"kernel_seconds_per_point": kernel_per_point,
               "scipy_seconds_per_point": plain_per_point,
               "naive_seconds_per_point": naive_per_point, "speedup": ratio,
               "target": TARGET, "chunk": chunk, "steps_per_period": steps,
               "transient_periods": transient, "sample_periods": samples,
               "accuracy_plain": diff_plain, "accuracy_naive": diff_naive}
    _common.write_results(args.out, "kernel", title="Kernel speed: gear6dof point, one core",
                          sections=[("Headline", headline), ("Per implementation", table)],
                          notes=notes, figures=figures, started=started,
                          foreign=foreign.as_dict(),
                          smoke=args.smoke)
    return 0


if __name__ == "__main__":
    sys.exit(main())
