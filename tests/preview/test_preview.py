"""worker/render/preview.py: the preview PNG — size, a transparent background, and overlay
pixels (saturated colour) exactly where faces were added: > 0 with additions, 0 without."""

from __future__ import annotations

import numpy as np
import pytest

from tests.meshes import cube, uv_sphere
from worker.render import preview
from worker.render.kinds import FACE_KINDS, FLIPPED, HOLE, INTERSECTION, STITCH
from worker.render.png import decode_png
from worker.render.preview import overlay_pixels, render_preview, render_thumbnail, render_view


def _panels(png: bytes) -> tuple[np.ndarray, np.ndarray]:
    img = decode_png(png)
    assert img.shape == (preview.PANEL, 2 * preview.PANEL, 4)
    return img[:, : preview.PANEL], img[:, preview.PANEL:]


def test_render_preview_without_additions_has_no_overlay_colour():
    v, f = uv_sphere()
    before, after = _panels(render_preview(v, f, v, f, np.zeros(len(f), np.int8)))
    assert overlay_pixels(before) == overlay_pixels(after) == 0
    drawn = after[..., 3] > 0
    assert 0.3 < drawn.mean() < 0.9  # the sphere fills most of the panel, margins stay clear
    assert after[0, 0, 3] == 0 and after[-1, -1, 3] == 0  # transparent background
    assert len(np.unique(after[drawn][:, 0])) > 20  # shaded, not flat


@pytest.mark.parametrize("kind", [STITCH, HOLE, FLIPPED, INTERSECTION])
def test_render_preview_colours_added_faces_by_kind(kind: int):
    v, f = cube()
    k = np.zeros(len(f), np.int8)
    k[[6, 7]] = kind  # the +x side, facing the camera
    before, after = _panels(render_preview(v, f, v, f, k))
    assert overlay_pixels(before) == 0
    assert overlay_pixels(after) > 1000
    colour = np.array(preview.KIND_COLOURS[FACE_KINDS[kind]], float)
    rgb = after[..., :3].astype(float)
    chroma = rgb.max(axis=-1) - rgb.min(axis=-1)
    hue = rgb[chroma > 48]  # shading scales the colour: same direction in RGB
    cos = hue @ colour / (np.linalg.norm(hue, axis=1) * np.linalg.norm(colour))
    assert np.median(cos) > 0.98


def test_render_view_shows_hidden_additions_through_the_surface():
    v, f = cube()
    k = np.zeros(len(f), np.int8)
    k[[10, 11]] = HOLE  # the -x side, turned away from the camera
    assert overlay_pixels(render_view(v, f, k)) > 500


def test_render_view_shows_a_sliver_thinner_than_a_pixel():
    v, f = cube(10.0)
    sliver = np.array([[10.0, 0.0, 0.0], [10.0, 10.0, 10.0], [10.0, 0.001, 0.0]])
    v2 = np.vstack([v, sliver])
    f2 = np.vstack([f, [[8, 9, 10]]])
    k = np.zeros(len(f2), np.int8)
    k[-1] = STITCH
    assert overlay_pixels(render_view(v2, f2, k)) > 50


def test_render_view_decimates_large_meshes_and_keeps_additions(monkeypatch: pytest.MonkeyPatch):
    v, f = uv_sphere(64, 32)
    k = np.zeros(len(f), np.int8)
    k[:64] = STITCH  # the fan around the +z pole
    full = render_view(v, f, k)
    monkeypatch.setattr(preview, "MAX_FACES", 100)
    decimated = render_view(v, f, k)
    assert overlay_pixels(decimated) > 0.5 * overlay_pixels(full) > 0
    assert abs(int((decimated[..., 3] > 0).sum()) - int((full[..., 3] > 0).sum())) < 0.02 * (full[..., 3] > 0).sum()


def test_cluster_vertices_merges_within_a_cell():
    v = np.array([[0, 0, 0], [0.1, 0, 0], [1, 0, 0], [0, 1, 0]], float)
    f = np.array([[0, 1, 2], [0, 2, 3], [1, 2, 3]])
    merged, faces, keep = preview.cluster_vertices(v, f, cell=0.5)
    assert len(merged) == 3
    np.testing.assert_array_equal(keep, [1, 2])
    np.testing.assert_allclose(merged[faces[0]].sum(axis=0), [1.05, 1, 0])


def test_render_view_checks_face_kind_shape():
    v, f = cube()
    with pytest.raises(ValueError, match="face_kind"):
        render_view(v, f, np.zeros(3, np.int8))


def test_render_thumbnail_is_one_panel_and_empty_meshes_draw_nothing():
    v, f = cube()
    assert decode_png(render_thumbnail(v, f, panel=64)).shape == (64, 64, 4)
    assert np.all(render_view(v, np.zeros((0, 3), np.int64)) == 0)


def test_choose_rotation_turns_to_a_flat_part_seen_edge_on():
    forward = preview.camera_rotation()[2]
    side = np.cross(forward, [0.0, 0.0, 1.0])
    corners = np.array([[0, 0], [1, 0], [1, 1], [0, 1]], float)
    v = (corners[:, :1] * forward + corners[:, 1:] * side) * 10  # a plate containing the line of sight
    f = np.array([[0, 1, 2], [0, 2, 3]])
    edge_on = render_view(v, f, view=preview.fit_view(v, rotation=preview.camera_rotation()))
    chosen = preview.fit_view(v, rotation=preview.choose_rotation(v, f))
    assert (render_view(v, f, view=chosen)[..., 3] > 0).sum() > 20 * (edge_on[..., 3] > 0).sum()
