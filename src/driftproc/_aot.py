"""The large-input kernels compiled ahead of time into one extension module (``numba.pycc``).

A process that runs the numba JIT kernels pays ~1 s before the first one runs: importing
numba (0.25-0.45 s) and loading the cached kernels (numba's target registries, a BLAS check that
imports scipy.linalg).  ``driftproc build-kernels`` compiles the same kernels once, with
``numba.pycc``, into an extension module that imports in ~0.02 s without importing numba.

The module lives in :func:`kernel_dir` and is named by a hash of the kernels' source files and
of the numba, numpy and Python versions (:func:`module_name`), so that a stale build is never
loaded: after an edit or an upgrade the JIT kernels run until the module is built again.
:meth:`driftproc._jit.KernelSet.compiled` calls :func:`load`; whatever goes wrong there (no
module, a module that does not import) gives the JIT kernels, never an error.

The exported entry points are called through :class:`AotKernel`, which checks each argument
against the exported signature (dtype, dimensions, C order, writability) first: numba's
argument unboxing checks only the item size, so a wrong array would be read as garbage.  A call
that does not match runs the JIT kernel instead.

pycc targets a generic CPU (the JIT the host's); the kernels are scalar IEEE arithmetic compiled
without fastmath, so both give the same bits, which tests/test_aot.py checks.
"""

from __future__ import annotations

import contextlib
import hashlib
import importlib.machinery
import importlib.util
import os
import sys
import threading
import warnings
from pathlib import Path

import numpy as np

__all__ = ["EXPORTS", "AotKernel", "build", "build_problem", "kernel_dir", "load", "module_name", "module_path"]

#: environment variable naming the folder of the built kernel module
KERNEL_DIR_ENV = "DRIFTPROC_KERNEL_DIR"

_PKG = Path(__file__).resolve().parent
#: the files whose text the compiled kernels depend on (kernels, constants, the build itself)
SOURCES = ("io/nmea.py", "stages/filter.py", "_jit.py", "_aot.py")


def _a(dtype: str, ndim: int = 1, readonly: bool = False) -> tuple[str, int, bool]:
    """A C-ordered array argument: numpy dtype name, dimensions, read only by the kernel."""
    return (dtype, ndim, readonly)


_SENT = ("int8", "int64", "int32", "float64", "float64", "float64", "int8", "int16",
         "float32", "float32", "float32", "int8", "uint8", "float32")
_EPOCH = ("int64", "int32", "float64", "float64", "float64", "int8", "int16", "float32",
          "float32", "float32", "int8", "int8", "float32", "int8", "int32")

#: module -> kernel -> (return type, argument types) of the exported entry points.  Arguments the
#: kernel only reads are typed read-only (a writable array is accepted for them too: the compiled
#: code is the same).  Return types: "int64", "int64x2" (a pair), or an array.
EXPORTS: dict[str, dict[str, tuple]] = {
    "driftproc.io.nmea": {
        # _scan(buf, final, ck_mode, 14 sentence columns, counts) -> (n_sentences, bytes_consumed)
        "_scan": ("int64x2", (_a("uint8", 1, True), "bool", "int64", *(_a(d) for d in _SENT), _a("int64"))),
        # _merge(14 sentence columns, 15 epoch columns) -> number of epochs
        "_merge": ("int64", (*(_a(d, 1, True) for d in _SENT), *(_a(d) for d in _EPOCH))),
    },
    "driftproc.stages.filter": {
        # _filtfilt_segments(x, starts, stops, sos, zi, padlen, detrend) -> filtered copy of x
        "_filtfilt_segments": (
            _a("float64", 2),
            (_a("float64", 2, True), _a("int64", 1, True), _a("int64", 1, True), _a("float64", 2, True),
             _a("float64", 2, True), "int64", "bool"),
        ),
    },
}


def _export_name(module: str, kernel: str) -> str:
    return module.rsplit(".", 1)[-1] + kernel  # "nmea_scan", "filter_filtfilt_segments"


def kernel_dir() -> Path:
    """Folder of the built module.

    ``$DRIFTPROC_KERNEL_DIR``, else ``$XDG_CACHE_HOME/driftproc`` (``~/.cache/driftproc``).
    """
    env = os.environ.get(KERNEL_DIR_ENV)
    if env:
        return Path(env)
    cache = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    return Path(cache) / "driftproc"


def _numba_version() -> str:
    """The installed numba version, without importing numba (its import costs what this module saves).

    Read from the name of numba's ``.dist-info`` folder beside the package (1 ms; the same through
    ``importlib.metadata`` costs ~35 ms), else from ``importlib.metadata``.
    """
    spec = importlib.util.find_spec("numba")
    if spec is None or not spec.origin:
        return "none"
    site = Path(spec.origin).parent.parent
    try:
        infos = [n for n in os.listdir(site) if n.startswith("numba-") and n.endswith(".dist-info")]
    except OSError:
        infos = []
    if len(infos) == 1:
        return infos[0][len("numba-"):-len(".dist-info")]
    from importlib.metadata import version

    return version("numba")


def module_name() -> str:
    """``driftproc_kernels_<hash>``: hash of the kernel sources and the numba/numpy/Python versions."""
    h = hashlib.sha256()
    for rel in SOURCES:
        h.update(rel.encode() + b"\0" + (_PKG / rel).read_bytes() + b"\0")
    for part in (_numba_version(), np.__version__, sys.version, importlib.machinery.EXTENSION_SUFFIXES[0]):
        h.update(part.encode() + b"\0")
    return "driftproc_kernels_" + h.hexdigest()[:16]


def module_path(folder: Path | None = None) -> Path:
    """Where the module matching the current sources and versions is (or would be) built."""
    return (kernel_dir() if folder is None else Path(folder)) / (
        module_name() + importlib.machinery.EXTENSION_SUFFIXES[0])


class AotKernel:
    """An exported entry point that checks its arguments, else runs the JIT kernel."""

    def __init__(self, func, argtypes: tuple, fallback):
        self.func = func
        self.argtypes = argtypes
        self._fallback = fallback  # () -> the JIT dispatcher (imports numba)
        self._checks = tuple(_checker(t) for t in argtypes)

    def matches(self, args) -> bool:
        """True when every argument has exactly the exported type."""
        return len(args) == len(self._checks) and all(ok(v) for ok, v in zip(self._checks, args))

    def __call__(self, *args):
        if self.matches(args):
            return self.func(*args)
        return self._fallback()(*args)


def _checker(t):
    if t == "bool":
        return lambda v: isinstance(v, bool | np.bool_)
    if t == "int64":
        return lambda v: (isinstance(v, int | np.integer) and not isinstance(v, bool | np.bool_)
                          and -(1 << 63) <= v < (1 << 63))
    dtype, ndim, readonly = t
    dt = np.dtype(dtype)

    def ok(v):
        return (type(v) is np.ndarray and v.dtype == dt and v.ndim == ndim and v.flags.c_contiguous
                and v.flags.aligned and (readonly or v.flags.writeable))

    return ok


_loaded: dict[Path, object] = {}


_import_lock = threading.Lock()


def _import(path: Path):
    """The extension module at path (once per process: the NMEA reader's threads may ask together)."""
    with _import_lock:
        mod = _loaded.get(path)
        if mod is None:
            name = path.name.split(".", 1)[0]
            spec = importlib.util.spec_from_file_location(name, path)
            if spec is None or spec.loader is None:
                raise ImportError(f"cannot load {path}")
            mod = importlib.util.module_from_spec(spec)
            spec.loader.exec_module(mod)
            _loaded[path] = mod
        return mod


def load(module: str, fallback, folder: Path | None = None) -> dict | None:
    """Kernel name -> :class:`AotKernel` of ``module``'s exports, or None when no matching build imports.

    ``fallback(name)`` returns the JIT dispatcher of a kernel (for calls that do not match).
    """
    exports = EXPORTS.get(module)
    if not exports:
        return None
    try:
        path = module_path(folder)
        if not path.is_file():
            return None
        mod = _import(path)
        funcs = {k: getattr(mod, _export_name(module, k)) for k in exports}
    except (OSError, ImportError, AttributeError):
        return None
    return {k: AotKernel(funcs[k], exports[k][1], lambda k=k: fallback(k)) for k in exports}


def _numba_type(t):
    from numba import types

    if t == "bool":
        return types.boolean
    if t == "int64":
        return types.int64
    if t == "int64x2":
        return types.UniTuple(types.int64, 2)
    dtype, ndim, readonly = t
    return types.Array(getattr(types, dtype), ndim, "C", readonly=readonly)


def build_problem() -> str | None:
    """Why :func:`build` cannot work here (no setuptools, no C compiler, no Python headers), or None."""
    import sysconfig

    if importlib.util.find_spec("setuptools") is None:
        return "numba.pycc needs setuptools, which is not installed"
    if not (Path(sysconfig.get_paths()["include"]) / "Python.h").is_file():
        return "Python's C headers (Python.h) are not installed"
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # pycc's pending-deprecation warning
            from numba.pycc.platform import external_compiler_works
    except ImportError as e:  # pycc is pending deprecation in numba
        return f"numba.pycc is not available ({e})"
    if not external_compiler_works():
        return "no working C compiler"
    return None


@contextlib.contextmanager
def _exports_release_gil():
    """Entry points that release the GIL around the native call, as ``njit(nogil=True)`` wrappers do.

    pycc compiles its exports with default flags (the GIL held: the NMEA reader's two threads
    would run one after the other).  Its wrapper is numba's CPython call wrapper, which releases
    the GIL after unboxing the arguments and takes it back before boxing the result when the
    ``release_gil`` flag is set; this sets it for the build (a name in ``numba.pycc.compiler``).
    """
    import numba.pycc.compiler as pcc

    base = pcc.Flags

    class NogilFlags(base):  # type: ignore[misc, valid-type]
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            self.release_gil = True

    pcc.Flags = NogilFlags
    try:
        yield
    finally:
        pcc.Flags = base


def build(folder: Path | None = None, *, verbose: bool = False) -> Path:
    """Compile the exported kernels into ``module_path(folder)`` and return that path.

    Built in a temporary folder beside the target and renamed into place (atomic: a concurrent
    reader sees the whole module or none).  Needs numba, setuptools and a C compiler; raises
    whatever numba's build raises when one is missing.  Takes ~1 min on 2 cores.
    """
    import importlib
    import shutil
    import tempfile

    problem = build_problem()
    if problem:
        raise RuntimeError(problem)
    folder = kernel_dir() if folder is None else Path(folder)
    target = module_path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # pycc's pending-deprecation warning
        from numba.pycc import CC
    cc = CC(target.name.split(".", 1)[0])
    cc.verbose = verbose
    for module, exports in EXPORTS.items():
        ks = importlib.import_module(module)._K
        funcs = ks.jit()  # the kernels over a namespace whose helpers are numba dispatchers
        for kernel, (ret, args) in exports.items():
            sig = _numba_type(ret)(*(_numba_type(a) for a in args))
            cc.export(_export_name(module, kernel), sig)(funcs[kernel].py_func)
    tmp = Path(tempfile.mkdtemp(prefix=".build-", dir=folder))
    try:
        cc.output_dir = str(tmp)
        with warnings.catch_warnings(), _exports_release_gil():
            warnings.simplefilter("ignore")
            cc.compile()
        built = tmp / target.name
        if not built.is_file():  # pycc names the file with the interpreter's extension suffix
            raise RuntimeError(f"numba.pycc did not write {built.name} in {tmp}")
        os.replace(built, target)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    return target
