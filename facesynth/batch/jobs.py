"""A manifest line made ready to travel: its options, the bytes of the files it names, and
the hash of all of them.  :class:`OutputFolder` tells a worker where the driver writes, so
that one which sees the same folder can write a line's files there itself.

Workers may run on other machines that cannot see this one's files, so nothing a line names
travels as a path: the recording goes with its task as bytes, and a face (a photo, or a face
file of ``decface fit`` with the textures beside it) as one :class:`FaceFiles` that the driver
sends to the workers once, whatever number of lines use it.  The hash (:attr:`Job.digest`)
covers every value and every byte a render depends on, so a rerun of the batch can skip a
line whose inputs have not changed since it succeeded.  Pure: reads files, nothing else.
"""

from __future__ import annotations

import hashlib
import json
from dataclasses import dataclass
from pathlib import Path

from facesynth.batch.manifest import Line
from facesynth.mesh import MeshError, load_mesh

#: What one line may carry to a worker (a recording, or a face and its textures): a minute of
#: 48 kHz stereo WAV is 11 MB; a task is not a file transfer.
MAX_CARRIED_BYTES = 64 * 1024 * 1024
#: Bumped when what a line's hash covers changes (old results are then rerun).
DIGEST_VERSION = 1


class InputError(ValueError):
    """A file a line names cannot be read or carried: that line's error."""


@dataclass(frozen=True)
class Attachment:
    """A file's name (no folder) and bytes, recreated on the worker."""

    name: str
    data: bytes

    @property
    def digest(self) -> str:
        """SHA-256 of the name and the bytes."""
        h = hashlib.sha256(self.name.encode())
        h.update(b"\0")
        h.update(self.data)
        return h.hexdigest()


@dataclass(frozen=True)
class FaceFiles:
    """A face as it travels: a photo (fitted on the worker) or a face file and its textures
    (the face file first), with their hash."""

    kind: str  # "photo" or "mesh"
    files: tuple[Attachment, ...]
    digest: str


@dataclass(frozen=True)
class Job:
    """Everything a worker needs to render one line, but its face (:class:`FaceFiles`, sent
    once per batch); ``face`` is that face's hash (None: the shipped face)."""

    id: str
    text: str
    voice: str
    rate: float
    fps: float
    size: tuple[int, int]
    outputs: tuple[str, ...]
    audio: Attachment | None
    face: str | None
    digest: str


def _read(path: Path, what: str) -> bytes:
    try:
        size = path.stat().st_size
    except OSError as exc:
        raise InputError(f"{what} {path}: {exc.strerror or exc}") from None
    if size > MAX_CARRIED_BYTES:
        raise InputError(
            f"{what} {path} is {size / 1e6:.0f} MB: more than a line carries to its worker "
            f"({MAX_CARRIED_BYTES // 2**20} MiB)"
        )
    try:
        return path.read_bytes()
    except OSError as exc:
        raise InputError(f"{what} {path}: {exc.strerror or exc}") from None


def read_face(path: Path) -> FaceFiles:
    """A face to carry: a ``.json`` face file (checked here, with its textures, which must lie
    in its folder or below) or a photo; InputError when it cannot be read or carried."""
    if path.suffix.lower() != ".json":
        photo = Attachment("photo" + path.suffix.lower(), _read(path, "face photo"))
        return FaceFiles("photo", (photo,), photo.digest)
    try:
        mesh = load_mesh(path)
    except MeshError as exc:
        raise InputError(f"face {path}: {exc}") from None
    files = [Attachment("face.json", _read(path, "face file"))]
    folder = path.parent.resolve()
    for texture in mesh.textures:
        try:
            name = texture.resolve().relative_to(folder).as_posix()
        except ValueError:
            raise InputError(
                f"face {path}: its texture {texture} is outside the face file's folder, so "
                "it cannot travel with it (put the textures beside the face file)"
            ) from None
        files.append(Attachment(name, _read(texture, "face texture")))
    if sum(len(f.data) for f in files) > MAX_CARRIED_BYTES:
        raise InputError(f"face {path} and its textures are more than a line carries")
    h = hashlib.sha256()
    for f in files:
        h.update(f.digest.encode())
    return FaceFiles("mesh", tuple(files), h.hexdigest())


def line_digest(line: Line, audio: Attachment | None, face: FaceFiles | None) -> str:
    """The hash of everything ``line``'s render depends on: its values and the bytes of its
    recording and face (not their paths: a moved file is the same input)."""
    doc = {
        "version": DIGEST_VERSION,
        "id": line.id,
        "text": line.text,
        "voice": line.voice,
        "rate": line.rate,
        "fps": line.fps,
        "size": list(line.size),
        "outputs": list(line.outputs),
        "audio": audio.digest if audio else None,
        "face": face.digest if face else None,
    }
    return hashlib.sha256(json.dumps(doc, sort_keys=True).encode()).hexdigest()


@dataclass(frozen=True)
class OutputFolder:
    """The batch's output folder as the driver names it, and a token file the driver keeps in
    it while the batch runs (``token``: its name, ``secret``: its content).  A worker that
    reads the same secret at that path sees the driver's folder — the same machine, or a
    shared disk mounted at the same place — and writes a line's files there itself, under
    temporary names the driver renames; one that does not sends them back as bytes."""

    folder: str
    token: str
    secret: str

    def visible(self) -> bool:
        """Whether this process sees the driver's folder, its batch still running."""
        try:
            return (Path(self.folder) / self.token).read_text(encoding="ascii") == self.secret
        except (OSError, UnicodeDecodeError):
            return False


class Gatherer:
    """Turns lines into jobs, reading each face once however many lines name it."""

    def __init__(self) -> None:
        self.faces: dict[str, FaceFiles] = {}
        self._by_path: dict[Path, FaceFiles | InputError] = {}

    def face(self, path: Path) -> FaceFiles:
        """The face at ``path``, read on first use; InputError (every time) if it cannot be."""
        key = path.resolve()
        if key not in self._by_path:
            try:
                self._by_path[key] = read_face(path)
            except InputError as exc:
                self._by_path[key] = exc
        found = self._by_path[key]
        if isinstance(found, InputError):
            raise found
        self.faces[found.digest] = found
        return found

    def job(self, line: Line) -> Job:
        """``line`` as a job (``line.problem`` must be None); InputError when a file it
        names cannot be read or carried."""
        assert line.problem is None, line.problem
        audio = None
        if line.audio is not None:
            audio = Attachment("speech" + line.audio.suffix.lower(), _read(line.audio, "recording"))
        face = self.face(line.face) if line.face is not None else None
        return Job(
            id=line.id,
            text=line.text,
            voice=line.voice,
            rate=line.rate,
            fps=line.fps,
            size=line.size,
            outputs=line.outputs,
            audio=audio,
            face=face.digest if face else None,
            digest=line_digest(line, audio, face),
        )
