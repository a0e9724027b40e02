"""All-or-nothing output files for offline renders: each output is written under a temporary
name in its own folder and renamed over its final name only when every output is complete, so a
render that fails (or is interrupted) leaves no half-written clip, WAV or timeline behind.

    with Outputs() as outputs:
        writer = open_writer(outputs.path(clip), ...)    # .clip.mp4.tmp-ab12.mp4
        ...
        outputs.commit()                                  # renamed into place, all together

The process that writes the files need not be the one that commits them: :meth:`Outputs.hand_over`
gives the pending ``(temporary, final)`` pairs away (a batch worker writing into the output
folder), and :meth:`Outputs.adopt` takes such pairs into another ``Outputs`` to commit or discard.
"""

from __future__ import annotations

import os
import shutil
import tempfile
from pathlib import Path


def _umask() -> int:
    mask = os.umask(0o022)
    os.umask(mask)
    return mask


class Outputs:
    """Temporary paths for final outputs; :meth:`commit` renames them into place, leaving the
    ``with`` block without committing removes them."""

    def __init__(self) -> None:
        self._pending: list[tuple[Path, Path]] = []

    def path(self, final: Path, *, folder: bool = False) -> Path:
        """A temporary path beside ``final`` with the same suffix (writers pick the format by
        it); ``folder=True`` for an output that is a folder (PNG frames).  Raises OSError when
        ``final``'s folder does not exist or cannot be written."""
        final = Path(final)
        parent = final.parent if str(final.parent) else Path(".")
        if not parent.is_dir():
            raise FileNotFoundError(f"{final}: no folder {parent}")
        if folder:
            # no dot after the leading one: the name keeps an empty suffix, as the folder's has
            tmp = Path(tempfile.mkdtemp(prefix=f".{final.name}-partial-", dir=parent))
        else:
            fd, name = tempfile.mkstemp(
                prefix=f".{final.name}-partial-", suffix=final.suffix, dir=parent
            )
            os.close(fd)
            tmp = Path(name)
        self._pending.append((tmp, final))
        # the permissions a plain open() would give, not mkstemp's owner-only ones
        os.chmod(tmp, (0o777 if folder else 0o666) & ~_umask())
        return tmp

    def hand_over(self) -> list[tuple[Path, Path]]:
        """The pending ``(temporary, final)`` pairs, forgotten here: whoever takes them commits
        or removes them (:meth:`adopt`); leaving the ``with`` block no longer removes them."""
        pending, self._pending = self._pending, []
        return pending

    def adopt(self, tmp: Path, final: Path) -> None:
        """Take a temporary output another :class:`Outputs` handed over, to be renamed over
        ``final`` by :meth:`commit` (or removed by :meth:`discard`)."""
        self._pending.append((Path(tmp), Path(final)))

    def commit(self) -> None:
        """Rename every temporary output over its final name (a folder's frames into an
        existing folder of that name)."""
        for tmp, final in self._pending:
            if tmp.is_dir():
                if final.is_dir():
                    for item in sorted(tmp.iterdir()):
                        os.replace(item, final / item.name)
                    tmp.rmdir()
                else:
                    os.replace(tmp, final)
            else:
                os.replace(tmp, final)
        self._pending.clear()

    def discard(self) -> None:
        """Remove the temporary outputs not yet committed."""
        for tmp, _ in self._pending:
            if tmp.is_dir():
                shutil.rmtree(tmp, ignore_errors=True)
            else:
                try:
                    tmp.unlink()
                except OSError:
                    pass
        self._pending.clear()

    def __enter__(self) -> Outputs:
        return self

    def __exit__(self, *exc: object) -> None:
        self.discard()
