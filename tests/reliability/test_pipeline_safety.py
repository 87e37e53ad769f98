"""The pipeline under faults: SIGKILL mid-run, determinism, inputs untouched, unwritable and full disks.

* Kill: ``driftproc run`` (a subprocess) on a generated 3-drifter x 3-h
  deployment is SIGKILLed at three moments: while a temporary file is open
  (or, if none was caught, right after ingest.parquet appeared), after the
  first stage files, and after velocity.parquet.  Every ``*.parquet`` left
  must read completely; the only other files allowed are hidden temporary
  files ``.<name>.<random>.tmp`` (atomic_write's, which a SIGKILL cannot
  remove; readers and batch discovery skip hidden files) and run's marker
  ``.driftproc-run-incomplete``; a rerun (no ``--overwrite`` needed after an
  interrupted run) gives the same tables as an uninterrupted run.
* Determinism: two runs on the same inputs give identical tables and identical
  Parquet metadata once the provenance ``time`` stamps (and the hashes of
  upstream stage files, which contain those stamps) are removed; summary.txt
  and summary.json (but for the ``output`` path) are byte-identical.
"""

from __future__ import annotations

import errno
import hashlib
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pandas as pd
import pyarrow.parquet as pq
import pytest
from click.testing import CliRunner

from driftproc.cli.main import cli
from driftproc.io.stagefile import METADATA_KEY, read_stage
from driftproc.pipeline import INCOMPLETE_MARKER

REPO = Path(__file__).resolve().parents[2]
DRIFTPROC = Path(sys.executable).parent / "driftproc"
STAGES = ("ingest.parquet", "gaps.parquet", "surfing.parquet", "filtered.parquet", "velocity.parquet")


def _sha(p: Path) -> str:
    return hashlib.sha256(p.read_bytes()).hexdigest()


def _strip(obj, outdir: str):
    if isinstance(obj, dict):
        own = isinstance(obj.get("path"), str) and outdir in obj["path"]
        return {k: _strip(v, outdir) for k, v in obj.items() if k != "time" and not (own and k == "sha256")}
    if isinstance(obj, list):
        return [_strip(v, outdir) for v in obj]
    if isinstance(obj, str) and outdir in obj:
        return obj.replace(outdir, "<OUT>")
    return obj


def _parquet_without_times(p: Path, outdir: Path):
    t = pq.read_table(p)
    md = dict(t.schema.metadata)
    payload = _strip(json.loads(md.pop(METADATA_KEY)), str(outdir))
    return t.replace_schema_metadata(None), md, payload, pq.ParquetFile(p).schema_arrow


def assert_same_run(a: Path, b: Path, names=STAGES) -> None:
    for n in names:
        ta, mda, pa_, sa = _parquet_without_times(a / n, a)
        tb, mdb, pb, sb = _parquet_without_times(b / n, b)
        assert ta.equals(tb), n
        assert sa.remove_metadata().equals(sb.remove_metadata()), n
        assert mda == mdb, n  # pandas metadata etc.
        assert pa_ == pb, n
    ja = json.loads((a / "summary.json").read_text())
    jb = json.loads((b / "summary.json").read_text())
    assert ja.pop("output") == str(a) and jb.pop("output") == str(b)
    assert ja == jb
    assert (a / "summary.txt").read_bytes() == (b / "summary.txt").read_bytes()


# ----------------------------------------------------------------------------- kill
@pytest.fixture(scope="module")
def big_deployment(tmp_path_factory) -> Path:
    from driftproc.synth import write_deployment_tree

    root = tmp_path_factory.mktemp("killtree")
    write_deployment_tree(root, n_drifters=3, hours=3.0, drifters_per_deployment=3, seed=1)
    return root / "dep01"


def _run_cmd(inp: Path, out: Path, *extra: str) -> list[str]:
    return [str(DRIFTPROC), "run", str(inp), "-o", str(out), "--no-figure", "--keep-stages", *extra]


def _kill_when(inp: Path, out: Path, ready, timeout_s: float = 120.0) -> set[str]:
    """Start `driftproc run`, SIGKILL it as soon as ``ready(names)`` holds; return the names seen then."""
    out.mkdir(parents=True, exist_ok=True)
    p = subprocess.Popen(_run_cmd(inp, out), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    t_end = time.monotonic() + timeout_s
    try:
        while time.monotonic() < t_end:
            names = set(os.listdir(out))
            if ready(names) or p.poll() is not None:
                break
            time.sleep(0.0005)
        p.send_signal(signal.SIGKILL)
        p.wait(timeout=30)
    finally:
        if p.poll() is None:
            p.kill()
            p.wait(timeout=30)
    return names


def _check_no_partial(out: Path) -> list[str]:
    """Every visible file is a complete output; returns the hidden temp files left."""
    tmp = []
    for name in os.listdir(out):
        p = out / name
        if name == INCOMPLETE_MARKER:  # run's own "interrupted" marker: the rerun replaces the files
            continue
        if name.startswith("."):
            assert name.endswith(".tmp"), f"unexpected hidden file {name}"
            tmp.append(name)
            continue
        assert name in (*STAGES, "summary.txt", "summary.json"), f"unexpected file {name}"
        if name.endswith(".parquet"):
            df, meta = read_stage(p)  # a partial Parquet file fails here
            assert len(df) > 0 and meta.stage
        elif name == "summary.json":
            json.loads(p.read_text())
    return tmp


def test_sigkill_mid_run_leaves_no_partial_output(big_deployment, tmp_path):
    ref = tmp_path / "ref"
    subprocess.run(_run_cmd(big_deployment, ref), check=True, timeout=180, capture_output=True)
    moments = {
        "temp file open": lambda s: any(n.endswith(".tmp") for n in s) or "gaps.parquet" in s,
        "after the first stage file": lambda s: "ingest.parquet" in s,
        "after velocity.parquet": lambda s: "velocity.parquet" in s,
    }
    partial_states = 0
    for k, (what, ready) in enumerate(moments.items()):
        out = tmp_path / f"killed{k}"
        seen = _kill_when(big_deployment, out, ready)
        left_tmp = _check_no_partial(out)
        visible = {n for n in os.listdir(out) if not n.startswith(".")}
        if visible != {*STAGES, "summary.txt", "summary.json"}:
            partial_states += 1  # killed before the end: some outputs missing
        # hidden temp files are ignored by readers: the folder of logs rule skips them
        from driftproc.errors import InputError
        from driftproc.stages.ingest import expand_inputs

        if left_tmp:
            try:
                assert not [p for p in expand_inputs([out]) if p.name.startswith(".")]
            except InputError as e:  # nothing but hidden files and stage files: nothing to read
                assert "holds no log files" in str(e)
        if visible and visible != {*STAGES, "summary.txt", "summary.json"}:
            assert (out / INCOMPLETE_MARKER).exists()  # an interrupted run is marked as such
        # the rerun needs no --overwrite for an interrupted run's files
        res = subprocess.run(_run_cmd(big_deployment, out), timeout=180, capture_output=True, text=True)
        if res.returncode != 0 and "already exists" in res.stderr:  # the kill came after the run finished
            assert not (out / INCOMPLETE_MARKER).exists()
            res = subprocess.run(_run_cmd(big_deployment, out, "--overwrite"), timeout=180, capture_output=True,
                                 text=True)
        assert res.returncode == 0, (what, seen, res.stderr)
        assert not (out / INCOMPLETE_MARKER).exists()
        # a rewrite of an output first removes that output's stale temporary files
        assert _check_no_partial(out) == [], "the rerun left temporary files"
        for n in STAGES:
            pd.testing.assert_frame_equal(read_stage(out / n)[0], read_stage(ref / n)[0], check_exact=True)
    assert partial_states >= 2, "the kills did not land mid-run"


# ----------------------------------------------------------------------------- determinism
def test_two_runs_identical_apart_from_time_stamps(sample_data, tmp_path):
    inp = sample_data / "deployments" / "citybeach_b"
    outs = []
    for k in range(2):
        out = tmp_path / f"run{k}"
        r = CliRunner().invoke(cli, ["run", str(inp), "-o", str(out), "--keep-stages"], catch_exceptions=False)
        assert r.exit_code == 0, r.output
        outs.append(out)
    assert_same_run(*outs)
    assert (outs[0] / "trajectory.png").read_bytes() == (outs[1] / "trajectory.png").read_bytes()
    assert (outs[0] / "timeseries.png").read_bytes() == (outs[1] / "timeseries.png").read_bytes()
    # the only differences in the stage files' payloads are the time stamps (and hashes of stamped files)
    a = json.loads(pq.read_schema(outs[0] / "velocity.parquet").metadata[METADATA_KEY])
    b = json.loads(pq.read_schema(outs[1] / "velocity.parquet").metadata[METADATA_KEY])
    assert [r["time"] for r in a["history"]] != [r["time"] for r in b["history"]] or a == b


# ----------------------------------------------------------------------------- inputs and outputs
def test_inputs_never_modified(sample_data, tmp_path):
    src = sample_data / "deployments"
    files = sorted(p for p in src.rglob("*") if p.is_file())
    before = {p: (_sha(p), p.stat().st_mtime_ns) for p in files}
    for dep in ("citybeach", "citybeach_b"):
        r = CliRunner().invoke(cli, ["run", str(src / dep), "-o", str(tmp_path / dep), "--no-figure"])
        assert r.exit_code == 0, r.output
    r = CliRunner().invoke(cli, ["batch", str(src), "-o", str(tmp_path / "b"), "--workers", "0", "--no-figure"])
    assert r.exit_code == 0, r.output
    after = {p: (_sha(p), p.stat().st_mtime_ns) for p in files}
    assert after == before
    assert sorted(p for p in src.rglob("*") if p.is_file()) == files  # nothing written next to the logs


def test_output_equal_to_input_is_refused(sample_data, tmp_path):
    log = tmp_path / "D01.nmea"
    log.write_bytes((sample_data / "deployments" / "citybeach_b" / "D01.nmea").read_bytes())
    h = _sha(log)
    r = CliRunner().invoke(cli, ["ingest", str(log), "-o", str(log), "--overwrite"])
    assert r.exit_code == 1
    assert "output would overwrite its own input" in r.output
    r = CliRunner().invoke(cli, ["ingest", str(log), "-o", str(log)])
    assert r.exit_code == 1 and ("already exists" in r.output or "its own input" in r.output)
    assert _sha(log) == h


def test_unwritable_output_folder_is_one_clear_error(sample_data, tmp_path):
    """As root, chmod does not stop writes: a path under a regular file cannot be a folder for anyone."""
    blocker = tmp_path / "file.txt"
    blocker.write_text("not a folder")
    inp = sample_data / "deployments" / "citybeach_b"
    for args in (["run", str(inp), "-o", str(blocker / "out")],
                 ["batch", str(sample_data / "deployments"), "-o", str(blocker / "out"), "--workers", "0"],
                 ["ingest", str(inp / "D01.nmea"), "-o", str(blocker / "out" / "t.parquet")]):
        r = CliRunner().invoke(cli, args)
        assert r.exit_code == 1, (args, r.output)
        err = [ln for ln in r.output.splitlines() if ln.strip()]
        assert len(err) == 1 and err[0].startswith("Error: "), r.output
        assert str(blocker) in err[0] and ("Not a directory" in err[0] or "not a folder" in err[0]), err[0]
        assert "Traceback" not in r.output
    assert blocker.read_text() == "not a folder"


@pytest.fixture
def disk_full_at(monkeypatch):
    """Make Parquet writes of one file name fail like a full disk, after writing part of it."""
    import driftproc.io.stagefile as sf

    real = sf.pq.write_table

    def install(name: str):
        def write_table(table, where, **kw):
            fd = where.fileno() if hasattr(where, "fileno") else None
            target = os.readlink(f"/proc/self/fd/{fd}") if fd is not None else str(where)
            if f".{name}." in os.path.basename(target):  # atomic_write's temporary file for `name`
                where.write(b"PAR1" + b"\0" * 4096)  # part of the file reached the disk
                raise OSError(errno.ENOSPC, os.strerror(errno.ENOSPC))
            return real(table, where, **kw)

        monkeypatch.setattr(sf.pq, "write_table", write_table)

    return install


def test_full_disk_is_one_clear_error_naming_the_file(sample_data, tmp_path, disk_full_at):
    disk_full_at("filtered.parquet")
    out = tmp_path / "out"
    r = CliRunner().invoke(cli, ["run", str(sample_data / "deployments" / "citybeach_b"), "-o", str(out),
                                 "--no-figure", "--keep-stages"])
    assert r.exit_code == 1
    lines = [ln for ln in r.output.splitlines() if ln.startswith("Error")]
    assert lines == [f"Error: {out / 'filtered.parquet'}: cannot write: No space left on device"], r.output
    left = sorted(os.listdir(out))
    # complete earlier stages only, and run's marker saying the folder holds an interrupted run
    assert left == [INCOMPLETE_MARKER, "gaps.parquet", "ingest.parquet", "surfing.parquet"]
    for n in left[1:]:
        read_stage(out / n)


def test_full_disk_in_batch_fails_that_deployment_only(sample_data, tmp_path, disk_full_at):
    from driftproc.batch import run_batch

    disk_full_at("velocity.parquet")
    rep = run_batch(sample_data / "deployments", tmp_path / "b", workers=0, figure=False, progress=False)
    assert {r.status for r in rep.results} == {"failed"}
    for r in rep.results:
        assert r.stage == "velocity" and r.file.endswith("velocity.parquet")
        assert "No space left on device" in r.message
        assert not (tmp_path / "b" / r.deployment / "velocity.parquet").exists()
        assert not [n for n in os.listdir(tmp_path / "b" / r.deployment) if n.endswith(".tmp")]
