"""``driftproc batch`` on real Dask clusters, against serial ``driftproc run``.

The reference is always the ``driftproc run`` command itself (CliRunner), run
on the same input folder: batch must write the same stage tables (exactly), the
same provenance apart from time stamps and the output folder, and the same
summaries.
"""

from __future__ import annotations

import json
import os
import shutil
import socket
import subprocess
import sys
from pathlib import Path

import pytest
from click.testing import CliRunner

from driftproc.batch import BATCH_RECORD, find_deployments, run_batch
from driftproc.cli.main import cli
from driftproc.errors import InputError, OutputError

from .helpers import assert_same_outputs, serial_run

BIN = Path(sys.executable).parent


def _status(report) -> dict:
    return {r.deployment: r.status for r in report.results}


# ----------------------------------------------------------------------------- discovery
def test_find_deployments_only_folders_with_logs(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "D1.nmea").write_text("$GPGGA\n")
    (tmp_path / "b" / "c").mkdir(parents=True)
    (tmp_path / "b" / "c" / "x.csv").write_text("t\n")
    (tmp_path / "b" / "README.md").write_text("notes")  # not a log: b is not a deployment
    (tmp_path / "truth").mkdir()
    (tmp_path / "truth" / "t.parquet").write_bytes(b"PAR1")  # stage files / truth are not logs
    (tmp_path / ".hidden").mkdir()
    (tmp_path / ".hidden" / "D2.nmea").write_text("$GPGGA\n")
    (tmp_path / "out" / "a").mkdir(parents=True)
    (tmp_path / "out" / "a" / "D1.nmea").write_text("$GPGGA\n")
    found = find_deployments(tmp_path, exclude=[tmp_path / "out"])
    assert [p.relative_to(tmp_path).as_posix() for p in found] == ["a", "b/c"]
    with pytest.raises(InputError, match="no deployment folder"):
        find_deployments(tmp_path / "truth")


def test_a_stray_file_at_the_root_does_not_make_the_root_a_deployment(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "D1.nmea").write_text("$GPGGA\n")
    (tmp_path / "done").write_text("")  # an empty marker file: not a log
    (tmp_path / "notes.zip").write_bytes(b"PK")  # a file at the top of a season's tree
    assert find_deployments(tmp_path) == [tmp_path / "a"]
    only = tmp_path / "a"  # a folder of logs given as the root is the one deployment
    assert find_deployments(only) == [only]


def test_folders_without_logs_are_reported_and_a_local_config_overrides(deployments_src, tmp_path):
    root = tmp_path / "season"
    shutil.copytree(deployments_src / "citybeach_b", root / "day1")
    shutil.copytree(deployments_src / "citybeach_b", root / "day2")
    (root / "day2" / "driftproc.toml").write_text("[filter]\ncutoff_hz = 0.04\n")
    (root / "empty").mkdir()
    (root / "notes").mkdir()
    (root / "notes" / "README.md").write_text("field notes")
    (root / "done").write_text("")
    cfg = tmp_path / "c.toml"
    cfg.write_text("[filter]\ncutoff_hz = 0.05\norder = 4\n")
    r = CliRunner().invoke(cli, ["batch", str(root), "-o", str(tmp_path / "out"), "--workers", "0",
                                 "--no-figure", "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    assert "2 deployment(s): 2 ok, 0 skipped, 0 failed, 2 folder(s) without logs" in r.output
    assert "empty" in r.output and "notes" in r.output
    p1 = json.loads((tmp_path / "out" / "day1" / "summary.json").read_text())["parameters"]["filter"]
    p2 = json.loads((tmp_path / "out" / "day2" / "summary.json").read_text())["parameters"]["filter"]
    assert (p1["cutoff_hz"], p1["order"]) == (0.05, 4)
    assert (p2["cutoff_hz"], p2["order"]) == (0.04, 4)  # the folder's own config wins, table by table
    # the local config is an input of the up-to-date rule
    r = CliRunner().invoke(cli, ["batch", str(root), "-o", str(tmp_path / "out"), "--workers", "0",
                                 "--no-figure", "--config", str(cfg)])
    assert "0 ok, 2 skipped" in r.output, r.output
    (root / "day2" / "driftproc.toml").write_text("[filter]\ncutoff_hz = 0.03\n")
    r = CliRunner().invoke(cli, ["batch", str(root), "-o", str(tmp_path / "out"), "--workers", "0",
                                 "--no-figure", "--config", str(cfg)])
    assert "1 ok, 1 skipped" in r.output, r.output
    (root / "day2" / "driftproc.toml").write_text("[filtr]\ncutoff_hz = 0.03\n")  # a typo: that day fails
    r = CliRunner().invoke(cli, ["batch", str(root), "-o", str(tmp_path / "out"), "--workers", "0",
                                 "--no-figure", "--config", str(cfg)])
    assert r.exit_code == 1 and "0 ok, 1 skipped, 1 failed" in r.output, r.output
    assert "unknown key 'filtr' in [top level]" in r.output and "day2/driftproc.toml" in r.output


# ----------------------------------------------------------------------------- equality with serial run
def test_local_cluster_processes_equals_serial_run(cluster, deployments, tmp_path):
    """Two worker processes, both sample deployments; identical to `driftproc run`."""
    _, client = cluster
    out = tmp_path / "batch"
    rep = run_batch(deployments, out, client=client, figure=False, progress=False)
    assert _status(rep) == {"citybeach": "ok", "citybeach_b": "ok"}, rep.table()
    assert all(r.worker and r.worker.startswith("tcp://") for r in rep.results)  # ran on workers
    assert {r.deployment: r.drifters for r in rep.results} == {"citybeach": 4, "citybeach_b": 2}
    for dep in ("citybeach", "citybeach_b"):
        ser = serial_run(deployments / dep, tmp_path / "serial" / dep)
        assert_same_outputs(out / dep, ser)
        rec = json.loads((out / dep / BATCH_RECORD).read_text())
        assert rec["status"] == "ok" and rec["inputs"] == sorted(p.name for p in (deployments / dep).iterdir())
    assert not (out / "citybeach" / "trajectory.png").exists()


def test_embedded_threaded_cluster_equals_serial_run(deployments, tmp_path, capsys):
    """run_batch's own LocalCluster (processes=False: 2 worker threads in this process)."""
    rep = run_batch(deployments, tmp_path / "batch", workers=2, processes=False, progress=False)
    assert _status(rep) == {"citybeach": "ok", "citybeach_b": "ok"}, rep.table()
    assert "2 worker(s) (threads)" in rep.scheduler
    assert (tmp_path / "batch" / "citybeach_b" / "trajectory.png").stat().st_size > 1000  # figure by default
    # the runs' printed reports were captured per thread; this process's stdout still works
    print("after the batch")
    out = capsys.readouterr().out
    assert "after the batch" in out and "speeds exclude filter edge zones" not in out
    ser = serial_run(deployments / "citybeach_b", tmp_path / "serial")
    assert_same_outputs(tmp_path / "batch" / "citybeach_b", ser)


# ----------------------------------------------------------------------------- resumability
def test_skip_when_up_to_date_and_rerun_after_touch(cluster, deployments, tmp_path):
    _, client = cluster
    out = tmp_path / "batch"
    kw = dict(client=client, figure=False, progress=False)
    assert set(_status(run_batch(deployments, out, **kw)).values()) == {"ok"}
    rep = run_batch(deployments, out, **kw)
    assert _status(rep) == {"citybeach": "skipped", "citybeach_b": "skipped"}
    assert {r.deployment: (r.drifters, r.fixes > 0) for r in rep.results} == {
        "citybeach": (4, True), "citybeach_b": (2, True)}  # counts come from the record
    before = (out / "citybeach" / "velocity.parquet").stat().st_mtime_ns

    # touch one input of citybeach_b: only citybeach_b runs again
    before_b = (out / "citybeach_b" / "velocity.parquet").stat().st_mtime_ns
    os.utime(deployments / "citybeach_b" / "D02.nmea")  # `touch`: now, after the outputs
    rep = run_batch(deployments, out, **kw)
    assert _status(rep) == {"citybeach": "skipped", "citybeach_b": "ok"}
    assert (out / "citybeach" / "velocity.parquet").stat().st_mtime_ns == before
    assert (out / "citybeach_b" / "velocity.parquet").stat().st_mtime_ns > before_b  # rewritten

    # a missing output reruns that deployment
    (out / "citybeach" / "summary.txt").unlink()
    assert _status(run_batch(deployments, out, **kw)) == {"citybeach": "ok", "citybeach_b": "skipped"}

    # a config: new hash -> everything reruns; then skipped; touching the config reruns
    cfg = tmp_path / "c.toml"
    cfg.write_text("[filter]\ncutoff_hz = 0.05\n")
    assert set(_status(run_batch(deployments, out, config_path=cfg, **kw)).values()) == {"ok"}
    assert set(_status(run_batch(deployments, out, config_path=cfg, **kw)).values()) == {"skipped"}
    os.utime(cfg)
    assert set(_status(run_batch(deployments, out, config_path=cfg, **kw)).values()) == {"ok"}
    ser = serial_run(deployments / "citybeach_b", tmp_path / "serial", "--config", str(cfg))
    assert_same_outputs(out / "citybeach_b", ser)

    # --overwrite reprocesses an up-to-date tree
    assert set(_status(run_batch(deployments, out, config_path=cfg, **kw)).values()) == {"skipped"}
    assert set(_status(run_batch(deployments, out, config_path=cfg, overwrite=True, **kw)).values()) == {"ok"}


def test_interrupted_deployment_is_not_skipped(cluster, deployments, tmp_path):
    """A record left at 'running' (batch killed) means: process again."""
    _, client = cluster
    out = tmp_path / "batch"
    kw = dict(client=client, figure=False, progress=False)
    run_batch(deployments, out, **kw)
    rec_path = out / "citybeach_b" / BATCH_RECORD
    rec = json.loads(rec_path.read_text())
    rec["status"] = "running"
    rec_path.write_text(json.dumps(rec))
    assert _status(run_batch(deployments, out, **kw)) == {"citybeach": "skipped", "citybeach_b": "ok"}


# ----------------------------------------------------------------------------- failures
def test_failing_deployment_reported_others_succeed(cluster, deployments, tmp_path):
    lc, _ = cluster
    broken = deployments / "broken"
    broken.mkdir()
    bad = broken / "D09.nmea"
    bad.write_bytes(bytes(range(256)) * 40)  # no NMEA sentence at all
    half = deployments / "half"
    half.mkdir()
    (half / "D01.nmea").write_bytes((deployments / "citybeach_b" / "D01.nmea").read_bytes())
    (half / "D02.nmea").write_bytes(b"\x00\xff" * 500)
    out = tmp_path / "batch"
    res = CliRunner().invoke(
        cli, ["batch", str(deployments), "-o", str(out), "--scheduler", lc.scheduler_address, "--no-figure"])
    assert res.exit_code == 1, (res.stdout, res.stderr)
    rows = {ln.split()[0]: ln for ln in res.stdout.splitlines()[1:] if ln.strip()}
    assert rows["citybeach"].split()[1] == "ok"
    assert rows["citybeach_b"].split()[1] == "ok"
    assert rows["broken"].split()[1] == "failed"
    assert "[ingest]" in rows["broken"] and "D09.nmea" in rows["broken"]
    assert rows["half"].split()[1] == "failed" and "D02.nmea" in rows["half"]
    assert f"error: broken: ingest failed at {broken}" in res.stderr
    assert "4 deployment(s): 2 ok, 0 skipped, 2 failed" in res.stdout
    # like `driftproc run`, the readable part of "half" was written; still failed -> not skipped next time
    assert (out / "half" / "velocity.parquet").exists()
    assert json.loads((out / "half" / BATCH_RECORD).read_text())["status"] == "failed"
    assert json.loads((out / "broken" / BATCH_RECORD).read_text())["stage"] == "ingest"
    res2 = CliRunner().invoke(
        cli, ["batch", str(deployments), "-o", str(out), "--scheduler", lc.scheduler_address, "--no-figure"])
    assert res2.exit_code == 1
    st = {ln.split()[0]: ln.split()[1] for ln in res2.stdout.splitlines()[1:5]}
    assert st == {"broken": "failed", "citybeach": "skipped", "citybeach_b": "skipped", "half": "failed"}


def test_foreign_outputs_refused_without_overwrite(cluster, deployments, tmp_path):
    """Outputs batch did not write (a manual `driftproc run`) are not replaced silently."""
    _, client = cluster
    out = tmp_path / "batch"
    serial_run(deployments / "citybeach_b", out / "citybeach_b")
    rep = run_batch(deployments, out, client=client, figure=False, progress=False)
    r = {x.deployment: x for x in rep.results}
    assert r["citybeach"].status == "ok"
    assert r["citybeach_b"].status == "failed" and r["citybeach_b"].stage == "outputs"
    assert "already exists; use --overwrite" in r["citybeach_b"].message
    assert not (out / "citybeach_b" / BATCH_RECORD).exists()
    rep = run_batch(deployments, out, client=client, figure=False, progress=False, overwrite=True)
    assert _status(rep) == {"citybeach": "ok", "citybeach_b": "ok"}


def test_output_root_equal_to_input_refused(deployments, tmp_path):
    with pytest.raises(OutputError, match="output root is the input root"):
        run_batch(deployments, deployments, workers=0)
    with pytest.raises(OutputError, match="output root is the input root"):
        run_batch(deployments, deployments / "citybeach" / "..", workers=0)
    with pytest.raises(OutputError, match="it is an input folder"):
        run_batch(deployments, deployments / "citybeach", workers=0)
    assert not list((deployments / "citybeach").glob("*.parquet"))
    res = CliRunner().invoke(cli, ["batch", str(deployments), "-o", str(deployments)])
    assert res.exit_code == 1 and "output root is the input root" in res.stderr
    res = CliRunner().invoke(cli, ["batch", str(deployments), "-o", str(tmp_path / "o"),
                                                   "--scheduler", "tcp://127.0.0.1:1", "--workers", "2"])
    assert res.exit_code == 2 and "--workers" in res.stderr


def test_unknown_config_table_is_refused(deployments, tmp_path):
    cfg = tmp_path / "c.toml"
    cfg.write_text("[bogus]\nx = 1\n")
    res = CliRunner().invoke(cli, ["batch", str(deployments), "-o", str(tmp_path / "o"),
                                                   "--config", str(cfg)])
    assert res.exit_code == 2 and "unknown key 'bogus'" in res.stderr


def test_unreachable_scheduler_is_one_clear_error(deployments, tmp_path):
    with socket.socket() as s:  # a port nobody listens on
        s.bind(("127.0.0.1", 0))
        port = s.getsockname()[1]
    res = CliRunner().invoke(cli, ["batch", str(deployments), "-o", str(tmp_path / "o"),
                                                   "--scheduler", f"tcp://127.0.0.1:{port}", "--timeout", "2"])
    assert res.exit_code == 1, res.stderr
    assert f"cannot connect to the Dask scheduler at tcp://127.0.0.1:{port}" in res.stderr


# ----------------------------------------------------------------------------- a user's own cluster
def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _stop(p: subprocess.Popen | None) -> None:
    if p is None or p.poll() is not None:
        return
    p.terminate()
    try:
        p.wait(timeout=10)
    except subprocess.TimeoutExpired:
        p.kill()
        p.wait(timeout=10)


def test_dask_scheduler_and_worker_processes(deployments, tmp_path):
    """`dask scheduler` + `dask worker` started as a user would; `driftproc batch --scheduler`."""
    from distributed import Client

    port = _free_port()
    addr = f"tcp://127.0.0.1:{port}"
    logs = {k: open(tmp_path / f"{k}.log", "wb") for k in ("scheduler", "worker")}
    sched = worker = None
    try:
        sched = subprocess.Popen([str(BIN / "dask"), "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                  "--no-dashboard"], stdout=logs["scheduler"], stderr=subprocess.STDOUT)
        worker = subprocess.Popen([str(BIN / "dask"), "worker", addr, "--nworkers", "1", "--nthreads", "1",
                                   "--no-dashboard", "--host", "127.0.0.1"],
                                  stdout=logs["worker"], stderr=subprocess.STDOUT)
        with Client(addr, timeout=30) as c:
            c.wait_for_workers(1, timeout=60)
        out = tmp_path / "batch"
        res = subprocess.run([str(BIN / "driftproc"), "batch", str(deployments), "-o", str(out),
                              "--scheduler", addr, "--no-figure"], capture_output=True, text=True, timeout=180)
        assert res.returncode == 0, res.stdout + res.stderr
        assert "2 ok, 0 skipped, 0 failed" in res.stdout and addr in res.stdout
        for dep in ("citybeach", "citybeach_b"):
            ser = serial_run(deployments / dep, tmp_path / "serial" / dep)
            assert_same_outputs(out / dep, ser)
    finally:
        _stop(worker)
        _stop(sched)
        for f in logs.values():
            f.close()


def test_failure_names_the_stage_that_failed(cluster, deployments, tmp_path):
    """A parameter that only the filter stage rejects: failed at [filter], earlier stage files written."""
    _, client = cluster
    cfg = tmp_path / "c.toml"
    cfg.write_text('[filter]\ncutoff_hz = "auto"\n')  # needs a noise report
    rep = run_batch(deployments, tmp_path / "b", client=client, config_path=cfg, figure=False,
                    keep_stages=True, progress=False)
    for r in rep.results:
        assert (r.status, r.stage) == ("failed", "filter"), rep.table()
        assert "noise report" in r.message and r.file.endswith("filtered.parquet")
        assert (tmp_path / "b" / r.deployment / "surfing.parquet").exists()
    assert "[filter]" in rep.table()


def test_batch_table_of_the_config_supplies_options(deployments, tmp_path):
    """[batch] gives batch's own options (flags win); the same file still works for `driftproc run`."""
    cfg = tmp_path / "c.toml"
    cfg.write_text("[batch]\nworkers = 0\nfigure = false\n[filter]\ncutoff_hz = 0.05\n")
    out = tmp_path / "b"
    r = CliRunner().invoke(cli, ["batch", str(deployments), "-o", str(out), "--config", str(cfg)])
    assert r.exit_code == 0, r.output
    assert "(serial, in this process)" in r.output
    assert not (out / "citybeach" / "trajectory.png").exists()
    ser = serial_run(deployments / "citybeach", tmp_path / "serial", "--config", str(cfg))
    assert_same_outputs(out / "citybeach", ser)
    r = CliRunner().invoke(cli, ["batch", str(deployments), "-o", str(out), "--config", str(cfg)])
    assert r.exit_code == 0 and "0 ok, 2 skipped, 0 failed" in r.output
