"""The environment that makes a dataset's bytes: what every plan and shard record says it
was built with, so that "same config hash, same data" can be kept across installs.

    fingerprint()  {"python", "scenegen", "packages": {name: version}, "machine", "simd",
                    "cycles_kernel"}: the versions of every package whose code touches the
                    data, the CPU's instruction family and the Cycles CPU kernel family
    differences(a, b)  what differs between two fingerprints, one line each

Measured (benchmarks/render/bench_kernels.py, one seed-7 preview scene of 124 crops, AVX2 against
the SSE4.2 kernels that CYCLES_CPU_NO_AVX2=1 selects): the labels, masks and boxes are
identical, depth differs by at most one step (0.1 mm) on 0.03 % of pixels, and 1.2 % of
the 8-bit RGB values differ, nearly all by 1 level (99.9th percentile 3, max 27). So two
kernel families make other pixels from one config: a build refuses to mix them, as it
refuses to mix package versions (pipeline/plan.py, pipeline/runner.py), unless told to.

Light on purpose (importlib.metadata and /proc/cpuinfo, nothing imported): the planner and
`scenegen status` call it without the build extra.
"""

from __future__ import annotations

import os
import platform
import sys
from importlib import metadata

# every package of the build extra whose code touches what a shard holds; their versions are
# what the lock pins. (networkx and rtree, which the test extra brings, are not: trimesh
# finds connected components with scipy first, and rtree serves only the tests' checks.)
DATA_PACKAGES = ("bpy", "pybullet", "numpy", "scipy", "trimesh", "embreex", "manifold3d",
                 "opencv-python-headless", "OpenEXR", "pyarrow", "cascadio",
                 "fast-simplification", "pillow")
NO_AVX2_ENV = "CYCLES_CPU_NO_AVX2"  # Cycles' own switch: set, it renders with SSE4.2 kernels


def _cpu_flags() -> set[str]:
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith(("flags", "Features")):
                    return set(line.split(":", 1)[1].split())
    except OSError:
        pass
    return set()


def simd_family(flags: set[str] | None = None) -> str:
    """The CPU's widest vector family the renderers' kernels choose by (Embree takes
    AVX-512 where the CPU has it, Cycles AVX2): "AVX512", "AVX2", "SSE42", "NEON" or the
    machine name where /proc/cpuinfo says nothing."""
    flags = _cpu_flags() if flags is None else flags
    if {"avx512f", "avx512dq", "avx512cd", "avx512bw", "avx512vl"} <= flags:
        return "AVX512"
    if {"avx2", "fma", "f16c", "bmi2"} <= flags:
        return "AVX2"
    if "sse4_2" in flags:
        return "SSE42"
    if "asimd" in flags or "neon" in flags:
        return "NEON"
    return platform.machine() or "unknown"


def cycles_kernel(simd: str) -> str:
    """The Cycles CPU kernel family this process renders with: its AVX2 kernels on a CPU
    with AVX2 (or AVX-512) unless CYCLES_CPU_NO_AVX2 is set, else SSE4.2 (NEON on ARM)."""
    if simd in ("AVX512", "AVX2"):
        return "SSE42" if os.environ.get(NO_AVX2_ENV) else "AVX2"
    return simd


def fingerprint() -> dict:
    """This process's environment as plans and shard records hold it."""
    from . import __version__

    packages = {}
    for name in DATA_PACKAGES:
        try:
            packages[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            packages[name] = None
    simd = simd_family()
    return {"python": sys.version.split()[0], "scenegen": __version__, "packages": packages,
            "machine": platform.machine(), "simd": simd, "cycles_kernel": cycles_kernel(simd)}


def differences(a: dict | None, b: dict | None) -> list[str]:
    """What differs between fingerprints `a` (recorded) and `b` (this one), one line each
    ("numpy 1.26.4 -> 1.26.3", "cycles_kernel AVX2 -> SSE42"); [] when either is missing (a
    plan of an older scenegen recorded none: nothing to compare)."""
    if not a or not b:
        return []
    out = [f"{k} {a.get(k)} -> {b.get(k)}" for k in ("python", "scenegen", "machine", "simd",
                                                    "cycles_kernel") if a.get(k) != b.get(k)]
    pa, pb = a.get("packages") or {}, b.get("packages") or {}
    out += [f"{k} {pa.get(k)} -> {pb.get(k)}" for k in sorted(set(pa) | set(pb))
            if pa.get(k) != pb.get(k)]
    return out


def short(env: dict | None) -> str:
    """One line naming an environment: "Python 3.11.7, bpy 5.0.1, numpy 1.26.4, ... on AVX2"."""
    if not env:
        return "(not recorded)"
    pk = env.get("packages") or {}
    names = ", ".join(f"{k} {pk[k]}" for k in ("bpy", "numpy", "trimesh", "pyarrow") if pk.get(k))
    return f"Python {env.get('python')}, {names}, Cycles {env.get('cycles_kernel')} kernels"
