"""The ``gearatlas`` command as a user's shell runs it: a separate process each time."""

from __future__ import annotations

import dataclasses
import importlib.metadata
import os
import re
import subprocess
import sys

import workers

CLI = [sys.executable, "-m", "pipeline.cli"]


def _run(*args: str, **kw) -> subprocess.CompletedProcess:
    return subprocess.run([*CLI, *args], capture_output=True, text=True, timeout=120, **kw)


def test_version():
    done = _run("--version")
    assert done.returncode == 0, done.stderr
    assert done.stdout.strip() == f"gearatlas {importlib.metadata.version('gearatlas')}"


def test_point_help_lists_every_parameter_and_setting_with_default_and_unit():
    done = _run("point", "--help")
    assert done.returncode == 0, done.stderr
    lines = {line.split()[0]: line.split() for line in done.stdout.splitlines()
             if line.startswith("  ") and line.split()}
    for name, info in workers.PARAMETERS.items():
        assert name in lines, name
        cells = lines[name]
        if info.kind in ("float", "int"):
            assert float(cells[1]) == info.default, name
        elif info.kind == "floats":
            assert tuple(float(v) for v in cells[1].split(",")) == info.default, name
        else:
            assert cells[1] == info.default, name
        assert " ".join(cells[2:]).startswith(info.unit or "-"), name
    for cls in (workers.Integration, workers.Thresholds):
        for f in dataclasses.fields(cls):
            assert f.name in lines, f.name
            shown = lines[f.name][1]
            if isinstance(f.default, bool):
                assert shown == str(f.default).lower(), f.name
            elif f.default is None:
                assert shown == "None", f.name
            else:
                assert float(shown) == f.default, f.name


def test_closed_pipe_is_not_a_traceback():
    """`gearatlas point | head -1`: the reader is gone before the result is printed."""
    proc = subprocess.Popen([*CLI, "point", "--model", "sdof"], stdout=subprocess.PIPE,
                            stderr=subprocess.PIPE)
    proc.stdout.close()  # before the child prints (it first imports and integrates)
    err = proc.stderr.read().decode()
    proc.stderr.close()
    assert proc.wait(timeout=120) == 141  # 128 + SIGPIPE, as the shell reports it
    assert err == ""


def test_closed_pipe_through_a_shell_head():
    shell = f"{' '.join(CLI)} point --model sdof | head -1"
    done = subprocess.run(["bash", "-c", shell], capture_output=True, text=True, timeout=120)
    assert done.stdout.startswith("model sdof")
    assert "Traceback" not in done.stderr and "BrokenPipe" not in done.stderr


def _default_workers(help_text: str) -> int:
    m = re.search(r"--workers N\s+.*?\(default: one per\s+core, here (\d+)\)", help_text, re.S)
    assert m, help_text
    return int(m.group(1))


def test_submit_and_cluster_default_to_the_same_workers():
    cores = (len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity")
             else os.cpu_count())
    submit, cluster = _run("submit", "--help"), _run("cluster", "--help")
    assert _default_workers(submit.stdout) == _default_workers(cluster.stdout) == cores
    from pipeline.run import default_workers

    assert default_workers() == cores  # what run_sweep (the API) uses without --workers
