"""What runs on a batch worker: the plugin that readies each worker once, and one line's render.

:class:`BatchWorkerPlugin` runs once in every worker process as it joins (a dask
``WorkerPlugin``): it loads the lexicon and voices and renders a short clip, which loads the
face and its textures and compiles (or loads from numba's cache) the synthesizer and
renderer, so no line pays the start-up that each ``decface render`` pays.  :func:`run_job`
renders one line with ``decface render``'s own code (:mod:`facesynth.clip`).  A worker that
sees the driver's output folder (:class:`~facesynth.batch.jobs.OutputFolder`: the local
cluster's, or a shared disk) writes the line's files there under temporary names and returns
only those names; the driver renames them into place together and records the line, so a
batch killed at any moment still leaves no half file under a final name, and the files never
cross the network, the scheduler or the driver's process.  Any other worker renders into a
folder of its own and returns the files' bytes, which the driver writes: workers need no
shared disk.  Either way the driver alone commits a line, so a line run twice (its worker
died and it was run again elsewhere) is still written once.
"""

from __future__ import annotations

import atexit
import os
import tempfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from distributed import WorkerPlugin

from facesynth.batch.jobs import FaceFiles, Job, OutputFolder
from facesynth.batch.linetime import LineTime, Stopwatch
from facesynth.batch.manifest import OUTPUT_SUFFIX, TIMELINE_FORMAT
from facesynth.outputs import Outputs

#: Clips among the outputs (the others are the WAV and the timelines).
CLIP_OUTPUTS = ("mp4", "gif")
#: Threads of a line's MP4 encoder: one, the line's own.  A worker is one thread and the
#: cluster runs one worker per core; x264's slice threads would only take the other workers'
#: cores (and wake each other for every frame), for more CPU per line, not more lines.
ENCODER_THREADS = 1


@dataclass(frozen=True)
class Outcome:
    """One line's render as it comes back from its worker: ``files`` maps each output's file
    name to its bytes, or — written by the worker into the driver's folder — ``staged`` maps it
    to the temporary file's name there (both empty when it failed, with ``error`` saying
    why)."""

    id: str
    digest: str
    ok: bool
    seconds: float
    files: dict[str, bytes] = field(default_factory=dict)
    staged: dict[str, str] = field(default_factory=dict)
    error: str = ""
    warnings: tuple[str, ...] = ()
    worker_pid: int = 0
    #: where the line's seconds went on its worker
    time: LineTime | None = None


class _Faces:
    """Faces this worker has been sent, unpacked (a photo fitted) once each, by hash."""

    def __init__(self) -> None:
        self._dir: tempfile.TemporaryDirectory[str] | None = None
        self._meshes: dict[str, Path] = {}

    def mesh(self, face: FaceFiles) -> Path:
        """The mesh file of ``face`` on this worker (PortraitError: a photo without a face
        that can be animated; MeshError: a bad face file)."""
        found = self._meshes.get(face.digest)
        if found is not None:
            return found
        from facesynth.portrait import resolve_face

        if self._dir is None:
            self._dir = tempfile.TemporaryDirectory(prefix="decface-batch-faces-")
            atexit.register(self._dir.cleanup)
        folder = Path(self._dir.name) / face.digest[:16]
        folder.mkdir(exist_ok=True)
        for f in face.files:
            (folder / f.name).parent.mkdir(parents=True, exist_ok=True)
            (folder / f.name).write_bytes(f.data)
        path = resolve_face(folder / face.files[0].name)
        assert path is not None
        self._meshes[face.digest] = path
        return path


FACES = _Faces()


#: glibc's mallopt parameters, and the size under which allocations stay on the heap.
_M_TRIM_THRESHOLD, _M_MMAP_THRESHOLD = -1, -3
HEAP_BYTES = 16 * 2**20


def keep_frames_on_the_heap() -> bool:
    """Let this process's allocator keep frame-sized buffers: dask's nanny starts workers with
    ``MALLOC_TRIM_THRESHOLD_`` set (``distributed.nanny.pre-spawn-environ``), which freezes
    glibc's mmap threshold at 128 KiB, so every frame's arrays (a 512x320 RGB frame is 480 KiB)
    are mapped and unmapped again, page faults and all — renders ran 2-3 times slower in such
    a worker than in ``decface render``.  Raising both thresholds to :data:`HEAP_BYTES` keeps
    them on the heap and still returns larger free memory to the system.  The local cluster's
    workers start without the variable (glibc's own adaptive thresholds, as ``decface render``
    has); this is for the workers of a cluster started elsewhere.  False where the C library
    is not glibc (nothing changed)."""
    import ctypes
    import ctypes.util

    name = ctypes.util.find_library("c")
    try:
        libc = ctypes.CDLL(name)
        mallopt = libc.mallopt
    except (OSError, AttributeError, TypeError):
        return False
    return bool(mallopt(_M_MMAP_THRESHOLD, HEAP_BYTES)) and bool(
        mallopt(_M_TRIM_THRESHOLD, HEAP_BYTES)
    )


class BatchWorkerPlugin(WorkerPlugin):
    """Readies a dask worker for batch lines once, as it joins the cluster."""

    name = "decface-batch"

    def setup(self, worker: Any) -> None:
        """Tune the worker's allocator (:func:`keep_frames_on_the_heap`) and run
        :func:`~facesynth.warmup.warm_up` in its process."""
        from facesynth.warmup import warm_up

        if "MALLOC_TRIM_THRESHOLD_" in os.environ:
            keep_frames_on_the_heap()
        warm_up(encoder_threads=ENCODER_THREADS)


def carry(face: FaceFiles) -> FaceFiles:
    """A face as the result of a task of its own, which the lines using it depend on: sent to
    the cluster once, fetched by each worker from a peer that has it, and — unlike scattered
    data — made again by the scheduler if every worker holding it dies."""
    return face


def run_job(job: Job, face: FaceFiles | None = None, into: OutputFolder | None = None) -> Outcome:
    """Render ``job`` (whose face, if not the shipped one, is ``face``) and return its files,
    staged in ``into`` when this worker sees that folder, else as bytes; any failure of the
    line — an unknown voice, an unreadable recording, a photo without a detectable face, the
    batch ending before the line — comes back as a failed :class:`Outcome` naming the reason,
    never as an exception that would stop the batch."""
    watch = Stopwatch()
    try:
        files, staged, warnings = _render(job, face, into)
    except Exception as exc:  # noqa: BLE001  (one line's failure is its row's error, never the batch's)
        spent = watch.stop()
        reason = str(exc) or type(exc).__name__
        return Outcome(
            job.id,
            job.digest,
            False,
            spent.wall_s,
            error=reason,
            worker_pid=os.getpid(),
            time=spent,
        )
    spent = watch.stop()
    return Outcome(
        job.id,
        job.digest,
        True,
        spent.wall_s,
        files=files,
        staged=staged,
        warnings=tuple(warnings),
        worker_pid=os.getpid(),
        time=spent,
    )


def _render(
    job: Job, face: FaceFiles | None, into: OutputFolder | None
) -> tuple[dict[str, bytes], dict[str, str], list[str]]:
    """The line's files as bytes, or staged in ``into`` (name → temporary name there); its
    warnings."""
    from facesynth.clip import ClipOptions, ExtraOutputs, render_clip, render_recording

    if (face is None) != (job.face is None) or (face and face.digest != job.face):
        raise ValueError("the line's face did not arrive with it")
    mesh = FACES.mesh(face) if face is not None else None
    options = ClipOptions(
        voice=job.voice,
        rate_wpm=job.rate,
        fps=job.fps,
        size=job.size,
        face=mesh,
        encoder_threads=ENCODER_THREADS,
    )
    shared = into is not None and into.visible()
    names = {o: job.id + OUTPUT_SUFFIX[o] for o in job.outputs}
    with (
        tempfile.TemporaryDirectory(prefix="decface-batch-line-") as tmp,
        Outputs() as staging,
    ):
        folder = Path(tmp)
        paths = {o: folder / n for o, n in names.items()}
        if shared:
            assert into is not None
            try:
                paths = {o: staging.path(Path(into.folder) / n) for o, n in names.items()}
            except OSError:  # seen but not writable here (another user): the bytes travel
                staging.discard()
                shared = False
        clips = [paths[o] for o in CLIP_OUTPUTS if o in paths]
        extra = ExtraOutputs(
            clips=tuple(clips[1:]),
            timelines=tuple((paths[o], TIMELINE_FORMAT[o]) for o in TIMELINE_FORMAT if o in paths),
            sound_file=names.get("wav", ""),
        )
        out = clips[0] if clips else None
        if job.audio is not None:
            recording = folder / job.audio.name
            recording.write_bytes(job.audio.data)
            report = render_recording(
                recording, job.text or None, out, options, wav=paths.get("wav"), extra=extra
            )
        else:
            report = render_clip(job.text, out, options, wav=paths.get("wav"), extra=extra)
        if not shared:
            return {n: paths[o].read_bytes() for o, n in names.items()}, {}, list(report.warnings)
        if into is None or not into.visible():  # the batch ended meanwhile: nobody renames them
            raise RuntimeError("the batch ended before this line was done")
        staged = {final.name: tmp_path.name for tmp_path, final in staging.hand_over()}
    return {}, staged, list(report.warnings)
