"""Tests for :mod:`studio.scene.objects`: ready objects, segments and geometry."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from studio.scene.objects import (
    READY_OBJECTS,
    SceneObject,
    Shape,
    make_barrel,
    make_box,
    make_ready_object,
    make_sphere,
    make_table,
    mesh_object,
)
from studio.spatial import pose_from_xyz_rpy


def test_table_top_is_at_height() -> None:
    table = make_table("Table", size=(0.6, 0.8), height=0.3)
    assert table.kind == "table"
    assert set(table.segment_names()) == {"base", "top"}
    top = table.segment_pose("top")
    np.testing.assert_allclose(top.translation, [0.0, 0.0, 0.3], atol=1e-15)
    np.testing.assert_allclose(top.rotation, np.eye(3), atol=1e-15)
    np.testing.assert_allclose(table.segment_pose("base").homogeneous, np.eye(4), atol=1e-15)


def test_table_mesh_bounds() -> None:
    table = make_table("Table", size=(0.6, 0.8), height=0.3, thickness=0.05)
    np.testing.assert_allclose(
        table.trimesh().bounds, [[-0.3, -0.4, 0.0], [0.3, 0.4, 0.3]], atol=1e-12
    )
    # the slab is the top `thickness` of the table
    slab = table.shapes[0].to_trimesh()
    np.testing.assert_allclose(slab.bounds[:, 2], [0.25, 0.3], atol=1e-12)


def test_barrel_top_and_bounds() -> None:
    barrel = make_barrel("Barrel", radius=0.2, height=0.5)
    np.testing.assert_allclose(barrel.segment_pose("top").translation, [0, 0, 0.5], atol=1e-15)
    np.testing.assert_allclose(
        barrel.trimesh().bounds, [[-0.2, -0.2, 0.0], [0.2, 0.2, 0.5]], atol=1e-12
    )
    mesh = barrel.trimesh()
    # the side surface lies on the cylinder of that radius
    radial = np.hypot(mesh.vertices[:, 0], mesh.vertices[:, 1])
    assert radial.max() == pytest.approx(0.2, abs=1e-12)
    assert mesh.volume == pytest.approx(math.pi * 0.2**2 * 0.5, rel=0.01)


def test_sphere_centre_and_bounds() -> None:
    sphere = make_sphere("Ball", radius=0.07)
    assert sphere.has_segment("center")
    np.testing.assert_allclose(sphere.segment_pose("center").homogeneous, np.eye(4), atol=0)
    bounds = sphere.trimesh().bounds
    np.testing.assert_allclose(bounds, [[-0.07] * 3, [0.07] * 3], atol=1e-3)
    radii = np.linalg.norm(sphere.trimesh().vertices, axis=1)
    np.testing.assert_allclose(radii, 0.07, atol=1e-12)


def test_box_top_and_bounds() -> None:
    box = make_box("Box", size=(0.2, 0.4, 0.1))
    np.testing.assert_allclose(box.segment_pose("top").translation, [0, 0, 0.1], atol=1e-15)
    np.testing.assert_allclose(
        box.trimesh().bounds, [[-0.1, -0.2, 0.0], [0.1, 0.2, 0.1]], atol=1e-12
    )
    assert box.trimesh().volume == pytest.approx(0.2 * 0.4 * 0.1, rel=1e-9)


def test_object_pose_moves_segments_and_geometry() -> None:
    T = pose_from_xyz_rpy((0.4, -0.2, 0.1), (0.0, 0.0, math.pi / 2))
    table = make_table("Table", size=(0.6, 0.8), height=0.3, T_world_base=T)
    top = table.segment_pose("top")
    np.testing.assert_allclose(top.translation, [0.4, -0.2, 0.4], atol=1e-12)
    np.testing.assert_allclose(top.rotation, T.rotation, atol=1e-15)
    # turned by 90° about z: the 0.8 m side now runs along x
    np.testing.assert_allclose(
        table.trimesh().bounds, [[0.0, -0.5, 0.1], [0.8, 0.1, 0.4]], atol=1e-12
    )


def test_ready_objects_by_name() -> None:
    assert set(READY_OBJECTS) == {"table", "barrel", "sphere", "box"}
    table = make_ready_object("table", "T", parameters={"size": [0.6, 0.8], "height": 0.3})
    assert isinstance(table, SceneObject)
    assert table.kind == "table"
    np.testing.assert_allclose(table.segment_pose("top").translation, [0, 0, 0.3], atol=1e-15)
    np.testing.assert_allclose(table.trimesh().bounds[1, :2], [0.3, 0.4], atol=1e-12)
    barrel = make_ready_object("barrel", "B", parameters={"radius": 0.1, "height": 0.4})
    np.testing.assert_allclose(barrel.segment_pose("top").translation, [0, 0, 0.4], atol=1e-15)
    for kind in READY_OBJECTS:
        assert make_ready_object(kind, "X").kind == kind


@pytest.mark.parametrize(
    "factory,parameters",
    [
        (make_table, {"height": 0.0}),
        (make_table, {"height": -0.3}),
        (make_table, {"size": (0.0, 1.0)}),
        (make_table, {"size": (1.0, -1.0)}),
        (make_table, {"thickness": math.nan}),
        (make_barrel, {"radius": 0.0}),
        (make_barrel, {"height": -1.0}),
        (make_barrel, {"radius": math.inf}),
        (make_sphere, {"radius": -0.05}),
        (make_box, {"size": (0.2, 0.0, 0.2)}),
        (make_box, {"size": (0.2, 0.2, math.nan)}),
    ],
)
def test_invalid_parameters_raise(factory: object, parameters: dict[str, object]) -> None:
    with pytest.raises(ValueError, match=r"object 'X'.*must be a positive number"):
        factory("X", **parameters)  # type: ignore[operator]


def test_ready_object_errors() -> None:
    with pytest.raises(ValueError, match=r"unknown object model 'chair'.*table, barrel"):
        make_ready_object("chair", "X")
    with pytest.raises(ValueError, match=r"object 'X' \(table\)"):
        make_ready_object("table", "X", parameters={"radius": 0.1})
    with pytest.raises(ValueError, match="must be a positive number"):
        make_ready_object("barrel", "X", parameters={"radius": -0.1})


def test_unknown_segment_lists_the_segments() -> None:
    with pytest.raises(ValueError, match=r"object 'Table' has no segment 'lid'.*base, top"):
        make_table("Table").segment_pose("lid")


def test_shape_placement() -> None:
    shape = Shape("box", T_base_shape=pose_from_xyz_rpy((1.0, 2.0, 3.0)), size=(0.2, 0.4, 0.6))
    np.testing.assert_allclose(
        shape.to_trimesh().bounds, [[0.9, 1.8, 2.7], [1.1, 2.2, 3.3]], atol=1e-12
    )


def test_mesh_object(tmp_path: Path) -> None:
    import trimesh

    path = tmp_path / "cube.stl"
    trimesh.creation.box(extents=(1.0, 1.0, 1.0)).export(path)
    obj = mesh_object("Mesh", path, scale=0.1, T_world_base=pin.SE3(np.eye(3), np.ones(3)))
    np.testing.assert_allclose(obj.trimesh().bounds, [[0.95] * 3, [1.05] * 3], atol=1e-9)
    with pytest.raises(ValueError, match="does not exist"):
        mesh_object("Mesh", tmp_path / "missing.stl")
