"""Draw a run's figures in a second process that imports matplotlib while the run computes.

On a day's log the figures' fixed cost is most of a ``driftproc run``: importing
``matplotlib.pyplot`` and loading its fonts take 0.5-0.8 s of one core, during which the
other core of a 2-core laptop idles.  A :class:`FigureWorker` forks at the start of the run;
the child imports matplotlib (and draws a throw-away text so the font is loaded) while the
parent ingests and filters (for a log over ``WARM_NOW_MAX_BYTES``, once the parent has parsed
it), then draws the figures it is sent.  Measured on this 2-core
machine: ``import numpy, pandas, pyproj, pyarrow.parquet`` then ``matplotlib.pyplot`` in one
process 1.46-1.81 s, with the second import in a forked child 1.06-1.16 s (threads do not help:
an import holds the GIL).

Only where ``fork`` is safe (Linux and other POSIX systems; not macOS, where forking a process
that uses the system frameworks is unsafe, nor Windows) and only for inputs up to
:data:`MAX_INPUT_BYTES`; everywhere else the figures are drawn in the run's own process, as they
are when the worker fails in any way (it never loses a figure: the parent draws what the child
did not report as drawn).

The figures' columns (:class:`~driftproc.plots.data.FigureData`, about 80 MB at 1e6 epochs) are
not pickled into the pipe: from :data:`SHARED_MIN_BYTES` :meth:`FigureWorker.submit` writes their
memory once into an anonymous shared file (``memfd``) and hands the child its descriptor; the child
maps it, and the arrays it unpickles are views of that mapping (:func:`_pack`, :func:`_shared_file`,
:func:`_unpack`); smaller ones go in the message.  Measured at 1e6 epochs: 0.04 s in the run's
process, nothing in the child.  Below :data:`AT_ONCE_MAX_ROWS` rows the two figures are drawn at
the same time (the second in a fork of the child), from it one after the other.
"""

from __future__ import annotations

import logging
import os
import pickle
import sys
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)

__all__ = ["FigureWorker", "MAX_INPUT_BYTES", "WARM_NOW_MAX_BYTES", "worker_wanted"]

#: jobs whose arrays hold at least this many bytes reach the child through a shared file; smaller
#: ones go in the message, which then fits a Unix socket's send buffer (208 kB by default on
#: Linux), so that :meth:`FigureWorker.submit` never waits for a child still importing matplotlib
SHARED_MIN_BYTES = 64 << 10
#: alignment (bytes) of each array in the shared file
_ALIGN = 64

#: inputs larger than this (bytes of raw logs, about 7 M epochs of NMEA GGA+RMC) draw their figures
#: in the run's process.  The worker's memory was measured up to 1e6 epochs (143 MB of logs): the
#: child holds 30-60 MB while it waits; drawing, it and its fork hold about 140 MB each (the
#: columns they read, mapped from the shared file, and the drawing's temporaries), while the run
#: holds its velocity table and writes it: the process tree peaks at 820-850 MB then, against
#: 560-590 MB for the run alone (main of 2026-12-17 19:20; 810-840 MB against 700-730 MB before
#: the stages were made leaner; 870-890 MB since the drawing processes keep freed memory,
#: :func:`_keep_freed_memory`, 21:45; 750-775 MB since, from :data:`AT_ONCE_MAX_ROWS` rows, the
#: child draws the figures one after the other, without a fork, 22:10).  Both grow with the input;
#: larger inputs were not measured.
MAX_INPUT_BYTES = 1 << 30


#: inputs up to this size (bytes of raw logs, about 110,000 epochs of NMEA GGA+RMC) have their worker
#: import matplotlib at once (``FigureWorker(warm_now=True)``): their run is short and the import is
#: its critical path.  Larger ones are better warmed once the logs are parsed (:meth:`FigureWorker.warm`,
#: which ``run`` passes as the ingest's ``on_read``): the parse keeps both cores busy (at 1e6 epochs
#: for about 0.6 s, with the pandas and pyproj imports on threads besides), while the single-threaded
#: QC, windows and stages that follow leave a core free for the import's 0.45 s of CPU.
WARM_NOW_MAX_BYTES = 16 << 20


#: tables of fewer rows than this have their figures drawn at once (the second in a fork of the
#: worker), larger ones one after the other.  While the worker draws, the run writes the velocity
#: file: three processes on two cores at 1e6 rows (the write's 0.45 s of CPU beside 0.3-0.4 s per
#: figure), and the end of the run came 0.76 s (0.69-0.89) after the velocity stage when drawn one
#: after the other against 0.88 s (0.75-1.04) at once (six alternated runs each, main of
#: 2026-12-17 22:05); at 3e5 rows at once was faster (0.37 s against 0.46 s), the write being
#: short there.  The crossover lies near 6e5 rows.
AT_ONCE_MAX_ROWS = 600_000


def worker_wanted(input_bytes: int) -> bool:
    """Whether a forked figure worker pays off and is safe: ``fork``, one thread, two cores, a size limit.

    Inputs up to :data:`MAX_INPUT_BYTES` (bytes of logs) are drawn by the worker.

    ``DRIFTPROC_FIGURE_WORKER=0`` turns it off (``1`` forces it on for any size).
    """
    import threading

    env = os.environ.get("DRIFTPROC_FIGURE_WORKER", "").strip()
    if env == "0":
        return False
    if not hasattr(os, "fork") or sys.platform == "darwin" or sys.platform.startswith("win"):
        return False
    if threading.active_count() > 1:  # a lock held by another thread would stay held in the child
        return False
    cores = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else (os.cpu_count() or 1)
    if cores < 2:  # one core: the child's imports would only take turns with the run's
        return False
    return env == "1" or input_bytes <= MAX_INPUT_BYTES


def _warm() -> None:
    """Import matplotlib's Agg pyplot and load the default font (what a first figure pays).

    Not pandas: the figures arrive as numpy columns (:func:`driftproc.plots.data.figure_data`).
    Also what a first figure imports besides (the figure modules, their layout, the atomic
    writer), so that none of it waits for the jobs.  (Not PIL's image plugins: the figures'
    PNG is written without PIL, :func:`driftproc.plots._mpl.png_bytes`.)
    """
    import driftproc.io.stagefile  # noqa: F401 - the figures' atomic writer
    import driftproc.plots._labels  # noqa: F401
    import driftproc.plots._layout  # noqa: F401
    import driftproc.plots.timeseries  # noqa: F401
    import driftproc.plots.trajectory  # noqa: F401
    import driftproc.schema  # noqa: F401 - the spike flag
    from driftproc.plots._mpl import pyplot

    plt = pyplot()
    fig = plt.figure(figsize=(1, 1), dpi=20)
    fig.text(0.5, 0.5, "0.1 m s\u207b\u00b9")
    fig.canvas.draw()
    plt.close(fig)


def _serve(conn, warm_now: bool = True, parent_end=None) -> None:  # pragma: no cover - runs in the child
    if parent_end is not None:  # the fork's copy of the parent's end: closed, so that the parent's
        parent_end.close()      # close() reaches this child as the end of the pipe
    try:
        _serve_jobs(conn, warm_now)
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent reports it
        pass


def _serve_jobs(conn, warm_now: bool = True) -> None:  # pragma: no cover - runs in the child
    msg = None
    if not warm_now:  # wait for the word (FigureWorker.warm), or for the jobs themselves
        try:
            msg = conn.recv()
        except (EOFError, OSError):
            return
    try:
        _warm()
    except Exception as e:  # noqa: BLE001 - reported to the parent, which draws in-process
        conn.send(("warm-failed", repr(e)))
        return
    try:
        while msg is None or msg[0] == "warm":
            msg = conn.recv()
    except (EOFError, OSError):
        return  # the parent needs no figure after all
    try:
        jobs = _unpack(conn, msg)
    except (EOFError, OSError):
        return  # the parent gave up sending (it draws in-process)
    except Exception as e:  # noqa: BLE001 - cannot read the jobs: the parent draws them all
        conn.send(("unpack-failed", repr(e)))
        return
    _keep_freed_memory()
    results = _run_jobs(jobs, at_once=bool(msg[3]))
    try:
        conn.send(("done", results))
    except Exception:  # noqa: BLE001 - an unpicklable error: send its text
        conn.send(("done", _picklable(results)))


def _keep_freed_memory() -> bool:
    """:func:`driftproc._memory.keep_freed_memory` in a drawing process (False where unavailable).

    A figure of 1e6 epochs makes and frees dozens of 1-8 MB temporaries.  By default glibc maps
    the first ones afresh and gives back (trims) freed memory at the top of its heap, so new
    temporaries are page-faulted in again.  Measured at 1e6 epochs (``bench_figures.py
    --worker-default-malloc`` for the comparison): 3,500-5,000 fewer page faults a figure
    (8,000-11,500 against 12,500-15,700) and 0.02-0.04 s less system time each; the worker
    processes hold 25-30 MB more at their peak, the run's process tree 40-55 MB more (880 MB
    against 830-840, figures drawn at once).  The child draws once and exits, so what it keeps is
    returned then.
    """
    from driftproc._memory import keep_freed_memory

    return keep_freed_memory()


def _pack(jobs) -> tuple[bytes, list[memoryview]]:
    """The jobs pickled (protocol 5) with their arrays' memory left out: (pickle, the arrays' bytes).

    The arrays are not copied (a contiguous numpy array's buffer is handed over as it is).
    """
    buffers: list[pickle.PickleBuffer] = []
    data = pickle.dumps(jobs, protocol=5, buffer_callback=buffers.append)
    return data, [b.raw() for b in buffers]


def _shared_file(raws: list[memoryview]) -> tuple[int, int, list[tuple[int, int]]]:
    """Write ``raws`` into an anonymous file (``memfd``; else an unlinked temporary file).

    Returns its descriptor, its size and each buffer's (offset, length); offsets are multiples
    of :data:`_ALIGN`.  Written with ``pwrite``, never mapped here: the pages count in no
    process's RSS until the child maps and reads them.
    """
    layout, off = [], 0
    for r in raws:
        layout.append((off, r.nbytes))
        off += -(-r.nbytes // _ALIGN) * _ALIGN
    if hasattr(os, "memfd_create"):
        fd = os.memfd_create("driftproc-figures", getattr(os, "MFD_CLOEXEC", 0))
    else:  # pragma: no cover - Linux has memfd
        import tempfile

        f = tempfile.TemporaryFile()
        fd = os.dup(f.fileno())
        f.close()
    try:
        os.ftruncate(fd, max(off, 1))
        for (o, n), r in zip(layout, raws):
            done = 0
            while done < n:  # one pwrite writes at most about 2 GB
                done += os.pwrite(fd, r[done:], o + done)
    except BaseException:
        os.close(fd)
        raise
    return fd, max(off, 1), layout


def _unpack(conn, msg) -> list:
    """The jobs of a message from :meth:`FigureWorker.submit` (receiving the shared file when there is one).

    Arrays sent through a shared file are views of its private mapping (copy on write: a draw
    that writes into an array changes only its own copy of those pages).
    """
    kind, data, extra, _ = msg  # the last item: at_once
    if kind == "jobs":
        return pickle.loads(data, buffers=extra)
    if kind != "jobs-shared":
        raise ValueError(f"unknown message {kind!r}")
    import mmap
    from multiprocessing import reduction

    size, layout = extra
    fd = reduction.recv_handle(conn)
    try:
        mm = mmap.mmap(fd, size, flags=mmap.MAP_PRIVATE, prot=mmap.PROT_READ | mmap.PROT_WRITE)
    finally:
        os.close(fd)
    view = memoryview(mm)
    return pickle.loads(data, buffers=[view[o:o + n] for o, n in layout])


def _run_one(job) -> tuple[str, BaseException | None]:
    name, draw, args, kwargs = job
    try:
        draw(*args, **kwargs)
        return name, None
    except Exception as e:  # noqa: BLE001 - the parent raises it as the in-process draw would
        return name, e


def _picklable(results):
    out = []
    for name, e in results:
        try:
            pickle.dumps(e)
        except Exception:  # noqa: BLE001 - any error that does not pickle goes back as its text
            e = RuntimeError(str(e))
        out.append((name, e))
    return out


def _run_jobs(jobs, at_once: bool = True) -> list[tuple[str, BaseException | None]]:  # pragma: no cover - child
    """Run the first job here and the others in a fork of this (warm) process, at the same time.

    ``at_once=False`` runs them one after the other here (:data:`AT_ONCE_MAX_ROWS`: why).

    The fork costs a few milliseconds (matplotlib is already imported and its font loaded), and
    the two figures of a run then take the time of the slower one instead of both (measured on
    a 1,000-fix run: 0.28 s and 0.16 s).  A job whose fork fails to answer is left out of the
    result, so the parent draws it in-process.
    """
    if len(jobs) < 2 or not at_once or not hasattr(os, "fork"):
        return [_run_one(j) for j in jobs]
    try:
        r, w = os.pipe()
        pid = os.fork()
    except OSError:
        return [_run_one(j) for j in jobs]
    if pid == 0:  # the grandchild: the other jobs, answered through the pipe
        try:
            os.close(r)
            data = pickle.dumps(_picklable([_run_one(j) for j in jobs[1:]]))
            with os.fdopen(w, "wb") as f:
                f.write(data)
        except BaseException:  # noqa: BLE001 - never return into the caller's code from a fork
            pass
        finally:
            os._exit(0)
    os.close(w)
    results = [_run_one(jobs[0])]
    with os.fdopen(r, "rb") as f:
        data = f.read()
    os.waitpid(pid, 0)
    try:
        results += pickle.loads(data) if data else []
    except Exception:  # noqa: BLE001 - a cut answer: those jobs are drawn by the parent
        pass
    return results


class FigureWorker:
    """A forked process that draws figures; start it early, :meth:`submit` and :meth:`collect` late.

    Parameters
    ----------
    timeout_s : float
        How long :meth:`collect` waits for the child's answer before drawing in-process.
    warm_now : bool
        Import matplotlib in the child at once (default), or only when told (:meth:`warm`) or
        sent the jobs: on a large input the ingest keeps both cores busy, and the import is
        better made during the single-threaded stages that follow it.
    """

    def __init__(self, timeout_s: float = 600.0, *, warm_now: bool = True):
        import multiprocessing

        for stream in (sys.stdout, sys.stderr):  # else text buffered now would be written twice
            try:
                stream.flush()
            except (AttributeError, OSError, ValueError):
                pass
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child, bool(warm_now), self._conn), daemon=True,
                                 name="driftproc-figures")
        self._proc.start()
        child.close()
        self._sent = False
        self._warm_told = bool(warm_now)  # a child that warms at once needs no word
        self.timeout_s = float(timeout_s)

    def warm(self) -> None:
        """Tell a child started with ``warm_now=False`` to import matplotlib now.

        Only the first call sends the word; a child that warmed at once, has its jobs already
        or is closed or dead is not troubled (a dead one is found out by :meth:`submit`).
        """
        if self._warm_told:
            return
        self._warm_told = True
        try:
            self._conn.send(("warm", None, None))
        except (OSError, ValueError) as e:
            log.debug("figure worker: %r", e)

    def submit(self, jobs: list[tuple[str, Callable, tuple, dict[str, Any]]], *, at_once: bool = True) -> bool:
        """Send the child ``(name, draw, args, kwargs)`` jobs: it runs ``draw(*args, **kwargs)`` for each.

        ``at_once``: the jobs run at the same time (the second in a fork of the child), else one
        after the other (:data:`AT_ONCE_MAX_ROWS`).

        The jobs are pickled with protocol 5 and their arrays' memory sent apart: in the message
        when they are small, else written once into an anonymous shared file (``memfd``) whose
        descriptor goes to the child, which maps it: no pickled copy of the data in this process,
        no second one in the child (a 1e6-epoch run's figure columns are about 80 MB).

        Returns False when the child cannot take them (the caller draws in-process).
        """
        try:
            data, raws = _pack(jobs)
            if sum(r.nbytes for r in raws) < SHARED_MIN_BYTES:
                self._conn.send(("jobs", data, [bytearray(r) for r in raws], bool(at_once)))
            else:
                from multiprocessing import reduction

                fd, size, layout = _shared_file(raws)
                try:
                    self._conn.send(("jobs-shared", data, (size, layout), bool(at_once)))
                    reduction.send_handle(self._conn, fd, self._proc.pid)
                finally:
                    os.close(fd)
        except Exception as e:  # noqa: BLE001 - a dead child, or a job that cannot be pickled
            log.debug("figure worker could not take the job (%r); drawing in-process", e)
            return False
        self._sent = self._warm_told = True
        return True

    def collect(self) -> dict[str, BaseException | None]:
        """Wait for the child's answer: name -> None (drawn) or the exception its draw raised.

        Jobs missing from the result (the child failed, timed out or was never sent them) are
        the caller's to draw in-process.
        """
        if not self._sent:
            return {}
        try:
            if not self._conn.poll(self.timeout_s):
                log.debug("figure worker: no answer in %.0f s; drawing in-process", self.timeout_s)
                return {}
            kind, payload = self._conn.recv()
        except Exception as e:  # noqa: BLE001 - EOF (the child died), a broken pipe, an unpicklable answer
            log.debug("figure worker failed (%r); drawing in-process", e)
            return {}
        if kind != "done":
            log.debug("figure worker failed (%s: %s); drawing in-process", kind, payload)
            return {}
        return dict(payload)

    def close(self) -> None:
        """End the child (it ends by itself after one :meth:`submit`); safe to call twice."""
        try:
            self._conn.close()
        except OSError:
            pass
        self._proc.join(timeout=5)
        if self._proc.is_alive():
            self._proc.kill()
            self._proc.join(timeout=5)

    def __enter__(self) -> FigureWorker:
        return self

    def __exit__(self, *exc) -> None:
        self.close()
