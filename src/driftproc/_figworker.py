"""Draw a run's figures in a second process that imports matplotlib while the run computes.

On a day's log the figures' fixed cost is most of a ``driftproc run``: importing
``matplotlib.pyplot`` and loading its fonts take 0.5-0.8 s of one core, during which the
other core of a 2-core laptop idles.  A :class:`FigureWorker` forks at the start of the run;
the child imports matplotlib (and draws a throw-away text so the font is loaded) while the
parent ingests and filters, then draws the figures it is sent.  Measured on this 2-core
machine: ``import numpy, pandas, pyproj, pyarrow.parquet`` then ``matplotlib.pyplot`` in one
process 1.46-1.81 s, with the second import in a forked child 1.06-1.16 s (threads do not help:
an import holds the GIL).

Only where ``fork`` is safe (Linux and other POSIX systems; not macOS, where forking a process
that uses the system frameworks is unsafe, nor Windows) and only for inputs small enough that
a second copy of the figure's data costs little (:data:`MAX_INPUT_BYTES`); everywhere else the
figures are drawn in the run's own process, as they are when the worker fails in any way (it
never loses a figure: the parent draws what the child did not report as drawn).
"""

from __future__ import annotations

import logging
import os
import pickle
import sys
from collections.abc import Callable
from typing import Any

log = logging.getLogger(__name__)

__all__ = ["FigureWorker", "MAX_INPUT_BYTES", "worker_wanted"]

#: inputs larger than this (bytes of raw logs, about 450,000 epochs of NMEA GGA+RMC) draw their
#: figures in the run's process: at 1e6 epochs a second copy of the velocity table would add
#: 0.2-0.3 GB to the run's memory, and the import the worker hides is a small part of the time
MAX_INPUT_BYTES = 64 << 20


def worker_wanted(input_bytes: int) -> bool:
    """Whether a forked figure worker pays off and is safe: ``fork``, one thread, two cores, small inputs.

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
    """
    from driftproc.plots._mpl import pyplot

    plt = pyplot()
    fig = plt.figure(figsize=(1, 1), dpi=20)
    fig.text(0.5, 0.5, "0.1 m s\u207b\u00b9")
    fig.canvas.draw()
    plt.close(fig)


def _serve(conn) -> None:  # pragma: no cover - runs in the child (tests check its effects)
    try:
        _serve_jobs(conn)
    except KeyboardInterrupt:  # Ctrl-C reaches the whole process group: the parent reports it
        pass


def _serve_jobs(conn) -> None:  # pragma: no cover - runs in the child
    try:
        _warm()
    except Exception as e:  # noqa: BLE001 - reported to the parent, which draws in-process
        conn.send(("warm-failed", repr(e)))
        return
    try:
        jobs = conn.recv()
    except (EOFError, OSError):
        return  # the parent needs no figure after all
    results = _run_jobs(jobs)
    try:
        conn.send(("done", results))
    except Exception:  # noqa: BLE001 - an unpicklable error: send its text
        conn.send(("done", _picklable(results)))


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


def _run_jobs(jobs) -> list[tuple[str, BaseException | None]]:  # pragma: no cover - runs in the child
    """Run the first job here and the others in a fork of this (warm) process, at the same time.

    The fork costs a few milliseconds (matplotlib is already imported and its font loaded), and
    the two figures of a run then take the time of the slower one instead of both (measured on
    a 1,000-fix run: 0.28 s and 0.16 s).  A job whose fork fails to answer is left out of the
    result, so the parent draws it in-process.
    """
    if len(jobs) < 2 or not hasattr(os, "fork"):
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
    """

    def __init__(self, timeout_s: float = 600.0):
        import multiprocessing

        for stream in (sys.stdout, sys.stderr):  # else text buffered now would be written twice
            try:
                stream.flush()
            except (AttributeError, OSError, ValueError):
                pass
        ctx = multiprocessing.get_context("fork")
        self._conn, child = ctx.Pipe()
        self._proc = ctx.Process(target=_serve, args=(child,), daemon=True, name="driftproc-figures")
        self._proc.start()
        child.close()
        self._sent = False
        self.timeout_s = float(timeout_s)

    def submit(self, jobs: list[tuple[str, Callable, tuple, dict[str, Any]]]) -> bool:
        """Send the child ``(name, draw, args, kwargs)`` jobs: it runs ``draw(*args, **kwargs)`` for each.

        Returns False when the child cannot take them (the caller draws in-process).
        """
        try:
            self._conn.send(jobs)
        except Exception as e:  # noqa: BLE001 - a dead child, or a job that cannot be pickled
            log.debug("figure worker could not take the job (%r); drawing in-process", e)
            return False
        self._sent = True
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
            log.debug("figure worker could not start matplotlib (%s); drawing in-process", payload)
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
