"""What a batch worker runs for one line, called in this process (no cluster): its files —
sent back as bytes, or staged in the driver's folder where the worker sees it — and where its
time went."""

from __future__ import annotations

import os
import re
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from facesynth.batch.jobs import Gatherer, OutputFolder
from facesynth.batch.manifest import parse_manifest
from facesynth.batch.run import commit_staged, output_token
from facesynth.batch.worker import run_job
from ttsd.api import list_voices


def a_job(tmp_path: Path, outputs: str = "mp4"):
    line = parse_manifest(
        f"id,text,outputs\nhi,Hello there.,{outputs}\n",
        json_lines=False,
        base=tmp_path,
        voices=list_voices(),
    )[0]
    return Gatherer().job(line)


def test_a_line_is_encoded_in_its_own_thread_and_its_time_accounted(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    with output_token(out) as seen:
        # a worker elsewhere: the same path, but not the driver's token
        elsewhere = OutputFolder(seen.folder, seen.token, "not the driver's secret")
        outcome = run_job(a_job(tmp_path), None, elsewhere)
        assert os.listdir(out) == [seen.token]
    assert outcome.ok, outcome.error
    assert not outcome.staged
    clip = outcome.files["hi.mp4"]
    assert clip[4:8] == b"ftyp"
    # one line per core: x264 runs in the line's thread, no slice or lookahead threads
    assert re.search(rb"\bthreads=1\b", clip) and re.search(rb"\bsliced_threads=0\b", clip)
    spent = outcome.time
    assert spent is not None and spent.wall_s == outcome.seconds > 0
    assert 0 < spent.on_core_s <= spent.wall_s + 0.01
    assert spent.process_cpu_s >= spent.on_core_s - 0.01


def test_the_local_clusters_settings_are_settings_dask_has():
    """A misspelt key would be set and never read: each must be one of dask's own."""
    import dask
    import distributed  # noqa: F401  (loads distributed's defaults into dask's config)

    from facesynth.batch.run import LOCAL_CLUSTER_CONFIG

    # dask's own defaults, not the process's config (a batch run earlier in this process set
    # these for itself: the nanny reads them at every start of a worker)
    defaults = dask.config.merge(*dask.config.defaults)
    for key, value in LOCAL_CLUSTER_CONFIG.items():
        default = dask.config.get(key, config=defaults)
        assert type(default) is type(value), (key, default, value)
        assert default != value, f"{key} is dask's default already"


def test_a_worker_that_sees_the_folder_stages_the_files_and_the_driver_commits_them(tmp_path):
    out = tmp_path / "out"
    out.mkdir()
    job = a_job(tmp_path, "mp4 wav rhubarb")
    with output_token(out) as into:
        assert into.visible()
        outcome = run_job(job, None, into)
        assert outcome.ok, outcome.error
        assert not outcome.files  # nothing crosses the network
        assert list(outcome.staged) == ["hi.mp4", "hi.wav", "hi.tsv"]
        # staged under temporary names only: nothing under a final name before the driver
        assert sorted(os.listdir(out)) == sorted([into.token, *outcome.staged.values()])
        commit_staged(out, dict(outcome.staged), ["hi.mp4", "hi.wav", "hi.tsv"])
    assert sorted(os.listdir(out)) == ["hi.mp4", "hi.tsv", "hi.wav"]  # the token gone too
    assert (out / "hi.mp4").read_bytes()[4:8] == b"ftyp"
    assert (out / "hi.tsv").read_text().endswith("\n")
    assert oct((out / "hi.mp4").stat().st_mode & 0o777) != oct(0o600)  # a plain file's mode


def test_a_line_staged_after_its_batch_ended_leaves_nothing(tmp_path):
    @dataclass(frozen=True)
    class EndsMidLine(OutputFolder):
        """The driver's folder, whose batch ends while the line renders."""

        asked: list[int] = field(default_factory=list)

        def visible(self) -> bool:
            self.asked.append(1)
            return len(self.asked) == 1

    out = tmp_path / "out"
    out.mkdir()
    outcome = run_job(a_job(tmp_path), None, EndsMidLine(str(out), "token", ""))
    assert not outcome.ok and "batch ended" in outcome.error
    assert os.listdir(out) == []


def test_a_commit_with_a_file_missing_or_not_the_lines_renames_none(tmp_path):
    (tmp_path / ".a.mp4-partial-x.mp4").write_bytes(b"mp4")
    with pytest.raises(OSError, match="not in"):
        commit_staged(
            tmp_path,
            {"a.mp4": ".a.mp4-partial-x.mp4", "a.wav": ".a.wav-partial-y.wav"},
            ["a.mp4", "a.wav"],
        )
    assert os.listdir(tmp_path) == []  # no final name, and the staged file removed
    (tmp_path / "keep.txt").write_text("a user's file")
    for staged in ({"a.mp4": "keep.txt"}, {"a.mp4": "../.a.mp4-partial-x.mp4"}, {"b.mp4": "x"}):
        with pytest.raises(OSError, match="not this line's"):
            commit_staged(tmp_path, staged, ["a.mp4"])
    assert os.listdir(tmp_path) == ["keep.txt"]


def test_a_worker_that_sees_the_folder_but_cannot_write_it_sends_the_bytes(tmp_path, monkeypatch):
    from facesynth.outputs import Outputs

    out = tmp_path / "out"
    out.mkdir()
    path = Outputs.path

    def refused(self: Outputs, final: Path, *, folder: bool = False) -> Path:
        if Path(final).parent == out:
            raise PermissionError(13, "Permission denied", str(final))
        return path(self, final, folder=folder)

    monkeypatch.setattr(Outputs, "path", refused)
    with output_token(out) as into:
        outcome = run_job(a_job(tmp_path), None, into)
        assert os.listdir(out) == [into.token]
    assert outcome.ok, outcome.error
    assert not outcome.staged and outcome.files["hi.mp4"][4:8] == b"ftyp"
