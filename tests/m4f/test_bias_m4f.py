"""The bias-aware filter on the Cortex-M4F: strict flags, no heap, no double math, an emulated run (QEMU
mps2-an386) bit-identical to the host float build, and its budgets (instructions per step, text, stack).

Needs arm-none-eabi-gcc (with newlib) and qemu-system-arm; without them these tests skip.

Instructions and stack come from firmware_c/measure.py; the text is the linked (--gc-sections) size of the
functions the filter's objects define, since one object holds both models.
"""
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest
from support.bias_sequences import hover_with_rest

from hoverfuse.firmware_c import manifest
from hoverfuse.firmware_c.bias_binding import HERE as FIRMWARE, SETTINGS_FIELDS, CBias, CBiasLibrary
from hoverfuse.firmware_c.measure import qemu_marks, worst_stack
from hoverfuse.pyref.reference.bias_ekf import BiasEkfSettings

REPO = FIRMWARE.parent
TOOLS = ("arm-none-eabi-gcc", "arm-none-eabi-nm", "arm-none-eabi-size", "arm-none-eabi-objdump", "qemu-system-arm")
missing = [t for t in TOOLS if shutil.which(t) is None]
pytestmark = pytest.mark.skipif(bool(missing), reason=f"missing {', '.join(missing)}")
CPU = ["-mcpu=cortex-m4", "-mthumb", "-mfpu=fpv4-sp-d16", "-mfloat-abi=hard"]
CFLAGS = ["-std=c99", "-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Werror",
          "-ffp-contract=off", *CPU, "-Os", "-fno-math-errno", "-ffunction-sections", "-fdata-sections",
          "-fstack-usage", "-fcallgraph-info=su"]
LDFLAGS = [*CPU, "-nostartfiles", "-T", str(FIRMWARE / "m4f" / "mps2_an386.ld"), "-Wl,--gc-sections",
           "--specs=nosys.specs"]
QEMU = ["qemu-system-arm", "-M", "mps2-an386", "-nographic", "-semihosting-config", "enable=on,target=native",
        "-kernel"]
HEAP = {"malloc", "free", "calloc", "realloc", "_malloc_r", "_free_r", "sbrk", "_sbrk"}
ALLOWED = {"memcpy", "memset", "sqrtf", "hf_trig_sincos", "hf_trig_atan2", "hf_trig_asin", "hf_trig_euler"}
UNITS = ("hf_bias", "hf_trig", "hf_bias_kernels")
# Budgets (M4F instructions per full 200 Hz step through hf_bias_run_batch with both gates: predict + accel
# update, heading every 10th, rest detection; linked text of runtime + trigonometry + kernels; worst stack
# from the library's entry points). The default model's targets (the gyro-bias model: a step <= 2,000
# instructions, text <= 12 KB, stack <= 512 B) are met: 1,366 measured in one call of 1,000 samples, 1,411
# in 1,000 calls of one sample (a flight controller's loop: its own loop and call included), 10,424 B of
# text with every call linked, 380 B of stack. The budgets are ceilings a little above the measured figures
# (the levelling window and the measured spreads added 216 instructions and 1.4 KB to the gyro-bias model;
# the older 1,200-instruction and 8 KB targets of this model are no longer met; learning b_a only where it
# is observable added ~250 instructions and 0.7 KB to the b_a model, 6 and 42 B to the other): steps 1,420
# (b_g) and 2,450 (b_a: 2,358; 2,403), the separate calls (hf_bias_predict + hf_bias_update_accel, heading
# every 10th, gates off; each call its own health test) 1,580 and 2,900 (1,567.0; 2,856.5), text 9,620 B (b_g
# built alone, -DHF_BIAS_WITH_ACCEL_BIAS=0: 9,600 B), 14,000 B (b_a alone: 13,964 B), 18,300 B (both:
# 18,254 B), every call linked (bias_api_main.c: save/restore, restart, the getters) 10,440 B and 14,760 B
# (10,424 B; 14,724 B). (The counts have a fraction: the batch call's own entry and exit over its 1,000
# samples.)
# Where they go: docs/bias_filter.md "Cost on the M4F".
# Measured with arm-none-eabi-gcc 12.2.1 (Debian 12's gcc-arm-none-eabi, what .ci/run installs): the text
# figures have 0-40 B of margin, so another compiler version can fail them without a regression.
BUDGET = {"step_g": 1420, "step_ga": 2450, "calls_g": 1580, "calls_ga": 2900, "text_g": 9620, "text_ga": 14000,
          "text_all": 18300, "text_g_api": 10440, "text_ga_api": 14760, "stack": 512}


def _run(cmd, **kw):
    result = subprocess.run(cmd, capture_output=True, text=True, **kw)
    assert result.returncode == 0, " ".join(map(str, cmd)) + "\n" + result.stdout + result.stderr
    return result


def _sources(unit):
    return next(p for p in manifest.sources("bias") if p.stem == unit)  # common/ and bias/ sources.mk


@pytest.fixture(scope="module")
def arm(tmp_path_factory):
    """Objects of the three builds: all models, the gyro-bias model alone (-DHF_BIAS_WITH_ACCEL_BIAS=0) and
    the accel-bias model alone (-DHF_BIAS_WITH_GYRO_BIAS=0)."""
    out = tmp_path_factory.mktemp("bias_arm")
    inc = [*manifest.include_flags("bias"), f"-I{FIRMWARE / 'm4f'}"]
    objs = {}
    for variant, defs in (("all", []), ("g", ["-DHF_BIAS_WITH_ACCEL_BIAS=0"]), ("ga", ["-DHF_BIAS_WITH_GYRO_BIAS=0"])):
        (out / variant).mkdir()
        for unit in UNITS:
            obj = out / variant / f"{unit}.o"
            res = _run(["arm-none-eabi-gcc", *CFLAGS, *inc, *defs, "-c", str(_sources(unit)), "-o", str(obj)],
                       cwd=out / variant)
            assert "warning" not in res.stderr.lower(), res.stderr
            objs[(variant, unit)] = obj
    return out, inc, objs


def _undefined(obj):
    out = _run(["arm-none-eabi-nm", "-u", str(obj)]).stdout
    return {line.split()[-1] for line in out.splitlines() if line.strip()}


def test_no_heap_no_double_no_globals(arm):
    _, _, objs = arm
    for (variant, unit), obj in objs.items():
        undefined = _undefined(obj)
        assert not undefined & HEAP, undefined
        allowed = ALLOWED | ({s for s in undefined if s.startswith("hfk_bias_")} if unit == "hf_bias" else set())
        assert undefined <= allowed, undefined - allowed
        assert ".f64" not in _run(["arm-none-eabi-objdump", "-d", str(obj)]).stdout
        line = _run(["arm-none-eabi-size", str(obj)]).stdout.splitlines()[1]
        _, data, bss = (int(x) for x in line.split()[:3])
        assert data == 0 and bss == 0, (obj, line)


def _link(arm, variant, main, name, extra_inc=()):
    out, inc, objs = arm
    elf = out / variant / name
    _run(["arm-none-eabi-gcc", *CFLAGS, *inc, *[f"-I{d}" for d in extra_inc], str(FIRMWARE / "m4f" / main),
          str(FIRMWARE / "m4f" / "startup.c"), *(str(objs[(variant, u)]) for u in UNITS), *LDFLAGS, "-lm",
          "-o", str(elf)], cwd=out / variant)
    return elf


# ------------------------------------------------------------------------------------- bit-exactness

def _bits(a):
    return np.ascontiguousarray(a, dtype=np.float32).view(np.uint32)


OP_BATCH, OP_CALLS, OP_RESTART, OP_SAVE, OP_RESTORE, OP_RESTORE_P0 = range(6)  # bias_check_main.c's


def _sequence(n, seed):
    """A hover with a still phase (rest), headings and hostile samples, and a column of operations
    (bias_check_main.c): one-sample batches, and separate calls with headings of their own sigma (hostile
    ones too), restarts, a save, its restore and two restores refused (P[0] beyond HF_BIAS_STATE_MAX).
    Columns: gyro xyz, acc xyz, dt, yaw, sigma, operation."""
    gyro, acc, dt, yaw = hover_with_rest(n, seed, slice(100, 700))
    gyro[900] = [np.nan, 0, 0]
    dt[950] = 0.0
    acc[1000] = 0.0
    acc[1050] = [1e30, 0.0, 9.8]
    yaw[1100] = np.inf
    yaw[1200] = 1e6
    acc[1300] = [8.0, 0.0, 9.8]  # dynamic: flagged, and the gate below rejects it
    rng = np.random.default_rng(seed + 1)
    sigma = rng.uniform(0.02, 0.2, n)
    op = np.full(n, OP_BATCH)
    op[300:400] = op[1400:1450] = OP_CALLS  # at rest, then in motion
    sigma[[1410, 1420, 1430]] = [0.0, np.nan, -0.1]  # refused: range, non-finite, range
    op[450] = OP_SAVE  # at rest
    yaw[[760, 1460, 1470]] = [0.4, 0.1, -0.2]
    op[[760, 1460, 1470]] = OP_RESTART
    acc[1460] = 0.0  # refused: zero acc
    op[780] = OP_RESTORE
    op[[790, 791]] = OP_RESTORE_P0
    sigma[[790, 791]] = [3e38, 2e12]
    return np.column_stack([gyro, acc, dt, yaw, sigma]).astype(np.float32), op


def _host_op(f, saved, op, x):
    """run_op of bias_check_main.c with the host float build: the status, the saved state."""
    if op == OP_BATCH:
        return int(f.run_batch(x[None, 0:3], x[None, 3:6], x[6:7], x[7:8])[1][0]), saved
    if op == OP_CALLS:
        st = [f.predict(x[0:3], x[6]), f.update_accel(x[3:6])]
        if not np.isnan(x[7]):
            st.append(f.update_heading(x[7], x[8]))
        return next((s for s in st if s != 0), 0), saved
    if op == OP_RESTART:
        return f.restart(x[3:6], x[7]), saved
    if op == OP_SAVE:
        return 0, f.get_state()
    bad = f.L.State.from_buffer_copy(bytes(saved))
    if op == OP_RESTORE_P0:
        bad.P[0] = x[8]
    return f.set_state(bad), saved


def _settings(accel_bias):
    return BiasEkfSettings(accel_bias=accel_bias, accel_innovation_gate=16.27, heading_innovation_gate=13.82)


def _hex(words):
    return " ".join(f"{int(u):08x}" for u in words)


@pytest.mark.parametrize("accel_bias", [False, True], ids=["gyro-bias", "gyro-accel-bias"])
def test_qemu_run_equals_host_float_build_bit_for_bit(arm, tmp_path, accel_bias):
    samples, ops = _sequence(1500, seed=5)
    host = CBias(_settings(accel_bias), library=CBiasLibrary("float"))
    s = host.f.settings
    words = [int(np.array(s.model, dtype=np.int32).view(np.uint32))] + list(_bits([getattr(s, k) for k in SETTINGS_FIELDS]))
    rows = ",\n".join("{" + ", ".join(f"0x{int(u):08x}u" for u in _bits(r)) + f", {op}u}}"
                      for r, op in zip(samples, ops))
    acc0, yaw0 = samples[0, 3:6], np.float32(0.0)
    (tmp_path / "hf_bias_check_inputs.h").write_text(
        "#include <stdint.h>\n"
        f"#define HF_CHECK_N {len(samples)}u\n"
        f"static const uint32_t hf_check_settings[27] = {{{', '.join(f'0x{w:08x}u' for w in words)}}};\n"
        f"static const uint32_t hf_check_init[4] = {{{', '.join(f'0x{int(u):08x}u' for u in _bits(list(acc0) + [yaw0]))}}};\n"
        f"static const uint32_t hf_check_samples[{len(samples)}][10] = {{\n{rows}\n}};\n")
    elf = _link(arm, "all", "bias_check_main.c", f"check_{int(accel_bias)}.elf", [tmp_path])
    run = subprocess.run(QEMU + [str(elf)], capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr[-2000:]
    arm_lines = run.stderr.splitlines()

    lines = [f"{host.init(acc0, float(yaw0)):08x}"]
    saved, status, counted = None, {op: set() for op in range(6)}, {"rest_updates": 0, "dynamic": 0}
    for x, op in zip(samples, ops):
        st, saved = _host_op(host, saved, op, x)
        status[op].add(st)
        counted = {k: max(v, host.counters[k]) for k, v in counted.items()}  # a restart zeroes the counters
        lines.append(f"{st:08x} " + _hex(_bits(np.frombuffer(bytes(host.f.state), dtype=np.float32))))
    lines.append("ffffffff " + _hex(np.frombuffer(host.raw(), dtype=np.uint32)))
    assert len(arm_lines) == len(lines), arm_lines[-3:]
    for k, (a, h) in enumerate(zip(arm_lines, lines)):
        assert a == h, f"line {k}: Cortex-M4F and host differ\narm:  {a[:200]}\nhost: {h[:200]}"
    # every operation ran, adopted and refused: OK, non-finite, dt, range, zero acc, numeric, the gate
    assert status[OP_BATCH] >= {0, 3, 4, 5, 6, 9} and status[OP_CALLS] >= {0, 3, 5}
    assert status[OP_RESTART] == {0, 6} and status[OP_RESTORE] == {0} and status[OP_RESTORE_P0] == {7}
    assert counted["rest_updates"] > 0 and counted["dynamic"] > 0


# ------------------------------------------------------------------------------------------ budgets

def text_bytes(elf: Path, objects) -> int:
    """Linked (after --gc-sections) text of the functions defined in objects."""
    ours = set()
    for obj in objects:
        for line in _run(["arm-none-eabi-nm", "--defined-only", str(obj)]).stdout.splitlines():
            parts = line.split()
            if len(parts) == 3 and parts[1] in "Tt":
                ours.add(parts[2])
    total = 0
    for line in _run(["arm-none-eabi-nm", "-S", "--size-sort", str(elf)]).stdout.splitlines():
        parts = line.split()
        if len(parts) == 4 and parts[2] in "Tt" and parts[3] in ours:
            total += int(parts[1], 16)
    return total


@pytest.fixture(scope="module")
def bench(arm):
    elfs = {v: _link(arm, v, "bias_bench_main.c", "bench.elf") for v in ("all", "g", "ga")}
    marks = qemu_marks(elfs["all"], timeout=600)
    phases = ("loop", "predict", "accel", "heading", "full", "batch_gated", "batch_one", "rest")
    counts = {}
    for m, model in enumerate(("g", "ga")):
        for i, p in enumerate(phases):
            k = 2 * (m * len(phases) + i)
            counts[(model, p)] = (marks[k + 1] - marks[k]) / 1000
    return elfs, counts


def test_instruction_budget_of_a_full_step(bench, capsys):
    _, counts = bench
    with capsys.disabled():
        print("\nM4F instructions per call: " + ", ".join(f"{m}/{p} {c:.1f}" for (m, p), c in counts.items()))
    assert counts[("g", "batch_gated")] <= BUDGET["step_g"]
    assert counts[("ga", "batch_gated")] <= BUDGET["step_ga"]
    # a flight controller's loop: one hf_bias_run_batch call a sample, the same budgets
    assert counts[("g", "batch_one")] <= BUDGET["step_g"]
    assert counts[("ga", "batch_one")] <= BUDGET["step_ga"]
    # the separate calls (hf_bias_predict, hf_bias_update_accel, heading every 10th): ceilings at the measured
    assert counts[("g", "full")] <= BUDGET["calls_g"]
    assert counts[("ga", "full")] <= BUDGET["calls_ga"]
    assert counts[("g", "full")] < counts[("ga", "full")]


def test_text_and_stack_budgets(arm, bench, capsys):
    out, _, objs = arm
    elfs, _ = bench
    text = {v: text_bytes(elfs[v], [objs[(v, u)] for u in UNITS]) for v in ("g", "ga", "all")}
    # a program that links every call (save/restore, restart, the getters) as well
    api = {v: text_bytes(_link(arm, v, "bias_api_main.c", "api.elf"), [objs[(v, u)] for u in UNITS])
           for v in ("g", "ga")}
    stack, chain = worst_stack([out / "all" / f"{u}.ci" for u in UNITS])
    with capsys.disabled():
        print(f"\ntext: gyro-bias model {text['g']} B, accel-bias model {text['ga']} B, both models {text['all']} B;"
              f" with every call linked {api['g']} B and {api['ga']} B;"
              f" worst stack {stack} B: " + " -> ".join(c.split(":")[-1] for c in chain))
    assert text["g"] <= BUDGET["text_g"] and text["ga"] <= BUDGET["text_ga"] and text["all"] <= BUDGET["text_all"]
    assert api["g"] <= BUDGET["text_g_api"] and api["ga"] <= BUDGET["text_ga_api"]
    assert stack <= BUDGET["stack"]
