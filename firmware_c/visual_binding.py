"""Build the C visual yaw (float) with gcc and drive it from Python through ctypes: mode "paper" (hf_visual.h)
and mode "improved" (hf_keyframe.h, the levelled keyframe tracker).

Loaded like binding.py's filter library: the wheel's prebuilt build, or compiled on first use into
shared_library.py's content-keyed cache.
"""
from __future__ import annotations

import ctypes
import math
from pathlib import Path

import numpy as np

from hoverfuse.firmware_c import libraries
# the sources and flags live in libraries.py (numpy-free, for setup.py's prebuilt libraries); kept here by name
from hoverfuse.firmware_c.libraries import (STRICT_CFLAGS, VISUAL_CFLAGS, VISUAL_HEADERS,  # noqa: F401
                                            VISUAL_INCLUDES, VISUAL_SOURCES)
from hoverfuse.firmware_c.shared_library import build_shared_library

HERE = Path(__file__).resolve().parent
# HfVisualStatus -> pyref's reason names (pyref's "no_image" is the binding's: a missing frame never reaches C)
REASONS = ("ok", "first_frame", "dark", "saturated", "textureless", "weak_peaks", "too_few_inliers",
           "homography_failed", "error", "out_of_view")
ERR_ARG = 8
PYREF_REASONS = ("ok", "first_frame", "no_image", "dark", "saturated", "textureless", "weak_peaks",
                 "too_few_inliers", "homography_failed", "out_of_view")
SETTINGS_FIELDS = (
    ("log2_patch", ctypes.c_int), ("grid_cols", ctypes.c_int), ("grid_rows", ctypes.c_int),
    ("margin_px", ctypes.c_int), ("subpixel", ctypes.c_int), ("refine", ctypes.c_int),
    ("lowpass", ctypes.c_float), ("ransac_threshold_px", ctypes.c_float), ("min_inliers", ctypes.c_int),
    ("min_peak", ctypes.c_float), ("min_peak_ratio", ctypes.c_float), ("dark_mean", ctypes.c_float),
    ("saturated_mean", ctypes.c_float), ("min_std", ctypes.c_float), ("max_scale_change", ctypes.c_float),
    ("max_perspective", ctypes.c_float), ("hover_check_px", ctypes.c_float), ("cache_spectra", ctypes.c_int),
)


class Settings(ctypes.Structure):
    _fields_ = list(SETTINGS_FIELDS)


class Camera(ctypes.Structure):
    _fields_ = [("width", ctypes.c_int), ("height", ctypes.c_int), ("fu", ctypes.c_float), ("fv", ctypes.c_float),
                ("cu", ctypes.c_float), ("cv", ctypes.c_float), ("model", ctypes.c_int),
                ("dist", ctypes.c_float * 5), ("R_BS", ctypes.c_float * 9)]


def build(extra_cflags=(), out_dir: Path | None = None) -> Path:
    """The visual module as a shared library: the wheel's prebuilt one when its key matches, else
    shared_library.py's content-keyed cache."""
    return build_shared_library(*libraries.visual(extra_cflags), out_dir)


class CFft:
    """hf_fft.h through ctypes: rfft2 / irfft2 of one 2^n x 2^n array (float32 / complex64)."""

    def __init__(self, log2n: int, path: Path | None = None):
        self.lib = ctypes.CDLL(str(path or build()))
        self.n = 1 << int(log2n)
        size = self.lib.hf_fft_sizeof()
        self._f = ctypes.create_string_buffer(size)
        if self.lib.hf_fft_setup(self._f, int(log2n)) != 0:
            raise ValueError(f"hf_fft_setup rejected log2n = {log2n}")

    def rfft2(self, a) -> np.ndarray:
        x = np.ascontiguousarray(a, dtype=np.float32)
        if x.shape != (self.n, self.n):
            raise ValueError(f"expected {self.n}x{self.n}, got {x.shape}")
        out = np.empty((self.n, self.n // 2 + 1), np.complex64)
        scratch = np.empty(self.n * self.n // 2, np.complex64)
        self.lib.hf_fft_rfft2(self._f, x.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p),
                          scratch.ctypes.data_as(ctypes.c_void_p))
        return out

    def irfft2(self, spec) -> np.ndarray:
        s = np.array(spec, dtype=np.complex64, order="C")  # a copy: the C destroys it
        if s.shape != (self.n, self.n // 2 + 1):
            raise ValueError(f"expected {self.n}x{self.n // 2 + 1}, got {s.shape}")
        out = np.empty((self.n, self.n), np.float32)
        self.lib.hf_fft_irfft2(self._f, s.ctypes.data_as(ctypes.c_void_p), out.ctypes.data_as(ctypes.c_void_p))
        return out


def c_settings(settings, cache_spectra: bool = True) -> Settings:
    """HfVisualSettings of a pyref VisualYawSettings (paper mode, "gaussian" sub-pixel fit only)."""
    if settings.mode != "paper":
        raise ValueError(f"the C visual yaw has mode 'paper' only, not '{settings.mode}'")
    if settings.subpixel and settings.subpixel_method != "gaussian":
        raise ValueError("the C visual yaw's sub-pixel fit is 'gaussian' only")
    log2 = int(settings.patch_size).bit_length() - 1
    return Settings(log2, int(settings.grid[0]), int(settings.grid[1]), int(settings.margin_px),
                    int(bool(settings.subpixel)), int(bool(settings.refine)),
                    0.0 if settings.lowpass is None else float(settings.lowpass), float(settings.ransac_threshold_px),
                    int(settings.min_inliers), float(settings.min_peak), float(settings.min_peak_ratio),
                    float(settings.dark_mean), float(settings.saturated_mean), float(settings.min_std),
                    float(settings.max_scale_change), float(settings.max_perspective), float(settings.hover_check_px),
                    int(bool(cache_spectra)))


def c_camera(camera) -> Camera:
    """HfCamera of a pyref CameraModel."""
    c = Camera()
    c.width, c.height = int(camera.width), int(camera.height)
    c.fu, c.fv, c.cu, c.cv = (float(x) for x in (camera.fu, camera.fv, camera.cu, camera.cv))
    c.model = 1 if camera.distortion_model == "equidistant" else 0
    d = list(camera.distortion)[:5] + [0.0] * (5 - min(len(camera.distortion), 5))
    c.dist[:] = [float(x) for x in d]
    c.R_BS[:] = [float(x) for x in np.asarray(camera.R_BS, dtype=float).ravel()]
    return c


KEYFRAME_FIELDS = (
    ("log2_patch", ctypes.c_int), ("n_windows", ctypes.c_int), ("min_in_view", ctypes.c_int),
    ("min_inliers", ctypes.c_int), ("threshold_px", ctypes.c_float), ("min_peak", ctypes.c_float),
    ("min_peak_ratio", ctypes.c_float), ("max_scale_change", ctypes.c_float), ("max_innovation", ctypes.c_float),
    ("max_failures", ctypes.c_int), ("second_pass_px", ctypes.c_float), ("sigma_floor_px", ctypes.c_float),
    ("sigma_model", ctypes.c_float), ("sigma_rekey", ctypes.c_float), ("min_score", ctypes.c_float),
    ("rel_score", ctypes.c_float), ("lowpass", ctypes.c_float), ("dark_mean", ctypes.c_float),
    ("saturated_mean", ctypes.c_float), ("min_std", ctypes.c_float), ("cache_spectra", ctypes.c_int),
    ("second_pass_windows", ctypes.c_int), ("readout_frames", ctypes.c_float),
    ("defer_key", ctypes.c_int),
)


class KeyframeSettings(ctypes.Structure):
    _fields_ = list(KEYFRAME_FIELDS)


def c_keyframe_settings(settings, cache_spectra: bool = True) -> KeyframeSettings:
    """HfKeyframeSettings of a pyref VisualYawSettings in mode "improved": its KeyframeSettings with the patch
    size, window count, lowpass and sub-pixel method VisualYaw passes on, and its frame gates."""
    if settings.mode != "improved":
        raise ValueError(f"the C keyframe tracker is mode 'improved', not '{settings.mode}'")
    if settings.subpixel_method != "gaussian":
        raise ValueError("the C visual yaw's sub-pixel fit is 'gaussian' only")
    k = settings.keyframe
    out = KeyframeSettings()
    for name, typ in KEYFRAME_FIELDS:
        if name == "log2_patch":
            val = int(settings.patch_size).bit_length() - 1
        elif name == "n_windows":
            val = int(settings.grid[0]) * int(settings.grid[1])
        elif name == "lowpass":
            val = 0.0 if settings.lowpass is None else settings.lowpass
        elif name in ("dark_mean", "saturated_mean", "min_std"):
            val = getattr(settings, name)
        elif name == "cache_spectra":
            val = bool(cache_spectra)
        else:
            val = getattr(k, name)
        setattr(out, name, int(val) if typ is ctypes.c_int else float(val))
    return out


class VisualLibrary:
    """A loaded build of the C visual yaw with its ctypes signatures."""

    def __init__(self, path: Path | None = None):
        self.path = Path(path) if path else build()
        self.lib = ctypes.CDLL(str(self.path))
        p = ctypes.c_void_p
        sig = {
            "hf_visual_sizeof": (ctypes.c_size_t, []),
            "hf_visual_settings_check": (ctypes.c_int, [ctypes.POINTER(Settings)]),
            "hf_visual_buffer_bytes": (ctypes.c_size_t, [ctypes.POINTER(Settings), ctypes.POINTER(Camera)]),
            "hf_visual_setup": (ctypes.c_int, [p, ctypes.POINTER(Settings), ctypes.POINTER(Camera), p,
                                               ctypes.c_size_t, ctypes.c_float]),
            "hf_visual_process": (ctypes.c_int, [p, p, ctypes.c_int, ctypes.c_int, ctypes.c_int, ctypes.c_float]),
            "hf_visual_reset": (None, [p, ctypes.c_float]),
            "hf_visual_get_yaw": (ctypes.c_int, [p, p]),
            "hf_visual_get_delta": (ctypes.c_int, [p, p]),
            "hf_visual_get_sigma": (ctypes.c_int, [p, p]),
            "hf_visual_get_status": (ctypes.c_int, [p, p]),
            "hf_visual_get_counts": (ctypes.c_int, [p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int), p, p]),
            "hf_visual_get_status_count": (ctypes.c_int, [p, ctypes.c_int, ctypes.POINTER(ctypes.c_uint32)]),
        }
        sig.update({
            "hf_keyframe_sizeof": (ctypes.c_size_t, []),
            "hf_keyframe_settings_check": (ctypes.c_int, [ctypes.POINTER(KeyframeSettings)]),
            "hf_keyframe_buffer_bytes": (ctypes.c_size_t, [ctypes.POINTER(KeyframeSettings), ctypes.POINTER(Camera)]),
            "hf_keyframe_setup": (ctypes.c_int, [p, ctypes.POINTER(KeyframeSettings), ctypes.POINTER(Camera), p,
                                                 ctypes.c_size_t, ctypes.c_float]),
            "hf_keyframe_process": (ctypes.c_int, [p, p, ctypes.c_int, ctypes.c_int, ctypes.c_int, p, p,
                                                   ctypes.c_float]),
            "hf_keyframe_reset": (None, [p, ctypes.c_float]),
            "hf_keyframe_get_yaw": (ctypes.c_int, [p, p]),
            "hf_keyframe_get_delta": (ctypes.c_int, [p, p]),
            "hf_keyframe_get_sigma": (ctypes.c_int, [p, p]),
            "hf_keyframe_get_status": (ctypes.c_int, [p, p]),
            "hf_keyframe_get_switched": (ctypes.c_int, [p, p]),
            "hf_keyframe_get_counts": (ctypes.c_int, [p, ctypes.POINTER(ctypes.c_int), ctypes.POINTER(ctypes.c_int), p, p,
                                                      ctypes.POINTER(ctypes.c_int)]),
            "hf_keyframe_get_status_count": (ctypes.c_int, [p, ctypes.c_int, ctypes.POINTER(ctypes.c_uint32)]),
            "hf_keyframe_get_n_keys": (ctypes.c_int, [p, p]),
        })
        for name, (restype, argtypes) in sig.items():
            fn = getattr(self.lib, name)
            fn.restype, fn.argtypes = restype, argtypes

    def get(self, name: str, state, ctype=ctypes.c_float):
        """A getter's value: HfStatus hf_<module>_get_<thing>(state, &out); NaN (or 0) if it refused."""
        out = ctype(math.nan) if ctype is ctypes.c_float else ctype(0)
        getattr(self.lib, name)(state, ctypes.byref(out))
        return out.value

    def counts(self, module: str, state, n_used, n_inl, peaks, ratios) -> int:
        """hf_<module>_get_counts; the per-window entries written (the keyframe tracker's n_entries)."""
        n = ctypes.c_int(0)
        extra = (ctypes.byref(n),) if module == "keyframe" else ()
        getattr(self.lib, f"hf_{module}_get_counts")(state, ctypes.byref(n_used), ctypes.byref(n_inl), peaks.ctypes.data,
                                                      ratios.ctypes.data, *extra)
        return n.value

    def default_settings(self) -> Settings:
        out = Settings()
        ctypes.pointer(out)[0] = Settings.in_dll(self.lib, "hf_visual_default_settings")
        return out


_LIBRARY: VisualLibrary | None = None


def library() -> VisualLibrary:
    global _LIBRARY
    if _LIBRARY is None:
        _LIBRARY = VisualLibrary()
    return _LIBRARY


class CVisualYaw:
    """The C visual yaw with pyref VisualYaw's calls: ``process(image, fallback_yaw=None, ...)`` returns a
    ``YawMeasurement`` (``up_body`` and ``attitude`` are accepted and unused in paper mode). Settings in mode
    "improved" give a CKeyframeYaw (the C keyframe tracker, a subclass)."""

    def __new__(cls, camera=None, settings=None, *args, **kwargs):
        if cls is CVisualYaw and settings is not None and settings.mode == "improved":
            return super().__new__(CKeyframeYaw)
        return super().__new__(cls)

    def __init__(self, camera, settings=None, initial_yaw: float = 0.0, lib: VisualLibrary | None = None,
                 cache_spectra: bool = True):
        from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings  # the shared settings type

        self.c = lib or library()
        self.camera = camera
        self.settings = (settings or VisualYawSettings()).validate()
        self._s, self._cam = c_settings(self.settings, cache_spectra), c_camera(camera)
        self.buffer_bytes = int(self.c.lib.hf_visual_buffer_bytes(ctypes.byref(self._s), ctypes.byref(self._cam)))
        if self.buffer_bytes == 0:
            raise ValueError("the C visual yaw rejected the settings or the camera")
        self._state = ctypes.create_string_buffer(int(self.c.lib.hf_visual_sizeof()))
        self._buffer = ctypes.create_string_buffer(self.buffer_bytes)
        st = self.c.lib.hf_visual_setup(self._state, ctypes.byref(self._s), ctypes.byref(self._cam), self._buffer,
                                        self.buffer_bytes, float(initial_yaw))
        if st != 0:
            raise ValueError(f"hf_visual_setup failed (status {st})")
        self.n_patches = int(self.settings.grid[0]) * int(self.settings.grid[1])
        self.counts = {r: 0 for r in PYREF_REASONS}

    @property
    def yaw(self) -> float:
        return float(self.c.get("hf_visual_get_yaw", self._state))

    def process_raw(self, frame: np.ndarray, fallback_yaw: float | None = None) -> int:
        """hf_visual_process on a 2-D uint8 array (any row stride); the status."""
        a = np.asarray(frame)
        if a.dtype != np.uint8 or a.ndim != 2 or a.strides[1] != 1:
            raise ValueError("the C visual yaw takes 2-D uint8 grey frames with contiguous rows")
        fb = math.nan if fallback_yaw is None else float(fallback_yaw)
        return int(self.c.lib.hf_visual_process(self._state, a.ctypes.data, a.shape[1], a.shape[0], a.strides[0], fb))

    def process(self, image, fallback_yaw: float | None = None, up_body=None, attitude=None):
        from hoverfuse.pyref.vision.visual_yaw import YawMeasurement

        if image is None:
            self.counts["no_image"] += 1
            return YawMeasurement(valid=False, yaw=math.nan, delta=math.nan, reason="no_image")
        st = self.process_raw(np.ascontiguousarray(image), fallback_yaw)
        if st == ERR_ARG:
            raise ValueError(f"hf_visual_process rejected the frame (status {st})")
        reason = REASONS[st]
        self.counts[reason] += 1
        n_used, n_inl = ctypes.c_int(), ctypes.c_int()
        peaks, ratios = np.zeros(self.n_patches, np.float32), np.zeros(self.n_patches, np.float32)
        self.c.counts("visual", self._state, n_used, n_inl, peaks, ratios)
        ok = st == 0
        return YawMeasurement(valid=ok, yaw=self.yaw if ok else math.nan,
                              delta=float(self.c.get("hf_visual_get_delta", self._state)) if ok else math.nan,
                              reason=reason, n_patches_used=n_used.value, n_inliers=n_inl.value,
                              peaks=peaks.astype(float) if st > 1 else np.zeros(0),
                              peak_ratios=ratios.astype(float) if st > 1 else np.zeros(0))

    def reset(self, yaw: float | None = None) -> None:
        self.c.lib.hf_visual_reset(self._state, math.nan if yaw is None else float(yaw))


class CKeyframeYaw(CVisualYaw):
    """The C keyframe tracker (mode "improved") with pyref VisualYaw's calls; ``attitude`` (the filter's
    body-to-world quaternion, scalar first) levels and predicts, else ``up_body``, else level.
    ``cache_spectra=False`` keeps the key windows' pixels instead of their spectra (same bits, less RAM)."""

    def __init__(self, camera, settings=None, initial_yaw: float = 0.0, lib: VisualLibrary | None = None,
                 cache_spectra: bool = True):
        from hoverfuse.pyref.vision.visual_yaw import VisualYawSettings

        self.c = lib or library()
        self.camera = camera
        self.settings = (settings or VisualYawSettings(mode="improved")).validate()
        self._s, self._cam = c_keyframe_settings(self.settings, cache_spectra), c_camera(camera)
        self.buffer_bytes = int(self.c.lib.hf_keyframe_buffer_bytes(ctypes.byref(self._s), ctypes.byref(self._cam)))
        if self.buffer_bytes == 0:
            raise ValueError("the C keyframe tracker rejected the settings or the camera")
        self._state = ctypes.create_string_buffer(int(self.c.lib.hf_keyframe_sizeof()))
        self._buffer = ctypes.create_string_buffer(self.buffer_bytes)
        st = self.c.lib.hf_keyframe_setup(self._state, ctypes.byref(self._s), ctypes.byref(self._cam), self._buffer,
                                          self.buffer_bytes, float(initial_yaw))
        if st != 0:
            raise ValueError(f"hf_keyframe_setup failed (status {st})")
        self.n_patches = int(self.settings.grid[0]) * int(self.settings.grid[1])
        self.counts = {r: 0 for r in PYREF_REASONS}

    @property
    def yaw(self) -> float:
        return float(self.c.get("hf_keyframe_get_yaw", self._state))

    def process_raw(self, frame: np.ndarray, fallback_yaw: float | None = None, up_body=None, attitude=None) -> int:
        """hf_keyframe_process on a 2-D uint8 array (any row stride); the status."""
        a = np.asarray(frame)
        if a.dtype != np.uint8 or a.ndim != 2 or a.strides[1] != 1:
            raise ValueError("the C visual yaw takes 2-D uint8 grey frames with contiguous rows")
        q = None if attitude is None else np.ascontiguousarray(attitude, dtype=np.float32).reshape(4)
        up = None if up_body is None or q is not None else np.ascontiguousarray(up_body, dtype=np.float32).reshape(3)
        fb = math.nan if fallback_yaw is None else float(fallback_yaw)
        return int(self.c.lib.hf_keyframe_process(self._state, a.ctypes.data, a.shape[1], a.shape[0], a.strides[0],
                                                  None if q is None else q.ctypes.data,
                                                  None if up is None else up.ctypes.data, fb))

    def process(self, image, fallback_yaw: float | None = None, up_body=None, attitude=None):
        from hoverfuse.pyref.vision.visual_yaw import YawMeasurement

        if image is None:
            self.counts["no_image"] += 1
            return YawMeasurement(valid=False, yaw=math.nan, delta=math.nan, reason="no_image")
        st = self.process_raw(np.ascontiguousarray(image), fallback_yaw, up_body, attitude)
        if st == ERR_ARG:
            raise ValueError(f"hf_keyframe_process rejected the frame or the attitude (status {st})")
        reason = REASONS[st]
        self.counts[reason] += 1
        n_used, n_inl = ctypes.c_int(), ctypes.c_int()
        peaks = np.zeros(HF_KEYFRAME_MAX_WINDOWS, np.float32)
        ratios = np.zeros(HF_KEYFRAME_MAX_WINDOWS, np.float32)
        n = self.c.counts("keyframe", self._state, n_used, n_inl, peaks, ratios)
        ok = st == 0
        m = YawMeasurement(valid=ok, yaw=self.yaw if ok else math.nan,
                           delta=float(self.c.get("hf_keyframe_get_delta", self._state)) if ok else math.nan,
                           reason=reason, n_patches_used=n_used.value, n_inliers=n_inl.value,
                           peaks=peaks[:n].astype(float), peak_ratios=ratios[:n].astype(float))
        if ok:
            m.sigma = float(self.c.get("hf_keyframe_get_sigma", self._state))
            m.keyframe_switched = bool(self.c.get("hf_keyframe_get_switched", self._state, ctypes.c_int))
        return m

    def reset(self, yaw: float | None = None) -> None:
        self.c.lib.hf_keyframe_reset(self._state, math.nan if yaw is None else float(yaw))


HF_KEYFRAME_MAX_WINDOWS = 16


def write_arm_inputs(folder: Path, camera, settings, frames, fallback_yaw: float = math.nan,
                     cache_spectra: bool = True) -> int:
    """hf_visual_inputs.h and hf_visual_frames.raw for m4f/visual_main.c (``make arm-visual ARM_INPUTS=folder``);
    returns the buffer bytes the program reserves."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    s, cam = c_settings(settings, cache_spectra), c_camera(camera)
    need = int(library().lib.hf_visual_buffer_bytes(ctypes.byref(s), ctypes.byref(cam)))
    if need == 0:
        raise ValueError("the C visual yaw rejected the settings or the camera")
    data = np.ascontiguousarray(np.stack([np.asarray(f, dtype=np.uint8) for f in frames]))
    (folder / "hf_visual_frames.raw").write_bytes(data.tobytes())
    fl = lambda x: f"{float(np.float32(x)).hex()}f" if math.isfinite(x) else "NAN"  # noqa: E731 (exact)
    fields = []
    for name, typ in SETTINGS_FIELDS:
        val = getattr(s, name)
        fields.append(str(int(val)) if typ is ctypes.c_int else fl(val))
    (folder / "hf_visual_inputs.h").write_text(
        "/* generated by hoverfuse.firmware_c.visual_binding.write_arm_inputs */\n#include <math.h>\n"
        f"#define HF_VIS_N {len(frames)}\n#define HF_VIS_W {cam.width}\n#define HF_VIS_H {cam.height}\n"
        f"#define HF_VIS_BUFFER {need}u\n#define HF_VIS_FALLBACK {fl(fallback_yaw)}\n"
        f"#define hf_vis_camera {{{cam.width}, {cam.height}, {fl(cam.fu)}, {fl(cam.fv)}, {fl(cam.cu)}, {fl(cam.cv)}, "
        f"{cam.model}, {{{', '.join(fl(x) for x in cam.dist)}}}, {{{', '.join(fl(x) for x in cam.R_BS)}}}}}\n"
        f"#define hf_vis_settings {{{', '.join(fields)}}}\n")
    return need


def host_lines(camera, settings, frames, fallback_yaw: float = math.nan, cache_spectra: bool = True,
               lib: VisualLibrary | None = None) -> list[str]:
    """What m4f/visual_main.c prints, computed by the host float build (for the bit-exactness check); lib:
    another build of it (default: build())."""
    vy = CVisualYaw(camera, settings, cache_spectra=cache_spectra, lib=lib)
    hexf = lambda x: f"{int(np.float32(x).view(np.uint32)):08x}"  # noqa: E731
    out = []
    for f in frames:
        st = vy.process_raw(np.ascontiguousarray(f, dtype=np.uint8), fallback_yaw)
        n_used, n_inl = ctypes.c_int(), ctypes.c_int()
        peaks, ratios = np.zeros(vy.n_patches, np.float32), np.zeros(vy.n_patches, np.float32)
        vy.c.counts("visual", vy._state, n_used, n_inl, peaks, ratios)
        get = lambda name: hexf(vy.c.get(name, vy._state))  # noqa: E731
        words = [f"{st:08x}", get("hf_visual_get_yaw"), get("hf_visual_get_delta"),
                 f"{n_used.value * 256 + n_inl.value:08x}"]
        for p, r in zip(peaks, ratios):
            words += [hexf(p), hexf(r)]
        out.append(" ".join(words))
    return out


def write_keyframe_arm_inputs(folder: Path, camera, settings, frames, attitudes, cache_spectra: bool = True) -> int:
    """hf_keyframe_inputs.h and hf_keyframe_frames.raw for m4f/keyframe_main.c (``make arm-keyframe
    ARM_INPUTS=folder``): mode "improved" settings, one attitude (w, x, y, z) per frame; returns the buffer
    bytes the program reserves."""
    folder = Path(folder)
    folder.mkdir(parents=True, exist_ok=True)
    s, cam = c_keyframe_settings(settings, cache_spectra), c_camera(camera)
    need = int(library().lib.hf_keyframe_buffer_bytes(ctypes.byref(s), ctypes.byref(cam)))
    if need == 0:
        raise ValueError("the C keyframe tracker rejected the settings or the camera")
    data = np.ascontiguousarray(np.stack([np.asarray(f, dtype=np.uint8) for f in frames]))
    (folder / "hf_keyframe_frames.raw").write_bytes(data.tobytes())
    fl = lambda x: f"{float(np.float32(x)).hex()}f" if math.isfinite(x) else "NAN"  # noqa: E731 (exact)
    fields = [str(int(getattr(s, n))) if t is ctypes.c_int else fl(getattr(s, n)) for n, t in KEYFRAME_FIELDS]
    att = ", ".join("{" + ", ".join(fl(x) for x in np.asarray(q, dtype=np.float32)) + "}" for q in attitudes)
    (folder / "hf_keyframe_inputs.h").write_text(
        "/* generated by hoverfuse.firmware_c.visual_binding.write_keyframe_arm_inputs */\n#include <math.h>\n"
        f"#define HF_KF_N {len(frames)}\n#define HF_KF_W {cam.width}\n#define HF_KF_H {cam.height}\n"
        f"#define HF_KF_BUFFER {need}u\n"
        f"#define hf_kf_camera {{{cam.width}, {cam.height}, {fl(cam.fu)}, {fl(cam.fv)}, {fl(cam.cu)}, {fl(cam.cv)}, "
        f"{cam.model}, {{{', '.join(fl(x) for x in cam.dist)}}}, {{{', '.join(fl(x) for x in cam.R_BS)}}}}}\n"
        f"#define hf_kf_settings {{{', '.join(fields)}}}\n#define hf_kf_attitudes {{{att}}}\n")
    return need


def keyframe_host_lines(camera, settings, frames, attitudes, cache_spectra: bool = True) -> list[str]:
    """What m4f/keyframe_main.c prints, computed by the host float build (for the bit-exactness check)."""
    vy = CVisualYaw(camera, settings, cache_spectra=cache_spectra)
    hexf = lambda x: f"{int(np.float32(x).view(np.uint32)):08x}"  # noqa: E731
    out = []
    for f, q in zip(frames, attitudes):
        st = vy.process_raw(np.ascontiguousarray(f, dtype=np.uint8), None, None, q)
        n_used, n_inl = ctypes.c_int(), ctypes.c_int()
        peaks, ratios = np.zeros(HF_KEYFRAME_MAX_WINDOWS, np.float32), np.zeros(HF_KEYFRAME_MAX_WINDOWS, np.float32)
        n = vy.c.counts("keyframe", vy._state, n_used, n_inl, peaks, ratios)
        get = lambda name: hexf(vy.c.get(name, vy._state))  # noqa: E731
        switched = vy.c.get("hf_keyframe_get_switched", vy._state, ctypes.c_int)
        words = [f"{st:08x}", get("hf_keyframe_get_yaw"), get("hf_keyframe_get_delta"), get("hf_keyframe_get_sigma"),
                 f"{n_used.value * 256 + n_inl.value + 65536 * switched:08x}"]
        for p, r in zip(peaks[:n], ratios[:n]):
            words += [hexf(p), hexf(r)]
        out.append(" ".join(words))
    return out
