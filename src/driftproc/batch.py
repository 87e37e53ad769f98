"""Every deployment folder of a tree through the ``driftproc run`` chain, on Dask.

A *deployment folder* is a folder that directly holds at least one log file
(see :func:`find_deployments`); it is given to ``driftproc run`` as it is.  Each one is
processed exactly as ``driftproc run FOLDER -o OUTROOT/<relative path>``
would process it, as one task on a ``dask.distributed`` cluster: an embedded
:class:`~distributed.LocalCluster` (processes, one single-threaded worker per
core) or an existing scheduler.

Resumability
------------
After a deployment succeeds, ``OUTROOT/<dep>/.batch.json`` records the
status, the input files, the configuration hash and the output files.  A
deployment is *up to date*, and skipped, when that record says ``ok`` with the
same configuration hash and the same input files, and every output exists and
is newer than every input file and than the config file.  Anything else
(changed config, touched or added input, missing output, a previous failure or
an interrupted run) reprocesses it.  Outputs that batch wrote are replaced
without ``overwrite``; outputs in a folder batch did not write (no
``.batch.json``) are refused unless ``overwrite`` is given.

A failing deployment is reported (stage, file, message) and does not stop the
others.

For Jupyter::

    from driftproc.batch import run_batch
    report = run_batch("deployments/", "out/", workers=2)
    print(report.table())
"""

from __future__ import annotations

import contextlib
import hashlib
import json
import logging
import os
import sys
import time
import traceback
from collections.abc import Iterable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

from driftproc import __version__
from driftproc.errors import DriftprocError, InputError, OutputError

__all__ = [
    "BATCH_RECORD",
    "DeploymentResult",
    "BatchReport",
    "find_deployments",
    "scan_deployments",
    "merge_configs",
    "deployment_inputs",
    "output_names",
    "config_hash",
    "up_to_date",
    "process_deployment",
    "run_batch",
    "format_table",
]

log = logging.getLogger(__name__)

#: the per-deployment record written into each output folder
BATCH_RECORD = ".batch.json"


# ----------------------------------------------------------------------------- discovery
def _is_log(p: Path) -> bool:
    """A file that may be a log: regular, not hidden, not empty, not a known non-log suffix or name."""
    from driftproc.stages.ingest import is_log_candidate

    try:
        return is_log_candidate(p) and p.stat().st_size > 0
    except OSError:
        return False


def scan_deployments(root: str | os.PathLike, *, exclude: Iterable[str | os.PathLike] = ()
                     ) -> tuple[list[Path], list[Path]]:
    """Deployment folders under ``root``, and the leaf folders that hold no log.

    A deployment folder directly holds at least one log file: a regular,
    non-hidden, non-empty file that ingest would read (not a note, config,
    sheet or driftproc output; see :func:`driftproc.stages.ingest.expand_inputs`).
    ``root`` itself is a deployment only when no folder below it is: a stray
    file at the top of a season's tree (``done``, a zip) does not make the
    whole tree one deployment.  Hidden folders and the ``exclude`` trees (an
    output root inside ``root``) are not searched.  Leaf folders (no
    sub-folder) without a log are returned second, to be reported.

    Raises
    ------
    InputError
        ``root`` is not a folder.
    """
    root = Path(root)
    if not root.is_dir():
        raise InputError(f"{root}: not a folder")
    excl = {Path(e).resolve() for e in exclude}
    found, empty = [], []
    root_has_logs = False
    for dirpath, dirnames, filenames in os.walk(root):
        d = Path(dirpath)
        if d.resolve() in excl:
            dirnames[:] = []
            continue
        dirnames[:] = sorted(n for n in dirnames if not n.startswith(".")
                             and (d / n).resolve() not in excl)
        has_logs = any(_is_log(d / f) for f in filenames)
        if d == root:
            root_has_logs = has_logs
        elif has_logs:
            found.append(d)
        elif not dirnames:
            empty.append(d)
    if root_has_logs:
        if found:
            log.warning("%s: files at the top of the tree are not processed (the deployments are its folders)",
                        root)
        else:
            found.append(root)
    return sorted(found), sorted(empty)


def find_deployments(root: str | os.PathLike, *, exclude: Iterable[str | os.PathLike] = ()) -> list[Path]:
    """Deployment folders under ``root`` (see :func:`scan_deployments`), sorted.

    Raises
    ------
    InputError
        ``root`` is not a folder, or holds no deployment folder.
    """
    found, _ = scan_deployments(root, exclude=exclude)
    if not found:
        raise InputError(f"{root}: no deployment folder (a folder holding log files) found")
    return found


def deployment_inputs(folder: str | os.PathLike) -> list[Path]:
    """The files ``driftproc run FOLDER`` reads (the rule of ``expand_inputs``)."""
    from driftproc.stages.ingest import expand_inputs

    return expand_inputs([folder])


def output_names(figure: bool = True, keep_stages: bool = False) -> list[str]:
    """The files a run writes into a deployment's output folder (:func:`driftproc.pipeline.output_names`)."""
    from driftproc.pipeline import output_names as names

    return names(figure, keep_stages)


def _canonical(obj: Any) -> str:
    return json.dumps(obj, sort_keys=True, separators=(",", ":"), default=str)


def config_hash(config: dict | None, options: dict | None = None) -> str:
    """SHA-256 of the run-relevant configuration and options.

    ``config`` is the parsed TOML (its ``[batch]`` table is ignored: it
    chooses how to run, not what is computed); ``options`` are the run options
    in force (``figure``, ``local_frame``).  The driftproc version is included,
    so a new version reprocesses.
    """
    cfg = {k: v for k, v in (config or {}).items() if k != "batch"}
    payload = {"config": cfg, "options": options or {}, "driftproc_version": __version__}
    return hashlib.sha256(_canonical(payload).encode()).hexdigest()


def _run_options(config: dict, figure: bool | None, local_frame: bool | None,
                 keep_stages: bool | None = None) -> dict:
    """``figure`` / ``local_frame`` / ``keep_stages`` as ``driftproc run`` resolves them (flag, then [run])."""
    table = config.get("run", {})
    table = table if isinstance(table, dict) else {}

    def pick(flag, key, default):
        return bool(table.get(key, default)) if flag is None else bool(flag)

    return {"figure": pick(figure, "figure", True), "local_frame": pick(local_frame, "local_frame", True),
            "keep_stages": pick(keep_stages, "keep_stages", False)}


# ----------------------------------------------------------------------------- results
@dataclass
class DeploymentResult:
    """The outcome of one deployment.

    Attributes
    ----------
    deployment : str
        Its path relative to the batch root (``"."`` for the root itself).
    status : {"ok", "skipped", "failed"}
    drifters, fixes : int
        Drifters and ingested epochs (from the run, or from the record when skipped).
    seconds : float
        Wall time of the processing (0 when skipped).
    message : str
        Why it was skipped or failed; for a failure, the error text.
    stage : str or None
        For a failure: the step that failed (``ingest``, ``gaps``, ...,
        ``summary``, ``figure``, ``outputs``).
    file : str or None
        For a failure: the file being read or written when it failed.
    worker : str or None
        The Dask worker that ran it.
    """

    deployment: str
    status: str
    drifters: int = 0
    fixes: int = 0
    seconds: float = 0.0
    message: str = ""
    stage: str | None = None
    file: str | None = None
    worker: str | None = None
    input_dir: str = ""
    output_dir: str = ""

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass
class BatchReport:
    """All deployments' results, in deployment order."""

    results: list[DeploymentResult] = field(default_factory=list)
    seconds: float = 0.0
    scheduler: str = ""

    @property
    def failed(self) -> list[DeploymentResult]:
        return [r for r in self.results if r.status == "failed"]

    def counts(self) -> dict:
        out = {"ok": 0, "skipped": 0, "failed": 0}
        for r in self.results:
            out[r.status] = out.get(r.status, 0) + 1
        return out

    def table(self) -> str:
        return format_table(self.results)


def format_table(results: Iterable[DeploymentResult]) -> str:
    """The final table: deployment, status, drifters, fixes, seconds, message."""
    results = list(results)
    w = max([10] + [len(r.deployment) for r in results]) + 2
    lines = [f"{'deployment':<{w}}{'status':<9}{'drifters':>8}{'fixes':>10}{'seconds':>9}  message"]
    for r in results:
        msg = r.message
        if r.status == "failed" and r.stage:
            msg = f"[{r.stage}] {msg}"
        lines.append(f"{r.deployment:<{w}}{r.status:<9}{r.drifters:>8}{r.fixes:>10}{r.seconds:>9.1f}  {msg}")
    return "\n".join(lines)


# ----------------------------------------------------------------------------- up-to-date rule
def _read_record(outdir: Path) -> dict | None:
    p = outdir / BATCH_RECORD
    try:
        with open(p, encoding="utf-8") as f:
            rec = json.load(f)
    except FileNotFoundError:
        return None
    except (OSError, ValueError) as e:
        log.warning("%s: unreadable batch record (%s); the deployment is reprocessed", p, e)
        return {}
    return rec if isinstance(rec, dict) else {}


def _write_record(outdir: Path, rec: dict) -> None:
    from driftproc.io.stagefile import atomic_write

    atomic_write(outdir / BATCH_RECORD, lambda f: f.write((json.dumps(rec, indent=1) + "\n").encode()))


def up_to_date(
    input_dir: str | os.PathLike,
    outdir: str | os.PathLike,
    chash: str,
    *,
    figure: bool = True,
    keep_stages: bool = False,
    config_paths: Iterable[str | os.PathLike] = (),
) -> tuple[bool, str]:
    """Whether a deployment can be skipped, and why (or why not).

    True when ``outdir/.batch.json`` says ``ok`` with configuration hash
    ``chash`` and the same input file names, and every output exists and is
    newer (modification time) than every input file and config file.
    """
    outdir = Path(outdir)
    rec = _read_record(outdir)
    if rec is None:
        return False, "not processed yet"
    if rec.get("status") != "ok":
        return False, f"previous status {rec.get('status', 'unknown')}"
    if rec.get("config_hash") != chash:
        return False, "configuration changed"
    try:
        files = deployment_inputs(input_dir)
    except DriftprocError as e:
        return False, str(e)
    if sorted(rec.get("inputs", [])) != sorted(p.name for p in files):
        return False, "input files changed"
    newest = max([p.stat().st_mtime_ns for p in files] + [Path(c).stat().st_mtime_ns for c in config_paths])
    for n in output_names(figure, keep_stages):
        p = outdir / n
        try:
            m = p.stat().st_mtime_ns
        except FileNotFoundError:
            return False, f"{n} missing"
        if m <= newest:
            return False, f"{n} older than its inputs"
    return True, "up to date"


# ----------------------------------------------------------------------------- the task
def _worker_name() -> str | None:
    try:
        from distributed import get_worker

        return get_worker().address
    except (ImportError, ValueError):
        return None


def process_deployment(spec: dict) -> DeploymentResult:
    """Process one deployment (the Dask task); never raises for a bad deployment.

    ``spec`` keys: ``name``, ``input_dir``, ``output_dir``, ``config`` (the
    parsed config for this deployment: the batch config with the folder's
    ``driftproc.toml`` over it), ``config_source`` (its name in messages),
    ``config_hash``, ``overwrite`` and the resolved ``figure``,
    ``local_frame``, ``keep_stages``.  The folder's ``.batch.json`` is set to
    ``running`` first and to ``ok``/``failed`` at the end, so an interrupted
    batch reprocesses the deployment.
    """
    from driftproc.errors import RunFailed
    from driftproc.pipeline import run_deployment

    name = spec["name"]
    ind, outd = Path(spec["input_dir"]), Path(spec["output_dir"])
    t0 = time.perf_counter()
    res = DeploymentResult(deployment=name, status="failed", input_dir=str(ind), output_dir=str(outd),
                           worker=_worker_name())
    try:
        files = deployment_inputs(ind)
    except DriftprocError as e:
        res.stage, res.file, res.message = "ingest", str(ind), str(e)
        return res
    names = output_names(spec["figure"], spec["keep_stages"])
    rec = {"status": "running", "deployment": name, "input_dir": str(ind),
           "inputs": sorted(p.name for p in files), "config_hash": spec["config_hash"],
           "config": spec.get("config_source"), "driftproc_version": __version__}
    prior = _read_record(outd)
    owned = False  # True once this task has written its record into outd
    # batch owns a folder it wrote a record into: its outputs are replaced without --overwrite
    overwrite = bool(spec.get("overwrite")) or prior is not None
    try:
        if not overwrite:  # refuse someone else's outputs before writing the record
            from driftproc.io.stagefile import check_output_path

            for n in names:
                check_output_path(outd / n, False)
        outd.mkdir(parents=True, exist_ok=True)
        _write_record(outd, rec)
        owned = True
        out = run_deployment([ind], outd, config=spec["config"], config_source=spec.get("config_source"),
                             overwrite=overwrite, figure=spec["figure"], local_frame=spec["local_frame"],
                             keep_stages=spec["keep_stages"], keep_frames=False)
    except RunFailed as e:
        res.stage, res.file, res.message = e.stage, e.file, str(e)
    except (DriftprocError, ValueError) as e:
        res.stage, res.file, res.message = "outputs", str(outd), str(e)
    except Exception as e:  # noqa: BLE001 - reported with its traceback, never hidden
        res.stage = "internal"
        res.message = f"internal error {type(e).__name__}: {e}"
        res.file = str(ind)
        log.error("%s: %s", name, traceback.format_exc())
        rec["traceback"] = traceback.format_exc()
    else:
        res.drifters, res.fixes = out.drifters, out.fixes
        if out.unreadable:  # driftproc run exits 1: some logs unreadable
            res.stage = "ingest"
            res.file = "; ".join(f for f, _ in out.unreadable)
            res.message = f"{len(out.unreadable)} input file(s) could not be read: " + "; ".join(
                m for _, m in out.unreadable)
        else:
            res.status, res.message = "ok", f"{len(out.outputs)} files"
    res.seconds = time.perf_counter() - t0
    rec.update(status=res.status, stage=res.stage, file=res.file, message=res.message,
               drifters=res.drifters, fixes=res.fixes, seconds=round(res.seconds, 3),
               outputs=names if res.status == "ok" else [],
               finished=time.strftime("%Y-%m-%dT%H:%M:%SZ", time.gmtime()))
    if owned:
        try:
            _write_record(outd, rec)
        except OutputError as e:
            if res.status == "ok":
                res.status, res.stage, res.file, res.message = "failed", "outputs", str(outd / BATCH_RECORD), str(e)
    return res


# ----------------------------------------------------------------------------- the batch
#: a deployment folder's own config, laid over the batch config for that deployment
LOCAL_CONFIG = "driftproc.toml"
#: a deployment folder's deployment sheet (drifter,deployed,recovered), used unless the config names one
SHEET = "deployments.csv"


def merge_configs(base: dict, local: dict) -> dict:
    """``base`` with ``local`` laid over it, table by table (a key of ``local`` wins).

    >>> merge_configs({"filter": {"cutoff_hz": 0.05, "order": 5}}, {"filter": {"cutoff_hz": 0.04}})
    {'filter': {'cutoff_hz': 0.04, 'order': 5}}
    """
    out = dict(base)
    for k, v in local.items():
        out[k] = merge_configs(out[k], v) if isinstance(v, dict) and isinstance(out.get(k), dict) else v
    return out


def _deployment_config(folder: Path, config: dict, config_path) -> tuple[dict, list[str], str | None]:
    """The config for one deployment, the config files it comes from, and its name in messages."""
    from driftproc.config import check_keys, load_config
    from driftproc.pipeline import RUN_TABLES

    paths = [str(config_path)] if config_path else []
    cfg, source = config, str(config_path) if config_path else None
    local = folder / LOCAL_CONFIG
    if local.is_file():
        local_cfg = load_config(local)
        # a deployment's own config holds run tables only: anything else is a typo (the pipeline then
        # checks every key of those tables)
        check_keys(local_cfg, RUN_TABLES, "top level", source=str(local))
        cfg = merge_configs(config, local_cfg)
        paths.append(str(local))
        source = " + ".join(paths)
    # the deployment sheet beside the logs, unless the config names one
    ingest = cfg.get("ingest", {}) if isinstance(cfg.get("ingest", {}), dict) else {}
    sheet = folder / SHEET
    if ingest.get("deployments"):
        sheet = Path(ingest["deployments"])
    elif sheet.is_file():
        cfg = merge_configs(cfg, {"ingest": {"deployments": str(sheet)}})
    if sheet.is_file():
        paths.append(str(sheet))  # a changed sheet reprocesses the deployment
    return cfg, paths, source


def _plan(root: Path, outroot: Path, config: dict, config_path, overwrite, figure, local_frame,
          keep_stages=None):
    """The deployments to process (task specs), the up-to-date ones and the folders without logs (results)."""
    if outroot.resolve() == root.resolve():
        raise OutputError(f"{outroot}: the output root is the input root; choose another -o folder")
    if outroot.exists() and not outroot.is_dir():
        raise OutputError(f"{outroot} exists and is not a folder")
    if outroot.is_dir() and any(_is_log(p) for p in outroot.iterdir()):
        raise OutputError(f"{outroot}: the output root holds log files (it is an input folder); "
                          "choose another -o folder")
    deps, empty = scan_deployments(root, exclude=[outroot])
    if not deps:
        raise InputError(f"{root}: no deployment folder (a folder holding log files) found")
    try:
        outroot.mkdir(parents=True, exist_ok=True)
    except OSError as e:
        raise OutputError(f"{outroot}: cannot create folder: {e.strerror or e}") from None
    specs, done = [], []
    for d in empty:
        log.warning("%s: no log files; not a deployment", d)
        done.append(DeploymentResult(deployment=d.relative_to(root).as_posix(), status="empty",
                                     message="no log files in this folder", input_dir=str(d)))
    in_dirs = {d.resolve() for d in deps}
    for d in deps:
        rel = d.relative_to(root)
        name = rel.as_posix() if str(rel) != "." else "."
        outd = outroot / rel
        if outd.resolve() in in_dirs or d.resolve().is_relative_to(outd.resolve()):
            raise OutputError(f"{outd}: output folder of {name} is an input folder; choose another -o folder")
        try:
            cfg, cfg_paths, cfg_source = _deployment_config(d, config, config_path)
        except DriftprocError as e:  # a bad driftproc.toml fails that deployment only
            done.append(DeploymentResult(deployment=name, status="failed", stage="config",
                                         file=str(d / LOCAL_CONFIG), message=str(e), input_dir=str(d),
                                         output_dir=str(outd)))
            continue
        opts = _run_options(cfg, figure, local_frame, keep_stages)
        chash = config_hash(cfg, opts)
        if not overwrite:
            ok, why = up_to_date(d, outd, chash, figure=opts["figure"], keep_stages=opts["keep_stages"],
                                 config_paths=cfg_paths)
            if ok:
                rec = _read_record(outd) or {}
                done.append(DeploymentResult(deployment=name, status="skipped", drifters=rec.get("drifters", 0),
                                             fixes=rec.get("fixes", 0), message=why, input_dir=str(d),
                                             output_dir=str(outd)))
                continue
            log.info("%s: %s", name, why)
        specs.append({"name": name, "input_dir": str(d), "output_dir": str(outd), "config_hash": chash,
                      "config": cfg, "config_source": cfg_source, "overwrite": overwrite, **opts})
    return specs, done


@contextlib.contextmanager
def _client(scheduler: str | None, workers: int | None, processes: bool, timeout_s: float):
    from distributed import Client, LocalCluster

    if scheduler:
        try:
            client = Client(scheduler, timeout=timeout_s)
        except (OSError, TimeoutError) as e:
            raise DriftprocError(f"cannot connect to the Dask scheduler at {scheduler}: {e}") from None
        try:
            yield client, scheduler
        finally:
            client.close()
        return
    n = workers or os.cpu_count() or 1
    with LocalCluster(n_workers=n, threads_per_worker=1, processes=processes, dashboard_address=None,
                      silence_logs=logging.ERROR) as cluster, Client(cluster) as client:
        yield client, f"local cluster, {n} worker(s) ({'processes' if processes else 'threads'})"


def run_batch(
    root: str | os.PathLike,
    outroot: str | os.PathLike,
    *,
    config_path: str | os.PathLike | None = None,
    scheduler: str | None = None,
    workers: int | None = None,
    client=None,
    processes: bool = True,
    overwrite: bool = False,
    figure: bool | None = None,
    local_frame: bool | None = None,
    keep_stages: bool | None = None,
    deployments: str | os.PathLike | None = None,
    window: str | None = None,
    progress: bool | None = None,
    timeout_s: float = 30.0,
) -> BatchReport:
    """Every deployment folder under ``root`` through the run chain, on Dask.

    Parameters
    ----------
    root : path
        The tree of deployment folders.
    outroot : path
        Outputs go to ``outroot/<deployment's path relative to root>/``.
    config_path : path, optional
        TOML config for every deployment; a ``driftproc.toml`` inside a
        deployment folder is laid over it for that deployment
        (:func:`merge_configs`).
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); by default
        an embedded LocalCluster.
    workers : int, optional
        LocalCluster workers (default: one per core); ``0`` runs the
        deployments one after the other in this process, without Dask.
    client : distributed.Client, optional
        Use this client (e.g. a test's cluster); overrides ``scheduler``.
    processes : bool
        LocalCluster workers as processes (default) or threads.
    overwrite : bool
        Reprocess every deployment and replace any existing outputs.
    figure, local_frame, keep_stages : bool, optional
        As ``driftproc run --figure/--local/--keep-stages`` (default: the
        ``[run]`` table, else figure and local frame on, stages not kept).
    deployments : path, optional
        A deployment sheet for every deployment (``[ingest] deployments``);
        without it, a ``deployments.csv`` inside a deployment folder is used
        for that deployment.
    window : {"auto", "none"}, optional
        ``[ingest] window``: in-water detection for drifters without a sheet row.
    progress : bool, optional
        tqdm bar on stderr (default: when stderr is a terminal).
    timeout_s : float
        Seconds to wait for a scheduler connection.

    Returns
    -------
    BatchReport
    """
    from driftproc.config import load_config

    t0 = time.perf_counter()
    root, outroot = Path(root), Path(outroot)
    config = load_config(Path(config_path)) if config_path is not None else {}
    given = {k: v for k, v in (("deployments", str(deployments) if deployments else None),
                               ("window", window)) if v is not None}
    if given:
        config = merge_configs(config, {"ingest": given})
    specs, skipped = _plan(root, outroot, config, config_path, overwrite, figure, local_frame, keep_stages)
    results = {r.deployment: r for r in skipped}
    if progress is None:
        progress = sys.stderr.isatty()
    bar = None
    if progress and specs:
        from tqdm import tqdm

        bar = tqdm(total=len(specs), desc="driftproc batch", unit="deployment", file=sys.stderr)
    where = ""
    try:
        if not specs:
            where = "nothing to do"
        elif workers == 0 and client is None and not scheduler:
            where = "serial, in this process"
            for s in specs:
                r = process_deployment(s)
                results[r.deployment] = r
                if bar is not None:
                    bar.set_postfix_str(f"{r.deployment} {r.status}")
                    bar.update(1)
        else:
            with contextlib.ExitStack() as stack:
                if client is None:
                    client, where = stack.enter_context(_client(scheduler, workers, processes, timeout_s))
                else:
                    where = str(getattr(client, "scheduler", None) and client.scheduler.address)
                results.update(_submit_all(client, specs, bar))
    finally:
        if bar is not None:
            bar.close()
    order = sorted(results)
    return BatchReport(results=[results[k] for k in order], seconds=time.perf_counter() - t0, scheduler=where)


def _submit_all(client, specs: list[dict], bar) -> dict:
    from distributed import as_completed

    futs = {client.submit(process_deployment, s, key=f"driftproc-batch-{s['name']}-{time.time_ns()}",
                          pure=False, retries=0): s for s in specs}
    out = {}
    for fut in as_completed(futs):
        s = futs[fut]
        try:
            r = fut.result()
        except Exception as e:  # noqa: BLE001 - a lost worker (KilledWorker, OOM) fails this deployment only
            r = DeploymentResult(deployment=s["name"], status="failed", stage="worker", file=s["input_dir"],
                                 message=f"{type(e).__name__}: {e}", input_dir=s["input_dir"],
                                 output_dir=s["output_dir"])
        out[r.deployment] = r
        if bar is not None:
            bar.set_postfix_str(f"{r.deployment} {r.status}")
            bar.update(1)
    return out
