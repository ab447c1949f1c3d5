"""docs/firmware.md's delayed-heading loop, compiled as written with the strict flags and run: a bias-aware
filter turning at 1 rad/s with a 0.02 rad/s gyro bias, a heading of the true yaw every 50 ms that becomes
ready 120 ms after its capture. The documented loop (compensated) ends near the truth; the same late headings
fused as they come (naive) leave the yaw behind by a large part of the turn made during the latency."""
import re
import subprocess

import pytest

from hoverfuse.firmware_c import manifest
from support.tools import require_tools

STRICT = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Wshadow", "-Wundef",
          "-Wmissing-prototypes", "-Werror", "-ffp-contract=off"]
DOC = manifest.HERE.parent / "docs" / "firmware.md"

MAIN = r"""
#include <stdio.h>
static hf_real wrapped(hf_real x) { while (x > 3.14159265f) x -= 6.28318531f; while (x <= -3.14159265f) x += 6.28318531f; return x; }
int main(void)
{
    HfBiasSettings s = hf_bias_default_settings;
    static HfBias naive;
    const hf_real acc[3] = {0.0f, 0.0f, 9.81f}, gyro[3] = {0.0f, 0.0f, 1.02f}, dt = 0.005f;
    hf_real rpy[3], pending_yaw[8], worst = 0.0f, worst_naive = 0.0f;
    uint32_t pending_t[8], k, n_pending = 0;
    s.model = HF_BIAS_MODEL_GYRO_BIAS;
    if (hf_bias_setup(&f, &s) != HF_OK || hf_bias_init(&f, acc, 0.0f) != HF_OK) return 1;
    if (hf_bias_setup(&naive, &s) != HF_OK || hf_bias_init(&naive, acc, 0.0f) != HF_OK) return 1;
    if (hf_heading_delay_setup(&h, s.gyro_noise_density) != HF_OK) return 1;
    for (k = 1; k <= 1200; ++k) {                      /* 6 s at 200 Hz; true yaw rate 1 rad/s */
        uint32_t t_us = 5000u * k;
        imu_sample(t_us, gyro, acc, dt);
        (void)hf_bias_predict(&naive, gyro, dt);
        (void)hf_bias_update_accel(&naive, acc);
        if (k % 10 == 0) {                              /* a frame at 20 Hz: true yaw at t */
            pending_t[n_pending % 8] = t_us;
            pending_yaw[n_pending % 8] = wrapped((hf_real)k * dt);
            ++n_pending;
        }
        if (k >= 24 + 10 && (k - 24) % 10 == 0) {      /* the frame of 120 ms ago is ready now */
            uint32_t i = (n_pending - 3u) % 8u;         /* frames at k-24 .. k: the third newest */
            heading_ready(pending_t[i], pending_yaw[i], 0.01f);
            (void)hf_bias_update_heading_sigma(&naive, pending_yaw[i], 0.01f);
        }
        if (k > 800) {                                 /* the last 2 s: after the bias is learnt */
            hf_real truth = wrapped((hf_real)k * dt), e;
            hf_bias_get_euler(&f, rpy);
            e = fabsf(wrapped(rpy[2] - truth));
            worst = e > worst ? e : worst;
            hf_bias_get_euler(&naive, rpy);
            e = fabsf(wrapped(rpy[2] - truth));
            worst_naive = e > worst_naive ? e : worst_naive;
        }
    }
    printf("%.6f %.6f\n", (double)worst, (double)worst_naive);
    return 0;
}
"""


def doc_loop() -> str:
    """The ```c block of docs/firmware.md's "Delayed headings" section."""
    section = DOC.read_text().split("## Delayed headings", 1)[1].split("\n## ", 1)[0]
    return re.search(r"```c\n(.*?)```", section, re.S).group(1)


def test_the_documented_loop_compiles_strictly_and_compensates(tmp_path):
    require_tools("gcc")
    src = tmp_path / "loop.c"
    src.write_text(doc_loop() + "#include <math.h>\n" + MAIN)
    exe = tmp_path / "loop"
    sources = sorted({str(s) for s in manifest.sources("bias")})
    result = subprocess.run(["gcc", *STRICT, *manifest.include_flags("bias"), str(src),
                             *sources, "-lm", "-o", str(exe)], capture_output=True, text=True)
    assert result.returncode == 0, result.stderr
    worst, worst_naive = map(float, subprocess.run([str(exe)], capture_output=True, text=True, check=True).stdout.split())
    # measured 0.00056 rad compensated (bound 9x that) and 0.120 naive (the whole 0.12 rad turned in 120 ms)
    assert worst < 0.005, worst
    assert worst_naive > 0.03 and worst_naive > 5 * worst, (worst, worst_naive)
