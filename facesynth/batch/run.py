"""The batch driver: lines out to a dask.distributed cluster, their files committed here.

By default it starts a ``LocalCluster`` on this machine — worker processes with one thread
each, bound to 127.0.0.1 — and stops it at the end; with a scheduler address it runs on a
cluster someone else started (``dask scheduler`` and ``dask worker``, or docker-compose.yml's)
and leaves it running.  Each worker is readied once by :class:`BatchWorkerPlugin`; each face
is sent to the cluster once (a task of its own, :func:`~facesynth.batch.worker.carry`); each
line is a task that writes its files under temporary names in the output folder, where its
worker sees that folder (the local cluster's always do), or returns their bytes.

The driver alone commits a line: its files — staged by the worker, or written here from the
bytes it sent — are renamed together over their final names when all are whole
(:class:`~facesynth.outputs.Outputs`), then its journal entry is flushed, then the next; the
temporary files of lines never committed (a worker killed mid-line, the batch interrupted)
are removed when the batch ends, and by the next run in that folder.  A worker that dies
mid-line has that line run again on another worker by the scheduler (a line that kills
``ALLOWED_FAILURES`` + 1 workers fails its row); whichever run comes back first is the one
written, once.  Ctrl-C cancels what has not finished, stops the cluster (if it is ours) and
keeps every line already written.
"""

from __future__ import annotations

import contextlib
import logging
import os
import secrets
import signal
import tempfile
import threading
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from facesynth.batch.jobs import Gatherer, InputError, Job, OutputFolder
from facesynth.batch.linetime import LineTime
from facesynth.batch.manifest import OUTPUT_SUFFIX, Line
from facesynth.batch.progress import Progress
from facesynth.batch.results import Journal, Row, can_skip, write_results
from facesynth.outputs import Outputs

#: How many workers may die running one line before it fails (dask's own default, 3).
ALLOWED_FAILURES = 3
#: The error of a line an interrupted batch did not finish.
NOT_RUN = "not run: the batch was interrupted"
#: dask settings of the local cluster (its scheduler, nannies and workers): its monitoring at
#: a pace for lines that take a fraction of a second, not milliseconds.  By default each
#: worker samples its running thread's stack every 10 ms (the dashboard's profile; no
#: dashboard here), checks its event loop every 20 ms, its memory every 100 ms and the
#: system every 500 ms, and the scheduler rebalances queued work: 4 % of a core per worker
#: and 6 % in this process with nothing to do, the first two taking the interpreter lock from
#: the line's thread each time.  At these settings, 0.4 % and 1.4 %; a worker's memory is
#: still watched (limits, restarts) every second.
LOCAL_CLUSTER_CONFIG = {
    "distributed.worker.profile.enabled": False,
    "distributed.admin.tick.interval": "1s",
    "distributed.admin.system-monitor.interval": "2s",
    "distributed.worker.memory.monitor-interval": "1s",
    # every line is queued on the scheduler and goes to the first worker free (one thread
    # each): there is nothing to steal
    "distributed.scheduler.work-stealing": False,
}


@dataclass(frozen=True)
class ClusterOptions:
    """Where the lines run: ``scheduler`` (an address such as ``tcp://HOST:8786``) or, when
    None, a LocalCluster of ``workers`` processes on this machine."""

    workers: int = 1
    scheduler: str | None = None


@dataclass
class Summary:
    """What a batch did: a row per line in manifest order, and where its time went."""

    rows: list[Row]
    startup_s: float = 0.0
    run_s: float = 0.0
    workers: int = 0
    interrupted: bool = False
    worker_pids: set[int] = field(default_factory=set)
    #: where each line's seconds went on its worker (the lines a worker ran, in no order)
    line_times: list[LineTime] = field(default_factory=list)
    #: CPU seconds this process used while the lines ran (the local cluster's scheduler and
    #: nannies run in it too, in the client's event-loop thread), and of them its main
    #: thread's (waiting for results, committing each line's files, the journal, progress)
    driver_cpu_s: float = 0.0
    main_thread_cpu_s: float = 0.0
    #: lines whose worker wrote their files into the output folder itself
    staged_lines: int = 0

    def count(self, status: str) -> int:
        """Rows with ``status``."""
        return sum(r.status == status for r in self.rows)


class ClusterError(RuntimeError):
    """The cluster could not be started or reached, or its workers cannot run the lines."""


def clean_partials(folder: Path) -> None:
    """Remove the temporary files a killed batch left in ``folder`` (never final names)."""
    for tmp in folder.glob(".*-partial-*"):
        if tmp.is_file():
            tmp.unlink(missing_ok=True)


def plan(lines: list[Line], folder: Path) -> tuple[dict[str, Row], list[Job], Gatherer]:
    """Decide each line before anything runs: rows for the lines that are already done
    (skipped) or cannot run (their error), and the jobs for the rest."""
    previous = Journal(folder).read()
    gatherer = Gatherer()
    decided: dict[str, Row] = {}
    jobs: list[Job] = []
    for line in lines:
        if line.problem:
            decided[line.id] = Row(line.id, "error", error=line.problem)
            continue
        try:
            job = gatherer.job(line)
        except InputError as exc:
            decided[line.id] = Row(line.id, "error", error=str(exc))
            continue
        names = line.output_names()
        if can_skip(previous.get(line.id), job.digest, names, folder):
            decided[line.id] = Row(line.id, "skipped", outputs=tuple(names), digest=job.digest)
        else:
            jobs.append(job)
    return decided, jobs, gatherer


def _start(options: ClusterOptions) -> tuple[Any, Any]:
    """A client (and the LocalCluster it owns, or None), the batch plugin registered."""
    import dask
    from distributed import Client, LocalCluster

    dask.config.set({"distributed.scheduler.allowed-failures": ALLOWED_FAILURES})
    cluster = None
    try:
        if options.scheduler is None:
            # workers with glibc's own malloc thresholds, as decface render runs
            # (worker.keep_frames_on_the_heap says why); the nanny reads this at every
            # (re)start of a worker, so it is set for the process, not for this block
            environ = dask.config.get("distributed.nanny.pre-spawn-environ", {})
            dask.config.set(
                {
                    "distributed.nanny.pre-spawn-environ": {
                        k: v for k, v in environ.items() if k != "MALLOC_TRIM_THRESHOLD_"
                    },
                    **LOCAL_CLUSTER_CONFIG,
                }
            )
            cluster = LocalCluster(
                n_workers=options.workers,
                threads_per_worker=1,
                processes=True,
                host="127.0.0.1",
                dashboard_address="127.0.0.1:0",
                silence_logs=logging.ERROR,
                preload=["facesynth.batch.local_worker"],
            )
            client = Client(cluster)
        else:
            # results and faces go through the scheduler: the workers may be on networks
            # this machine cannot reach (containers, other hosts behind the scheduler)
            client = Client(options.scheduler, timeout=10, direct_to_workers=False)
    except (OSError, TimeoutError, ValueError) as exc:
        if cluster is not None:
            cluster.close()
        where = options.scheduler or "a local cluster"
        raise ClusterError(f"cannot start or reach {where}: {exc}") from None
    try:
        from facesynth.batch.worker import BatchWorkerPlugin

        client.register_plugin(BatchWorkerPlugin(), name=BatchWorkerPlugin.name)
    except Exception as exc:  # noqa: BLE001  (whatever a remote worker raised, said plainly)
        _stop(client, cluster)
        raise ClusterError(
            f"the workers cannot ready themselves for decface batch lines (is decface "
            f"installed on them, the same version?): {type(exc).__name__}: {exc}"
        ) from None
    return client, cluster


def _stop(client: Any, cluster: Any) -> None:
    try:
        client.close(timeout=10)
    finally:
        if cluster is not None:
            cluster.close(timeout=10)


def write_outcome(folder: Path, files: dict[str, bytes]) -> None:
    """Write one line's files into ``folder``, all or none, each whole under its final name."""
    with Outputs() as outputs:
        for name, data in files.items():
            outputs.path(folder / name).write_bytes(data)
        outputs.commit()


def commit_staged(folder: Path, staged: dict[str, str], names: list[str]) -> None:
    """Rename the files a worker wrote into ``folder`` under temporary names (final name →
    temporary name) over their final names, all or none; ``names`` are the files the line
    writes.  OSError when one is missing, or names what the line does not write (nothing is
    renamed then, and the line's temporary files named so far are removed; a name that is not
    a temporary name of the line's is never touched)."""
    with Outputs() as outputs:
        for name, tmp in staged.items():
            if (
                name not in names
                or Path(tmp).name != tmp
                or not tmp.startswith(f".{name}-partial-")
            ):
                raise OSError(f"the worker staged {tmp!r} for {name!r}: not this line's")
            outputs.adopt(folder / tmp, folder / name)  # removed unless committed
            if not (folder / tmp).is_file():
                raise OSError(f"the worker's file {tmp} is not in {folder}")
        if sorted(staged) != sorted(names):
            raise OSError(f"the worker staged {sorted(staged)}, not the line's {sorted(names)}")
        outputs.commit()


@contextlib.contextmanager
def output_token(folder: Path) -> Iterator[OutputFolder]:
    """A token file in ``folder`` while the block runs, by which workers that see the same
    folder know it (:class:`~facesynth.batch.jobs.OutputFolder`); its temporary-file name is
    one the next run's :func:`clean_partials` removes if this one is killed."""
    secret = secrets.token_hex(16)
    fd, name = tempfile.mkstemp(prefix=".decface-batch-partial-", suffix=".token", dir=folder)
    try:
        with os.fdopen(fd, "w", encoding="ascii") as f:
            f.write(secret)
        yield OutputFolder(str(folder.resolve()), Path(name).name, secret)
    finally:
        Path(name).unlink(missing_ok=True)


def run_batch(
    lines: list[Line],
    folder: Path,
    options: ClusterOptions,
    *,
    progress: Progress | None = None,
    log: Callable[[str], None] = lambda line: None,
) -> Summary:
    """Run every line of a manifest into ``folder`` (created if missing) and write
    ``folder/results.csv``; ClusterError when the cluster cannot be started or reached."""
    folder.mkdir(parents=True, exist_ok=True)
    clean_partials(folder)
    decided, jobs, gatherer = plan(lines, folder)
    summary = Summary(rows=[])
    journal = Journal(folder)
    failed = sum(r.status == "error" for r in decided.values())
    if progress is not None:
        progress.begin(len(decided))
        progress.update(len(decided), failed)
    if jobs:
        try:
            _run_jobs(jobs, gatherer, options, folder, journal, decided, summary, progress, log)
        except KeyboardInterrupt:
            summary.interrupted = True
    for line in lines:
        summary.rows.append(decided.get(line.id) or Row(line.id, "error", error=NOT_RUN))
    write_results(folder, summary.rows)
    return summary


def _run_jobs(
    jobs: list[Job],
    gatherer: Gatherer,
    options: ClusterOptions,
    folder: Path,
    journal: Journal,
    decided: dict[str, Row],
    summary: Summary,
    progress: Progress | None,
    log: Callable[[str], None],
) -> None:
    from distributed import as_completed

    from facesynth.batch.worker import Outcome, carry, run_job

    t0 = t1 = time.perf_counter()
    cpu1 = thread1 = 0.0
    futures: list[Any] = []
    with contextlib.ExitStack() as stack:
        # undone last in, first out: what has not finished is cancelled, the cluster stops
        # (no worker of ours stages a file after it; a line still running on a cluster of
        # someone else's sees the token gone and removes its own), the token goes, and then
        # the temporary files of lines never committed (a worker killed mid-line)
        stack.callback(clean_partials, folder)
        into = stack.enter_context(output_token(folder))
        client, cluster = _start(options)
        stack.callback(_stop, client, cluster)
        stack.callback(_cancel, futures)
        try:
            summary.workers = len(client.scheduler_info(n_workers=-1)["workers"])
            t1, cpu1, thread1 = time.perf_counter(), time.process_time(), time.thread_time()
            summary.startup_s = t1 - t0
            log(
                f"{summary.workers} worker{'s' if summary.workers != 1 else ''} ready in "
                f"{summary.startup_s:.1f} s ({options.scheduler or 'local cluster'})"
            )
            faces = {
                digest: client.submit(carry, face, key=f"decface-face-{digest[:16]}", pure=False)
                for digest, face in gatherer.faces.items()
                if any(j.face == digest for j in jobs)
            }
            by_key: dict[str, Job] = {}
            for job in jobs:
                key = f"decface-line-{job.id}-{job.digest[:12]}-{os.getpid()}-{t0:.0f}"
                face = faces.get(job.face) if job.face else None
                future = client.submit(run_job, job, face, into, key=key, pure=False)
                by_key[future.key] = job
                futures.append(future)
            failed = sum(r.status == "error" for r in decided.values())
            if progress is not None:
                progress.begin(len(decided))
            for future in as_completed(futures):
                job = by_key[future.key]
                if job.id in decided:  # written once, whatever the scheduler does
                    continue
                row: Row | None = None
                try:
                    outcome: Outcome = future.result()
                except Exception as exc:  # noqa: BLE001  (a line the cluster could not run fails alone)
                    row = Row(job.id, "error", error=_cluster_reason(exc), digest=job.digest)
                else:
                    summary.worker_pids.add(outcome.worker_pid)
                    summary.staged_lines += bool(outcome.staged)
                    if outcome.time is not None:
                        summary.line_times.append(outcome.time)
                with _ctrl_c_deferred():  # the files on disk and the line's row agree
                    if row is None:
                        row = _written(folder, job, outcome)
                    journal.append(row)
                    decided[job.id] = row
                future.release()
                failed += row.status == "error"
                if progress is not None:
                    progress.update(len(decided), failed)
        finally:
            if summary.startup_s:
                summary.run_s = time.perf_counter() - t1
                summary.driver_cpu_s = time.process_time() - cpu1
                summary.main_thread_cpu_s = time.thread_time() - thread1


def _cancel(futures: list[Any]) -> None:
    for future in futures:
        if not future.done():
            future.cancel()


@contextlib.contextmanager
def _ctrl_c_deferred() -> Iterator[None]:
    """SIGINT and SIGTERM held back while a line's files are renamed into place and its row
    is recorded: a Ctrl-C then lands after both, never between them (a file under its final
    name whose row says "not run").  Only on the main thread, where Python handles signals.

    The signals are caught, not masked: a signal sent to the whole process (a terminal's
    Ctrl-C goes to the process group) is delivered to whichever thread does not mask it —
    the cluster client's event-loop thread — and Python would still raise it here."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    held: list[int] = []

    def hold(signum: int, _frame: object) -> None:
        held.append(signum)

    previous = {s: signal.signal(s, hold) for s in (signal.SIGINT, signal.SIGTERM)}
    try:
        yield
    finally:
        for signum, handler in previous.items():
            signal.signal(signum, signal.SIG_DFL if handler is None else handler)
        for caught in dict.fromkeys(held):
            signal.raise_signal(caught)  # to its own handler now, after the row is recorded


def _written(folder: Path, job: Job, outcome: Any) -> Row:
    """Write a finished line's files and return its row."""
    if not outcome.ok:
        return Row(job.id, "error", outcome.seconds, error=outcome.error, digest=job.digest)
    try:
        if outcome.staged:
            commit_staged(folder, outcome.staged, [job.id + OUTPUT_SUFFIX[o] for o in job.outputs])
        else:
            write_outcome(folder, outcome.files)
    except OSError as exc:
        return Row(
            job.id, "error", outcome.seconds, error=f"cannot write: {exc}", digest=job.digest
        )
    names = outcome.staged or outcome.files
    return Row(job.id, "ok", outcome.seconds, tuple(names), digest=job.digest)


def _cluster_reason(exc: BaseException) -> str:
    from distributed.scheduler import KilledWorker

    if isinstance(exc, KilledWorker):
        return (
            f"the worker running this line died {ALLOWED_FAILURES + 1} times (each time it "
            "was run again elsewhere): the line itself seems to kill workers"
        )
    return f"{type(exc).__name__}: {exc}"
