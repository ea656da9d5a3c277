"""``pipeline.submit``, the notebook entry point: spec forms, the session's embedded cluster,
the dashboard link, the ``__main__`` guard check, and the executed quickstart notebook."""

from __future__ import annotations

import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest

import catalogs
import pipeline
import workers
from workers import InputError

ROOT = Path(__file__).resolve().parent.parent
LOADS = np.linspace(0.05, 0.2, 4)
FREQS = np.linspace(0.5, 2.0, 8)
SETTINGS = dict(transient_periods=100, sample_periods=64, max_period=8, converge=False,
                adaptive_transient=False, steps_per_period=32)


def spec_text(store, name="tiny") -> str:
    lines = "\n".join(f"{k} = {str(v).lower() if isinstance(v, bool) else v}"
                      for k, v in SETTINGS.items())
    return textwrap.dedent(f"""\
        [sweep]
        name = "{name}"
        model = "sdof"
        store = "{store}"

        [sweep.axes]
        load = {{ start = 0.05, stop = 0.2, num = 4 }}
        mesh_frequency = {{ start = 0.5, stop = 2.0, num = 8 }}

        [sweep.chunks]
        load = 2
        mesh_frequency = 8

        [sweep.integration]
        """) + lines + "\n"


@pytest.fixture(scope="module")
def truth():
    """The kernel called directly on the whole grid (no dask, no store)."""
    g0, g1 = np.meshgrid(LOADS, FREQS, indexing="ij")
    return workers.run_chunk("sdof", None, {"load": g0, "mesh_frequency": g1},
                             integration=workers.Integration(**SETTINGS)).variables()


def _script(tmp_path, body: str) -> subprocess.CompletedProcess:
    (tmp_path / "spec.toml").write_text(spec_text(tmp_path / "atlas.zarr"))
    script = tmp_path / "run_it.py"
    script.write_text(textwrap.dedent(body))
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    return subprocess.run([sys.executable, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=180)


def test_script_without_main_guard_gets_one_clear_line(tmp_path):
    r = _script(tmp_path, """\
        import pipeline
        ds = pipeline.submit("spec.toml", workers=1, progress=False)
        print("returned")
        """)
    assert r.returncode == 1
    last = r.stderr.strip().splitlines()[-1]
    assert last == ("workers._errors.InputError: run_it.py line 2 calls pipeline.submit() at "
                    "the top level of the script; " + pipeline._submit.GUARD_HINT)
    assert "Nanny" not in r.stderr and "being written" not in r.stderr
    assert "returned" not in r.stdout
    assert not (tmp_path / "atlas.zarr").exists()  # refused before any work


@pytest.mark.parametrize("source, line, guarded", [
    ("import pipeline\npipeline.submit('s.toml')\n", 2, False),
    ("if __name__ == '__main__':\n    pipeline.submit('s.toml')\n", 2, True),
    ("if '__main__' == __name__:\n    main()\n", 2, True),
    ("if __name__ != '__main__':\n    pass\nelse:\n    main()\n", 4, True),
    ("if DEBUG:\n    main()\n", 2, False),
    ("def main():\n    pass\n\nmain()\n", 4, False),
])
def test_guard_detection_from_the_source(source, line, guarded):
    import ast

    assert pipeline._submit._guarded(ast.parse(source), line) is guarded


def test_script_with_main_guard_runs_and_keeps_one_cluster(tmp_path, truth):
    r = _script(tmp_path, """\
        import numpy as np
        import catalogs
        import pipeline
        from pipeline import _submit

        if __name__ == "__main__":
            ds = pipeline.submit("spec.toml", workers=1, progress=False)
            first = _submit._session["cluster"]
            again = pipeline.submit("spec.toml", progress=False)  # stored: nothing to compute
            assert _submit._session["cluster"] is first
            np.save("regime.npy", ds.regime.values)
            print("counts", dict(catalogs.regime_counts(again)))
        """)
    assert r.returncode == 0, r.stderr[-2000:]
    assert r.stdout.count("dashboard: http://127.0.0.1:") == 2
    np.testing.assert_array_equal(np.load(tmp_path / "regime.npy"), truth["regime"])
    want = {name: int(n) for name, n in zip(workers.REGIMES,
                                            np.bincount(truth["regime"].ravel(), minlength=5),
                                            strict=True)}
    assert f"counts {dict(want, not_computed=0)}" in r.stdout


def test_submit_with_a_given_client_and_toml_text(cluster, tmp_path, truth, capsys):
    from distributed import Client

    store = tmp_path / "t.zarr"
    with Client(cluster) as client:
        ds = pipeline.submit(spec_text(store), client, progress=False)
        assert client.status == "running"  # left open for the caller
    assert f"dashboard: {cluster.dashboard_link}" in capsys.readouterr().out
    for name in ("regime", "period", "status", "lle", "dte_rms", "final_state"):
        np.testing.assert_array_equal(ds[name].values, truth[name], err_msg=name)
    # a SweepSpec with another store; the default client of distributed is used
    spec = pipeline.parse_spec(spec_text(store))
    with Client(cluster, set_as_default=True):
        ds2 = pipeline.submit(spec, store=tmp_path / "u.zarr", progress=False)
    np.testing.assert_array_equal(ds2.regime.values, truth["regime"])
    assert catalogs.open_sweep(tmp_path / "u.zarr", "tiny").attrs["spec_fingerprint"] == \
        spec.fingerprint


def test_cli_run_prints_the_dashboard_link(cluster, tmp_path, capsys):
    spec = pipeline.parse_spec(spec_text(tmp_path / "v.zarr"))
    summary = pipeline.run_sweep(spec, scheduler=cluster.scheduler_address, progress=False)
    assert summary.complete
    out = capsys.readouterr().out
    assert out.startswith(f"dashboard: {cluster.dashboard_link}\n")


def test_submit_bad_input_is_one_line(tmp_path):
    with pytest.raises(InputError, match=r"spec 42 is not a sweep spec"):
        pipeline.submit(42)
    with pytest.raises(InputError, match=r"workers=0 must be a positive integer"):
        pipeline.submit(spec_text(tmp_path / "a.zarr"), workers=0)
    with pytest.raises(InputError, match=r"does not exist"):
        pipeline.submit(tmp_path / "missing.toml")


def test_quickstart_notebook_executes_with_the_right_counts(tmp_path):
    import nbformat
    from nbclient import NotebookClient

    nb = nbformat.read(ROOT / "examples" / "quickstart.ipynb", as_version=4)
    NotebookClient(nb, timeout=120, kernel_name="python3",
                   resources={"metadata": {"path": str(tmp_path)}}).execute(
        env={**os.environ, "PYTHONPATH": str(ROOT)})
    outputs = {}
    for cell in nb.cells:
        if cell.cell_type == "code":
            text = "".join(o.get("text", "") or o.get("data", {}).get("text/plain", "")
                           for o in cell.outputs)
            outputs[cell.source.splitlines()[0]] = (text, cell.outputs)
    # the counts cell, against the kernel run directly on the notebook's grid
    g0, g1 = np.meshgrid(np.linspace(0.08, 0.14, 4), np.linspace(1.2, 1.6, 8), indexing="ij")
    want = workers.run_chunk(
        "sdof", {"mesh_damping": 0.05, "ste_harmonics": (0.2,), "x0": 0.5},
        {"load": g0, "mesh_frequency": g1},
        integration=workers.Integration(**SETTINGS)).variables()["regime"]
    counts = np.bincount(want.ravel(), minlength=5)
    assert counts[3] > 0  # the notebook's grid has chaos
    text = next(t for k, (t, _) in outputs.items() if k.startswith("counts"))
    for name, n in zip(workers.REGIMES, counts, strict=True):
        assert f"{name}: {n}" in text, text
    assert any("dashboard: http://127.0.0.1:" in t for t, _ in outputs.values())
    assert any(o.get("data", {}).get("image/png") for _, outs in outputs.values() for o in outs)
    assert (tmp_path / "quickstart.zarr").is_dir()
