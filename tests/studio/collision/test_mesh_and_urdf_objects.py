"""Mesh and URDF objects load from a project folder, are hit by the laser's ray cast and
have collision geometry; malformed or oversized meshes are refused with a clear message."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
import trimesh

from studio.collision.geometry import SceneGeometry
from studio.project.errors import ProjectError
from studio.project.io import open_project
from studio.scene import meshes
from studio.scene.meshes import MeshError, load_mesh
from studio.sim.sensors import TrueGeometry

URDF = """<?xml version="1.0"?>
<robot name="shelf">
  <link name="base">
    <collision><origin xyz="0 0 0.05"/><geometry><box size="0.4 0.3 0.1"/></geometry></collision>
  </link>
  <link name="post">
    <collision><geometry><mesh filename="post.stl" scale="0.5 0.5 0.5"/></geometry></collision>
  </link>
  <joint name="fix" type="fixed">
    <parent link="base"/><child link="post"/><origin xyz="0 0 0.3"/>
  </joint>
</robot>
"""

PROJECT = """format: 1
name: shapes
robots:
  - {name: Robot, model: panda}
objects:
  - {name: Rock, model: meshes/rock.obj, base: {xyz: [0.5, 0.0, 0.2]}, parameters: {scale: 2.0}}
  - {name: Shelf, model: shelf/shelf.urdf, base: {xyz: [-0.5, 0.0, 0.0]}}
object_frames:
  - {name: on_post, body: Shelf, segment: post}
solver: {type: weighted_qp}
collisions:
  pairs:
    - {name: hand_rock, body1: Robot, link1: panda_hand, body2: Rock}
    - {name: arm_shelf, body1: Robot, body2: Shelf, link2: post}
"""


@pytest.fixture
def project(tmp_path: Path) -> Path:
    (tmp_path / "meshes").mkdir()
    trimesh.creation.box(extents=(0.1, 0.1, 0.1)).export(tmp_path / "meshes" / "rock.obj")
    (tmp_path / "shelf").mkdir()
    trimesh.creation.cylinder(radius=0.1, height=0.4).export(tmp_path / "shelf" / "post.stl")
    (tmp_path / "shelf" / "shelf.urdf").write_text(URDF)
    (tmp_path / "project.yaml").write_text(PROJECT)
    return tmp_path


def test_mesh_and_urdf_objects_are_hit_by_the_laser(project: Path) -> None:
    app = open_project(project)
    rock, shelf = app.scene.objects["Rock"], app.scene.objects["Shelf"]
    assert rock.kind == "mesh" and shelf.kind == "urdf"
    assert set(shelf.segment_names()) >= {"base", "post"}
    geometry = TrueGeometry(app.scene.objects)
    # straight down onto the rock (a 0.2 m cube after scale 2, centred at z = 0.2)
    hit = geometry.cast(np.array([0.5, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]))
    assert hit is not None and hit[1] == "Rock"
    assert hit[0] == pytest.approx(1.0 - 0.3, abs=1e-9)
    # sideways onto the shelf's post (radius 0.05 after scale 0.5, axis at x = -0.5)
    hit = geometry.cast(np.array([-0.5, -1.0, 0.3]), np.array([0.0, 1.0, 0.0]))
    assert hit is not None and hit[1] == "Shelf"
    assert hit[0] == pytest.approx(1.0 - 0.05, abs=2e-3)  # (a faceted cylinder)
    # onto the shelf's box (top at z = 0.1)
    hit = geometry.cast(np.array([-0.65, 0.0, 1.0]), np.array([0.0, 0.0, -1.0]))
    assert hit is not None and hit[0] == pytest.approx(0.9, abs=1e-9)
    # the same shapes are the objects' collision geometry
    pieces = SceneGeometry(app.scene).pieces_of("Shelf")
    assert len(pieces) == 2
    assert app.collisions.pair_distance.shape == (2,)


def test_a_malformed_mesh_is_refused_with_its_name(project: Path) -> None:
    (project / "meshes" / "rock.obj").write_text("v 0 0 nonsense\nf 1 2 9\n")
    with pytest.raises(ProjectError, match=r"rock\.obj"):
        open_project(project)
    bad = project / "bad.stl"
    bad.write_bytes(b"\x00garbage" * 10)
    with pytest.raises(MeshError, match=r"bad\.stl"):
        load_mesh(bad)


def test_an_oversized_mesh_is_refused(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = project / "big.stl"
    trimesh.creation.icosphere(subdivisions=4).export(path)  # 5120 triangles
    monkeypatch.setattr(meshes, "MAX_MESH_FACES", 1000)
    with pytest.raises(MeshError, match="5120 triangles is more than the limit of 1000"):
        load_mesh(path)
    monkeypatch.setattr(meshes, "MAX_MESH_BYTES", 100)
    with pytest.raises(MeshError, match="MiB is more than the limit"):
        load_mesh(project / "shelf" / "post.stl")
