"""Thumbnails: the rendered silhouette covers the projected area of the mesh."""

from __future__ import annotations

import struct
import zlib

import numpy as np
import trimesh
from scipy.spatial import ConvexHull

from studio.robots.thumbnail import VIEW, render_png


def decode_png(png: bytes) -> np.ndarray:
    """RGBA pixels of a PNG written by render_png (8-bit RGBA, filter 0 on every row)."""
    assert png.startswith(b"\x89PNG\r\n\x1a\n")
    offset, idat, size = 8, b"", (0, 0)
    while offset < len(png):
        (length,) = struct.unpack(">I", png[offset:offset + 4])
        kind = png[offset + 4:offset + 8]
        body = png[offset + 8:offset + 8 + length]
        (crc,) = struct.unpack(">I", png[offset + 8 + length:offset + 12 + length])
        assert crc == zlib.crc32(kind + body) & 0xFFFFFFFF
        if kind == b"IHDR":
            size = struct.unpack(">II", body[:8])
        elif kind == b"IDAT":
            idat += body
        offset += 12 + length
    width, height = size
    rows = np.frombuffer(zlib.decompress(idat), dtype=np.uint8).reshape(height, 1 + 4 * width)
    assert np.all(rows[:, 0] == 0)
    return rows[:, 1:].reshape(height, width, 4)


def test_a_box_fills_its_projected_outline() -> None:
    box = trimesh.creation.box((0.4, 0.2, 0.6))
    size = 96
    image = decode_png(render_png(np.asarray(box.vertices), np.asarray(box.faces), size))
    opaque = image[:, :, 3] == 255
    toward = VIEW / np.linalg.norm(VIEW)
    right = np.cross([0.0, 0.0, 1.0], toward)
    right /= np.linalg.norm(right)
    up = np.cross(toward, right)
    flat = np.stack([box.vertices @ right, box.vertices @ up], axis=1)
    extent = float((flat.max(axis=0) - flat.min(axis=0)).max())
    expected = ConvexHull(flat).volume * (0.9 * size / extent) ** 2
    assert abs(opaque.sum() - expected) < 0.06 * expected
    # three faces are seen, at three different shades
    assert len(np.unique(image[opaque][:, 2])) >= 3


def test_nothing_to_draw_is_a_transparent_image() -> None:
    image = decode_png(render_png(np.zeros((0, 3)), np.zeros((0, 3), dtype=np.int64), 16))
    assert image.shape == (16, 16, 4) and not image[:, :, 3].any()
