"""driftproc._figworker: a run's figures drawn in a forked process, never lost when it fails."""

from __future__ import annotations

import os
import subprocess
import sys
import threading
import time

import pyarrow.parquet as pq
import pytest

from driftproc import _figworker
from driftproc._figworker import MAX_INPUT_BYTES, FigureWorker, worker_wanted
from driftproc.errors import RunFailed
from driftproc.pipeline import _draw

CAN_FORK = hasattr(os, "fork") and sys.platform.startswith("linux") and len(os.sched_getaffinity(0)) >= 2


def test_worker_wanted_follows_size_switch_and_threads(monkeypatch):
    monkeypatch.setenv("DRIFTPROC_FIGURE_WORKER", "0")
    assert worker_wanted(1000) is False
    monkeypatch.delenv("DRIFTPROC_FIGURE_WORKER")
    assert worker_wanted(MAX_INPUT_BYTES + 1) is False
    single = threading.active_count() == 1
    assert worker_wanted(1000) is (CAN_FORK and single)
    monkeypatch.setenv("DRIFTPROC_FIGURE_WORKER", "1")
    assert worker_wanted(MAX_INPUT_BYTES + 1) is (CAN_FORK and single)
    # a second thread (a progress monitor, a Dask client, a notebook's) turns it off: no fork then
    ev = threading.Event()
    t = threading.Thread(target=ev.wait)
    t.start()
    try:
        assert worker_wanted(1000) is False
    finally:
        ev.set()
        t.join()


def _record(calls, name):
    def draw(*args, **kwargs):
        calls.append(name)
    return draw


def test_draw_falls_back_in_process_for_what_the_worker_did_not_answer(tmp_path):
    calls: list[str] = []
    jobs = [("a.png", _record(calls, "a"), (None, tmp_path / "a.png"), {}),
            ("b.png", _record(calls, "b"), (None, tmp_path / "b.png"), {})]
    _draw(jobs, {"a.png": None})  # the worker drew a; b is drawn here
    assert calls == ["b"]
    _draw(jobs, {})  # the worker answered nothing (died, timed out): both drawn here
    assert calls == ["b", "a", "b"]


def test_draw_raises_a_figure_error_as_runfailed(tmp_path):
    jobs = [("a.png", _record([], "a"), (None, tmp_path / "a.png"), {})]
    with pytest.raises(RunFailed) as e:
        _draw(jobs, {"a.png": ValueError("no drifters to plot")})
    assert e.value.stage == "figure" and "a.png" in str(e.value.file)

    def bad(*a, **k):
        raise ValueError("no drifters to plot")

    with pytest.raises(RunFailed, match="no drifters"):
        _draw([("b.png", bad, (None, tmp_path / "b.png"), {})], {})


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_the_child_runs_the_jobs_and_reports_each(monkeypatch, tmp_path):
    from pathlib import Path

    monkeypatch.setattr(_figworker, "_warm", lambda: None)
    with FigureWorker(timeout_s=60) as w:
        pid = w._proc.pid
        assert pid != os.getpid()
        assert w.submit([("a", Path.write_text, (tmp_path / "a.txt", "drawn"), {}),
                         ("b", Path.read_text, (tmp_path / "missing.txt",), {})])
        done = w.collect()
    assert (tmp_path / "a.txt").read_text() == "drawn"
    assert done["a"] is None
    assert isinstance(done["b"], FileNotFoundError)  # the error comes back to be raised here


def _pid_into(path):
    path.write_text(str(os.getpid()))


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
@pytest.mark.parametrize("at_once", [True, False])
def test_jobs_at_once_in_two_processes_else_one_after_the_other(monkeypatch, tmp_path, at_once):
    monkeypatch.setattr(_figworker, "_warm", lambda: None)
    with FigureWorker(timeout_s=60) as w:
        child = w._proc.pid
        assert w.submit([("a", _pid_into, (tmp_path / "a",), {}), ("b", _pid_into, (tmp_path / "b",), {})],
                        at_once=at_once)
        assert w.collect() == {"a": None, "b": None}
    pids = {int((tmp_path / n).read_text()) for n in "ab"}
    assert child in pids
    assert len(pids) == (2 if at_once else 1)  # the second job in a fork of the child, or in the child


def test_the_run_draws_large_tables_one_figure_after_the_other(monkeypatch, tmp_path):
    """``run_deployment`` asks for the figures at once below AT_ONCE_MAX_ROWS rows, else one by one."""
    from driftproc.pipeline import run_deployment

    asked = []

    class Recorder(FigureWorker):
        def __init__(self, *a, **k):  # no child: the jobs are drawn in-process
            pass

        def warm(self):
            pass

        def submit(self, jobs, *, at_once=True):
            asked.append(at_once)
            return False

        def close(self):
            pass

    from driftproc.synth.nmea import nmea_checksum

    def nmea(body):
        return f"${body}*{nmea_checksum(body):02X}\r\n"

    monkeypatch.setattr("driftproc.pipeline._start_figure_worker", lambda paths: Recorder())
    log = tmp_path / "D1.nmea"  # 60 s, 0.1 m north a second
    log.write_text("".join(nmea(f"GPGGA,0000{i:02d}.00,3157.{i:04d},S,11545.0000,E,1,08,0.9,5.0,M,-30.0,M,,")
                           + nmea(f"GPRMC,0000{i:02d}.00,A,3157.{i:04d},S,11545.0000,E,0.1,0.0,010324,,,A")
                           for i in range(60)))
    run_deployment([log], tmp_path / "a", config={"ingest": {"window": "none"}}, figure_worker=True)
    monkeypatch.setattr(_figworker, "AT_ONCE_MAX_ROWS", 0)  # every table is large
    run_deployment([log], tmp_path / "b", config={"ingest": {"window": "none"}}, figure_worker=True)
    assert asked == [True, False]
    assert (tmp_path / "b" / "trajectory.png").exists()  # drawn in-process when the worker declines


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_close_ends_an_idle_child_through_the_pipe(monkeypatch):
    monkeypatch.setattr(_figworker, "_warm", lambda: None)
    w = FigureWorker(timeout_s=20)
    t = time.perf_counter()
    w.close()  # a failed run closes a worker it sent nothing
    assert w._proc.exitcode == 0  # it saw the pipe end: not killed after close()'s 5 s wait
    assert time.perf_counter() - t < 3


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_submit_does_not_wait_for_a_child_still_warming(monkeypatch, tmp_path):
    import numpy as np

    monkeypatch.setattr(_figworker, "_warm", lambda: time.sleep(3))  # matplotlib's import, slowly
    with FigureWorker(timeout_s=60) as w:
        t = time.perf_counter()
        # 320 kB of columns: more than a socket's send buffer holds, so not in the message itself
        assert w.submit([("a", _sum_into, (tmp_path / "a.txt", np.ones(40_000), 2.0), {})])
        assert time.perf_counter() - t < 1.5
        assert w.collect() == {"a": None}
    assert (tmp_path / "a.txt").read_text() == "80000.0"


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_a_dead_worker_answers_nothing(monkeypatch):
    monkeypatch.setattr(_figworker, "_warm", lambda: None)  # nothing to import: the child waits at once
    w = FigureWorker(timeout_s=20)
    try:
        w._proc.kill()
        w._proc.join(5)
        w.submit([("a.png", print, (), {})])  # may or may not reach the pipe; either way:
        assert w.collect() == {}
    finally:
        w.close()
    assert not w._proc.is_alive()


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_cli_run_with_and_without_the_worker_writes_the_same_files(sample_data, tmp_path):
    src = sample_data / "deployments" / "citybeach_b"
    outs = {}
    for w in ("1", "0"):
        out = tmp_path / f"w{w}"
        env = {**os.environ, "DRIFTPROC_FIGURE_WORKER": w}
        r = subprocess.run([sys.executable, "-m", "driftproc.cli.main", "-q", "run", str(src), "-o", str(out),
                            "--no-progress"], env=env, capture_output=True, text=True, timeout=300)
        assert r.returncode == 0, r.stderr
        outs[w] = out
    for name in ("trajectory.png", "timeseries.png"):
        assert (outs["1"] / name).read_bytes() == (outs["0"] / name).read_bytes(), name
    a, b = (pq.read_table(outs[w] / "velocity.parquet") for w in ("1", "0"))
    assert a.replace_schema_metadata(None).equals(b.replace_schema_metadata(None))
    assert (outs["1"] / "summary.txt").read_text().replace("w1", "w0") == (outs["0"] / "summary.txt").read_text()
    assert not list(outs["1"].glob(".*"))  # no temporary file left behind by the child


def test_no_worker_on_one_core(monkeypatch):
    monkeypatch.delenv("DRIFTPROC_FIGURE_WORKER", raising=False)
    monkeypatch.setattr(os, "sched_getaffinity", lambda pid: {0}, raising=False)
    assert worker_wanted(1000) is False


def _sum_into(path, arr, scale):
    """A job: write ``sum(arr) * scale`` to ``path`` after scaling ``arr`` in place (needs a writable array)."""
    arr *= scale
    path.write_text(repr(float(arr.sum())))


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
@pytest.mark.parametrize("n", [1000, 400_000])  # 8 kB in the message; 3.2 MB through the shared file
def test_arrays_reach_the_child_whole_and_writable(monkeypatch, tmp_path, n):
    import numpy as np

    monkeypatch.setattr(_figworker, "_warm", lambda: None)
    rng = np.random.default_rng(1)
    a, b = rng.normal(size=n), rng.integers(0, 9, size=n + 3).astype(np.int32)
    a0 = a.copy()
    assert (a.nbytes >= _figworker.SHARED_MIN_BYTES) is (n > 1000)
    with FigureWorker(timeout_s=60) as w:
        assert w.submit([("a", _sum_into, (tmp_path / "a.txt", a, 2.0), {}),
                         ("b", _sum_into, (tmp_path / "b.txt", b, 3), {})])
        done = w.collect()
    assert done == {"a": None, "b": None}
    assert float((tmp_path / "a.txt").read_text()) == float((a * 2.0).sum())
    assert float((tmp_path / "b.txt").read_text()) == float((b * 3).sum())
    np.testing.assert_array_equal(a, a0)  # the child scaled its own copy


def test_pack_leaves_array_memory_out_of_the_pickle(tmp_path):
    import pickle

    import numpy as np

    x = np.arange(300_000, dtype=float)
    data, raws = _figworker._pack([("x", print, (x[::1], x[:10]), {})])
    assert len(data) < 2000 and sum(r.nbytes for r in raws) == x.nbytes + 80
    fd, size, layout = _figworker._shared_file(raws)
    try:
        assert size >= x.nbytes and all(o % 64 == 0 for o, _ in layout)
        got = [os.pread(fd, n, o) for o, n in layout]
    finally:
        os.close(fd)
    jobs = pickle.loads(data, buffers=got)
    np.testing.assert_array_equal(jobs[0][2][0], x)
    np.testing.assert_array_equal(jobs[0][2][1], x[:10])


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_no_shared_file_means_drawn_in_process(monkeypatch):
    import numpy as np

    monkeypatch.setattr(_figworker, "_warm", lambda: None)

    def no_memory(raws):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(_figworker, "_shared_file", no_memory)
    with FigureWorker(timeout_s=20) as w:
        assert w.submit([("a.png", print, (np.zeros(1 << 18),), {})]) is False  # the caller draws
        assert w.collect() == {}


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
@pytest.mark.parametrize("told", [True, False])
def test_a_deferred_worker_warms_when_told_or_when_sent_the_jobs(monkeypatch, tmp_path, told):
    import time
    from pathlib import Path

    mark = tmp_path / "warmed"
    monkeypatch.setattr(_figworker, "_warm", lambda: mark.write_text("yes"))
    with FigureWorker(timeout_s=60, warm_now=False) as w:
        time.sleep(0.3)
        assert not mark.exists()  # not before it is told
        if told:
            w.warm()
            for _ in range(100):
                if mark.exists():
                    break
                time.sleep(0.05)
            assert mark.exists()
            w.warm()  # once is enough: a second word is not sent
        assert w.submit([("a", Path.write_text, (tmp_path / "a.txt", "drawn"), {})])
        w.warm()  # too late: nothing to do
        assert w.collect() == {"a": None}
    assert mark.exists() and (tmp_path / "a.txt").read_text() == "drawn"
    w.warm()  # a closed worker ignores it


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_a_dead_deferred_worker_ignores_the_word_and_answers_nothing(monkeypatch):
    monkeypatch.setattr(_figworker, "_warm", lambda: None)
    w = FigureWorker(timeout_s=20, warm_now=False)
    try:
        w._proc.kill()
        w._proc.join(5)
        w.warm()
        w.submit([("a.png", print, (), {})])
        assert w.collect() == {}
    finally:
        w.close()


@pytest.mark.skipif(not CAN_FORK, reason="the worker forks (Linux)")
def test_jobs_the_child_cannot_read_are_drawn_in_process(monkeypatch):
    import numpy as np

    monkeypatch.setattr(_figworker, "_warm", lambda: None)

    def unreadable(conn, msg):
        raise ValueError("a mapping that cannot be made")

    monkeypatch.setattr(_figworker, "_unpack", unreadable)  # in the child, which forks with it
    with FigureWorker(timeout_s=20) as w:
        assert w.submit([("a.png", print, (np.zeros(1 << 18),), {})])  # through the shared file
        assert w.collect() == {}  # the child answered that it could not: all drawn by the caller


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's mallopt")
def test_the_drawing_processes_keep_freed_memory():
    """In fresh processes (the allocator's settings are the process's): four 8 MB temporaries made and
    freed twice.  By default glibc gives the freed 32 MB back and faults them in again (about 2,000
    pages); with _keep_freed_memory the second four reuse the first four's memory."""
    def faults(keep: bool) -> int:
        code = f"""if True:
            import resource
            import numpy as np
            from driftproc._figworker import _keep_freed_memory
            if {keep}:
                assert _keep_freed_memory()
            a = np.ones(1_000_000); del a  # the first large free (glibc's threshold adapts)
            xs = [np.ones(1_000_000) for _ in range(4)]; del xs
            f = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
            xs = [np.ones(1_000_000) for _ in range(4)]; del xs
            print(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - f)
        """
        out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                             env={**os.environ, "PYTHONPATH": os.pathsep.join(sys.path)})
        return int(out.stdout.split()[-1])

    default, kept = faults(False), faults(True)
    if default < 1000:  # the control: what the setting changes, on the glibc it was measured on
        pytest.skip(f"this allocator reuses freed memory by default ({default} faults)")
    assert kept < 100 and kept < default / 10
