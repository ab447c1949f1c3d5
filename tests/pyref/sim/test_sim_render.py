"""Floor renderer: textures, the floor homography, geometry, seamless tiling, anti-aliasing."""
import math

import cv2
import numpy as np
import pytest

from hoverfuse.pyref.vision.camera import CameraModel
from hoverfuse.pyref.sim.render import (floor_to_image_homography, load_texture, render_floor,
                                    tiles_texture)

R_DOWN = np.diag([1.0, -1.0, -1.0])  # camera x = body x, y = -body y, optical axis = -body z (down)


def camera(R_BS=R_DOWN):
    T = np.eye(4)
    T[:3, :3] = R_BS
    return CameraModel(752, 480, 458.0, 458.0, 367.0, 248.0, T_BS=T)


def rot_z(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[c, -s, 0.0], [s, c, 0.0], [0.0, 0.0, 1.0]])


def rot_x(a):
    c, s = math.cos(a), math.sin(a)
    return np.array([[1.0, 0.0, 0.0], [0.0, c, -s], [0.0, s, c]])


# ------------------------------------------------------------------------------------- textures
@pytest.mark.parametrize("name", ["brick", "grass", "gravel"])
def test_named_textures_load_as_float_grey(name):
    tex = load_texture(name)
    assert tex.dtype == np.float32 and tex.shape == (512, 512)
    assert 0.0 <= tex.min() and tex.max() <= 255.0 and tex.std() > 10.0


def test_tiles_texture_is_low_texture_at_the_requested_scale():
    tex = load_texture("tiles", metres_per_texel=0.002)
    assert tex.dtype == np.float32
    assert tex.shape == (600, 600)  # two 0.6 m tiles per side at 2 mm / texel
    interior = tex[20:280, 20:280]  # inside one tile: nearly uniform
    assert interior.std() < 1.5
    assert tex[0:2, 100].mean() < interior.mean() - 50  # dark grout at the tile border
    assert load_texture("tiles", metres_per_texel=0.005).shape == (240, 240)
    with pytest.raises(ValueError):
        tiles_texture(0.0)


def test_texture_from_a_path_and_errors(tmp_path):
    img = (np.arange(64 * 32) % 251).reshape(32, 64).astype(np.uint8)
    path = tmp_path / "floor.png"
    cv2.imwrite(str(path), img)
    tex = load_texture(str(path))
    assert tex.shape == (32, 64) and np.array_equal(tex, img.astype(np.float32))
    colour = tmp_path / "colour.png"
    cv2.imwrite(str(colour), np.dstack([img, img, img]))
    assert load_texture(colour).shape == (32, 64)
    with pytest.raises(FileNotFoundError, match="no such file"):
        load_texture(str(tmp_path / "missing.png"))
    junk = tmp_path / "junk.png"
    junk.write_bytes(b"not an image")
    with pytest.raises(ValueError, match="cannot read"):
        load_texture(str(junk))


# ------------------------------------------------------------------------------------ homography
def test_floor_homography_matches_pinhole_projection():
    cam = camera()
    rng = np.random.default_rng(0)
    R_WC = rot_z(0.7) @ rot_x(0.1) @ R_DOWN
    p_WC = np.array([0.4, -0.3, 1.2])
    H = floor_to_image_homography(cam, R_WC, p_WC)
    for _ in range(20):
        X = np.array([*rng.uniform(-1, 1, 2), 0.0])
        P_C = R_WC.T @ (X - p_WC)
        m = cam.K @ P_C
        h = H @ np.array([X[0], X[1], 1.0])
        np.testing.assert_allclose(h[:2] / h[2], m[:2] / m[2], atol=1e-9)
    with pytest.raises(ValueError, match="above the floor"):
        floor_to_image_homography(cam, R_WC, [0.0, 0.0, -1.0])


# ------------------------------------------------------------------------------------- rendering
def dot_texture():
    tex = np.zeros((512, 512), np.float32)
    dots = [(100, 100), (300, 150), (200, 400), (450, 300)]  # (column, row)
    for c, r in dots:
        tex[r - 3:r + 4, c - 3:c + 4] = 255.0
    return tex, dots


@pytest.mark.parametrize("yaw", [0.0, 0.3, 1.0])
def test_rendered_points_land_where_the_homography_puts_them(yaw):
    cam = camera()
    tex, dots = dot_texture()
    mpt = 0.002
    R_WC, p_WC = rot_z(yaw) @ R_DOWN, np.array([0.5, 0.5, 1.0])
    img = render_floor(tex, cam, R_WC, p_WC, mpt)
    assert img.dtype == np.float32 and img.shape == (480, 752)
    H = floor_to_image_homography(cam, R_WC, p_WC)
    for c, r in dots:  # texel (c, r) is the floor point mpt * (c, r)
        m = H @ np.array([c * mpt, r * mpt, 1.0])
        u, v = m[:2] / m[2]
        u0, v0 = int(round(u)), int(round(v))
        win = img[v0 - 10:v0 + 11, u0 - 10:u0 + 11]
        vv, uu = np.mgrid[v0 - 10:v0 + 11, u0 - 10:u0 + 11]
        assert abs((uu * win).sum() / win.sum() - u) < 0.05
        assert abs((vv * win).sum() / win.sum() - v) < 0.05


def test_origin_shifts_the_texture_on_the_floor():
    cam = camera()
    tex = load_texture("gravel")
    p = np.array([0.3, 0.2, 1.0])
    a = render_floor(tex, cam, R_DOWN, p, 0.002, origin=(0.1, -0.05))
    b = render_floor(tex, cam, R_DOWN, p - [0.1, -0.05, 0.0], 0.002)  # same view of the texture
    assert np.abs(a - b).max() < 1e-2


def test_mirror_repeat_is_seamless_and_periodic():
    cam = camera()
    ramp = np.tile(np.linspace(0.0, 255.0, 256, dtype=np.float32), (256, 1))  # a seam would jump 255
    img = render_floor(ramp, cam, R_DOWN, [0.0, 0.0, 1.0], 0.002)  # the view spans ~3 periods
    slope = 1.1  # grey levels per pixel: 1 per texel x 1.1 texels per pixel at 1 m
    assert np.abs(np.diff(img, axis=1)).max() < 2.0 * slope
    # period 2 x texture size: a view one period away is identical, far away still valid
    tex = load_texture("brick")
    period = 2 * 512 * 0.002
    a = render_floor(tex, cam, rot_z(0.4) @ R_DOWN, [0.3, 0.1, 1.0], 0.002)
    b = render_floor(tex, cam, rot_z(0.4) @ R_DOWN, [0.3 + period, 0.1 - 3 * period, 1.0], 0.002)
    assert np.abs(a - b).max() < 0.5
    far = render_floor(tex, cam, R_DOWN, [1000.0, -750.0, 1.0], 0.002)
    assert np.all(np.isfinite(far)) and abs(far.mean() - a.mean()) < 10.0


def test_minified_fine_pattern_does_not_alias():
    cam = camera()
    checker = (np.indices((256, 256)).sum(axis=0) % 2 * 255).astype(np.float32)
    # 0.5 mm texels seen from 4 m: ~35 texels per pixel
    img = render_floor(checker, cam, rot_z(0.3) @ R_DOWN, [0.0, 0.0, 4.0], 0.0005)
    assert abs(img.mean() - 127.5) < 5.0 and img.std() < 6.0


def test_supersampling_smooths_edges():
    cam = camera()
    tex = load_texture("brick")
    args = (cam, rot_z(0.2) @ R_DOWN, [0.1, 0.1, 1.0], 0.002)
    ref = render_floor(tex, *args, supersample=6)
    err1 = np.abs(render_floor(tex, *args, supersample=1) - ref).mean()
    err2 = np.abs(render_floor(tex, *args, supersample=2) - ref).mean()
    assert err2 < 0.7 * err1
    with pytest.raises(ValueError):
        render_floor(tex, *args, supersample=0)


def test_sky_above_the_horizon_is_black():
    cam = camera()
    tex = load_texture("grass")
    img = render_floor(tex, cam, rot_x(math.radians(70)) @ R_DOWN, [0.0, 0.0, 1.0], 0.002)
    assert np.all(img[:40] == 0.0)       # the horizon crosses the upper part of the image
    assert img[-100:].mean() > 50.0      # the floor is below it
