"""Render a textured, infinite, flat floor (plane z = 0) as a pinhole camera sees it (no lens distortion).

One inverse warp per image (pixel -> floor -> texel, a single 3x3 homography) with ``cv2.warpPerspective``
at ``supersample`` x the resolution, then area-downsampled, with mip levels against minification aliasing.
"""
from __future__ import annotations

import threading
from pathlib import Path

import cv2
import numpy as np

from hoverfuse.pyref.vision.camera import CameraModel

TEXTURE_DIR = Path(__file__).parent / "textures"
NAMED_TEXTURES = ("brick", "grass", "gravel", "tiles")


# ----------------------------------------------------------------------------------------- textures
def load_texture(name_or_path: str | Path, metres_per_texel: float = 0.002) -> np.ndarray:
    """Grey texture as float32 (H x W, 0..255).

    "brick", "grass", "gravel": the shipped 512x512 images; "tiles": a procedural low-texture floor
    generated for ``metres_per_texel`` (the only texture that uses it); anything else: an image file.
    """
    name = str(name_or_path)
    if name == "tiles":
        return tiles_texture(metres_per_texel)
    path = TEXTURE_DIR / f"{name}.png" if name in NAMED_TEXTURES else Path(name)
    if not path.is_file():
        raise FileNotFoundError(f"texture '{name}': no such file {path} "
                                f"(named textures: {', '.join(NAMED_TEXTURES)})")
    img = cv2.imread(str(path), cv2.IMREAD_UNCHANGED)
    if img is None or img.size == 0:
        raise ValueError(f"texture '{name}': cannot read {path} as an image")
    if img.ndim == 3:
        img = cv2.cvtColor(img, cv2.COLOR_BGRA2GRAY if img.shape[2] == 4 else cv2.COLOR_BGR2GRAY)
    scale = 255.0 / 65535.0 if img.dtype == np.uint16 else 1.0
    return np.ascontiguousarray(img, dtype=np.float32) * np.float32(scale)


def tiles_texture(metres_per_texel: float = 0.002, tile_m: float = 0.6, grout_m: float = 0.01,
                  n_tiles: int = 2, seed: int = 7) -> np.ndarray:
    """Large uniform floor tiles with thin dark grout and very faint noise (a hard floor for vision).

    Each tile carries half the grout on each of its sides, so the texture is periodic and also
    mirror-symmetric at its borders: the renderer's mirror-repeat keeps the grout spacing exact.
    """
    if not metres_per_texel > 0:
        raise ValueError("tiles: metres_per_texel must be > 0")
    tile_px = max(4, int(round(tile_m / metres_per_texel)))
    half_grout = max(1, int(round(grout_m / metres_per_texel / 2)))
    rng = np.random.default_rng(seed)
    size = n_tiles * tile_px
    tex = np.empty((size, size), np.float32)
    offsets = rng.normal(0.0, 2.0, (n_tiles, n_tiles))  # slight tile-to-tile shade differences
    for i in range(n_tiles):
        for j in range(n_tiles):
            tex[i * tile_px:(i + 1) * tile_px, j * tile_px:(j + 1) * tile_px] = 185.0 + offsets[i, j]
    in_tile = np.arange(size) % tile_px
    grout = (in_tile < half_grout) | (in_tile >= tile_px - half_grout)
    tex[grout, :] = 95.0
    tex[:, grout] = 95.0
    tex += rng.normal(0.0, 0.7, tex.shape).astype(np.float32)
    return np.clip(tex, 0.0, 255.0)


# ------------------------------------------------------------------------------------- geometry
def floor_to_image_homography(camera: CameraModel, R_WC: np.ndarray, p_WC: np.ndarray) -> np.ndarray:
    """H with s [u, v, 1]^T = H [X, Y, 1]^T for floor points (X, Y, 0) (paper Eq. 4: H = K [r1 r2 t])."""
    R_WC = np.asarray(R_WC, dtype=float).reshape(3, 3)
    p_WC = np.asarray(p_WC, dtype=float).reshape(3)
    if not p_WC[2] > 0:
        raise ValueError("floor_to_image_homography: the camera centre must be above the floor (z > 0)")
    R_CW = R_WC.T
    t = -R_CW @ p_WC  # world origin in camera coordinates
    return camera.K @ np.column_stack([R_CW[:, 0], R_CW[:, 1], t])


# ------------------------------------------------------------------------------------ rendering
_CACHE: dict = {}  # texture fingerprint -> {"period": [mip levels of the mirror tile], "tiled": {level: array}}
_LOCK = threading.Lock()  # the simulator renders from several threads
_MAX_TILED_PX = 4096  # footprints larger than this (views near the horizon) use the slower wrap path


def _fingerprint(texture: np.ndarray) -> tuple:
    # identity + a sparse sample of values: cheap, and catches most in-place edits of a texture
    sample = np.ascontiguousarray(texture[:: max(1, texture.shape[0] // 16), :: max(1, texture.shape[1] // 16)])
    return id(texture), texture.__array_interface__["data"][0], texture.shape, hash(sample.tobytes())


def _entry(texture: np.ndarray) -> dict:
    """The texture's cache entry. Its period is the texture mirrored in both directions, which tiles any
    image without seams (period: twice the texture's size)."""
    key = _fingerprint(texture)
    with _LOCK:
        if key not in _CACHE:
            t = np.asarray(texture, dtype=np.float32)
            mirror = np.ascontiguousarray(np.block([[t, t[:, ::-1]], [t[::-1, :], t[::-1, ::-1]]]))
            if len(_CACHE) >= 4:
                _CACHE.pop(next(iter(_CACHE)))
            _CACHE[key] = {"period": [mirror], "tiled": {}}
        return _CACHE[key]


def _period(entry: dict, level: int) -> np.ndarray:
    """One period of mip ``level`` (each level halves the previous one with an area filter).

    When one supersampled pixel would cover several texels, render_floor samples a coarser level, so
    strong minification does not alias."""
    periods = entry["period"]
    if len(periods) <= level:
        with _LOCK:
            while len(periods) <= level and min(periods[-1].shape) >= 16:
                h, w = periods[-1].shape
                periods.append(cv2.resize(periods[-1], (w // 2, h // 2), interpolation=cv2.INTER_AREA))
    return periods[min(level, len(periods) - 1)]


def _source(entry: dict, level: int, need_h: float, need_w: float) -> np.ndarray:
    """The level's period repeated to cover [0, need) texels (grow-only cache), unless that is huge.

    Any whole number of periods is still the infinite floor under BORDER_WRAP; but warpPerspective
    is ~8x faster when every sample falls inside the source than on its border path.
    """
    one = _period(entry, level)
    ph, pw = one.shape
    have = entry["tiled"].get(level, one)
    ry, rx = int(np.ceil(need_h / ph)), int(np.ceil(need_w / pw))
    if (ry * ph > have.shape[0] or rx * pw > have.shape[1]) and max(ry * ph, rx * pw) <= _MAX_TILED_PX:
        ry, rx = max(ry, have.shape[0] // ph), max(rx, have.shape[1] // pw)
        have = np.tile(one, (ry, rx))
        entry["tiled"][level] = have  # a race only builds it twice
    return have


def _texels_per_pixel(M: np.ndarray, x: float, y: float) -> float:
    """Linear scale of the projective map M at (x, y): sqrt |det J|."""
    p = np.array([x, y, 1.0])
    w = M[2] @ p
    J = (M[:2, :2] - np.outer(M[:2] @ p, M[2, :2]) / w) / w
    return float(np.sqrt(abs(np.linalg.det(J))))


def _check_render(texture: np.ndarray, metres_per_texel: float, supersample: int, rows, height: int):
    """render_floor's arguments checked; returns (supersample, first row, end row)."""
    if texture.ndim != 2 or min(texture.shape) < 2:
        raise ValueError("render_floor: texture must be a 2-D grey image")
    if not metres_per_texel > 0:
        raise ValueError("render_floor: metres_per_texel must be > 0")
    s = int(supersample)
    if s < 1:
        raise ValueError("render_floor: supersample must be >= 1")
    r0, r1 = (0, height) if rows is None else (int(rows[0]), int(rows[1]))
    if not 0 <= r0 < r1 <= height:
        raise ValueError(f"render_floor: rows must satisfy 0 <= r0 < r1 <= height (got {rows})")
    return s, r0, r1


def render_floor(texture: np.ndarray, camera: CameraModel, R_WC: np.ndarray, p_WC: np.ndarray,
                 metres_per_texel: float, supersample: int = 2,
                 origin: tuple[float, float] = (0.0, 0.0), rows: tuple[int, int] | None = None) -> np.ndarray:
    """The floor seen by ``camera`` at pose (R_WC, p_WC); float32 image (height x width), 0..255.

    Texel (column c, row r) is centred on the floor point (X, Y) = origin + metres_per_texel * (c, r),
    the texture mirror-repeated (_entry) and mip-mapped (_period). Pixels above the horizon are 0.
    ``rows=(r0, r1)``: only image rows r0 … r1−1 ((r1 − r0) x width; the rolling shutter renders bands);
    the mip level is the whole image's, so bands of one pose tile the whole image's render.
    """
    texture = np.asarray(texture)
    s, r0, r1 = _check_render(texture, metres_per_texel, supersample, rows, camera.height)
    W, Hh = camera.width, camera.height
    H = floor_to_image_homography(camera, R_WC, p_WC)

    # supersampled pixel -> output pixel (pixel centres at integers) -> floor -> texel
    A = np.array([[1.0 / s, 0.0, 0.5 / s - 0.5], [0.0, 1.0 / s, 0.5 / s - 0.5], [0.0, 0.0, 1.0]])
    m = float(metres_per_texel)
    T = np.array([[1.0 / m, 0.0, -origin[0] / m], [0.0, 1.0 / m, -origin[1] / m], [0.0, 0.0, 1.0]])
    H_inv = np.linalg.inv(H)  # its third row is 1/depth of the floor point: <= 0 means sky
    M = T @ H_inv @ A

    # mip level: keep one supersampled pixel at <= ~2 texels of the texture level it samples
    cx, cy = (W * s - 1) / 2.0, (Hh * s - 1) / 2.0
    scale = _texels_per_pixel(M, cx, cy)
    level = int(np.floor(np.log2(scale))) if scale >= 2.0 else 0
    if r0 > 0:  # the band's first supersampled row is the image's row r0·s
        M = M @ np.array([[1.0, 0.0, 0.0], [0.0, 1.0, float(r0 * s)], [0.0, 0.0, 1.0]])
    Hh = r1 - r0
    entry = _entry(texture)
    h0, w0 = _period(entry, 0).shape
    ph, pw = _period(entry, level).shape
    ax, ay = pw / w0, ph / h0  # texel centres: x_level = a (x_0 + 0.5) - 0.5
    M = np.array([[ax, 0.0, 0.5 * ax - 0.5], [0.0, ay, 0.5 * ay - 0.5], [0.0, 0.0, 1.0]]) @ M

    # move the footprint into the first period (exact: the floor is periodic) and let the source
    # cover it; this also keeps coordinates small, as warpPerspective stores them in 16 bits
    corners = np.array([[0, 0, 1], [W * s - 1, 0, 1], [0, Hh * s - 1, 1], [W * s - 1, Hh * s - 1, 1]], float)
    c = corners @ M.T
    sky_in_view = bool(np.any(c[:, 2] <= 0.0))
    if sky_in_view:  # unbounded footprint: anchor at the image centre, use the wrap path
        p = M @ np.array([cx, cy, 1.0])
        c = (p[:2] / p[2])[None, :]
    else:
        c = c[:, :2] / c[:, 2:]
    lo = np.floor(c.min(axis=0) / [pw, ph]) * [pw, ph]
    M = np.array([[1.0, 0.0, -lo[0]], [0.0, 1.0, -lo[1]], [0.0, 0.0, 1.0]]) @ M
    span = c.max(axis=0) - lo + 2.0  # +2: the bilinear neighbour
    source = _period(entry, level) if sky_in_view else _source(entry, level, span[1], span[0])

    out = cv2.warpPerspective(source, M, (W * s, Hh * s), flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                              borderMode=cv2.BORDER_WRAP)
    if s > 1:
        out = cv2.resize(out, (W, Hh), interpolation=cv2.INTER_AREA)
    if sky_in_view:
        u = np.arange(W, dtype=np.float64)
        v = np.arange(r0, r1, dtype=np.float64)
        out[(H_inv[2, 0] * u[None, :] + H_inv[2, 1] * v[:, None] + H_inv[2, 2]) <= 0.0] = 0.0
    return out
