"""C programs built with the firmware under AddressSanitizer and UBSan: a run passes only if it exits 0 and
neither sanitizer reports anything."""
import subprocess
from pathlib import Path

import pytest

SANITIZE = ("-std=c99", "-O1", "-g", "-ffp-contract=off", "-fno-omit-frame-pointer", "-fsanitize=address,undefined",
            "-fno-sanitize-recover=all")
ENV = {"ASAN_OPTIONS": "detect_leaks=1", "UBSAN_OPTIONS": "print_stacktrace=1"}


def run_sanitized(sources, exe: Path, cflags=(), timeout: float = 300) -> str:
    """Build ``sources`` into ``exe`` with the sanitizers and ``cflags``, run it and return its stdout."""
    build = subprocess.run(["gcc", *SANITIZE, *cflags, *map(str, sources), "-lm", "-o", str(exe)],
                           capture_output=True, text=True)
    if build.returncode != 0 and "asan" in build.stderr.lower():
        pytest.skip("this gcc has no AddressSanitizer runtime (Debian: libasan, libubsan)")
    assert build.returncode == 0, build.stderr[-4000:]
    run = subprocess.run([str(exe)], capture_output=True, text=True, timeout=timeout, env=ENV)
    assert run.returncode == 0, run.stdout[-2000:] + run.stderr[-4000:]
    assert "runtime error" not in run.stderr and "Sanitizer" not in run.stderr, run.stderr[-4000:]
    return run.stdout
