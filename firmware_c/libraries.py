"""What each ctypes library is built from: its name, sources, headers and compiler flags (a Spec), for the
bindings (binding.py, bias_binding.py, visual_binding.py) and for setup.py, which builds the wheel's
prebuilt libraries (PREBUILT) with the very same Specs. Standard library and manifest.py only, so that
setup.py can import it before numpy is installed.
"""
from __future__ import annotations

import platform
from pathlib import Path
from typing import NamedTuple

from hoverfuse.firmware_c import manifest

HERE = Path(__file__).resolve().parent
# -ffp-contract=off: no fused multiply-adds, so every build rounds the same way (host, MCU, tests).
BASE_CFLAGS = ("-std=c99", "-O2", "-fPIC", "-ffp-contract=off")
STRICT_CFLAGS = ("-Wall", "-Wextra", "-Wpedantic", "-Wconversion", "-Wdouble-promotion", "-Werror")
# -O3: vectorized element-wise loops, the same IEEE results (no reassociation, no fused multiply-adds);
# -fno-math-errno: sqrtf becomes the (vectorizable) square-root instruction, correctly rounded either way
VISUAL_BASE_CFLAGS = ("-std=c99", "-O3", "-fPIC", "-ffp-contract=off", "-fno-math-errno")
# common/ and visual/ sources.mk (absolute paths): both modes, their units and the fast paths
VISUAL_SOURCES = tuple(manifest.sources("visual"))
VISUAL_HEADERS = tuple(manifest.headers("visual"))
VISUAL_INCLUDES = tuple(manifest.include_flags("visual"))


class Spec(NamedTuple):
    """One shared library: shared_library.build_shared_library(*spec) builds (or finds) it."""
    name: str
    sources: list[Path]
    headers: list[Path]
    flags: list[str]


def host_vector_flags() -> tuple[str, ...]:
    """-mavx2 on an x86-64 host that has it (Linux /proc/cpuinfo): the vector loops in 3-operand form, 1.2-1.4x
    the frames/s here, the same bits. Not -mfma or -march=native: with FMA available GCC 12 fuses its
    complex-multiply pattern despite -ffp-contract=off (the host lines then differ from the M4F's)."""
    if not _x86_64():
        return ()
    try:
        flags = next((line for line in Path("/proc/cpuinfo").read_text().splitlines() if line.startswith("flags")),
                     "")
    except OSError:
        return ()
    return ("-mavx2",) if " avx2" in flags else ()


def _x86_64() -> bool:
    return platform.machine().lower() in ("x86_64", "amd64")


VISUAL_CFLAGS = (*VISUAL_BASE_CFLAGS, *host_vector_flags())


def _with_generated(paths: list[Path], precision: str, generated_dir: Path | None) -> list[Path]:
    """The manifest's files, those under ekf/generated/<precision> taken from generated_dir instead."""
    gen = HERE / "ekf" / "generated" / precision
    return [Path(generated_dir) / p.name if generated_dir and p.parent == gen else p for p in paths]


def ekf_sources(precision: str, generated_dir: Path | None = None) -> list[Path]:
    """common/ and ekf/ sources.mk: the runtime's .c files, then the kernels (last)."""
    return _with_generated(manifest.sources("ekf", precision), precision, generated_dir)


def ekf_headers(precision: str, generated_dir: Path | None = None) -> list[Path]:
    return _with_generated(manifest.headers("ekf", precision), precision, generated_dir)


def ekf_flags(precision: str, generated_dir: Path | None = None) -> list[str]:
    gen = HERE / "ekf" / "generated" / precision
    incs = [f"-I{generated_dir}" if generated_dir and d == gen else f"-I{d}"
            for d in manifest.include_dirs("ekf", precision)]
    flags = [*BASE_CFLAGS, *STRICT_CFLAGS, *incs]
    if precision == "double":
        flags.append("-DHF_DOUBLE")
    return flags


def _check_precision(precision: str) -> None:
    if precision not in ("float", "double"):
        raise ValueError("precision must be 'float' or 'double'")


def ekf(precision: str = "float", generated_dir: Path | None = None, extra_cflags=()) -> Spec:
    """The paper's filter: common/ and ekf/ with ekf/generated/<precision> (or generated_dir's kernels)."""
    _check_precision(precision)
    return Spec(f"hoverfuse_{precision}", ekf_sources(precision, generated_dir),
                ekf_headers(precision, generated_dir), ekf_flags(precision, generated_dir) + list(extra_cflags))


def bias(precision: str = "float", extra_cflags=()) -> Spec:
    """The bias-aware filter: common/ and bias/ sources.mk, the kernels of bias/generated/<precision>."""
    _check_precision(precision)
    flags = [*BASE_CFLAGS, *STRICT_CFLAGS, *manifest.include_flags("bias", precision), *extra_cflags]
    if precision == "double":
        flags.append("-DHF_DOUBLE")
    return Spec(f"hoverfuse_bias_{precision}", manifest.sources("bias", precision),
                manifest.headers("bias", precision), flags)


def visual(extra_cflags=(), vector_flags: tuple[str, ...] | None = None) -> Spec:
    """The visual yaw (float only), both modes; vector_flags: instead of this host's (host_vector_flags)."""
    base = VISUAL_CFLAGS if vector_flags is None else (*VISUAL_BASE_CFLAGS, *vector_flags)
    return Spec("hfvisual", list(VISUAL_SOURCES), list(VISUAL_HEADERS),
                [*base, *STRICT_CFLAGS, *VISUAL_INCLUDES, *extra_cflags])


def prebuilt() -> list[Spec]:
    """What a wheel ships compiled: the libraries of `hoverfuse run`'s C backends in float (the bias-aware
    filter of the default models, the paper's filter, the visual yaw). On x86-64 the visual yaw twice, with
    and without -mavx2, since a binding asks for the flags of the CPU that loads it (host_vector_flags)."""
    vectors = [("-mavx2",), ()] if _x86_64() else [()]
    return [bias("float"), ekf("float"), *(visual(vector_flags=v) for v in vectors)]
