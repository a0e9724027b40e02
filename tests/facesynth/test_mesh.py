"""The face mesh file: shipped face counts (paper §4), validation of edited/broken files."""

from __future__ import annotations

import json

import numpy as np
import pytest

from facesynth.face import FaceModel
from facesynth.mesh import (
    REQUIRED_GROUPS,
    MeshError,
    default_mesh_path,
    load_mesh,
    parse_mesh,
    signed_areas,
)
from protocol.paper import PAPER_FRAME_SIZE


@pytest.fixture(scope="module")
def doc() -> dict:
    return json.loads(default_mesh_path().read_text())


def test_shipped_face_has_the_papers_proportions(face: FaceModel) -> None:
    # §4: about 200 polygons, about 50 of them the mouth and 20 the teeth
    tg = face.mesh.triangle_groups
    mouth = len(tg["upper_lip"]) + len(tg["lower_lip"]) + len(face.layers["interior"])
    teeth = len(face.layers["upper_teeth"]) + len(face.layers["lower_teeth"])
    assert 150 <= len(face.triangles) <= 320
    assert 35 <= mouth <= 65
    assert 16 <= teeth <= 30
    assert face.frame_size == PAPER_FRAME_SIZE
    for g in REQUIRED_GROUPS:
        assert len(face.groups[g]) > 0
    assert len(face.groups["mid_upper_lip"]) == 1
    assert face.groups["mid_upper_lip"][0] in face.groups["outer_upper_lip"]


def test_rest_mesh_partitions_the_frame(face: FaceModel) -> None:
    area = face.signed_areas(face.rest_nodes)
    assert np.all(area > 0)
    front = np.concatenate([face.layers["skin"], face.layers["interior"]])
    w, h = face.frame_size
    assert area[front].sum() == pytest.approx(w * h, rel=1e-9)
    # every edge of the front layers is shared by at most two triangles
    t = face.triangles[front]
    e = np.sort(np.concatenate([t[:, [0, 1]], t[:, [1, 2]], t[:, [2, 0]]]), axis=1)
    _, counts = np.unique(e, axis=0, return_counts=True)
    assert counts.max() == 2


def test_textures_exist_and_are_referenced(face: FaceModel) -> None:
    assert all(p.is_file() for p in face.textures)
    assert set(np.unique(face.triangle_texture)) <= set(range(len(face.textures)))
    prov = face.mesh.meta["texture_provenance"]
    assert "public domain" in prov["face.png"].lower()


def _broken(doc: dict, **changes) -> dict:
    d = json.loads(json.dumps(doc))
    d.update(changes)
    return d


def test_index_out_of_range_is_rejected(doc: dict) -> None:
    tris = [list(t) for t in doc["triangles"]]
    tris[5][1] = len(doc["nodes"]) + 3
    with pytest.raises(MeshError, match="triangle 5.*out of range"):
        parse_mesh(_broken(doc, triangles=tris))


def test_wrong_winding_is_rejected(doc: dict) -> None:
    tris = [list(t) for t in doc["triangles"]]
    tris[7] = [tris[7][0], tris[7][2], tris[7][1]]
    with pytest.raises(MeshError, match="triangle 7.*wrong way"):
        parse_mesh(_broken(doc, triangles=tris))


def test_degenerate_triangle_is_rejected(doc: dict) -> None:
    nodes = [list(p) for p in doc["nodes"]]
    a, b, c = doc["triangles"][3]
    nodes[c] = [(nodes[a][0] + nodes[b][0]) / 2, (nodes[a][1] + nodes[b][1]) / 2]
    with pytest.raises(MeshError, match="degenerate|wrong way"):
        parse_mesh(_broken(doc, nodes=nodes))
    tris = [list(t) for t in doc["triangles"]]
    tris[2] = [tris[2][0], tris[2][0], tris[2][1]]
    with pytest.raises(MeshError, match="repeats a node"):
        parse_mesh(_broken(doc, triangles=tris))


@pytest.mark.parametrize(
    "field", ["nodes", "triangles", "uv", "mouth", "eyes", "groups", "layers", "textures"]
)
def test_missing_fields_are_rejected(doc: dict, field: str) -> None:
    d = json.loads(json.dumps(doc))
    del d[field]
    with pytest.raises(MeshError):
        parse_mesh(d)


def test_missing_group_and_bad_values_are_rejected(doc: dict) -> None:
    groups = dict(doc["groups"])
    del groups["left_eyelid"]
    with pytest.raises(MeshError, match="left_eyelid"):
        parse_mesh(_broken(doc, groups=groups))
    nodes = [list(p) for p in doc["nodes"]]
    nodes[0] = [float("nan"), 0.0]
    with pytest.raises(MeshError, match="finite"):
        parse_mesh(_broken(doc, nodes=nodes))
    with pytest.raises(MeshError, match="format"):
        parse_mesh(_broken(doc, format="other/9"))
    with pytest.raises(MeshError):
        parse_mesh(["not", "an", "object"])
    layers = dict(doc["layers"])
    layers["skin"] = layers["skin"][:-1]
    with pytest.raises(MeshError, match="exactly one layer"):
        parse_mesh(_broken(doc, layers=layers))


def test_load_errors_name_the_file(tmp_path) -> None:
    with pytest.raises(MeshError, match="cannot read"):
        load_mesh(tmp_path / "absent.json")
    bad = tmp_path / "bad.json"
    bad.write_text("{not json")
    with pytest.raises(MeshError, match="not valid JSON"):
        load_mesh(bad)


def test_a_user_mesh_loads_with_its_own_textures(tmp_path, doc: dict) -> None:
    # copy the face next to a custom texture: textures resolve relative to the mesh file
    from PIL import Image

    Image.new("RGB", (512, 320), (10, 200, 30)).save(tmp_path / "face.png")
    Image.new("RGB", (128, 64), (200, 10, 30)).save(tmp_path / "mouthparts.png")
    (tmp_path / "mine.json").write_text(json.dumps(doc))
    face = FaceModel.load(tmp_path / "mine.json")
    assert face.textures[0] == tmp_path / "face.png"
    assert np.array_equal(face.rest_nodes, FaceModel.load().rest_nodes)


def test_signed_areas_sign_convention() -> None:
    nodes = np.array([[0.0, 0.0], [1.0, 0.0], [0.0, 1.0]])
    assert signed_areas(nodes, np.array([[0, 1, 2]]))[0] == pytest.approx(0.5)
    assert signed_areas(nodes, np.array([[0, 2, 1]]))[0] == pytest.approx(-0.5)


def test_a_mesh_with_a_hole_is_rejected(doc: dict) -> None:
    layers = {k: list(v) for k, v in doc["layers"].items()}
    gone = layers["skin"].pop(0)
    layers["tongue"].append(gone)  # still in one layer, but the skin no longer tiles the frame
    with pytest.raises(MeshError, match="tile the frame"):
        parse_mesh(_broken(doc, layers=layers))


def test_a_sharper_photograph_can_be_swapped_in(tmp_path, doc: dict) -> None:
    # uv are fractions of the image, so a 2x texture of the same framing drops in; rendered at
    # 1024x640 the rest pose reproduces it
    from PIL import Image

    from facesynth.render import Renderer

    base = default_mesh_path().parent
    big = Image.open(base / "face.png").convert("RGB").resize((1024, 640), Image.LANCZOS)
    big.save(tmp_path / "face.png")
    Image.open(base / "mouthparts.png").save(tmp_path / "mouthparts.png")
    (tmp_path / "big.json").write_text(json.dumps(doc))
    face = FaceModel.load(tmp_path / "big.json")
    frame = Renderer(face, size=(1024, 640)).render(face.rest_nodes).astype(int)
    diff = np.abs(frame - np.asarray(big).astype(int)).max(axis=2)
    diff[390:470, 430:590] = 0  # the mouth: painted teeth instead of the photo's smile
    assert diff.max() <= 1


def test_bad_uv_entries_are_rejected(doc: dict) -> None:
    uv = list(doc["uv"])
    uv[0] = [[0.1, 0.2], [0.3]]
    with pytest.raises(MeshError, match="uv of triangle 0"):
        parse_mesh(_broken(doc, uv=uv))
    with pytest.raises(MeshError, match="one entry per triangle"):
        parse_mesh(_broken(doc, uv=doc["uv"][:-1]))


def test_a_mesh_and_its_textures_are_read_once_until_their_files_change(tmp_path, doc: dict):
    """A batch worker makes a renderer per clip: the same files are parsed and packed once,
    and a file changed on disk is read again, never served stale."""
    from PIL import Image

    from facesynth.render.texture import packed_texels

    face, mouth, mesh = tmp_path / "face.png", tmp_path / "mouthparts.png", tmp_path / "m.json"
    Image.new("RGB", (512, 320), (10, 200, 30)).save(face)
    Image.new("RGB", (128, 64), (200, 10, 30)).save(mouth)
    mesh.write_text(json.dumps(doc))
    first = load_mesh(mesh)
    assert load_mesh(mesh) is first
    texels = packed_texels(first.textures)
    assert packed_texels(first.textures) is texels
    mesh.write_text(json.dumps({**doc, "description": "changed"}))
    assert load_mesh(mesh) is not first and load_mesh(mesh).textures == first.textures
    Image.new("RGB", (512, 320), (90, 90, 90)).save(face)
    again = packed_texels(first.textures)
    assert not np.array_equal(again[0], texels[0])
    face.unlink()
    with pytest.raises(ValueError, match="cannot read texture"):
        packed_texels(first.textures)
