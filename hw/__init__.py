"""Facts about the machine the pipeline runs on: the CPU's model and vector class, and what its
units do natively (bfloat16, INT8 dot products).

The class decides what runs fastest: bfloat16 autocast only where the CPU has bf16 units
(AMX, AVX-512 BF16; elsewhere torch emulates it, slower than float32), an INT8 detector where
OpenVINO says the CPU runs INT8. Every benchmark prints ``cpu_info().describe()`` with its
figures, since they differ between classes.
"""

from __future__ import annotations

import functools
import os
import platform
from dataclasses import dataclass
from pathlib import Path

__all__ = ["CLASSES", "CpuInfo", "cpu_info", "parse_cpuinfo"]

#: CPU classes, most capable first.
CLASSES = ("amx", "avx512", "avx2", "baseline")

#: oneDNN's ISA cap (``ONEDNN_MAX_CPU_ISA``) as a class: benchmarks run capped say so.
_CAPS = {"AVX2": "avx2", "AVX2_VNNI": "avx2", "AVX512_CORE": "avx512", "AVX512_CORE_BF16": "avx512"}


@dataclass(frozen=True)
class CpuInfo:
    """One CPU as ``/proc/cpuinfo`` describes it.

    Attributes:
        model: the model name (``AMD EPYC 7B13``).
        flags: the feature flags of its first core.
        cpus: the CPUs this process may run on.
        cap: the class oneDNN and PyTorch are capped to (``ONEDNN_MAX_CPU_ISA``), or None.
    """

    model: str
    flags: frozenset[str]
    cpus: int
    cap: str | None = None

    @property
    def native(self) -> str:
        """The vector class of the hardware: ``amx``, ``avx512``, ``avx2`` or ``baseline``."""
        if {"amx_tile", "amx_bf16"} <= self.flags:
            return "amx"
        if "avx512f" in self.flags:
            return "avx512"
        if {"avx2", "fma"} <= self.flags:
            return "avx2"
        return "baseline"

    @property
    def isa(self) -> str:
        """The class the math libraries use: the native one, or the cap when it is lower."""
        if self.cap is not None and CLASSES.index(self.cap) > CLASSES.index(self.native):
            return self.cap
        return self.native

    @property
    def native_bf16(self) -> bool:
        """Whether bfloat16 arithmetic runs on bf16 units (AMX or AVX-512 BF16) rather than
        being emulated in float32 (slower than float32 itself)."""
        if self.isa not in ("amx", "avx512"):
            return False
        return bool({"amx_bf16", "avx512_bf16"} & self.flags)

    @property
    def vnni(self) -> bool:
        """INT8 dot-product instructions (AVX-512 VNNI, AVX-VNNI or AMX INT8)."""
        return bool({"avx512_vnni", "avx_vnni", "amx_int8"} & self.flags)

    def describe(self) -> str:
        """``AMD EPYC 7B13: avx2, 2 CPUs`` (with ``capped from avx512`` when capped)."""
        capped = f", capped from {self.native}" if self.isa != self.native else ""
        return f"{self.model}: {self.isa}{capped}, {self.cpus} CPUs"


def parse_cpuinfo(text: str, cpus: int, cap_env: str | None = None) -> CpuInfo:
    """The ``CpuInfo`` of a ``/proc/cpuinfo`` text (its first processor's model and flags)."""
    model, flags = "unknown CPU", frozenset[str]()
    for line in text.splitlines():
        key, _, value = line.partition(":")
        key = key.strip()
        if key == "model name" and model == "unknown CPU":
            model = value.strip()
        elif key == "flags" and not flags:
            flags = frozenset(value.split())
    cap = _CAPS.get((cap_env or "").upper()) if cap_env else None
    return CpuInfo(model, flags, cpus, cap)


@functools.cache
def cpu_info() -> CpuInfo:
    """This machine's CPU (read once)."""
    try:
        text = Path("/proc/cpuinfo").read_text()
    except OSError:
        text = f"model name: {platform.processor() or 'unknown CPU'}\n"
    cpus = len(os.sched_getaffinity(0)) if hasattr(os, "sched_getaffinity") else os.cpu_count()
    return parse_cpuinfo(text, cpus or 1, os.environ.get("ONEDNN_MAX_CPU_ISA"))
