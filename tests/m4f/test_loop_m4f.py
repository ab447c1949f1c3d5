"""The whole loop on the Cortex-M4F (firmware_c/m4f/loop_main.c on QEMU mps2-an386): the bias filter at 200 Hz,
the paper-mode visual yaw at 10 Hz, every heading released LATENCY_TICKS ticks after its capture and fused at
its real age. Its per-tick state words equal the host replay's (the same sources and inputs, host float build)
bit for bit, and its instructions per second of data stay within a ceiling above the measured figure and
within 60 % of a 168 MHz M4F. Builds and the schedule: bench/m4f_loop.py.

Needs arm-none-eabi-gcc (with newlib), qemu-system-arm, make and gcc; without them these tests skip (fail in CI).
"""
import importlib.util
import math
import sys

import numpy as np

import pytest

from support.tools import ARM_TOOLS, REPO, require_tools

VISUAL_RATE = 10.0  # Hz: 20 Hz does not fit (docs/firmware.md, "The whole loop on the M4F")
DURATION = 1.0      # s of simulated data: 200 ticks, 10 frames


def _bench():
    spec = importlib.util.spec_from_file_location("bench_m4f_loop", REPO / "bench" / "m4f_loop.py")
    module = importlib.util.module_from_spec(spec)
    sys.modules[spec.name] = module  # its dataclass looks its module up
    spec.loader.exec_module(module)
    return module


loop = _bench()


@pytest.fixture(scope="module")
def built(tmp_path_factory):
    require_tools(*ARM_TOOLS, hint="apt: gcc-arm-none-eabi libnewlib-arm-none-eabi qemu-system-arm")
    from hoverfuse.pyref.sim.simulator import simulate
    work = tmp_path_factory.mktemp("m4f_loop")
    seq = simulate(work / "spin", duration=DURATION, seed=0, scenario="spin")
    schedule = loop.write_inputs(work / "inputs", seq, VISUAL_RATE)
    elf, host = loop.build(work, work / "inputs")
    return schedule, elf, host


def test_qemu_loop_equals_the_host_replay_bit_for_bit(built):
    """Every IMU tick's words (quaternion, gyro bias, filter, heading and visual words) on QEMU and on the host."""
    schedule, elf, host = built
    emulated, native = loop.run_qemu(elf), loop.run_host(host)
    assert len(native) == schedule.n_ticks == int(DURATION * loop.IMU_RATE)
    for k, (a, h) in enumerate(zip(emulated, native)):
        assert a == h, f"tick {k}: Cortex-M4F and host differ\narm:  {a}\nhost: {h}"
    assert len(emulated) == len(native)
    words = [line.split() for line in native]
    frames = [k for k, w in enumerate(words) if w[10] != "ffffffff"]
    assert frames == schedule.frame_ticks and len(frames) == DURATION * VISUAL_RATE
    valid = [k for k in frames if w_int(words[k][10]) == 0]          # HF_VISUAL_OK
    assert w_int(words[frames[0]][10]) == 1 and len(valid) == len(frames) - 1  # first frame, then all valid
    released = {k: w_int(w[9]) for k, w in enumerate(words) if w[9] != "ffffffff"}
    # each valid frame's heading is released LATENCY_TICKS later, found at that age and fused (status 0)
    expect = {k + loop.LATENCY_TICKS: loop.LATENCY_TICKS << 8 for k in valid if k + loop.LATENCY_TICKS < len(words)}
    assert released == expect and len(expect) >= len(valid) - 1
    gap = max(abs(yaw_of(words[k]) - word_float(words[k][11])) for k in valid)
    print(f"filter yaw - visual yaw at the exposures: at most {gap:.4f} rad")
    # the fused filter follows the visual yaw it was given: measured 0.0012 rad on this second (both start
    # together at the first frame), the bound about 8x that. Fusing the released headings as if current
    # (age 0 given to the compensation) measured 0.0207 rad: the bound tells the two apart.
    assert gap <= 0.01, gap


def w_int(word: str) -> int:
    return int(word, 16)


def word_float(word: str) -> float:
    return float(np.uint32(int(word, 16)).view(np.float32))


def yaw_of(words) -> float:
    """The Z-Y-X yaw of a line's quaternion words (w x y z)."""
    w, x, y, z = (word_float(s) for s in words[1:5])
    return math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))


def test_instructions_per_second_within_the_budget(built):
    """QEMU instruction counts (deterministic) of the filter task per tick and hf_visual_process per frame."""
    schedule, elf, _ = built
    filt, vis = loop.costs(elf, schedule)
    per_second = (sum(filt) + sum(vis)) / DURATION
    print(f"M4F: filter tick max {max(filt)}, frame max {max(vis)}, {per_second / 1e6:.2f} M instructions/s")
    # the schedule's latency assumes these per-call ceilings (bench/m4f_loop.py LATENCY_TICKS); measured
    # (arm-none-eabi-gcc 12.2.1): tick max 3,018 (a heading fused), frame max 7.53 M; the ceilings
    # 9 % and 2 % above
    assert max(filt) <= loop.FILTER_TICK_MAX and max(vis[1:]) <= loop.VISUAL_FRAME_MAX, (max(filt), max(vis))
    assert min(vis[1:]) > 6_000_000  # the frames were processed, second pass included
    # measured 66.9 M/s for this second (10 frames, the first setting the reference); the ceiling 3 % above.
    # It stays below 60 % of 168 MHz (100.8 M/s); at 20 Hz the frames alone would be ~140 M/s.
    assert per_second <= LOOP_PER_SECOND_MAX <= loop.BUDGET, per_second


LOOP_PER_SECOND_MAX = 69_000_000
