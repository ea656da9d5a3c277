"""Shared helpers of the benchmark scripts: options, machine description, timing, tables.

Every script takes ``--smoke`` (a tiny version that only checks that it runs and writes its
table) and ``--out DIR`` (where the table goes, default ``benchmarks/results``), and writes
``DIR/NAME.md`` (the table, the machine, the date and the command) and ``DIR/NAME.json`` (the
same figures, machine-readable, for :mod:`run_all`).

The benchmarks are not pass/fail: they print and store what they measured, with the targets of
issue 5 next to it. Because the machine may be shared, each table also records how much CPU
other processes used while it was measured (``foreign CPU``).
"""

from __future__ import annotations

import argparse
import contextlib
import datetime as _dt
import json
import os
import platform
import shlex
import statistics
import sys
import threading
import time
from collections.abc import Callable, Iterable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

__all__ = [
    "RESULTS",
    "parser",
    "machine",
    "command_line",
    "md_table",
    "write_results",
    "ForeignCPU",
    "PeakRSS",
    "best_of",
    "wait_quiet",
    "warm_worker",
    "fmt",
]

#: Default output directory of the tables.
RESULTS = Path(__file__).resolve().parent / "results"
_REPO = Path(__file__).resolve().parent.parent


def parser(description: str) -> argparse.ArgumentParser:
    """The common command-line options (``--smoke``, ``--out``, ``--wait-quiet``)."""
    p = argparse.ArgumentParser(description=description)
    p.add_argument("--smoke", action="store_true",
                   help="a tiny version that finishes in seconds (checks that it runs)")
    p.add_argument("--out", type=Path, default=RESULTS, metavar="DIR",
                   help=f"directory of the result table (default {RESULTS.relative_to(_REPO)})")
    p.add_argument("--wait-quiet", type=float, default=0.0, metavar="SECONDS",
                   help="first wait up to this long for other processes to leave the CPUs idle")
    return p


def _processor() -> str:
    name = platform.processor()
    with contextlib.suppress(OSError):
        with open("/proc/cpuinfo", encoding="utf-8") as fh:
            for line in fh:
                if line.startswith("model name"):
                    model = line.split(":", 1)[1].strip()
                    return f"{model} ({name})" if name and name not in model else model
    return name or "unknown"


def machine() -> dict[str, Any]:
    """platform.platform(), processor, cores, memory and the versions that matter."""
    import dask
    import distributed
    import numba
    import psutil
    import zarr

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count()
    return {
        "platform": platform.platform(),
        "processor": _processor(),
        "nproc": usable,
        "cpu_count": os.cpu_count(),
        "memory_gib": round(psutil.virtual_memory().total / 2**30, 1),
        "python": platform.python_version(),
        "numpy": np.__version__,
        "numba": numba.__version__,
        "dask": dask.__version__,
        "distributed": distributed.__version__,
        "zarr": zarr.__version__,
    }


def command_line() -> str:
    """The command that is running, as typed from the repository root."""
    script = Path(sys.argv[0]).resolve()
    with contextlib.suppress(ValueError):
        script = script.relative_to(_REPO)
    return " ".join(["python", shlex.quote(str(script)), *map(shlex.quote, sys.argv[1:])])


def fmt(value: Any, digits: int = 3) -> str:
    """A table cell: floats to ``digits`` significant figures, the rest as str."""
    if isinstance(value, (float, np.floating)):
        if not np.isfinite(value):
            return "n/a"
        v = float(value)
        if v != 0 and (abs(v) >= 10 ** (digits + 2) or abs(v) < 1e-3):
            return f"{v:.{digits - 1}e}"
        return f"{v:.{digits}g}" if abs(v) < 10**digits else f"{v:.0f}"
    return str(value)


def md_table(headers: Sequence[str], rows: Iterable[Sequence[Any]]) -> str:
    """A GitHub markdown table."""
    lines = ["| " + " | ".join(headers) + " |",
             "|" + "|".join("---:" if i else "---" for i in range(len(headers))) + "|"]
    for row in rows:
        lines.append("| " + " | ".join(fmt(c) for c in row) + " |")
    return "\n".join(lines)


def write_results(out: Path, name: str, *, title: str, sections: Sequence[tuple[str, str]],
                  notes: Sequence[str], figures: dict[str, Any], started: float,
                  foreign: dict[str, float] | None = None, smoke: bool = False) -> Path:
    """Write ``out/NAME.md`` (title, sections, notes, machine, date, command) and NAME.json.

    Parameters
    ----------
    sections : sequence of (heading, markdown)
        The tables (from :func:`md_table`) with their headings.
    notes : sequence of str
        Settings and caveats, one bullet each.
    figures : dict
        The headline numbers, stored in the JSON for :mod:`run_all`.
    started : float
        ``time.time()`` at the start of the benchmark.
    foreign : dict, optional
        What :class:`ForeignCPU` measured over the benchmark.
    """
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    mach = machine()
    date = _dt.datetime.now(_dt.UTC).isoformat(timespec="seconds")
    wall = time.time() - started
    parts = [f"# {title}", ""]
    if smoke:
        parts += ["**Smoke run** (tiny settings, only checks that the script runs; the figures "
                  "mean nothing).", ""]
    for heading, body in sections:
        parts += [f"## {heading}", "", body, ""]
    if notes:
        parts += ["## Settings and notes", ""] + [f"- {n}" for n in notes] + [""]
    parts += [
        "## Machine and command", "",
        f"- machine: `{mach['platform']}`, {mach['processor']}, nproc {mach['nproc']}, "
        f"{mach['memory_gib']} GiB",
        f"- software: Python {mach['python']}, numpy {mach['numpy']}, numba {mach['numba']}, "
        f"dask {mach['dask']}, distributed {mach['distributed']}, zarr {mach['zarr']}",
        f"- date: {date} (took {wall:.0f} s)",
        f"- command: `{command_line()}` (from the repository root)",
    ]
    if foreign is not None:
        parts.append(
            f"- other processes on the machine used {foreign['core_seconds']:.1f} core-seconds "
            f"during the {foreign['seconds']:.0f} s run ({100 * foreign['fraction']:.0f} % of "
            f"the {mach['nproc']} cores; this benchmark used {foreign['own_core_seconds']:.1f}, "
            f"the hypervisor stole {foreign['steal_seconds']:.1f}); figures taken while the "
            "machine was shared are low")
    text = "\n".join(parts) + "\n"
    md = out / f"{name}.md"
    md.write_text(text, encoding="utf-8")
    doc = {"name": name, "title": title, "smoke": smoke, "date": date, "seconds": wall,
           "command": command_line(), "machine": mach, "foreign_cpu": foreign,
           "figures": figures}
    (out / f"{name}.json").write_text(json.dumps(doc, indent=2, default=float) + "\n",
                                      encoding="utf-8")
    print(text)
    return md


def _own_cpu_seconds() -> float:
    """CPU seconds of this process and all its descendants, alive or already reaped."""
    import resource

    import psutil

    total = 0.0
    for who in (resource.RUSAGE_SELF, resource.RUSAGE_CHILDREN):
        ru = resource.getrusage(who)
        total += ru.ru_utime + ru.ru_stime
    with contextlib.suppress(psutil.Error):
        for child in psutil.Process().children(recursive=True):
            with contextlib.suppress(psutil.Error):
                ct = child.cpu_times()
                # its own time, and that of its descendants it has reaped already
                total += ct.user + ct.system + ct.children_user + ct.children_system
    return total


def _system_cpu_seconds() -> tuple[float, float]:
    """(busy CPU seconds of the whole machine so far, stolen by the hypervisor so far)."""
    import psutil

    t = psutil.cpu_times()
    idle = t.idle + getattr(t, "iowait", 0.0)
    steal = getattr(t, "steal", 0.0)
    return sum(t) - idle - steal - getattr(t, "guest", 0.0) - getattr(t, "guest_nice", 0.0), steal


class ForeignCPU:
    """CPU time used by other processes (not this one or its descendants) between enter and exit.

    Computed as the machine's busy CPU time (``/proc/stat`` via psutil) minus this process
    tree's own (getrusage of itself and of its reaped children, plus the CPU times of its live
    descendants), so short-lived processes of others count too. ``steal_seconds`` is the time
    the hypervisor gave to other virtual machines.
    """

    def __enter__(self) -> ForeignCPU:
        self._t0 = time.perf_counter()
        self._busy0, self._steal0 = _system_cpu_seconds()
        self._own0 = _own_cpu_seconds()
        return self

    def __exit__(self, *exc) -> None:
        own = _own_cpu_seconds() - self._own0
        busy, steal = _system_cpu_seconds()
        self.seconds = time.perf_counter() - self._t0
        self.core_seconds = max(busy - self._busy0 - own, 0.0)
        self.own_core_seconds = own
        self.steal_seconds = steal - self._steal0

    def as_dict(self) -> dict[str, float]:
        ncores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (
            os.cpu_count() or 1)
        return {"core_seconds": self.core_seconds, "seconds": self.seconds,
                "fraction": self.core_seconds / max(self.seconds * ncores, 1e-9),
                "own_core_seconds": self.own_core_seconds, "steal_seconds": self.steal_seconds}


def wait_quiet(max_wait: float, *, busy: float = 0.1, window: float = 3.0,
               windows: int = 2) -> float:
    """Wait up to ``max_wait`` s until the machine's CPUs are at most ``busy`` (0..1) busy
    over ``windows`` consecutive windows of ``window`` s.

    Returns the busy fraction of the last window.
    """
    import psutil

    deadline = time.monotonic() + max_wait
    quiet = 0
    while True:
        frac = psutil.cpu_percent(interval=window) / 100.0
        quiet = quiet + 1 if frac <= busy else 0
        if quiet >= windows or time.monotonic() >= deadline:
            return frac
        print(f"waiting for a quiet machine: CPUs {100 * frac:.0f} % busy", file=sys.stderr,
              flush=True)


class PeakRSS:
    """Peak resident set size of one process, sampled by a thread every ``interval`` s.

    Use as a context manager; ``peak`` and ``baseline`` are in bytes.
    """

    def __init__(self, pid: int | None = None, interval: float = 0.01):
        import psutil

        self._proc = psutil.Process(pid)
        self.interval = interval
        self._stop = threading.Event()
        self.baseline = self.peak = self._proc.memory_info().rss

    def _run(self):
        while not self._stop.is_set():
            with contextlib.suppress(Exception):
                self.peak = max(self.peak, self._proc.memory_info().rss)
            self._stop.wait(self.interval)

    def __enter__(self) -> PeakRSS:
        self.baseline = self.peak = self._proc.memory_info().rss
        self._thread = threading.Thread(target=self._run, daemon=True)
        self._thread.start()
        return self

    def __exit__(self, *exc) -> None:
        self._stop.set()
        self._thread.join()
        self.peak = max(self.peak, self._proc.memory_info().rss)


def median_range(values: Sequence[float]) -> tuple[float, float, float]:
    """(median, min, max) of ``values``: how every interleaved ratio here is reported."""
    return float(statistics.median(values)), float(min(values)), float(max(values))


def best_of(repeats: int, fn: Callable[[], Any]) -> tuple[float, Any]:
    """The shortest wall time of ``repeats`` calls of ``fn`` and the last call's result."""
    best, result = float("inf"), None
    for _ in range(max(1, repeats)):
        t0 = time.perf_counter()
        result = fn()
        best = min(best, time.perf_counter() - t0)
    return best, result


def warm_worker(model: str = "gear6dof") -> str:
    """Run on a worker (``client.run``): import the kernel and run one tiny point of ``model``,
    so that the numba kernel is loaded (from its cache) before anything is timed."""
    import numpy as _np

    import workers

    integ = workers.Integration(steps_per_period=16, transient_periods=2, sample_periods=8,
                                max_period=4, spectrum_samples_per_period=16)
    workers.run_chunk(model, None, {"mesh_frequency": _np.array([1.0])}, integration=integ)
    return "warm"
