"""Frame decoding: the fast PNG path gives cv2.imread's pixels, and everything else falls back to cv2."""
import cv2
import numpy as np
import pytest

from hoverfuse.pyref.datasets import asl, frames, png
from hoverfuse.pyref.vision.camera import CameraModel


def noisy_floor(rng, h=48, w=64):
    """Texture plus noise: every row filter has something to do."""
    y, x = np.mgrid[0:h, 0:w]
    img = 128 + 60 * np.sin(x / 5.0) * np.cos(y / 7.0) + rng.normal(0, 20, (h, w))
    return np.clip(img, 0, 255).astype(np.uint8)


FILTERS = {"default": None, "none": cv2.IMWRITE_PNG_FILTER_NONE, "sub": cv2.IMWRITE_PNG_FILTER_SUB,
           "up": cv2.IMWRITE_PNG_FILTER_UP, "avg": cv2.IMWRITE_PNG_FILTER_AVG,
           "paeth": cv2.IMWRITE_PNG_FILTER_PAETH, "adaptive": cv2.IMWRITE_PNG_ALL_FILTERS}


def encode(img, name):
    params = [] if FILTERS[name] is None else [cv2.IMWRITE_PNG_FILTER, FILTERS[name]]
    ok, buf = cv2.imencode(".png", img, params)
    assert ok
    return buf.tobytes()


def row_filters(data):
    """The filter byte of each scanline, read with zlib (independently of png.py's libdeflate path)."""
    import zlib
    chunks = png._chunks(data)
    w = int.from_bytes(chunks[0][1][:4], "big")
    raw = zlib.decompress(b"".join(p for k, p in chunks if k == b"IDAT"))
    return set(np.frombuffer(raw, np.uint8).reshape(-1, w + 1)[:, 0].tolist())


@pytest.mark.parametrize("name", list(FILTERS))
def test_fast_path_gives_cv2_pixels_or_declines(name):
    rng = np.random.default_rng(3)
    img = noisy_floor(rng)
    data = encode(img, name)
    fast = png.decode_grey8(data)
    used = row_filters(data)
    if used <= {0, 1, 2}:
        assert fast is not None, f"{name}: filters {used} are on the fast path"
        np.testing.assert_array_equal(fast, cv2.imdecode(np.frombuffer(data, np.uint8), cv2.IMREAD_UNCHANGED))
    else:
        assert fast is None, f"{name}: filters {used} must go to cv2"


def test_the_simulators_frames_take_the_fast_path(tmp_path):
    rng = np.random.default_rng(4)
    img = noisy_floor(rng, 480, 752)
    cv2.imwrite(str(tmp_path / "f.png"), img)  # as pyref/sim writes them
    data = (tmp_path / "f.png").read_bytes()
    np.testing.assert_array_equal(png.decode_grey8(data), img)


def test_declines_what_it_does_not_handle():
    rng = np.random.default_rng(5)
    grey = noisy_floor(rng)
    data = encode(grey, "up")
    assert png.decode_grey8(encode(np.dstack([grey] * 3), "up")) is None             # colour
    assert png.decode_grey8(encode(grey.astype(np.uint16) * 200, "up")) is None      # 16 bit
    assert png.decode_grey8(data[: len(data) // 2]) is None                         # truncated
    broken = bytearray(data)
    broken[len(data) // 2] ^= 0xFF                                                   # a flipped byte
    assert png.decode_grey8(bytes(broken)) is None
    assert png.decode_grey8(b"not a png") is None
    # a chunk that could change what cv2 returns (here tRNS: grey made transparent) goes to cv2
    import struct
    import zlib
    trns = b"tRNS" + struct.pack(">H", 7)
    end = data.index(b"IDAT") - 4
    with_trns = data[:end] + struct.pack(">I", 2) + trns + struct.pack(">I", zlib.crc32(trns)) + data[end:]
    assert cv2.imdecode(np.frombuffer(with_trns, np.uint8), cv2.IMREAD_UNCHANGED) is not None
    assert png.decode_grey8(with_trns) is None


def camera_with(tmp_path, images, names=None):
    names = names or [f"{i}.png" for i in range(len(images))]
    h, w = images[0].shape[:2]
    files = []
    for img, nm in zip(images, names):
        f = tmp_path / nm
        if img is not None:
            cv2.imwrite(str(f), img)
        files.append(f)
    return asl.CameraData(t_ns=np.arange(len(files), dtype=np.int64) * 50_000_000, files=files,
                          camera=CameraModel(w, h, 50.0, 50.0, w / 2, h / 2))


def test_read_frame_equals_load_frame_including_its_errors(tmp_path):
    rng = np.random.default_rng(6)
    good = noisy_floor(rng)
    cam = camera_with(tmp_path, [good, np.dstack([good] * 3), None, noisy_floor(rng, 40, 64), good])
    (tmp_path / "4.png").write_bytes(b"garbage")
    for i in range(5):
        try:
            expected = asl.load_frame(cam, i)
        except asl.FrameError as exc:
            with pytest.raises(asl.FrameError) as got:
                frames.read_frame(cam, i)
            assert str(got.value) == str(exc)
        else:
            np.testing.assert_array_equal(frames.read_frame(cam, i), expected)


def test_prefetcher_hands_out_every_frame_in_order_with_reasons(tmp_path):
    rng = np.random.default_rng(7)
    imgs = [noisy_floor(rng) for _ in range(40)]
    cam = camera_with(tmp_path, imgs)
    cam.files[17].unlink()
    with frames.FramePrefetcher(cam, workers=2, ahead=5) as pre:
        for i in range(40):
            image, error = pre.get(i)
            if i == 17:
                assert image is None and "not found" in error
            else:
                assert error is None
                np.testing.assert_array_equal(image, imgs[i])
        assert pre.get(3)[0] is not None  # asked again: decoded again
    assert pre.decode_s > 0


def test_without_deflate_every_frame_goes_through_cv2(tmp_path, monkeypatch):
    rng = np.random.default_rng(8)
    img = noisy_floor(rng)
    cam = camera_with(tmp_path, [img])
    monkeypatch.setattr(png, "_deflate", None)
    assert png.decode_grey8(cam.files[0].read_bytes()) is None
    np.testing.assert_array_equal(frames.read_frame(cam, 0), img)
