"""The face loop in-process with the real loopback audio server and ttsd: it follows what ttsd
says, and follows a restarted ttsd again (it resubscribes)."""

import pytest
import trio

from bench.rig.daemons import daemons
from facesynth.client import run_face
from facesynth.face_config import FaceConfig
from facesynth.framelog import read_frame_log
from ttsd.client import TtsClient

pytestmark = pytest.mark.timeout(120)


def test_the_face_follows_ttsd_and_a_restarted_ttsd(tmp_path):
    log = tmp_path / "frames.jsonl"

    async def main():
        async with daemons() as rig, trio.open_nursery() as nursery:
            config = FaceConfig(
                server=("127.0.0.1", rig.audio_port),
                ttsd=("127.0.0.1", rig.tts_port),
                size=(128, 80),
                frame_log=log,
            )  # no duration: it runs until this test is done with it, however slow the machine
            face = await nursery.start(run_face, config)
            async with TtsClient.connect("127.0.0.1", rig.tts_port) as tts:
                first = await tts.speak("Bob.")
            with trio.fail_after(15):  # (ttsd's queued sound would go with it: let it play)
                while await face.now() < first["end"] + 800:
                    await trio.sleep(0.05)
            await rig.restart_tts()  # ttsd goes away and comes back on the same port
            with trio.fail_after(10):
                while face.link.client is None:
                    await trio.sleep(0.05)
            async with TtsClient.connect("127.0.0.1", rig.tts_port) as tts:
                second = await tts.speak("Mama.")
            with trio.fail_after(15):  # (a restarted ttsd counts its ids from 1 again)
                while await face.now() < second["end"] + 2400:
                    await trio.sleep(0.05)
            nursery.cancel_scope.cancel()
        return first, second

    first, second = trio.run(main)
    frames = read_frame_log(log)
    shown = {(f["utterance"], f["t0"]) for f in frames if f["utterance"] is not None}
    assert (first["id"], first["t0"]) in shown and (second["id"], second["t0"]) in shown
    second_frames = [f for f in frames if f["t0"] == second["t0"]]
    assert len(second_frames) >= 5
    # the new "Mama." (whose id the restarted ttsd reused), not the old "Bob."
    assert "B" not in {f["phoneme"] for f in second_frames}
    assert "M" in {f["phoneme"] for f in second_frames}


def test_the_live_face_draws_the_face_file_it_is_given(tmp_path):
    """FaceConfig.face (decface face --face) reaches the painter the live loop draws with."""
    from facesynth.mesh import default_mesh_path
    from facesynth.painter import FacePainter

    mine = tmp_path / "copy.json"  # a face file of its own (the shipped one, copied)
    mine.write_text(default_mesh_path().read_text())
    for name in ("face.png", "mouthparts.png"):
        (tmp_path / name).write_bytes((default_mesh_path().parent / name).read_bytes())
    painters = []

    def factory(**kwargs):
        painters.append(FacePainter(**kwargs))
        return painters[-1]

    async def main():
        async with daemons() as rig, trio.open_nursery() as nursery:
            config = FaceConfig(
                server=("127.0.0.1", rig.audio_port),
                ttsd=("127.0.0.1", rig.tts_port),
                size=(64, 40),
                duration_s=0.5,
                face=mine,
            )
            await nursery.start(
                lambda task_status=trio.TASK_STATUS_IGNORED: run_face(
                    config, painter_factory=factory, task_status=task_status
                )
            )
            nursery.cancel_scope.cancel()

    trio.run(main)
    assert painters and painters[0].model.mesh.source == mine
