"""Kernels that run as plain Python on small inputs and compiled by numba on large ones.

Importing numba costs ~0.5 s and loading a module's cached kernels on their first call
another ~0.3-0.8 s (numba's registries, its extensions, a BLAS check that imports
scipy.linalg), per process.  On a day's 1 Hz log a stage's kernels run in milliseconds as plain
Python, so paying that fixed cost makes the everyday small file slower than a naive script.

A :class:`KernelSet` keeps one source for both: the functions are written in the subset of
Python that numba compiles and stay plain Python at module level (numba is not imported);
:meth:`KernelSet.compiled` builds ``numba.njit(cache=True)`` versions on first use.  Each is
rebuilt from the function's own code object over a copy of the module's globals in which the
other kernels' names are bound to their compiled dispatchers, so a compiled kernel calls
compiled helpers.  The numba cache works as for decorated functions (same file, same
qualified name).  When ``driftproc build-kernels`` has compiled the large-input kernels ahead
of time (:mod:`driftproc._aot`) and the build matches the current sources and versions,
:meth:`KernelSet.compiled` returns those instead and numba is not imported at all.

Plain Python gives the same results as numba as long as the kernel's arithmetic is IEEE
double or integer arithmetic that does not overflow int64 (see :func:`wrap_i64` for integers
that may) and no narrowing cast overflows (numpy raises OverflowError where numba truncates:
catch it and run the compiled kernel).  Feed plain-Python kernels ``bytes`` or lists rather
than numpy integer arrays where small-integer arithmetic matters: numpy keeps ``uint8 - 48``
in uint8, numba promotes it to int64.

>>> ks = KernelSet(globals())
>>> @ks.kernel()
... def _twice(x):
...     return 2 * x
>>> _twice(21)
42
"""

from __future__ import annotations

import types
from collections.abc import Callable

__all__ = ["KernelSet", "wrap_i64", "skip_numba_extensions"]

_SKIP_EXTENSIONS = False


def skip_numba_extensions() -> None:
    """Do not load third-party numba extensions in this process (the command line's choice).

    On its first compile or cache load numba imports every installed ``numba_extensions`` entry
    point; with clouddrift installed that is awkward's, measured at 0.33 s of a 1e6-epoch
    command's 1.0 s first kernel call.  driftproc's kernels use none, and a ``driftproc`` command
    runs no one else's numba code, so :func:`driftproc.cli.main` turns them off; a library user's
    process is left as it is.
    """
    global _SKIP_EXTENSIONS
    _SKIP_EXTENSIONS = True


def wrap_i64(v: int) -> int:
    """An integer reduced to int64 (two's complement), as numba's int64 arithmetic leaves it.

    Plain Python integers do not overflow; applying this once to the result of a sum of
    products gives the same value as wrapping at every step (arithmetic modulo 2**64).

    >>> wrap_i64(2**63)
    -9223372036854775808
    >>> wrap_i64(-5)
    -5
    """
    if -(1 << 63) <= v < (1 << 63):
        return v
    return ((v + (1 << 63)) & ((1 << 64) - 1)) - (1 << 63)


class KernelSet:
    """The kernels of one module, plain Python until :meth:`compiled` is asked for.

    Parameters
    ----------
    module_globals : dict
        ``globals()`` of the module that defines the kernels.
    identity : sequence of str
        Names of module-level helpers that are the identity in compiled code (e.g.
        ``"wrap_i64"``: numba's int64 arithmetic wraps by itself).
    """

    def __init__(self, module_globals: dict, identity=("wrap_i64",)):
        self._globals = module_globals
        self._identity = tuple(identity)
        self._registry: list[tuple[str, str, dict]] = []
        self._compiled: dict | None = None
        self._jit: dict | None = None

    def kernel(self, name: str | None = None, **options) -> Callable:
        """Register a function as a kernel; ``options`` go to ``numba.njit`` (``cache=True`` always).

        ``name``: the name compiled kernels call it by, when plain Python binds that name to
        a faster CPython equivalent (which must be tested equal).
        """

        def deco(f):
            self._registry.append((name or f.__name__, f.__name__, options))
            return f

        return deco

    @property
    def loaded(self) -> bool:
        """True once the compiled kernels have been built in this process."""
        return self._compiled is not None

    def compiled(self) -> dict:
        """Name -> compiled kernel: the ahead-of-time build when one matches, else numba's JIT.

        The kernels :data:`driftproc._aot.EXPORTS` lists come from the module built by
        ``driftproc build-kernels`` when it matches the current sources and versions (numba is
        then not imported); any other name, or a call whose argument types differ from the
        exported ones, goes to :meth:`jit`.
        """
        if self._compiled is None:
            from driftproc import _aot

            aot = _aot.load(self._globals.get("__name__", ""), lambda name: self.jit()[name])
            self._compiled = self.jit() if aot is None else _Compiled(aot, self.jit)
        return self._compiled

    @property
    def engine(self) -> str | None:
        """"aot" or "numba" once :meth:`compiled` has run in this process, else None."""
        if self._compiled is None:
            return None
        return "aot" if isinstance(self._compiled, _Compiled) else "numba"

    def jit(self) -> dict:
        """Name -> numba dispatcher of every kernel (imports numba on the first call)."""
        if self._jit is None:
            from numba import njit

            if _SKIP_EXTENSIONS:
                try:  # numba's own guard: init_all() returns at once when it is set
                    import numba.core.entrypoints as _ep

                    if hasattr(_ep, "_already_initialized"):
                        _ep._already_initialized = True
                except ImportError:
                    pass

            g = dict(self._globals)
            for name in self._identity:
                g[name] = njit(inline="always")(lambda v: v)
            for name, fname, options in self._registry:
                f = self._globals[fname]
                clone = types.FunctionType(f.__code__, g, f.__name__, f.__defaults__, f.__closure__)
                clone.__qualname__ = f.__qualname__
                clone.__module__ = f.__module__
                clone.__doc__ = f.__doc__
                g[name] = njit(cache=True, **options)(clone)
            self._jit = {name: g[name] for name, _, _ in self._registry}
        return self._jit


class _Compiled(dict):
    """The ahead-of-time kernels; a name they lack is looked up in the JIT kernels."""

    def __init__(self, aot: dict, jit: Callable[[], dict]):
        super().__init__(aot)
        self._jit = jit

    def __missing__(self, name):
        return self._jit()[name]
