"""The ahead-of-time kernels (driftproc._aot, numba.pycc) give the JIT kernels' bits, without numba.

The module is built once per test session (~15 s on 2 cores; shared by pytest-xdist workers
through a lock) into a temporary folder.  pycc compiles for a generic CPU and the JIT for the
host's: the float results are compared bit for bit here (an FMA contraction or fastmath in
either would show on random data).  Without a C compiler (or setuptools) the build is
impossible: these tests skip and every other test runs the JIT kernels, as a user's process does.
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from click.testing import CliRunner

import driftproc.stages.filter as F
from driftproc import _aot
from driftproc.cli.main import cli
from driftproc.io import nmea

REPO = Path(__file__).resolve().parents[1]


def _test_module(rel: str):
    """Another test file's helpers and golden values (tests are not a package)."""
    spec = importlib.util.spec_from_file_location("_aot_" + Path(rel).stem, REPO / rel)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="session")
def kernel_dir(tmp_path_factory):
    """A folder holding the built module (built once for all xdist workers of the session)."""
    problem = _aot.build_problem()
    if problem:
        pytest.skip(f"the ahead-of-time kernels cannot be built here ({problem}): the JIT kernels run")
    root = tmp_path_factory.getbasetemp()
    if os.environ.get("PYTEST_XDIST_WORKER"):
        root = root.parent  # shared by the workers of this session
    folder = root / "aot_kernels"
    folder.mkdir(exist_ok=True)
    with open(folder / ".lock", "w") as lock:
        try:
            import fcntl

            fcntl.flock(lock, fcntl.LOCK_EX)
        except ImportError:  # pragma: no cover - not POSIX: workers may build twice (atomic rename)
            pass
        if not _aot.module_path(folder).is_file():
            _aot.build(folder)
    return folder


@pytest.fixture
def aot(kernel_dir, monkeypatch):
    """The NMEA and filter kernel sets switched to the built module (the JIT ones restored after)."""
    monkeypatch.setenv(_aot.KERNEL_DIR_ENV, str(kernel_dir))
    for ks in (nmea._K, F._K):
        monkeypatch.setattr(ks, "_compiled", None)
        ks.compiled()
        assert ks.engine == "aot"
    return kernel_dir


def _jit_parse(data, checksum, monkeypatch):
    with monkeypatch.context() as m:
        m.setattr(nmea._K, "_compiled", nmea._K.jit())
        return nmea.parse_nmea_bytes(data, checksum=checksum, engine="numba")


def _same_parse(data: bytes, checksum: str, monkeypatch) -> None:
    ep_j, c_j = _jit_parse(data, checksum, monkeypatch)
    for buf in (data, bytearray(data)):  # a read-only buffer (bytes) and a writable one
        ep_a, c_a = nmea.parse_nmea_bytes(buf, checksum=checksum, engine="numba")
        np.testing.assert_array_equal(c_a, c_j)
        assert ep_a.keys() == ep_j.keys()
        for k in ep_a:
            assert ep_a[k].dtype == ep_j[k].dtype, k
            assert ep_a[k].tobytes() == ep_j[k].tobytes(), (k, ep_a[k], ep_j[k])


def test_nmea_aot_equals_jit_on_edge_cases_and_mutations(aot, monkeypatch):
    def no_fallback():
        raise AssertionError("the exported kernel was not called")

    for name in ("_scan", "_merge"):  # the entry points themselves run, not the JIT fallback
        monkeypatch.setattr(nmea._K.compiled()[name], "_fallback", no_fallback)
    eng = _test_module("tests/io/test_nmea_engines.py")
    seeds = eng._seeds()
    for checksum in nmea.CHECKSUM_MODES:
        for data in seeds:
            _same_parse(data, checksum, monkeypatch)
    rng = np.random.default_rng(23)
    for n in range(150):
        _same_parse(eng._mutate(seeds[n % len(seeds)], rng), nmea.CHECKSUM_MODES[n % 3], monkeypatch)


def test_nmea_aot_matches_golden_digests(aot):
    """parse_nmea_bytes by the AOT kernels on the sample logs: the golden digests of test_golden_outputs."""
    gold = _test_module("tests/io/test_golden_outputs.py")
    got = {}
    for f in sorted(gold.SAMPLE.rglob("*.nmea")):
        ep, counts = nmea.parse_nmea_bytes(f.read_bytes(), engine="numba")
        got[str(f.relative_to(gold.SAMPLE))] = gold.epochs_digest(ep, counts)
    assert got == {k: v for k, v in gold.GOLDEN_PARSE.items() if k in got}
    assert len(got) >= 6


def test_read_nmea_aot_equals_jit_across_chunks(aot, tmp_path, monkeypatch):
    """A file read in many small chunks (boundary merging) equals the JIT's read."""
    src = min((REPO / "sample_data" / "deployments").rglob("*.nmea"))
    p = tmp_path / "d.nmea"
    p.write_bytes(src.read_bytes()[:300_000])
    got = nmea.read_nmea(p, engine="numba", chunk_bytes=8192)
    with monkeypatch.context() as m:
        m.setattr(nmea._K, "_compiled", nmea._K.jit())
        ref = nmea.read_nmea(p, engine="numba", chunk_bytes=8192)
    assert got.df.equals(ref.df)
    assert (got.n_records, got.n_bad, got.bad_reasons, got.info) == (ref.n_records, ref.n_bad, ref.bad_reasons,
                                                                      ref.info)


@pytest.mark.parametrize("detrend", [True, False])
def test_filter_aot_equals_jit_bit_for_bit(aot, detrend):
    """Random walks at UTM magnitudes through several designs: every output bit equal (no FMA, no fastmath)."""
    rng = np.random.default_rng(7)
    x = rng.standard_normal((20_000, 3)).cumsum(axis=0) * 0.7 + np.array([380_000.0, 6_450_000.0, 1.0])
    starts = np.array([0, 40, 41, 300, 9000], np.int64)
    stops = np.array([39, 41, 290, 8999, 20_000], np.int64)
    kernel = F._K.compiled()["_filtfilt_segments"]
    jit = F._K.jit()["_filtfilt_segments"]
    for key in ((0.05, 1.0, 5), (0.1, 1.0, 3), (0.2, 10.0, 8), (0.001, 1.0, 2)):
        args = (x, starts, stops, F._sos(*key), F._zi(*key), 43, detrend)
        assert kernel.matches(args)
        got, ref = kernel(*args), jit(*args)
        assert got.dtype == ref.dtype and got.shape == ref.shape
        assert got.tobytes() == ref.tobytes(), key


def test_filter_aot_falls_back_to_jit_on_other_layouts(aot):
    """Arguments that differ from the exported types (Fortran order, a view) run the JIT kernel."""
    rng = np.random.default_rng(1)
    x = np.asfortranarray(rng.standard_normal((500, 2)).cumsum(axis=0))
    key = (0.05, 1.0, 5)
    args = (x, np.array([0], np.int64), np.array([500], np.int64), F._sos(*key), F._zi(*key), 43, True)
    kernel = F._K.compiled()["_filtfilt_segments"]
    assert not kernel.matches(args)
    assert not kernel.matches(args[:-1])
    assert not kernel.matches((*args[:-2], 43.0, True))
    np.testing.assert_array_equal(kernel(*args), F._filtfilt_segments(*args))


def test_process_with_the_module_never_imports_numba(aot, tmp_path):
    """A large ingest and filter in a fresh process: the AOT kernels run and numba stays unimported."""
    src = min((REPO / "sample_data" / "deployments").rglob("*.nmea"))
    code = f"""
import sys
import numpy as np
from driftproc.io import nmea
import driftproc.stages.filter as F
nmea.PYTHON_MAX_BYTES = 0
res = nmea.read_nmea({str(src)!r})
y = F.butter_lowpass(np.linspace(0.0, 1.0, 50_000), cutoff_hz=0.05, fs_hz=1.0)
assert len(res.df) > 0 and y.shape == (50_000,)
print(nmea._K.engine, F._K.engine, "numba" in sys.modules)
"""
    env = dict(os.environ, **{_aot.KERNEL_DIR_ENV: str(aot)})
    out = subprocess.run([sys.executable, "-c", code], env=env, capture_output=True, text=True, check=True)
    assert out.stdout.split() == ["aot", "aot", "False"]


def test_a_stale_or_broken_module_is_not_used(tmp_path, monkeypatch):
    """Another numba version names another module; garbage at the module's path: the JIT kernels run."""
    monkeypatch.setenv(_aot.KERNEL_DIR_ENV, str(tmp_path))
    name = _aot.module_name()
    monkeypatch.setattr(_aot, "_numba_version", lambda: "0.0.1")
    assert _aot.module_name() != name
    monkeypatch.undo()
    monkeypatch.setenv(_aot.KERNEL_DIR_ENV, str(tmp_path))
    assert _aot.load("driftproc.io.nmea", lambda k: None) is None  # nothing built there
    _aot.module_path().write_bytes(b"not an extension module")
    assert _aot.load("driftproc.io.nmea", lambda k: None) is None
    monkeypatch.setattr(F._K, "_compiled", None)
    assert F._K.compiled() is F._K.jit() and F._K.engine == "numba"


def test_module_name_follows_the_kernel_sources(monkeypatch, tmp_path):
    """An edited kernel file gives another module name (a stale build is never loaded)."""
    pkg = tmp_path / "pkg"
    for rel in _aot.SOURCES:
        (pkg / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(Path(_aot.__file__).parent / rel, pkg / rel)
    monkeypatch.setattr(_aot, "_PKG", pkg)
    name = _aot.module_name()
    with open(pkg / "stages" / "filter.py", "a") as f:
        f.write("\n# an edit\n")
    assert _aot.module_name() != name


def test_build_kernels_command(aot):
    runner = CliRunner()
    r = runner.invoke(cli, ["build-kernels", "-o", str(aot)])
    assert r.exit_code == 0, r.output
    assert r.output.startswith("up to date: ") and _aot.module_path(aot).name in r.output


def test_build_kernels_without_a_compiler_is_one_line(tmp_path):
    """No working C compiler (CC names none): exit 1, one line, nothing written; then the JIT runs."""
    env = dict(os.environ, CC=str(tmp_path / "no-such-cc"))
    out = subprocess.run([sys.executable, "-m", "driftproc.cli.main", "build-kernels", "-o", str(tmp_path / "k")],
                         env=env, capture_output=True, text=True)
    assert out.returncode == 1
    assert out.stderr.strip().splitlines() == [
        "Error: could not build the kernels (RuntimeError: no working C compiler); the numba JIT kernels will be used"]
    assert not (tmp_path / "k").exists()


def test_exported_kernels_release_the_gil(aot):
    """While the AOT scan runs on a worker thread, this thread keeps running Python (no long pause).

    The NMEA reader parses chunks on two threads; with the GIL held they would run one after the
    other.  The longest pause of a Python loop here during a ~0.1 s scan shows which.
    """
    import threading
    import time

    line = b"$GPGGA,120000.00,4807.038,N,01131.000,E,1,08,0.9,545.4,M,46.9,M,,*5B\r\n"
    buf = np.frombuffer(line * 900_000, np.uint8)  # 63 MB, ~0.1 s
    kernels = nmea._K.compiled()
    c = np.zeros(nmea.N_COUNTS, np.int64)
    t = time.perf_counter()
    nmea._run_kernels(kernels["_scan"], kernels["_merge"], buf, True, 0, c, as_lists=False)
    alone = time.perf_counter() - t
    worker = threading.Thread(target=nmea._run_kernels, args=(kernels["_scan"], kernels["_merge"], buf, True, 0, c),
                              kwargs={"as_lists": False})
    last = time.perf_counter()
    worst = 0.0
    worker.start()
    while worker.is_alive():
        now = time.perf_counter()
        worst = max(worst, now - last)
        last = now
    worker.join()
    assert worst < 0.5 * alone, (worst, alone)
