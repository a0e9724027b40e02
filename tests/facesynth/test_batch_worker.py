"""What a batch worker runs for one line, called in this process (no cluster): its files, and
where its time went."""

from __future__ import annotations

import re

from facesynth.batch.jobs import Gatherer
from facesynth.batch.manifest import parse_manifest
from facesynth.batch.worker import run_job
from ttsd.api import list_voices


def test_a_line_is_encoded_in_its_own_thread_and_its_time_accounted(tmp_path):
    line = parse_manifest(
        "id,text\nhi,Hello there.\n", json_lines=False, base=tmp_path, voices=list_voices()
    )[0]
    outcome = run_job(Gatherer().job(line))
    assert outcome.ok, outcome.error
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
