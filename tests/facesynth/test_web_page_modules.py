"""The page's own modules (facesynth/web/static) run in Node against the Python that feeds them:
the pose slots the gateway packs are what the page decodes and interpolates, the mesh's
vertex and index buffers draw the triangles mesh.json describes, and the frame log keeps the
last frames in order.  Pure: no browser, no network (skipped where there is no ``node``)."""

from __future__ import annotations

import json
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from facesynth.painter import FacePainter
from facesynth.web.poses import PoseStream, mesh_description, pose_at
from tests.facesynth.test_web_poses import ORIGIN, RATE, _timeline

STATIC = Path(__file__).resolve().parents[2] / "facesynth" / "web" / "static"
NODE = shutil.which("node")
pytestmark = pytest.mark.skipif(NODE is None, reason="node is not installed (apt: nodejs)")


def _node(script: str, tmp_path: Path, *args: str) -> object:
    """Run an ES module ``script`` (the page's modules importable as ./static/*.js) in Node;
    what it prints, as JSON."""
    (tmp_path / "static").symlink_to(STATIC)
    (tmp_path / "run.mjs").write_text(script)
    assert NODE is not None
    out = subprocess.run(
        [NODE, str(tmp_path / "run.mjs"), *args],
        capture_output=True,
        text=True,
        timeout=60,
        check=True,
    )
    return json.loads(out.stdout)


@pytest.fixture(scope="module")
def painter():
    return FacePainter(sample_rate=RATE, origin=ORIGIN)


def test_the_page_decodes_each_slot_once_and_interpolates_the_painters_nodes(
    painter, speech, tmp_path
):
    t0 = ORIGIN + 800
    tl = _timeline(speech, t0)  # utterance 7 from t0
    poses = PoseStream(painter, tl, horizon_s=0.5).due(t0 + 400)
    assert len(poses) >= 20
    (tmp_path / "poses.bin").write_bytes(b"".join(p.pack(RATE) for p in poses))
    size = len(poses[0].pack(RATE))
    a, b = poses[5], poses[6]
    mid = (a.time + b.time) / 2
    got = _node(
        """
import { readFileSync } from "node:fs";
import { PoseStore } from "./static/pose_store.js";
const bytes = readFileSync(process.argv[2]);
const buf = bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength);
const store = new PoseStore();
store.addMessage(buf, Number(process.argv[3]));
const n = store.length;
const at = (d) => { const p = store.at(d); return p && { nodes: Array.from(p.nodes),
  aperture: p.aperture, utterance: p.utterance, t0: p.t0, time: p.time }; };
const out = { n, mid: at(Number(process.argv[4])), exact: at(Number(process.argv[5])),
  before: at(0), after: at(1e12), again: null };
store.addMessage(buf, Number(process.argv[3]));  // the same slots again: each replaces its own
out.again = store.length;
store.prune(Number(process.argv[5]), 0);
out.pruned = store.length;
console.log(JSON.stringify(out));
""",
        tmp_path,
        str(tmp_path / "poses.bin"),
        str(size),
        str(mid),
        str(b.time),
    )
    assert isinstance(got, dict)
    assert got["n"] == len(poses) and got["again"] == len(poses)
    want = (a.nodes.astype(np.float64) + b.nodes) / 2
    np.testing.assert_allclose(np.array(got["mid"]["nodes"]).reshape(-1, 2), want, atol=1e-3)
    assert got["mid"]["aperture"] == pytest.approx((a.aperture + b.aperture) / 2)
    exact = pose_at(painter, tl, b.time)
    np.testing.assert_allclose(
        np.array(got["exact"]["nodes"]).reshape(-1, 2), exact.nodes, atol=1e-3
    )
    assert got["exact"]["utterance"] == 7 and got["exact"]["t0"] == t0
    assert got["mid"]["time"] == mid  # the face shows the moment asked for
    # before the first slot: the first slot's face; after the last, the last slot's — and each
    # says it shows that slot's moment, not the one asked for (the frame log's local_s)
    np.testing.assert_allclose(
        np.array(got["before"]["nodes"]).reshape(-1, 2), poses[0].nodes, atol=1e-6
    )
    assert got["before"]["time"] == poses[0].time
    assert got["after"]["time"] == poses[-1].time
    # pruning up to b keeps b and what comes after it (and the one slot before it)
    assert got["pruned"] == len(poses) - 5


def test_the_vertex_and_index_buffers_draw_the_triangles_of_mesh_json(painter, tmp_path):
    mesh = mesh_description(painter)
    (tmp_path / "mesh.json").write_text(json.dumps(mesh))
    got = _node(
        """
import { readFileSync } from "node:fs";
import { meshBuffers } from "./static/face_view.js";
const b = meshBuffers(JSON.parse(readFileSync(process.argv[2], "utf8")));
console.log(JSON.stringify({ node: Array.from(b.node), uv: Array.from(b.uv),
  index: Array.from(b.index), parts: b.parts }));
""",
        tmp_path,
        str(tmp_path / "mesh.json"),
    )
    assert isinstance(got, dict)
    node = np.array(got["node"])
    uv = np.array(got["uv"]).reshape(-1, 2)
    index = np.array(got["index"]).reshape(-1, 3)
    tris = np.array(mesh["triangles"])
    assert len(index) == len(tris)
    np.testing.assert_array_equal(node[index], tris)  # each corner is its triangle's node
    np.testing.assert_allclose(uv[index], np.array(mesh["uv"]), atol=1e-6)  # and its uv
    assert len(node) < 3 * len(tris)  # shared corners are shared vertices
    # the parts: runs of one texture, in drawing order, covering every triangle once
    first = 0
    for tex, start, count in got["parts"]:
        assert start == first and count % 3 == 0
        assert set(mesh["texture"][start // 3 : (start + count) // 3]) == {tex}
        first += count
    assert first == 3 * len(tris)
    assert len(got["parts"]) == 2  # the mouth parts behind, then the skin


def test_the_frame_log_keeps_the_last_frames_in_order(tmp_path):
    got = _node(
        """
import { FrameLog } from "./static/frame_log.js";
const log = new FrameLog(4);
for (let i = 0; i < 6; i++) log.push(1000 + i, i % 2 ? 3 : null, i % 2 ? i / 10 : null, i);
console.log(JSON.stringify({ count: log.count, entries: log.entries() }));
""",
        tmp_path,
    )
    assert isinstance(got, dict)
    assert got["count"] == 6
    assert got["entries"] == [
        {
            "time_ms": 1000 + i,
            "utterance": 3 if i % 2 else None,
            "local_s": i / 10 if i % 2 else None,
            "aperture": i,
        }
        for i in range(2, 6)
    ]
