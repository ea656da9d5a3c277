"""Damaged stores (issue 13): `gearatlas verify` finds truncated, corrupted, missing and
incomplete chunks; `status`/`list`/`inspect` name them without a traceback; `submit` recomputes
exactly them and the store then equals a clean run value for value; old stores without the
crc32c checksum stay readable, resumable and repairable; a full disk stops a run cleanly."""

from __future__ import annotations

import errno
import json
import os
import re

import numpy as np
import pytest
import sweep_grid
import zarr
from sweep_grid import TINY, assert_equal_values, grid_spec, kernel_reference

import catalogs
from pipeline import run_sweep
from pipeline.cli import main


@pytest.fixture(scope="module")
def reference():
    return kernel_reference(TINY)


def make(tmp_path, name="r", chunks=(4, 8)):
    store = tmp_path / "a.zarr"
    spec = grid_spec(store, name=name, chunks=chunks, settings=TINY)
    path = tmp_path / "spec.toml"
    path.write_text(spec.to_toml())
    return store, spec, path


def chunk_file(store, name, var, i, j) -> str:
    base = os.path.join(store, name, var, "c", str(i), str(j))
    return base if os.path.isfile(base) else os.path.join(base, "0")


def flip_byte(path) -> None:
    data = bytearray(open(path, "rb").read())
    data[len(data) // 2] ^= 0x01
    open(path, "wb").write(bytes(data))


def run(argv, capsys):
    capsys.readouterr()
    rc = main(argv)
    out, err = capsys.readouterr()
    return rc, out, err


def test_damage_is_reported_by_every_command_and_submit_repairs_it(cluster, reference, tmp_path,
                                                                     capsys):
    store, spec, path = make(tmp_path)  # 2 x 2 chunks of 4 x 8 points
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert run(["verify", str(store)], capsys)[0] == 0
    # a full disk's truncation, a flipped byte (only the checksum sees it), a lost file, a lost
    # array chunk of a 3-D variable, and a truncated done marker
    with open(chunk_file(store, "r", "regime", 0, 1), "r+b") as fh:
        fh.truncate(5)
    flip_byte(chunk_file(store, "r", "lle", 1, 1))
    os.unlink(chunk_file(store, "r", "dte_rms", 1, 0))
    flip_byte(chunk_file(store, "r", "poincare_dte", 1, 0))
    with open(chunk_file(store, "r", "chunk_done", 0, 0), "r+b") as fh:
        fh.truncate(3)
    leftover = chunk_file(store, "r", "lle", 0, 0) + ".0123abcd.partial"  # a killed write's
    open(leftover, "wb").write(b"\x00" * 7)
    rc, out, err = run(["verify", str(store)], capsys)
    assert rc == 1 and err == ""
    assert "r: DAMAGED: 5 problems in 4 chunks" in out
    assert "r: 1 leftover *.partial files of interrupted writes" in out
    assert re.search(r"variable 'regime' chunk \(0, 1\) \(load\[0:4\] = 0\.05 \.\. 0\.242857, "
                     r"mesh_frequency\[8:16\] = 1\.47333 \.\. 2\.5\): unreadable", out)
    assert re.search(r"variable 'lle' chunk \(1, 1\) .*: unreadable \(ValueError: Stored and "
                     r"computed checksum do not match", out)
    assert re.search(r"variable 'dte_rms' chunk \(1, 0\) .*: missing", out)
    assert re.search(r"variable 'poincare_dte' chunk \(1, 0\) .*: unreadable", out)
    assert re.search(r"variable 'chunk_done' chunk \(0, 0\) .*: unreadable done marker", out)
    assert f"repair: `gearatlas submit SPEC.toml --store {store}`" in out
    # the reading commands name the damage, no traceback
    rc, out, err = run(["status", str(store)], capsys)
    assert rc == 1 and "Traceback" not in out + err
    assert "DAMAGED: 1 regime chunks cannot be read or are incomplete" in out
    assert "chunk (0, 1)" in out
    assert "gearatlas submit SPEC.toml --store" in out
    rc, out, err = run(["inspect", str(store)], capsys)
    assert rc == 0 and "DAMAGED: 1 chunks cannot be read" in out and "Traceback" not in err
    assert re.search(r"not_computed\s+32\s", out)  # the unreadable regime chunk's 4 x 8 points
    rc, out, err = run(["list", str(store)], capsys)
    assert rc == 0 and "Traceback" not in err
    # --no-verify trusts the markers: nothing is recomputed, the damage stays
    rc, out, err = run(["submit", str(path), "--scheduler", cluster.scheduler_address,
                        "--no-progress", "--no-verify"], capsys)
    assert rc == 0 and "is already complete" in out, err
    assert run(["verify", str(store)], capsys)[0] == 1
    # submit recomputes exactly the four damaged chunks
    rc, out, err = run(["submit", str(path), "--scheduler", cluster.scheduler_address,
                        "--no-progress"], capsys)
    assert rc == 0, err
    assert "computed 4 chunks (128 points)" in out
    assert "repaired: 4 damaged chunks were found and recomputed" in out
    assert not os.path.exists(leftover)
    assert_equal_values(sweep_grid.stored(store, "r"), reference)
    assert run(["verify", str(store)], capsys)[0] == 0
    again = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert again.chunks_submitted == 0 and again.complete


def test_done_but_incomplete_and_damaged_coordinate_are_repaired(cluster, reference, tmp_path,
                                                                 capsys):
    store, spec, path = make(tmp_path, chunks=(2, 8))  # 4 x 2 chunks

    class Stop(Exception):
        pass

    def stop_after_two(chunk, summary):
        if summary.chunks_written == 2:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False,
                  max_in_flight=1, _after_write=stop_after_two)
    assert catalogs.completed_chunks(store, "r") == {(0, 0), (0, 1)}
    # a done marker that landed without its data (as a disk that reorders writes could leave)
    zarr.open_array(store, path="r/chunk_done", mode="r+")[3, 1] = 1
    flip_byte(os.path.join(store, "r", "mesh_frequency", "c", "0"))
    report = catalogs.verify_sweep(store, "r")
    problems = {(d.variable, d.chunk): d.problem for d in report.damaged}
    assert problems[("regime", (3, 1))].startswith("missing (the chunk is marked done")
    assert problems[("lle", (3, 1))].startswith("missing")
    assert problems[("mesh_frequency", None)].startswith("unreadable")
    assert report.chunks_to_recompute == {(3, 1)}
    assert run(["verify", str(store), "--sweep", "r"], capsys)[0] == 1
    for argv in (["status", str(store)], ["inspect", str(store)], ["list", str(store)]):
        rc, out, err = run(argv, capsys)
        assert "Traceback" not in out + err and err == "", (argv, err)
        if argv[0] != "list":
            assert rc == 1 and "gearatlas submit SPEC.toml --store" in out, (argv, out)
    summary = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert summary.chunks_repaired == 1 and summary.chunks_submitted == 8 - 2
    assert_equal_values(sweep_grid.stored(store, "r"), reference)
    np.testing.assert_array_equal(zarr.open_array(store, path="r/mesh_frequency")[...],
                                  sweep_grid.FREQS)
    assert catalogs.verify_sweep(store, "r").ok


def test_damaged_array_metadata_is_recreated_keeping_the_stored_chunks(cluster, reference,
                                                                       tmp_path, capsys):
    store, spec, path = make(tmp_path)
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    created = catalogs.open_sweep(store, "r").attrs["created"]
    for var in ("lle", "chunk_done", "load"):
        with open(os.path.join(store, "r", var, "zarr.json"), "w") as fh:
            fh.write('{"trunc')
    rc, out, _ = run(["verify", str(store)], capsys)
    assert rc == 1 and "variable 'lle': metadata unreadable or missing" in out
    rc, out, err = run(["inspect", str(store)], capsys)
    assert rc == 1 and "cannot be read" in out and "Traceback" not in out + err
    # only the metadata are rewritten: every chunk was intact, nothing is recomputed
    summary = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert summary.chunks_submitted == 0 and summary.complete
    assert catalogs.open_sweep(store, "r").attrs["created"] == created
    assert_equal_values(sweep_grid.stored(store, "r"), reference)
    assert catalogs.verify_sweep(store, "r").ok


def test_new_stores_carry_a_crc32c_checksum_after_the_compressor(cluster, tmp_path):
    store, spec, _ = make(tmp_path)
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    for var in (*catalogs.VARIABLES, "chunk_done", "load", "mesh_frequency"):
        with open(os.path.join(store, "r", var, "zarr.json")) as fh:
            names = [c["name"] for c in json.load(fh)["codecs"]]
        assert names[-2:] == ["zstd", "crc32c"], (var, names)


def test_old_store_without_checksum_is_read_resumed_and_repaired(cluster, reference, tmp_path,
                                                                 monkeypatch, capsys):
    from zarr.codecs import ZstdCodec

    store, spec, path = make(tmp_path, chunks=(2, 8))
    # a store as gearatlas wrote it before the checksum: zstd only, empty chunks not stored
    monkeypatch.setattr(catalogs._create, "_compressors", lambda: (ZstdCodec(level=0),))

    class Stop(Exception):
        pass

    def stop(chunk, summary):
        if summary.chunks_written == 3:
            raise Stop

    with pytest.raises(Stop):
        run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False,
                  max_in_flight=1, _after_write=stop)
    monkeypatch.undo()
    with open(os.path.join(store, "r", "regime", "zarr.json")) as fh:
        assert [c["name"] for c in json.load(fh)["codecs"]] == ["bytes", "zstd"]
    assert catalogs.verify_sweep(store, "r").ok
    rest = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert rest.chunks_before == 3 and rest.chunks_submitted == 5 and rest.complete
    assert_equal_values(sweep_grid.stored(store, "r"), reference)
    with open(chunk_file(store, "r", "final_state", 2, 1), "r+b") as fh:
        fh.truncate(5)  # zstd alone notices a truncation
    rc, out, _ = run(["verify", str(store)], capsys)
    assert rc == 1 and re.search(r"variable 'final_state' chunk \(2, 1\) .*unreadable", out)
    fixed = run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    assert fixed.chunks_repaired == 1 and fixed.chunks_submitted == 1
    assert_equal_values(sweep_grid.stored(store, "r"), reference)


def test_disk_full_stops_with_one_line_and_rerun_completes(cluster, reference, tmp_path,
                                                           monkeypatch, capsys):
    from zarr.storage import LocalStore

    store, spec, path = make(tmp_path, chunks=(2, 8))  # 8 chunks
    real_set = LocalStore.set
    writes = {"lle": 0}

    async def full_disk_set(self, key, value):
        # the disk fills up at the third chunk's 'lle' data (other variables of it may land)
        if key.startswith("r/lle/c/"):
            writes["lle"] += 1
            if writes["lle"] == 3:
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), key)
        return await real_set(self, key, value)

    monkeypatch.setattr(LocalStore, "set", full_disk_set)
    rc, out, err = run(["submit", str(path), "--scheduler", cluster.scheduler_address,
                        "--no-progress", "--max-in-flight", "1"], capsys)
    assert rc == 1 and err.count("\n") == 1 and "Traceback" not in err, err
    assert re.match(r"gearatlas: error: cannot write chunk \(1, 0\) of sweep 'r' to .*a\.zarr: "
                    r"No space left on device \(ENOSPC\); the run stopped, that chunk is left "
                    r"pending and the 2 chunks already stored are kept: free disk space and "
                    r"rerun the same command$", err.strip()), err
    assert catalogs.completed_chunks(store, "r") == {(0, 0), (0, 1)}
    assert not os.path.exists(f"{store}.r.lock")
    monkeypatch.setattr(LocalStore, "set", real_set)
    rc, out, err = run(["submit", str(path), "--scheduler", cluster.scheduler_address,
                        "--no-progress"], capsys)
    assert rc == 0 and "computed 6 chunks" in out, err
    assert_equal_values(sweep_grid.stored(store, "r"), reference)
    assert catalogs.verify_sweep(store, "r").ok


def test_disk_full_while_creating_the_store_is_one_line(tmp_path, monkeypatch, capsys):
    from zarr.storage import LocalStore

    store, spec, path = make(tmp_path)

    async def full_disk_set(self, key, value):
        raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC), key)

    monkeypatch.setattr(LocalStore, "set", full_disk_set)
    rc, out, err = run(["submit", str(path), "--no-progress"], capsys)
    assert rc == 1 and err.count("\n") == 1, err
    assert err.startswith(f"gearatlas: error: cannot write to the store {store} for sweep 'r': "
                          "No space left on device (ENOSPC)"), err
    assert not os.path.exists(f"{store}.r.lock")


def test_unreadable_group_metadata_is_refused_not_overwritten(cluster, tmp_path, capsys):
    store, spec, path = make(tmp_path)
    run_sweep(spec, scheduler=cluster.scheduler_address, progress=False, report=False)
    meta = os.path.join(store, "r", "zarr.json")
    with open(meta, "w") as fh:
        fh.write("{")
    before = sorted(os.listdir(os.path.join(store, "r", "regime", "c")))
    rc, out, err = run(["submit", str(path), "--no-progress"], capsys)
    assert rc == 2 and err.count("\n") == 1 and "group metadata" in err and "--overwrite" in err
    assert sorted(os.listdir(os.path.join(store, "r", "regime", "c"))) == before  # untouched
    rc, out, err = run(["submit", str(path), "--no-progress", "--scheduler",
                        cluster.scheduler_address, "--overwrite"], capsys)
    assert rc == 0 and "computed 4 chunks" in out, err
