"""Texture-chosen key windows: pyref/vision/texture.py's select_windows against OpenCV step by step and
against the former cv2-based selection, and the C (firmware_c/visual/hf_texture.c) choosing exactly pyref's windows
on simulated frames, random images, exact ties and near-ties, and small images where the borders reflect.
"""
import ctypes
import math
import shutil
import subprocess

import cv2
import numpy as np
import pytest

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.measure import qemu_marks
from hoverfuse.firmware_c.prims_binding import HERE, library, texture_select
from hoverfuse.pyref.datasets import asl
from hoverfuse.pyref.sim.simulator import simulate
from hoverfuse.pyref.vision.texture import box_sums_at, candidates, half_sums, scores, select_windows, sobel
from support.sanitized import run_sanitized
from support.tools import copy_firmware

VISUAL = HERE / "visual"

SETTINGS = dict(P=64, n_windows=9, min_score=4.0, rel_score=0.1)  # KeyframeSettings' defaults


def cv2_selection(img, P=64, n_windows=9, min_score=4.0, rel_score=0.1):
    """The selection as keyframe.py made it with OpenCV (the independent computation)."""
    H, W = img.shape
    small = cv2.resize(img, (W // 2, H // 2), interpolation=cv2.INTER_AREA)
    gx = cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3, scale=0.125)
    gy = cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3, scale=0.125)
    a, b, c = (cv2.boxFilter(m, -1, (P // 2, P // 2)) for m in (gx * gx, gx * gy, gy * gy))
    score = 0.5 * (a + c) - np.sqrt(0.25 * (a - c) ** 2 + b * b)
    margin = P // 4
    cand = np.array([(x, y) for y in np.arange(margin, H - P - margin + 1, P // 2)
                     for x in np.arange(margin, W - P - margin + 1, P // 2)])
    sc = score[np.clip((cand[:, 1] + P // 2) // 2, 0, H // 2 - 1), np.clip((cand[:, 0] + P // 2) // 2, 0, W // 2 - 1)]
    order = np.argsort(-sc)
    order = order[sc[order] >= max(min_score, rel_score * sc.max())]
    chosen, spacing = [], 0.4 * math.hypot(W, H) / math.sqrt(n_windows)
    while len(chosen) < n_windows and spacing >= P / 2:
        for i in order:
            if len(chosen) < n_windows and i not in chosen and all(
                    np.hypot(*(cand[i] - cand[j])) >= spacing for j in chosen):
                chosen.append(int(i))
        spacing *= 0.7
    return cand[chosen].reshape(-1, 2)


@pytest.fixture(scope="module")
def frames(tmp_path_factory):
    out = {}
    for k, scenario in enumerate(["hover", "fast-yaw", "low-texture", "spin"]):
        seq = simulate(tmp_path_factory.mktemp(scenario) / "seq", duration=0.3, seed=20 + k, scenario=scenario)
        cam = asl.read_camera(seq / "mav0" / "cam0")
        out[scenario] = [asl.load_frame(cam, i) for i in range(len(cam.files))]
    return out


def test_steps_equal_opencv():
    rng = np.random.default_rng(1)
    img = rng.integers(0, 256, (60, 84)).astype(np.float32)
    small = cv2.resize(img, (42, 30), interpolation=cv2.INTER_AREA)
    q = half_sums(img)
    assert np.array_equal(q / 4, small)
    gx, gy = sobel(q)
    assert np.array_equal(gx / 32, cv2.Sobel(small, cv2.CV_32F, 1, 0, ksize=3, scale=0.125))
    assert np.array_equal(gy / 32, cv2.Sobel(small, cv2.CV_32F, 0, 1, ksize=3, scale=0.125))
    m = rng.integers(0, 1000, (30, 42)).astype(np.float64)
    r, c = (a.ravel() for a in np.mgrid[0:30, 0:42])
    for k in (2, 7, 16, 32, 50):  # even and odd, and wider than the array (repeated reflection)
        ours = box_sums_at(m, k, r, c).reshape(30, 42) / (k * k)
        assert np.allclose(ours, cv2.boxFilter(m, -1, (k, k)), rtol=1e-12, atol=0), k


@pytest.mark.parametrize("scenario", ["hover", "low-texture"])
def test_pyref_equals_the_former_opencv_selection(frames, scenario):
    for f in frames[scenario]:
        img = np.asarray(f, dtype=np.float32)
        expected = cv2_selection(img)
        assert len(expected) >= 3
        assert np.array_equal(select_windows(img, **SETTINGS), expected)


@pytest.mark.parametrize("scenario", ["hover", "fast-yaw", "low-texture", "spin"])
def test_c_equals_pyref_on_simulated_frames(frames, scenario):
    for f in frames[scenario]:
        ref = select_windows(np.asarray(f, np.float32), **SETTINGS)
        assert len(ref) == 9 or scenario == "low-texture"
        assert np.array_equal(texture_select(f, **SETTINGS), ref)


@pytest.mark.parametrize("P,shape", [(32, (480, 752)), (64, (480, 752)), (128, (480, 752)), (36, (480, 752)),
                                     (32, (200, 1400))])
def test_c_equals_pyref_on_random_images(P, shape):
    """P % 8 == 0 takes the C's shared-tile path; P = 36 and a row of 85 candidates (more tiles than
    HF_TEXTURE_MAX_TILE_COLS) take the direct one: both are pyref's integers, so pyref's choice."""
    rng = np.random.default_rng(P)
    img = cv2.GaussianBlur(rng.integers(0, 256, shape).astype(np.float32), (0, 0), 1.5)
    img = np.clip(np.round(img * rng.uniform(0.2, 3.0, (shape[0], 1))), 0, 255).astype(np.uint8)
    for n_windows in (1, 9, 16):
        ref = select_windows(img, P, n_windows, 1.0, 0.05)
        assert len(ref) == n_windows
        assert np.array_equal(texture_select(img, P, n_windows, 1.0, 0.05), ref)


def test_exact_ties_go_by_candidate_index_and_near_ties_agree():
    """A texture with the candidate step as its period gives every candidate the same tensor (an exact tie:
    the first window is candidate 0); one grey level more in one box breaks the tie by a hair."""
    rng = np.random.default_rng(5)
    tile = rng.integers(0, 256, (32, 32), dtype=np.uint8)
    img = np.tile(tile, (15, 24))[:480, :752].copy()
    sc = scores(img, 64, candidates(752, 480, 64))
    assert np.all(sc == sc[0])
    ref = select_windows(img, **SETTINGS)
    assert tuple(ref[0]) == (16, 16)
    assert np.array_equal(texture_select(img, **SETTINGS), ref)
    for x, y in [(300, 200), (301, 201), (530, 330)]:
        near = img.copy()
        near[y, x] = near[y, x] + 1 if near[y, x] < 255 else 254
        sc2 = scores(near, 64, candidates(752, 480, 64))
        assert 0 < np.abs(sc2 - sc).max() < 1e-3 * sc[0]
        assert np.array_equal(texture_select(near, **SETTINGS), select_windows(near, **SETTINGS))


@pytest.mark.parametrize("shape,P,n", [((21, 23), 4, 16), ((40, 33), 5, 16), ((37, 61), 7, 16), ((90, 101), 8, 16),
                                     ((12, 10), 4, 3)])
def test_c_equals_pyref_on_small_odd_images_where_borders_reflect(shape, P, n):
    """P < 8 puts the Sobel of the first box column on the image border (reflect-101); odd sizes drop a
    column or row; a strided view must read the same pixels."""
    rng = np.random.default_rng(shape[0] * 100 + P)
    for _ in range(5):
        img = rng.integers(0, 256, shape, dtype=np.uint8)
        ref = select_windows(img, P, n, 0.0, 0.0)
        assert len(ref) > 0
        assert np.array_equal(texture_select(img, P, n, 0.0, 0.0), ref)
        assert np.array_equal(texture_select(np.pad(img, ((0, 0), (0, 3)))[:, :shape[1]], P, n, 0.0, 0.0), ref)


def test_flat_images_and_no_candidates_choose_nothing():
    flat = np.full((480, 752), 90, np.uint8)
    assert len(select_windows(flat, **SETTINGS)) == 0 and len(texture_select(flat, **SETTINGS)) == 0
    tiny = np.zeros((50, 50), np.uint8)
    assert len(select_windows(tiny, **SETTINGS)) == 0 and len(texture_select(tiny, **SETTINGS)) == 0
    assert len(texture_select(np.zeros((480, 752), np.uint8), 64, 0, 0.0, 0.0)) == 0


def test_hostile_arguments_return_an_error_and_leave_origins_untouched():
    lib = library()
    img = np.zeros((100, 100), np.uint8)
    origins = np.full((16, 2), 7, np.intc)
    vp = lambda a: a.ctypes.data_as(ctypes.c_void_p)  # noqa: E731
    f = ctypes.c_float
    good = [vp(img), 100, 100, 100, 64, 9, f(4.0), f(0.1), vp(origins)]
    bad = {0: None, 1: 0, 2: -5, 3: 99, 4: 3, 5: 17, 6: f(math.nan), 7: f(math.inf), 8: None}
    for i, value in bad.items():
        args = list(good)
        args[i] = value
        assert lib.hf_texture_select(*args) == -1, i
    assert lib.hf_texture_select(*(good[:4] + [129] + good[5:])) == -1
    big = np.zeros((480, 752), np.uint8)  # P = 4 on a full frame: far more than HF_TEXTURE_MAX_CANDIDATES
    assert lib.hf_texture_select(vp(big), 752, 480, 752, 4, 9, f(0.0), f(0.0), vp(origins)) == -1
    assert np.all(origins == 7)


SANITIZER_DRIVER = r"""
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "hf_texture.h"
int main(void) {
    static const int sizes[][2] = {{752, 480}, {101, 90}, {23, 21}, {12, 10}, {5, 5}, {1, 1}, {130, 7}};
    static const int ps[] = {4, 5, 7, 8, 32, 64, 128};
    int s, p, n, total = 0;
    unsigned seed = 12345u;
    for (s = 0; s < 7; ++s) {
        const int w = sizes[s][0], h = sizes[s][1], stride = w + 3;
        unsigned char *img = malloc((size_t)(stride * h));  /* exact size: ASan sees any overread */
        int origins[16][2], k;
        for (k = 0; k < stride * h; ++k) { seed = seed * 1103515245u + 12345u; img[k] = (unsigned char)(seed >> 16); }
        for (p = 0; p < 7; ++p) {
            for (n = 0; n <= 16; n += 4) {
                const int got = hf_texture_select(img, w, h, stride, ps[p], n, 0.0f, 0.0f, origins);
                for (k = 0; k < got; ++k) {
                    if (origins[k][0] < 0 || origins[k][1] < 0 || origins[k][0] + ps[p] > w || origins[k][1] + ps[p] > h) {
                        printf("BAD %d %d %d\n", w, ps[p], k); return 1;
                    }
                }
                total += got;
            }
        }
        free(img);
    }
    printf("%d\n", total);
    return 0;
}
"""


def test_sanitizers_clean_over_sizes_patches_and_counts(tmp_path):
    (tmp_path / "drv.c").write_text(SANITIZER_DRIVER)
    out = run_sanitized([tmp_path / "drv.c", VISUAL / "hf_texture.c"], tmp_path / "drv", manifest.include_flags("visual"),
                        timeout=120)
    assert int(out) > 0


M4F_DRIVER = r"""
/* hf_texture_select and hf_warp_cubic on one 752 x 480 frame (xorshift noise, 3x3 box blurred) at P = 64
 * and 32: prints the windows and a hash of the bits of each window warped under a 0.1 rad rotation;
 * hf_bench_mark() frames every call. The same text on the host and on the M4F. */
#include <stdint.h>
#include <string.h>
#include "hf_texture.h"
#include "hf_warp.h"
#ifdef __arm__
#include "semihost.h"
#define SAY(text) sh_write0(text)
#else
#include <stdio.h>
#define SAY(text) fputs(text, stdout)
static void sh_hex32(char **c, uint32_t v) { int i; for (i = 7; i >= 0; --i) *(*c)++ = "0123456789abcdef"[(v >> (4 * i)) & 0xFu]; }
#endif
#define W 752
#define H 480
__attribute__((noinline)) void hf_bench_mark(void) { __asm__ volatile("" ::: "memory"); }
static uint8_t noise[H][W], img[H][W];
static float out[64 * 64];
static void make_frame(void) {
    uint32_t s = 2463534242u;
    int x, y, i, j;
    for (y = 0; y < H; ++y) for (x = 0; x < W; ++x) { s ^= s << 13; s ^= s >> 17; s ^= s << 5; noise[y][x] = (uint8_t)(s >> 24); }
    for (y = 0; y < H; ++y) for (x = 0; x < W; ++x) {
        int sum = 0;
        for (i = -1; i <= 1; ++i) for (j = -1; j <= 1; ++j) {
            const int yy = y + i < 0 ? 0 : (y + i >= H ? H - 1 : y + i), xx = x + j < 0 ? 0 : (x + j >= W ? W - 1 : x + j);
            sum += noise[yy][xx];
        }
        img[y][x] = (uint8_t)(sum / 9);
    }
}
static void run(int P) {
    int origins[16][2], n, k, i;
    char line[256], *c = line;
    hf_bench_mark();
    n = hf_texture_select(&img[0][0], W, H, W, P, 9, 4.0f, 0.1f, origins);
    hf_bench_mark();
    sh_hex32(&c, (uint32_t)n);
    for (k = 0; k < n; ++k) { *c++ = ' '; sh_hex32(&c, (uint32_t)(origins[k][0] * 65536 + origins[k][1])); }
    *c++ = '\n'; *c = 0;
    SAY(line);
    for (k = 0; k < n; ++k) {
        const float cs = 0.995004165f, sn = 0.0998334166f, h = 0.5f * (float)(P - 1);
        const float cx = (float)origins[k][0] + h + 0.3f, cy = (float)origins[k][1] + h - 0.7f;
        const float A[6] = {cs, -sn, cx - cs * h + sn * h, sn, cs, cy - sn * h - cs * h};
        uint32_t hash = 2166136261u, u;
        hf_bench_mark();
        (void)hf_warp_cubic(&img[0][0], W, H, W, A, P, out);
        hf_bench_mark();
        for (i = 0; i < P * P; ++i) { memcpy(&u, &out[i], sizeof u); hash = (hash ^ u) * 16777619u; }
        c = line; sh_hex32(&c, hash); *c++ = '\n'; *c = 0;
        SAY(line);
    }
}
int main(void) { make_frame(); run(64); run(32); return 0; }
"""
ARM_TOOLS = ("arm-none-eabi-gcc", "qemu-system-arm", "make")


@pytest.mark.skipif(any(shutil.which(t) is None for t in ARM_TOOLS), reason="no ARM toolchain or QEMU")
def test_m4f_equals_host_bit_for_bit_within_instruction_budgets(tmp_path):
    """The Makefile's Cortex-M4F library (-Os) under QEMU mps2-an386 prints the host float build's windows
    and warped bits; deterministic instruction counts (measured: select 5.84 M at P = 64, 8.43 M at
    P = 32; warp 571 k per 64^2 window, 143 k per 32^2) stay within budgets ~10 % above."""
    work = tmp_path / "firmware_c"
    copy_firmware(work)
    r = subprocess.run(["make", "-C", str(work), "build/arm/libhoverfuse.a"], capture_output=True, text=True)
    assert r.returncode == 0, r.stderr[-3000:]
    (tmp_path / "drv.c").write_text(M4F_DRIVER)
    elf, host = tmp_path / "drv.elf", tmp_path / "drv"
    cpu = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
    subprocess.run(["arm-none-eabi-gcc", "-std=c99", "-Os", "-ffp-contract=off", *cpu, *manifest.include_flags("visual", root=work),
                    f"-I{work / 'm4f'}", str(tmp_path / "drv.c"), str(work / "m4f" / "startup.c"), str(work / "build" / "arm" / "libhoverfuse.a"),
                    "-nostartfiles", "-T", str(work / "m4f" / "mps2_an386.ld"), "-Wl,--gc-sections",
                    "--specs=nosys.specs", "-lm", "-o", str(elf)], check=True, capture_output=True, text=True)
    subprocess.run(["gcc", "-std=c99", "-O2", "-ffp-contract=off", *manifest.include_flags("visual"),
                    str(tmp_path / "drv.c"), str(VISUAL / "hf_texture.c"), str(VISUAL / "hf_warp.c"), "-lm", "-o", str(host)],
                   check=True, capture_output=True, text=True)
    qemu = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native"]
    arm = subprocess.run([*qemu, "-kernel", str(elf)], capture_output=True, text=True, timeout=300)
    expected = subprocess.run([str(host)], capture_output=True, text=True, check=True).stdout
    assert arm.returncode == 0 and (arm.stdout + arm.stderr) == expected, (arm.stdout + arm.stderr, expected)
    lines = expected.splitlines()
    assert int(lines[0].split()[0], 16) == 9 and int(lines[10].split()[0], 16) == 9
    marks = qemu_marks(elf)
    d = [b - a for a, b in zip(marks[0::2], marks[1::2])]
    assert len(d) == 20
    select64, warp64, select32, warp32 = d[0], d[1:10], d[10], d[11:20]
    assert select64 <= 6_400_000 and select32 <= 9_300_000, (select64, select32)
    assert max(warp64) <= 630_000 and max(warp32) <= 160_000, (warp64, warp32)
